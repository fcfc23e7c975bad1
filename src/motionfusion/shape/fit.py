"""Shape φ and poses χ₁…χ_K of the body model from K depth point clouds (thesis §5.2.3).

Energy (eq. 5.5–5.8), summed over the views k with one shared φ and one χ_k each::

    E = Σ_k [ mean_{p ∈ vis_k} ρ(d_τ(p, q_p)) + mean_{q ∈ T_k} ρ(d_τ(p_q, q)) ] + priors

* correspondences by closest points in both directions: every mesh vertex *visible from the
  camera* (z-buffer of the posed decimated mesh, :func:`~motionfusion.sensors.raster.render_depth`,
  and facing it) to its closest cloud point, and every cloud point to its closest visible vertex;
* ``d_τ`` is the point-to-point distance ‖M(p) − T(q)‖ (3 residuals) when the pair is farther
  apart than τ, else the point-to-plane distance ⟨M(p) − T(q), N(p)⟩ (eq. 5.7);
  ``point_only`` turns the plane term off (the benchmark's ablation);
* ρ is Huber's function with scale ``robust_scale`` (flying pixels, left-over floor or wall
  points, holes); pairs farther apart than a gate that tightens with the levels are dropped;
* weak Gaussian priors: φ_i/σ_i (σ_i the model's ``shape_std``) and the non-root rotations.
  Each direction's term is a *mean*, so the weight of the data does not depend on the number
  of points sampled.

Three departures from the thesis, each measured on the tuning bodies (sampled seeds 1–3/1–5;
the benchmark reports seeds 11–30, see ``benchmarks/bench_shape.py``):

* τ = 40 mm instead of 15 mm: with the Kinect-v1 model at 2.7 m (σ_z ≈ 10 mm, 21 mm
  disparity steps) many true pairs are farther apart than 15 mm and their point-to-point
  residuals pull tangentially (11.9 → 6.2 mm mean vertex error from τ alone);
* mesh → cloud pairs only from vertices seen at less than ``m2c_max_angle`` = 45° incidence:
  the sensor loses the surface near silhouettes (edge and grazing dropouts, projector
  shadows), and vertices there would pull the model inside the data's shrunken outline;
* cloud → mesh pairs end at the closest *vertex* of the decimated mesh (about 2 cm apart), so
  their τ is widened by the vertex's mean edge length (``spacing_factor``): with τ = 15 mm on
  noiseless data the residual went from 11.9 to 1.3 mm RMS; with the defaults above the mean
  vertex error from 4.8 to 4.5 mm (seeds 1–5).

Optimization. The thesis minimizes eq. 5.8 by conditioned gradient descent (Stoll et al.
2011). Here the same energy is minimized by **Levenberg–Marquardt** (Gauss–Newton with
adaptive damping) with iteratively re-weighted Huber weights, in an ICP loop: correspondences
and visibility are recomputed after every LM step, the model is linearised with the analytic
Jacobians (eq. 5.9–5.15, the model's exact shape Jacobian including the joints moving with φ;
normal derivatives neglected, as in eq. 5.12), and the step is accepted only if it lowers the
energy with the correspondences held fixed. Multi-scale as in the thesis: few correspondences
first (random subsets of the visible vertices and of the cloud), all of them in the last level,
then a few iterations on the full mesh (``final_iterations``).
``method="gd"`` runs the thesis's conditioned gradient descent instead (the gradient scaled by
the inverse diagonal of the Gauss–Newton matrix, backtracking line search) on the same energy
and the same schedule of correspondence updates. Measured (``bench_shape.py --seeds 11-30
--compare-methods``, 20 held-out bodies): LM 5.00 mm mean vertex error (K = 4: 4.66 mm),
gradient descent 9.8 mm, both ≈0.9 s CPU per fit (K = 4: 1.7 s) — in 23 ICP iterations the
first-order method has not converged, and LM's step solves the coupled shape/pose system
(13 + 49·K unknowns) exactly.

Parameters fitted: φ (R = the model's ``n_shape``) and per view the DOFs in :data:`FIT_DOFS`
(root translation and rotation, spine, neck, clavicles, shoulders, elbows, hips, knees, feet:
49 channels); fingers, wrists and toes stay at the standard pose.

Initialization (§5.2.3): φ = 0, χ_k = the standard pose turned so that the body faces the
camera (``facing`` 0°) or away from it (180°), then moved so that the centroid of its visible
vertices is the centroid of the cloud.

Side views (K = 4, every 90°; diagnosed on the tuning seeds 1–10, where K = 4 was 16.4 mm
against 5.0 mm for K = 2): (1) segmentation kept only part of the body in profile — the near
arm hides a band of the torso and the far leg is behind a depth jump, and the largest image
region (a leg and the lower torso) was taken for the person without head and upper torso
(:mod:`.clouds` now joins the regions in 3-D; 16.4 → 5.35 mm); (2) in profile the torso's turn
is barely observable and the ICP drifted 20–40° even when started from the true pose (the
``turn_prior`` from the rough facing holds it: every turn within 5° of the truth); (3) the
mean-per-view energy gave the data of four views twice the weight against the shape prior,
and equal view weights counted each side-view point twice (``shape_prior`` scaled by K/2,
``view_weighting="points"``). With these, K = 4 is 4.48 mm against 4.50 mm for K = 2 on the
tuning seeds, and 4.66 against 5.00 mm on the held-out seeds 11–30 (better on 13 of 20). The
remaining error is mostly the torso (9.2 mm, its PCA floor 4.7 mm), which the fit leaves 4–8 mm
inside the true surface although the residuals at the true shape are unbiased (< 0.5 mm) and
a fit started at the PCA floor's φ ends in the same place (seeds 1, 3, 7) — the noisy energy's
minimum lies inside (noiseless scans: 1–3 mm inside). Not yet explained; restricting cloud →
mesh pairs to vertices below the sensor's grazing limit did not change it. A last stage on the full mesh (``final_iterations``)
brought K = 2 from 5.09 to 4.54 mm. A 320×240 depth image gives 4–11 mm where 640×480 gives
~5 mm on the same bodies (measured before these changes).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from ..body.model import skin_normals, vertex_normals
from ..errors import ParameterError
from ..progress import track
from ..sensors.depth_camera import CameraIntrinsics, look_at
from ..sensors.raster import render_depth, visible_vertices
from ..skeleton import ROT
from ._shape_kernels import PosedJacobianParams, posed_jacobian, posed_positions
from .io import ShapeResult

__all__ = ["FIT_DOFS", "FitOptions", "View", "fit_shape", "fit_to_vertices", "head_mask", "MIN_POINTS"]

#: minimum number of cloud points per view (fewer is an error: no person, or a cropped one)
MIN_POINTS = 300

_R3 = ("rx", "ry", "rz")
#: channels fitted per view (the others stay at 0, the standard pose)
FIT_DOFS = tuple(
    ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"]
    + [f"{b}.{r}" for b in ("lowerback", "thorax", "lowerneck") for r in _R3]
    + [f"{s}clavicle.{r}" for s in "lr" for r in ("ry", "rz")]
    + [f"{s}{b}.{r}" for s in "lr" for b in ("humerus", "radius", "femur", "tibia", "foot") for r in _R3])


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_shape` (defaults tuned on sampled bodies, see the benchmark).

    tau : float
        Point-to-point / point-to-plane switch distance τ (m). The thesis uses 15 mm; with the
        structured-light model at 2.7 m (σ_z ≈ 10 mm, 21 mm disparity steps) 40 mm is better
        (tuned on the sampled bodies of seeds 1–10: 11.9 → 4.8 mm mean error together with
        ``m2c_max_angle``; the benchmark reports held-out bodies).
    levels : tuple of (n_mesh, n_cloud, iterations)
        Multi-scale schedule; ``None`` = all visible vertices / all cloud points.
    gates : tuple of float
        Per level: correspondences farther apart than this (m) are dropped.
    robust_scale : float
        Huber scale (m) of the residuals.
    shape_prior, pose_prior : float
        Weights (m²) of ½Σ(φ_i/σ_i)² and ½Σθ² (non-root rotations, rad). Each view's data term
        is a mean, so the data of K views weighs K; the shape prior is scaled by K/2 so that
        its balance against the data is the tuned one of two views for any K (without it K = 4
        halved the prior and fitted noise: 4.75 → 4.59 mm on seeds 1–10).
    turn_prior : float
        Weight (m²/rad²) of ½(ψ_k − ψ_k⁰)² on each view's turn about the vertical (root.rz) from
        its rough facing ψ_k⁰. In profile the torso's turn is barely seen (its narrow side turns
        about its own axis, the arms can compensate), and without this term side views drifted
        by 20–40° (seeds 3, 4, 9 of 1–10); with 1e-4 a 15° turn error costs as much as the mean
        residual (~8 mm) growing by ~0.4 mm, and front/back views, whose turn the data fixes, are
        not biased by it (K = 2: 4.54 → 4.48 mm, K = 4: 4.95 → 4.75 mm, seeds 1–10).
    view_weighting : "equal" or "points"
        Weight of each view's (mean) data term: 1, or K·n_k/Σn with n_k its number of cloud
        points (the K weights still sum to K). Side views show half the body's surface of a
        front view, at grazing angles, and equal weights count each of their points twice
        (K = 4: 4.59 → 4.48 mm on seeds 1–10; K = 2 front/back views have equal counts).
    spacing_factor : float
        A cloud → mesh pair ends at the closest *vertex*, up to about one edge length from the
        closest surface point; its τ is widened by this factor times the vertex's mean edge
        length (0 = the thesis's plain τ).
    m2c_max_angle : float
        Mesh → cloud pairs only for vertices seen at an incidence below this angle (deg): depth
        sensors lose the surface near silhouettes (edge and grazing dropouts), and vertices there
        would pull the model inside the data's shrunken outline. 90 = every visible vertex.
    final_iterations : int
        LM iterations of a last stage on the **full** mesh (13,492 vertices, ~1 cm apart), every
        visible vertex and every cloud point, after the decimated schedule (0 = none; only when
        the fit runs on the decimated mesh). The decimated mesh's vertices are ~2 cm apart, so
        its cloud → mesh pairs end up to a centimetre from the closest surface point (tuned on
        seeds 1–10: 5.09 → 4.54 mm mean vertex error, +0.4 s).
    final_gate : float
        Correspondence gate (m) of that stage.
    final_m2c_max_angle : float
        ``m2c_max_angle`` of that stage (deg): at 1 cm spacing the vertices up to 60° still see
        data.
    method : "lm" or "gd"
    point_only : bool
        No point-to-plane term (d_τ = d_point everywhere).
    both_directions : bool
        Use cloud → mesh pairs too (eq. 5.8); False keeps mesh → cloud only.
    seed : int
        Seed of the random correspondence subsets.
    """

    tau: float = 0.04
    levels: tuple = ((400, 800, 8), (1500, 3000, 6), (None, None, 5))
    gates: tuple = (0.30, 0.12, 0.06)
    robust_scale: float = 0.02
    shape_prior: float = 5e-7
    pose_prior: float = 5e-5
    spacing_factor: float = 1.0
    turn_prior: float = 1e-4
    m2c_max_angle: float = 45.0
    view_weighting: str = "points"
    final_iterations: int = 4
    final_gate: float = 0.05
    final_m2c_max_angle: float = 60.0
    method: str = "lm"
    point_only: bool = False
    both_directions: bool = True
    seed: int = 0
    dofs: tuple = FIT_DOFS

    def __post_init__(self):
        if self.view_weighting not in ("equal", "points"):
            raise ParameterError(f"view_weighting must be 'equal' or 'points', got {self.view_weighting!r}")
        if self.method not in ("lm", "gd"):
            raise ParameterError(f"method must be 'lm' or 'gd', got {self.method!r}")
        if len(self.gates) != len(self.levels):
            raise ParameterError("gates must have one entry per level")
        if not self.tau >= 0:
            raise ParameterError(f"tau must be >= 0, got {self.tau}")


