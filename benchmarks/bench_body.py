"""Body model: skinning speed (us vs anny in the same process), PCA held-out error.

* ``skinning_ms``: our numba LBS of one pose (bone transforms given) for the decimated and the
  full mesh, best of many runs, one thread. ``pose_ms`` adds forward kinematics and the
  transforms (``BodyModel.pose``, shape cached); ``pose_normals_ms`` also skins normals.
* ``anny_forward_ms`` (only where ``anny`` and ``torch`` import, e.g. the build venv): anny's
  own forward pass — blendshapes + kinematics + skinning — for the same body and the same pose
  (pose parameterization "world", torch on one thread), on anny's mesh of our build config
  (which also carries the MakeHuman helper vertices anny keeps unattached). ``anny_lbs_ms`` is
  anny's dense LBS function alone on our full mesh's 13,492 rest vertices and the same bone
  transforms: the like-for-like skinning figure. ``anny_max_diff_mm`` compares the vertices.
  Without anny these fields are null and ``anny_note`` says why.
* ``pca_heldout_vertex_error_mm`` for R = 5, 13, 30: mean / max / p99 per-vertex error of the
  projection onto the shipped (float32) basis of bodies *not* used to build the PCA — with
  anny, the 200 held-out bodies are regenerated from the parameters stored in the npz; without
  it, the figures the build stored in the npz metadata are reported (``pca_source`` says which).

Run: ``python benchmarks/bench_body.py``; the last line is one JSON object.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from motionfusion.body import BodyModel, skin_vertices  # noqa: E402
from motionfusion.body.model import DEFAULT_PATH  # noqa: E402


def best_of(fn, repeat=50):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best * 1000.0


def main():
    body = BodyModel.load()
    rng = np.random.default_rng(0)
    phi = rng.normal(size=body.n_shape) * body.shape_std * 0.5
    ch = rng.normal(scale=0.3, size=body.n_channels)
    R, t, _, _ = body.bone_transforms(phi, ch)
    out = {"n_vertices": {}, "skinning_ms": {}, "pose_ms": {}, "pose_normals_ms": {}}
    for mesh in ("decimated", "full"):
        m = body.mesh(mesh)
        V = body.shape(phi, mesh=mesh)
        skin_vertices(V, m.skin_index, m.skin_weight, R, t)  # compile
        body.pose(phi, ch, mesh=mesh, normals=True)
        out["n_vertices"][mesh] = m.n_vertices
        out["skinning_ms"][mesh] = best_of(lambda: skin_vertices(V, m.skin_index, m.skin_weight, R, t), 200)
        out["pose_ms"][mesh] = best_of(lambda: body.pose(phi, ch, mesh=mesh), 100)
        out["pose_normals_ms"][mesh] = best_of(lambda: body.pose(phi, ch, mesh=mesh, normals=True), 100)
    out.update(anny_forward_ms=None, anny_lbs_ms=None, anny_max_diff_mm=None, anny_note="")
    errs, source = None, ""
    try:
        import torch  # noqa: F401

        import anny  # noqa: F401
        have_anny = True
    except ImportError as e:
        have_anny = False
        out["anny_note"] = f"anny/torch not importable here ({e.name}); run in the build venv for the peer figures"
    with np.load(DEFAULT_PATH) as z:
        ph_te, lc_te = z["heldout_phenotypes"].astype(float), z["heldout_local_changes"].astype(float)
        mean_all, basis_all = z["mean"].astype(float), z["basis"].astype(float)
    if have_anny:
        import torch

        from motionfusion.body import build as bb

        torch.set_num_threads(1)
        model = bb.make_anny_model()
        F = model.faces.numpy()
        visible = np.unique(F)
        heads, tails = bb._regressor(model)
        hidden = np.setdiff1d(np.unique(np.concatenate(heads + tails)), visible)
        rows = np.concatenate([visible, hidden])
        offset = np.asarray(body.meta["anny_to_body"]["offset_m"])
        Jd = body.joint_regressor.toarray()
        m = body.full
        diff, ta, to = bb.compare_with_anny(model, ph_te, lc_te, rows, m.n_vertices, Jd, m.skin_index,
                                            m.skin_weight, offset, repeat=10)
        out.update(anny_forward_ms=ta, anny_max_diff_mm=diff,
                   anny_note="anny forward: blendshapes (all 1136 of our build config) + FK + dense LBS")
        # anny's dense LBS alone, same rest mesh and transforms
        from anny.skinning.skinning import dense_linear_blend_skinning

        Vr = torch.as_tensor(body.shape(phi, mesh="full")[None])
        Wd = torch.as_tensor(m.dense_weights(body.n_bones))
        T = np.tile(np.eye(4), (body.n_bones, 1, 1))
        T[:, :3, :3], T[:, :3, 3] = R[0], t[0]
        Tt = torch.as_tensor(T[None])
        with torch.no_grad():
            Va = dense_linear_blend_skinning(Vr, Wd, Tt)[0].numpy()
            ours = skin_vertices(body.shape(phi, mesh="full"), m.skin_index, m.skin_weight, R, t)[0]
            out["anny_lbs_max_diff_mm"] = float(np.abs(Va - ours).max() * 1000)
            out["anny_lbs_ms"] = best_of(lambda: dense_linear_blend_skinning(Vr, Wd, Tt), 30)
        # held-out bodies regenerated with anny
        X = bb._Bodies(model, rows)(ph_te, lc_te) @ bb.Q_ANNY.T + offset
        errs = bb.heldout_errors(mean_all.reshape(-1), basis_all.reshape(-1, basis_all.shape[2]),
                                 X.reshape(X.shape[0], -1), m.n_vertices)
        source = f"{X.shape[0]} held-out anny bodies regenerated from the npz parameters, projected on the shipped basis"
    else:
        errs = body.meta["heldout_vertex_error_mm"]
        source = "figures stored in the npz metadata by the build (anny not importable here)"
    out["pca_heldout_vertex_error_mm"] = errs
    out["pca_source"] = source
    out["pca_phenotypes_only_mm_stored"] = {k: v["mean_mm"] for k, v in
                                            body.meta["heldout_vertex_error_mm_phenotypes_only"].items()}
    if out["anny_lbs_ms"]:
        out["lbs_speedup_vs_anny_full"] = out["anny_lbs_ms"] / out["skinning_ms"]["full"]
    out["npz_mb"] = DEFAULT_PATH.stat().st_size / 1e6

    print(f"{'':28s}{'decimated':>12s}{'full':>12s}")
    for k in ("n_vertices", "skinning_ms", "pose_ms", "pose_normals_ms"):
        d = out[k]
        print(f"{k:28s}{d['decimated']:>12.4g}{d['full']:>12.4g}")
    for k in ("anny_forward_ms", "anny_lbs_ms", "anny_max_diff_mm"):
        v = out[k]
        print(f"{k:28s}{'':>12s}{(f'{v:.4g}' if v is not None else 'n/a'):>12s}")
    if out["anny_note"]:
        print("note:", out["anny_note"])
    print(f"PCA held-out error ({source}):")
    for R_, e in errs.items():
        print(f"  R={R_:>3s}: mean {e['mean_mm']:.3f} mm, p99 {e['p99_mm']:.2f} mm, max {e['max_mm']:.2f} mm")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
