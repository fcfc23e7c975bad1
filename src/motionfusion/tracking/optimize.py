"""Generative step: local pose optimization of the body model against a depth point cloud.

Energy (thesis eq. 6.3–6.5, the symmetric distance of Baak 2011 / Helten 2013)::

    d(M_χ, M_I) = 1/M Σ_{v ∈ V_χ^M} min_p ‖p − v‖  +  1/N Σ_{e ∈ E_I^N} min_v ‖e − v‖

with V_χ^M sampled **visible** model vertices (visibility from the z-buffer's triangle ids,
:func:`motionfusion.sensors.raster.visible_vertices`, at the start pose of the optimization, as
the thesis takes it from the database pose) and E_I^N the geodesic extrema plus sampled cloud
points. Each distance is truncated at ``gate`` so that a few wild points cannot dominate.

Minimization: Gauss–Newton with Levenberg–Marquardt damping and iteratively re-weighted robust
(Cauchy) weights, correspondences recomputed every iteration (articulated ICP). Each
correspondence contributes a point-to-plane residual along the model normal and a smaller
point-to-point residual. The Jacobian is analytic (eq. 5.14: a × (x − o) per revolving DOF, the
same formula as :meth:`motionfusion.body.BodyModel.jacobian_pose`, evaluated only on the sampled
vertices by :func:`._tracking_kernels.pose_jacobian_subset`). Only the **active** channels χ_act
move (the fusion tracker of ch. 6 passes a subset); the rest keep their start values. Joint
limits are the pose database's per-channel range (box constraints, projected after each step).

All geometry in metres; NaN in the start pose is rejected.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from ..sensors.raster import render_depth
from . import _tracking_kernels as K

__all__ = ["OptimOptions", "BodyRig", "OptimResult", "optimize_pose", "DEFAULT_ACTIVE_BONES", "active_channels",
           "energy", "FrameData", "visible_samples", "part_visibility",
           "depth_energy"]

#: bones whose channels the tracker optimizes by default (fingers, toes, clavicles and the neck
#: chain's upper joints stay at their start values: depth at 320×240 cannot see them)
DEFAULT_ACTIVE_BONES = ("root", "lowerback", "upperback", "thorax", "lowerneck", "lhumerus", "lradius", "rhumerus",
                        "rradius", "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot")


class OptimOptions(NamedTuple):
    """Options of :func:`optimize_pose` (lengths in metres).

    Parameters
    ----------
    iterations : int
        Gauss–Newton iterations at most (default 3).
    n_model : int
        Model vertices sampled (farthest-point) for the correspondences.
    n_data : int
        Cloud points sampled per frame for data → model.
    gate : float
        Correspondences longer than this are dropped (m).
    robust : float
        Cauchy scale of the robust weights (m).
    w_extrema : float
        Weight of an extremum relative to a sampled cloud point.
    point_weight : float
        Point-to-point share next to point-to-plane.
    damping : float
        Levenberg–Marquardt λ (relative to diag JᵀJ).
    prior : float
        Absolute damping (Tikhonov towards the current pose), per residual.
    visibility_scale : float
        Render the visibility at this fraction of the camera resolution.
    radius : int
        Model → data search window (grid cells each side of the projection).

    Examples
    --------
    >>> OptimOptions(iterations=10).iterations, OptimOptions().gate
    (10, 0.2)
    """

    iterations: int = 3
    n_model: int = 300  #: model vertices sampled (farthest-point) for the correspondences
    n_data: int = 250  #: cloud points sampled per frame for data → model
    gate: float = 0.20  #: correspondences longer than this are dropped
    robust: float = 0.04  #: Cauchy scale of the robust weights
    w_extrema: float = 3.0  #: weight of an extremum relative to a sampled cloud point
    point_weight: float = 0.3  #: point-to-point share next to point-to-plane
    damping: float = 1e-2  #: Levenberg–Marquardt λ (relative to diag JᵀJ)
    prior: float = 2e-3  #: absolute damping (Tikhonov towards the current pose), per residual
    visibility_scale: float = 0.25  #: render the visibility at this fraction of the camera resolution
    radius: int = 5  #: model → data search window (grid cells each side of the projection)


def active_channels(channel_names, *, bones=DEFAULT_ACTIVE_BONES) -> np.ndarray:
    """Indices of the channels of ``bones`` (χ_act).

    Parameters
    ----------
    channel_names : sequence of str
        ``"bone.dof"`` names (e.g. ``BodyModel.channel_names``).
    bones : iterable of str
        Bones whose channels are active (default :data:`DEFAULT_ACTIVE_BONES`).

    Returns
    -------
    active : ndarray of int, shape (k,)
        Indices into ``channel_names``, increasing.

    Examples
    --------
    >>> active_channels(["root.tx", "root.rz", "lfingers.rx", "ltibia.rx"]).tolist()
    [0, 1, 3]
    """
    bones = set(bones)
    return np.array([i for i, n in enumerate(channel_names) if n.split(".")[0] in bones], dtype=np.int64)


def _farthest_points(V, n, seed=0):
    n = min(n, len(V))
    rng = np.random.default_rng(seed)
    idx = np.empty(n, dtype=np.int64)
    idx[0] = int(rng.integers(len(V)))
    d = np.sum((V - V[idx[0]]) ** 2, axis=1)
    for k in range(1, n):
        idx[k] = int(np.argmax(d))
        d = np.minimum(d, np.sum((V - V[idx[k]]) ** 2, axis=1))
    return np.sort(idx)


@dataclass
class BodyRig:
    """The body of shape φ prepared for fast tracking: skeleton arrays, sampled vertices, weights.

    Build with :meth:`build`; the skeleton arrays, rest vertices, normals and skinning weights
    of the samples and effectors are prepared once.

    Parameters
    ----------
    body : BodyModel
    phi : ndarray, shape (R,)
        The body shape.
    samples : ndarray of int, shape (S,)
        Decimated-mesh vertex ids of the model samples.
    effectors : ndarray of int, shape (5,)
        Vertex ids of the end effectors (head, hands, feet).

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> rig = BodyRig.build(body, None, n_model=300)
    >>> ch = np.zeros(body.n_channels)
    >>> rig.samples.shape, rig.effector_points(ch).shape, float(np.abs(rig.joints(ch) - body.joints()).max())
    ((300,), (5, 3), 0.0)
    """

    body: object
    phi: np.ndarray
    samples: np.ndarray  # (S,) decimated-mesh vertex ids
    effectors: np.ndarray  # (5,) vertex ids

    @classmethod
    def build(cls, body, phi, *, n_model: int = 600, effectors=None):
        """The rig of ``body`` with shape ``phi`` and ``n_model`` farthest-point samples.

        Parameters
        ----------
        body : BodyModel
        phi : array_like, shape (R,), or None
            Shape (None: the mean body).
        n_model : int, keyword-only
            Model vertices sampled (farthest-point, deterministic).
        effectors : array_like of int, shape (5,), optional, keyword-only
            End-effector vertex ids (default :func:`~.posedb.effector_vertices`).

        Returns
        -------
        rig : BodyRig
        """
        from .posedb import effector_vertices

        phi = body._phi(phi)
        eff = effector_vertices(body) if effectors is None else np.asarray(effectors, np.int64)
        samples = _farthest_points(body.shape(phi, mesh="decimated"), n_model)
        rig = cls(body, phi, samples, eff)
        rig._prepare()
        return rig

    def _prepare(self):
        body, phi = self.body, self.phi
        sk = body.skeleton(phi)
        self.channel_names = list(sk.channel_names)
        self.n_channels = len(self.channel_names)
        B = body.n_bones
        order = np.argsort(sk.dof_bone, kind="stable")
        if not np.all(order == np.arange(len(order))):
            raise ParameterError("BodyRig: DOFs must be stored bone by bone")
        self.dof_ptr = np.searchsorted(sk.dof_bone, np.arange(B + 1)).astype(np.int64)
        self.parents = np.asarray(sk.parents, np.int64)
        self.offsets = np.ascontiguousarray(sk.offsets, dtype=float)
        self.dof_kind = np.asarray(sk.dof_kind, np.int64)
        self.dof_axis = np.ascontiguousarray(sk.dof_axis, dtype=float)
        self.dof_channel = np.asarray(sk.dof_channel, np.int64)
        self.dof_bone = np.asarray(sk.dof_bone, np.int64)
        self.desc = np.ascontiguousarray(body._desc, dtype=float)
        self.rest_joints = np.ascontiguousarray(body.joints(phi))
        m = body.decimated
        Vall = body.shape(phi, mesh="decimated")
        Nall = body.rest_normals(phi, mesh="decimated")
        self.mesh = m
        self.rest_all = np.ascontiguousarray(Vall)
        self.rest_normals_all = np.ascontiguousarray(Nall)
        s = self.samples
        self.V = np.ascontiguousarray(Vall[s])
        self.N = np.ascontiguousarray(Nall[s])
        self.idx = np.ascontiguousarray(m.skin_index[s])
        self.wts = np.ascontiguousarray(m.skin_weight[s])
        e = self.effectors
        self.Ve = np.ascontiguousarray(Vall[e])
        self.Ne = np.ascontiguousarray(Nall[e])
        self.idx_e = np.ascontiguousarray(m.skin_index[e])
        self.wts_e = np.ascontiguousarray(m.skin_weight[e])
        self.parts = np.asarray(m.parts)
        self.sample_parts = self.parts[s]

    def transforms(self, ch):
        """Bone orientations Q (B, 4), joint positions P (B, 3), DOF axes A and origins O, and the
        skinning transforms R (B, 3, 3), t (B, 3) of pose ``ch`` (C,)."""
        Q, P, A, O = K.fk_axes(np.ascontiguousarray(ch, dtype=float), self.parents, self.offsets, self.dof_ptr,
                               self.dof_kind, self.dof_axis, self.dof_channel)
        R, t = K.bone_matrices(Q, P, self.rest_joints)
        return Q, P, A, O, R, t

    def skin_samples(self, ch):
        """Posed sample vertices (S, 3), their normals (S, 3) and :meth:`transforms` of ``ch``."""
        Q, P, A, O, R, t = self.transforms(ch)
        V, N = K.skin_subset(self.V, self.N, self.idx, self.wts, R, t)
        return V, N, (Q, P, A, O, R, t)

    def effector_points(self, ch) -> np.ndarray:
        """The five end-effector vertices (5, 3) at pose ``ch`` (m)."""
        *_, R, t = self.transforms(ch)
        return K.skin_subset(self.Ve, self.Ne, self.idx_e, self.wts_e, R, t)[0]

    def full_vertices(self, ch, *, mesh: str = "decimated") -> np.ndarray:
        """All vertices (P, 3) of ``mesh`` at pose ``ch``."""
        return self.body.pose(self.phi, ch, mesh=mesh).vertices

    def joints(self, ch) -> np.ndarray:
        """Joint positions (B, 3) at pose ``ch``."""
        return self.transforms(ch)[1]

    def dof_columns(self, active) -> np.ndarray:
        """DOF indices of the active channel indices."""
        act = np.zeros(self.n_channels, bool)
        act[np.asarray(active, np.int64)] = True
        return np.flatnonzero(act[self.dof_channel]).astype(np.int64)


class OptimResult(NamedTuple):
    """Result of :func:`optimize_pose`.

    Parameters
    ----------
    channels : ndarray, shape (C,)
        The optimized pose.
    energy : float
        Eq. 6.3 at the result (m; the depth part only).
    iterations : int
        Iterations run.
    m2d, d2m : float
        The model → data and data → model halves (m).

    Examples
    --------
    >>> r = OptimResult(np.zeros(3), 0.04, 3, 0.01, 0.03)
    >>> r.energy == r.m2d + r.d2m
    True
    """

    channels: np.ndarray
    energy: float
    iterations: int
    m2d: float
    d2m: float


class FrameData(NamedTuple):
    """One frame as the optimizer sees it: the person's grid points and the sampled data points.

    Build with :meth:`make` from a :class:`~.extrema.FrameGrid`.

    Parameters
    ----------
    grid : ndarray, shape (n, 3)
        Grid points of the person (0 where invalid).
    valid : ndarray of bool, shape (n,)
    width : int
        Grid width.
    step : int
        Pixels per grid cell.
    data : ndarray, shape (M, 3)
        Data → model points (sampled cloud + extrema), metres.
    data_w : ndarray, shape (M,)
        Their weights.
    cam_R : ndarray, shape (3, 3)
        Camera → world rotation.
    cam_t : ndarray, shape (3,)
        Camera centre.
    intrinsics : CameraIntrinsics
    pose : CameraPose, optional
        The camera pose itself (for rendering the visibility).

    Examples
    --------
    >>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240 as intr, look_at
    >>> from motionfusion.tracking.extrema import frame_grid
    >>> z = np.full((240, 320), np.nan); z[60:200, 150:170] = 2.0
    >>> cam = look_at([0, -2, 1], [0, 0, 1])
    >>> g = frame_grid(z, intr, cam)
    >>> fd = FrameData.make(g, g.points[g.valid][::10], np.ones(70), intr, cam)
    >>> fd.grid.shape, int(fd.valid.sum()), fd.data.shape, fd.cam_t.tolist()
    ((19200, 3), 700, (70, 3), [0.0, -2.0, 1.0])
    """

    grid: np.ndarray  # (n, 3) grid points (0 where invalid)
    valid: np.ndarray  # (n,) bool
    width: int  # grid width
    step: int  # pixels per grid cell
    data: np.ndarray  # (M, 3) data → model points (sampled cloud + extrema)
    data_w: np.ndarray  # (M,) weights
    cam_R: np.ndarray  # camera → world rotation
    cam_t: np.ndarray  # camera centre
    intrinsics: object
    pose: object = None  #: the CameraPose itself (for rendering the visibility)

    @classmethod
    def make(cls, grid, data, data_w, intrinsics, pose):
        """From a :class:`~.extrema.FrameGrid`, data points (M, 3) with weights (M,), and the camera.

        Parameters
        ----------
        grid : FrameGrid
        data : array_like, shape (M, 3)
        data_w : array_like, shape (M,)
        intrinsics : CameraIntrinsics
        pose : CameraPose
            Camera → world.

        Returns
        -------
        frame : FrameData
        """
        G = np.ascontiguousarray(np.nan_to_num(grid.points))
        return cls(G, np.ascontiguousarray(grid.valid), int(grid.width), int(grid.step),
                   np.ascontiguousarray(data, dtype=float), np.ascontiguousarray(data_w, dtype=float),
                   np.ascontiguousarray(pose.R), np.ascontiguousarray(pose.t, dtype=float), intrinsics, pose)


def visible_samples(rig: BodyRig, ch, intrinsics, pose, *, scale: float = 0.25, tol: float = 0.03):
    """Boolean (S,) visibility of the sampled vertices at pose ``ch`` and the (P,) visibility of all
    decimated vertices: a vertex is visible if it is no more than ``tol`` behind the z-buffer of the
    posed mesh (:func:`motionfusion.sensors.raster.render_depth`, at ``scale`` × the resolution).

    Parameters
    ----------
    rig : BodyRig
    ch : array_like, shape (C,)
        The pose.
    intrinsics : CameraIntrinsics
    pose : CameraPose
        Camera → world.
    scale : float
        Resolution of the z-buffer relative to the camera's.
    tol : float
        Depth tolerance in metres.

    Returns
    -------
    samples : ndarray of bool, shape (S,)
        Visibility of ``rig.samples``.
    vertices : ndarray of bool, shape (P,)
        Visibility of every decimated vertex.

    Examples
    --------
    Seen from the front and from behind, the two halves of the samples hardly overlap:

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> body = load()
    >>> rig, ch = BodyRig.build(body, None, n_model=300), np.zeros(body.n_channels)
    >>> front, _ = visible_samples(rig, ch, preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.95]))
    >>> back, _ = visible_samples(rig, ch, preset("kinect_v1_320x240"), look_at([-3.0, 0, 1.0], [0, 0, 0.95]))
    >>> round(float(front.mean()), 2), round(float(back.mean()), 2), int((front & back).sum())
    (0.38, 0.41, 5)
    """
    V = rig.full_vertices(ch)
    intr = intrinsics.scaled(scale) if scale != 1.0 else intrinsics
    zb, _ = render_depth(V, rig.mesh.faces, intr, pose, cull_backfaces=True)
    vis = _depth_test(V, zb, intr, pose, tol)
    return vis[rig.samples], vis


def _depth_test(V, zb, intr, pose, tol, two_sided: bool = False):
    pc = pose.world_to_camera(V)
    Z = pc[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        j = np.floor(intr.fx * pc[:, 0] / Z + intr.cx).astype(np.int64)
        i = np.floor(intr.fy * pc[:, 1] / Z + intr.cy).astype(np.int64)
    H, W = zb.shape
    ok = (Z > 0) & (i >= 0) & (i < H) & (j >= 0) & (j < W)
    out = np.zeros(len(V), bool)
    zr = zb[i[ok], j[ok]]
    with np.errstate(invalid="ignore"):
        out[ok] = (np.abs(Z[ok] - zr) <= tol) if two_sided else (Z[ok] <= zr + tol)
    return out


def depth_energy(rig: BodyRig, ch, grid, intrinsics, pose, *, tau: float = 0.10) -> float:
    """Mean truncated depth difference between the posed model rendered on the person's grid and the
    grid's measured depth, over the cells where either has the body (m). A limb where nothing
    was measured, or a measured limb the model misses, costs ``tau``; used to break ties in the
    late fusion (the symmetric distance of eq. 6.3 alone cannot tell a limb in front of the torso
    from one beside it when both are near some data).

    Parameters
    ----------
    rig : BodyRig
    ch : array_like, shape (C,)
        The pose.
    grid : FrameGrid
        The person's grid with its block-mean ``depth``.
    intrinsics : CameraIntrinsics
    pose : CameraPose
        Camera → world.
    tau : float
        Truncation in metres.

    Returns
    -------
    energy : float
        Metres, in [0, tau].

    Examples
    --------
    Nothing measured where the model is: every cell costs τ.

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.extrema import FrameGrid
    >>> body, n = load(), 160 * 120
    >>> empty = FrameGrid(np.full((n, 3), np.nan), np.zeros(n, bool), np.full(n, np.inf), 160, 120, 2, np.zeros(3),
    ...                   depth=np.full(n, np.nan))
    >>> cam = look_at([3.0, 0, 1.0], [0, 0, 0.95])
    >>> round(depth_energy(BodyRig.build(body, None), np.zeros(body.n_channels), empty, preset("kinect_v1_320x240"),
    ...                    cam), 6)
    0.1
    """
    V = rig.full_vertices(ch)
    intr = intrinsics.scaled(1.0 / grid.step) if grid.step != 1 else intrinsics
    zm, _ = render_depth(V, rig.mesh.faces, intr, pose, cull_backfaces=True)
    zm = zm[: grid.height, : grid.width].ravel()
    zd = grid.depth
    m = np.isfinite(zm) | np.isfinite(zd)
    if not m.any():
        return tau
    with np.errstate(invalid="ignore"):
        d = np.where(np.isfinite(zm) & np.isfinite(zd), np.minimum(np.abs(zm - zd), tau), tau)
    return float(d[m].mean())


def part_visibility(rig: BodyRig, vis_all) -> np.ndarray:
    """Eq. 6.2: fraction of each body part's vertices that are visible, (5,).

    Parameters
    ----------
    rig : BodyRig
    vis_all : ndarray of bool, shape (P,)
        Visibility of every decimated vertex (:func:`visible_samples`).

    Returns
    -------
    fraction : ndarray, shape (5,)
        V_b in the order of :data:`motionfusion.body.PART_NAMES`.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> rig = BodyRig.build(load(), None, n_model=50)
    >>> part_visibility(rig, np.ones(rig.body.decimated.n_vertices, bool)).tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    counts = np.bincount(rig.parts, minlength=5).astype(float)
    return np.bincount(rig.parts, weights=vis_all.astype(float), minlength=5) / np.maximum(counts, 1)