@dataclass
class View:
    """One target cloud: points (N, 3) in the world frame (z up), the camera centre (3,), and the
    body's rough facing (deg about z; 0 = facing the camera, 180 = back to the camera)."""

    points: np.ndarray
    camera_center: np.ndarray
    facing: float = 0.0
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        P = np.asarray(self.points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ParameterError(f"view {self.name!r}: points must be (N, 3), got {P.shape}")
        P = P[np.all(np.isfinite(P), axis=1)]
        if P.shape[0] < MIN_POINTS:
            raise ParameterError(f"view {self.name or '?'}: only {P.shape[0]} points (need {MIN_POINTS}); "
                                 "no person in the cloud, or the segmentation removed them")
        ext = np.ptp(P, axis=0)
        if ext.max() < 0.5:
            raise ParameterError(f"view {self.name or '?'}: the cloud spans only {ext.max():.2f} m; "
                                 "not a whole person")
        self.points = P
        self.camera_center = np.asarray(self.camera_center, dtype=float).reshape(3)


# ------------------------------------------------------------------------------------ model wrapper
class _Rig:
    """The body model restricted to one mesh and the fitted DOFs; fast subset Jacobians."""

    def __init__(self, body, mesh: str, dofs):
        self.body = body
        self.mesh = body.mesh(mesh)
        self.mesh_name = mesh
        tmpl = body._sk_template
        names = body.channel_names
        missing = [d for d in dofs if d not in names]
        if missing:
            raise ParameterError(f"unknown channels {missing}")
        self.chan = np.array([names.index(d) for d in dofs])
        dof_of_chan = {int(c): k for k, c in enumerate(tmpl["dof_channel"])}
        self.dof = np.array([dof_of_chan[int(c)] for c in self.chan])
        self.dof_bone = np.asarray(tmpl["dof_bone"])[self.dof].astype(np.int64)
        self.dof_rot = (np.asarray(tmpl["dof_kind"])[self.dof] == ROT)
        self.desc = body._desc.astype(bool)
        self.R = body.n_shape
        self.A = len(dofs)
        self.C = body.n_channels
        self.is_root_rot = np.array([d.startswith("root.r") for d in dofs])
        self.is_rot = np.array([not d.split(".")[1].startswith("t") for d in dofs])
        self.is_yaw = np.array([d == "root.rz" for d in dofs])
        self.si = np.ascontiguousarray(self.mesh.skin_index, dtype=np.int32)
        self.sw = np.ascontiguousarray(self.mesh.skin_weight, dtype=float)
        self.basis = np.ascontiguousarray(self.mesh.basis, dtype=float)
        f = self.mesh.faces
        e = np.linalg.norm(self.mesh.mean[f] - self.mesh.mean[np.roll(f, 1, axis=1)], axis=2)  # (F,3)
        tot = np.bincount(f.ravel(), weights=e.ravel(), minlength=self.mesh.n_vertices)
        cnt = np.bincount(f.ravel(), minlength=self.mesh.n_vertices)
        #: mean length of the edges at each vertex (m): the spacing of the mesh point cloud
        self.spacing = tot / np.maximum(cnt, 1)

    def _bone_dofs(self):
        tmpl = self.body._sk_template
        per = [[] for _ in range(self.body.n_bones)]
        for k, (bb, kind, ax, c) in enumerate(zip(tmpl["dof_bone"], tmpl["dof_kind"], tmpl["dof_axis"],
                                                 tmpl["dof_channel"])):
            per[int(bb)].append((k, kind == ROT, int(np.argmax(np.abs(ax))), float(np.sign(ax[np.argmax(np.abs(ax))])),
                                 int(c)))
        return per

    def frame(self, phi, ch):
        """Bone transforms, the fitted DOFs' world axes and pivots, and ∂t/∂φ at (φ, χ).

        Forward kinematics in plain matrices (the model's ``_frame`` goes through quaternions
        per DOF, ~70 ms; this is ~1 ms); :func:`tests.shape` checks both agree.
        """
        b = self.body
        if not hasattr(self, "_per_bone"):
            self._per_bone = self._bone_dofs()
            self._nd = len(b._sk_template["dof_bone"])
        h = b.joints(phi)
        B = b.n_bones
        par = b.parents
        Rw = np.empty((B, 3, 3))
        p = np.empty((B, 3))
        axes = np.zeros((self._nd, 3))
        piv = np.zeros((self._nd, 3))
        eye = np.eye(3)
        for j in range(B):
            a = par[j]
            Rp = eye if a < 0 else Rw[a]
            p[j] = h[j] if a < 0 else p[a] + Rp @ (h[j] - h[a])
            Q = Rp
            for k, isrot, ax, sg, c in self._per_bone[j]:
                axes[k] = sg * Q[:, ax]
                if isrot:
                    piv[k] = p[j]
                    x = sg * ch[c]
                    cs, sn = math.cos(x), math.sin(x)
                    Rl = np.eye(3)
                    i1, i2 = (ax + 1) % 3, (ax + 2) % 3
                    Rl[i1, i1] = cs
                    Rl[i2, i2] = cs
                    Rl[i2, i1] = sn
                    Rl[i1, i2] = -sn
                    Q = Q @ Rl
                else:
                    p[j] = p[j] + Q[:, ax] * (sg * ch[c])
                    piv[k] = p[j]
            Rw[j] = Q
        t = p - np.einsum("bij,bj->bi", Rw, h)
        dh = b._hphi[:B]
        dp = np.empty_like(dh)
        dp[0] = dh[0]
        for j in range(1, B):
            a = par[j]
            dp[j] = dp[a] + Rw[a] @ (dh[j] - dh[a])
        G = dp - np.einsum("bij,bjr->bir", Rw, dh)
        rest = np.ascontiguousarray(b.shape(phi, mesh=self.mesh_name))
        return dict(R=Rw, t=np.ascontiguousarray(t), G=np.ascontiguousarray(G),
                    axes=np.ascontiguousarray(axes[self.dof]), piv=np.ascontiguousarray(piv[self.dof]), rest=rest,
                    p=p)

    def jac(self, fr, subset):
        prm = PosedJacobianParams(fr["rest"], self.basis, self.si, self.sw, fr["R"], fr["t"], fr["G"], self.dof_bone,
                                  self.dof_rot, fr["axes"], fr["piv"], self.desc,
                                  np.ascontiguousarray(subset, dtype=np.int64))
        return posed_jacobian(prm)

    def positions(self, fr, subset=None):
        if subset is None:
            subset = np.arange(self.mesh.n_vertices)
        return posed_positions(fr["rest"], self.si, self.sw, fr["R"], fr["t"],
                               np.ascontiguousarray(subset, dtype=np.int64))

    def normals(self, fr):
        n0 = vertex_normals(fr["rest"], self.mesh.faces, incidence=self.mesh.incidence)
        return skin_normals(n0, self.si, self.sw, fr["R"][None])[0]


def head_mask(body, *, mesh: str = "full") -> np.ndarray:
    """Boolean (P,): vertices whose dominant skinning bone is ``head`` or ``upperneck`` (the head
    that Table 5.1 removes)."""
    m = body.mesh(mesh)
    W = m.dense_weights(body.n_bones)
    dom = np.argmax(W, axis=1)
    return np.isin(dom, [body.bone_index("head"), body.bone_index("upperneck")])


# ------------------------------------------------------------------------------------ visibility
_VIS_PX = 240
_DEBUG = bool(__import__('os').environ.get('MF_SHAPE_DEBUG'))


def _visibility_camera(center, points):
    """A virtual square pinhole camera at ``center`` looking at the cloud, covering it."""
    c = points.mean(axis=0)
    pose = look_at(center, c)
    pc = pose.world_to_camera(points)
    z = np.maximum(pc[:, 2], 1e-3)
    ext = max(np.abs(pc[:, 0] / z).max(), np.abs(pc[:, 1] / z).max()) * 1.25 + 1e-3
    f = 0.5 * _VIS_PX / ext
    intr = CameraIntrinsics(f, f, _VIS_PX / 2, _VIS_PX / 2, _VIS_PX, _VIS_PX, 0.0, math.inf, "visibility")
    return intr, pose


def _visible(V, N, faces, cam, center):
    intr, pose = cam
    _, tri = render_depth(V, faces, intr, pose, cull_backfaces=True)
    vis = visible_vertices(tri, faces, V.shape[0])
    facing = np.einsum("pi,pi->p", N, center[None] - V) > 0
    return np.nonzero(vis & facing)[0]


# ------------------------------------------------------------------------------------ energy
def _huber(r, c):
    a = np.abs(r)
    w = np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))
    rho = np.where(a <= c, 0.5 * r * r, c * (a - 0.5 * c))
    return w, rho


