"""Body shape from two depth images (thesis §5.2.3–5.2.4, Table 5.1) on held-out sampled bodies.

Bodies: anny adults sampled once by ``motionfusion body sample --seed S`` (phenotypes + local
changes, NOT on the PCA space), stored as float16 offsets in ``benchmarks/data/anny_bodies.npz``
(seeds 1–40; ``anny_bodies.json`` lists sex and height). Seeds 1–10 were used to tune the fit's
options (τ, the mesh → cloud incidence limit, the turn prior, view weighting, the full-mesh final
stage, the side-view segmentation); this benchmark reports seeds 11–30 by default
(``--seeds`` to change), none of which the options were tuned on; the PCA's own seeds
(20130/20131) are never sampled.

Each body is scanned (``motionfusion.shape.scan``: full mesh, Kinect v1 640×480 at 2.7 m,
structured-light sensor model, pose jitter 15°: arms ±15°, legs ±10°, turn ±15°, floor and a
wall in the frame), segmented, and fitted with the decimated mesh. Errors follow §5.2.4
(pose compensated with φ fixed, vertex-to-vertex on the full mesh, head removed) against

* ``mean_body``: φ = 0;
* ``pca_floor``: φ and χ fitted to the true full mesh directly (the best the PCA can do);
* ``point_only``: the same fit without the point-to-plane term;
* ``k4``: four views (every 90°) instead of two;
* ``--compare-methods``: the thesis's conditioned gradient descent vs Levenberg–Marquardt on
  the same energy (same schedule of correspondence updates).

Seconds per fit: CPU time of the fit on one core (the process is pinned to one CPU, BLAS to
one thread), segmentation excluded; wall time is also printed (the machine may be shared).

    python benchmarks/bench_shape.py [--seeds 11-30] [--compare-methods]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from motionfusion.body import load  # noqa: E402
from motionfusion.evaluation.shape import evaluate_shape, pca_floor  # noqa: E402
from motionfusion.shape.clouds import views_from_depth  # noqa: E402
from motionfusion.shape.fit import FitOptions, fit_shape  # noqa: E402
from motionfusion.shape.scan import read_body_set, scan_body  # noqa: E402

DATA = HERE / "data" / "anny_bodies.npz"


def _seeds(text):
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def _fit(body, views, opt):
    c0, w0 = time.process_time(), time.perf_counter()
    r = fit_shape(body, views, options=opt)
    return r, time.process_time() - c0, time.perf_counter() - w0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="11-30", help="body seeds of anny_bodies.npz (default 11-30, held out)")
    ap.add_argument("--compare-methods", action="store_true", help="also run gradient descent (slow)")
    ap.add_argument("--no-k4", action="store_true", help="skip the four-view variant")
    a = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    body = load()
    bodies = read_body_set(DATA, body)
    info = {d["seed"]: d for d in json.loads((HERE / "data" / "anny_bodies.json").read_text())}
    seeds = _seeds(a.seeds)
    rows = []
    default = FitOptions()
    for s in seeds:
        Vt = bodies[s]
        row = {"seed": s, "sex": info[s]["sex"], "height_m": info[s]["height_m"]}
        sc = scan_body(body, rest_vertices=Vt, views=2, noise="structured-light", jitter_deg=15.0, seed=s)
        views = views_from_depth(sc.depth, sc.intrinsics, sc.pose, sc.facing)
        r, cpu, wall = _fit(body, views, default)
        row["fit_mm"] = evaluate_shape(body, r.phi, Vt)
        row["seconds_cpu"], row["seconds_wall"], row["iterations"] = cpu, wall, r.iterations
        row["floor_mm"] = evaluate_shape(body, pca_floor(body, Vt), Vt)
        row["mean_body_mm"] = evaluate_shape(body, None, Vt)
        rp, _, _ = _fit(body, views, FitOptions(point_only=True))
        row["point_only_mm"] = evaluate_shape(body, rp.phi, Vt)
        if a.compare_methods:
            rg, cpu_g, _ = _fit(body, views, FitOptions(method="gd"))
            row["gd_mm"] = evaluate_shape(body, rg.phi, Vt)
            row["gd_seconds_cpu"] = cpu_g
        if not a.no_k4:
            sc4 = scan_body(body, rest_vertices=Vt, views=4, noise="structured-light", jitter_deg=15.0, seed=s)
            v4 = views_from_depth(sc4.depth, sc4.intrinsics, sc4.pose, sc4.facing)
            r4, cpu4, _ = _fit(body, v4, default)
            row["k4_mm"] = evaluate_shape(body, r4.phi, Vt)
            row["k4_seconds_cpu"] = cpu4
        rows.append(row)
        msg = (f"seed {s:3d} {row['sex']:6s} {row['height_m']:.2f} m  fit {row['fit_mm']['mean_mm_no_head']:5.2f}  "
               f"floor {row['floor_mm']['mean_mm_no_head']:5.2f}  mean body {row['mean_body_mm']['mean_mm_no_head']:5.2f}"
               f"  point-only {row['point_only_mm']['mean_mm_no_head']:5.2f}")
        if "k4_mm" in row:
            msg += f"  K=4 {row['k4_mm']['mean_mm_no_head']:5.2f}"
        if "gd_mm" in row:
            msg += f"  GD {row['gd_mm']['mean_mm_no_head']:5.2f} ({row['gd_seconds_cpu']:.1f} s)"
        print(msg + f"  [{cpu:.1f} s cpu, {wall:.1f} s wall, {r.iterations} it]", file=sys.stderr, flush=True)

    def m(key, stat="mean_mm_no_head"):
        return float(np.mean([r[key][stat] for r in rows])) if rows and key in rows[0] else None

    print()
    print(f"{'variant':28s} {'mean':>7s} {'std':>7s} {'max':>7s}   (mm, head removed, mean over {len(rows)} bodies)")
    names = [("fit_mm", "fit, K=2 (LM, point/plane)"), ("floor_mm", "PCA floor (fit to true mesh)"),
             ("mean_body_mm", "mean body (phi = 0)"), ("point_only_mm", "point-to-point only"),
             ("k4_mm", "fit, K=4"), ("gd_mm", "gradient descent (thesis)")]
    for key, label in names:
        if rows and key in rows[0]:
            print(f"{label:28s} {m(key):7.2f} {m(key, 'std_mm_no_head'):7.2f} {m(key, 'max_mm_no_head'):7.2f}")
    def parts(key):
        return {p: float(np.mean([r[key]["per_part"][p]["mean_mm"] for r in rows]))
                for p in rows[0][key]["per_part"]} if rows and key in rows[0] else {}

    per_part = parts("fit_mm")
    print("per part (fit, mean mm):", {k: round(v, 2) for k, v in per_part.items()})
    print("per part (PCA floor, mean mm):", {k: round(v, 2) for k, v in parts("floor_mm").items()})
    if rows and "k4_mm" in rows[0]:
        print("per part (K=4, mean mm):", {k: round(v, 2) for k, v in parts("k4_mm").items()})
        d = np.array([r["k4_mm"]["mean_mm_no_head"] - r["fit_mm"]["mean_mm_no_head"] for r in rows])
        print(f"K=4 - K=2 per body: mean {d.mean():+.2f} mm, sigma {d.std():.2f}, K=4 better on {(d < 0).sum()} of "
              f"{d.size}; K=4 seconds per fit {np.mean([r['k4_seconds_cpu'] for r in rows]):.2f}")
    sec = float(np.mean([r["seconds_cpu"] for r in rows]))
    print(f"seconds per fit (cpu, one core): mean {sec:.2f}, max {max(r['seconds_cpu'] for r in rows):.2f}; "
          f"wall mean {np.mean([r['seconds_wall'] for r in rows]):.2f}")
    out = {
        "bodies": len(rows), "seeds": seeds, "tuned_on_seeds": list(range(1, 11)),
        "males": sum(r["sex"] == "male" for r in rows),
        "height_range_m": [min(r["height_m"] for r in rows), max(r["height_m"] for r in rows)],
        "vertex_error_mm": m("fit_mm"), "vertex_error_std_mm": m("fit_mm", "std_mm_no_head"),
        "vertex_error_max_mm": m("fit_mm", "max_mm_no_head"),
        "vertex_error_mm_with_head": m("fit_mm", "mean_mm"),
        "pca_floor_mm": m("floor_mm"), "mean_body_mm": m("mean_body_mm"), "point_only_mm": m("point_only_mm"),
        "k4_mm": m("k4_mm"), "k4_std_mm": m("k4_mm", "std_mm_no_head"), "k4_max_mm": m("k4_mm", "max_mm_no_head"),
        "per_part_floor_mm": parts("floor_mm"), "per_part_k4_mm": parts("k4_mm"),
        "distance_to_floor_mm": m("fit_mm") - m("floor_mm"),
        "seconds_per_fit": sec, "seconds_per_fit_wall": float(np.mean([r["seconds_wall"] for r in rows])),
        "iterations": float(np.mean([r["iterations"] for r in rows])), "per_part_mm": per_part,
        "method": "levenberg-marquardt ICP", "noise": "structured-light", "pose_jitter_deg": 15.0,
    }
    if rows and "gd_mm" in rows[0]:
        out["gd_mm"] = m("gd_mm")
        out["gd_seconds_per_fit"] = float(np.mean([r["gd_seconds_cpu"] for r in rows]))
    if rows and "k4_seconds_cpu" in rows[0]:
        out["k4_seconds_per_fit"] = float(np.mean([r["k4_seconds_cpu"] for r in rows]))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
