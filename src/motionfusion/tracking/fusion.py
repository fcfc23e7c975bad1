"""Depth + IMU fusion tracker (thesis ch. 6) and an IMU orientation term in the local optimization (§6.7).

Built on the depth tracker (:mod:`.tracker`, :mod:`.extrema`, :mod:`.posedb`, :mod:`.optimize`).
Per depth frame (Figure 6.3 of the thesis):

1. **Depth cues** — foreground (:meth:`.tracker.Tracker.foreground`), the person's grid
   (:func:`.extrema.frame_grid`) and the geodesic extrema (:func:`.extrema.geodesic_extrema`),
   labelled with the body's front direction.
2. **Heading** (eq. 6.1) from the trunk IMU: f(t) = q_χ,root(t) ∘ q̄_χ,root(t₀)[f(t₀)] with
   q_χ,root(t) = q_χ,root(t₀) ∘ q̄_S,root(t₀) ∘ q_S,root(t); t₀ is the IMU calibration (standing
   still, :mod:`.imu_calibration`) or the first tracked frame. The depth-only variants use the
   depth estimate (:func:`.extrema.estimate_heading`).
3. **Discriminative step** (§6.4): depth lookup χ_I^DB (:meth:`.tracker.Tracker.lookup`: the five
   labelled extrema relative to the body centre, normalized by the heading, in the pose
   database's k-d tree), inertial lookup χ_S^DB (:class:`.inertial.InertialIndex` over the same
   database's poses: stacked bone directions relative to the trunk sensor), reliability ε (6.6)
   and Δ (6.7), selection (6.8) with τ₁ = 1.15, τ₂ = 4.0 — or one lookup only (dDB / iDB).
   The inertial hypothesis is turned so that its virtual trunk sensor matches the measured one
   (heading *and* inclination: relative features cannot tell standing from lying, the trunk
   sensor can), and placed at the observed body centre.
4. **Visibility model** (§6.2) of χ^DB: V_b (eq. 6.2, :func:`.optimize.part_visibility` of the
   z-buffer depth test), 𝓑_vis = {b : V_b > τ₃}, χ_act = ⋃ χ_b (:func:`.visibility.part_active_channels`)
   restricted to the bones the depth tracker optimizes at all.
5. **Generative step** (§6.3, :func:`.optimize.optimize_pose` with ``active`` = χ_act) from χ^DB and
   from the last pose; the lower energy (eq. 6.3) wins (**late fusion**, §6.5); channels outside
   χ_act are taken from χ_S^DB.
6. **Orientation term** (beyond the thesis, its §6.7 outlook; ``orientation=True``): for every
   sensor b, residuals √w_b (R_χ,b e_i − R_S,b e_i), i ∈ {x, y} — the sensor's x axis runs along
   the bone, y fixes the twist about it (the rotational ambiguity of §6.1.1) — with R_χ,b the
   model's virtual sensor (bone rotation ∘ mounting) and R_S,b the calibrated IMU orientation.
   Jacobian: ∂(R e)/∂θ_k = a_k × (R e) for every revolving DOF k above the sensor's bone.
   Weight w_b = λ_o (α + (1 − α)(1 − V_b)): hidden parts lean on their IMU fully, visible ones
   by the share α. With the term the whole body (every channel the depth tracker optimizes) is
   optimized: hidden limbs follow their sensors instead of being copied from the database.
   :func:`optimize_pose_imu` is :func:`.optimize.optimize_pose` with these rows as ``extra_rows``.

Variants (:class:`FusionOptions`): ``lookup`` = ``"depth"`` (dDB), ``"inertial"`` (iDB),
``"hybrid"`` (hDB, the thesis); ``orientation`` adds the term. The CLI's ``--fusion`` maps
``select`` → hybrid lookup, ``energy`` → depth lookup + term, ``both`` → hybrid + term.

NaN: a frame without a person fails (NaN pose, as in the depth tracker); a NaN IMU sample turns
the inertial lookup, the IMU heading and the orientation term off for that frame.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import rotations as rot
from ..body.model import PART_NAMES
from ..errors import ParameterError
from ..progress import track as progress_track
from ..sensors.depth_camera import CameraPose
from ..sensors.layouts import layout as resolve_layout
from .extrema import LABELS, estimate_heading, frame_grid, geodesic_extrema
from .inertial import (DEFAULT_TAU1, DEFAULT_TAU2, InertialIndex, extrema_reliability, heading_angle,
                       inertial_features, orientation_discrepancy, relative_orientations, select_lookup, sensor_order)
from .optimize import FrameData, OptimOptions, OptimResult, optimize_pose, part_visibility, visible_samples
from .posedb import PoseDatabase
from .tracker import WINNERS, TrackerOptions, Tracker, TrackResult, _late_fusion_winner, start_pose
from .visibility import DEFAULT_TAU3, part_active_channels

__all__ = ["FUSION_MODES", "LOOKUPS", "FusionOptions", "FusionFrame", "SensorRig", "orientation_term",
           "optimize_pose_imu", "FusionTracker", "track_fused", "fusion_options", "add_fusion_args"]

FUSION_MODES = ("select", "energy", "both")
LOOKUPS = ("hybrid", "depth", "inertial")


class FusionOptions(NamedTuple):
    """Options of the fusion tracker (lengths in metres, angles in radians).

    Parameters
    ----------
    lookup : {"hybrid", "depth", "inertial"}
        hDB (eq. 6.8, the thesis), dDB or iDB.
    orientation : bool
        Add the IMU orientation term to the local optimization.
    heading : {"imu", "depth"}
        Heading from the trunk IMU (eq. 6.1) or estimated from the torso points.
    visibility : bool
        Optimize χ_act only (False: every channel the depth tracker moves).
    tau1 : float
        ε threshold of eq. 6.8 (m).
    tau2 : float
        Δ threshold of eq. 6.8 (rad).
    tau3 : float
        Visible-part threshold (§6.2).
    orientation_weight : float
        λ_o of the orientation term (m² per unit-vector residual²).
    orientation_alpha : float
        Share of λ_o that visible parts keep.
    fill_hidden : bool
        Channels outside χ_act from χ_S^DB (§6.5); False keeps the start pose's.
    tracker : TrackerOptions
        The depth tracker's options (extrema, optimizer, floor).

    Examples
    --------
    >>> o = FusionOptions(lookup="depth")
    >>> o.lookup, o.tau1, o.tracker.mode
    ('depth', 1.15, 'fusion')
    """

    lookup: str = "hybrid"  #: hybrid (hDB, eq. 6.8) | depth (dDB) | inertial (iDB)
    orientation: bool = False  #: add the IMU orientation term to the local optimization
    heading: str = "imu"  #: imu (eq. 6.1) | depth (estimated from the torso points)
    visibility: bool = True  #: optimize χ_act only (False: every channel the depth tracker moves)
    tau1: float = DEFAULT_TAU1  #: ε threshold of eq. 6.8 [m]
    tau2: float = DEFAULT_TAU2  #: Δ threshold of eq. 6.8 [rad]
    tau3: float = DEFAULT_TAU3  #: visible-part threshold (§6.2)
    orientation_weight: float = 0.002  #: λ_o of the orientation term [m² per unit-vector residual²]
    orientation_alpha: float = 0.5  #: share of λ_o that visible parts keep
    fill_hidden: bool = True  #: channels outside χ_act from χ_S^DB (§6.5); False keeps the start pose's
    tracker: TrackerOptions = TrackerOptions()  #: the depth tracker's options (extrema, optimizer, floor)


def fusion_options(*, mode: str = "select", **kw) -> FusionOptions:
    """Options for the CLI's ``--fusion`` modes: select (thesis), energy (term + depth lookup), both.

    Parameters
    ----------
    mode : {"select", "energy", "both"}
        The CLI mode.
    **kw
        Further :class:`FusionOptions` fields (they win over the mode's).

    Returns
    -------
    options : FusionOptions

    Raises
    ------
    ParameterError
        An unknown mode.

    Examples
    --------
    >>> o = fusion_options(mode="both")
    >>> o.lookup, o.orientation
    ('hybrid', True)
    """
    if mode not in FUSION_MODES:
        raise ParameterError(f"--fusion: expected one of {', '.join(FUSION_MODES)}, got {mode!r}")
    base = {"select": dict(lookup="hybrid", orientation=False), "energy": dict(lookup="depth", orientation=True),
            "both": dict(lookup="hybrid", orientation=True)}[mode]
    base.update(kw)
    return FusionOptions(**base)


# --------------------------------------------------------------------------- orientation term
@dataclass
class SensorRig:
    """The six ``thesis-ch6`` virtual sensors on the body skeleton (role order: root, larm, rarm,
    lleg, rleg, head): bone index, mounting (sensor → bone) and the visibility part of each.

    Parameters
    ----------
    bones : ndarray of int, shape (6,)
        The bone each sensor sits on.
    mount : ndarray, shape (6, 4)
        Mountings, sensor → bone.
    parts : ndarray of int, shape (6,)
        Index into :data:`~motionfusion.body.PART_NAMES` of each sensor's part.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> sr = SensorRig.build(body)
    >>> [body.bone_names[b] for b in sr.bones]
    ['thorax', 'lradius', 'rradius', 'ltibia', 'rtibia', 'head']
    >>> Q, _ = body.skeleton().forward_kinematics(np.zeros((1, body.n_channels)))
    >>> sr.orientations(Q[0]).shape
    (6, 4)
    """

    bones: np.ndarray
    mount: np.ndarray
    parts: np.ndarray

    @classmethod
    def build(cls, body, phi=None, *, sensors="thesis-ch6") -> "SensorRig":
        """The sensors of layout ``sensors`` resolved on ``body.skeleton(phi)``, in role order.

        Parameters
        ----------
        body : BodyModel
        phi : array_like, shape (R,), optional
        sensors : str
            A six-sensor layout with the thesis's roles.

        Returns
        -------
        rig : SensorRig
        """
        specs = resolve_layout(body.skeleton(phi), sensors)
        specs = [specs[i] for i in sensor_order([s.name for s in specs])]
        parts = np.array([PART_NAMES.index(p) for p in ("body", "larm", "rarm", "lleg", "rleg", "body")])
        return cls(np.array([s.bone for s in specs]), np.stack([s.rotation for s in specs]), parts)

    def orientations(self, Q) -> np.ndarray:
        """World orientations (6, 4) of the virtual sensors from bone world rotations Q (B, 4)."""
        return rot.multiply(np.asarray(Q)[self.bones], self.mount)


def orientation_term(sensors: SensorRig, Q, A, dof_bone, dof_kind, desc, cols, q_target, weights):
    """Residuals (36,) and Jacobian (36, k) of the IMU orientation term (module notes, item 6).

    Parameters
    ----------
    sensors : SensorRig
    Q : array_like, shape (B, 4)
        Bone world rotations of the current pose (:meth:`.optimize.BodyRig.transforms`).
    A : array_like, shape (D, 3)
        The DOFs' world axes at that pose.
    dof_bone, dof_kind : array_like of int, shape (D,)
        Bone and kind (0 revolving) of every DOF.
    desc : array_like, shape (B, B)
        ``desc[b, c] = 1`` if bone c is b or below b.
    cols : array_like of int, shape (k,)
        The DOFs optimized.
    q_target : array_like, shape (6, 4)
        Calibrated IMU orientations (virtual-sensor equivalent, world), role order.
    weights : array_like, shape (6,)
        w_b per sensor; NaN sensors are switched off.

    Returns
    -------
    r : ndarray, shape (36,)
        √w_b (R_χ,b e_i − R_S,b e_i) for the six sensors and i ∈ {x, y}, stacked.
    J : ndarray, shape (36, k)
        ∂r/∂θ for the DOF columns ``cols``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> from motionfusion.tracking.optimize import BodyRig
    >>> body = load()
    >>> rig = BodyRig.build(body, None, n_model=50)
    >>> sr = SensorRig.build(body)
    >>> Q, P, A, O, R, t = rig.transforms(np.zeros(body.n_channels))
    >>> cols = np.arange(len(rig.dof_bone))
    >>> r, J = orientation_term(sr, Q, A, rig.dof_bone, rig.dof_kind, rig.desc, cols, sr.orientations(Q), np.ones(6))
    >>> float(np.abs(r).max()) < 1e-12, J.shape
    (True, (36, 96))
    """
    qm = sensors.orientations(Q)
    w = np.asarray(weights, dtype=float).copy()
    qt = np.asarray(q_target, dtype=float)
    bad = ~np.all(np.isfinite(qt), axis=1)
    w[bad] = 0.0
    qt = np.where(bad[:, None], qm, qt)
    E = np.eye(3)[:2]  # the sensor's x and y axes
    vm = np.einsum("sij,aj->sai", rot.to_matrix(qm), E)  # (6, 2, 3)
    vt = np.einsum("sij,aj->sai", rot.to_matrix(qt), E)
    sw = np.sqrt(np.maximum(w, 0.0))[:, None, None]
    r = (sw * (vm - vt)).reshape(-1)
    cols = np.asarray(cols, dtype=np.int64)
    moves = np.asarray(desc)[np.asarray(dof_bone)[cols]][:, sensors.bones].T  # (6, k): DOF moves sensor
    gate = moves * (np.asarray(dof_kind)[cols] == 0)[None, :]
    J = np.cross(np.asarray(A)[cols][None, None, :, :], vm[:, :, None, :])  # (6, 2, k, 3)
    J = J * gate[:, None, :, None] * sw[..., None]
    return r, np.transpose(J, (0, 1, 3, 2)).reshape(-1, cols.size)


def optimize_pose_imu(rig, ch0, fd: FrameData, *, sensors: SensorRig, q_target, weights, vis=None, active=None,
                      lo=None, hi=None, options: OptimOptions = OptimOptions()) -> OptimResult:
    """:func:`.optimize.optimize_pose` with the IMU orientation term added to the normal equations.

    Same correspondences, robust weights, damping, step limit and joint limits; the rows of
    :func:`orientation_term` are stacked under the depth rows (``extra_rows``). Returns the energy
    of eq. 6.3 (the depth part only, so that results with and without the term compare).

    Parameters
    ----------
    rig : BodyRig
    ch0 : array_like, shape (C,)
        Start pose, finite.
    fd : FrameData
    sensors : SensorRig, keyword-only
    q_target : array_like, shape (6, 4), keyword-only
        Calibrated IMU orientations (world, role order); a NaN row switches that sensor off.
    weights : array_like, shape (6,), keyword-only
        w_b per sensor.
    vis : ndarray of bool, shape (S,), optional, keyword-only
        Visibility of the samples (computed at ``ch0`` if None).
    active : array_like of int, optional, keyword-only
        Channels to optimize (default all).
    lo, hi : array_like, shape (C,), optional, keyword-only
        Joint limits.
    options : OptimOptions, keyword-only

    Returns
    -------
    result : OptimResult

    Raises
    ------
    ParameterError
        NaN in the start pose.

    Examples
    --------
    Without any depth correspondence the IMU rows alone turn the left forearm to its sensor:

    >>> from motionfusion import rotations as rot
    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.extrema import FrameGrid
    >>> from motionfusion.tracking.optimize import BodyRig
    >>> body, n = load(), 160 * 120
    >>> rig, sr, ch = BodyRig.build(body, None, n_model=300), SensorRig.build(body), np.zeros(body.n_channels)
    >>> bent = ch.copy(); bent[body.channel_names.index("lradius.rx")] = 0.6          # the elbow bent
    >>> target = sr.orientations(rig.transforms(bent)[0])
    >>> nothing = FrameGrid(np.full((n, 3), np.nan), np.zeros(n, bool), np.full(n, np.inf), 160, 120, 2, np.zeros(3))
    >>> fd = FrameData.make(nothing, np.zeros((0, 3)), np.zeros(0), preset("kinect_v1_320x240"),
    ...                     look_at([3.0, 0, 1.0], [0, 0, 0.8]))
    >>> r = optimize_pose_imu(rig, ch, fd, sensors=sr, q_target=target, weights=np.ones(6),
    ...                       vis=np.zeros(300, bool), options=OptimOptions(iterations=10))
    >>> bool(rot.angle_between(sr.orientations(rig.transforms(r.channels)[0])[1], target[1]) < 1e-3)
    True
    """
    ch = np.array(ch0, dtype=float)
    if not np.all(np.isfinite(ch)):
        raise ParameterError("optimize_pose_imu: the start pose has NaN channels")
    if vis is None:
        cam = CameraPose(rot.from_matrix(fd.cam_R), fd.cam_t)
        vis = visible_samples(rig, ch, fd.intrinsics, cam, scale=options.visibility_scale)[0]
    active = np.asarray(active if active is not None else np.arange(rig.n_channels), np.int64)

    def imu_rows(Q, A, cols):
        return orientation_term(sensors, Q, A, rig.dof_bone, rig.dof_kind, rig.desc, cols, q_target, weights)

    return optimize_pose(rig, ch, fd, vis=vis, active=active, lo=lo, hi=hi, options=options, extra_rows=imu_rows)


# ------------------------------------------------------------------------------------ tracker
@dataclass
class FusionFrame:
    """Fusion details of one frame: which lookup won, ε, Δ, the heading, visible parts.

    Parameters
    ----------
    lookup : {"depth", "inertial", ""}
        The lookup whose pose was used ("" none).
    eps : float
        ε (eq. 6.6, m; inf without a reference or extrema).
    delta : float
        Δ (eq. 6.7, rad; inf without both lookups).
    heading : float
        The front's yaw (rad).
    active_parts : tuple of str
        The visible parts whose channels were optimized.
    db_depth, db_inertial : int
        Database poses of the two lookups (−1 none).
    chi_depth, chi_inertial : ndarray, shape (C,), optional
        The placed hypotheses χ_I^DB and χ_S^DB.

    Examples
    --------
    >>> f = FusionFrame()
    >>> f.lookup, f.eps, f.db_depth
    ('', inf, -1)
    """

    lookup: str = ""  # "depth" | "inertial" | ""
    eps: float = np.inf
    delta: float = np.inf
    heading: float = np.nan
    active_parts: tuple = ()
    db_depth: int = -1
    db_inertial: int = -1
    chi_depth: np.ndarray | None = None  #: the placed depth-lookup hypothesis χ_I^DB (C,)
    chi_inertial: np.ndarray | None = None  #: the placed inertial-lookup hypothesis χ_S^DB (C,)


class FusionTracker:
    """The per-frame loop of thesis ch. 6 (module notes); feed frames with :meth:`step`.

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,), or None
        Shape of the tracked person.
    posedb : PoseDatabase
        The depth tracker's database for the same φ (:func:`.posedb.build_posedb`); the inertial
        index is built over its poses here.
    intrinsics, camera_pose
        The depth camera (camera → world).
    options : FusionOptions
    eps_ref : array_like, shape (5,), optional, keyword-only
        ε̄ of the subject (:func:`.inertial.extrema_reference`); without it ε = +inf, so the hybrid
        selection always takes the inertial lookup.
    calibration_pose : array_like, shape (C,), optional, keyword-only
        The pose during the IMU calibration, with ``q_calibration`` (6, 4) the calibrated IMU
        orientations then (role order): eq. 6.1's t₀. Without them the first tracked frame is t₀.
    q_calibration : array_like, shape (6, 4), optional, keyword-only
        See ``calibration_pose``.
    sensors : str, keyword-only
        The six-sensor layout (``thesis-ch6``).

    Raises
    ------
    ParameterError
        An unknown lookup or heading source.

    Examples
    --------
    A database of one pose (the body's standard pose); a frame without a person fails:

    >>> from motionfusion.body import load
    >>> from motionfusion.motion import Motion
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.posedb import build_posedb
    >>> body = load()
    >>> db = build_posedb([Motion(body.skeleton(), np.zeros((2, body.n_channels)), 30.0)], body, render_offset=False)
    >>> ft = FusionTracker(body, None, db, preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8]))
    >>> res, info = ft.step(np.full((240, 320), np.nan), None)
    >>> res.failed, info.lookup, len(ft.inertial)                 # the inertial index holds the database's poses
    (True, '', 2)

    :func:`track_fused` runs it over a sequence (example there).
    """

    def __init__(self, body, phi, posedb: PoseDatabase, intrinsics, camera_pose,
                 *, options: FusionOptions = FusionOptions(), eps_ref=None, calibration_pose=None,
                 q_calibration=None, sensors="thesis-ch6"):
        o = options
        if o.lookup not in LOOKUPS:
            raise ParameterError(f"lookup: expected one of {', '.join(LOOKUPS)}, got {o.lookup!r}")
        if o.heading not in ("imu", "depth"):
            raise ParameterError(f"heading: expected 'imu' or 'depth', got {o.heading!r}")
        self.body, self.db, self.o = body, posedb, o
        self.base = Tracker(body, phi, posedb, intrinsics, camera_pose, options=o.tracker)
        self.phi = self.base.phi
        self.rig = self.base.rig
        self.pose = self.base.pose
        self.intr = intrinsics
        self.sensors = SensorRig.build(body, self.phi, sensors=sensors)
        self.inertial = InertialIndex.from_poses(body, self.phi, np.asarray(posedb.channels, float), sensors=sensors,
                                                 keep_channels=False)
        self.eps_ref = None if eps_ref is None else np.asarray(eps_ref, dtype=float)
        self.all_active = self.base.active  # channels the depth tracker optimizes
        self.rng = np.random.default_rng(o.tracker.seed)
        self.prev = self.prev2 = None
        self.t0 = None
        if calibration_pose is not None and q_calibration is not None:
            self._set_t0(np.asarray(calibration_pose, float), np.asarray(q_calibration, float))

    # -- heading (eq. 6.1)
    def _front_of(self, ch) -> np.ndarray:
        Q, P = self.rig.transforms(ch)[:2]
        return self.base._front_of(P)

    def _set_t0(self, pose, q_imu):
        Q = self.rig.transforms(pose)[0]
        self.t0 = (self.sensors.orientations(Q)[0], np.asarray(q_imu[0], float), self._front_of(pose))

    def imu_front(self, q_imu) -> np.ndarray:
        """The body's horizontal front (3,) from the trunk IMU of ``q_imu`` (6, 4) (eq. 6.1)."""
        qv0, qs0, f0 = self.t0
        qv = rot.multiply(qv0, rot.multiply(rot.conjugate(qs0), q_imu[0]))
        f = rot.rotate(rot.multiply(qv, rot.conjugate(qv0)), f0)
        f[2] = 0.0
        return f / (np.linalg.norm(f) or 1.0)

    # -- inertial hypothesis
    def _inertial_hypothesis(self, i, grid, q_trunk):
        view = grid.centre - self.pose.t
        view[2] = 0.0
        view /= np.linalg.norm(view) or 1.0
        up = np.array([0.0, 0.0, 1.0])
        c = grid.centre + self.db.centre_offset[0] * view + self.db.centre_offset[1] * up
        ch0 = self.db.hypothesis(int(i), 0.0, centre=np.zeros(3), rest_root=self.base.rest_root)
        Q = self.rig.transforms(ch0)[0]
        qv = self.sensors.orientations(Q)[0]
        # turn the pose so that its trunk sensor matches the measured one
        ir = [5, 4, 3]  # root.rz, root.ry, root.rx (the body's root: Rz·Ry·Rx)
        q_root = rot.from_euler("ZYX", ch0[ir])
        turn = rot.multiply(q_trunk, rot.conjugate(qv))
        ch = ch0.copy()
        ch[ir] = rot.to_euler("ZYX", rot.multiply(turn, q_root))
        # keep the body centre over the observed one: root = c + turn[root − c₀]
        root0 = ch0[0:3] + self.base.rest_root
        root = c + rot.rotate(turn, root0 - 0.0)
        ch[0:3] = root - self.base.rest_root
        return ch

    # -- one frame
    def step(self, z, q_imu=None):
        """Track one depth frame (H, W) [m] with calibrated IMU orientations (6, 4) (world, role order).

        Parameters
        ----------
        z : array_like, shape (H, W)
            Depth in metres, NaN = none.
        q_imu : array_like, shape (6, 4), optional
            Calibrated IMU orientations (world, role order); None or NaN: depth only.

        Returns
        -------
        result : FrameResult
            The depth tracker's per-frame result.
        info : FusionFrame
            Which lookup won, ε, Δ, the heading, the active parts.
        """
        t_start = time.perf_counter()
        o, b = self.o, self.base
        z = np.asarray(z, dtype=float)
        imu_ok = q_imu is not None and np.all(np.isfinite(q_imu))
        mask = b.foreground(z)
        grid = frame_grid(z, self.intr, self.pose, mask, options=o.tracker.extrema)
        if grid is None or grid.valid.sum() < o.tracker.min_nodes:
            self.prev = self.prev2 = None
            return b._failed(t_start), FusionFrame()
        front = None
        if o.heading == "imu" and imu_ok:
            if self.t0 is None and self.prev is not None:
                self._set_t0(self.prev, q_imu)
            if self.t0 is not None:
                front = self.imu_front(q_imu)
        if front is None:
            front = estimate_heading(grid, self.pose.t, up=b.up, previous=b.prev_front, options=o.tracker.extrema)
        pred = None
        if self.prev is not None:
            pe = self.rig.effector_points(self.prev)
            pred = {n: pe[k] for k, n in enumerate(LABELS)}
        ex = geodesic_extrema(z, self.intr, self.pose, options=o.tracker.extrema, grid=grid, heading=front,
                              predicted=pred)
        info = FusionFrame(heading=float(heading_angle(front)))
        # discriminative step
        if o.heading == "imu" and imu_ok:
            b.prev_front = None  # the IMU heading is the only one tried
        lk = b.lookup(ex, grid, front, pred) if o.lookup in ("depth", "hybrid") else None
        if lk is not None and self.prev is None and len(lk) > 3:
            ex.labels = lk[3]  # as the depth tracker: labels of the matched database pose at a (re)start
        k_imu, chi_s, qrel_s = -1, None, None
        if imu_ok and o.lookup in ("inertial", "hybrid"):
            qrel_s = relative_orientations(q_imu)
            _, ii = self.inertial.query(inertial_features(q_imu, axes=self.inertial.axes))
            k_imu = int(ii[0, 0])
            if k_imu >= 0:
                chi_s = self._inertial_hypothesis(k_imu, grid, q_imu[0])
        info.db_inertial = k_imu
        info.chi_inertial = chi_s
        if lk is not None:
            info.db_depth = lk[1]
            info.chi_depth = lk[0]
        if self.eps_ref is not None and len(ex.geodesic):
            info.eps = float(extrema_reliability(ex.geodesic[:5], self.eps_ref))
        if lk is not None and qrel_s is not None:
            info.delta = float(orientation_discrepancy(self.inertial.q_rel[lk[1]], qrel_s))
        if o.lookup == "hybrid" and chi_s is not None:
            use_depth = lk is not None and bool(select_lookup(info.eps, info.delta, tau1=o.tau1, tau2=o.tau2))
        else:
            use_depth = lk is not None
        chi_db = lk[0] if use_depth else chi_s
        info.lookup = "depth" if use_depth else ("inertial" if chi_s is not None else "")
        # data for the generative step (as the depth tracker prepares it)
        cloud = grid.points[grid.valid]
        nd = min(o.tracker.optim.n_data, len(cloud))
        data = cloud[self.rng.choice(len(cloud), nd, replace=False)]
        exl = [k for k, lb in enumerate(ex.labels) if not ex.border[k]]
        data = np.concatenate([data, ex.points[exl]]) if exl else data
        dw = np.concatenate([np.ones(nd), np.full(len(exl), o.tracker.optim.w_extrema)])
        fd = FrameData.make(grid, data, dw, self.intr, self.pose)
        hyp = {}
        if chi_db is not None:
            hyp["database"] = chi_db
        if self.prev is not None:  # the depth tracker's start: trunk extrapolated, limbs as they were
            hyp["previous"] = start_pose(self.prev, self.prev2, self.base.channel_part, trunk=o.tracker.extrapolate,
                                         limbs=o.tracker.extrapolate_limbs)
        if not hyp:
            self.prev = self.prev2 = None
            return b._failed(t_start, ex), info
        # visibility model of χ^DB (or of the last pose when there is no database pose)
        ref = chi_db if chi_db is not None else self.prev
        vis_s, vis_all = visible_samples(self.rig, ref, self.intr, self.pose, scale=o.tracker.optim.visibility_scale)
        V_b = part_visibility(self.rig, vis_all)
        parts = tuple(p for p, v in zip(PART_NAMES, V_b) if v > o.tau3) if o.visibility else PART_NAMES
        parts = parts or ("body",)
        info.active_parts = parts
        act_all = part_active_channels(self.body, parts)
        inact = np.setdiff1d(np.arange(self.body.n_channels), act_all)
        use_term = o.orientation and imu_ok
        if use_term:
            act = self.all_active
            vb = np.nan_to_num(V_b[self.sensors.parts], nan=0.0)
            w_s = o.orientation_weight * (o.orientation_alpha + (1.0 - o.orientation_alpha) * (1.0 - vb))
        else:
            act = np.intersect1d(act_all, self.all_active)
        fill = chi_s is not None and not use_term and o.fill_hidden
        results = {}
        for name, ch0 in hyp.items():
            ch0 = np.array(ch0, dtype=float)
            if fill:
                ch0[inact] = chi_s[inact]
            if use_term:
                r = optimize_pose_imu(self.rig, ch0, fd, sensors=self.sensors, q_target=q_imu, weights=w_s,
                                      vis=vis_s, active=act, lo=b.lo, hi=b.hi, options=o.tracker.optim)
            else:
                r = optimize_pose(self.rig, ch0, fd, vis=vis_s, active=act, lo=b.lo, hi=b.hi,
                                  options=o.tracker.optim)
            results[name] = (r.channels, r.energy)
        win = _late_fusion_winner({k: v[1] for k, v in results.items()}, db_margin=o.tracker.db_margin)
        ch, E = results[win]
        if fill:
            ch = ch.copy()
            ch[inact] = chi_s[inact]
        joints = self.rig.joints(ch)
        lost = bool(E > o.tracker.lost_energy)
        self.prev2, self.prev = self.prev, ch
        b.prev_front = b._front_of(joints)
        from .tracker import FrameResult

        lab_idx = [LABELS.index(lb) if lb else -1 for lb in ex.labels]
        res = FrameResult(ch, joints, float(E), win, V_b, lab_idx, ex.pixels, ex.points, time.perf_counter() - t_start,
                          False, lost, {k: float(v[1]) for k, v in results.items()},
                          info.db_depth if use_depth else info.db_inertial)
        return res, info