class _Pairs:
    """Fixed correspondences of one view: vertex index, target point, normal, type, weight."""

    def __init__(self, p, T, N, plane, wdir):
        self.p = p
        self.T = T
        self.N = N
        self.plane = plane
        self.wdir = wdir
        self.uniq, self.inv = np.unique(p, return_inverse=True)

    def cost(self, X, c):
        """X (U,3) positions of self.uniq. Returns (cost, residual norms, per-pair Huber weight)."""
        diff = X[self.inv] - self.T
        rp = np.einsum("ni,ni->n", diff, self.N)
        rn = np.where(self.plane, rp, np.linalg.norm(diff, axis=1))
        w, rho = _huber(rn, c)
        return float(np.sum(self.wdir * rho)), diff, rp, w

    def normal_eq(self, X, J, c):
        """Σ J^T H J and Σ J^T g over the pairs (IRLS weights at X)."""
        cost, diff, rp, w = self.cost(X, c)
        ww = self.wdir * w
        U = self.uniq.size
        H = np.zeros((U, 3, 3))
        g = np.zeros((U, 3))
        pl = self.plane
        nn = self.N[pl]
        np.add.at(H, self.inv[pl], ww[pl, None, None] * nn[:, :, None] * nn[:, None, :])
        np.add.at(g, self.inv[pl], (ww[pl] * rp[pl])[:, None] * nn)
        pt = ~pl
        eye = np.eye(3)
        np.add.at(H, self.inv[pt], ww[pt, None, None] * eye[None])
        np.add.at(g, self.inv[pt], ww[pt, None] * diff[pt])
        HJ = np.einsum("uij,ujb->uib", H, J)
        A = np.einsum("uia,uib->ab", J, HJ)
        b = np.einsum("uia,ui->a", J, g)
        return A, b, cost


