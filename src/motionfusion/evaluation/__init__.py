"""Metrics and calibration between measuring systems.

* :mod:`.orientation` — BROAD's orientation errors (total, heading, inclination RMSE) and
  body-worn sanity checks (``evaluate-orientation``).
* :mod:`.tracking` — depth trackers (§5.3.2): joint error with local offset normalization, surface
  error (97 % quantile of the distance map), ``evaluate-tracking``.
* :mod:`.calibration` — tracker ↔ mocap: clock offset by cross-correlating speeds, rigid fit (Kabsch).
* :mod:`.motion` — reconstructed motions (DIP/TransPose/PIP metrics: joint position, SIP, angular
  error, jitter; markers), ``evaluate-motion``.

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["orientation", "tracking", "calibration", "motion"]
_ATTRS = {
    "orientation": ["orientation_errors", "orientation_rmse", "evaluate_trial", "body_sanity"],
    "tracking": ["evaluate_tracking", "joint_errors", "surface_errors", "semantic_joints", "SEMANTIC_JOINTS"],
    "calibration": ["temporal_offset", "rigid_fit", "calibrate_trajectories", "speed"],
    "motion": ["motion_errors", "marker_errors"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
