"""Real-valued motion templates: learn class templates from labelled examples, then segment and
label IMU streams (Helten 2013, ch. 4; Müller & Röder 2006; Helten et al. 2011).

* :mod:`.model` — DTW averaging, variance templates, quantile / weighted masks (§4.5)
* :mod:`.costs` — masked local cost (eq. 4.11) and the segmentation DP (numba kernels in
  ``_template_kernels``)
* :mod:`.classify` — Δ_C (eq. 4.12), nearest template with runner-up (§4.6)
* :mod:`.search` — segmentation of streams without contact phases (subsequence DTW)
* :mod:`.io` — the ``/templates`` group of the HDF5 container
* :mod:`.data` — virtual sensors and features for clips and streams
* :mod:`.jobs` — learning from examples, reading and classifying streams, scoring segments
  (the file-to-file jobs with figures are in :mod:`motionfusion.jobs.templates`)
* :mod:`.evaluation` — leave-one-actor-out and routine experiments (§4.6.1–4.6.2)

Contact-phase segmentation of jumps (§4.3) and the features (§4.4) live in
:mod:`motionfusion.features.segmentation` and :mod:`motionfusion.features.motion_features`. Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["model", "costs", "classify", "search", "io", "data", "jobs", "evaluation"]
_ATTRS = {
    "model": ["MotionTemplate", "TemplateSet", "learn_template", "average_template", "quantile_mask", "weighted_mask"],
    "costs": ["MaskedCost", "masked_cost_matrix", "segment_dp"],
    "classify": ["SegmentResult", "template_distance", "classify", "classify_segments"],
    "search": ["masked_subsequence_dtw", "segment_optimal", "segment_greedy"],
    "io": ["save_templates", "load_templates"],
    "jobs": ["learn_templates", "read_stream", "classify_stream", "evaluate_segments"],
    "evaluation": ["leave_one_group_out", "routine_experiment"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
