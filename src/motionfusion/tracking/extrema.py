"""Geodesic extrema of a depth frame (Plagemann et al. 2010, Baak et al. 2011; thesis §5.1, §6.4).

Per frame:

1. **Grid**: the foreground depth (a mask from :func:`motionfusion.sensors.depth.segment_foreground`
   or any other) is averaged over s×s pixel blocks (``s = width // grid_width``; 320×240 → 160×120
   at the default) and the block centres are back-projected to world points.
2. **Graph**: 8-neighbour edges between grid points, weighted by their 3-D distance and cut where
   it exceeds ``max_edge`` (a depth jump: a hand in front of the torso is not connected to it).
3. **Iterated Dijkstra** (Baak 2011): from the grid point nearest the centroid of the largest blob,
   geodesic distances to every node; unreached components (the hand in front of the torso) are
   bridged to the reached graph by their shortest 3-D jump if it is below ``bridge_max``.
   The farthest node is the first extremum; it becomes a new source at distance 0, the next
   farthest node is the second extremum, and so on. The first five are expected at the head,
   the hands and the feet.
4. **Labels** (:func:`label_extrema`): head, lhand, rhand, lfoot, rfoot from the body frame of the
   torso (front direction from the horizontal principal axes of the points within a geodesic
   ball around the centre, see :func:`estimate_heading`) — feet low, head above the centre and
   near the torso axis, left/right by the side of the body — or, while tracking, by assignment
   to the end effectors of the predicted pose. Extrema geodesically close to the centre (elbows
   against the body) or on the image border (a body cut off by the field of view) get no label.

Why our own Dijkstra: ``scipy.sparse.csgraph.dijkstra`` needs the graph as a sparse matrix
(building it costs more than the search on 2,000 nodes) and cannot resume from an existing
distance field, which the iterated search does five times per frame; the numba kernel
(:mod:`._tracking_kernels`) does the whole frame in well under a millisecond
(``benchmarks/bench_tracking.py`` measures both).

Examples
--------
>>> import numpy as np
>>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240, look_at
>>> from motionfusion.tracking.extrema import geodesic_extrema
>>> z = np.full((240, 320), np.nan)
>>> z[60:200, 150:170] = 2.0          # a vertical bar ...
>>> z[100:110, 80:240] = 2.0          # ... crossed by a horizontal one
>>> ex = geodesic_extrema(z, KINECT_V1_320x240, look_at([0, -2, 1], [0, 0, 1]))
>>> [(int(u), int(v)) for u, v in ex.pixels[:4]]       # the four bar ends come first
[(81, 101), (239, 101), (151, 199), (151, 61)]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy import ndimage

from ..errors import ParameterError
from ..sensors.depth_camera import CameraIntrinsics, as_pose
from . import _tracking_kernels as K

__all__ = ["LABELS", "ExtremaOptions", "Extrema", "FrameGrid", "frame_grid", "geodesic_extrema", "label_extrema",
           "estimate_heading"]

#: the five end effectors, in feature order
LABELS = ("head", "lhand", "rhand", "lfoot", "rfoot")


class ExtremaOptions(NamedTuple):
    """Options of :func:`geodesic_extrema` (lengths in metres).

    Parameters
    ----------
    grid_width : int
        The depth is averaged over blocks down to about this many columns (default 160).
    max_edge : float
        Longest graph edge in metres (longer: a depth jump, no edge).
    bridge_max : float
        Unreached components closer than this to the graph are joined to it (m).
    min_component : int
        Blobs / components with fewer grid nodes are noise.
    n_extrema : int
        Extrema to find at most (the first five are the classic ones) …
    max_extrema : int
        … stopping when this many lie off the image border.
    min_geodesic : float
        An extremum geodesically nearer the centre is not a limb end (m).
    border_px : int
        Extrema this close (full-resolution pixels) to the image border are "cut".
    torso_radius : float
        Geodesic ball around the centre used for the heading (m).

    Examples
    --------
    >>> ExtremaOptions(grid_width=80).grid_width, ExtremaOptions().max_edge
    (80, 0.08)
    """

    grid_width: int = 160  #: the depth is averaged over blocks down to about this many columns
    max_edge: float = 0.08  #: longest graph edge (longer: a depth jump, no edge)
    bridge_max: float = 0.35  #: unreached components closer than this to the graph are joined to it
    min_component: int = 6  #: blobs / components with fewer grid nodes are noise
    n_extrema: int = 8  #: extrema to find at most (the first five are the classic ones) ...
    max_extrema: int = 7  #: ... stopping when this many lie off the image border
    min_geodesic: float = 0.25  #: an extremum geodesically nearer the centre is not a limb end
    border_px: int = 2  #: extrema this close (full-resolution pixels) to the image border are "cut"
    torso_radius: float = 0.3  #: geodesic ball around the centre used for the heading


@dataclass
class FrameGrid:
    """The downsampled foreground of one frame: grid points and the geodesic field (:func:`frame_grid`).

    Parameters
    ----------
    points : ndarray, shape (h*w, 3)
        World points of the grid nodes (m), NaN where invalid.
    valid : ndarray of bool, shape (h*w,)
        In the person (reached from the centre).
    dist_centre : ndarray, shape (h*w,)
        Geodesic distance from the centre (m), inf where unreached.
    width, height : int
        Grid size w, h.
    step : int
        Block size s in full-resolution pixels.
    centre : ndarray, shape (3,)
        Centroid of the person's grid points.
    source : int
        The node the geodesic field starts from.
    depth : ndarray, shape (h*w,), optional
        Block-mean depth of the person's nodes (m), NaN elsewhere.

    Examples
    --------
    >>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240 as intr, look_at
    >>> z = np.full((240, 320), np.nan); z[60:200, 150:170] = 2.0; z[100:110, 80:240] = 2.0   # a cross
    >>> cam = look_at([0, -2, 1], [0, 0, 1])                   # 2 m away on the −y side
    >>> g = frame_grid(z, intr, cam)
    >>> g.width, g.height, g.step, int(g.valid.sum()), round(float(g.centre[1]), 1)   # 4200 px / 2², at y = 0
    (160, 120, 2, 1050, 0.0)
    """

    points: np.ndarray  # (h*w, 3) world points, NaN where invalid
    valid: np.ndarray  # (h*w,) bool: in the person (reached from the centre)
    dist_centre: np.ndarray  # (h*w,) geodesic distance from the centre, inf where unreached
    width: int
    height: int
    step: int
    centre: np.ndarray  # (3,) centroid of the person's grid points
    source: int = -1
    depth: np.ndarray | None = None  # (h*w,) block-mean depth of the person's nodes [m], NaN elsewhere


@dataclass
class Extrema:
    """Geodesic extrema of one frame, in order of discovery (:func:`geodesic_extrema`).

    Parameters
    ----------
    points : ndarray, shape (M, 3)
        World points (m).
    pixels : ndarray, shape (M, 2)
        Full-resolution image coordinates (u, v) of the block centres.
    geodesic : ndarray, shape (M,)
        Distance from the centre along the body (m).
    border : ndarray of bool, shape (M,)
        On the image border.
    labels : list of str
        One of :data:`LABELS` or "" per extremum.
    centre : ndarray, shape (3,)
        Centroid of the person.
    n_nodes : int
        Grid nodes in the person.
    grid : FrameGrid, optional
        The grid they were found on.
    cut_bottom : bool
        The person runs out of the bottom of the image.

    Examples
    --------
    >>> ex = Extrema(np.array([[0.0, 0, 1.7]]), np.array([[160.0, 20.0]]), np.array([0.8]), np.array([False]),
    ...              ["head"])
    >>> ex.labelled()["head"].tolist(), ex.to_json()[0]["label"]
    ([0.0, 0.0, 1.7], 'head')
    """

    points: np.ndarray
    pixels: np.ndarray
    geodesic: np.ndarray
    border: np.ndarray
    labels: list = field(default_factory=list)
    centre: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    n_nodes: int = 0
    grid: FrameGrid | None = None
    cut_bottom: bool = False  # the person runs out of the bottom of the image

    def labelled(self) -> dict:
        """{label: (3,) point} of the labelled extrema."""
        return {lb: self.points[i] for i, lb in enumerate(self.labels) if lb}

    def to_json(self) -> list[dict]:
        """One dict per extremum (label, pixel, world point, geodesic distance, border), rounded."""
        return [{"label": lb or None, "u": round(float(self.pixels[i, 0]), 1), "v": round(float(self.pixels[i, 1]), 1),
                 "xyz": [round(float(x), 4) for x in self.points[i]], "geodesic_m": round(float(self.geodesic[i]), 4),
                 "border": bool(self.border[i])} for i, lb in enumerate(self.labels)]


def _empty(grid=None) -> Extrema:
    return Extrema(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), [], np.full(3, np.nan), 0, grid)


def frame_grid(depth, intrinsics: CameraIntrinsics, pose=None, mask=None, *,
               options: ExtremaOptions = ExtremaOptions()) -> FrameGrid | None:
    """Downsampled foreground grid with the geodesic distance from its centre (steps 1–3).

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth in metres, NaN = none.
    intrinsics : CameraIntrinsics
        Of shape (H, W).
    pose : CameraPose, optional
        Camera → world (default: points in the camera frame).
    mask : array_like of bool, shape (H, W), optional
        Foreground (default every measured pixel).
    options : ExtremaOptions, keyword-only

    Returns
    -------
    grid : FrameGrid or None
        None if the frame holds no blob of ``min_component`` nodes (no person).

    Raises
    ------
    ParameterError
        ``depth`` does not match the camera.

    Examples
    --------
    A bar 140 px tall at 2 m (f = 290 px: 0.97 m) reaches about half its length from its centre:

    >>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240 as intr, look_at
    >>> z = np.full((240, 320), np.nan); z[60:200, 150:170] = 2.0
    >>> g = frame_grid(z, intr, look_at([0, -2, 1], [0, 0, 1]))
    >>> int(g.valid.sum()), round(float(g.dist_centre[g.valid].max()), 2)    # 2800 px / 2²
    (700, 0.51)
    >>> frame_grid(np.full((240, 320), np.nan), intr) is None                  # no person
    True
    """
    z = np.asarray(depth, dtype=float)
    if z.shape != intrinsics.shape:
        raise ParameterError(f"depth {z.shape} does not match the camera {intrinsics.shape}")
    m = np.isfinite(z) if mask is None else (np.asarray(mask, bool) & np.isfinite(z))
    H, W = z.shape
    s = max(1, int(round(W / float(options.grid_width))))
    Z = K.block_mean_depth(z, m, s)
    h, w = Z.shape
    ok2 = np.isfinite(Z)
    if ok2.sum() < options.min_component:
        return None
    lab, n = ndimage.label(ok2, structure=np.ones((3, 3), bool))
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    big = int(np.argmax(sizes))
    if sizes[big] < options.min_component:
        return None
    keep = sizes >= options.min_component
    keep[0] = False
    valid2 = keep[lab]
    P = np.full((h * w, 3), np.nan)
    flat = np.flatnonzero(valid2)
    gi, gj = flat // w, flat % w
    zz = Z.ravel()[flat]
    pc = np.stack([((gj + 0.5) * s - intrinsics.cx) / intrinsics.fx * zz,
                   ((gi + 0.5) * s - intrinsics.cy) / intrinsics.fy * zz, zz], axis=1)
    pose = as_pose(pose)
    P[flat] = pose.camera_to_world(pc) if pose is not None else pc
    valid = valid2.ravel()
    in_big = (lab == big).ravel()
    c = np.mean(P[in_big], axis=0)
    cand = np.flatnonzero(in_big)
    src = int(cand[np.argmin(np.sum((P[cand] - c) ** 2, axis=1))])
    dist = np.full(h * w, np.inf)
    Pc = np.ascontiguousarray(np.nan_to_num(P))
    K.grid_dijkstra(Pc, valid, dist, w, np.array([src], np.int64), np.zeros(1), options.max_edge)
    K.bridge_components(Pc, valid, dist, w, options.max_edge, options.bridge_max, options.min_component)
    reached = np.isfinite(dist)
    centre = np.mean(P[reached], axis=0)
    return FrameGrid(P, reached, dist, w, h, s, centre, src, np.where(reached, Z.ravel(), np.nan))


def geodesic_extrema(depth, intrinsics: CameraIntrinsics, pose=None, mask=None, *,
                     options: ExtremaOptions = ExtremaOptions(), grid: FrameGrid | None = None,
                     label: bool = True, heading=None, predicted: dict | None = None) -> Extrema:
    """The first ``options.n_extrema`` geodesic extrema of a depth frame (Baak et al. 2011).

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth in metres, NaN = none.
    intrinsics : CameraIntrinsics
    pose : CameraPose, optional
        Camera → world; points are returned in the world frame (z up). Without a pose the
        camera frame is used and labelling takes −y as up.
    mask : array_like of bool, shape (H, W), optional
        Foreground (default: every measured pixel).
    options : ExtremaOptions, keyword-only
    grid : FrameGrid, optional, keyword-only
        A grid already computed by :func:`frame_grid` for this frame.
    label : bool, keyword-only
        Label the extrema (:func:`label_extrema`).
    heading : array_like, shape (3,), optional, keyword-only
        Known front direction of the body (else :func:`estimate_heading`).
    predicted : dict, optional, keyword-only
        {label: (3,) point} of the end effectors of a predicted pose, for labelling by assignment.

    Returns
    -------
    extrema : Extrema
        Empty (no points) if the frame holds no person.

    Examples
    --------
    The rendered body model in its A-pose: hands, feet and head come first.

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body, intr = load(), preset("kinect_v1_320x240")
    >>> cam = look_at([3.0, 0.0, 1.0], [0.0, 0.0, 0.95])        # 3 m in front (the body faces +x)
    >>> z = render_visibility(body, None, np.zeros(body.n_channels), intr, cam).depth   # A-pose, metres
    >>> ex = geodesic_extrema(z, intr, cam)
    >>> ex.labels[:5], np.round(ex.points[4], 1).tolist()                  # the head at 1.7 m
    (['lhand', 'rhand', 'lfoot', 'rfoot', 'head'], [0.1, 0.0, 1.7])
    """
    if grid is None:
        grid = frame_grid(depth, intrinsics, pose, mask, options=options)
    if grid is None:
        return _empty()
    P, valid, w = grid.points, grid.valid, grid.width
    dist = grid.dist_centre.copy()
    Pc = np.ascontiguousarray(np.nan_to_num(P))
    H, W = intrinsics.shape
    s = grid.step
    b = options.border_px + 0.5 * s
    idx = []
    inner = 0
    for _ in range(int(max(options.max_extrema, options.n_extrema))):
        d = np.where(valid, dist, -1.0)
        e = int(np.argmax(d))
        if not d[e] > 0:
            break
        idx.append(e)
        u, v = (e % w) * s + 0.5 * s, (e // w) * s + 0.5 * s
        inner += not (u < b or u > W - b or v < b or v > H - b)
        K.grid_dijkstra(Pc, valid, dist, w, np.array([e], np.int64), np.zeros(1), options.max_edge)
        if inner >= options.max_extrema:
            break
    idx = np.asarray(idx, dtype=np.int64)
    if idx.size == 0:
        return _empty(grid)
    gi, gj = idx // w, idx % w
    pix = np.stack([gj * s + 0.5 * s, gi * s + 0.5 * s], axis=1)
    border = (pix[:, 0] < b) | (pix[:, 0] > W - b) | (pix[:, 1] < b) | (pix[:, 1] > H - b)
    bottom = valid.reshape(grid.height, grid.width)[-1]
    ex = Extrema(P[idx].copy(), pix, grid.dist_centre[idx].copy(), border, [""] * len(idx), grid.centre.copy(),
                 int(valid.sum()), grid, bool(bottom.sum() > max(3, 0.05 * grid.width)))
    if label:
        up = np.array([0.0, 0.0, 1.0]) if as_pose(pose) is not None else np.array([0.0, -1.0, 0.0])
        cam = as_pose(pose).t if as_pose(pose) is not None else np.zeros(3)
        f = heading if heading is not None else estimate_heading(grid, cam, up=up, options=options)
        ex.labels = label_extrema(ex, f, up=up, options=options, predicted=predicted)
    return ex


def estimate_heading(grid: FrameGrid, camera_centre, *, up=(0.0, 0.0, 1.0), previous=None,
                     options: ExtremaOptions = ExtremaOptions()) -> np.ndarray:
    """Front direction (3,) of the body, horizontal unit vector.

    The left–right axis is the major horizontal principal axis of the grid points within
    ``torso_radius`` (geodesic) of the centre — the shoulders and hips are wider than the body is
    deep; the front is perpendicular to it, pointing to the camera, or, with ``previous`` (a
    front direction), to the side nearer the previous one (a person turning away keeps a
    consistent front while tracked).

    Parameters
    ----------
    grid : FrameGrid
    camera_centre : array_like, shape (3,)
        The camera's position in the grid's frame.
    up : array_like, shape (3,)
        The up direction (world z; −y in the camera frame).
    previous : array_like, shape (3,), optional, keyword-only
        The previous frame's front.
    options : ExtremaOptions, keyword-only
        ``torso_radius`` is used.

    Returns
    -------
    front : ndarray, shape (3,)
        Horizontal unit vector.

    Examples
    --------
    >>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240 as intr, look_at
    >>> z = np.full((240, 320), np.nan); z[60:200, 150:170] = 2.0; z[100:110, 80:240] = 2.0   # a cross
    >>> cam = look_at([0, -2, 1], [0, 0, 1])                   # 2 m away on the −y side
    >>> f = estimate_heading(frame_grid(z, intr, cam), cam.t)    # the wide bar is "the shoulders"
    >>> round(float(f[1]), 3), round(float(abs(f[0]) + abs(f[2])), 3)      # so the front faces the camera
    (-1.0, 0.0)
    """
    up = np.asarray(up, float) / np.linalg.norm(up)
    sel = grid.valid & (grid.dist_centre < options.torso_radius)
    P = grid.points[sel]
    if len(P) < 5:
        P = grid.points[grid.valid]
    X = P - P.mean(axis=0)
    X = X - np.outer(X @ up, up)
    C = X.T @ X
    wv, V = np.linalg.eigh(C)
    lr = V[:, -1]
    front = np.cross(lr, up)
    front /= np.linalg.norm(front) or 1.0
    ref = previous if previous is not None else (np.asarray(camera_centre, float) - grid.centre)
    ref = np.asarray(ref, float) - np.dot(ref, up) * up
    if np.dot(front, ref) < 0:
        front = -front
    return front


def label_extrema(ex: Extrema, front, *, up=(0.0, 0.0, 1.0), options: ExtremaOptions = ExtremaOptions(),
                  predicted: dict | None = None, gate: float = 0.25) -> list[str]:
    """Labels (one of :data:`LABELS` or "") of the extrema of ``ex``.

    With ``predicted`` ({label: point}) the extrema are first assigned to the predicted end
    effectors (Hungarian assignment, pairs farther than ``gate`` metres rejected); the rest by the
    body frame: feet = the lowest extrema well below the centre, head = the extremum above the
    centre nearest the torso axis, hands = the rest; left/right by the side (left = up × front).
    A body that runs out of the bottom of the image (``ex.cut_bottom``: the person's grid covers
    more than 5 % of the bottom row) has no feet in view: the bottom of a cut-off torso is not a foot.

    Parameters
    ----------
    ex : Extrema
    front : array_like, shape (3,)
        The body's front direction (:func:`estimate_heading`).
    up : array_like, shape (3,)
        The up direction.
    options : ExtremaOptions, keyword-only
        ``min_geodesic`` is used.
    predicted : dict, optional, keyword-only
        {label: (3,) point} of a predicted pose's end effectors.
    gate : float, keyword-only
        Largest assignment distance to a predicted end effector (m).

    Returns
    -------
    labels : list of str
        One per extremum: a name of :data:`LABELS` or "".

    Examples
    --------
    Five extrema around a centre at the origin; left and right follow the front:

    >>> pts = np.array([[0, 0.6, 0.2], [0, -0.6, 0.2], [0, 0.15, -0.9], [0, -0.15, -0.9], [0, 0, 0.7]])
    >>> ex = Extrema(pts, np.full((5, 2), 100.0), np.full(5, 0.8), np.zeros(5, bool), centre=np.zeros(3))
    >>> label_extrema(ex, [1.0, 0, 0])
    ['lhand', 'rhand', 'lfoot', 'rfoot', 'head']
    >>> label_extrema(ex, [-1.0, 0, 0])[:4]                  # seen from behind
    ['rhand', 'lhand', 'rfoot', 'lfoot']
    """
    up = np.asarray(up, float) / np.linalg.norm(up)
    f = np.asarray(front, float)
    f = f - np.dot(f, up) * up
    f /= np.linalg.norm(f) or 1.0
    left = np.cross(up, f)
    M = len(ex.points)
    labels = [""] * M
    ok = [i for i in range(M) if ex.geodesic[i] >= options.min_geodesic and not ex.border[i]]
    rel = ex.points - ex.centre
    hz = rel @ up
    lat = rel @ left
    if predicted:
        from scipy.optimize import linear_sum_assignment

        names = [n for n in LABELS if n in predicted and np.all(np.isfinite(predicted[n]))]
        if names and ok:
            C = np.array([[np.linalg.norm(ex.points[i] - predicted[n]) for n in names] for i in ok])
            r, c = linear_sum_assignment(C)
            for a, b in zip(r, c):
                i, n = ok[a], names[b]
                # the body frame still rules: a foot well below the centre, the head above it
                plausible = (hz[i] < -0.3 and not ex.cut_bottom) if n.endswith("foot") else \
                    (hz[i] > 0.1 if n == "head" else True)
                if C[a, b] < gate and plausible:
                    labels[i] = n
    free = [i for i in ok if not labels[i]]
    # feet: well below the centre, the lowest first
    # no feet where the body runs out of the image at the bottom (an upper body: the legs are not in view)
    feet = [] if ex.cut_bottom else sorted([i for i in free if hz[i] < -0.45], key=lambda i: hz[i])[:2]
    _label_left_right(labels, feet, lat, "lfoot", "rfoot")
    free = [i for i in free if not labels[i]]
    if "head" not in labels:
        heads = [i for i in free if hz[i] > 0.25 and abs(lat[i]) < 0.2]
        if heads:
            i = min(heads, key=lambda i: abs(lat[i]) - 0.3 * hz[i])
            labels[i] = "head"
    free = [i for i in free if not labels[i]]
    hands = [i for i in free if hz[i] > -0.6]
    if len(hands) >= 2 and "lhand" not in labels and "rhand" not in labels:
        hands = sorted(hands, key=lambda i: -ex.geodesic[i])[:2]  # the two farthest from the centre
    _label_left_right(labels, hands, lat, "lhand", "rhand")
    return labels


def _label_left_right(labels: list, cands: list, lat, left: str, right: str) -> None:
    """Label extrema ``cands`` as ``left``/``right`` in place: two candidates with both names free
    by their order along ``lat`` (the body's left, +), else each by its side if that name is free."""
    free = [n for n in (left, right) if n not in labels]
    if len(cands) == 2 and len(free) == 2:
        a, b = cands if lat[cands[0]] > lat[cands[1]] else cands[::-1]
        labels[a], labels[b] = left, right
        return
    for i in cands:
        want = left if lat[i] > 0 else right
        if want in free and want not in labels:
            labels[i] = want