# ------------------------------------------------------------------------------------ fit
def _views_init(rig, views, phi):
    """Initial channels per view: standard pose turned to the facing and moved to the cloud."""
    body = rig.body
    chans = []
    h0 = body.joints(phi)[0]
    for v in views:
        ch = np.zeros(rig.C)
        c = v.points.mean(axis=0)
        d = v.camera_center - c
        yaw = math.atan2(d[1], d[0]) + math.radians(v.facing)
        names = body.channel_names
        ch[names.index("root.rz")] = yaw
        ch[names.index("root.tx"):names.index("root.tx") + 3] = c - h0
        cam = _visibility_camera(v.camera_center, v.points)
        for _ in range(2):
            fr = rig.frame(phi, ch)
            X = rig.positions(fr)
            N = rig.normals(fr)
            vis = _visible(X, N, rig.mesh.faces, cam, v.camera_center)
            if vis.size == 0:
                break
            ch[names.index("root.tx"):names.index("root.tx") + 3] += c - X[vis].mean(axis=0)
        chans.append(ch)
    return chans


def _unpack(theta, rig, chans):
    R, A = rig.R, rig.A
    phi = theta[:R]
    out = []
    for k, ch in enumerate(chans):
        c = ch.copy()
        c[rig.chan] = theta[R + k * A: R + (k + 1) * A]
        out.append(c)
    return phi, out


