"""Foreground/background segmentation of depth images (thesis §2.3.4: depth makes this easy).

A floor plane fitted by RANSAC (with a least-squares refit), removal of points near the floor,
and depth difference against a background frame. Conventions: ``CONVENTIONS.md`` and the
:mod:`.depth_camera` docstring (camera x right, y down, z forward; pose camera → world; depth z
in metres, NaN = none).

The rest of the depth-camera room lives in its own modules — import from them directly:
:mod:`.depth_camera` (intrinsics, poses, presets, depth ↔ points), :mod:`.raster` (z-buffer
renderer, visibility), :mod:`.depth_noise` (Kinect / ToF sensor models), :mod:`.depth_sequence`
(:class:`DepthSequence`), :mod:`.point_cloud` (:class:`PointCloud`); files in
:mod:`motionfusion.io.depth`.

Examples
--------
>>> import numpy as np
>>> from motionfusion.sensors.depth import fit_plane_ransac
>>> rng = np.random.default_rng(0)
>>> floor = np.c_[rng.uniform(-2, 2, (500, 2)), rng.normal(0, 0.005, 500)]
>>> body = np.c_[rng.uniform(-0.2, 0.2, (200, 2)), rng.uniform(0.1, 1.8, 200)]
>>> n, d, inliers = fit_plane_ransac(np.vstack([floor, body]), rng, normal_hint=[0, 0, 1], max_angle_deg=20)
>>> np.round(n, 2).tolist(), int(inliers[:500].sum()) > 490, int(inliers[500:].sum())
([0.0, 0.0, 1.0], True, 0)
"""
from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ..errors import ParameterError
from .depth_camera import CameraIntrinsics, as_pose, depth_to_points

__all__ = [
    "fit_plane_lstsq", "fit_plane_ransac", "plane_distance", "floor_mask",
    "background_difference_mask", "segment_foreground",
]