def _correspond(rig, V, N, fd: FrameData, vis, gate, radius):
    intr = fd.intrinsics
    j1, d1 = K.projective_nearest(V, vis, fd.grid, fd.valid, fd.width, fd.cam_R, fd.cam_t, float(intr.fx),
                                  float(intr.fy), float(intr.cx), float(intr.cy), float(fd.step), radius, gate)
    face = np.einsum("ij,ij->i", N, fd.cam_t[None] - V) > 0
    j2, d2 = K.nearest_masked(fd.data, V, face, gate)
    return j1, d1, j2, d2


def _energy_from(vis, d1, d2, w2, gate):
    nv = int(vis.sum())
    m2d = float(np.sum(np.minimum(d1[vis], gate)) / nv) if nv else gate
    d2m = float(np.sum(w2 * np.minimum(d2, gate)) / np.sum(w2)) if len(d2) else gate
    return m2d + d2m, m2d, d2m


def energy(rig: BodyRig, ch, fd: FrameData, vis, *, gate: float = 0.2, radius: int = 5):
    """Eq. 6.3 with distances truncated at ``gate``: (d, d_model→data, d_data→model) in metres.

    Parameters
    ----------
    rig : BodyRig
    ch : array_like, shape (C,)
        The pose.
    fd : FrameData
    vis : ndarray of bool, shape (S,)
        Visibility of the samples (only visible ones enter model → data).
    gate : float
        Truncation in metres.
    radius : int
        Model → data search window (grid cells).

    Returns
    -------
    d : float
        ``d_m2d + d_d2m``.
    d_m2d : float
        Mean truncated distance of the visible samples to the person's grid.
    d_d2m : float
        Weighted mean truncated distance of the data points to the camera-facing samples.

    Examples
    --------
    A model far from all data costs ``gate`` in both halves:

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.extrema import FrameGrid
    >>> body, n = load(), 160 * 120
    >>> rig = BodyRig.build(body, None, n_model=300)
    >>> grid = FrameGrid(np.full((n, 3), np.nan), np.zeros(n, bool), np.full(n, np.inf), 160, 120, 2, np.zeros(3))
    >>> fd = FrameData.make(grid, [[10.0, 0.0, 0.0]], [1.0], preset("kinect_v1_320x240"), look_at([3.0, 0, 1], [0, 0, 1]))
    >>> np.round(energy(rig, np.zeros(body.n_channels), fd, np.ones(300, bool)), 6).tolist()
    [0.4, 0.2, 0.2]
    """
    V, N, _ = rig.skin_samples(ch)
    j1, d1, j2, d2 = _correspond(rig, V, N, fd, vis, gate, radius)
    return _energy_from(vis, d1, d2, fd.data_w, gate)


