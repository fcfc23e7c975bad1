"""The personalized hybrid depth tracker (Baak et al. 2011, personalized as in thesis §5.3).

Per frame of a :class:`~motionfusion.sensors.depth_sequence.DepthSequence`:

1. **Foreground**: measured pixels minus the floor plane (RANSAC on the first frame that has a
   floor, :func:`motionfusion.sensors.depth.fit_plane_ransac`, then reused: the camera is static)
   and minus an optional background frame; the largest blobs of the downsampled grid.
2. **Geodesic extrema** on the grid (:mod:`.extrema`), labelled head / hands / feet.
3. **Discriminative step**: the labelled extrema, relative to the body centre and turned by the
   body's heading, index the pose database (:mod:`.posedb`): 15-D with all five, 6-D (hands
   relative to the head) when the feet are not seen. Headings tried: the one estimated from the
   torso points and, while tracking, the previous frame's; the nearer database pose wins.
4. **Generative step** (:mod:`.optimize`): local optimization from the previous frame's pose and
   from the database pose. The previous hypothesis extrapolates the root and trunk at constant
   velocity (``extrapolate``) but starts the arms and legs where they were (``extrapolate_limbs``
   = 0): limbs reverse within a few frames (kicks, arm swings), and a limb carried past its turning
   point — or while occluded, with no data to pull it back — ends in a wrong local minimum (on
   the tuning takes of the mean body, 9 noise seeds: hand error 141 → 127 mm, joint error
   68.1 → 62.4 mm).
5. **Late fusion**: the hypothesis with the lower energy (eq. 6.3) wins; ``winner`` says which.
   A hard frame (winner's energy above ``refine_energy``, e.g. fast arm motion at 30 Hz) gives the
   winner ``refine_iterations`` more Gauss–Newton iterations (chosen on the HDM05 ``tr`` takes of
   the mean body: 0.065 m / 4 iterations, mean joint error 59 → 50 mm there at ~10 % more time).
   The database hypothesis in every frame is what recovers the tracker after it lost track; a
   frame whose energy exceeds ``lost_energy`` is flagged ``lost`` and the next frame does not
   start from it.

A frame without a person (too few foreground points) is marked ``failed`` (pose NaN) — never a
copy of the previous pose.

Variants (``TrackerOptions.mode``): ``"fusion"`` (the tracker), ``"db"`` (the database pose only,
no optimization), ``"opt"`` (optimization from the previous frame only; the database only to
start and after a failure).

Hooks for the fusion tracker of chapter 6: ``TrackerOptions.active_bones`` (χ_act, the channels
the generative step may move) and the ``heading`` argument of :meth:`Tracker.step` / :func:`track`
(an external front direction per frame, e.g. from an IMU, used for the database lookup).

Examples
--------
>>> import numpy as np
>>> from motionfusion.body import load
>>> from motionfusion.body.recording import render_recording
>>> from motionfusion.datasets import bundled
>>> from motionfusion.io.asf_amc import read_amc, read_asf
>>> from motionfusion.tracking.posedb import build_posedb
>>> body = load()
>>> amc = lambda a, c: read_amc(bundled("hdm05", "amc", f"HDM_{a}_{c}_120.amc.gz"),
...                             read_asf(bundled("hdm05", "asf", f"HDM_{a}.asf.gz")))
>>> db = build_posedb([amc("bd", "squat1Reps_001"), amc("bk", "squat1Reps_013")], body, None)
>>> rec = render_recording(amc("mm", "squat1Reps_037")[:24], body, None, camera="kinect1-320")
>>> res = track(rec.sequence, body, None, db)
>>> res.n_frames, bool(res.failed.any())
(6, False)
>>> err = np.linalg.norm(res.joints[:, 0] - rec.joints[:, 0], axis=-1)   # the root joint
>>> bool(np.all(err < 0.1))
True
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..body.model import PART_NAMES
from ..errors import ParameterError
from ..progress import track as _progress
from ..sensors.depth_camera import CameraPose, as_pose, look_at
from .extrema import LABELS, ExtremaOptions, estimate_heading, frame_grid, geodesic_extrema
from .optimize import (DEFAULT_ACTIVE_BONES, _depth_test, depth_energy, BodyRig, FrameData, OptimOptions, active_channels, energy, optimize_pose,
                       part_visibility, visible_samples)
from .posedb import PoseDatabase, _rz, _wrap, pose_features
from .visibility import bone_parts

__all__ = ["TrackerOptions", "FrameResult", "TrackResult", "Tracker", "Foreground", "track", "WINNERS",
           "default_camera_pose"]

WINNERS = ("none", "previous", "database")
_BODY_PART = PART_NAMES.index("body")


@dataclass
class TrackerOptions:
    """Options of the tracker (see the module notes).

    Parameters
    ----------
    mode : {"fusion", "db", "opt"}
        Late fusion of the previous and the database hypothesis (thesis), the database lookup
        alone, or the local optimization alone (database only to start).
    extrema : ExtremaOptions
        Options of the geodesic extrema.
    optim : OptimOptions
        Options of the local optimization.
    active_bones : tuple of str
        Bones whose channels are optimized (χ_act).
    floor : "fit", None or (ndarray, float)
        Fit the floor plane by RANSAC, remove none, or this (normal, offset) plane (world frame).
    floor_distance : float
        Points closer to the floor are background (m).
    background : ndarray, shape (H, W), optional
        Depth of the empty scene (m).
    min_nodes : int
        Fewer person grid nodes: failed frame.
    lost_energy : float
        Energy (eq. 6.3, m) above which a frame is flagged lost.
    extrapolate : float
        The previous hypothesis starts at χ(t−1) + this × (χ(t−1) − χ(t−2)) (root and trunk channels).
    extrapolate_limbs : float
        The same factor for the channels of the arms and legs (0 = they start at χ(t−1)).
    refine_energy : float
        Frames whose winner has a higher energy (m) get ``refine_iterations`` more iterations.
    refine_iterations : int
        Extra iterations of hard frames (0 = off).
    max_db_distance : float
        While tracking, skip database poses farther than this in feature space (m).
    lookup_origin : {"centre", "head"}
        Full lookups relative to the body centre (Baak) or to the head extremum.
    depth_weight : float
        Weight of the rendered-depth difference in the late fusion (0 = eq. 6.3 only).
    db_margin : float
        Energy margin (m) the database hypothesis needs to replace the tracked one.
    try_headings : bool
        Also look up with the torso heading turned by ±90° and 180°.
    visible_threshold : float
        τ₃ of §6.2: a part with more visible vertices is "visible".
    seed : int
        Seed of the data sampling and the floor fit.

    Examples
    --------
    >>> o = TrackerOptions(mode="db", floor=None)
    >>> o.mode, o.optim.iterations, o.extrema.grid_width
    ('db', 3, 160)
    """

    mode: str = "fusion"  #: "fusion" | "db" | "opt"
    extrema: ExtremaOptions = field(default_factory=ExtremaOptions)
    optim: OptimOptions = field(default_factory=OptimOptions)
    active_bones: tuple = DEFAULT_ACTIVE_BONES  #: χ_act
    floor: object = "fit"  #: "fit", None or a (normal, offset) plane in the world frame
    floor_distance: float = 0.04  #: points closer to the floor are background [m]
    background: np.ndarray | None = None  #: depth of the empty scene (H, W) [m]
    min_nodes: int = 60  #: fewer person grid nodes: failed frame
    lost_energy: float = 0.10  #: energy (eq. 6.3, m) above which a frame is flagged lost
    extrapolate: float = 0.5  #: the previous hypothesis starts at χ(t−1) + this × (χ(t−1) − χ(t−2)) (trunk)
    extrapolate_limbs: float = 0.0  #: the same for the arm and leg channels (0: they start at χ(t−1))
    refine_energy: float = 0.065  #: frames whose winner has a higher energy [m] get more iterations ...
    refine_iterations: int = 4  #: ... this many (0 = off)
    max_db_distance: float = np.inf  #: while tracking, skip database poses farther than this in feature space [m]
    lookup_origin: str = "centre"  #: full lookups relative to the body centre (Baak) or to the head extremum
    depth_weight: float = 0.0  #: weight of the rendered-depth difference in the late fusion (0 = eq. 6.3 only)
    db_margin: float = 0.0  #: energy margin [m] the database hypothesis needs to replace the tracked one
    try_headings: bool = False  #: also look up with the torso heading turned by ±90° and 180°
    visible_threshold: float = 0.10  #: τ₃ of §6.2: a part with more visible vertices is "visible"
    seed: int = 0


@dataclass
class FrameResult:
    """The result of :meth:`Tracker.step` for one frame (C channels, B bones, E extrema).

    Parameters
    ----------
    channels : ndarray, shape (C,)
        The pose (NaN for a failed frame).
    joints : ndarray, shape (B, 3)
        Joint positions (m).
    energy : float
        Eq. 6.3 of the winner (m).
    winner : str
        One of :data:`WINNERS`.
    visibility : ndarray, shape (5,)
        Measured visibility of each body part (eq. 6.2).
    extrema_labels : list of int
        Per extremum an index into :data:`~.extrema.LABELS` (−1 unlabelled).
    extrema_uv : ndarray, shape (E, 2)
        Pixel coordinates of the extrema.
    extrema_xyz : ndarray, shape (E, 3)
        World points of the extrema (m).
    seconds : float
        Processing time.
    failed : bool
        No person found (or no hypothesis).
    lost : bool
        Energy above ``lost_energy``.
    energies : dict
        Energy of each hypothesis (``"previous"``, ``"database"``).
    db_index : int
        The database pose of the lookup (−1 none).

    Examples
    --------
    >>> r = FrameResult(np.zeros(3), np.zeros((2, 3)), 0.05, "previous", np.ones(5), [0, -1], np.zeros((2, 2)),
    ...                 np.zeros((2, 3)), 0.01, False)
    >>> r.winner in WINNERS, r.lost, r.db_index
    (True, False, -1)
    """

    channels: np.ndarray
    joints: np.ndarray
    energy: float
    winner: str
    visibility: np.ndarray
    extrema_labels: list
    extrema_uv: np.ndarray
    extrema_xyz: np.ndarray
    seconds: float
    failed: bool
    lost: bool = False
    energies: dict = field(default_factory=dict)
    db_index: int = -1


@dataclass
class TrackResult:
    """Per-frame output of :func:`track` (N frames, C channels, B bones, E extrema slots).

    Stored as TRACK.h5 by :func:`~.io.write_track`.

    Parameters
    ----------
    channels : ndarray, shape (N, C)
        Poses; NaN for failed frames.
    joints : ndarray, shape (N, B, 3)
        Joint positions (m).
    energy, energy_previous, energy_database : ndarray, shape (N,)
        Eq. 6.3 of the winner and of each hypothesis (m; NaN where absent).
    winner : ndarray of int, shape (N,)
        Index into :data:`WINNERS`.
    visibility : ndarray, shape (N, 5)
        Fraction of each part's vertices visible.
    extrema_labels : ndarray of int8, shape (N, E)
        Index into :data:`~.extrema.LABELS`, −1 none, −2 slot empty.
    extrema_uv : ndarray, shape (N, E, 2)
        Pixel (u, v), NaN for empty slots.
    extrema_xyz : ndarray, shape (N, E, 3)
        World points (m).
    seconds : ndarray, shape (N,)
        Processing time per frame.
    failed, lost : ndarray of bool, shape (N,)
    db_index : ndarray of int, shape (N,)
        Database pose of the lookup (−1 none).
    channel_names : list of str
    bone_names : list of str
    phi : ndarray, shape (R,)
        The body shape.
    rate : float
        Frame rate (Hz).
    mode : str
        The tracker mode.
    meta : dict
        Camera pose, database size …

    Examples
    --------
    >>> N = 2
    >>> r = TrackResult(np.zeros((N, 6)), np.zeros((N, 1, 3)), *[np.zeros(N)] * 3, np.array([2, 1], np.int8),
    ...                 np.array([[0.5, 0.05, 0.3, 0.3, 0.9]] * N), np.full((N, 5), -2, np.int8), np.zeros((N, 5, 2)),
    ...                 np.zeros((N, 5, 3)), np.zeros(N), np.zeros(N, bool), np.zeros(N, bool), np.zeros(N, int),
    ...                 ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"], ["root"], np.zeros(13), 30.0)
    >>> r.n_frames, [WINNERS[w] for w in r.winner], r.visible_parts()[0]
    (2, ['database', 'previous'], ['larm', 'lleg', 'rleg', 'body'])
    """

    channels: np.ndarray  # (N, C) NaN for failed frames
    joints: np.ndarray  # (N, B, 3)
    energy: np.ndarray  # (N,)
    energy_previous: np.ndarray  # (N,)
    energy_database: np.ndarray  # (N,)
    winner: np.ndarray  # (N,) int index into WINNERS
    visibility: np.ndarray  # (N, 5) fraction of each part's vertices visible
    extrema_labels: np.ndarray  # (N, E) label index into LABELS, −1 none, −2 slot empty
    extrema_uv: np.ndarray  # (N, E, 2) pixel (u, v), NaN for empty slots
    extrema_xyz: np.ndarray  # (N, E, 3) world [m]
    seconds: np.ndarray  # (N,)
    failed: np.ndarray  # (N,) bool
    lost: np.ndarray  # (N,) bool
    db_index: np.ndarray  # (N,)
    channel_names: list
    bone_names: list
    phi: np.ndarray
    rate: float
    mode: str = "fusion"
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """N, the number of frames."""
        return int(self.channels.shape[0])

    def visible_parts(self, *, threshold: float = 0.10) -> list[list[str]]:
        """Per frame the names of the parts with visibility above ``threshold`` (τ₃)."""
        from ..body.model import PART_NAMES

        return [[p for p, v in zip(PART_NAMES, row) if v > threshold] for row in self.visibility]


def start_pose(prev, prev2, channel_part, *, trunk: float, limbs: float) -> np.ndarray:
    """Start of the tracked hypothesis: χ(t−1) + k·Δχ, k = ``trunk`` for the trunk's channels and
    ``limbs`` for the arms' and legs' (limbs reverse within a few frames; extrapolated they
    overshoot their turning point). The depth and the fusion tracker both start here.

    Parameters
    ----------
    prev, prev2 : ndarray, shape (C,)
        The poses of the last two frames (``prev2`` None: no velocity yet).
    channel_part : ndarray of int, shape (C,)
        Body part of every channel (:data:`motionfusion.body.model.PART_NAMES`; "body" = trunk).
    trunk, limbs : float
        Fractions of the last frame-to-frame change added (0: start at χ(t−1)); ``trunk`` 0
        switches extrapolation off.

    Returns
    -------
    start : ndarray, shape (C,)

    Examples
    --------
    >>> from motionfusion.body.model import PART_NAMES
    >>> part = np.array([PART_NAMES.index("body"), PART_NAMES.index("body") + 1])
    >>> start_pose(np.array([1.0, 1.0]), np.array([0.0, 0.0]), part, trunk=0.5, limbs=0.0).tolist()
    [1.5, 1.0]
    """
    if prev2 is None or trunk <= 0:
        return prev
    k = np.where(np.asarray(channel_part) == _BODY_PART, trunk, limbs)
    return prev + k * _wrap_delta(prev - prev2)


def _channel_parts(body, channel_names) -> np.ndarray:
    """Per channel the body part (index into ``PART_NAMES``) its bone moves, (C,).

    The bones' parts are those of :func:`.visibility.bone_parts` (the part most of the
    decimated-mesh vertices a bone dominantly skins carry; bones that skin no vertex take their
    parent's; the root's is the body).
    """
    bone_part = bone_parts(body)
    return bone_part[[body.bone_index(n.split(".")[0]) for n in channel_names]]


def _late_fusion_winner(score: dict, *, db_margin: float) -> str:
    """The hypothesis of lowest score; "database" needs ``db_margin`` less when there is a rival."""
    margin = db_margin if len(score) > 1 else 0.0
    return min(score, key=lambda k: score[k] + (margin if k == "database" else 0.0))


def _wrap_delta(d):
    d = np.array(d, dtype=float)
    d[3:] = _wrap(d[3:])
    return d


def default_camera_pose() -> CameraPose:
    """Camera → world for data without extrinsics: camera at the origin looking along +x, level.

    Returns
    -------
    pose : CameraPose
        Camera z (forward) = world +x, camera y (down) = world −z.

    Examples
    --------
    >>> p = default_camera_pose()
    >>> np.round(p.R[:, 2], 6).tolist(), np.round(p.R[:, 1], 6).tolist(), p.t.tolist()
    ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0])
    """
    return look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


class Foreground:
    """Foreground of depth frames of one static camera: measured, not background, above the floor.

    The floor plane is fitted by RANSAC (normal within 20° of up, 3 cm inliers) on the first frame
    with enough points and reused (``floor="fit"``); if fewer than 5 % of the points are inliers,
    or more than 2 % lie below it, there is no floor in view and none is removed. A given plane ``(n, d)`` (world frame) is used
    as is; ``floor=None`` removes none. Per pixel the plane distance is ``z·a(i, j) + b`` with
    ``a`` precomputed from the pixel rays, so removal costs one multiply-add per pixel.

    Parameters
    ----------
    intrinsics : CameraIntrinsics
    pose : CameraPose or None
        Camera → world (None: :func:`default_camera_pose`).
    floor : "fit", None or (ndarray, float), keyword-only
        Floor handling (see above).
    floor_distance : float, keyword-only
        Points closer to the floor than this (m) are background.
    background : ndarray, shape (H, W), optional, keyword-only
        Depth of the empty scene; pixels that match it are background.
    seed : int, keyword-only
        Seed of the RANSAC fit.

    Examples
    --------
    A box standing on the floor; calling the object gives the foreground mask (H, W):

    >>> from motionfusion.sensors.depth_camera import look_at, pixel_rays, preset
    >>> intr, cam = preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8])
    >>> ray_z = (pixel_rays(intr) @ cam.R.T)[..., 2]                    # world z of each pixel's ray
    >>> floor = np.where(ray_z < 0, -cam.t[2] / ray_z, np.nan)           # depth of the plane z = 0
    >>> box = (np.abs(np.arange(320) - 160) < 20)[None, :] & (np.arange(240) < 150)[:, None]
    >>> fg = Foreground(intr, cam)
    >>> mask = fg(np.where(box, 2.5, floor))
    >>> bool(np.array_equal(mask, box)), np.round(fg.plane[0], 6).tolist()   # the fitted floor normal
    (True, [0.0, 0.0, 1.0])
    """

    def __init__(self, intrinsics, pose, *, floor="fit", floor_distance: float = 0.04, background=None, seed: int = 0):
        self.intr = intrinsics
        self.pose = as_pose(pose) if pose is not None else default_camera_pose()
        self.fit = floor == "fit"
        self.plane = None if (floor is None or isinstance(floor, str)) else floor
        if isinstance(floor, str) and floor != "fit":
            raise ParameterError(f"floor must be 'fit', None or (normal, offset), got {floor!r}")
        self.floor_distance = float(floor_distance)
        self.background = background
        self.rng = np.random.default_rng(seed)
        self.up = np.array([0.0, 0.0, 1.0])
        self._a = None
        self._b = 0.0

    def __call__(self, z):
        from ..sensors.depth import background_difference_mask, depth_to_points, fit_plane_ransac
        from ..sensors.depth_camera import pixel_rays

        z = np.asarray(z, dtype=float)
        m = np.isfinite(z)
        if self.background is not None:
            m &= background_difference_mask(z, self.background)
        if self.fit and self.plane is None and m.sum() > 500:
            pts = depth_to_points(np.where(m, z, np.nan), self.intr, self.pose)[::2, ::2].reshape(-1, 3)
            try:
                n, d, inl = fit_plane_ransac(pts, self.rng, threshold=0.03, normal_hint=self.up, max_angle_deg=20.0)
                fin = np.isfinite(pts[:, 0])
                below = np.sum(pts[fin] @ n + d < -0.05)
                # a floor holds ≥ 5 % of the points and has (almost) nothing below it; a horizontal
                # slice through a body (no floor in view) has half of the body below it
                ok = inl.sum() > 0.05 * fin.sum() and below < 0.02 * fin.sum()
                self.plane = (n, d) if ok else False
            except ParameterError:
                self.plane = False  # no floor in view: do not try again
        if self.plane is not None and self.plane is not False:
            if self._a is None:
                n, d = np.asarray(self.plane[0], float), float(self.plane[1])
                self._a = pixel_rays(self.intr) @ (self.pose.R.T @ n)
                self._b = float(n @ self.pose.t + d)
            with np.errstate(invalid="ignore"):
                m &= z * self._a + self._b > self.floor_distance
        return m


class Tracker:
    """Frame-by-frame tracker state (previous pose, floor plane). Use :func:`track` for a sequence.

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,), or None
        Shape of the subject.
    posedb : PoseDatabase
        Built for the same body and φ.
    intrinsics : CameraIntrinsics
    pose : CameraPose, optional
        Camera → world (default :func:`default_camera_pose`).
    options : TrackerOptions, optional, keyword-only

    Raises
    ------
    ParameterError
        An unknown mode, or a database of another skeleton.

    Examples
    --------
    A database of the body's own standard pose, and that pose rendered from 3 m:

    >>> from motionfusion.body import load
    >>> from motionfusion.motion import Motion
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> from motionfusion.tracking.posedb import build_posedb
    >>> from motionfusion.tracking.visibility import render_visibility
    >>> body = load()
    >>> db = build_posedb([Motion(body.skeleton(), np.zeros((2, body.n_channels)), 30.0)], body, render_offset=False)
    >>> intr, cam = preset("kinect_v1_320x240"), look_at([3.0, 0, 1.0], [0, 0, 0.8])
    >>> tr = Tracker(body, None, db, intr, cam, options=TrackerOptions(floor=None))
    >>> empty = tr.step(np.full(intr.shape, np.nan))
    >>> empty.failed, empty.winner
    (True, 'none')
    >>> r = tr.step(render_visibility(body, None, np.zeros(body.n_channels), intr, cam).depth)
    >>> r.failed, r.winner, bool(np.linalg.norm(r.joints - body.joints(), axis=1).mean() < 0.03)   # < 3 cm
    (False, 'database', True)
    """

    def __init__(self, body, phi, posedb: PoseDatabase, intrinsics, pose=None, *,
                 options: TrackerOptions | None = None):
        self.o = options or TrackerOptions()
        if self.o.mode not in ("fusion", "db", "opt"):
            raise ParameterError(f"TrackerOptions.mode must be 'fusion', 'db' or 'opt', got {self.o.mode!r}")
        self.body = body
        self.phi = body._phi(phi)
        self.db = posedb
        if len(posedb.channel_names) != body.n_channels:
            raise ParameterError(f"pose database has {len(posedb.channel_names)} channels, the body {body.n_channels}")
        self.intr = intrinsics
        self.has_pose = as_pose(pose) is not None
        self.pose = as_pose(pose) if self.has_pose else default_camera_pose()
        self.rig = BodyRig.build(body, self.phi, n_model=self.o.optim.n_model, effectors=posedb.effector_ids)
        self.active = active_channels(self.rig.channel_names, bones=self.o.active_bones)
        self.rest_root = body.joints(self.phi)[0]
        self.prev = None  # channels of the last tracked frame
        self.prev2 = None  # and of the one before (constant-velocity start)
        self.prev_front = None
        self.channel_part = _channel_parts(body, self.rig.channel_names)
        self.segmenter = Foreground(self.intr, self.pose, floor=self.o.floor, floor_distance=self.o.floor_distance,
                                    background=self.o.background, seed=self.o.seed)
        self.rng = np.random.default_rng(self.o.seed)
        self.lo, self.hi = np.asarray(posedb.lo, float), np.asarray(posedb.hi, float)
        self.up = np.array([0.0, 0.0, 1.0])

    # -------------------------------------------------------------- segmentation
    def foreground(self, z):
        """Foreground mask (H, W) of a depth frame (see :class:`Foreground`)."""
        return self.segmenter(z)

    # -------------------------------------------------------------- lookup
    def lookup(self, ex, grid, front, pred=None):
        """(channels (C,), index, feature distance, labels) of the database hypothesis, or None.

        Headings tried: the torso estimate ``front``, the same turned by ±90° and 180° (the torso
        axes are ambiguous in side and back views) and, while tracking, the previous frame's. For
        each the extrema are labelled in that body frame and the nearest database pose found;
        the smallest feature distance wins.
        """
        from .extrema import label_extrema

        view = grid.centre - self.pose.t
        view = view - np.dot(view, self.up) * self.up
        view /= np.linalg.norm(view) or 1.0
        c = grid.centre + self.db.centre_offset[0] * view + self.db.centre_offset[1] * self.up
        f0 = np.asarray(front, float)
        side = np.cross(self.up, f0)
        four = [f0, side, -side, -f0]
        if self.prev_front is not None:
            # the torso's principal axes swap in side views: keep the axis nearest the tracked heading
            f0 = max(four, key=lambda f: float(np.dot(f, self.prev_front)))
        fronts = four if self.o.try_headings else [f0]
        if self.prev_front is not None:
            fronts.append(self.prev_front)
        best = None
        for f in fronts:
            labels = label_extrema(ex, f, up=self.up, options=self.o.extrema, predicted=pred)
            lab = {lb: ex.points[k] for k, lb in enumerate(labels) if lb}
            psi = float(np.arctan2(f[1], f[0]))
            Rn = _rz(-psi)
            if all(n in lab for n in LABELS):
                e = np.stack([lab[n] for n in LABELS])
                if self.o.lookup_origin == "head":
                    feat = (e - e[0]) @ Rn.T
                    d, i = self.db.query(feat[1:].ravel(), which="head")
                    cand = (float(d[0]), int(i[0]), psi, "upper", labels, lab)
                else:
                    feat = (e - c) @ Rn.T
                    d, i = self.db.query(pose_features(feat[None])[0][0], which="full")
                    cand = (float(d[0]), int(i[0]), psi, "full", labels, lab)
            elif all(n in lab for n in ("head", "lhand", "rhand")):
                e = np.stack([lab[n] for n in ("head", "lhand", "rhand")])
                feat = (e - e[0]) @ Rn.T
                d, i = self.db.query(np.concatenate([feat[1], feat[2]]), which="upper")
                cand = (float(d[0]) * 1.5, int(i[0]), psi, "upper", labels, lab)  # fewer dims: penalize
            else:
                continue
            if best is None or cand[0] < best[0]:
                best = cand
        if best is None:
            return None
        d, i, psi, which, labels, lab = best
        if which == "full":
            ch = self.db.hypothesis(i, psi, centre=c, rest_root=self.rest_root)
        else:
            ch = self.db.hypothesis(i, psi, head=lab["head"], rest_root=self.rest_root)
        return ch, i, d, labels

    # -------------------------------------------------------------- one frame
    def step(self, z, heading=None) -> FrameResult:
        """Track one depth frame (H, W) [m]; ``heading`` an optional external front direction (3,).

        Parameters
        ----------
        z : array_like, shape (H, W)
            Depth in metres, NaN = none.
        heading : array_like, shape (3,), optional
            The body's front direction (else estimated from the torso).

        Returns
        -------
        result : FrameResult
        """
        t0 = time.perf_counter()
        o = self.o
        C, B = self.rig.n_channels, self.body.n_bones
        z = np.asarray(z, dtype=float)
        mask = self.foreground(z)
        grid = frame_grid(z, self.intr, self.pose, mask, options=o.extrema)
        if grid is None or grid.valid.sum() < o.min_nodes:
            self.prev = self.prev2 = None
            return self._failed(t0)
        if heading is not None:
            front = np.asarray(heading, float)
        else:
            front = estimate_heading(grid, self.pose.t, up=self.up, previous=self.prev_front, options=o.extrema)
        pred = None
        if self.prev is not None:
            pe = self.rig.effector_points(self.prev)
            pred = {n: pe[k] for k, n in enumerate(LABELS)}
        ex = geodesic_extrema(z, self.intr, self.pose, options=o.extrema, grid=grid, heading=front, predicted=pred)
        cloud = grid.points[grid.valid]
        nd = min(o.optim.n_data, len(cloud))
        data = cloud[self.rng.choice(len(cloud), nd, replace=False)]
        exl = [k for k, lb in enumerate(ex.labels) if not ex.border[k]]
        data = np.concatenate([data, ex.points[exl]]) if exl else data
        dw = np.concatenate([np.ones(nd), np.full(len(exl), o.optim.w_extrema)])
        fd = FrameData.make(grid, data, dw, self.intr, self.pose)
        hyp = {}
        db_i = -1
        use_db = o.mode in ("fusion", "db") or self.prev is None
        if use_db:
            lk = self.lookup(ex, grid, front, pred)
            if lk is not None and self.prev is not None and lk[2] > o.max_db_distance:
                lk = None  # the extrema match no database pose well: unreliable, keep tracking
            if lk is not None:
                hyp["database"] = lk[0]
                db_i = lk[1]
                if self.prev is None:
                    ex.labels = lk[3]
        if o.mode in ("fusion", "opt") and self.prev is not None:
            hyp["previous"] = start_pose(self.prev, self.prev2, self.channel_part, trunk=o.extrapolate,
                                         limbs=o.extrapolate_limbs)
        if not hyp:
            self.prev = self.prev2 = None
            return self._failed(t0, ex)
        results = {}
        for name, ch0 in hyp.items():
            vis_s, vis_all = visible_samples(self.rig, ch0, self.intr, self.pose, scale=o.optim.visibility_scale)
            if o.mode == "db":
                results[name] = (ch0, energy(self.rig, ch0, fd, vis_s, gate=o.optim.gate, radius=o.optim.radius)[0], vis_all)
                continue
            r = optimize_pose(self.rig, ch0, fd, vis=vis_s, active=self.active, lo=self.lo, hi=self.hi,
                              options=o.optim)
            results[name] = (r.channels, r.energy, vis_all)
        # late fusion: the lower energy wins (eq. 6.3, plus the rendered-depth term if depth_weight > 0);
        # the database pose must beat the tracked one by db_margin
        score = {k: v[1] for k, v in results.items()}
        if o.depth_weight > 0 and len(results) > 1:
            for k, v in results.items():
                score[k] += o.depth_weight * depth_energy(self.rig, v[0], grid, self.intr, self.pose)
        win = _late_fusion_winner(score, db_margin=o.db_margin)
        ch, E, vis_all = results[win]
        if o.refine_iterations and o.mode != "db" and E > o.refine_energy:
            # a hard frame (fast motion): give the winner more Gauss-Newton iterations
            vis_s = vis_all[self.rig.samples]
            r = optimize_pose(self.rig, ch, fd, vis=vis_s, active=self.active, lo=self.lo, hi=self.hi,
                              options=o.optim._replace(iterations=o.refine_iterations))
            if r.energy < E:
                ch, E = r.channels, r.energy
        joints = self.rig.joints(ch)
        # reported visibility (eq. 6.2) counts a vertex only where the sensor measured it: seen in the
        # model's z-buffer at the start pose AND within 10 cm of the measured depth at its pixel
        V = self.rig.full_vertices(ch)
        vis = part_visibility(self.rig, vis_all & _depth_test(V, np.where(mask, z, np.nan), self.intr, self.pose, 0.10,
                                                              two_sided=True))
        lost = bool(E > o.lost_energy)
        self.prev2 = self.prev
        self.prev = ch
        self.prev_front = self._front_of(joints)
        lab_idx = [LABELS.index(lb) if lb else -1 for lb in ex.labels]
        return FrameResult(ch, joints, float(E), win, vis, lab_idx, ex.pixels, ex.points, time.perf_counter() - t0,
                           False, lost, {k: float(v[1]) for k, v in results.items()}, db_i)

    def _front_of(self, joints):
        left = joints[self.body.bone_index("lfemur")] - joints[self.body.bone_index("rfemur")]
        f = np.cross(left, self.up)
        n = np.linalg.norm(f)
        return f / n if n > 0 else None

    def _failed(self, t0, ex=None):
        C, B = self.rig.n_channels, self.body.n_bones
        self.prev_front = None
        lab = [] if ex is None else [LABELS.index(lb) if lb else -1 for lb in ex.labels]
        uv = np.zeros((0, 2)) if ex is None else ex.pixels
        xyz = np.zeros((0, 3)) if ex is None else ex.points
        return FrameResult(np.full(C, np.nan), np.full((B, 3), np.nan), float("nan"), "none", np.full(5, np.nan),
                           lab, uv, xyz, time.perf_counter() - t0, True)


def track(seq, body, phi, posedb: PoseDatabase, *, options: TrackerOptions | None = None, heading=None,
          progress=False) -> TrackResult:
    """Track every frame of a depth sequence with the body of shape ``phi``.

    Parameters
    ----------
    seq : DepthSequence
        Depth frames [m] with intrinsics and (optionally) the camera pose camera → world. Without
        a pose the camera is taken as level at the origin looking along +x
        (:func:`default_camera_pose`); the floor, if in view, is still found.
    body : BodyModel
    phi : array_like, shape (R,), or None
        Shape of the subject (None = the generic mean body).
    posedb : PoseDatabase
        Built for the same body and φ (:func:`motionfusion.tracking.posedb.build_posedb`).
    options : TrackerOptions, optional, keyword-only
    heading : array_like, shape (N, 3), optional, keyword-only
        External front direction per frame (NaN rows: estimate from depth).
    progress : bool or callable, keyword-only
        The project's progress convention.

    Returns
    -------
    result : TrackResult

    Examples
    --------
    Two rendered frames of the clip the database was built from: the first pose comes from the
    database, the second from tracking the first:

    >>> from motionfusion.body import load
    >>> from motionfusion.body.recording import render_recording
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_amc, read_asf
    >>> from motionfusion.tracking.posedb import build_posedb
    >>> clip = read_amc(bundled("hdm05", "amc", "HDM_dg_squat1Reps_025_120.amc.gz"),
    ...                 read_asf(bundled("hdm05", "asf", "HDM_dg.asf.gz")))
    >>> body = load()
    >>> db = build_posedb([clip], body, rate=30.0, render_offset=False)         # 45 poses of the squat
    >>> rec = render_recording(clip[40:48], body, camera="kinect1-320", noise="none", floor=False)
    >>> res = track(rec.sequence, body, None, db, options=TrackerOptions(floor=None))
    >>> [WINNERS[w] for w in res.winner], res.failed.tolist()
    (['database', 'previous'], [False, False])
    >>> bool(np.mean(np.linalg.norm(res.joints - rec.joints, axis=-1)) < 0.08)      # within 8 cm
    True
    """
    tr = Tracker(body, phi, posedb, seq.intrinsics, seq.pose, options=options)
    N = seq.n_frames
    E = tr.o.extrema.n_extrema
    C, B = tr.rig.n_channels, body.n_bones
    out = TrackResult(np.full((N, C), np.nan), np.full((N, B, 3), np.nan), np.full(N, np.nan), np.full(N, np.nan),
                      np.full(N, np.nan), np.zeros(N, np.int8), np.full((N, 5), np.nan), np.full((N, E), -2, np.int8),
                      np.full((N, E, 2), np.nan), np.full((N, E, 3), np.nan), np.zeros(N), np.zeros(N, bool),
                      np.zeros(N, bool), np.full(N, -1, np.int64), list(tr.rig.channel_names), list(body.bone_names),
                      tr.phi.copy(), float(seq.rate), tr.o.mode,
                      {"camera_pose_given": tr.has_pose, "posedb_poses": posedb.n_poses})
    for i in _progress(range(N), progress=progress, total=N, desc="tracking"):
        h = None
        if heading is not None and np.all(np.isfinite(heading[i])):
            h = heading[i]
        r = tr.step(seq.frame(i), heading=h)
        out.channels[i] = r.channels
        out.joints[i] = r.joints
        out.energy[i] = r.energy
        out.energy_previous[i] = r.energies.get("previous", np.nan)
        out.energy_database[i] = r.energies.get("database", np.nan)
        out.winner[i] = WINNERS.index(r.winner)
        out.visibility[i] = r.visibility
        k = min(len(r.extrema_labels), E)
        out.extrema_labels[i, :k] = r.extrema_labels[:k]
        out.extrema_uv[i, :k] = r.extrema_uv[:k]
        out.extrema_xyz[i, :k] = r.extrema_xyz[:k]
        out.seconds[i] = r.seconds
        out.failed[i] = r.failed
        out.lost[i] = r.lost
        out.db_index[i] = r.db_index
    out.meta["camera_pose"] = {"q": tr.pose.q.tolist(), "t": tr.pose.t.tolist()}
    return out
