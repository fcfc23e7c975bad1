"""Online full-body reconstruction from a few body-worn sensors (Tautges et al. 2011; thesis §3.5).

Per incoming sample (causal: nothing after the current sample is used):

1. **Online lookup** — the sample's control feature (stacked with a short window of earlier
   samples, :mod:`.features`) retrieves the K nearest database frames from a k-d tree.
2. **Lazy neighbourhood graph** (Krüger et al. 2010) — the K indices are linked to the K of the
   previous sample when their offset is an allowed step (1 or 2 frames, as the DTW steps of
   §3.2.1) inside one clip; each keeps the longest, then cheapest, path ending in it
   (numba kernel :func:`._reconstruction_kernels.lng_step`). The candidates on the longest
   paths are the motion segments that explain the *history* of the input, not only its present.
3. **Synthesis** — first a fast approximation: the weighted average of the selected neighbours'
   poses on the quaternion manifold (joint rotations; heading and horizontal root motion are
   integrated from the neighbours' yaw rate and root velocity, since accelerations and
   inclinations cannot observe them). Then a few Gauss–Newton steps on all pose channels with the
   three priors of §3.5:

   * *pose prior*: joint positions near the neighbours' positions, joint displacements near
     their velocities (both in the neighbours' heading frames, carried to the world);
   * *control prior*: the pose's simulated sensor accelerations explain the measured ones —
     with the backward second difference, ``R_s(t−1)ᵀ[(x_s(t) − 2x_s(t−1) + x_s(t−2))/Δt² + g] =
     a_s(t−1)``, which (the norm being rotation-invariant) is a target point for each sensor; with
     orientations (``ghat``: the filter's up direction; ``orientation``: every sensor's axes in the
     root sensor's heading frame) the sensors' axes are pulled to the measured ones. The
     acceleration part is off by default (``sigma_ctrl=None``): with noisy sensors and 60 Hz
     it made every variant worse on the tuning fold, since the double difference amplifies
     the previous poses' errors; the direction part is on;
   * *smoothness prior*: joint accelerations near the neighbours' accelerations (this limits the
     change between consecutive frames that sensor noise would cause).

   Every residual is a point or a direction on a bone, so the Jacobian columns are closed-form:
   ``a × (x − o)`` for a revolving DOF with world axis ``a`` through ``o``, ``a`` for a
   prismatic one (:func:`._reconstruction_kernels.fk_axes` returns both).

Baselines share the code: ``graph=False`` (per-frame nearest neighbours), ``synthesis="nn"``
(the single best neighbour's pose), ``synthesis="average"`` (no optimization), and
:func:`mean_pose_motion`.

NaN: a sample whose feature has NaN repeats the previous pose (the stream is online; nothing is
interpolated).

Examples
--------
>>> from motionfusion.datasets import bundled_motion
>>> from motionfusion.reconstruction.knowledge import KnowledgeBase, simulate_layout
>>> m = bundled_motion("bd", "kickLFront1Reps")
>>> kb = KnowledgeBase.from_motions([m], layouts=("tautges2011",), rate=30.0)
>>> stream, _ = simulate_layout(m, "tautges2011", rate=30.0)
>>> res = reconstruct(stream, kb, layout="tautges2011", feature="a", params=ReconstructionParams(k=8))
>>> res.motion.n_frames == stream.n_samples, res.motion.skeleton is kb.skeleton
(True, True)
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .. import rotations as rot
from ..errors import ParameterError
from ..motion import Motion
from ..sensors.imu import ImuStream
from ..sensors.layouts import layout as resolve_layout
from ..sensors.layouts import match_sensor_names
from ..skeleton import ROT, TRANS
from . import _reconstruction_kernels as _k
from .features import FEATURES, frame_features, heading_angle, root_sensor_index, stack_window, yaw_quat
from .knowledge import DEFAULT_WINDOW, KnowledgeBase, Prepared

__all__ = ["ReconstructionParams", "Reconstructor", "ReconstructionResult", "reconstruct", "mean_pose_motion",
           "match_stream_sensors", "SYNTHESIS"]

SYNTHESIS = ("nn", "average", "gn")
INDEXES = ("kdtree", "pykdtree", "brute")
GRAVITY = np.array([0.0, 0.0, 9.81])


@dataclass(frozen=True)
class ReconstructionParams:
    """Parameters of the online reconstruction (defaults tuned on one HDM05 fold, see the benchmark).

    Parameters
    ----------
    k : int
        Neighbours retrieved per sample.
    graph : bool
        Use the lazy neighbourhood graph (False: per-frame nearest neighbours).
    steps : (int, int)
        Smallest and largest allowed index offset between consecutive retrieved frames.
    max_len : int
        Path lengths saturate at this many frames.
    decay : float
        Path-cost forgetting factor.
    n_synth : int
        Neighbours that enter synthesis.
    weight_power : float
        Their weights are (cost + 0.1·min cost)^−power (1: inverse distance).
    synthesis : {"nn", "average", "gn"}
    gn_iterations : int
    window : tuple of int
        Feature window offsets (frames at the knowledge base's rate).
    sigma_pos, sigma_vel, sigma_acc : float
        Pose prior (m), velocity prior (m/s) and smoothness prior (m/s²) standard deviations.
    sigma_ctrl : float or None
        Control prior on the sensor accelerations (m/s²); None: off.
    sigma_dir : float
        Control prior on sensor directions (unit-vector components).
    sigma_reg : float
        Pull of the channels towards the averaged pose (rad, m).
    index : {"kdtree", "pykdtree", "brute"}
        Nearest-neighbour search: ``scipy.spatial.cKDTree``, ``pykdtree`` or an exact brute-force
        scan (one matrix–vector product; the fastest at 20–100 dimensions and 10⁴ frames, see
        ``benchmarks/bench_reconstruction.py``).
    """

    k: int = 64
    graph: bool = True
    steps: tuple = (1, 2)
    max_len: int = 30
    decay: float = 0.9
    n_synth: int = 64
    weight_power: float = 1.0
    synthesis: str = "gn"
    gn_iterations: int = 2
    window: tuple = DEFAULT_WINDOW
    sigma_pos: float = 0.05
    sigma_vel: float = 1.0
    sigma_acc: float = 100.0
    sigma_ctrl: float | None = None
    sigma_dir: float = 0.1
    sigma_reg: float = 0.1
    index: str = "kdtree"

    @classmethod
    def for_feature(cls, feature: str, **kw) -> "ReconstructionParams":
        """The tuned defaults of a feature (fold ``bd`` of HDM05, input after a 3 s rest): with 6
        orientations the sensor directions carry the control (σ_dir 0.02).

        The acceleration control prior (``sigma_ctrl``) is off by default for every feature: on the
        tuning fold it made every variant worse (v_a 12.2 → 12.4 / 13.5 cm at σ_ctrl 50 / 20 m/s²),
        since the double difference it compares with amplifies the previous poses' errors."""
        base = {"orientation": dict(sigma_dir=0.02)}.get(feature, {})
        return cls(**{**base, **kw})

    def __post_init__(self):
        if self.synthesis not in SYNTHESIS:
            raise ParameterError(f"synthesis: expected one of {', '.join(SYNTHESIS)}, got {self.synthesis!r}")
        if self.k < 1 or self.n_synth < 1:
            raise ParameterError("k and n_synth must be at least 1")
        if not (1 <= self.steps[0] <= self.steps[1]) and not (self.steps[0] == 0 <= self.steps[1]):
            raise ParameterError(f"steps: expected (min, max) with 0 ≤ min ≤ max, got {self.steps}")


@dataclass
class ReconstructionResult:
    """Output of :func:`reconstruct`: the motion, per-sample processing times and lookup facts.

    Parameters
    ----------
    motion : Motion
        The reconstruction (N frames at the knowledge base's rate).
    seconds : ndarray, shape (N,)
        Processing time of every sample (wall clock).
    path_length : ndarray of int, shape (N,)
        Length of the best neighbourhood-graph path (1 without the graph).
    neighbours : ndarray of int, shape (N,)
        Database frame of the best candidate.
    meta : dict
        Layout and feature.
    """

    motion: Motion
    seconds: np.ndarray  # (N,) processing time per sample
    path_length: np.ndarray  # (N,) length of the best graph path (1 without graph)
    neighbours: np.ndarray  # (N,) database frame of the best candidate
    meta: dict = field(default_factory=dict)

    @property
    def fps(self) -> float:
        return float(len(self.seconds) / max(self.seconds.sum(), 1e-12))

    @property
    def latency_ms(self) -> float:
        """Mean processing time per sample (the method is causal: no look-ahead latency is added)."""
        return float(1e3 * self.seconds.mean())


def _average_quats(q, w) -> np.ndarray:
    """Weighted average (M, B, 4) → (B, 4), signs aligned to the first (nearby rotations)."""
    s = np.sign(np.sum(q * q[:1], axis=-1, keepdims=True))
    s[s == 0] = 1
    a = np.einsum("m,mbk->bk", w, q * s)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


class Reconstructor:
    """Online reconstruction, one sample at a time (see the module docstring).

    Parameters
    ----------
    kb : KnowledgeBase
    layout : str
        A layout stored in ``kb`` (e.g. ``"tautges2011"``, ``"dip6"``).
    feature : {"a", "ahat", "ghat", "orientation"}
    skeleton : Skeleton, optional
        Output skeleton (default: the knowledge base's); must carry the database's bone names.
    params : ReconstructionParams
    prepared : Prepared, optional
        The knowledge base expanded on the output skeleton (reuse it across reconstructors).
    tree : optional
        A prebuilt search tree over the windowed features (reused across reconstructors).
    """

    def __init__(self, kb: KnowledgeBase, layout: str, feature: str, *, skeleton=None,
                 params: ReconstructionParams | None = None, prepared: Prepared | None = None, tree=None):
        self.kb = kb
        self.layout = kb.layout_name(layout)
        if feature not in FEATURES or feature not in kb.features[self.layout]:
            raise ParameterError(f"feature {feature!r} not available for layout {layout!r} "
                                 f"(has {', '.join(kb.features[self.layout])})")
        self.feature = feature
        self.p = params or ReconstructionParams()
        self.P = prepared if prepared is not None else kb.prepare(skeleton)
        self.sk = self.P.skeleton
        self.dt = 1.0 / kb.rate
        X = stack_window(kb.features[self.layout][feature].astype(np.float64), self.p.window, starts=kb.starts)
        self.X = X
        if self.p.index not in INDEXES:
            raise ParameterError(f"index: expected one of {', '.join(INDEXES)}, got {self.p.index!r}")
        self.tree = None
        if self.p.index == "kdtree":
            self.tree = tree if tree is not None else cKDTree(X)
        elif self.p.index == "pykdtree":
            from pykdtree.kdtree import KDTree

            self.tree = tree if tree is not None else KDTree(X)
        self._Xsq = np.einsum("ij,ij->i", X, X)
        self.clip_of = kb.clip_of
        self.lng = _k.LngParams(int(self.p.steps[0]), int(self.p.steps[1]), int(self.p.max_len), float(self.p.decay))
        self.specs = resolve_layout(self.sk, kb.layouts[self.layout])
        self.sensor_names = kb.sensors[self.layout]
        self.root_sensor = root_sensor_index(self.sensor_names)
        self.root_forward = np.asarray(kb.root_forward[self.layout], dtype=float)
        sk = self.sk
        B = sk.n_bones
        anc = np.zeros((B, B), bool)  # anc[a, b]: a is b or an ancestor of b
        for b in range(B):
            a = b
            while a >= 0:
                anc[a, b] = True
                a = sk.parents[a]
        self._anc = anc
        self._dof_rot = sk.dof_kind == ROT
        self._sens_bone = np.array([s.bone for s in self.specs])
        self._sens_pos = np.stack([s.position for s in self.specs])
        self._sens_rot = np.stack([s.rotation for s in self.specs])
        self._mask_bones = np.ascontiguousarray(anc[sk.dof_bone])  # (D, B)
        self._mask_sens = np.ascontiguousarray(anc[sk.dof_bone][:, self._sens_bone])  # (D, S)
        self._mask_sens2 = np.ascontiguousarray(np.concatenate([self._mask_sens, self._mask_sens], axis=1))
        self._rot_ch = np.ones(sk.n_channels, bool)
        self._rot_ch[sk.dof_channel[sk.dof_kind == TRANS]] = False
        self._fixed_ch = np.zeros(sk.n_channels, bool)
        r0 = self.P.root
        self._fixed_ch[sk.dof_channel[(sk.dof_kind == TRANS) & (sk.dof_bone != r0)]] = True
        above = np.array([anc[b, r0] and b != r0 for b in sk.dof_bone], bool)  # static bones above the root
        self._fixed_ch[sk.dof_channel[above]] = True
        self._free_ch = ~self._fixed_ch
        # constant per-sample ingredients of _gn: the channel prior's weights (translations of non-root
        # joints, i.e. BVH position channels, pinned so the bones keep their lengths) and, for the
        # orientation feature, every sensor's X and Z axis
        wr = np.where(self._rot_ch, 1.0 / self.p.sigma_reg**2, 1.0 / (self.p.sigma_reg * 0.3) ** 2)
        wr[self._fixed_ch] = 1e12
        self._wr = wr
        S = len(self.sensor_names)
        self._u_loc = np.concatenate([np.tile([1.0, 0, 0], (S, 1)), np.tile([0, 0, 1.0], (S, 1))])
        self.reset()

    def reset(self) -> None:
        """Forget the stream (start a new one)."""
        self._hist = deque(maxlen=max(self.p.window) + 1)
        self._prev = None  # (idx, len, cost)
        self._poses = deque(maxlen=3)  # dicts: channels, p, xs, Rs, psi, root
        self._psi = 0.0
        self._root_xy = np.zeros(3)

    # ------------------------------------------------------------------ pieces
    def _query_vector(self, x):
        self._hist.append(np.asarray(x, dtype=float))
        h = list(self._hist)
        return np.concatenate([h[max(len(h) - 1 - int(w), 0)] for w in self.p.window])

    def _lookup(self, xq):
        K = min(self.p.k, self.X.shape[0])
        if self.p.index == "pykdtree":
            d, idx = self.tree.query(xq[None], k=K)
            d = np.atleast_1d(d[0]).astype(float)
            idx = np.atleast_1d(idx[0]).astype(np.int64)
        elif self.tree is not None:
            d, idx = self.tree.query(xq, k=K)
            d = np.atleast_1d(d).astype(float)
            idx = np.atleast_1d(idx).astype(np.int64)
        else:
            d2 = self._Xsq - 2.0 * (self.X @ xq) + xq @ xq
            idx = np.argpartition(d2, K - 1)[:K] if K < len(d2) else np.arange(len(d2))
            idx = idx[np.argsort(d2[idx])].astype(np.int64)
            d = np.sqrt(np.maximum(d2[idx], 0.0))
        if self.p.graph and self._prev is not None:
            L, c, _ = _k.lng_step(self._prev[0], self._prev[1], self._prev[2], idx, d, self.clip_of, self.lng)
        else:
            L, c = np.ones(K, np.int64), d.copy()
        self._prev = (idx, L, c)
        if self.p.graph:
            norm = (1 - self.p.decay ** L) / (1 - self.p.decay) if self.p.decay < 1 else L.astype(float)
            avg = c / norm
            order = np.lexsort((avg, -L))
            score = avg
        else:
            order = np.argsort(d)
            score = d
        sel = order[: self.p.n_synth]
        s = score[sel]
        w = (s + 0.1 * s.min() + 1e-9) ** -self.p.weight_power
        return idx[sel], w / w.sum(), int(L[order[0]])

    def _stage1(self, nb, w):
        P = self.P
        dpsi = float(np.angle(np.sum(w * np.exp(1j * P.dpsi[nb]))))
        droot = w @ P.droot[nb]
        if self._poses:
            self._root_xy = self._root_xy + rot.rotate(yaw_quat(self._psi), droot)
            self._psi = self._psi + dpsi
        # joint angles: weighted average in channel space, wrapped around the best neighbour's
        # (the neighbours are close poses); the root rotation on the quaternion manifold
        C = P.channels[nb]
        ref = C[0]
        d = C - ref
        d[:, self._rot_ch] = (d[:, self._rot_ch] + np.pi) % (2 * np.pi) - np.pi
        ch = ref + w @ d
        r0 = P.root
        q_root = rot.multiply(yaw_quat(self._psi), _average_quats(P.q_local[nb, r0:r0 + 1], w)[0])
        root = self._root_xy.copy()
        root[2] = w @ P.pos[nb, r0, 2]
        if r0 != 0:  # the root's parent chain is static (motion_root): express the pose in its frame
            qp, pp = self._parent_frame(ch)
            q_root = rot.multiply(rot.conjugate(qp), q_root)
            root = rot.rotate(rot.conjugate(qp), root - pp)
        out = ch[None].copy()
        self.sk._bone_channels(r0, q_root[None], root[None], out)
        ch = out[0]
        if self._poses:  # keep angles continuous with the previous frame
            prev = self._poses[-1]["channels"]
            d = ch - prev
            ch[self._rot_ch] = prev[self._rot_ch] + (d[self._rot_ch] + np.pi) % (2 * np.pi) - np.pi
        return ch

    def _parent_frame(self, ch):
        """World rotation and position of the root bone's parent frame (for ``P.root != 0``)."""
        q, p, _, _ = _k.fk_axes(ch, self.sk.parents, self.sk.offsets, self.sk.rest_rotations, self.sk.dof_ptr,
                                self.sk.dof_kind, self.sk.dof_axis, self.sk.dof_channel)
        par = self.sk.parents[self.P.root]
        return q[par], p[par]

    def _fk(self, ch):
        sk = self.sk
        q, p, axis, pivot = _k.fk_axes(ch, sk.parents, sk.offsets, sk.rest_rotations, sk.dof_ptr, sk.dof_kind,
                                       sk.dof_axis, sk.dof_channel)
        qs = rot.multiply(q[self._sens_bone], self._sens_rot)
        xs = p[self._sens_bone] + rot.rotate(q[self._sens_bone], self._sens_pos)
        return q, p, axis, pivot, qs, xs

    def _gn(self, ch0, nb, w, acc_prev, q_now):
        p_, P, dt = self.p, self.P, self.dt
        qpsi = yaw_quat(self._psi)
        T = self._root_xy.copy()
        T[2] = 0.0
        tgt = rot.rotate(qpsi, np.einsum("m,mbk->bk", w, P.pos[nb])) + T
        wt = np.full(self.sk.n_bones, 1.0 / p_.sigma_pos**2)
        num = tgt * wt[:, None]
        n_prev = len(self._poses)
        if n_prev >= 1:
            P1 = self._poses[-1]["p"]
            wv = 1.0 / (p_.sigma_vel * dt) ** 2
            num = num + wv * (P1 + rot.rotate(qpsi, np.einsum("m,mbk->bk", w, P.vel[nb])) * dt)
            wt = wt + wv
        if n_prev >= 2:
            P2 = self._poses[-2]["p"]
            wa = 1.0 / (p_.sigma_acc * dt * dt) ** 2
            num = num + wa * (2 * P1 - P2 + rot.rotate(qpsi, np.einsum("m,mbk->bk", w, P.acc[nb])) * dt * dt)
            wt = wt + wa
        cbar = num / wt[:, None]
        sens_tgt = None
        if n_prev >= 2 and p_.sigma_ctrl is not None and acc_prev is not None and np.all(np.isfinite(acc_prev)):
            X1, X2, R1 = self._poses[-1]["xs"], self._poses[-2]["xs"], self._poses[-1]["qs"]
            sens_tgt = 2 * X1 - X2 + dt * dt * (rot.rotate(R1, acc_prev) - GRAVITY)
            ws = 1.0 / (p_.sigma_ctrl * dt * dt) ** 2
        dirs = None
        if q_now is not None and np.all(np.isfinite(q_now)):
            if self.feature == "orientation":
                r = self.root_sensor
                qh = yaw_quat(-heading_angle(q_now[r], self.root_forward))
                u_loc = self._u_loc
                meas = rot.rotate(rot.multiply(qh[None], np.concatenate([q_now, q_now])), u_loc)
                dirs = ("axes", u_loc, meas)
            elif self.feature == "ghat":
                up_s = rot.rotate(rot.conjugate(q_now), np.array([0.0, 0.0, 1.0]))
                dirs = ("up", up_s, None)
        wr = self._wr
        sk = self.sk
        C = sk.n_channels
        kind, chan = sk.dof_kind, sk.dof_channel
        wd = 1.0 / p_.sigma_dir**2

        def system(ch, need_jac=True):
            q, pj, axis, pivot, qs, xs = self._fk(ch)
            H = np.zeros((C, C))
            g = np.zeros(C)
            rp = pj - cbar
            cost = float(wt @ np.einsum("bi,bi->b", rp, rp))
            if need_jac:
                _k.accumulate_normal(H, g, pj, rp, wt, self._mask_bones, axis, pivot, kind, chan, False)
            if sens_tgt is not None:
                rs = xs - sens_tgt
                cost += ws * float(np.sum(rs * rs))
                if need_jac:
                    _k.accumulate_normal(H, g, xs, rs, np.full(len(xs), ws), self._mask_sens, axis, pivot,
                                         kind, chan, False)
            if dirs is not None:
                if dirs[0] == "up":
                    v = rot.rotate(qs, dirs[1])  # measured up, carried by the pose's sensor rotation
                    rd = v - np.array([0.0, 0.0, 1.0])
                    mask = self._mask_sens
                else:
                    psi_r = heading_angle(qs[self.root_sensor], self.root_forward)
                    v = rot.rotate(np.concatenate([qs, qs]), dirs[1])
                    rd = v - rot.rotate(yaw_quat(psi_r), dirs[2])
                    mask = self._mask_sens2
                cost += wd * float(np.sum(rd * rd))
                if need_jac:
                    _k.accumulate_normal(H, g, v, rd, np.full(len(v), wd), mask, axis, pivot, kind, chan, True)
            dc = ch - ch0
            cost += float(wr @ (dc * dc))
            H[np.diag_indices_from(H)] += wr
            g += wr * dc
            return cost, H, g

        # start from the previous pose when there is one: consecutive frames are close, so the
        # linearization holds; the averaged pose enters as the target of the channel prior
        ch = self._poses[-1]["channels"].copy() if self._poses else ch0.copy()
        ch[self._fixed_ch] = ch0[self._fixed_ch]
        cost, H, g = system(ch)
        lam = 1e-3
        free = self._free_ch
        for _ in range(p_.gn_iterations):
            for _try in range(3):  # Levenberg–Marquardt: damp until the step lowers the energy
                Hf = H[np.ix_(free, free)]
                Hf = Hf + lam * np.diag(np.diag(Hf))
                new = ch.copy()
                new[free] -= np.linalg.solve(Hf, g[free])
                c_new, H_new, g_new = system(new)
                if c_new <= cost:
                    ch, cost, H, g = new, c_new, H_new, g_new
                    lam = max(lam * 0.3, 1e-6)
                    break
                lam *= 10.0
            else:
                break
        return ch

    # ------------------------------------------------------------------ the step
    def step(self, x, acc_prev=None, q_now=None) -> np.ndarray:
        """Process one sample.

        Parameters
        ----------
        x : (d,) float
            The sample's per-frame feature (unwindowed, :func:`.features.frame_features`).
        acc_prev : (S, 3) float, optional
            The previous sample's accelerations (m/s², sensor frames) for the control prior.
        q_now : (S, 4) float, optional
            The sample's sensor orientations (for ``ghat`` / ``orientation`` control).

        Returns
        -------
        (C,) channels of the output skeleton.
        """
        x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(x)):
            if not self._poses:
                raise ParameterError("the first sample of the stream has NaN features")
            ch = self._poses[-1]["channels"].copy()
            self._record(ch)
            self._last_len = 0
            self._last_nb = -1
            return ch
        xq = self._query_vector(x)
        nb, w, L = self._lookup(xq)
        if self.p.synthesis == "nn":
            nb, w = nb[:1], np.ones(1)
        ch = self._stage1(nb, w)
        if self.p.synthesis == "gn":
            ch = self._gn(ch, nb, w, acc_prev, q_now)
        self._record(ch)
        self._last_len = L
        self._last_nb = int(nb[0])
        return ch

    def _record(self, ch):
        q, p, axis, pivot, qs, xs = self._fk(ch)
        self._poses.append({"channels": ch, "p": p, "xs": xs, "qs": qs})
        # heading and root position follow the final pose
        r0 = self.P.root
        self._psi = float(heading_angle(q[r0], self.P.forward))
        self._root_xy = np.array([p[r0, 0], p[r0, 1], 0.0])


