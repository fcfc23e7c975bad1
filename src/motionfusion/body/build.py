"""Build the bundled body model (``data/body/body_model.npz``) from anny — reproducibly.

This is the only module of the package that imports torch and anny, and it does so lazily
inside :func:`build`. It needs the optional extra ``anny``, ``torch==2.13.0`` (CPU wheel) and
``fast-simplification`` (quadric decimation of the tracking mesh)::

    pip install anny==0.6.2 torch==2.13.0 fast-simplification==0.2.0
    ANNY_CACHE_DIR=/tmp/anny_cache python -m motionfusion.body.build --force   # later: motionfusion body build

The first run builds anny's model data (about 2 min, 1.1 GB in ``ANNY_CACHE_DIR``); no network
is used (SMPL topologies, which would download non-commercial data, are never requested).

What is built (thesis §5.2.2 with anny in place of the 127 registered scans)
-----------------------------------------------------------------------------
* **Bodies.** ``anny.Anny(rig="cmu_mb", …)`` on the MakeHuman base mesh (CC0 assets, Apache-2.0
  code): triangulated, nudity edits applied, eyes kept, tongue removed (13,492 visible
  vertices), and the 280 MakeHuman joint-cube helper vertices that anny averages to place its
  joints kept as hidden rows. Each body is a rest (A-)pose mesh.
* **Shape space sampled** (:data:`DEFAULTS`): all 11 anny phenotypes — gender ~ U(0,1),
  morphological age ~ U(18, 65) years mapped to anny's age by anny's
  ``SimpleShapeDistribution``, height/weight/muscle/proportions from its WHO-calibrated
  age- and gender-conditional Beta distributions, race mix/cup size/firmness ~ U(0,1) — plus
  16 symmetric local changes of body proportions (:data:`LOCAL_CHANGES`: limb lengths, torso
  segment lengths, circumferences), each ~ N(0, 0.25²) clipped to ±0.75. Phenotypes alone span
  a six- to eleven-dimensional curved family that R = 13 reproduces almost exactly; the local
  changes add the independent person-to-person variation of proportions that a scan database
  has, so R = 13 is a real truncation, as in the thesis. Figures for both spaces are stored.
* **PCA** (eq. 5.1–5.3): ``n_train`` = 2,000 bodies (torch seed ``seed``), mean M₀, the
  eigenvectors of the autocorrelation matrix via the Gram matrix, signs fixed so each
  eigenvector's largest entry is positive; ``n_components`` = 30 stored (float32).
  ``n_test`` = 200 further bodies (seed ``seed + 1``) give the held-out errors.
* **Frame.** anny is z-up, facing −y, left +x; we rotate by Rz(+90°) so the body faces +x with
  its left towards +y (the rest facing of ``read_asf`` skeletons) and translate so that the
  mean body's lowest vertex is at z = 0 and its root joint at x = y = 0.
* **Rig.** Bone heads/tails: anny's own joint definitions (means of joint-cube helper vertices,
  two neck points means of two surface vertices) as a sparse regressor over all rows —
  identical to anny's joints to round-off. Skinning: anny's ``cmu_mb`` weights, all up to 7
  per vertex (no truncation). Bones get their ASF names (``LeftUpLeg`` → ``lfemur`` …).
* **Decimated mesh.** fast-simplification's quadric decimation of M₀ to ~6,500 vertices; each
  decimated vertex is then projected onto the nearest full-mesh triangle among those around
  the full vertices it absorbed, giving the barycentric map B.
* **Checks** stored in the metadata: the regressor against anny's joints, our NumPy/numba LBS
  against anny's posed vertices (same rest mesh, same random pose), part-label symmetry.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["DEFAULTS", "LOCAL_CHANGES", "RIG_TO_ASF", "PART_OF_RIG_BONE", "build", "main"]

#: local changes sampled on top of the phenotypes (unsided, i.e. left–right symmetric)
LOCAL_CHANGES = (
    "measure-upperarm-length-incr", "measure-lowerarm-length-incr", "measure-upperleg-height-incr",
    "measure-lowerleg-height-incr", "measure-neck-height-incr", "measure-napetowaist-dist-incr",
    "measure-waisttohip-dist-incr", "measure-shoulder-dist-incr", "measure-upperarm-circ-incr",
    "measure-thigh-circ-incr", "measure-calf-circ-incr", "measure-hips-circ-incr", "measure-waist-circ-incr",
    "measure-bust-circ-incr", "measure-neck-circ-incr", "buttocks-volume-incr",
)

DEFAULTS = dict(
    n_train=2000, n_test=200, seed=20130, n_components=30, default_n_shape=13, decimate_to=6500,
    local_sigma=0.25, local_clip=0.75, age_years=(18.0, 65.0), rig="cmu_mb",
)

#: anny ``cmu_mb`` bone → HDM05/CMU ASF bone (same parent tree)
RIG_TO_ASF = {
    "Hips": "root", "LHipJoint": "lhipjoint", "LeftUpLeg": "lfemur", "LeftLeg": "ltibia", "LeftFoot": "lfoot",
    "LeftToeBase": "ltoes", "RHipJoint": "rhipjoint", "RightUpLeg": "rfemur", "RightLeg": "rtibia",
    "RightFoot": "rfoot", "RightToeBase": "rtoes", "LowerBack": "lowerback", "Spine": "upperback",
    "Spine1": "thorax", "Neck": "lowerneck", "Neck1": "upperneck", "Head": "head", "LeftShoulder": "lclavicle",
    "LeftArm": "lhumerus", "LeftForeArm": "lradius", "LeftHand": "lwrist", "LeftFingerBase": "lhand",
    "LeftHandFinger1": "lfingers", "LThumb": "lthumb", "RightShoulder": "rclavicle", "RightArm": "rhumerus",
    "RightForeArm": "rradius", "RightHand": "rwrist", "RightFingerBase": "rhand", "RightHandFinger1": "rfingers",
    "RThumb": "rthumb",
}

#: body part (thesis §6.2) of each rig bone; unlisted bones are "body"
PART_OF_RIG_BONE = {
    **{b: "larm" for b in ("LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase", "LeftHandFinger1", "LThumb")},
    **{b: "rarm" for b in ("RightArm", "RightForeArm", "RightHand", "RightFingerBase", "RightHandFinger1", "RThumb")},
    **{b: "lleg" for b in ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")},
    **{b: "rleg" for b in ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")},
}

#: body frame ← anny frame
Q_ANNY = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _log(msg):
    print(f"[body build] {msg}", file=sys.stderr, flush=True)


def _imports():
    try:
        import anny  # noqa: F401
        import torch  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the optional extra
        raise ImportError("building the body model needs the optional extra: "
                          "pip install anny==0.6.2 torch==2.13.0 fast-simplification==0.2.0") from e
    import anny
    import torch

    return anny, torch


def anny_topology():
    """The anny topology used: MakeHuman base mesh, triangles, eyes, no tongue, helpers kept."""
    from anny.models.model_data import TopologyConfig

    return TopologyConfig(base_mesh="makehuman", nudity_edits=True, remove_unattached_vertices=False,
                          triangulate_faces=True, eyes=True, tongue=False, submodel="body")


def make_anny_model(*, rig="cmu_mb", topology=None):
    """The anny model the build samples (float64, dense LBS, all local changes available)."""
    anny, torch = _imports()
    return anny.Anny(rig=rig, topology=anny_topology() if topology is None else topology, local_changes="all",
                     phenotypes="all", phenotype_blendshapes="original", skinning_method="lbs")


def _regressor(model):
    """Per bone the base-mesh vertex indices anny averages for its head and tail."""
    import torch
    import anny.utils.obj_utils as obj_utils
    from anny.paths import get_anny_root_dir

    root = Path(get_anny_root_dir())
    _, _, groups = obj_utils.load_obj_file(str(root / "data/mpfb2/3dobjs/base.obj"), dtype=torch.float64)
    rig = json.loads((root / "data/mpfb2/rigs/standard/rig.cmu_mb.json").read_text())
    if "bones" in rig:
        rig = rig["bones"]

    def ids(d):
        if d["strategy"] == "CUBE":
            return np.unique(groups[d["cube_name"]]["face_vertex_indices"].numpy().ravel())
        if d["strategy"] == "MEAN":
            return np.asarray(d["vertex_indices"])
        if d["strategy"] == "VERTEX":
            return np.asarray([d["vertex_index"]])
        raise NotImplementedError(d["strategy"])

    heads = [ids(rig[b]["head"]) for b in model.bone_labels]
    tails = [ids(rig[b]["tail"]) for b in model.bone_labels]
    return heads, tails


def sample_parameters(model, n, seed, cfg):
    """Phenotype (n, 11) and local-change (n, L) parameters of n bodies, reproducible from ``seed``."""
    import torch
    from anny.shape_distribution import SimpleShapeDistribution

    torch.manual_seed(int(seed))
    lo, hi = cfg["age_years"]
    dist = SimpleShapeDistribution(model, morphological_age_distribution=torch.distributions.Uniform(
        torch.tensor(float(lo), dtype=model.dtype), torch.tensor(float(hi), dtype=model.dtype)))
    _, ph = dist.sample(n)
    pheno = torch.stack([ph[k] for k in model.phenotype_labels], dim=1)
    local = torch.randn(n, len(LOCAL_CHANGES), dtype=model.dtype) * cfg["local_sigma"]
    local = local.clamp(-cfg["local_clip"], cfg["local_clip"])
    return pheno.numpy(), local.numpy()


def blendshape_coefficients(model, pheno, local):
    """anny blendshape coefficients for phenotypes (n,11) and our local changes (n,L)."""
    import torch

    n = pheno.shape[0]
    full_local = torch.zeros(n, len(model.local_change_labels), dtype=model.dtype)
    for j, lab in enumerate(LOCAL_CHANGES):
        full_local[:, model.local_change_labels.index(lab)] = torch.as_tensor(local[:, j], dtype=model.dtype)
    with torch.no_grad():
        c = model._get_phenotype_blendshape_coefficients(
            torch.as_tensor(pheno, dtype=model.dtype), full_local, torch.zeros(n, 0, dtype=model.dtype))
    return c.numpy()


class _Bodies:
    """Rest vertices (rows = visible then hidden) of anny bodies in anny's frame."""

    def __init__(self, model, rows):
        self.model = model
        T = model.template_vertices.numpy()
        self.T = T[rows].reshape(-1)
        self.Bs = model.blendshapes.numpy()[:, rows, :].reshape(model.blendshapes.shape[0], -1)

    def __call__(self, pheno, local, chunk=250):
        out = []
        for s in range(0, pheno.shape[0], chunk):
            c = blendshape_coefficients(self.model, pheno[s:s + chunk], local[s:s + chunk])
            nz = np.nonzero(np.any(c != 0, axis=0))[0]
            out.append(self.T[None] + c[:, nz] @ self.Bs[nz])
        return np.concatenate(out).reshape(pheno.shape[0], -1, 3)


