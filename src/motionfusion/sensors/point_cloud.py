"""``PointCloud``: one view of a scene as 3-D points — the common input of shape fitting and ICP.

A cloud comes either from a depth image (:meth:`PointCloud.from_depth`: the valid pixels
back-projected through the camera's intrinsics, thesis §2.3.3) or directly from a point-cloud
file (PLY / OBJ, :func:`motionfusion.io.pointcloud.read_point_cloud`). Points are ``(P, 3)``
float64 metres; no NaN rows (a cloud holds measurements only). ``frame`` names the coordinate
frame the points are in: ``"camera"`` (x right, y down, z forward, ``CONVENTIONS.md``), ``"world"``
(z up) or a free name for a file whose frame is not known (``"file"``).

Examples
--------
>>> import numpy as np
>>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240
>>> from motionfusion.sensors.point_cloud import PointCloud
>>> z = np.full((240, 320), np.nan); z[100:140, 150:170] = 2.0
>>> pc = PointCloud.from_depth(z, KINECT_V1_320x240)
>>> len(pc), pc.frame
(800, 'camera')
>>> lo, hi = pc.bounds()
>>> float(lo[2]), float(hi[2])
(2.0, 2.0)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .depth_camera import CameraIntrinsics, as_pose, depth_to_points, normals_from_depth

__all__ = ["PointCloud"]


@dataclass
class PointCloud:
    """Points of one view.

    Parameters
    ----------
    points : (P, 3) array
        Metres; rows with NaN are dropped (with the matching normals).
    normals : (P, 3) array, optional
        Unit surface normals.
    frame : str
        Coordinate frame of the points: ``"camera"``, ``"world"`` or a free name.
    source : str
        Where the points came from (file name, ``frame 12 of seq.h5`` …).
    meta : dict
        Anything else (file header comments, units in the file …).
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    frame: str = "camera"
    source: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ParameterError(f"PointCloud: points must be (P, 3), got shape {p.shape}")
        if np.isinf(p).any():
            raise ParameterError("PointCloud: points must not be infinite")
        ok = np.all(np.isfinite(p), axis=1)
        n = None
        if self.normals is not None:
            n = np.asarray(self.normals, dtype=float)
            if n.shape != p.shape:
                raise ParameterError(f"PointCloud: normals {n.shape} do not match points {p.shape}")
            n = n[ok]
        self.points, self.normals = p[ok], n

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_points(self) -> int:
        return len(self)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box ``(lo (3,), hi (3,))`` in metres (NaN for an empty cloud)."""
        if len(self) == 0:
            return np.full(3, np.nan), np.full(3, np.nan)
        return self.points.min(axis=0), self.points.max(axis=0)

    def transformed(self, pose, *, frame: str = "world") -> "PointCloud":
        """The cloud mapped by ``pose`` (a :class:`CameraPose` camera → world or a (q, t) pair)."""
        pose = as_pose(pose)
        if pose is None:
            raise ParameterError("PointCloud.transformed: need a pose")
        n = None if self.normals is None else self.normals @ pose.R.T
        return PointCloud(pose.camera_to_world(self.points), n, frame, self.source, dict(self.meta))

    @classmethod
    def from_depth(cls, depth, intrinsics: CameraIntrinsics, pose=None, *, normals: bool = False,
                   source: str = "") -> "PointCloud":
        """The valid pixels of a (H, W) depth image (metres, NaN = none) as a cloud.

        With ``pose`` (camera → world) the points are in the world frame, else in the camera's.
        ``normals`` adds per-pixel normals from :func:`normals_from_depth` (pixels without one get
        dropped with their point).
        """
        z = np.asarray(depth, dtype=float)
        if z.ndim != 2:
            raise ParameterError(f"PointCloud.from_depth: need one (H, W) image, got shape {z.shape}")
        pose = as_pose(pose)
        P = depth_to_points(z, intrinsics)
        ok = np.isfinite(z)
        N = None
        if normals:
            N = normals_from_depth(z, intrinsics)
            ok &= np.all(np.isfinite(N), axis=-1)
            N = N[ok]
        P = P[ok]
        frame = "camera"
        if pose is not None:
            P = pose.camera_to_world(P)
            N = None if N is None else N @ pose.R.T
            frame = "world"
        return cls(P, N, frame, source)
