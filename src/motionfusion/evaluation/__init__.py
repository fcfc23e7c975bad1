"""Metrics and calibration between measuring systems.

* :mod:`.orientation` — BROAD's orientation errors (total, heading, inclination RMSE) and
  body-worn sanity checks (``evaluate-orientation``).

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["orientation"]
_ATTRS = {
    "orientation": ["orientation_errors", "orientation_rmse", "evaluate_trial", "body_sanity"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