# --------------------------------------------------------------------------- planes
def fit_plane_lstsq(points, *, up=None):
    """Least-squares (total least squares) plane through ``points``.

    The plane is ``n·x + d = 0`` with unit ``n`` the right singular vector of the centred
    points with the smallest singular value (minimises the sum of squared orthogonal
    distances). NaN rows are ignored.

    Parameters
    ----------
    points : (N, 3) array, N ≥ 3 valid rows.
    up : (3,) array, optional
        Orient ``n`` so that ``n·up > 0``.

    Returns
    -------
    normal : (3,) unit vector
    offset : float d
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 3:
        raise ParameterError("need at least 3 finite points to fit a plane")
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    n = vt[-1]
    if up is not None and np.dot(n, up) < 0:
        n = -n
    return n, float(-np.dot(n, c))


def plane_distance(points, plane) -> np.ndarray:
    """Signed distance ``(n·x + d) / |n|`` of points ``(..., 3)`` to ``plane = (n, d)`` (NaN kept).

    A unit ``n`` (as the fitting functions return) gives ``n·x + d``; any other length is
    divided out so the result is in metres. Raises ``ValueError`` for a zero or non-finite
    normal or offset.
    """
    n, d = plane
    n = np.asarray(n, dtype=float).reshape(3)
    d = float(d)
    nn = float(np.linalg.norm(n))
    if not (math.isfinite(nn) and nn > 0 and math.isfinite(d)):
        raise ParameterError(f"plane: need a finite non-zero normal and a finite offset, got {plane}")
    return (np.asarray(points, dtype=float) @ n + d) / nn


def fit_plane_ransac(points, rng: np.random.Generator, *, threshold: float = 0.02,
                     n_iter: int = 200, normal_hint=None, max_angle_deg: float | None = None,
                     score_points: int = 4000, refine: int = 2):
    """Dominant plane of a point cloud by RANSAC, refined by least squares.

    ``n_iter`` random triplets define candidate planes; candidates whose normal is more than
    ``max_angle_deg`` from ``normal_hint`` are discarded (use it to find the floor rather
    than a wall: hint = world up); each remaining candidate is scored by the number of points
    (of a random subset of ``score_points``) within ``threshold`` metres. The best plane is
    refitted ``refine`` times by :func:`fit_plane_lstsq` on its inliers among all points.

    Parameters
    ----------
    points : (N, 3) array
        NaN rows are ignored (and are never inliers).
    rng : numpy.random.Generator
    threshold : float
        Inlier distance in metres (choose ≈2–3 σ of the depth noise at the floor's distance).
    normal_hint : (3,) array, optional
        Expected normal direction; the result is oriented along it.
    max_angle_deg : float, optional
        Maximum angle between candidate normals and ``normal_hint`` (requires the hint).

    Returns
    -------
    normal : (3,) unit vector
    offset : float
        The plane is ``normal·x + offset = 0``.
    inliers : (N,) bool
        Points within ``threshold`` of the final plane.

    Raises
    ------
    ValueError
        Fewer than 3 finite points, or no candidate satisfied the angle constraint.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    finite = np.all(np.isfinite(P), axis=1)
    idx = np.flatnonzero(finite)
    if len(idx) < 3:
        raise ParameterError("need at least 3 finite points to fit a plane")
    hint = None if normal_hint is None else np.asarray(normal_hint, float) / np.linalg.norm(normal_hint)
    if max_angle_deg is not None and hint is None:
        raise ParameterError("max_angle_deg needs normal_hint")
    tri = P[idx[rng.integers(0, len(idx), size=(n_iter, 3))]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-12
    n = n[ok] / norm[ok, None]
    p0 = tri[ok, 0]
    if hint is not None:
        cosang = n @ hint
        n = np.where(cosang[:, None] < 0, -n, n)
        if max_angle_deg is not None:
            keep = np.abs(cosang) >= math.cos(math.radians(max_angle_deg))
            n, p0 = n[keep], p0[keep]
    if len(n) == 0:
        raise ParameterError("RANSAC: no candidate plane satisfied the constraints")
    d = -np.sum(n * p0, axis=1)
    sub = P[idx[rng.choice(len(idx), size=min(score_points, len(idx)), replace=False)]]
    score = np.sum(np.abs(sub @ n.T + d) < threshold, axis=0)
    best = int(np.argmax(score))
    normal, offset = n[best], float(d[best])
    dist = np.abs(np.where(finite, P @ normal + offset, np.inf))
    inl = dist < threshold
    for _ in range(int(refine)):
        if inl.sum() < 3:
            break
        normal, offset = fit_plane_lstsq(P[inl], up=hint if hint is not None else normal)
        dist = np.abs(np.where(finite, P @ normal + offset, np.inf))
        inl = dist < threshold
    return normal, offset, inl


# --------------------------------------------------------------------------- segmentation
def floor_mask(depth, intrinsics: CameraIntrinsics, plane, pose=None,
               *, max_distance: float = 0.03) -> np.ndarray:
    """Pixels whose point lies within ``max_distance`` above the plane or anywhere below it.

    ``plane = (n, d)`` is in the world frame if ``pose`` is given, else in the camera frame,
    with ``n`` pointing up (into the room). NaN pixels are False.
    """
    pts = depth_to_points(depth, intrinsics, pose)
    with np.errstate(invalid="ignore"):
        return plane_distance(pts, plane) < max_distance


def background_difference_mask(depth, background, *, threshold: float = 0.05) -> np.ndarray:
    """Foreground by depth difference: True where ``depth`` is closer than the background by
    more than ``threshold`` metres, or where the background has no measurement and ``depth``
    has one. NaN in ``depth`` is never foreground."""
    z = np.asarray(depth, dtype=float)
    b = np.asarray(background, dtype=float)
    if z.shape != b.shape:
        raise ParameterError(f"depth {z.shape} and background {b.shape} differ in shape")
    with np.errstate(invalid="ignore"):
        fg = z < b - threshold
    return (fg | (np.isnan(b) & np.isfinite(z))) & np.isfinite(z)


def segment_foreground(depth, intrinsics: CameraIntrinsics, pose=None, *, background=None,
                       background_threshold: float = 0.05, floor=None,
                       floor_distance: float = 0.03, rng: np.random.Generator | None = None,
                       ransac_threshold: float = 0.02, max_floor_tilt_deg: float = 20.0,
                       min_blob_px: int = 0, return_floor: bool = False):
    """Foreground mask of a depth image (thesis §2.3.4: depth makes this easy).

    A pixel is foreground iff it has a measurement, differs from ``background`` (if given,
    :func:`background_difference_mask`) and is not within ``floor_distance`` of the floor
    plane (if ``floor`` is given, :func:`floor_mask`).

    Parameters
    ----------
    depth : (H, W) float, metres, NaN = none.
    intrinsics : CameraIntrinsics
    pose : CameraPose or (q, t), optional
        Camera → world; the floor plane is then in world coordinates (z up). Without a pose
        the camera frame is used and "up" is −y.
    background : (H, W) float, optional
        Depth of the empty scene.
    floor : None, "fit" or (normal, offset)
        ``"fit"`` runs :func:`fit_plane_ransac` on the cloud with the normal within
        ``max_floor_tilt_deg`` of up (needs ``rng``).
    min_blob_px : int
        Remove 8-connected foreground blobs smaller than this many pixels.
    return_floor : bool
        Also return the floor plane ``(normal, offset)`` used (or None).

    Returns
    -------
    (H, W) bool mask [, floor plane].
    """
    z = np.asarray(depth, dtype=float)
    mask = np.isfinite(z)
    if background is not None:
        mask &= background_difference_mask(z, background, threshold=background_threshold)
    plane = None
    pose = as_pose(pose)
    if floor is not None:
        if isinstance(floor, str):
            if floor != "fit":
                raise ParameterError(f"floor must be None, 'fit' or (normal, offset), got {floor!r}")
            if rng is None:
                raise ParameterError("floor='fit' needs rng (a numpy.random.Generator)")
            up = np.array([0.0, 0.0, 1.0]) if pose is not None else np.array([0.0, -1.0, 0.0])
            pts = depth_to_points(z, intrinsics, pose).reshape(-1, 3)
            n, d, _ = fit_plane_ransac(pts, rng, threshold=ransac_threshold, normal_hint=up,
                                       max_angle_deg=max_floor_tilt_deg)
            plane = (n, d)
        else:
            plane = (np.asarray(floor[0], dtype=float), float(floor[1]))
        mask &= ~floor_mask(z, intrinsics, plane, pose, max_distance=floor_distance)
    if min_blob_px > 0 and mask.any():
        lab, nlab = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
        sizes = np.bincount(lab.ravel(), minlength=nlab + 1)
        keep = sizes >= min_blob_px
        keep[0] = False
        mask = keep[lab]
    if return_floor:
        return mask, plane
    return mask
