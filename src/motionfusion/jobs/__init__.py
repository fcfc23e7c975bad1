"""Whole jobs, file to file: read inputs, run the algorithms, write results and their figures.

The algorithm rooms return data and never draw; a job function here may call :mod:`motionfusion.viz`
as the CLI does. The CLI verbs are thin wrappers around these.

* :mod:`.templates` — ``templates learn`` and ``classify`` (thesis ch. 4);
* :mod:`.orientation` — ``orient``, ``evaluate-orientation`` and the body-worn report (§2.2);
* :mod:`.retrieval` — the ``evaluate-retrieval`` report (ch. 3).

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["templates", "orientation", "retrieval"]
_ATTRS = {"templates": ["learn_templates_from_csv", "classify_file"],
          "orientation": ["orient_file", "evaluate_orientation_files", "evaluate_body_worn"],
          "retrieval": ["write_report"]}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