def _pca(X, n_components):
    """Mean, unit eigenvectors (D, R) and eigenvalues of the autocorrelation of rows of X (S, D)."""
    mean = X.mean(0)
    Xc = X - mean
    G = Xc @ Xc.T / X.shape[0]
    lam, U = np.linalg.eigh(G)
    order = np.argsort(lam)[::-1][:n_components]
    lam, U = lam[order], U[:, order]
    Phi = Xc.T @ U / np.sqrt(X.shape[0] * lam)
    big = np.argmax(np.abs(Phi), axis=0)
    Phi *= np.sign(Phi[big, np.arange(Phi.shape[1])])
    total = np.trace(G)
    return mean, Phi, lam, total


def heldout_errors(mean, Phi, X_test, n_visible, *, Rs=(5, 13, 30)):
    """Per R: mean and max per-vertex reconstruction error (mm) over visible vertices of X_test."""
    out = {}
    D = X_test - mean
    for R in Rs:
        P = Phi[:, :R]
        rec = D - (D @ P) @ P.T
        e = np.linalg.norm(rec.reshape(X_test.shape[0], -1, 3)[:, :n_visible], axis=2) * 1000.0
        out[str(R)] = {"mean_mm": float(e.mean()), "max_mm": float(e.max()), "p99_mm": float(np.percentile(e, 99))}
    return out


