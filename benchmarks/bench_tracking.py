"""Benchmark: the personalized depth tracker (thesis §5.3, Tables 5.2/5.3) on synthetic D1–D4.

Material (nothing here is the tracker's own model):

* **Bodies**: sampled anny bodies (``benchmarks/data/anny_bodies.npz``, seeds ``BODIES``) — their own
  full rest meshes, not model shapes. Each is **scanned** (two calibration views, front/back, Kinect
  v1 640×480 with structured-light noise, :func:`motionfusion.shape.scan.scan_body`) and its φ
  **fitted from that scan** (:func:`motionfusion.shape.fit.fit_shape`); the tracker uses the fitted φ,
  never the truth.
* **Motions**: HDM05 takes of actor ``tr``, who is **left out of the pose database** (built from the
  other four actors' takes of all 11 classes plus the CMU subject-13 exercise takes, at 120 Hz:
  ≈34 000 poses — all the mocap here; the thesis used 50 000 — retargeted onto each body): D1 slow arm rotations
  (rotateArmsBothBackward), D2 simple arm motion and grabbing (grabHighR), D3 kicks (kickLFront),
  D4 walking in a circle (jogLeftCircle) — the thesis's D4 also turns on the spot; both takes of
  each (21–63 frames at 30 Hz: the cut clips are short; ``FRAMES`` caps longer ones).
* **Rendering**: the body's own FULL mesh at 320×240, 30 Hz, structured-light noise, floor in view,
  camera 3.2 m in front at 1.1 m (``motionfusion.body.recording.render_recording``); the tracker fits
  the decimated mesh.

Variants in the same run, same frames: personalized late fusion (the tracker), generic body
(φ = 0, database and model of the mean body, as Baak et al. 2011 without their point-cloud
scaling), database only (the looked-up pose, no optimization), optimization only (from the
previous frame; the database only to start). Errors: 20 semantic joints
(:mod:`motionfusion.evaluation.tracking`), raw (same skeleton topology; the truth skeleton is
the body's own) and with the thesis's local offset normalization; surface error = 97 % quantile of
the distance map, mean over frames.

Speed: pinned to one core (``os.sched_setaffinity``), CPU time of the whole per-frame pipeline
(depth frame → pose) and wall time; other engineers' jobs share the machine, so wall fps is a lower
bound. Peers measured in the same run: scipy ``cKDTree`` vs ``pykdtree`` (pose database queries),
our numba iterated Dijkstra vs ``scipy.sparse.csgraph.dijkstra`` (same grids).

Tuning: every tracker option was chosen on HDM05 actor ``tr`` takes rendered on the MEAN body
(rotateArms 014, kick 025, throwBasketball 012, jogLeftCircle 014 — so the first takes of D1, D3
and D4 here are the same motions on other bodies; D2 and all second takes were never looked at;
``per_sequence`` lists them apart), before the sampled bodies were used:
Gauss–Newton iterations / samples (speed vs error), the constant-velocity start, the hard-frame
refinement (0.065 m, 4 iterations), and starting the limbs at the previous pose while the trunk keeps
the constant velocity (``extrapolate_limbs=0``: 68.1 → 62.4 mm on those four takes rendered with 9
noise seeds — chosen there; the sampled bodies were run only before and after). Options measured there and left off: trying the torso heading
turned by ±90°/180° in the lookup, a margin for the database hypothesis, a rendered-depth term in
the late fusion, head-relative lookup features, a gate on the database feature distance, no hand
label for extrema lower than 0.4 m below the centre (knees), restarting from the database after a
lost frame. No option was tuned on the sampled bodies.

Diagnostics per sequence: ``extrema_label_correct`` (labelled extrema within 15 cm of their own true
end effector) and ``extrema_not_effector`` (within 15 cm of none: knees and elbows labelled hands).

``python benchmarks/bench_tracking.py`` (env: BODIES="4,2,6", FRAMES=120, DB_RATE=120); the last
line is one JSON object.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
HDM = SHARED / "mocap_hdm05_cut"

#: both takes of actor tr per difficulty (the thesis recorded 2 takes per difficulty and actor)
DIFFICULTIES = {
    "D1": ["rotateArmsBothBackward1Reps/HDM_tr_rotateArmsBothBackward1Reps_014_120.amc",
           "rotateArmsBothBackward1Reps/HDM_tr_rotateArmsBothBackward1Reps_015_120.amc"],
    "D2": ["grabHighR/HDM_tr_grabHighR_023_120.amc", "grabHighR/HDM_tr_grabHighR_024_120.amc"],
    "D3": ["kickLFront1Reps/HDM_tr_kickLFront1Reps_025_120.amc", "kickLFront1Reps/HDM_tr_kickLFront1Reps_026_120.amc"],
    "D4": ["jogLeftCircle4StepsRstart/HDM_tr_jogLeftCircle4StepsRstart_014_120.amc",
           "jogLeftCircle4StepsRstart/HDM_tr_jogLeftCircle4StepsRstart_015_120.amc"],
}


#: takes whose motion (on the mean body) the options were chosen on
TUNED = {"HDM_tr_rotateArmsBothBackward1Reps_014_120.amc", "HDM_tr_kickLFront1Reps_025_120.amc",
         "HDM_tr_jogLeftCircle4StepsRstart_014_120.amc", "HDM_tr_throwBasketball_012_120.amc"}


def pin_one_core():
    try:
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        return cpus[-1]
    except (AttributeError, OSError):
        return None


def db_motions(exclude="tr"):
    import csv

    from motionfusion.io.formats import load_motion

    out = []
    with open(HDM / "labels.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            if r["actor"] == exclude:
                continue
            m = load_motion(HDM / r["file"], asf=HDM / r["asf"])
            m.meta["source"] = r["file"]
            out.append(m)
    cmu = SHARED / "mocap_cmu_exercises"
    for t in ("13_29", "13_30", "13_31", "13_39"):  # CMU subject 13: another actor, exercises
        if (cmu / f"{t}.amc").is_file():
            m = load_motion(cmu / f"{t}.amc", asf=cmu / "13.asf")
            m.meta["source"] = f"cmu/{t}.amc"
            out.append(m)
    return out


def fitted_shape(body, rest_vertices, seed):
    from motionfusion.shape.clouds import views_from_depth
    from motionfusion.shape.fit import fit_shape
    from motionfusion.shape.scan import scan_body

    sc = scan_body(body, rest_vertices=rest_vertices, views=2, camera="kinect1", seed=seed)
    views = views_from_depth(sc.depth, sc.intrinsics, sc.pose, sc.facing, background=sc.background, seed=seed)
    return fit_shape(body, views).phi


def evaluate(res, rec, body, surface=False):
    from motionfusion.evaluation.tracking import evaluate_tracking

    q, _ = rec.motion.forward_kinematics()
    names = list(rec.motion.skeleton.names)
    raw = evaluate_tracking(res, rec.joints, q, names, body=body if surface else None,
                            depth=rec.sequence if surface else None, normalize=False)
    nrm = evaluate_tracking(res, rec.joints, q, names, normalize=True)
    return raw, nrm


def label_check(res, rec, effector_ids, radius=0.15):
    """Labelled extrema: (fraction at their own end effector, fraction at no end effector).

    An extremum is "at" an end effector (true head/hand/foot vertex of the rendered pose) within
    ``radius``; the rest are at another one (left/right or hand/foot swapped).
    """
    from motionfusion.tracking.extrema import LABELS

    n = own = none = 0
    for i in range(res.n_frames):
        E = rec.vertices[i][effector_ids]  # (5, 3) the true end effectors
        for k, lb in enumerate(res.extrema_labels[i]):
            if lb < 0:
                continue
            d = np.linalg.norm(E - res.extrema_xyz[i, k], axis=1)
            n += 1
            own += bool(d[lb] <= radius and np.argmin(d) == lb)
            none += bool(d.min() > radius)
    return (own / n, none / n) if n else (float("nan"), float("nan"))


def peers(db, grids):
    """cKDTree vs pykdtree on the database; numba vs scipy Dijkstra on the frames' grids."""
    from scipy.spatial import cKDTree

    from motionfusion.tracking import _tracking_kernels as K
    from motionfusion.tracking.posedb import pose_features

    full, _ = pose_features(db.effectors)
    rng = np.random.default_rng(0)
    q = full[rng.integers(0, len(full), 500)] + rng.normal(size=(500, 15)) * 0.02
    out = {}
    t = time.process_time()
    tree = cKDTree(full)
    out["ckdtree_build_ms"] = (time.process_time() - t) * 1e3
    t = time.process_time()
    for x in q:
        tree.query(x[None], k=1)
    out["ckdtree_query_us"] = (time.process_time() - t) / len(q) * 1e6
    try:
        from pykdtree.kdtree import KDTree

        t = time.process_time()
        pk = KDTree(np.ascontiguousarray(full))
        out["pykdtree_build_ms"] = (time.process_time() - t) * 1e3
        t = time.process_time()
        for x in q:
            pk.query(np.ascontiguousarray(x[None]), k=1)
        out["pykdtree_query_us"] = (time.process_time() - t) / len(q) * 1e6
        d1, i1 = tree.query(q)
        d2, i2 = pk.query(np.ascontiguousarray(q))
        out["kdtree_same_answers"] = bool(np.allclose(d1, d2, atol=1e-5))
    except ImportError:
        out["pykdtree_query_us"] = None
    # Dijkstra: numba incremental grid search vs scipy csgraph on an explicit sparse graph
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    tn = ts = 0.0
    for g in grids:
        P = np.ascontiguousarray(np.nan_to_num(g.points))
        t = time.process_time()
        d = np.full(len(g.valid), np.inf)
        K.grid_dijkstra(P, g.valid, d, g.width, np.array([g.source], np.int64), np.zeros(1), 0.08)
        tn += time.process_time() - t
        t = time.process_time()
        h, w = g.height, g.width
        idx = np.arange(h * w).reshape(h, w)
        rows, cols = [], []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            j0, j1 = max(0, -dj), w - max(0, dj)
            rows.append(idx[0:h - di, j0:j1].ravel())
            cols.append(idx[di:h, j0 + dj:j1 + dj].ravel())
        r, c = np.concatenate(rows), np.concatenate(cols)
        ok = g.valid[r] & g.valid[c]
        r, c = r[ok], c[ok]
        wgt = np.linalg.norm(P[r] - P[c], axis=1)
        keep = wgt <= 0.08
        G = sp.csr_matrix((np.maximum(wgt[keep], 1e-12), (r[keep], c[keep])), shape=(h * w, h * w))
        ds = dijkstra(G, directed=False, indices=g.source)
        ts += time.process_time() - t
        fin = np.isfinite(d)
        out.setdefault("dijkstra_max_diff_m", 0.0)
        out["dijkstra_max_diff_m"] = max(out["dijkstra_max_diff_m"], float(np.max(np.abs(ds[fin] - d[fin]))))
    out["dijkstra_numba_ms"] = tn / len(grids) * 1e3
    out["dijkstra_scipy_ms"] = ts / len(grids) * 1e3
    return out