def _prior(theta, rig, K, opt, center):
    """Prior cost, gradient and (diagonal) Hessian; ``center`` (theta.size,) holds the prior means
    (0, except each view's initial turn for ``root.rz``)."""
    R, A = rig.R, rig.A
    d = np.zeros(theta.size)
    d[:R] = opt.shape_prior * (K / 2.0) / rig.body.shape_std ** 2  # per two views: see FitOptions
    wp = np.where(rig.is_rot & ~rig.is_root_rot, opt.pose_prior, 0.0)
    wp = np.where(rig.is_yaw, opt.turn_prior, wp)
    for k in range(K):
        d[R + k * A: R + (k + 1) * A] = wp
    x = theta - center
    return 0.5 * float(np.sum(d * x ** 2)), d * x, d


def fit_shape(body, views, *, options: FitOptions | None = None, phi0=None, progress=False, mesh: str = "decimated",
              fit_phi: bool = True, chans0=None) -> ShapeResult:
    """Fit one shape φ and one pose χ_k per view to K point clouds (thesis §5.2.3, eq. 5.8).

    Parameters
    ----------
    body : BodyModel
    views : sequence of View
        The target clouds (world frame, z up) with camera centres and rough facings.
    options : FitOptions, optional
    phi0 : (R,) array, optional
        Initial φ (default 0, the mean body).
    progress : bool or callable
        Progress convention of :mod:`motionfusion.progress` (one unit per ICP iteration).
    mesh : "decimated" or "full"
        Model mesh whose vertices make the correspondences (default the decimated one).
    fit_phi : bool
        False keeps φ = ``phi0`` and fits the poses only.
    chans0 : (K, C) array, optional
        Initial poses (default: the standard pose placed on each cloud).


    Returns
    -------
    ShapeResult
        φ, the K poses (all channels of ``body.skeleton(phi)``), the full-mesh rest vertices,
        the final RMS residual (mm) and the work done (``meta["history"]``: cost per iteration).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> body = load()
    >>> V = body.pose(None, None, mesh="full").vertices        # the mean body, standard pose
    >>> front = View(V[V[:, 0] > 0.0] + [2.0, 0, 0], camera_center=[5.0, 0.0, 1.0], facing=0.0)
    >>> r = fit_shape(body, [front], options=FitOptions(levels=((300, 600, 3),), gates=(0.2,)))
    >>> r.poses.shape
    (1, 96)
    """
    opt = options or FitOptions()
    views = list(views)
    if not views:
        raise ParameterError("fit_shape: no views")
    with _one_blas_thread():
        r = _fit_shape(body, views, opt, phi0, progress, mesh, fit_phi, chans0)
        if opt.final_iterations > 0 and mesh == "decimated":
            fin = replace(opt, levels=((None, None, int(opt.final_iterations)),), gates=(opt.final_gate,),
                          m2c_max_angle=opt.final_m2c_max_angle, final_iterations=0)
            r2 = _fit_shape(body, views, fin, r.phi, progress, "full", fit_phi, r.poses, r.meta["turn0"])
            r2.iterations += r.iterations
            r2.seconds += r.seconds
            r2.meta["history"] = r.meta["history"] + r2.meta["history"]
            r2.meta["mesh"] = "decimated, then full"
            r = r2
        return r