def _decimate_half(V, F, target_vertices):
    """Quadric decimation of (V, F) (border kept) and the barycentric map of each new vertex onto (V, F)."""
    import fast_simplification
    import trimesh

    tc = int(round(F.shape[0] * target_vertices / V.shape[0]))
    _, _, collapses = fast_simplification.simplify(V, F.astype(np.int32), target_count=tc, return_collapses=True,
                                                   preserve_border=True)
    Vd, Fd, mapping = fast_simplification.replay_simplification(V.astype(np.float64), F.astype(np.int32), collapses)
    Pd = Vd.shape[0]
    vf = [[] for _ in range(V.shape[0])]
    for f, tri in enumerate(F):
        for v in tri:
            vf[v].append(f)
    cand_d, cand_f = [], []
    for v in range(V.shape[0]):
        d = mapping[v]
        cand_d.extend([d] * len(vf[v]))
        cand_f.extend(vf[v])
    cand_d = np.asarray(cand_d)
    cand_f = np.asarray(cand_f)
    tris = V[F[cand_f]]
    cp = trimesh.triangles.closest_point(tris, Vd[cand_d])
    dist = np.linalg.norm(cp - Vd[cand_d], axis=1)
    order = np.lexsort((dist, cand_d))
    first = np.r_[True, cand_d[order][1:] != cand_d[order][:-1]]
    best = order[first]
    if not np.array_equal(cand_d[best], np.arange(Pd)):
        raise RuntimeError("decimation: a decimated vertex has no candidate triangle")
    tri_idx = F[cand_f[best]]
    bary = trimesh.triangles.points_to_barycentric(V[tri_idx], cp[best])
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(1, keepdims=True)
    return Fd.astype(np.int64), tri_idx.astype(np.int64), bary, dist[best]


