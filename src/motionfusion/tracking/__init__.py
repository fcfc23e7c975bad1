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

Depth + IMU fusion (thesis ch. 6):

* :mod:`.visibility` — per-part visibility (eq. 6.2), visible parts, the active parameters χ_act;
* :mod:`.inertial` — heading from the root IMU (eq. 6.1), bone-direction features, the inertial
  lookup, reliability ε (eq. 6.6), Δ (eq. 6.7) and the selection of eq. 6.8;
* :mod:`.imu_calibration` — the IMUs' earth frame and mountings from standing still, clocks;
* :mod:`.fusion` — the chapter-6 loop (:func:`track_fused`) and the IMU orientation term of the
  local optimization (§6.7 outlook).

Numba kernels: :mod:`._tracking_kernels`. Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["extrema", "posedb", "optimize", "tracker", "io", "visibility", "inertial", "imu_calibration",
               "fusion"]
_ATTRS = {
    "extrema": ["LABELS", "ExtremaOptions", "Extrema", "geodesic_extrema", "label_extrema", "estimate_heading",
                "frame_grid"],
    "posedb": ["PoseDatabase", "build_posedb", "write_posedb", "read_posedb", "effector_vertices"],
    "optimize": ["OptimOptions", "BodyRig", "optimize_pose", "active_channels", "DEFAULT_ACTIVE_BONES"],
    "tracker": ["TrackerOptions", "Tracker", "TrackResult", "track", "WINNERS", "start_pose"],
    "io": ["write_track", "read_track"],
    "visibility": ["DEFAULT_TAU3", "Visibility", "bone_parts", "part_channels", "part_active_channels",
                   "visible_parts", "triangle_part_visibility", "render_visibility"],
    "inertial": ["ROLES", "ROLE_SENSORS", "DEFAULT_TAU1", "DEFAULT_TAU2", "sensor_order", "bone_axes",
                 "relative_orientations", "direction_features", "inertial_features", "pose_sensor_orientations",
                 "InertialIndex", "heading_from_root", "heading_angle", "front_of_sensor", "extrema_distances",
                 "extrema_reference", "extrema_reliability", "quat_distance", "orientation_discrepancy",
                 "select_lookup"],
    "imu_calibration": ["mean_orientation", "facing_pose", "estimate_imu_calibration", "apply_imu_calibration",
                        "imu_at_times", "angular_speed", "estimate_clock_offset"],
    "fusion": ["FUSION_MODES", "LOOKUPS", "FusionOptions", "FusionFrame", "SensorRig", "orientation_term",
               "optimize_pose_imu", "FusionTracker", "track_fused", "fusion_options", "add_fusion_args"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
