"""Personal body shape from depth images (thesis §5.2.3–5.2.4).

* :mod:`.fit` — φ (shared) and one pose χ_k per view from K point clouds: Levenberg–Marquardt
  ICP on the point/plane energy of eq. 5.5–5.8 with the model's analytic Jacobians;
  :func:`fit_to_vertices` for known correspondences (evaluation, PCA floor).
* :mod:`.clouds` — the person's points from a depth image (floor, background, flying pixels
  removed) or a PLY/OBJ cloud.
* :mod:`.scan` — calibration scans as test material (full mesh, sensor noise, pose jitter, truth).
* :mod:`.io` — SHAPE.h5 (φ, poses, full rest mesh) and ``--shape`` parsing.
"""
from .clouds import person_cloud, person_from_points, read_points_file, views_from_depth  # noqa: F401
from .fit import FIT_DOFS, MIN_POINTS, FitOptions, View, fit_shape, fit_to_vertices, head_mask  # noqa: F401
from .io import SHAPE_FORMAT, ShapeResult, is_shape_file, load_shape_arg, read_shape, write_shape  # noqa: F401
from .scan import Scan, read_body_set, read_scan, scan_body, write_scan  # noqa: F401

__all__ = [
    "SHAPE_FORMAT", "ShapeResult", "write_shape", "read_shape", "is_shape_file", "load_shape_arg",
    "FIT_DOFS", "MIN_POINTS", "FitOptions", "View", "fit_shape", "fit_to_vertices", "head_mask",
    "person_cloud", "person_from_points", "read_points_file", "views_from_depth",
    "Scan", "scan_body", "write_scan", "read_scan", "read_body_set",
]