def _decimate(V, F, target_vertices, tol=1e-6):
    """Left–right symmetric decimation of the (symmetric) mean mesh.

    The left half (y ≥ 0) is decimated with its midline border kept, then mirrored; each right
    vertex maps to the mirror triangle of its left twin with the same barycentric weights.
    Returns faces, the full-mesh triangle (Pd,3) and weights (Pd,3) of each decimated vertex,
    and each vertex's projection distance onto the full mesh (m).
    """
    from scipy.spatial import cKDTree

    d, mirror = cKDTree(V).query(V * [1.0, -1.0, 1.0])
    if d.max() > 5e-4 or not np.array_equal(mirror[mirror], np.arange(V.shape[0])):
        raise RuntimeError(f"mean mesh is not left-right symmetric ({d.max():.2e} m)")
    tol = max(tol, float(np.abs(V[mirror == np.arange(V.shape[0]), 1]).max(initial=0.0)) * 1.01)
    y = V[:, 1]
    side = np.where(y > tol, 1, np.where(y < -tol, -1, 0))
    fs = side[F]
    left = np.all(fs >= 0, axis=1) & np.any(fs > 0, axis=1)
    right = np.all(fs <= 0, axis=1) & np.any(fs < 0, axis=1)
    if left.sum() + right.sum() != F.shape[0] or left.sum() != right.sum():
        raise RuntimeError("mesh faces do not split into mirror halves at y = 0")
    Fl = F[left]
    used = np.unique(Fl)
    loc = np.full(V.shape[0], -1)
    loc[used] = np.arange(used.size)
    n_mid_full = int((side[used] == 0).sum())
    Fd, tri, bary, dist = _decimate_half(V[used], loc[Fl], (target_vertices + n_mid_full) / 2.0)
    tri = used[tri]  # full-mesh indices
    pts = np.einsum("pk,pki->pi", bary, V[tri])
    mid = np.all(side[tri][np.arange(tri.shape[0])[:, None], np.argsort(-bary, 1)[:, :1]] == 0, axis=1) & \
        (np.abs(pts[:, 1]) <= tol)
    n = pts.shape[0]
    new_index = np.where(mid, np.arange(n), -1)
    off = np.cumsum(~mid) - 1
    new_index[~mid] = n + off[~mid]
    mirror_of = np.nonzero(~mid)[0]
    tri_all = np.concatenate([tri, mirror[tri[mirror_of]]])
    bary_all = np.concatenate([bary, bary[mirror_of]])
    dist_all = np.concatenate([dist, dist[mirror_of]])
    Fr = new_index[Fd][:, ::-1]  # mirrored faces, reversed winding
    keep = ~np.all(mid[Fd], axis=1)
    faces = np.concatenate([Fd, Fr[keep]])
    return faces.astype(np.int64), tri_all.astype(np.int64), bary_all, dist_all