_PER_FRAME = ("channels", "joints", "energy", "visibility", "seconds", "failed", "lost", "db_index")


def track_fused(seq, body, phi, posedb: PoseDatabase, q_imu=None, *, options: FusionOptions = FusionOptions(),
                eps_ref=None, calibration_pose=None, q_calibration=None, progress=False) -> TrackResult:
    """Track a :class:`~motionfusion.sensors.depth_sequence.DepthSequence` with IMU orientations.

    Parameters
    ----------
    seq : DepthSequence
    body, phi, posedb
        As for :func:`.tracker.track`.
    q_imu : array_like, shape (N, 6, 4), optional
        Calibrated IMU orientations at the depth frames (world, role order root, larm, rarm, lleg,
        rleg, head): :func:`.imu_calibration.apply_imu_calibration` then
        :func:`.imu_calibration.imu_at_times`. None: depth only.
    options : FusionOptions, keyword-only
    eps_ref, calibration_pose, q_calibration : keyword-only
        See :class:`FusionTracker`.
    progress : bool or callable, keyword-only
        Progress over the frames.

    Returns
    -------
    result : TrackResult
        The depth tracker's result (``mode = "fusion-<lookup>[+orientation]"``) with per-frame
        fusion details in ``meta["fusion"]``: ``lookup`` (which lookup won), ``eps``, ``delta``,
        ``heading`` [rad].

    Examples
    --------
    Two frames of the standard pose with their IMUs, the thesis's selection plus the orientation term:

    >>> from motionfusion.sensors.depth_sequence import DepthSequence
    >>> from motionfusion.body import load
    >>> from motionfusion.motion import Motion
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.inertial import pose_sensor_orientations
    >>> from motionfusion.tracking.posedb import build_posedb
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body = load()
    >>> db = build_posedb([Motion(body.skeleton(), np.zeros((2, body.n_channels)), 30.0)], body, render_offset=False)
    >>> intr, cam = preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8])
    >>> z = render_visibility(body, None, np.zeros(body.n_channels), intr, cam).depth    # the standard pose
    >>> q = pose_sensor_orientations(body, None, np.zeros(body.n_channels))[0]          # its six IMUs (6, 4)
    >>> seq = DepthSequence(np.stack([z, z]), intr, rate=30.0, pose=cam)
    >>> out = track_fused(seq, body, None, db, np.stack([q, q]), options=fusion_options(mode="both",
    ...                   tracker=TrackerOptions(floor=None)))
    >>> out.mode, out.meta["fusion"]["lookup"], out.failed.tolist()
    ('fusion-hybrid+orientation', ['inertial', 'inertial'], [False, False])
    >>> bool(np.linalg.norm(out.joints - body.joints(), axis=-1).mean() < 0.03)            # < 3 cm
    True
    """
    tr = FusionTracker(body, phi, posedb, seq.intrinsics, seq.pose, options=options, eps_ref=eps_ref,
                       calibration_pose=calibration_pose, q_calibration=q_calibration)
    N = seq.n_frames
    E = options.tracker.extrema.n_extrema
    C, B = tr.rig.n_channels, body.n_bones
    mode = f"fusion-{options.lookup}" + ("+orientation" if options.orientation else "")
    out = TrackResult(np.full((N, C), np.nan), np.full((N, B, 3), np.nan), np.full(N, np.nan), np.full(N, np.nan),
                      np.full(N, np.nan), np.zeros(N, np.int8), np.full((N, 5), np.nan), np.full((N, E), -2, np.int8),
                      np.full((N, E, 2), np.nan), np.full((N, E, 3), np.nan), np.zeros(N), np.zeros(N, bool),
                      np.zeros(N, bool), np.full(N, -1, np.int64), list(tr.rig.channel_names), list(body.bone_names),
                      tr.phi.copy(), float(seq.rate), mode, {"posedb_poses": posedb.n_poses})
    fus = {"lookup": [], "eps": [], "delta": [], "heading": []}
    for i in progress_track(range(N), progress=progress, total=N, desc="tracking (fusion)"):
        q = None if q_imu is None else q_imu[i]
        r, info = tr.step(seq.frame(i), q)
        for f in _PER_FRAME:
            getattr(out, f)[i] = getattr(r, f)
        out.energy_previous[i], out.energy_database[i] = (r.energies.get(k, np.nan) for k in ("previous", "database"))
        out.winner[i] = WINNERS.index(r.winner)
        k = min(len(r.extrema_labels), E)
        for f in ("extrema_labels", "extrema_uv", "extrema_xyz"):
            getattr(out, f)[i, :k] = np.asarray(getattr(r, f))[:k]
        fus["lookup"].append(info.lookup)
        fus["eps"].append(None if not np.isfinite(info.eps) else round(info.eps, 4))
        fus["delta"].append(None if not np.isfinite(info.delta) else round(info.delta, 4))
        fus["heading"].append(None if not np.isfinite(info.heading) else round(info.heading, 4))
    out.meta["fusion"] = fus
    out.meta["camera_pose"] = {"q": tr.pose.q.tolist(), "t": tr.pose.t.tolist()}
    return out