def optimize_pose(rig: BodyRig, ch0, fd: FrameData, *, vis=None, active=None, lo=None, hi=None,
                  options: OptimOptions = OptimOptions(), extra_rows=None) -> OptimResult:
    """Local optimization of the pose χ from ``ch0`` (see the module notes).

    Parameters
    ----------
    rig : BodyRig
    ch0 : array_like, shape (C,)
        Start pose (channels of ``rig.body.skeleton(phi)``), finite.
    fd : FrameData
        The person's grid points (model → data targets, found by projecting each model vertex
        into the grid and searching a window around it) and the data points with weights
        (data → model, nearest camera-facing model sample).
    vis : ndarray of bool, shape (S,), optional, keyword-only
        Visibility of the samples (computed at ``ch0`` if None).
    active : array_like of int, shape (k,), optional, keyword-only
        Channel indices χ_act (default: :data:`DEFAULT_ACTIVE_BONES`).
    lo, hi : array_like, shape (C,), optional, keyword-only
        Joint limits (box constraints).
    options : OptimOptions, keyword-only
    extra_rows : callable, optional, keyword-only
        ``extra_rows(Q, A, cols) -> (r (M,), J (M, n))``: further residual rows (e.g. the IMU
        orientation term of :mod:`.fusion`) stacked under the depth rows in every iteration,
        from the bone orientations ``Q`` and joint axes ``A`` of the current pose and the active
        DOF columns; with them a frame whose depth gives too few correspondences still moves.
        The returned energy is the depth part only, so results with and without compare.

    Returns
    -------
    result : OptimResult
        ``channels`` (C,), the energy of eq. 6.3 at the result, iterations, both halves.

    Raises
    ------
    ParameterError
        NaN in the start pose, or neither ``vis`` nor a camera pose in ``fd``.

    Examples
    --------
    The body rendered 5 cm to its left; from the zero pose the optimization finds the shift:

    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.extrema import frame_grid
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body, intr, cam = load(), preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.95])
    >>> truth = np.zeros(body.n_channels); truth[body.channel_names.index("root.ty")] = 0.05
    >>> g = frame_grid(render_visibility(body, None, truth, intr, cam).depth, intr, cam)
    >>> data = g.points[g.valid][np.random.default_rng(0).choice(int(g.valid.sum()), 250, replace=False)]
    >>> fd = FrameData.make(g, data, np.ones(250), intr, cam)
    >>> rig = BodyRig.build(body, None, n_model=300)
    >>> r = optimize_pose(rig, np.zeros(body.n_channels), fd, options=OptimOptions(iterations=10))
    >>> bool(abs(r.channels[body.channel_names.index("root.ty")] - 0.05) < 0.01)    # within 1 cm
    True
    >>> bool(r.energy < energy(rig, np.zeros(body.n_channels), fd, visible_samples(rig, truth, intr, cam)[0])[0])
    True
    """
    ch = np.array(ch0, dtype=float)
    if not np.all(np.isfinite(ch)):
        raise ParameterError("optimize_pose: the start pose has NaN channels")
    o = options
    if vis is None:
        if fd.pose is None:
            raise ParameterError("optimize_pose: pass vis, or a FrameData with its camera pose")
        vis = visible_samples(rig, ch, fd.intrinsics, fd.pose, scale=o.visibility_scale)[0]
    if active is None:
        active = active_channels(rig.channel_names)
    active = np.asarray(active, np.int64)
    cols = rig.dof_columns(active)
    col_ch = rig.dof_channel[cols]
    lo_a = None if lo is None else np.asarray(lo, float)[col_ch]
    hi_a = None if hi is None else np.asarray(hi, float)[col_ch]
    pw = np.sqrt(o.point_weight)
    nv = max(int(vis.sum()), 1)
    wsum2 = max(float(fd.data_w.sum()), 1e-9)
    it = 0
    for it in range(1, o.iterations + 1):
        V, N, tf = rig.skin_samples(ch)
        j1, d1, j2, d2 = _correspond(rig, V, N, fd, vis, o.gate, o.radius)
        k1 = np.flatnonzero(j1 >= 0)
        k2 = np.flatnonzero(j2 >= 0)
        rows_v = np.concatenate([k1, j2[k2]])
        Q, P, A, O, R, t = tf
        extra = extra_rows(Q, A, cols) if extra_rows is not None else None
        if len(rows_v) >= 10:
            tgt = np.concatenate([fd.grid[j1[k1]], fd.data[k2]])
            dist = np.concatenate([d1[k1], d2[k2]])
            wgt = np.concatenate([np.full(len(k1), 1.0 / nv), fd.data_w[k2] / wsum2])
            wgt = wgt / (1.0 + (dist / o.robust) ** 2)
            J = K.pose_jacobian_subset(rig.V, rig.idx, rig.wts, R, t, A, O, rig.dof_kind, rig.dof_bone, rig.desc,
                                       cols)
            e = np.ascontiguousarray(V[rows_v] - tgt)  # (M, 3)
            Js, rs = K.stack_residuals(J, N, e, rows_v.astype(np.int64), wgt, pw)
            if extra is not None:
                Js, rs = np.concatenate([Js, extra[1]]), np.concatenate([rs, extra[0]])
        elif extra is not None:
            rs, Js = extra
        else:
            break
        JtJ = Js.T @ Js
        Jtr = Js.T @ rs
        Hd = np.diag(JtJ).copy()
        H = JtJ + np.diag(o.damping * Hd + o.prior * 1e-2)
        try:
            delta = -np.linalg.solve(H, Jtr)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(delta)):
            break
        step = np.max(np.abs(delta))
        if step > 0.5:
            delta *= 0.5 / step
        x = ch[col_ch] + delta
        if lo_a is not None:
            x = np.clip(x, lo_a, hi_a)
        ch[col_ch] = x
        if step < 1e-4:
            break
    E, m2d, d2m = energy(rig, ch, fd, vis, gate=o.gate, radius=o.radius)
    return OptimResult(ch, E, it, m2d, d2m)


class CameraPoseLike(NamedTuple):
    R: np.ndarray
    t: np.ndarray

    def world_to_camera(self, p):
        return (np.asarray(p, dtype=float) - self.t) @ self.R