def _parts(dominant_bone, rig_names):
    from .model import PART_NAMES

    lab = np.array([PART_NAMES.index(PART_OF_RIG_BONE.get(rig_names[b], "body")) for b in range(len(rig_names))])
    return lab[dominant_bone].astype(np.int8)


def _world_pose_transforms(h, parents, q, root):
    """R (B,3,3), t (B,3), p for world rotations q (B,4) and a root joint position (body frame)."""
    from .. import rotations as rot

    R = rot.to_matrix(q)
    p = np.empty_like(h)
    p[0] = root
    for b in range(1, len(parents)):
        a = parents[b]
        p[b] = p[a] + R[a] @ (h[b] - h[a])
    return R, p - np.einsum("bij,bj->bi", R, h), p


def compare_with_anny(model, pheno, local, rows, n_visible, J, skin_index, skin_weight, offset, *, seed=7,
                      repeat=0):
    """Pose one anny body with a random pose in anny and in our LBS; max vertex difference (mm).

    Both use the same rest mesh (anny's, not the PCA reconstruction) and the same world bone
    rotations; anny runs with pose parameterization "world". Returns (max_mm, anny_ms, ours_ms).
    """
    import torch

    from .. import rotations as rot
    from .model import skin_vertices

    rng = np.random.default_rng(seed)
    bodies = _Bodies(model, rows)
    X = bodies(pheno[:1], local[:1])[0] @ Q_ANNY.T + offset  # body frame
    h = J[: len(model.bone_labels)] @ X
    B = len(model.bone_labels)
    q = rot.from_rotvec(rng.normal(scale=0.4, size=(B, 3)))
    R, t, p = _world_pose_transforms(h, np.asarray(model.bone_parents), q, h[0] + [0.1, -0.2, 0.05])
    coeffs = torch.as_tensor(blendshape_coefficients(model, pheno[:1], local[:1]))
    with torch.no_grad():
        rest_pose = model.get_rest_model(coeffs)["rest_bone_poses"][0].numpy()
    Ra = Q_ANNY.T @ R @ Q_ANNY  # rotations in anny's frame
    Wm = np.tile(np.eye(4), (B, 1, 1))
    Wm[:, :3, :3] = Ra @ rest_pose[:, :3, :3]
    Wm[:, :3, 3] = (p - offset) @ Q_ANNY  # Q^T (p - o) as row vectors
    Wt = torch.as_tensor(Wm[None])
    ph = torch.as_tensor(pheno[:1], dtype=model.dtype)
    full_local = torch.zeros(1, len(model.local_change_labels), dtype=model.dtype)
    for j, lab in enumerate(LOCAL_CHANGES):
        full_local[0, model.local_change_labels.index(lab)] = float(local[0, j])

    def run_anny():
        with torch.no_grad():
            return model(pose_parameters=Wt, phenotype_kwargs=ph, local_changes_kwargs=full_local,
                         pose_parameterization="world")["vertices"][0].numpy()

    Va = run_anny()
    Va = Va[rows[:n_visible]] @ Q_ANNY.T + offset
    Vo = skin_vertices(X[:n_visible], skin_index, skin_weight, R[None], t[None])[0]
    diff = float(np.abs(Va - Vo).max() * 1000.0)
    ta = to = float("nan")
    if repeat:
        best = np.inf
        for _ in range(repeat):
            s = time.perf_counter()
            run_anny()
            best = min(best, time.perf_counter() - s)
        ta = best * 1000.0
        best = np.inf
        for _ in range(repeat):
            s = time.perf_counter()
            skin_vertices(X[:n_visible], skin_index, skin_weight, R[None], t[None])
            best = min(best, time.perf_counter() - s)
        to = best * 1000.0
    return diff, ta, to