#: a layout sensor's place word → words of stream sensors that stand for it (most specific first)
_PLACE_WORDS = {"wrist": ("wrist", "hand", "forearm", "lowerarm"), "ankle": ("ankle", "foot", "shank", "lowerleg", "shin"),
                "forearm": ("forearm", "lowerarm", "wrist"), "shank": ("shank", "lowerleg", "shin", "leg", "calf"),
                "thigh": ("thigh", "upperleg"), "pelvis": ("pelvis", "hip", "hips", "sacrum", "lowerback"),
                "head": ("head",), "trunk": ("trunk", "sternum", "chest", "upperback")}


def match_stream_sensors(available, wanted, *, sensor_map=None) -> list[str]:
    """For each layout sensor in ``wanted``, the stream sensor of ``available`` at that place.

    Order of rules: ``sensor_map`` (layout name → stream name), exact names and the aliases of
    :data:`motionfusion.sensors.layouts.SENSOR_ALIASES`, then normalized names
    (:func:`motionfusion.bodyparts.normalize_name`: side and place word, e.g. Kiel's
    ``leftAnkle`` for ``ankle_l``, ``leftForeArm`` for ``wrist_l`` when no wrist sensor exists).

    Parameters
    ----------
    available : sequence of str
        The stream's sensor names.
    wanted : sequence of str
        The layout's sensor names.
    sensor_map : dict, optional
        ``{layout sensor: stream sensor}`` taking precedence over the name rules.

    Returns
    -------
    names : list of str
        One stream sensor per layout sensor, in the layout's order.

    Raises
    ------
    UnknownNameError
        A layout sensor with no stream sensor at its place, or a map naming a missing sensor.
    ParameterError
        One stream sensor standing for two layout sensors (a sensor cannot be in two places).

    Examples
    --------
    >>> match_stream_sensors(["leftForeArm", "rightForeArm", "leftAnkle", "rightAnkle", "leftFoot"],
    ...                      ["wrist_l", "wrist_r", "ankle_l", "ankle_r"])
    ['leftForeArm', 'rightForeArm', 'leftAnkle', 'rightAnkle']
    """
    from ..bodyparts import normalize_name
    from ..errors import UnknownNameError

    sensor_map = dict(sensor_map or {})
    norm = {a: normalize_name(a) for a in available}
    out = []
    for w in wanted:
        if w in sensor_map:
            if sensor_map[w] not in available:
                raise UnknownNameError(f"sensor map: {sensor_map[w]!r} (for {w!r}) is not in the stream "
                                       f"({', '.join(available)})")
            out.append(sensor_map[w])
            continue
        try:
            out.append(match_sensor_names(list(available), [w])[0])
            continue
        except KeyError:
            pass
        side, word = normalize_name(w)
        hit = None
        for cand in _PLACE_WORDS.get(word, (word,)):
            hits = [a for a, (sd, wd) in norm.items() if wd == cand and sd == side and a not in out]
            if hits:
                hit = hits[0]
                break
        if hit is None:
            raise UnknownNameError(f"no stream sensor for the layout's {w!r} among {', '.join(available)}; "
                                   f"name it in a sensor map {{\"{w}\": \"SENSOR\"}} (--sensor-map)")
        out.append(hit)
    for i, n in enumerate(out):
        if n in out[:i]:
            raise ParameterError(f"stream sensor {n!r} stands for both {wanted[out.index(n)]!r} and {wanted[i]!r}; "
                                 "one sensor cannot be in two places (--sensor-map)")
    return out


