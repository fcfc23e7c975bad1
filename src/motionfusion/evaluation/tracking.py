"""Measuring depth trackers (thesis §5.3.2): joint error with local offset normalization, surface error.

**Joint tracking error.** 20 semantic joints (:data:`SEMANTIC_JOINTS`: lower, middle and upper
back, head, shoulders, elbows, wrists, hands, hips, knees, ankles, feet) are taken from the
tracker's skeleton and from the ground truth's — by bone name (ASF names, or the CMU rig names
through the body model's rig table), the joint being the bone's head. Because two skeletons put
"the elbow" at slightly different places even in the same pose, the thesis normalizes an offset:
for every joint j the average *local* displacement

    o_j = mean_t R_j(t)ᵀ (p̂_j(t) − p_j(t))

(R_j the ground-truth bone's world rotation, i.e. its local frame) is subtracted,
p̃_j(t) = p̂_j(t) − R_j(t) o_j, before the error ‖p̃_j − p_j‖ is measured. With the same skeleton
on both sides (a synthetic recording and a tracker using the same body model) ``normalize=False``
gives the raw error. Failed frames (NaN poses) are left out and counted.

**Surface tracking error.** Per frame, a distance map: for every foreground point of the depth
image the distance to the closest point on the tracked mesh (exact point-to-triangle distance over
the triangles around the 8 nearest vertices, :func:`motionfusion.tracking._tracking_kernels.point_mesh_distance`);
its 97 % quantile is the frame's surface error (the thesis found the maximum too noisy,
the 97 % quantile a good compromise).

Examples
--------
>>> import numpy as np
>>> from motionfusion.evaluation.tracking import joint_errors
>>> rng = np.random.default_rng(0)
>>> truth = rng.normal(size=(50, 3, 3)); q = np.tile([1.0, 0, 0, 0], (50, 3, 1))
>>> tracked = truth + [0.02, 0.0, 0.0]           # a constant 2 cm offset of every joint ...
>>> float(np.nanmean(joint_errors(tracked, truth, q, normalize=False))) > 0.019
True
>>> float(np.nanmax(joint_errors(tracked, truth, q)))     # ... is removed by the normalization
0.0
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError

__all__ = ["SEMANTIC_JOINTS", "semantic_joints", "joint_errors", "local_offsets", "surface_errors",
           "evaluate_tracking", "foreground_points"]

#: (semantic name, ASF bone whose head is the joint)
SEMANTIC_JOINTS = (
    ("lower_back", "lowerback"), ("mid_back", "upperback"), ("upper_back", "thorax"), ("head", "head"),
    ("lshoulder", "lhumerus"), ("rshoulder", "rhumerus"), ("lelbow", "lradius"), ("relbow", "rradius"),
    ("lwrist", "lwrist"), ("rwrist", "rwrist"), ("lhand", "lhand"), ("rhand", "rhand"),
    ("lhip", "lfemur"), ("rhip", "rfemur"), ("lknee", "ltibia"), ("rknee", "rtibia"),
    ("lankle", "lfoot"), ("rankle", "rfoot"), ("lfoot", "ltoes"), ("rfoot", "rtoes"),
)


def _bone_lookup(names):
    from ..body.build import RIG_TO_ASF

    asf_to = {}
    for i, n in enumerate(names):
        asf_to.setdefault(n, i)
        if n in RIG_TO_ASF:
            asf_to.setdefault(RIG_TO_ASF[n], i)
    return asf_to


def semantic_joints(bone_names, positions, rotations=None):
    """Semantic joints of a skeleton's joint positions (N, B, 3) [and rotations (N, B, 4)].

    Parameters
    ----------
    bone_names : sequence of str, shape (B,)
        The skeleton's bones (ASF names, or the CMU rig names of the body model).
    positions : array_like, shape (N, B, 3)
        Joint positions (m).
    rotations : array_like, shape (N, B, 4), optional
        Bone world rotations.

    Returns
    -------
    names : list of str
        The J semantic joints the skeleton has, in :data:`SEMANTIC_JOINTS` order.
    positions : ndarray, shape (N, J, 3)
    rotations : ndarray, shape (N, J, 4) or None

    Raises
    ------
    ParameterError
        The skeleton has none of the semantic joints.

    Examples
    --------
    >>> names, P, Q = semantic_joints(["root", "lowerback", "head", "lfemur", "xyz"], np.zeros((2, 5, 3)))
    >>> names, P.shape, Q
    (['lower_back', 'head', 'lhip'], (2, 3, 3), None)
    """
    look = _bone_lookup(list(bone_names))
    pick = [(s, look[a]) for s, a in SEMANTIC_JOINTS if a in look]
    if not pick:
        raise ParameterError(f"no semantic joints among the bones {', '.join(bone_names)}")
    idx = [i for _, i in pick]
    P = np.asarray(positions, float)[:, idx]
    Q = None if rotations is None else np.asarray(rotations, float)[:, idx]
    return [s for s, _ in pick], P, Q


def local_offsets(tracked, truth, truth_q) -> np.ndarray:
    """o_j = mean_t R_j(t)ᵀ (p̂_j(t) − p_j(t)) over the frames where both are finite, (J, 3).

    Parameters
    ----------
    tracked : array_like, shape (N, J, 3)
        Tracked joint positions p̂ (m; NaN for failed frames).
    truth : array_like, shape (N, J, 3)
        Ground-truth joint positions p.
    truth_q : array_like, shape (N, J, 4)
        Ground-truth bone world rotations R_j(t).

    Returns
    -------
    offsets : ndarray, shape (J, 3)
        The mean displacement in each ground-truth bone's local frame (m).

    Examples
    --------
    A 2 cm offset along world +y on bones turned 90° about z is +x in their frame:

    >>> from motionfusion import rotations as rot
    >>> truth, q = np.zeros((3, 1, 3)), np.tile(rot.from_axis_angle([0, 0, 1], np.pi / 2), (3, 1, 1))
    >>> np.round(local_offsets(truth + [0.0, 0.02, 0.0], truth, q), 6).tolist()
    [[0.02, 0.0, 0.0]]
    """
    d = np.asarray(tracked, float) - np.asarray(truth, float)
    loc = rot.rotate(rot.conjugate(np.asarray(truth_q, float)), d)
    return np.nanmean(np.where(np.isfinite(loc), loc, np.nan), axis=0)


def joint_errors(tracked, truth, truth_q=None, *, normalize: bool = True) -> np.ndarray:
    """Per-frame, per-joint errors (N, J) in metres (NaN where either side is missing).

    Parameters
    ----------
    tracked : array_like, shape (N, J, 3)
        Tracked joint positions (m).
    truth : array_like, shape (N, J, 3)
        Ground-truth joint positions.
    truth_q : array_like, shape (N, J, 4), optional
        The ground-truth bones' world rotations (needed for ``normalize``).
    normalize : bool, keyword-only
        Subtract the local offsets o_j first (§5.3.2, :func:`local_offsets`).

    Returns
    -------
    errors : ndarray, shape (N, J)
        ‖p̃_j − p_j‖ in metres.

    Raises
    ------
    ParameterError
        Shapes differ, or ``normalize`` without ``truth_q``.

    Examples
    --------
    >>> truth, q = np.zeros((2, 1, 3)), np.tile([1.0, 0, 0, 0], (2, 1, 1))
    >>> tracked = truth + np.array([[[0.01, 0, 0]], [[0.03, 0, 0]]])      # 1 and 3 cm off, 2 cm on average
    >>> joint_errors(tracked, truth, normalize=False).round(6).tolist(), joint_errors(tracked, truth, q).round(6).tolist()
    ([[0.01], [0.03]], [[0.01], [0.01]])
    """
    P = np.asarray(tracked, float)
    T = np.asarray(truth, float)
    if P.shape != T.shape:
        raise ParameterError(f"tracked joints {P.shape} and truth {T.shape} differ in shape")
    if normalize:
        if truth_q is None:
            raise ParameterError("joint_errors: normalize=True needs the truth's bone rotations")
        o = local_offsets(P, T, truth_q)
        P = P - rot.rotate(np.asarray(truth_q, float), np.broadcast_to(o, P.shape))
    return np.linalg.norm(P - T, axis=-1)


def foreground_points(depth, intrinsics, pose, *, floor_distance: float = 0.04, rng=None, plane=None):
    """World points (M, 3) of the foreground of one frame (measured, above the floor plane) and the plane.

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth in metres, NaN = none.
    intrinsics : CameraIntrinsics
    pose : CameraPose
        Camera → world.
    floor_distance : float, keyword-only
        Points closer to the floor plane are removed (m).
    rng : numpy.random.Generator, optional, keyword-only
        For the RANSAC floor fit.
    plane : (ndarray, float) or False, optional, keyword-only
        A floor plane from an earlier frame (False: none in view); default: fit one (needs > 500
        points and a pose).

    Returns
    -------
    points : ndarray, shape (M, 3)
        World points (m).
    plane : (ndarray, float), False or None
        The floor plane used (normal, offset), False if none was found.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body, intr, cam = load(), preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8])
    >>> z = render_visibility(body, None, np.zeros(body.n_channels), intr, cam).depth   # a body, no floor
    >>> pts, plane = foreground_points(z, intr, cam)
    >>> len(pts) == int(np.isfinite(z).sum()), plane
    (True, False)
    """
    from ..sensors.depth import depth_to_points, fit_plane_ransac, plane_distance

    pts = depth_to_points(depth, intrinsics, pose, flat=True)
    if plane is None and len(pts) > 500 and pose is not None:
        try:
            n, d, inl = fit_plane_ransac(pts, rng or np.random.default_rng(0), threshold=0.03,
                                         normal_hint=[0.0, 0.0, 1.0], max_angle_deg=20.0)
            plane = (n, d) if inl.sum() > 0.05 * len(pts) else False
        except ParameterError:
            plane = False
    if plane is not None and plane is not False:
        pts = pts[plane_distance(pts, plane) > floor_distance]
    return pts, plane


def surface_errors(points_per_frame, vertices, faces, *, quantile: float = 0.97, k: int = 8):
    """Surface error per frame: the ``quantile`` of the distances of the foreground points to the mesh.

    Parameters
    ----------
    points_per_frame : sequence of ndarray, shape (M_t, 3)
        Foreground points of each frame (m).
    vertices : array_like, shape (N, P, 3)
        The tracked mesh per frame (a frame with NaN vertices gives NaN).
    faces : array_like of int, shape (F, 3)
    quantile : float, keyword-only
        The quantile of the distance map (thesis: 97 %).
    k : int, keyword-only
        Nearest vertices whose triangles are searched.

    Returns
    -------
    errors : ndarray, shape (N,)
        Metres; NaN for frames without points or mesh.

    Examples
    --------
    The body's points against its own mesh, and against the mesh lifted by 2 cm:

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body, intr, cam = load(), preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8])
    >>> V = body.pose(None, np.zeros(body.n_channels)).vertices
    >>> pts = foreground_points(render_visibility(body, None, np.zeros(body.n_channels), intr, cam, vertices=V).depth,
    ...                         intr, cam)[0]
    >>> e = surface_errors([pts, pts, np.zeros((0, 3))], np.stack([V, V + [0, 0, 0.02], V]), body.decimated.faces)
    >>> bool(e[0] < 1e-9), bool(0.005 < e[1] <= 0.02), bool(np.isnan(e[2]))
    (True, True, True)
    """
    from scipy.spatial import cKDTree

    from ..tracking._tracking_kernels import point_mesh_distance

    faces = np.asarray(faces, np.int64)
    P = int(np.asarray(vertices).shape[1])
    order = np.argsort(faces.ravel(), kind="stable")
    vf_idx = (order // 3).astype(np.int64)
    vf_ptr = np.searchsorted(faces.ravel()[order], np.arange(P + 1)).astype(np.int64)
    out = np.full(len(points_per_frame), np.nan)
    for n, pts in enumerate(points_per_frame):
        V = np.asarray(vertices[n], float)
        if len(pts) == 0 or not np.all(np.isfinite(V)):
            continue
        _, nn = cKDTree(V).query(pts, k=k)
        d = point_mesh_distance(np.ascontiguousarray(pts, float), np.ascontiguousarray(nn, np.int64), V, faces,
                                vf_ptr, vf_idx)
        out[n] = np.quantile(d, quantile)
    return out


def evaluate_tracking(track, truth_joints, truth_q, truth_bone_names, *, body=None, depth=None,
                      normalize: bool | None = None, progress=False) -> dict:
    """Joint and surface errors of a :class:`~motionfusion.tracking.tracker.TrackResult`.

    Parameters
    ----------
    track : TrackResult
    truth_joints : array_like, shape (N, B', 3)
        Ground-truth joint positions at the track's frames (world frame, m).
    truth_q : array_like, shape (N, B', 4)
        Ground-truth bone world rotations.
    truth_bone_names : sequence of str, shape (B',)
        Bone names of the truth skeleton.
    body : BodyModel, optional, keyword-only
        Needed (with ``depth``) for the surface error: the tracked mesh.
    depth : DepthSequence, optional, keyword-only
        The tracked depth frames (the foreground points of the distance maps).
    normalize : bool, optional, keyword-only
        Local offset normalization; default: on unless the truth skeleton is the tracker's
        (same bone names and count).
    progress : bool or callable, keyword-only
        Progress over the distance maps.

    Returns
    -------
    figures : dict
        ``joint_error_mm`` (mean over joints and tracked frames), ``per_joint_mm`` {joint: mm},
        ``surface_error_q97_mm`` (mean over frames, NaN without depth), ``frames``,
        ``failed_frames``, ``lost_frames``, ``normalized``, and per-frame lists
        ``joint_error_per_frame_mm``, ``surface_error_per_frame_mm``, ``winner``; also ``joints``
        (the semantic joints compared), ``winner_counts`` and ``rate``.

    Raises
    ------
    ParameterError
        The truth has fewer frames than the track.

    Examples
    --------
    A track of the body's standard pose 1 cm off along x, against the truth on the same skeleton:

    >>> from motionfusion.body import load
    >>> from motionfusion.tracking.tracker import TrackResult
    >>> body, N, z = load(), 2, np.zeros(2)
    >>> Q, P = body.skeleton().forward_kinematics(np.zeros((N, body.n_channels)))
    >>> tr = TrackResult(np.zeros((N, body.n_channels)), P + [0.01, 0, 0], z, z, z, np.array([2, 1], np.int8),
    ...                  np.ones((N, 5)), np.full((N, 5), -2, np.int8), np.zeros((N, 5, 2)), np.zeros((N, 5, 3)), z,
    ...                  z > 1, z > 1, z.astype(int), body.channel_names, body.bone_names, np.zeros(body.n_shape), 30.0)
    >>> r = evaluate_tracking(tr, P, Q, body.bone_names)
    >>> r["joint_error_mm"], r["normalized"], len(r["joints"]), r["winner_counts"]["database"]
    (10.0, False, 20, 1)
    >>> evaluate_tracking(tr, P, Q, body.bone_names, normalize=True)["joint_error_mm"]   # a constant offset
    0.0
    """
    from ..progress import track as _progress
    from ..tracking.tracker import WINNERS

    N = track.n_frames
    TJ = np.asarray(truth_joints, float)
    if TJ.shape[0] < N:
        raise ParameterError(f"the truth has {TJ.shape[0]} frames, the track {N}")
    TJ, TQ = TJ[:N], np.asarray(truth_q, float)[:N]
    names_t, Pt, Qt = semantic_joints(truth_bone_names, TJ, TQ)
    names_k, Pk, _ = semantic_joints(track.bone_names, track.joints)
    common = [n for n in names_k if n in names_t]
    it, ik = [names_t.index(n) for n in common], [names_k.index(n) for n in common]
    if normalize is None:
        normalize = list(truth_bone_names) != list(track.bone_names)
    err = joint_errors(Pk[:, ik], Pt[:, it], Qt[:, it], normalize=normalize)
    ok = ~np.asarray(track.failed, bool) & np.all(np.isfinite(err), axis=1)
    per_joint = {n: round(float(np.mean(err[ok, j]) * 1000), 2) if ok.any() else float("nan")
                 for j, n in enumerate(common)}
    per_frame = np.where(ok, np.nanmean(err, axis=1), np.nan) * 1000
    surf = np.full(N, np.nan)
    if body is not None and depth is not None:
        V = body.pose(track.phi, np.where(np.isfinite(track.channels), track.channels, 0.0)).vertices
        V[~ok] = np.nan
        pts, plane = [], None
        rng = np.random.default_rng(0)
        for n in _progress(range(N), progress=progress, total=N, desc="distance maps"):
            p, plane = foreground_points(depth.frame(n), depth.intrinsics, depth.pose, rng=rng, plane=plane)
            pts.append(p)
        surf = surface_errors(pts, V, body.decimated.faces) * 1000
    return {
        "joint_error_mm": round(float(np.mean(err[ok]) * 1000), 2) if ok.any() else float("nan"),
        "per_joint_mm": per_joint,
        "surface_error_q97_mm": round(float(np.nanmean(surf)), 2) if np.isfinite(surf).any() else float("nan"),
        "frames": int(N),
        "failed_frames": int(np.sum(track.failed)),
        "lost_frames": int(np.sum(track.lost)),
        "normalized": bool(normalize),
        "joints": common,
        "winner_counts": {w: int(np.sum(np.asarray(track.winner) == i)) for i, w in enumerate(WINNERS)},
        "joint_error_per_frame_mm": [None if not np.isfinite(v) else round(float(v), 2) for v in per_frame],
        "surface_error_per_frame_mm": [None if not np.isfinite(v) else round(float(v), 2) for v in surf],
        "winner": [WINNERS[int(w)] for w in track.winner],
        "rate": float(track.rate),
    }
