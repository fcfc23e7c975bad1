"""Full-body motion reconstruction from a few body-worn sensors (thesis §3.5; Tautges et al. 2011).

* :mod:`.knowledge` — the knowledge base: every database frame's pose and, per sensor layout
  (``tautges2011``: 4 accelerometers at wrists and ankles; ``dip6``: the 6 IMUs of DIP,
  TransPose and PIP), the control features of its virtual sensors (``kb build``);
* :mod:`.features` — the per-frame control features (v_a, v_â, v_ĝ of ch. 3 and root-relative
  sensor orientations) and their short windows;
* :mod:`.online` — the online reconstruction: k-d tree lookup, the lazy neighbourhood graph, and
  synthesis (quaternion average of the neighbours, then Levenberg–Marquardt with the pose,
  control and smoothness priors on analytic Jacobians) (``reconstruct``);
* :mod:`.alignment` — real recordings: sensor mounting from the data, clock offsets.

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["knowledge", "features", "online", "alignment"]
_ATTRS = {
    "knowledge": ["KnowledgeBase", "Prepared", "LAYOUTS", "simulate_layout"],
    "features": ["FEATURES", "frame_features", "stack_window"],
    "online": ["ReconstructionParams", "Reconstructor", "ReconstructionResult", "reconstruct", "mean_pose_motion",
               "match_stream_sensors"],
    "alignment": ["align_sensor_frames", "time_offset"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