def _stream_inputs(stream: ImuStream, rec: Reconstructor, sensor_map=None):
    names = match_stream_sensors(stream.names, rec.sensor_names, sensor_map=sensor_map)
    s = stream.select(names) if names != stream.names else stream
    if abs(s.rate - rec.kb.rate) > 1e-9:
        s = s.resample(rec.kb.rate)
    if rec.feature in ("ghat", "orientation") and s.q is None:
        raise ParameterError(f"feature {rec.feature!r} needs sensor orientations; run the orientation filter "
                             "(orient_stream) first or use feature 'a'/'ahat'")
    return s


class _one_blas_thread:
    """Small dense solves run fastest on one BLAS thread (a thread pool costs more than the 60×60
    solve; on a busy machine 100× more); ``threadpoolctl`` limits it where installed."""

    def __enter__(self):
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            self._ctx = None
            return self
        self._ctx = threadpool_limits(1)
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc):
        if self._ctx is not None:
            self._ctx.__exit__(*exc)
        return False


def _run(rec, s, F, out, secs, plen, nbs, use_acc, ticks):
    for t in ticks:
        t0 = time.perf_counter()
        acc_prev = s.acc[t - 1] if (use_acc and t >= 1) else None
        q_now = s.q[t] if s.q is not None else None
        out[t] = rec.step(F[t], acc_prev, q_now)
        secs[t] = time.perf_counter() - t0
        plen[t] = rec._last_len
        nbs[t] = rec._last_nb


