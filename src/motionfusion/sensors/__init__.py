"""Sensors: inertial measurement units and depth cameras — the data types and their models.

Inertial (thesis ch. 2.2, 3, 4)

* :mod:`.imu` — :class:`ImuStream`, one container for real and virtual IMU data;
* :mod:`.layouts` — where virtual IMUs sit on a skeleton (presets ``thesis-ch3`` …);
* :mod:`.virtual` — virtual IMUs simulated from mocap (``simulate_imu``);
* :mod:`.noise` — IMU noise model (white noise, bias, drift);
* :mod:`.orientation` — orientation filters from raw acc/gyr/mag;
* :mod:`.imu_realism` — realistic virtual IMUs (noise + filter);
* :mod:`.calibration` — :class:`Calibration` between two measuring systems.

Depth (thesis ch. 2.3, 5, 6)

* :mod:`.depth_camera` — pinhole intrinsics, poses, presets (Kinect v1, SR4000) and their rates,
  depth ↔ points;
* :mod:`.depth_sequence` — :class:`DepthSequence`, depth frames with intrinsics, pose and clock;
* :mod:`.point_cloud` — :class:`PointCloud`, one view as points;
* :mod:`.raster` — numba z-buffer renderer with triangle ids and visibility;
* :mod:`.depth_noise` — structured-light (Kinect) and time-of-flight sensor models;
* :mod:`.depth` — foreground segmentation (floor plane by RANSAC, background difference).

Files of these types are read and written in :mod:`motionfusion.io` (``io.depth``,
``io.pointcloud``, ``io.hdf5``, ``io.imu_csv``).

Names are loaded on first use (``lazy_loader``): importing the package compiles no numba kernel
and imports no matplotlib.
"""
import lazy_loader as _lazy

_SUBMODULES = ["imu", "layouts", "virtual", "noise", "orientation", "imu_realism", "calibration", "depth_camera",
               "depth_sequence", "point_cloud", "raster", "depth_noise", "depth"]
_ATTRS = {
    "imu": ["ImuStream"],
    "layouts": ["SensorSpec", "layout"],
    "virtual": ["simulate_imu", "simulate_imu_from_markers", "fit_cluster", "estimate_sensor_placement",
                "RigidityWarning", "DEFAULT_SMOOTH_HZ"],
    "noise": ["NoiseModel"],
    "orientation": ["estimate_orientation", "orient_stream"],
    "calibration": ["Calibration"],
    "imu_realism": ["realistic_imu", "orientation_error_deg"],
    "depth_camera": ["CameraIntrinsics", "CameraPose", "look_at", "preset", "preset_rate", "depth_to_points",
                     "points_to_pixels", "depth_to_mm", "depth_from_mm", "KINECT_V1_640x480", "KINECT_V1_320x240",
                     "SR4000"],
    "depth_sequence": ["DepthSequence"],
    "point_cloud": ["PointCloud"],
    "raster": ["render_depth", "label_visibility"],
    "depth_noise": ["StructuredLightModel", "TofModel", "simulate_depth_sensor", "noise_model"],
    "depth": ["segment_foreground", "fit_plane_ransac"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