def add_fusion_args(sp) -> None:
    """Add ``--imu [IMU_FILE]``, ``--imu-offset S``, ``--imu-calibration JSON`` and ``--fusion`` to the
    depth tracker's ``track`` sub-parser.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The parser to extend (also ``--imu-still S``).

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser()
    >>> add_fusion_args(p)
    >>> a = p.parse_args(["--imu", "--fusion", "both"])
    >>> a.imu, a.fusion, a.imu_still                       # --imu without a value: the recording's /imu
    ('', 'both', 1.0)
    """
    sp.add_argument("--imu", nargs="?", const="", default=None, metavar="IMU_FILE",
                    help="fuse IMUs (thesis ch. 6): from the recording's /imu group (no value) or a separate IMU file")
    sp.add_argument("--imu-offset", type=float, default=None, metavar="S",
                    help="clock offset in s (time_depth = time_IMU + S); default: the calibration's, else 0")
    sp.add_argument("--imu-calibration", default=None, metavar="JSON",
                    help="IMU↔camera calibration (Calibration JSON); default: estimated from the first "
                         "--imu-still seconds (standing still facing the camera)")
    sp.add_argument("--imu-still", type=float, default=1.0, metavar="S",
                    help="seconds of standing still at the start used for the calibration")
    sp.add_argument("--fusion", choices=FUSION_MODES, default="select",
                    help="select: thesis lookup selection (eq. 6.8); energy: IMU orientation term in the "
                         "optimization; both")
