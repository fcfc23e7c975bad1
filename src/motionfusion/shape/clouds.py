"""Target clouds for the shape fit: the person's points from a depth image or a point-cloud file.

From a depth image (:func:`person_cloud`): back-projection (:func:`~motionfusion.sensors.depth_camera.depth_to_points`),
the floor removed by RANSAC (:func:`~motionfusion.sensors.depth.segment_foreground`, optional
background frame), flying pixels removed (a pixel needs 4 of its 8 neighbours on the same
surface, |Δz| < ``jump``), then the image is cut into depth-connected regions (neighbours
joined when |Δz| < ``jump``), regions wider than a person (walls) are dropped, and the rest are
joined into 3-D clusters (:func:`_cluster_3d`: 4 cm voxels closer than ``merge`` = 12 cm). The
person is the largest person-sized cluster (narrower than 1.6 m, taller than 0.8 m). Joining in
3-D matters in side views: the near arm reaches towards the camera in front of the torso and
hides a band of it, and the far leg is behind a depth jump, so the body falls into four or five
image regions up to 8 cm apart in 3-D; the largest one alone (a leg and the lower torso) lost
the head and upper torso (measured: the side views of K = 4 kept 1.33 of 1.70 m of the body,
seed 10). Pieces cut off by a hole (a hand) are kept when they lie within
0.25 m of the person's bounding box and not behind it.

From a point-cloud file (:func:`read_points_file`, through :mod:`motionfusion.io.pointcloud`):
points in the camera frame (x right, y down, z forward) by default, as PDT13's OBJ depth views
are, or already in a z-up world frame. :func:`person_from_points` removes the floor plane if
there is one and keeps the largest 5 cm-connected cluster. Depth images (16-bit PNG, raw,
``.npy``) are read by :func:`motionfusion.io.depth.read_depth`.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components

from ..errors import ParameterError
from ..sensors.depth import fit_plane_ransac, segment_foreground
from ..sensors.depth_camera import depth_to_points, look_at
from .fit import MIN_POINTS, View

__all__ = ["person_cloud", "person_from_points", "read_points_file", "level_camera_pose", "views_from_depth"]


def level_camera_pose():
    """Camera → world pose of a level camera at the origin looking along +x (world z up)."""
    return look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


def _neighbour_counts(z, jump):
    """Number of the 8 neighbours with |Δz| < jump (NaN neighbours never count)."""
    H, W = z.shape
    pad = np.pad(z, 1, constant_values=np.nan)
    cnt = np.zeros((H, W), dtype=np.int32)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            nb = pad[1 + di:1 + di + H, 1 + dj:1 + dj + W]
            with np.errstate(invalid="ignore"):
                cnt += (np.abs(nb - z) < jump)
    return cnt


def _cluster_3d(P, radius, voxel: float = 0.02):
    """Cluster label (N,) of points (N, 3): ``voxel``-sized cells whose representatives are closer
    than ``radius`` are joined (connected components of that graph)."""
    from scipy.spatial import cKDTree
    import scipy.sparse as sp

    key = np.floor(P / voxel).astype(np.int64)
    _, vox, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    C = P[vox]
    pairs = cKDTree(C).query_pairs(radius, output_type="ndarray")
    G = sp.csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(C.shape[0],) * 2)
    _, lab_v = connected_components(G, directed=False)
    return lab_v[inv.reshape(-1)]


def _components(z, mask, jump):
    """Label image of depth-connected regions of ``mask`` (4-neighbours with |Δz| < jump)."""
    H, W = z.shape
    idx = -np.ones((H, W), dtype=np.int64)
    n = int(mask.sum())
    idx[mask] = np.arange(n)
    rows, cols = [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        c0, c1 = max(0, -dj), W - max(0, dj)
        a = idx[0:H - di, c0:c1]
        b = idx[di:H, c0 + dj:c1 + dj]
        za = z[0:H - di, c0:c1]
        zb = z[di:H, c0 + dj:c1 + dj]
        with np.errstate(invalid="ignore"):
            ok = (a >= 0) & (b >= 0) & (np.abs(za - zb) < jump)
        rows.append(a[ok])
        cols.append(b[ok])
    import scipy.sparse as sp

    r = np.concatenate(rows)
    c = np.concatenate(cols)
    G = sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))
    _, lab = connected_components(G, directed=False)
    out = -np.ones((H, W), dtype=np.int64)
    out[mask] = lab
    return out


def person_cloud(depth, intrinsics, pose=None, *, rng=None, background=None, jump: float = 0.08,
                 floor: bool = True, floor_distance: float = 0.04, name: str = "", return_floor: bool = False,
                 merge: float = 0.12):
    """The person's points (N, 3) in the world frame (z up) from one depth image.

    Parameters
    ----------
    depth : (H, W) float
        Metres, NaN = no measurement.
    intrinsics : CameraIntrinsics
    pose : CameraPose, optional
        Camera → world; default :func:`level_camera_pose`.
    rng : numpy.random.Generator, optional
        For the floor RANSAC (default seeded 0).
    background : (H, W) float, optional
        Depth of the empty scene.
    jump : float
        Depth difference (m) that separates surfaces.
    floor : bool
        Remove the floor plane (RANSAC, normal within 20° of up) if one is found.
    floor_distance : float
        Points within this height (m) above the floor are removed.
    name : str
        For error messages.
    return_floor : bool
        Also return the floor as ``(normal, offset, floor_distance)`` (None if none was found).
    merge : float
        Image regions whose points come closer than this (m, in 3-D) belong to one object.

    Returns
    -------
    (N, 3) float array [, floor].

    Raises
    ------
    ParameterError
        No person-sized region with at least :data:`~motionfusion.shape.fit.MIN_POINTS` points.
    """
    z = np.asarray(depth, dtype=float)
    if z.shape != intrinsics.shape:
        raise ParameterError(f"{name or 'depth'}: image {z.shape} does not match the camera {intrinsics.shape}")
    pose = level_camera_pose() if pose is None else pose
    rng = np.random.default_rng(0) if rng is None else rng
    valid = np.isfinite(z)
    if valid.sum() < MIN_POINTS:
        raise ParameterError(f"{name or 'depth'}: only {int(valid.sum())} valid pixels; no person in the image")
    mask = valid
    plane = None
    if floor:
        try:
            mask, plane = segment_foreground(z, intrinsics, pose, background=background, floor="fit", rng=rng,
                                             floor_distance=floor_distance, ransac_threshold=0.03,
                                             return_floor=True)
        except ParameterError:
            mask = valid
    elif background is not None:
        mask = segment_foreground(z, intrinsics, pose, background=background)
    # flying pixels: need 4 of 8 neighbours on the same surface
    mask = mask & (_neighbour_counts(np.where(mask, z, np.nan), jump) >= 4)
    pts = depth_to_points(z, intrinsics, pose)
    lab = _components(z, mask, jump)
    # regions wider than a person (walls, the floor's far band) are background; the others are
    # joined by 3-D proximity: the body of a side view is several image regions
    labels, inv = np.unique(lab.reshape(-1), return_inverse=True)
    inv = inv.reshape(lab.shape)
    lo_r = np.full((labels.size, 3), np.inf)
    hi_r = np.full((labels.size, 3), -np.inf)
    fg = lab >= 0
    np.minimum.at(lo_r, inv[fg], pts[fg])
    np.maximum.at(hi_r, inv[fg], pts[fg])
    ext_r = hi_r - lo_r
    narrow = (labels >= 0) & (np.maximum(ext_r[:, 0], ext_r[:, 1]) < 1.6)
    cand = fg & narrow[inv]
    best = None
    if cand.any():
        group = _cluster_3d(pts[cand], merge, voxel=merge / 3)
        glab, gcnt = np.unique(group, return_counts=True)
        for G in glab[np.argsort(-gcnt)]:
            sel = group == G
            if sel.sum() < MIN_POINTS:
                break
            ext = np.ptp(pts[cand][sel], axis=0)
            if max(ext[0], ext[1]) < 1.6 and ext[2] > 0.8:
                best = np.zeros(lab.shape, bool)
                best[cand] = sel
                break
    if best is None:
        raise ParameterError(f"{name or 'depth'}: no person-sized region (≥ {MIN_POINTS} points, taller than "
                             "0.8 m, narrower than 1.6 m) after removing floor and background")
    keep = best
    P = pts[keep]
    lo, hi = P.min(axis=0) - 0.25, P.max(axis=0) + 0.25
    zmax = np.nanmax(z[keep]) + 0.1
    other = mask & ~keep
    Q = pts[other]
    near = np.all((Q >= lo) & (Q <= hi), axis=1) & (z[other] <= zmax)
    out = np.concatenate([P, Q[near]])
    if return_floor:
        return out, (None if plane is None else (np.asarray(plane[0], float), float(plane[1]), float(floor_distance)))
    return out


def person_from_points(points, *, up=(0.0, 0.0, 1.0), rng=None, radius: float = 0.05, name: str = "",
                       return_floor: bool = False):
    """The person in an unorganised world-frame (z up) cloud: the floor plane removed (if there is
    one), then the largest ``radius``-connected cluster that is person-sized (narrower than 1.6 m,
    taller than 0.8 m) — walls behind a gap are other clusters."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    if P.shape[0] < MIN_POINTS:
        raise ParameterError(f"{name or 'cloud'}: only {P.shape[0]} points (need {MIN_POINTS}); no person in it")
    rng = np.random.default_rng(0) if rng is None else rng
    floor = None
    try:
        n, d, inl = fit_plane_ransac(P, rng, threshold=0.03, normal_hint=up, max_angle_deg=25.0)
        # a floor is a large plane at the bottom of the cloud
        h = P @ n + d
        if inl.mean() > 0.1 and np.percentile(h, 5) > -0.05:
            P = P[h > 0.04]
            floor = (np.asarray(n, float), float(d), 0.04)
    except ParameterError:
        pass
    if P.shape[0] < MIN_POINTS:
        raise ParameterError(f"{name or 'cloud'}: only {P.shape[0]} points off the floor; no person in it")
    # cluster 2 cm voxels (a 640x480 view has ~300k points), then keep the largest person-sized cluster
    lab = _cluster_3d(P, radius)
    labels, counts = np.unique(lab, return_counts=True)
    for L in labels[np.argsort(-counts)]:
        out = P[lab == L]
        if out.shape[0] < MIN_POINTS:
            break
        ext = np.ptp(out, axis=0)
        if max(ext[0], ext[1]) < 1.6 and ext[2] > 0.8:
            return (out, floor) if return_floor else out
    raise ParameterError(f"{name or 'cloud'}: no person-sized cluster (≥ {MIN_POINTS} points, taller than 0.8 m, "
                         "narrower than 1.6 m)")