def main():
    core = pin_one_core()
    if not HDM.is_dir():
        print(json.dumps({"error": f"{HDM} not found"}))
        return 1
    from motionfusion.body import load
    from motionfusion.body.recording import fit_shape_to_mesh, render_recording
    from motionfusion.io.formats import load_motion
    from motionfusion.shape.scan import read_body_set
    from motionfusion.tracking.extrema import frame_grid
    from motionfusion.tracking.posedb import build_posedb
    from motionfusion.tracking.tracker import TrackerOptions, track

    seeds = [int(s) for s in os.environ.get("BODIES", "4,2,6").split(",")]
    n_frames = int(os.environ.get("FRAMES", "120"))
    db_rate = float(os.environ.get("DB_RATE", "120"))
    body = load()
    t0 = time.time()
    motions = db_motions("tr")
    sources = [(k, v, load_motion(HDM / "amc" / v)) for k, vs in DIFFICULTIES.items() for v in vs]
    bodies = read_body_set(ROOT / "benchmarks" / "data" / "anny_bodies.npz", body)
    print(f"# {len(motions)} database clips (HDM05 actor tr left out; CMU 13), bodies {seeds}, {n_frames} frames per sequence, "
          f"pinned to CPU {core}", file=sys.stderr)
    db_generic = build_posedb(motions, body, None, rate=db_rate)
    rows = []
    cpu = {"fusion": [0.0, 0], "wall": [0.0, 0]}
    opt_time = [0.0, 0]
    grids = []
    for seed in seeds:
        rv = bodies[seed]
        phi = fitted_shape(body, rv, seed)
        phi_mesh = fit_shape_to_mesh(body, rv)
        db = build_posedb(motions, body, phi, rate=db_rate)
        for dname, clip, src in sources:
            m = src.resample(30.0)[:n_frames]
            # the body's own mesh is rendered; its skeleton is that of the φ nearest to the mesh (as `render --body`)
            rec = render_recording(m, body, phi_mesh, camera="kinect1-320", noise="structured-light", seed=seed,
                                   body_vertices=rv, body_source=f"anny seed {seed}")
            seq = rec.sequence
            if len(grids) < 40:
                for i in range(0, len(seq), 30):
                    g = frame_grid(seq.frame(i), seq.intrinsics, seq.pose, seq.frame(i) < 4.0)
                    if g is not None:
                        grids.append(g)
            res = {}
            tc, tw = time.process_time(), time.time()
            res["fusion"] = track(seq, body, phi, db)
            cpu["fusion"][0] += time.process_time() - tc
            cpu["fusion"][1] += len(seq)
            cpu["wall"][0] += time.time() - tw
            cpu["wall"][1] += len(seq)
            res["generic"] = track(seq, body, None, db_generic)
            res["db_only"] = track(seq, body, phi, db, options=TrackerOptions(mode="db"))
            res["opt_only"] = track(seq, body, phi, db, options=TrackerOptions(mode="opt"))
            ev = {k: evaluate(r, rec, body, surface=(k in ("fusion", "generic"))) for k, r in res.items()}
            row = {"body": seed, "difficulty": dname, "clip": Path(clip).name, "frames": len(seq)}
            for k, (raw, nrm) in ev.items():
                row[f"joint_error_mm_{k}"] = raw["joint_error_mm"]
                row[f"joint_error_norm_mm_{k}"] = nrm["joint_error_mm"]
                row[f"failed_{k}"] = raw["failed_frames"]
            row["surface_error_q97_mm"] = ev["fusion"][0]["surface_error_q97_mm"]
            row["surface_error_q97_mm_generic"] = ev["generic"][0]["surface_error_q97_mm"]
            row["won_database"] = ev["fusion"][0]["winner_counts"]["database"]
            row["extrema_label_correct"], row["extrema_not_effector"] = label_check(res["fusion"], rec, db.effector_ids)
            rows.append(row)
            print(f"body {seed} {dname}: fusion {row['joint_error_mm_fusion']:.1f} mm, generic "
                  f"{row['joint_error_mm_generic']:.1f}, db {row['joint_error_mm_db_only']:.1f}, opt "
                  f"{row['joint_error_mm_opt_only']:.1f}, surface q97 {row['surface_error_q97_mm']:.1f} mm",
                  file=sys.stderr, flush=True)
    # speed of the parts, on the last sequence: lookup and optimization per frame
    from motionfusion.tracking.extrema import geodesic_extrema
    from motionfusion.tracking.optimize import FrameData, optimize_pose, visible_samples
    from motionfusion.tracking.tracker import Tracker

    trk = Tracker(body, phi, db, seq.intrinsics, seq.pose)
    t_lookup = t_opt = 0.0
    n = 0
    for i in range(len(seq)):
        z = seq.frame(i)
        mask = trk.foreground(z)
        g = frame_grid(z, seq.intrinsics, seq.pose, mask)
        if g is None:
            continue
        ex = geodesic_extrema(z, seq.intrinsics, seq.pose, grid=g)
        from motionfusion.tracking.extrema import estimate_heading

        front = estimate_heading(g, seq.pose.t)
        t = time.process_time()
        lk = trk.lookup(ex, g, front)
        t_lookup += time.process_time() - t
        if lk is None:
            continue
        cloud = g.points[g.valid]
        data = cloud[np.random.default_rng(i).choice(len(cloud), min(250, len(cloud)), replace=False)]
        fd = FrameData.make(g, data, np.ones(len(data)), seq.intrinsics, seq.pose)
        t = time.process_time()
        for ch0 in (lk[0], res["fusion"].channels[max(i - 1, 0)]):
            if np.all(np.isfinite(ch0)):
                vis, _ = visible_samples(trk.rig, ch0, seq.intrinsics, seq.pose, scale=0.25)
                optimize_pose(trk.rig, ch0, fd, vis=vis, active=trk.active, lo=trk.lo, hi=trk.hi)
        t_opt += time.process_time() - t
        n += 1
    pe = peers(db, grids)

    def mean(k, rs=rows):
        v = [r[k] for r in rs if r[k] == r[k]]
        return round(float(np.mean(v)), 2) if v else float("nan")

    per_diff = {d: {k: mean(k, [r for r in rows if r["difficulty"] == d])
                    for k in ("joint_error_mm_fusion", "joint_error_mm_generic", "joint_error_mm_db_only",
                              "joint_error_mm_opt_only", "surface_error_q97_mm", "surface_error_q97_mm_generic",
                              "extrema_label_correct", "extrema_not_effector")}
                for d in DIFFICULTIES}
    out = {
        "joint_error_mm": mean("joint_error_mm_fusion"),
        "joint_error_mm_generic": mean("joint_error_mm_generic"),
        "joint_error_mm_db_only": mean("joint_error_mm_db_only"),
        "joint_error_mm_opt_only": mean("joint_error_mm_opt_only"),
        "joint_error_norm_mm": mean("joint_error_norm_mm_fusion"),
        "joint_error_norm_mm_generic": mean("joint_error_norm_mm_generic"),
        "joint_error_mm_untuned_takes": mean("joint_error_mm_fusion", [r for r in rows if r["clip"] not in TUNED]),
        "joint_error_mm_generic_untuned_takes": mean("joint_error_mm_generic",
                                                     [r for r in rows if r["clip"] not in TUNED]),
        "surface_error_q97_mm": mean("surface_error_q97_mm"),
        "surface_error_q97_mm_generic": mean("surface_error_q97_mm_generic"),
        "personalized_better_every_difficulty": all(
            per_diff[d]["joint_error_mm_fusion"] < per_diff[d]["joint_error_mm_generic"] for d in DIFFICULTIES),
        "per_difficulty": per_diff,
        "per_sequence": rows,
        "fps": round(cpu["fusion"][1] / cpu["fusion"][0], 1),
        "fps_wall": round(cpu["wall"][1] / cpu["wall"][0], 1),
        "fps_lookup": round(n / t_lookup, 1) if t_lookup else None,
        "fps_optimization": round(n / t_opt, 1) if t_opt else None,
        "resolution": "320x240",
        "cpu": core,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "peers": {k: (round(v, 3) if isinstance(v, float) else v) for k, v in pe.items()},
        "bodies": seeds,
        "shape_source": "fit_shape on a 2-view Kinect scan of each body's own mesh",
        "db_poses": int(db.n_poses),
        "db_rate_hz": db_rate,
        "frames_per_sequence": n_frames,
        "seconds": round(time.time() - t0, 1),
    }
    print(f"\n{'body':>5} {'D':>3} {'fusion':>8} {'generic':>8} {'db':>8} {'opt':>8} {'surf97':>8}")
    for r in rows:
        print(f"{r['body']:>5} {r['difficulty']:>3} {r['joint_error_mm_fusion']:8.1f} {r['joint_error_mm_generic']:8.1f} "
              f"{r['joint_error_mm_db_only']:8.1f} {r['joint_error_mm_opt_only']:8.1f} {r['surface_error_q97_mm']:8.1f}")
    print(f"mean joint error {out['joint_error_mm']} mm (generic {out['joint_error_mm_generic']}, db only "
          f"{out['joint_error_mm_db_only']}, opt only {out['joint_error_mm_opt_only']}); surface q97 "
          f"{out['surface_error_q97_mm']} mm; {out['fps']} fps CPU one core ({out['fps_wall']} wall), lookup "
          f"{out['fps_lookup']} /s, optimization {out['fps_optimization']} /s; cKDTree "
          f"{pe['ckdtree_query_us']:.1f} µs vs pykdtree {pe.get('pykdtree_query_us') or float('nan'):.1f} µs per query; "
          f"Dijkstra numba {pe['dijkstra_numba_ms']:.2f} ms vs scipy {pe['dijkstra_scipy_ms']:.2f} ms")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
