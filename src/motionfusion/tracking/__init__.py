"""Full-body pose tracking from depth (thesis ch. 5.3: the personalized hybrid tracker of Baak et al. 2011).

* :mod:`.extrema` — foreground grid, iterated-Dijkstra geodesic extrema, labels (head, hands, feet),
  heading of the torso;
* :mod:`.posedb` — the pose database retargeted to the subject's body, end-effector features,
  k-d trees, ``/posedb`` HDF5 group;
* :mod:`.optimize` — the generative step: articulated ICP on the symmetric distance of eq. 6.3–6.5
  with analytic Jacobians, robust weights and joint limits, over the active channels χ_act;
* :mod:`.tracker` — per-frame pipeline with late fusion (previous vs database hypothesis),
  :func:`track` over a :class:`~motionfusion.sensors.depth_sequence.DepthSequence`;
* :mod:`.io` — the ``/tracking`` HDF5 group (TRACK.h5).

Numba kernels: :mod:`._tracking_kernels`. Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["extrema", "posedb", "optimize", "tracker", "io"]
_ATTRS = {
    "extrema": ["LABELS", "ExtremaOptions", "Extrema", "geodesic_extrema", "label_extrema", "estimate_heading",
                "frame_grid"],
    "posedb": ["PoseDatabase", "build_posedb", "write_posedb", "read_posedb", "effector_vertices"],
    "optimize": ["OptimOptions", "BodyRig", "optimize_pose", "active_channels", "DEFAULT_ACTIVE_BONES"],
    "tracker": ["TrackerOptions", "Tracker", "TrackResult", "track", "WINNERS"],
    "io": ["write_track", "read_track"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