# ------------------------------------------------------------------------------------ files
def read_points_file(path, *, unit: float = 1.0, frame: str = "camera") -> np.ndarray:
    """Points (N, 3) of a PLY/OBJ cloud (:func:`motionfusion.io.pointcloud.read_point_cloud`) in the
    fit's world frame: ``frame="camera"`` (x right, y down, z forward) is turned by
    :func:`level_camera_pose`; ``"world"`` (z up) is taken as it is."""
    from ..io.pointcloud import read_point_cloud

    P = read_point_cloud(path, unit=unit).points
    if frame == "camera":
        return level_camera_pose().camera_to_world(P)
    if frame != "world":
        raise ParameterError(f"frame must be 'camera' or 'world', got {frame!r}")
    return P


def views_from_depth(depth, intrinsics, pose, facings, *, names=None, background=None, seed: int = 0):
    """One :class:`~motionfusion.shape.fit.View` per depth image (K, H, W), segmented by :func:`person_cloud`."""
    pose = level_camera_pose() if pose is None else pose
    rng = np.random.default_rng(seed)
    names = names or [f"view{k}" for k in range(len(depth))]
    out = []
    for k, d in enumerate(depth):
        P, fl = person_cloud(d, intrinsics, pose, rng=rng, background=background, name=names[k], return_floor=True)
        out.append(View(P, pose.t, facing=float(facings[k]), name=names[k], meta={"floor": fl}))
    return out

