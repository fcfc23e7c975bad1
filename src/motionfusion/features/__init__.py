"""Mid-level representations computed from any modality (thesis ch. 3 and 4).

* :mod:`.inertial` — the chapter-3 retrieval features v_a, v_â, v_ĝ of IMU streams;
* :mod:`.motion_features` — the chapter-4 template features (inclinations, enclosed angles,
  rates; eq. 4.2–4.5) and feature sets such as ``I5A3W``;
* :mod:`.segmentation` — contact phases and jumps from trunk accelerations (§4.3).

Names are loaded on first use (``lazy_loader``), so ``import motionfusion.features`` is cheap.
"""
import lazy_loader as _lazy

_SUBMODULES = ["inertial", "motion_features", "segmentation"]
_ATTRS = {
    "inertial": ["v_a", "v_ahat", "v_ghat", "compute"],
    "motion_features": ["FeatureSpec", "parse_feature_set", "feature_set_name", "compute_features",
                        "feature_names", "feature_kinds", "required_sensors"],
    "segmentation": ["JumpSegment", "contact_phases", "jumps_from_contacts", "segment_jumps", "flight_phases",
                     "evaluate_boundaries"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