def build(out=None, *, force=False, **overrides) -> dict:
    """Build the body model and write it to ``out`` (default: the bundled path). Returns the metadata.

    Keyword overrides: any key of :data:`DEFAULTS`.
    """
    cfg = dict(DEFAULTS)
    unknown = set(overrides) - set(cfg)
    if unknown:
        raise TypeError(f"build: unknown parameters {sorted(unknown)}")
    cfg.update(overrides)
    anny, torch = _imports()
    import fast_simplification  # noqa: F401  (fail early)

    from ..io.atomic import atomic_path
    from .model import DEFAULT_PATH, FORMAT_VERSION, PART_NAMES, BodyModel

    out = Path(DEFAULT_PATH if out is None else out)
    from ..io.atomic import check_new

    check_new([out], force=force)
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    t0 = time.time()
    _log("loading anny (first run builds its cache, ~2 min)")
    model = make_anny_model(rig=cfg["rig"])
    if [RIG_TO_ASF.get(b) for b in model.bone_labels].count(None):
        raise RuntimeError(f"unexpected rig bones: {model.bone_labels}")
    F_all = model.faces.numpy()
    visible = np.unique(F_all)
    heads, tails = _regressor(model)
    hidden = np.setdiff1d(np.unique(np.concatenate(heads + tails)), visible)
    rows = np.concatenate([visible, hidden])
    pos = np.full(model.template_vertices.shape[0], -1)
    pos[rows] = np.arange(rows.size)
    P = visible.size
    B = len(model.bone_labels)
    # sparse regressor over rows: heads then tails
    jp, ji, jw = [0], [], []
    for ids in heads + tails:
        ji.extend(pos[ids].tolist())
        jw.extend([1.0 / len(ids)] * len(ids))
        jp.append(len(ji))
    import scipy.sparse as sp

    J = sp.csr_matrix((np.array(jw), np.array(ji), np.array(jp)), shape=(2 * B, rows.size))
    T = model.template_vertices.numpy()
    reg_err = max(float(np.abs(J[:B] @ T[rows] - model.template_bone_heads.numpy()).max()),
                  float(np.abs(J[B:] @ T[rows] - model.template_bone_tails.numpy()).max()))
    faces = pos[F_all]
    assert faces.min() >= 0 and faces.max() < P
    # skinning weights of visible vertices, compacted
    w = model.vertex_bone_weights.numpy()[visible]
    bi = model.vertex_bone_indices.numpy()[visible]
    order = np.argsort(-w, axis=1, kind="stable")
    w = np.take_along_axis(w, order, 1)
    bi = np.take_along_axis(bi, order, 1)
    K = int((w > 0).sum(1).max())
    w, bi = w[:, :K], np.where(w[:, :K] > 0, bi[:, :K], 0)
    w = w / w.sum(1, keepdims=True)

    bodies = _Bodies(model, rows)
    _log(f"sampling {cfg['n_train']} + {cfg['n_test']} bodies")
    ph_tr, lc_tr = sample_parameters(model, cfg["n_train"], cfg["seed"], cfg)
    ph_te, lc_te = sample_parameters(model, cfg["n_test"], cfg["seed"] + 1, cfg)
    X_tr = bodies(ph_tr, lc_tr)
    X_te = bodies(ph_te, lc_te)
    heights = X_tr[:, :P, 2].max(1) - X_tr[:, :P, 2].min(1)
    # body frame
    X_tr = X_tr @ Q_ANNY.T
    X_te = X_te @ Q_ANNY.T
    m0 = X_tr.mean(0)
    root = J[0] @ m0
    offset = np.array([-root[0, 0], -root[0, 1], -m0[:P, 2].min()])
    X_tr += offset
    X_te += offset
    _log("PCA")
    S = X_tr.shape[0]
    mean, Phi, lam, total = _pca(X_tr.reshape(S, -1), cfg["n_components"])
    err = heldout_errors(mean, Phi, X_te.reshape(X_te.shape[0], -1), P)
    # the phenotype-only space for comparison (same seeds, no local changes)
    Xp_tr = (bodies(ph_tr, np.zeros_like(lc_tr)) @ Q_ANNY.T + offset).reshape(S, -1)
    Xp_te = (bodies(ph_te, np.zeros_like(lc_te)) @ Q_ANNY.T + offset).reshape(X_te.shape[0], -1)
    mp, Pp, _, _ = _pca(Xp_tr, cfg["n_components"])
    err_pheno = heldout_errors(mp, Pp, Xp_te, P)
    del Xp_tr, Xp_te
    mean = mean.reshape(-1, 3)
    basis = Phi.reshape(-1, 3, Phi.shape[1])
    _log(f"held-out error (mm) {json.dumps(err)}")
    # decimated mesh
    _log("decimating")
    dec_faces, dec_tri, dec_bary, proj = _decimate(mean[:P], faces, cfg["decimate_to"])
    # parts
    W = np.zeros((P, B))
    np.add.at(W, (np.repeat(np.arange(P), K), bi.ravel()), w.ravel())
    parts = _parts(np.argmax(W, 1), model.bone_labels)
    Wd = (dec_bary[:, :, None] * W[dec_tri]).sum(1)
    dec_parts = _parts(np.argmax(Wd, 1), model.bone_labels)
    counts = {n: int((parts == i).sum()) for i, n in enumerate(PART_NAMES)}
    dcounts = {n: int((dec_parts == i).sum()) for i, n in enumerate(PART_NAMES)}
    # check against anny's posed vertices
    lbs_diff, _, _ = compare_with_anny(model, ph_te, lc_te, rows, P, J.toarray(), bi, w, offset)
    _log(f"LBS vs anny: {lbs_diff:.2e} mm; regressor vs anny joints {reg_err:.1e} m")

    meta = {
        "format_version": FORMAT_VERSION,
        "what": "statistical body model M_phi = M0 + Phi phi (Helten 2013, eq. 5.1-5.4) built from anny bodies",
        "units": {"mean": "m", "basis": "m per unit phi (unit eigenvectors of the stacked 3P vector)",
                  "shape_std": "m"},
        "frame": "z up, body faces +x, left towards +y; mean body's lowest vertex at z=0, root joint at x=y=0",
        "anny_version": getattr(anny, "__version__", "?"), "torch_version": torch.__version__,
        "licences": {"anny_code": "Apache-2.0 (NAVER Corp.)", "makehuman_assets": "CC0 1.0 (MakeHuman / MPFB2)"},
        "rig": cfg["rig"], "topology": "makehuman base mesh, triangulated, nudity edits, eyes, no tongue; "
                                       f"{hidden.size} joint-cube helper vertices kept as hidden rows",
        "n_visible": int(P), "n_hidden": int(hidden.size), "n_faces": int(faces.shape[0]),
        "n_decimated": int(dec_tri.shape[0]), "n_decimated_faces": int(dec_faces.shape[0]),
        "decimation_projection_mm": {"mean": float(proj.mean() * 1000), "max": float(proj.max() * 1000)},
        "phenotypes": list(model.phenotype_labels), "local_changes": list(LOCAL_CHANGES),
        "sampling": {k: cfg[k] for k in ("n_train", "n_test", "seed", "local_sigma", "local_clip", "age_years")},
        "test_seed": cfg["seed"] + 1,
        "n_components": int(basis.shape[2]), "default_n_shape": cfg["default_n_shape"],
        "explained_variance": [float(x) for x in np.cumsum(lam) / total],
        "heldout_vertex_error_mm": err,
        "heldout_vertex_error_mm_phenotypes_only": err_pheno,
        "train_height_m": {"min": float(heights.min()), "mean": float(heights.mean()), "max": float(heights.max())},
        "regressor_vs_anny_joints_m": reg_err, "lbs_vs_anny_max_mm": lbs_diff,
        "max_skin_weights_per_vertex": int(K), "part_vertex_counts": counts, "part_vertex_counts_decimated": dcounts,
        "anny_to_body": {"rotation": Q_ANNY.tolist(), "offset_m": offset.tolist()},
        "build_command": "ANNY_CACHE_DIR=/tmp/anny_cache python -m motionfusion.body.build --force "
                         "(later: motionfusion body build)",
    }
    arrays = dict(
        format_version=np.array(FORMAT_VERSION), mean=mean.astype(np.float32), basis=basis.astype(np.float32),
        shape_std=np.sqrt(lam), n_visible=np.array(P), faces=faces.astype(np.int32),
        skin_index=bi.astype(np.int16), skin_weight=w.astype(np.float32),
        joint_ptr=J.indptr.astype(np.int32), joint_idx=J.indices.astype(np.int32), joint_w=J.data,
        bone_names=np.array([RIG_TO_ASF[b] for b in model.bone_labels]),
        rig_bone_names=np.array(model.bone_labels), bone_parents=np.asarray(model.bone_parents, dtype=np.int16),
        parts=parts, dec_faces=dec_faces.astype(np.int32), dec_tri=dec_tri.astype(np.int32),
        dec_bary=dec_bary.astype(np.float32), dec_parts=dec_parts,
        heldout_phenotypes=ph_te.astype(np.float32), heldout_local_changes=lc_te.astype(np.float32),
    )
    # round-trip through the loader before writing (no timestamps in the file: rebuilds are byte-identical)
    arrays["meta_json"] = np.array(json.dumps(meta))
    bm = BodyModel(arrays, n_shape=cfg["default_n_shape"])
    assert np.allclose(bm.shape(None, mesh="full"), mean[:P], atol=1e-5)
    with atomic_path(out, force=force) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.chmod(tmp, 0o644)
    _log(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) in {time.time() - t0:.0f} s")
    return meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="motionfusion body build", description=__doc__.split("\n\n")[0],
                                 epilog="example: ANNY_CACHE_DIR=/tmp/anny_cache python -m motionfusion.body.build "
                                        "--force")
    ap.add_argument("--out", default=None, help="output .npz (default: the bundled data/body/body_model.npz)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing output")
    for k in ("n_train", "n_test", "seed", "n_components", "decimate_to"):
        ap.add_argument("--" + k.replace("_", "-"), type=int, default=DEFAULTS[k])
    a = ap.parse_args(argv)
    meta = build(a.out, force=a.force, n_train=a.n_train, n_test=a.n_test, seed=a.seed,
                 n_components=a.n_components, decimate_to=a.decimate_to)
    print(json.dumps({k: meta[k] for k in ("heldout_vertex_error_mm", "lbs_vs_anny_max_mm", "n_decimated")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