def _one_blas_thread():
    """Small dense solves run fastest on one BLAS thread (and the fit is meant for one core)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(1)


def _fit_shape(body, views, opt, phi0, progress, mesh, fit_phi, chans0=None, turn0=None):
    """One schedule; ``turn0`` (K,) the turn prior's centres (default: the initial turns)."""
    t0 = time.perf_counter()
    rig = _Rig(body, mesh, opt.dofs)
    R, A, K = rig.R, rig.A, len(views)
    phi = np.zeros(R) if phi0 is None else np.asarray(phi0, dtype=float).reshape(R).copy()
    chans = _views_init(rig, views, phi) if chans0 is None else [np.asarray(c, float).copy() for c in chans0]
    theta = np.concatenate([phi] + [c[rig.chan] for c in chans])
    is_turn = np.r_[np.zeros(R, bool), np.tile(rig.is_yaw, K)]
    center = np.where(is_turn, theta, 0.0)
    if turn0 is not None:
        center[is_turn] = np.asarray(turn0, dtype=float)
    npts = np.array([v.points.shape[0] for v in views], dtype=float)
    vw = K * npts / npts.sum() if opt.view_weighting == "points" else np.ones(K)
    trees = [cKDTree(v.points) for v in views]
    cams = [_visibility_camera(v.camera_center, v.points) for v in views]
    rng = np.random.default_rng(opt.seed)
    subsets = []
    for lev in opt.levels:
        subsets.append([None if lev[1] is None or lev[1] >= v.points.shape[0]
                        else rng.choice(v.points.shape[0], lev[1], replace=False) for v in views])
    lam = 1e-3
    history = []
    total_iters = sum(lev[2] for lev in opt.levels)
    it_count = 0
    step_gd = 1.0
    prog = iter(track(range(total_iters), progress=progress, desc="shape fit", unit="it"))
    final_pairs = None
    for li, (n_mesh, n_cloud, n_it) in enumerate(opt.levels):
        gate = opt.gates[li]
        for _ in range(n_it):
            next(prog, None)
            it_count += 1
            phi, chs = _unpack(theta, rig, chans)
            frames = [rig.frame(phi, ch) for ch in chs]
            pairs = []
            for k, v in enumerate(views):
                fr = frames[k]
                X = rig.positions(fr)
                N = rig.normals(fr)
                vis = _visible(X, N, rig.mesh.faces, cams[k], v.camera_center)
                if vis.size < 10:
                    raise ParameterError(f"view {v.name or k}: the body model left the camera's view")
                fl = v.meta.get("floor")
                vis_m = vis
                if opt.m2c_max_angle < 90.0:  # no mesh -> cloud pairs where the sensor drops grazing surface
                    ray = v.camera_center[None] - X[vis]
                    cosi = np.einsum("pi,pi->p", N[vis], ray) / np.linalg.norm(ray, axis=1)
                    vis_m = vis[cosi > math.cos(math.radians(opt.m2c_max_angle))]
                if fl is not None:  # vertices in the band removed with the floor have no data
                    hgt = X[vis_m] @ np.asarray(fl[0]) + fl[1]
                    vis_m = vis_m[hgt > fl[2] + 0.01]
                msub = vis_m if n_mesh is None or n_mesh >= vis_m.size else rng.choice(vis_m, n_mesh,
                                                                                        replace=False)
                d1, q1 = trees[k].query(X[msub])
                ok1 = d1 <= gate
                p_list = [msub[ok1]]
                T_list = [v.points[q1[ok1]]]
                wd = [np.full(int(ok1.sum()), 1.0 / max(msub.size, 1))]
                if opt.both_directions:
                    cs = subsets[li][k]
                    C = v.points if cs is None else v.points[cs]
                    d2, j2 = cKDTree(X[vis]).query(C)
                    ok2 = d2 <= gate
                    p_list.append(vis[j2[ok2]])
                    T_list.append(C[ok2])
                    wd.append(np.full(int(ok2.sum()), 1.0 / max(C.shape[0], 1)))
                p = np.concatenate(p_list)
                T = np.concatenate(T_list)
                dist = np.linalg.norm(X[p] - T, axis=1)
                # cloud -> mesh pairs end at a vertex, not at the closest surface point: allow for
                # the mesh spacing before falling back to point-to-point
                tau = np.full(p.size, opt.tau)
                n1 = p_list[0].size
                tau[n1:] += opt.spacing_factor * rig.spacing[p[n1:]]
                plane = (dist <= tau) if not opt.point_only else np.zeros(p.size, bool)
                pairs.append(_Pairs(p, T, N[p], plane, vw[k] * np.concatenate(wd)))
            final_pairs = pairs
            # linearize
            Htot = np.zeros((theta.size, theta.size))
            gtot = np.zeros(theta.size)
            cost = 0.0
            for k, pr in enumerate(pairs):
                X, J = rig.jac(frames[k], pr.uniq)
                Ak, bk, ck = pr.normal_eq(X, J, opt.robust_scale)
                sl = np.r_[np.arange(R), R + k * A + np.arange(A)]
                Htot[np.ix_(sl, sl)] += Ak
                gtot[sl] += bk
                cost += ck
            pc, pg, pd = _prior(theta, rig, K, opt, center)
            cost += pc
            gtot += pg
            Htot[np.diag_indices_from(Htot)] += pd
            frozen = np.zeros(theta.size, bool)
            if not fit_phi:
                frozen[:R] = True
            if frozen.any():
                Htot[frozen, :] = 0
                Htot[:, frozen] = 0
                Htot[frozen, frozen] = 1.0
                gtot[frozen] = 0
            history.append(cost)

            def trial(th):
                ph, cs_ = _unpack(th, rig, chans)
                tot = _prior(th, rig, K, opt, center)[0]
                for k, pr in enumerate(pairs):
                    fr = rig.frame(ph, cs_[k])
                    Xn = rig.positions(fr, pr.uniq)
                    tot += pr.cost(Xn, opt.robust_scale)[0]
                return tot

            dg = np.maximum(np.diag(Htot), 1e-12)
            accepted = False
            if opt.method == "lm":
                for _try in range(5):
                    Hd = Htot + lam * np.diag(dg)
                    try:
                        delta = -np.linalg.solve(Hd, gtot)
                    except np.linalg.LinAlgError:
                        lam *= 10
                        continue
                    new = trial(theta + delta)
                    if _DEBUG:
                        print(f"it {it_count} lam {lam:.1e} cost {cost*1e6:.2f} new {new*1e6:.2f} |d| {np.abs(delta).max():.3g}")
                    if new < cost:
                        theta = theta + delta
                        lam = max(lam / 3.0, 1e-6)
                        accepted = True
                        break
                    lam *= 4.0
            else:  # conditioned gradient descent with backtracking
                dirn = -gtot / dg
                s = min(step_gd * 2.0, 1.0)
                for _try in range(8):
                    new = trial(theta + s * dirn)
                    if new < cost:
                        theta = theta + s * dirn
                        accepted = True
                        break
                    s *= 0.5
                step_gd = s
            if not accepted and li == len(opt.levels) - 1:
                break
    phi, chs = _unpack(theta, rig, chans)
    # final residual over the last correspondences (RMS of d_tau, mm)
    res = []
    for k, pr in enumerate(final_pairs or []):
        fr = rig.frame(phi, chs[k])
        Xn = rig.positions(fr, pr.uniq)
        _, diff, rp, _ = pr.cost(Xn, opt.robust_scale)
        rn = np.where(pr.plane, np.abs(rp), np.linalg.norm(diff, axis=1))
        res.append(rn)
    rr = np.concatenate(res) if res else np.array([np.nan])
    seconds = time.perf_counter() - t0
    return ShapeResult(
        phi=phi, poses=np.stack(chs), channel_names=body.channel_names,
        rest_vertices=body.shape(phi, mesh="full"), inputs=[v.name for v in views],
        residual_mm=float(np.sqrt(np.mean(rr ** 2)) * 1000.0), iterations=it_count, seconds=seconds,
        method=f"{'levenberg-marquardt' if opt.method == 'lm' else 'conditioned gradient descent'} ICP, "
               f"{'point-to-point' if opt.point_only else 'point/plane tau=%g mm' % (opt.tau * 1000)}",
        model=str(body.source),
        meta={"history": history, "n_points": [int(v.points.shape[0]) for v in views],
              "facing_deg": [float(v.facing) for v in views], "median_residual_mm": float(np.median(rr) * 1000.0),
              "options": {k: getattr(opt, k) for k in ("tau", "robust_scale", "shape_prior", "pose_prior", "turn_prior",
                                                       "view_weighting", "final_iterations", "method",
                                                       "point_only", "both_directions")},
              "mesh": mesh, "fitted_dofs": list(opt.dofs), "turn0": center[is_turn].tolist()})


