"""Depth + IMU fusion tracker (thesis ch. 6) and an IMU orientation term in the local optimization (§6.7).

Per depth frame (Figure 6.3 of the thesis):

1. **Depth cues** — the person's points (foreground grid of
   :func:`motionfusion.tracking.extrema.frame_grid`) and the first five geodesic extrema
   (:func:`~motionfusion.tracking.extrema.geodesic_extrema`, labelled head / hands / feet with the
   body's front direction).
2. **Heading** (eq. 6.1, :func:`~motionfusion.tracking.inertial.heading_from_root`) from the
   trunk IMU; the depth-only tracker uses the depth estimate
   (:func:`~motionfusion.tracking.extrema.estimate_heading`) instead.
3. **Discriminative step** (§6.4): depth lookup χ_I^DB by the extrema normalized by the heading
   (:class:`ExtremaIndex`), inertial lookup χ_S^DB by the stacked bone directions
   (:class:`~motionfusion.tracking.inertial.InertialIndex`), reliability ε (6.6) and Δ (6.7),
   selection (6.8) — or one lookup only (the thesis's dDB / iDB variants).
4. **Visibility model** (§6.2) of χ^DB: V_b (6.2), 𝓑_vis (τ₃), χ_act.
5. **Generative step** (§6.3) twice — from χ^DB and from the last pose — optimizing χ_act only,
   with model→data correspondences (visible vertices of the active parts to their nearest
   points) and data→model correspondences (the extrema and a sample of the person's points to
   their nearest visible model vertex), by Levenberg–Marquardt with analytic Jacobians
   (eq. 5.14 for vertices); the better result by eq. 6.3 wins (**late fusion**, §6.5), and the
   channels outside χ_act come from χ_S^DB.
6. **Orientation term** (beyond the thesis, its §6.7 outlook; ``fusion="energy"`` or ``"both"``):
   for each sensor b, residuals √w_b (R_χ,b e_i − R_S,b e_i) for the sensor's x and y axes
   (the x axis runs along the bone, y fixes its twist — the rotational ambiguity of §6.1.1),
   with R_χ,b the model's virtual sensor (bone rotation ∘ mounting) and R_S,b the calibrated IMU
   orientation. Jacobian: ∂(R e)/∂θ_k = a_k × (R e) for every revolving DOF k above the sensor's
   bone. Weight w_b = λ_o (α + (1 − α)(1 − V_b)): hidden parts lean on the IMU fully, visible
   ones half. With the term every channel is optimized (hidden limbs follow their sensors
   instead of being copied from the database), and a weak prior towards the initial pose keeps
   DOFs no cue observes (e.g. the upper-arm twist) in place.

Which variant is which (``FusionOptions``): ``lookup="depth"`` = dDB, ``"inertial"`` = iDB,
``"hybrid"`` = hDB (thesis); ``fusion="select"`` = thesis fusion, ``"energy"`` = orientation term
with the depth lookup, ``"both"`` = selection and orientation term; ``imu=False`` with
``lookup="depth"`` and ``visibility=False`` is the Baak-style depth-only tracker.

The thesis samples its M = 50 model points at the geodesic extrema of the rendered model; here
they are an even random sample of the visible vertices of the active parts (more, default 100,
because they also drive the optimization), and its N = 50 data extrema are the five geodesic
extrema plus a random sample of the person's points. Thesis gradient descent → LM here (faster
convergence per iteration in Python). The extrema-feature depth lookup (:class:`ExtremaIndex`)
follows Baak et al. 2011 (five end effectors relative to the body centre, heading-normalized,
k-d tree).

NaN: a frame without a person keeps the previous pose (``result.ok`` False); a NaN IMU sample
turns the inertial lookup and orientation term off for that frame.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from .. import rotations as rot
from ..body.model import PART_NAMES
from ..errors import ParameterError
from ..progress import track as progress_track
from ..sensors.depth_camera import as_pose
from ..sensors.layouts import layout as resolve_layout
from ._fusion_kernels import chain_params, fk_axes, jacobian_points, skin_points
from .inertial import (InertialIndex, extrema_reliability, heading_angle, inertial_features, orientation_discrepancy,
                       relative_orientations, select_lookup, sensor_order)
from .visibility import DEFAULT_TAU3, part_channels, render_visibility, visible_parts

__all__ = ["FUSION_MODES", "LOOKUPS", "EFFECTORS", "FusionOptions", "PoseDatabase", "ExtremaIndex", "BodyPoser",
           "orientation_term", "local_optimize", "alignment_energy", "FusionTracker", "FrameResult", "track_fused",
           "add_fusion_args", "normalize_poses", "place_pose"]

FUSION_MODES = ("select", "energy", "both")
LOOKUPS = ("hybrid", "depth", "inertial")
#: end effectors of the depth lookup: label → body bone whose tip it is
EFFECTORS = {"head": "head", "lhand": "lfingers", "rhand": "rfingers", "lfoot": "ltoes", "rfoot": "rtoes"}
_LABELS = tuple(EFFECTORS)
#: bones whose channels are never optimized (no depth or inertial cue observes them)
FROZEN_BONES = ("lhipjoint", "rhipjoint", "lwrist", "rwrist", "lhand", "rhand", "lfingers", "rfingers", "lthumb",
                "rthumb", "ltoes", "rtoes")
#: the centroid of the visible surface lies this far in front of the body's centre (m)
SURFACE_BIAS = 0.08


class FusionOptions(NamedTuple):
    """Options of the fusion tracker (lengths in metres, angles in radians)."""

    fusion: str = "select"  #: select (thesis) | energy (orientation term) | both
    lookup: str = "hybrid"  #: hybrid (hDB) | depth (dDB) | inertial (iDB)
    imu: bool = True  #: use the IMUs at all (False: depth-only tracker)
    visibility: bool = True  #: restrict the optimization to χ_act (False: every channel)
    heading: str = "imu"  #: imu (eq. 6.1) | depth (Baak-style estimate)
    tau1: float = 1.15  #: ε threshold (eq. 6.8), metres
    tau2: float = 4.0  #: Δ threshold (eq. 6.8), radians
    tau3: float = DEFAULT_TAU3  #: visible-part threshold (§6.2)
    n_model: int = 100  #: model→data correspondences (visible vertices of active parts)
    n_data: int = 100  #: data→model correspondences besides the extrema
    extrema_weight: float = 3.0  #: weight of an extremum correspondence relative to a point's
    iterations: int = 6  #: LM iterations per optimization
    damping: float = 1e-3  #: LM damping (relative to the diagonal of JᵀJ)
    prior: float = 1e-4  #: weight of (χ − χ_init)² per channel (m² per rad²)
    max_dist: float = 0.25  #: correspondences farther than this are dropped
    orientation_weight: float = 0.02  #: λ_o of the orientation term (m² per unit-vector residual²)
    orientation_alpha: float = 0.5  #: share of λ_o that visible parts keep
    seed: int = 0


# ----------------------------------------------------------------------------------- database
def normalize_poses(body, channels) -> np.ndarray:
    """Database poses with the heading and horizontal position removed (root.rz = tx = ty = 0), (N, C).

    The body's channels put the root rotation as Rz·Ry·Rx, so root.rz is exactly the yaw of the
    pelvis' front (+x at rest): zeroing it turns every pose to face +x.
    """
    ch = np.array(np.atleast_2d(channels), dtype=float)
    names = body.channel_names
    for c in ("root.rz", "root.tx", "root.ty"):
        ch[:, names.index(c)] = 0.0
    return ch


def place_pose(body, channels, yaw: float, xy) -> np.ndarray:
    """A normalized pose (C,) turned to heading ``yaw`` with its root at horizontal position ``xy``."""
    ch = np.array(channels, dtype=float)
    names = body.channel_names
    ch[names.index("root.rz")] = yaw
    ch[names.index("root.tx")] = xy[0]
    ch[names.index("root.ty")] = xy[1]
    return ch


def _effectors(body, phi, channels) -> np.ndarray:
    """End-effector positions (N, 5, 3) and body centres (N, 3) of poses (N, C)."""
    sk = body.skeleton(phi)
    q, p = sk.forward_kinematics(np.atleast_2d(channels))
    b = np.array([body.bone_index(EFFECTORS[lb]) for lb in _LABELS])
    tips = p[:, b] + rot.rotate(q[:, b], sk.tips[b])
    return tips


@dataclass
class ExtremaIndex:
    """Depth-based lookup (Baak et al. 2011): k-d tree over the five end effectors relative to the
    body centre, in the heading-normalized frame, of normalized database poses.

    ``features`` (N, 15); ``centre`` (N, 3) the offset of the body centre (mean of the mesh
    vertices) from the root joint's horizontal position, normalized frame.
    """

    features: np.ndarray
    centre: np.ndarray
    tree: cKDTree = field(repr=False, default=None)

    @classmethod
    def from_poses(cls, body, phi, normalized, *, batch: int = 2000) -> "ExtremaIndex":
        ch = np.atleast_2d(normalized)
        tips = _effectors(body, phi, ch)
        cen = np.concatenate([body.pose(phi, ch[s:s + batch]).vertices.mean(axis=1)
                              for s in range(0, ch.shape[0], batch)])
        names = body.channel_names
        root_xy = ch[:, [names.index("root.tx"), names.index("root.ty")]]
        feats = (tips - cen[:, None, :]).reshape(ch.shape[0], -1)
        off = cen.copy()
        off[:, :2] -= root_xy
        return cls(feats, off, cKDTree(feats))

    def query(self, features, k: int = 1):
        d, i = self.tree.query(np.atleast_2d(features), k=k)
        return np.atleast_2d(d), np.atleast_2d(i)


@dataclass
class PoseDatabase:
    """Normalized poses with both indexes of §6.4 (depth: :class:`ExtremaIndex`, inertial:
    :class:`~motionfusion.tracking.inertial.InertialIndex`) for one body shape φ."""

    channels: np.ndarray
    extrema: ExtremaIndex
    inertial: InertialIndex
    phi: np.ndarray | None = None

    @classmethod
    def build(cls, body, phi, channels, *, sensors="thesis-ch6", axes=None) -> "PoseDatabase":
        """Normalize ``channels`` (N, C) of ``body.skeleton(phi)`` and index them.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> db = PoseDatabase.build(body, None, np.random.default_rng(0).normal(0, 0.2, (20, body.n_channels)))
        >>> len(db), db.extrema.features.shape, db.inertial.features.shape
        (20, (20, 15), (20, 15))
        """
        norm = normalize_poses(body, channels)
        ok = np.all(np.isfinite(norm), axis=1)
        norm = norm[ok]
        if norm.shape[0] == 0:
            raise ParameterError("PoseDatabase.build: no finite pose")
        return cls(norm, ExtremaIndex.from_poses(body, phi, norm),
                   InertialIndex.from_poses(body, phi, norm, sensors=sensors, axes=axes, keep_channels=False), phi)

    def __len__(self) -> int:
        return self.channels.shape[0]


# ------------------------------------------------------------------------------------- posing
class BodyPoser:
    """Fast posing of vertex subsets, their pose Jacobians (eq. 5.14) and the virtual sensors.

    Uses the numba FK kernel (:mod:`._fusion_kernels`) for bone rotations, joint positions and
    the world axis/pivot of every DOF; dense skinning weights of the decimated mesh.
    """

    def __init__(self, body, phi=None, *, sensors="thesis-ch6"):
        self.body = body
        self.phi = body._phi(phi)
        self.sk = body.skeleton(self.phi)
        self.prm = chain_params(self.sk)
        m = body.decimated
        self.rest = np.ascontiguousarray(body.shape(self.phi))
        self.skin_index = np.ascontiguousarray(m.skin_index, dtype=np.int64)
        self.skin_weight = np.ascontiguousarray(m.skin_weight, dtype=float)
        self.h = body.joints(self.phi)
        self.desc = np.ascontiguousarray(body._desc, dtype=float)  # desc[b, c] = 1 if bone c is b or below b
        self.parts = m.parts
        specs = resolve_layout(self.sk, sensors)
        specs = [specs[i] for i in sensor_order([s.name for s in specs])]
        self.sensor_bones = np.array([s.bone for s in specs])
        self.sensor_mount = np.stack([s.rotation for s in specs])
        self.sensor_parts = np.array([PART_NAMES.index(p) for p in ("body", "larm", "rarm", "lleg", "rleg", "body")])
        self.dof_channel = self.sk.dof_channel
        self.dof_bone = np.ascontiguousarray(self.sk.dof_bone, dtype=np.int64)
        self.dof_kind = np.ascontiguousarray(self.sk.dof_kind, dtype=np.int64)
        self.dof_rot = self.sk.dof_kind == 0

    def frame(self, channels):
        """(R (B,3,3), t (B,3), Q (B,4), P (B,3), A (D,3), O (D,3)) of one pose."""
        Q, P, A, O = fk_axes(channels, self.prm)
        R = np.ascontiguousarray(rot.to_matrix(Q))
        t = np.ascontiguousarray(P - np.einsum("bij,bj->bi", R, self.h))
        return R, t, Q, P, A, O

    def vertices(self, F, idx) -> np.ndarray:
        """Skinned positions (S, 3) of the decimated-mesh vertices ``idx``."""
        return skin_points(self.rest, idx, self.skin_index, self.skin_weight, F[0], F[1])

    def jacobian(self, F, idx, dofs) -> np.ndarray:
        """∂v/∂χ (S, 3, k) of vertices ``idx`` w.r.t. the DOFs ``dofs`` (k,) (eq. 5.14)."""
        return jacobian_points(self.rest, idx, self.skin_index, self.skin_weight, F[0], F[1], F[4], F[5], dofs,
                               self.dof_bone, self.dof_kind, self.desc)

    def sensors(self, F) -> np.ndarray:
        """World orientations (6, 4) of the virtual sensors (role order) of the pose ``F``."""
        return rot.multiply(F[2][self.sensor_bones], self.sensor_mount)


def orientation_term(poser: BodyPoser, F, q_target, weights, dofs):
    """Residuals (6·2·3,) and Jacobian (·, k) of the IMU orientation term (module notes, item 6).

    Parameters
    ----------
    poser : BodyPoser
    F : tuple
        :meth:`BodyPoser.frame` of the current pose.
    q_target : (6, 4) array
        Calibrated IMU orientations (virtual-sensor equivalent, world), role order.
    weights : (6,) array
        w_b per sensor (0 switches a sensor off; NaN sensors are switched off).
    dofs : (k,) int
        DOFs optimized.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> body = load()
    >>> poser = BodyPoser(body)
    >>> ch = np.zeros(body.n_channels)
    >>> F = poser.frame(ch)
    >>> r, J = orientation_term(poser, F, poser.sensors(F), np.ones(6), np.arange(poser.sk.n_dofs))
    >>> float(np.abs(r).max()) < 1e-12, J.shape
    (True, (36, 96))
    """
    qm = poser.sensors(F)
    A = F[4]
    w = np.asarray(weights, dtype=float).copy()
    qt = np.asarray(q_target, dtype=float)
    bad = ~np.all(np.isfinite(qt), axis=1)
    w[bad] = 0.0
    qt = np.where(bad[:, None], qm, qt)
    E = np.eye(3)[:2]  # sensor x and y axes
    Rm = rot.to_matrix(qm)  # (6,3,3)
    Rt = rot.to_matrix(qt)
    vm = np.einsum("sij,aj->sai", Rm, E)  # (6,2,3)
    vt = np.einsum("sij,aj->sai", Rt, E)
    sw = np.sqrt(np.maximum(w, 0.0))[:, None, None]
    r = (sw * (vm - vt)).reshape(-1)
    dofs = np.asarray(dofs)
    moves = poser.desc[poser.dof_bone[dofs]][:, poser.sensor_bones].T  # (6, k): DOF k moves sensor s
    rotk = poser.dof_rot[dofs]
    J = np.cross(A[dofs][None, None, :, :], vm[:, :, None, :])  # (6,2,k,3)
    J = J * (moves * rotk[None, :])[:, None, :, None] * sw[..., None]
    return r, np.transpose(J, (0, 1, 3, 2)).reshape(-1, len(dofs))


# ------------------------------------------------------------------------------- optimization
@dataclass
class FrameData:
    """Depth cues of one frame: the person's points (K, 3) with their k-d tree, the extrema (E, 3)
    and their geodesic distances (E,), and the centre (3,)."""

    points: np.ndarray
    tree: cKDTree
    extrema: np.ndarray
    geodesic: np.ndarray
    centre: np.ndarray
    labels: list = field(default_factory=list)
    sample: np.ndarray | None = None  # (n_data, 3) data→model points


def _correspondences(poser, F, ch, frame: FrameData, model_idx, cand_idx, opts):
    """Residual blocks of eq. 6.4/6.5-style correspondences: returns (r, vertex index, sign, weight)."""
    Vm = poser.vertices(F, model_idx)
    d, j = frame.tree.query(Vm)
    ok = d < opts.max_dist
    r1 = (Vm - frame.points[j])[ok]
    i1 = model_idx[ok]
    Vc = poser.vertices(F, cand_idx)
    ctree = cKDTree(Vc)
    data = frame.sample if frame.sample is not None else np.zeros((0, 3))
    pts = np.concatenate([frame.extrema, data]) if len(frame.extrema) else data
    wts = np.concatenate([np.full(len(frame.extrema), opts.extrema_weight), np.ones(len(data))])
    d2, j2 = ctree.query(pts)
    ok2 = d2 < opts.max_dist
    r2 = (Vc[j2] - pts)[ok2]
    i2 = cand_idx[j2[ok2]]
    w2 = wts[ok2]
    return r1, i1, r2, i2, w2, float(np.mean(d)) if len(d) else np.inf, float(np.mean(d2)) if len(d2) else np.inf


def alignment_energy(poser: BodyPoser, channels, frame: FrameData, model_idx, cand_idx) -> float:
    """d(M_χ, M_I) = d_{M→I} + d_{I→M} (eq. 6.3–6.5) with the given model and data point sets."""
    F = poser.frame(channels)
    Vm = poser.vertices(F, model_idx)
    d1 = frame.tree.query(Vm)[0] if len(model_idx) else np.array([np.inf])
    pts = np.concatenate([frame.extrema, frame.sample]) if frame.sample is not None else frame.extrema
    Vc = poser.vertices(F, cand_idx)
    d2 = cKDTree(Vc).query(pts)[0] if len(pts) and len(cand_idx) else np.array([np.inf])
    return float(np.mean(d1) + np.mean(d2))


def local_optimize(poser: BodyPoser, channels, frame: FrameData, model_idx, cand_idx, cols, opts: FusionOptions,
                   q_target=None, sensor_weights=None):
    """Levenberg–Marquardt over the channels ``cols`` (the generative step, §6.3), ICP-style.

    Returns the optimized channels (C,). Correspondences are re-found every iteration; the
    orientation term is added when ``q_target`` is given.
    """
    ch = np.array(channels, dtype=float)
    ch0 = ch.copy()
    cols = np.asarray(cols, dtype=np.int64)
    if cols.size == 0:
        return ch
    # DOFs of the optimized channels (one DOF per channel in the body skeleton)
    chan_to_dof = np.full(poser.body.n_channels, -1, dtype=np.int64)
    chan_to_dof[poser.dof_channel] = np.arange(poser.dof_channel.size)
    dofs = chan_to_dof[cols]
    lam = opts.damping
    for _ in range(int(opts.iterations)):
        F = poser.frame(ch)
        r1, i1, r2, i2, w2, _, _ = _correspondences(poser, F, ch, frame, model_idx, cand_idx, opts)
        blocks_r, blocks_J = [], []
        if len(i1):
            blocks_r.append(r1.reshape(-1) / np.sqrt(max(len(i1), 1)))
            blocks_J.append(poser.jacobian(F, i1, dofs).reshape(-1, dofs.size) / np.sqrt(max(len(i1), 1)))
        if len(i2):
            sw = np.sqrt(w2 / w2.sum())
            blocks_r.append((r2 * sw[:, None]).reshape(-1))
            blocks_J.append((poser.jacobian(F, i2, dofs) * sw[:, None, None]).reshape(-1, dofs.size))
        if q_target is not None and sensor_weights is not None:
            ro, Jo = orientation_term(poser, F, q_target, sensor_weights, dofs)
            blocks_r.append(ro)
            blocks_J.append(Jo)
        if not blocks_r:
            break
        r = np.concatenate(blocks_r)
        J = np.concatenate(blocks_J)
        H = J.T @ J
        g = J.T @ r + opts.prior * (ch[cols] - ch0[cols])
        H[np.diag_indices_from(H)] += lam * np.diag(H) + opts.prior + 1e-9
        try:
            step = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            break
        step = np.clip(step, -0.3, 0.3)
        ch[cols] += step
        if np.max(np.abs(step)) < 1e-4:
            break
    return ch


# ------------------------------------------------------------------------------------ tracker
@dataclass
class FrameResult:
    """One tracked frame: the pose, which lookup won, ε, Δ, visibility, energies and timing."""

    channels: np.ndarray
    ok: bool = True
    lookup: str = ""  # "depth" | "inertial" | "" (no lookup)
    eps: float = np.inf
    delta: float = np.inf
    visibility: np.ndarray = field(default_factory=lambda: np.full(len(PART_NAMES), np.nan))
    energy: float = np.inf
    start: str = ""  # "db" | "last": which optimization won the late fusion
    heading: float = np.nan
    seconds: float = 0.0


class FusionTracker:
    """The per-frame loop of thesis ch. 6 (module notes). Feed frames with :meth:`step`.

    Parameters
    ----------
    body : BodyModel
    phi : (R,) array or None
        Shape of the tracked person (None: the mean body — the generic Baak-style tracker).
    database : PoseDatabase
        Built for the same φ.
    intrinsics, camera_pose
        The depth camera (camera → world).
    options : FusionOptions
    eps_ref : (5,) array, optional
        ε̄ of the subject (:func:`~motionfusion.tracking.inertial.extrema_reference`); without
        it ε is +inf (the depth lookup is never trusted by the hybrid selection).
    calibration_pose : (C,) array, optional
        The pose during the IMU calibration; with ``q_calibration`` (6, 4), the calibrated IMU
        orientations at that moment, it defines eq. 6.1's t₀ (else the first tracked frame does).
    """

    def __init__(self, body, phi, database: PoseDatabase, intrinsics, camera_pose, options: FusionOptions = FusionOptions(),
                 *, eps_ref=None, calibration_pose=None, q_calibration=None, extrema_options=None):
        if options.fusion not in FUSION_MODES:
            raise ParameterError(f"fusion: expected one of {', '.join(FUSION_MODES)}, got {options.fusion!r}")
        if options.lookup not in LOOKUPS:
            raise ParameterError(f"lookup: expected one of {', '.join(LOOKUPS)}, got {options.lookup!r}")
        if options.heading not in ("imu", "depth"):
            raise ParameterError(f"heading: expected 'imu' or 'depth', got {options.heading!r}")
        if not options.imu and (options.lookup != "depth" or options.heading != "depth"):
            raise ParameterError("without IMUs the lookup must be 'depth' and the heading 'depth'")
        self.body, self.db, self.opts = body, database, options
        self.phi = body._phi(phi)
        self.intr, self.cam = intrinsics, as_pose(camera_pose)
        self.poser = BodyPoser(body, self.phi)
        self.eps_ref = None if eps_ref is None else np.asarray(eps_ref, dtype=float)
        self.rng = np.random.default_rng(options.seed)
        self.part_ch = part_channels(body)
        frozen = set()
        for b in FROZEN_BONES:
            frozen |= {body.channel_names.index(f"{b}.{a}") for a in ("rx", "ry", "rz")}
        self.free = np.array([c for c in range(body.n_channels) if c not in frozen])
        self.part_of_vertex = body.decimated.parts
        self.last = None
        self.last_front = None
        self.t0 = None  # (q_χ,root(t0), q_S,root(t0), f(t0))
        if calibration_pose is not None and q_calibration is not None:
            self._set_t0(np.asarray(calibration_pose, dtype=float), np.asarray(q_calibration, dtype=float))
        from .extrema import ExtremaOptions
        self.ex_opts = extrema_options or ExtremaOptions()

    # -- heading
    def _front_of(self, channels) -> np.ndarray:
        F = self.poser.frame(channels)
        f = F[2][0]
        v = rot.rotate(f, [1.0, 0.0, 0.0])
        v[2] = 0.0
        return v / (np.linalg.norm(v) or 1.0)

    def _set_t0(self, pose, q_imu):
        qv = self.poser.sensors(self.poser.frame(pose))
        self.t0 = (qv[0], q_imu[0], self._front_of(pose))

    def _imu_heading(self, q_imu) -> float:
        qv0, qs0, f0 = self.t0
        dq = rot.multiply(rot.conjugate(qs0), q_imu[0])
        qv = rot.multiply(qv0, dq)
        f = rot.rotate(rot.multiply(qv, rot.conjugate(qv0)), f0)
        return float(heading_angle(f))

    # -- lookups
    def _depth_query(self, ex, yaw, centre, predicted):
        c = np.asarray(centre, float).copy()
        away = c - self.cam.t
        away[2] = 0.0
        c += SURFACE_BIAS * away / (np.linalg.norm(away) or 1.0)
        Rz = rot.from_axis_angle([0.0, 0.0, 1.0], -yaw)
        lab = ex.labelled()
        feat = np.empty((5, 3))
        for k, n in enumerate(_LABELS):
            if n in lab:
                feat[k] = rot.rotate(Rz, lab[n] - c)
            elif predicted is not None:
                feat[k] = predicted[k]
            else:
                feat[k] = self.db.extrema.features.mean(axis=0).reshape(5, 3)[k]
        _, i = self.db.extrema.query(feat.reshape(-1))
        return int(i[0, 0]), c

    def _place(self, k, yaw, centre, q_trunk=None):
        """Database pose k turned to heading ``yaw`` (or, with the trunk IMU's world orientation
        ``q_trunk``, rotated so that its virtual trunk sensor matches it: heading and inclination)
        with its body centre over the data centre."""
        ch = np.array(self.db.channels[k])
        if q_trunk is not None:
            names = self.body.channel_names
            ir = [names.index(c) for c in ("root.rz", "root.ry", "root.rx")]
            q_root = rot.from_euler("ZYX", ch[ir])
            qv = self.poser.sensors(self.poser.frame(ch))[0]
            q_new = rot.multiply(rot.multiply(q_trunk, rot.conjugate(qv)), q_root)
            ch[ir] = rot.to_euler("ZYX", q_new)
            yaw = float(ch[ir[0]])
            ch[ir[0]] = 0.0
        off = rot.rotate(rot.from_axis_angle([0.0, 0.0, 1.0], yaw), self.db.extrema.centre[k])
        xy = centre[:2] - off[:2]
        return place_pose(self.body, ch, yaw, xy)

    # -- step
    def step(self, depth, q_imu=None, mask=None) -> FrameResult:
        """Track one depth frame (H, W) metres with calibrated IMU orientations (6, 4) (role order, world)."""
        from .extrema import estimate_heading, frame_grid, geodesic_extrema

        t_start = time.perf_counter()
        o = self.opts
        use_imu = o.imu and q_imu is not None and np.all(np.isfinite(q_imu))
        grid = frame_grid(depth, self.intr, self.cam, mask, options=self.ex_opts)
        if grid is None:
            ch = self.last if self.last is not None else np.full(self.body.n_channels, np.nan)
            return FrameResult(np.array(ch), ok=False, seconds=time.perf_counter() - t_start)
        # heading
        yaw = np.nan
        if o.heading == "imu" and use_imu:
            if self.t0 is None and self.last is not None:
                self._set_t0(self.last, q_imu)
            if self.t0 is not None:
                yaw = self._imu_heading(q_imu)
        if not np.isfinite(yaw):
            f = estimate_heading(grid, self.cam.t, previous=self.last_front, options=self.ex_opts)
            yaw = float(heading_angle(f))
        front = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        self.last_front = front
        pred = None
        if self.last is not None:
            tips = _effectors(self.body, self.phi, self.last[None])[0]
            pred_dict = {n: tips[k] for k, n in enumerate(_LABELS)}
        else:
            pred_dict = None
        ex = geodesic_extrema(depth, self.intr, self.cam, mask, options=self.ex_opts, grid=grid, heading=front,
                              predicted=pred_dict)
        centre = grid.centre
        if self.last is not None:
            Rz = rot.from_axis_angle([0.0, 0.0, 1.0], -yaw)
            c = centre.copy()
            pred = rot.rotate(Rz, tips - c)
        # discriminative step
        k_depth, k_imu, lookup = -1, -1, ""
        eps = extrema_reliability(ex.geodesic[:5], self.eps_ref) if self.eps_ref is not None and len(ex.geodesic) \
            else np.inf
        delta = np.inf
        qrel_s = None
        if o.lookup in ("depth", "hybrid"):
            k_depth, _ = self._depth_query(ex, yaw, centre, pred)
        if use_imu and o.lookup in ("inertial", "hybrid"):
            qrel_s = relative_orientations(q_imu)
            _, ii = self.db.inertial.query(inertial_features(q_imu, self.db.inertial.axes))
            k_imu = int(ii[0, 0])
        if o.lookup == "hybrid" and k_depth >= 0 and qrel_s is not None:
            delta = float(orientation_discrepancy(self.db.inertial.q_rel[k_depth], qrel_s))
            use_depth = bool(select_lookup(eps, delta, tau1=o.tau1, tau2=o.tau2))
        else:
            use_depth = o.lookup == "depth" or k_imu < 0
        k_db = k_depth if use_depth else k_imu
        lookup = "depth" if use_depth else "inertial"
        chi_s = self._place(k_imu, yaw, centre, q_imu[0]) if k_imu >= 0 else None
        chi_db = self._place(k_db, yaw, centre) if use_depth else chi_s
        # visibility model of χ^DB
        vis = render_visibility(self.body, self.phi, chi_db, self.intr, self.cam)
        if o.visibility:
            parts = vis.parts(o.tau3) or ("body",)
        else:
            parts = PART_NAMES
        act_all = np.concatenate([self.part_ch[p] for p in parts])
        inact = np.setdiff1d(np.arange(self.body.n_channels), act_all)
        act = np.intersect1d(act_all, self.free)
        # correspondence sets: visible vertices of the active parts
        pidx = [PART_NAMES.index(p) for p in parts]
        vv = np.nonzero(vis.vertices & np.isin(self.part_of_vertex, pidx))[0]
        if vv.size < 10:
            vv = np.nonzero(np.isin(self.part_of_vertex, pidx))[0]
        model_idx = self.rng.choice(vv, size=min(o.n_model, vv.size), replace=False)
        cand_idx = vv if vv.size <= 800 else self.rng.choice(vv, size=800, replace=False)
        pts = grid.points[grid.valid]
        sample = pts[self.rng.choice(len(pts), size=min(o.n_data, len(pts)), replace=False)]
        fd = FrameData(pts, cKDTree(pts), ex.points[:5], ex.geodesic[:5], centre, ex.labels, sample)
        # orientation term
        energy_mode = o.fusion in ("energy", "both") and use_imu
        q_t = w_s = None
        cols = act
        if energy_mode:
            q_t = q_imu
            vb = np.nan_to_num(vis.fraction[self.poser.sensor_parts], nan=0.0)
            w_s = o.orientation_weight * (o.orientation_alpha + (1 - o.orientation_alpha) * (1.0 - vb))
            cols = self.free
        # inactive channels from the inertial lookup (thesis §6.5)
        def _fill(ch):
            ch = np.array(ch)
            if chi_s is not None and not energy_mode:
                ch[inact] = chi_s[inact]
            return ch

        starts = [("db", _fill(chi_db))]
        if self.last is not None:
            starts.append(("last", _fill(self.last)))
        best = None
        for name, ch0 in starts:
            ch = local_optimize(self.poser, ch0, fd, model_idx, cand_idx, cols, o, q_t, w_s)
            e = alignment_energy(self.poser, ch, fd, model_idx, cand_idx)
            if best is None or e < best[1]:
                best = (name, e, ch)
        name, e, ch = best
        if not energy_mode and chi_s is not None:
            ch[inact] = chi_s[inact]
        self.last = ch
        return FrameResult(ch, True, lookup, float(eps), float(delta), vis.fraction, e, name, yaw,
                           time.perf_counter() - t_start)


def track_fused(depth, intrinsics, camera_pose, body, phi, database: PoseDatabase, q_imu=None, *,
                options: FusionOptions = FusionOptions(), eps_ref=None, calibration_pose=None, q_calibration=None,
                masks=None, progress=False):
    """Track a depth sequence (N, H, W) with IMU orientations (N, 6, 4) (calibrated, role order, or None).

    Returns the channels (N, C) and the list of :class:`FrameResult`.
    """
    tr = FusionTracker(body, phi, database, intrinsics, camera_pose, options, eps_ref=eps_ref,
                       calibration_pose=calibration_pose, q_calibration=q_calibration)
    out = []
    for n in progress_track(range(len(depth)), progress=progress, total=len(depth), desc="tracking"):
        out.append(tr.step(np.asarray(depth[n], dtype=float), None if q_imu is None else q_imu[n],
                           None if masks is None else masks[n]))
    return np.stack([r.channels for r in out]), out


def add_fusion_args(sp) -> None:
    """Add ``--imu [IMU_FILE]``, ``--imu-offset S``, ``--imu-calibration JSON`` and ``--fusion`` to a
    ``track`` sub-parser (called by the depth tracker's CLI)."""
    sp.add_argument("--imu", nargs="?", const="", default=None, metavar="IMU_FILE",
                    help="fuse IMUs (thesis ch. 6): from the recording's /imu group (no value) or a separate IMU file")
    sp.add_argument("--imu-offset", type=float, default=None, metavar="S",
                    help="clock offset in s (time_depth = time_IMU + S); default: from the calibration, else 0")
    sp.add_argument("--imu-calibration", default=None, metavar="JSON",
                    help="IMU↔camera calibration (motionfusion Calibration JSON); default: from standing still at the start")
    sp.add_argument("--fusion", choices=FUSION_MODES, default="select",
                    help="select: thesis lookup selection (eq. 6.8); energy: IMU orientation term in the "
                         "optimization; both")