def reconstruct(stream: ImuStream, kb: KnowledgeBase, *, layout: str, feature: str, skeleton=None,
                params: ReconstructionParams | None = None, reconstructor: Reconstructor | None = None,
                sensor_map=None, progress=False) -> ReconstructionResult:
    """Reconstruct a motion from a sensor stream, sample by sample (online).

    Parameters
    ----------
    stream : ImuStream
        The layout's sensors (names matched through ``sensors.layouts.SENSOR_ALIASES``); resampled
        to the knowledge base's rate; ``q`` needed for ``ghat`` and ``orientation``.
    kb : KnowledgeBase
    layout, feature, skeleton, params
        As in :class:`Reconstructor`.
    reconstructor : Reconstructor, optional
        Reuse one (its k-d tree and prepared poses); it is reset first.
    sensor_map : dict, optional
        Layout sensor → stream sensor names (:func:`match_stream_sensors`).
    progress : bool or callable
        Progress over the samples (:func:`motionfusion.progress.track`).

    Returns
    -------
    ReconstructionResult
        ``motion`` at the knowledge base's rate on the output skeleton, per-sample ``seconds``.
    """
    from ..progress import track

    rec = reconstructor or Reconstructor(kb, layout, feature, skeleton=skeleton, params=params)
    rec.reset()
    s = _stream_inputs(stream, rec, sensor_map)
    F = frame_features(s, rec.feature, root_forward=rec.root_forward)
    N = s.n_samples
    out = np.empty((N, rec.sk.n_channels))
    secs = np.empty(N)
    plen = np.empty(N, np.int64)
    nbs = np.empty(N, np.int64)
    use_acc = rec.p.synthesis == "gn" and s.acc is not None
    with _one_blas_thread():
        _run(rec, s, F, out, secs, plen, nbs, use_acc, track(range(N), progress=progress, total=N, desc="reconstruct"))
    m = Motion(rec.sk, out, kb.rate, name=f"reconstruction ({layout}, {feature})",
               meta={"source": stream.meta.get("source", ""), "layout": layout, "feature": feature,
                     "params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(rec.p).items()}})
    return ReconstructionResult(motion=m, seconds=secs, path_length=plen, neighbours=nbs,
                                meta={"layout": layout, "feature": feature})


def mean_pose_motion(kb: KnowledgeBase, n_frames: int, *, skeleton=None, prepared: Prepared | None = None) -> Motion:
    """The mean-pose baseline: the database's average pose in every frame.

    Joint angles are averaged (wrapped), the root rotation on the quaternion manifold; the root
    stands at the mean height, facing +x.

    Parameters
    ----------
    kb : KnowledgeBase
    n_frames : int
        Frames of the returned motion.
    skeleton : Skeleton, optional
        Output skeleton (default: the knowledge base's).
    prepared : Prepared, optional
        ``kb`` already expanded on the output skeleton.

    Returns
    -------
    motion : Motion
        ``n_frames`` identical frames at the knowledge base's rate.

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> from motionfusion.reconstruction.knowledge import KnowledgeBase
    >>> kb = KnowledgeBase.from_motions([bundled_motion()], layouts=("tautges2011",), rate=30.0)
    >>> m = mean_pose_motion(kb, 5)
    >>> m.n_frames, bool((m.channels == m.channels[0]).all())
    (5, True)
    """
    P = prepared if prepared is not None else kb.prepare(skeleton)
    w = np.full(len(P.q_local), 1.0 / len(P.q_local))
    C = P.channels
    d = C - C[0]
    rot_ch = np.ones(P.skeleton.n_channels, bool)
    rot_ch[P.skeleton.dof_channel[P.skeleton.dof_kind == TRANS]] = False
    d[:, rot_ch] = (d[:, rot_ch] + np.pi) % (2 * np.pi) - np.pi
    ch = C[0] + w @ d  # joint angles averaged (wrapped); the root set below
    out = ch[None].copy()
    r0 = P.root
    P.skeleton._bone_channels(r0, _average_quats(P.q_local[:, r0:r0 + 1], w)[0][None],
                              np.array([[0.0, 0.0, float(P.pos[:, r0, 2].mean())]]), out)
    ch = out[0]
    return Motion(P.skeleton, np.tile(ch, (n_frames, 1)), kb.rate, name="mean pose")