def fit_to_vertices(body, targets, *, phi0=None, chans0=None, fit_phi: bool = True, mesh: str = "full",
                    iterations: int = 30, shape_prior: float = 0.0, dofs=FIT_DOFS, weights=None, stride: int = 1):
    """Fit φ (optional) and poses to meshes with known vertex correspondences (point-to-point).

    Used by the evaluation (§5.2.4): the pose compensation with φ fixed, and the PCA floor (φ
    and χ fitted to the true full mesh itself).

    Parameters
    ----------
    body : BodyModel
    targets : (K, P, 3) or (P, 3) array
        Vertices of ``mesh`` in the same order.
    phi0, chans0 : optional initial φ (R,) and channels (K, C)
    fit_phi : bool
    mesh : str
    iterations : int
    shape_prior : float
        Weight of ½Σ(φ_i/σ_i)² relative to the mean squared vertex distance (m²).
    dofs : sequence of channel names fitted
    weights : (P,) array, optional
        Per-vertex weights (e.g. 0 on the head).
    stride : int
        Use every ``stride``-th vertex only (faster; the full mesh is dense).

    Returns
    -------
    phi (R,), channels (K, C), rms (m)
    """
    T = np.asarray(targets, dtype=float)
    if T.ndim == 2:
        T = T[None]
    rig = _Rig(body, mesh, dofs)
    P = rig.mesh.n_vertices
    if T.shape[1:] != (P, 3):
        raise ParameterError(f"targets must be (K, {P}, 3) vertices of the {mesh} mesh, got {T.shape}")
    K = T.shape[0]
    R, A = rig.R, rig.A
    phi = np.zeros(R) if phi0 is None else np.asarray(phi0, dtype=float).copy()
    chans = [np.zeros(rig.C) for _ in range(K)] if chans0 is None else [np.asarray(c, float).copy() for c in chans0]
    idx = np.arange(0, P, max(int(stride), 1))
    w = np.ones(P) if weights is None else np.asarray(weights, dtype=float)
    w = w[idx] / w[idx].sum()
    T = T[:, idx]
    theta = np.concatenate([phi] + [c[rig.chan] for c in chans])
    dprior = np.zeros(theta.size)
    dprior[:R] = shape_prior / body.shape_std ** 2

    def cost_of(th):
        ph, cs = _unpack(th, rig, chans)
        c = 0.5 * float(np.sum(dprior * th ** 2))
        for k in range(K):
            X = rig.positions(rig.frame(ph, cs[k]), idx)
            c += 0.5 * float(np.sum(w * np.sum((X - T[k]) ** 2, axis=1)))
        return c

    lam = 1e-4
    cost = cost_of(theta)
    for _ in range(int(iterations)):
        ph, cs = _unpack(theta, rig, chans)
        H = np.diag(dprior.copy())
        g = dprior * theta
        for k in range(K):
            X, J = rig.jac(rig.frame(ph, cs[k]), idx)
            sl = np.r_[np.arange(R), R + k * A + np.arange(A)]
            Jw = J * w[:, None, None]
            H[np.ix_(sl, sl)] += np.einsum("pia,pib->ab", Jw, J)
            g[sl] += np.einsum("pia,pi->a", Jw, X - T[k])
        if not fit_phi:
            H[:R, :] = 0
            H[:, :R] = 0
            H[np.arange(R), np.arange(R)] = 1.0
            g[:R] = 0
        dg = np.maximum(np.diag(H), 1e-15)
        ok = False
        for _t in range(6):
            delta = -np.linalg.solve(H + lam * np.diag(dg), g)
            new = cost_of(theta + delta)
            if new < cost:
                rel = (cost - new) / max(cost, 1e-30)
                theta, cost = theta + delta, new
                lam = max(lam / 3, 1e-8)
                ok = True
                break
            lam *= 4
        if not ok or rel < 1e-7:
            break
    ph, cs = _unpack(theta, rig, chans)
    return ph, np.stack(cs), math.sqrt(2 * cost)
