"""``motionfusion VERB [ARGS]`` — thin: parse arguments, call the library, print.

Tables go to stdout, logs and progress to stderr. Exit codes (``CONVENTIONS.md``): 0 success,
2 user error (one message naming the file and the problem, no traceback), 1 internal failure.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

EXAMPLES = {
    "info": "motionfusion info ../shared/data/mocap_hdm05_cut/amc/squat1Reps/HDM_bd_squat1Reps_001_120.amc",
    "convert": "motionfusion convert clip.amc clip.bvh --asf HDM_bd.asf\n"
               "  motionfusion convert clip.bvh clip.amc --target-asf HDM_bd.asf",
    "simulate-imu": "motionfusion simulate-imu clip.amc --asf HDM_bd.asf --sensors thesis-ch3 -o clip_imu.h5 "
                    "--plot clip_imu.png",
    "demo": "motionfusion demo --out demo_out",
    "render": "motionfusion render clip.amc --asf HDM_bd.asf --camera kinect1 --noise structured-light --imu thesis-ch6 "
              "-o seq.h5 --preview seq.png",
    "body": "motionfusion body show --shape 2,-1 -o body.png\n  motionfusion body build --force   (needs the [body] extra)",
    "templates": "motionfusion templates learn ../shared/data/mocap_hdm05_cut/labels.csv --label-column hdm05_class "
                 "--sensors thesis-ch4 --features I5A3W -o templates.h5 --plot templates/",
    "classify": "motionfusion classify routine.h5 --templates templates.h5 --segment templates --truth truth.csv "
                "--plot timeline.png",
    "orient": "motionfusion orient ../shared/data/imu_broad/02_undisturbed_slow_rotation_B.hdf5 --method ours -o q.h5",
    "evaluate-orientation": "motionfusion evaluate-orientation ../shared/data/imu_broad/*.hdf5 --methods ours,vqf,fusion "
                            "--out orientation_eval/",
    "db": "motionfusion db build ../shared/data/mocap_hdm05_cut/labels.csv --label-column hdm05_class "
          "--sensors thesis-ch3 -o hdm05.h5",
    "retrieve": "motionfusion retrieve hdm05.h5 clip.amc --feature ghat --top 10 --plot delta.png",
    "evaluate-retrieval": "motionfusion evaluate-retrieval hdm05.h5 --queries ../shared/data/mocap_hdm05_cut/labels.csv "
                          "--label-column hdm05_class --out eval/",
}


class UserError(Exception):
    """A problem with the user's arguments or files (exit status 2)."""


# ---------------------------------------------------------------------- output helpers
def print_table(rows: list[dict], fmt: str = "table", file=None) -> None:
    """Print rows as an aligned table, CSV or JSON."""
    file = file or sys.stdout
    if fmt == "json":
        print(json.dumps(rows, indent=2, default=str), file=file)
        return
    if not rows:
        return
    cols = list(dict.fromkeys(k for r in rows for k in r))
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        file.write(buf.getvalue())
        return

    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    widths = {c: max(len(c), *(len(cell(r.get(c, ""))) for r in rows)) for c in cols}
    print("  ".join(c.ljust(widths[c]) for c in cols), file=file)
    print("  ".join("-" * widths[c] for c in cols), file=file)
    for r in rows:
        print("  ".join(cell(r.get(c, "")).ljust(widths[c]) for c in cols), file=file)


def _kv_rows(d: dict) -> list[dict]:
    return [{"field": k, "value": v} for k, v in d.items()]


def log(msg: str) -> None:
    print(msg, file=sys.stderr)


# ---------------------------------------------------------------------- verbs
def cmd_info(a) -> int:
    from .io.formats import describe

    d = describe(a.file, asf=a.asf)
    if a.format == "table":
        print_table(_kv_rows(d))
    else:
        print_table([d], a.format)
    return 0


def cmd_convert(a) -> int:
    from .io.formats import load_motion, save_motion

    m = load_motion(a.input, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
    written = save_motion(a.output, m, force=a.force, target_asf=a.target_asf, bvh_unit=a.bvh_unit,
                          bvh_up=a.bvh_up)
    for w in written:
        log(f"wrote {w}")
    print_table([{"input": a.input, "output": str(written[-1]), "frames": m.n_frames, "rate_hz": m.rate}], a.format)
    return 0


def cmd_simulate_imu(a) -> int:
    import numpy as np

    from .io import hdf5
    from .io.formats import load_motion
    from .sensors.noise import NoiseModel
    from .sensors.virtual import simulate_imu

    out = Path(a.output)
    if out.exists() and not a.force:
        raise UserError(f"{out}: output exists; pass --force to overwrite it")
    if a.plot and Path(a.plot).exists() and not a.force:
        raise UserError(f"{a.plot}: output exists; pass --force to overwrite it")
    noise = NoiseModel().scaled(a.noise) if a.noise else None
    from .io._text import fmt_suffix

    if fmt_suffix(a.motion) == ".c3d":
        from .io.c3d import read_c3d
        from .sensors.layouts import marker_groups
        from .sensors.virtual import simulate_imu_from_markers

        if not a.markers:
            raise UserError(f"{a.motion}: a C3D file holds markers; name the marker groups of the sensors with "
                            "--markers hdm05-ch3 (or a JSON file {sensor: [markers…]})")
        mk = read_c3d(a.motion)
        groups = marker_groups(a.markers)
        for sensor, labels in groups.items():
            for lab in labels:
                mk.index(lab)  # KeyError names the missing marker and the file
        m = None
        s = simulate_imu_from_markers(mk, mk.rate, groups, smooth_hz=a.smooth_hz, noise=noise,
                                      rng=np.random.default_rng(a.seed))
        s.bones = [f"markers:{'+'.join(v)}" for v in groups.values()]
        a.sensors = a.markers
    else:
        m = load_motion(a.motion, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
        s = simulate_imu(m, a.sensors, smooth_hz=a.smooth_hz, noise=noise, rng=np.random.default_rng(a.seed))
    hdf5.write_h5(out, motion=m, imu=s, force=a.force, sources=[a.motion])
    log(f"wrote {out}")
    if a.plot:
        from .viz.imu import plot_imu

        plot_imu(s, a.plot, title=f"{Path(a.motion).name}: virtual IMUs ({a.sensors})", force=a.force)
        log(f"wrote {a.plot}")
    rows = []
    for i, n in enumerate(s.names):
        rows.append({"sensor": n, "bone": s.bones[i], "samples": s.n_samples, "rate_hz": s.rate,
                     "mean_|acc|_m/s2": float(np.nanmean(np.linalg.norm(s.acc[:, i], axis=-1))),
                     "max_|gyr|_rad/s": float(np.nanmax(np.linalg.norm(s.gyr[:, i], axis=-1)))})
    print_table(rows, a.format)
    return 0


def cmd_db_build(a) -> int:
    from .retrieval.database import build_database, read_clip_list
    from .sensors.noise import NoiseModel

    rows = read_clip_list(a.clips, a.label_column)
    out = build_database(rows, a.output, a.label_column, sensors=a.sensors, rate=a.rate,
                         smooth_hz=None if a.smooth_hz <= 0 else a.smooth_hz,
                         noise=NoiseModel().scaled(a.noise) if a.noise else None, seed=a.seed, force=a.force,
                         sources=[a.clips])
    from .retrieval.database import Database

    with Database(out) as db:
        counts = {}
        for c in db.clips:
            counts[c.label] = counts.get(c.label, 0) + 1
        rows_out = [{"label": k, "clips": v} for k, v in sorted(counts.items())]
        log(f"wrote {out}: {len(db.clips)} clips, {db.n_frames} frames at {db.rate:g} Hz ({db.layout})")
    print_table(rows_out, a.format)
    return 0


def _query_features(db, path, asf):
    """Features of a query file: an IMU stream (HDF5 /imu) or a mocap clip whose sensors are simulated."""
    from .io._text import fmt_suffix
    from .retrieval.database import resample_stream, stream_features
    from .retrieval.experiments import query_features

    if fmt_suffix(path) in (".h5", ".hdf5"):
        import h5py

        with h5py.File(path, "r") as f:
            has_imu = "imu" in f
        if has_imu:
            from .io.hdf5 import read_imu_h5

            s = read_imu_h5(path)
            if db.sensor_names and s.names != db.sensor_names:
                from .sensors.layouts import match_sensor_names

                picked = match_sensor_names(s.names, db.sensor_names)
                log(f"query sensors {', '.join(picked)} stand for the database's {', '.join(db.sensor_names)}")
                s = s.select(picked)
            if s.rate != db.rate:
                s = resample_stream(s, db.rate)
            return stream_features(s)
    from .io.formats import load_motion

    return query_features(db, load_motion(path, asf=asf))


def cmd_retrieve(a) -> int:
    from .retrieval.database import Database
    from .retrieval.search import match_rows, retrieve

    if a.plot and Path(a.plot).exists() and not a.force:
        raise UserError(f"{a.plot}: output exists; pass --force to overwrite it")
    if a.top < 1:
        raise UserError(f"--top must be at least 1, got {a.top}")
    with Database(a.database) as db:
        X = _query_features(db, a.query, a.asf)[a.feature]
        if a.start is not None or a.end is not None:
            s0 = int(round((a.start or 0.0) * db.rate))
            s1 = len(X) if a.end is None else int(round(a.end * db.rate))
            if not 0 <= s0 < s1 <= len(X):
                raise UserError(f"{a.query}: query window {a.start}–{a.end} s is outside its 0–{len(X) / db.rate:.2f} s")
            X = X[s0:s1]
        matches, delta = retrieve(db, X, a.feature, top=a.top, max_cost=a.max_cost)
        rows = match_rows(db, matches)
        if a.plot:
            from .viz.retrieval import plot_distance_functions

            lab = rows[0]["label"] if rows else ""
            plot_distance_functions({a.feature: delta}, db, lab, a.plot, title=f"query {Path(a.query).name}")
            log(f"wrote {a.plot}")
    print_table(rows, a.format)
    return 0


def cmd_evaluate_retrieval(a) -> int:
    from .retrieval.database import Database, read_clip_list
    from .retrieval.experiments import evaluate_queries, write_report
    from .sensors.noise import NoiseModel

    rows = read_clip_list(a.queries, a.label_column)
    feats = a.features.split(",")
    with Database(a.database) as db:
        res, skipped, deltas = evaluate_queries(db, rows, a.label_column, features=feats,
                                                exclude_self=a.exclude_self,
                                                noise=NoiseModel().scaled(a.noise) if a.noise else None,
                                                seed=a.seed)
        summary = write_report(a.out, res, skipped, db, deltas, rows, a.label_column)
    log(f"wrote {a.out}/summary.json, summary.md, queries.csv and figures")
    if skipped:
        log(f"{len(skipped)} queries have a class that is not in the database (listed in summary.json)")
    table = [{"feature": f, "alpha": s["alpha"], "beta": s["beta"], "max_f": s["max_f"], "mu_t": s["mu_t"],
              "mu_f": s["mu_f"], "queries": s["queries"]} for f, s in summary["features"].items()]
    print_table(table, a.format)
    return 0


def cmd_orient(a) -> int:
    import numpy as np

    from .evaluation.orientation import orient_file

    s = orient_file(a.imu_file, a.output, method=a.method, force=a.force, use_mag=not a.no_mag)
    log(f"wrote {a.output} (q: sensor → ENU, method {a.method})")
    rows = []
    for i, n in enumerate(s.names):
        up = s.q[:, i]
        ok = np.isfinite(up).all(axis=1)
        rows.append({"sensor": n, "samples": s.n_samples, "rate_hz": round(s.rate, 3),
                     "valid_q_fraction": round(float(ok.mean()), 4), "frame": s.frame})
    print_table(rows, a.format)
    return 0


def cmd_evaluate_orientation(a) -> int:
    from .evaluation.orientation import evaluate_orientation_files

    rows = evaluate_orientation_files(a.files, methods=a.methods, out_dir=a.out, force=a.force, progress=log)
    if a.out:
        log(f"wrote error-over-time figures to {a.out}")
    keep = ("trial", "method", "total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg", "samples_per_s")
    print_table([{k: r.get(k) for k in keep} for r in rows], a.format)
    return 0


def cmd_render(a) -> int:
    import numpy as np

    from .body import load
    from .body.recording import parse_shape, render_recording, save_preview, write_recording
    from .io.formats import load_motion

    for p in (a.output, a.preview):
        if p and Path(p).exists() and not a.force:
            raise UserError(f"{p}: output exists; pass --force to overwrite it")
    m = load_motion(a.motion, asf=a.asf, rate=a.rate, bvh_unit=a.bvh_unit, bvh_up=a.bvh_up)
    if a.max_frames:
        m = m[: a.max_frames]
    body = load()
    rec = render_recording(m, body, parse_shape(a.shape, body), camera=a.camera, noise=a.noise, imu=a.imu,
                           seed=a.seed, floor=not a.no_floor)
    write_recording(a.output, rec, force=a.force, sources=[a.motion])
    log(f"wrote {a.output}")
    if a.preview:
        save_preview(a.preview, rec.depth, force=a.force, title=f"{Path(a.motion).name}: {a.camera}, {a.noise}")
        log(f"wrote {a.preview}")
    vis = np.nanmean(rec.visibility, axis=0)
    from .body.model import PART_NAMES

    rows = [{"frames": rec.depth.shape[0], "size": f"{rec.intrinsics.width}x{rec.intrinsics.height}",
             "camera": rec.intrinsics.name, "noise": a.noise,
             "valid_pixels": round(float(np.isfinite(rec.depth).mean()), 4),
             **{f"visible_{p}": round(float(v), 3) for p, v in zip(PART_NAMES, vis)},
             "imu": ",".join(rec.imu.names) if rec.imu is not None else ""}]
    print_table(rows, a.format)
    return 0


def cmd_body_show(a) -> int:
    from .body import load
    from .body.recording import parse_shape, show_body

    body = load()
    phi = parse_shape(a.shape, body)
    show_body(a.output, body, phi, force=a.force)
    log(f"wrote {a.output}")
    V = body.shape(phi)
    print_table([{"vertices": V.shape[0], "height_m": round(float(V[:, 2].max() - V[:, 2].min()), 3),
                  "shape_sigma": a.shape or "0 (mean body)"}], a.format)
    return 0


def cmd_body_build(a) -> int:
    try:
        from .body import build
    except ImportError as e:
        raise UserError(f"body build needs the optional extra: pip install 'motionfusion[body]' ({e})") from None
    argv = ["--force"] if a.force else []
    if a.out:
        argv += ["--out", a.out]
    return build.main(argv)


def cmd_templates_learn(a) -> int:
    from .templates.jobs import learn_templates_from_csv

    rows = learn_templates_from_csv(a.clips, a.label_column, sensors=a.sensors, features=a.features, out=a.output,
                                    plot_dir=a.plot, force=a.force, rate=a.rate,
                                    smooth_hz=None if a.smooth_hz <= 0 else a.smooth_hz, progress=True)
    log(f"wrote {a.output}" + (f" and figures in {a.plot}" if a.plot else ""))
    print_table(rows, a.format)
    return 0


def cmd_classify(a) -> int:
    from .templates.jobs import classify_file

    tau = 35.0 if a.tau is None else a.tau
    rows, acc = classify_file(a.stream, a.templates, asf=a.asf, segment=a.segment, truth_csv=a.truth, plot=a.plot,
                              mask=a.mask, tau=tau, flight_below=a.flight_below, tolerance_s=a.tolerance, rate=a.rate,
                              force=a.force)
    print_table(rows, a.format)
    if acc is not None:
        log(f"accuracy against {a.truth}: {acc:.1%} (tolerance {a.tolerance} s)")
    if a.plot:
        log(f"wrote {a.plot}")
    return 0


def cmd_demo(a) -> int:
    from .demo import run_demo

    tables = run_demo(a.out, force=a.force, log=log)
    if a.format == "json":
        print(json.dumps(tables, indent=2, default=str))
        return 0
    for title, rows in tables.items():
        print(f"\n{title}")
        print_table(rows, a.format)
    return 0


# ---------------------------------------------------------------------- parser
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="motionfusion", description="Process and track human motion from optical, "
                                "inertial and depth sensors (after Helten 2013).")
    sub = p.add_subparsers(dest="verb", metavar="VERB")

    def verb(name, help_, func):
        sp = sub.add_parser(name, help=help_, description=help_, epilog="example:\n  " + EXAMPLES.get(name, ""),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.set_defaults(func=func)
        sp.add_argument("--format", choices=("table", "csv", "json"), default="table", help="output format")
        return sp

    def motion_opts(sp):
        sp.add_argument("--asf", help="ASF skeleton of an AMC file (default: found next to it)")
        sp.add_argument("--rate", "--fps", dest="rate", type=float,
                        help="frame rate of an AMC file in Hz (default: from its name, else 120)")
        sp.add_argument("--bvh-unit", type=float, default=0.01, help="metres per BVH length unit (default 0.01: cm)")
        sp.add_argument("--bvh-up", choices=("y", "z"), default="y", help="up axis of BVH files (default y)")

    sp = verb("info", "Show what a file holds: skeleton, markers, sensors; frames, rate, duration, units.", cmd_info)
    sp.add_argument("file")
    sp.add_argument("--asf", help="ASF skeleton of an AMC file (default: found next to it)")

    sp = verb("convert", "Convert a motion between AMC, BVH and the HDF5 container.", cmd_convert)
    sp.add_argument("input")
    sp.add_argument("output")
    motion_opts(sp)
    sp.add_argument("--target-asf", help="ASF skeleton to write AMC for a BVH/HDF5 input (rotations copied by bone)")
    sp.add_argument("--force", action="store_true", help="overwrite existing outputs")

    sp = verb("simulate-imu", "Simulate virtual IMUs (q, acc, gyr, mag) on a motion (thesis §2.2.5).",
              cmd_simulate_imu)
    sp.add_argument("motion")
    motion_opts(sp)
    sp.add_argument("--sensors", default="thesis-ch3",
                    help="layout preset (thesis-ch3, thesis-ch4, thesis-ch6, tautges2011) or a JSON layout file")
    sp.add_argument("--markers", default=None,
                    help="for C3D input: marker groups of the sensors (preset hdm05-ch3, or a JSON file)")
    sp.add_argument("-o", "--output", required=True, help="output HDF5 file")
    sp.add_argument("--plot", help="also write a PNG figure of the signals")
    sp.add_argument("--smooth-hz", type=float, default=None, help="low-pass cut-off before differencing (Hz)")
    sp.add_argument("--noise", type=float, default=0.0, help="add sensor noise, scaled (1 = Xsens-MTx-like)")
    sp.add_argument("--seed", type=int, default=0, help="random seed of the noise")
    sp.add_argument("--force", action="store_true", help="overwrite existing outputs")

    dbp = sub.add_parser("db", help="Motion databases for retrieval (thesis ch. 3).",
                         description="Motion databases for retrieval (thesis ch. 3).")
    dbp.set_defaults(func=lambda a: dbp.print_help() or 2)
    dbsub = dbp.add_subparsers(dest="db_verb", metavar="ACTION")
    sp = dbsub.add_parser("build", help="Build a retrieval database (HDF5) from a clip list.",
                          description="Simulate virtual IMUs for every clip of CLIPS.csv (columns: file relative to "
                                      "the CSV, optional asf, a label column) and store all features.",
                          epilog="example:\n  " + EXAMPLES["db"], formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_db_build)
    sp.add_argument("clips")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--label-column", required=True)
    sp.add_argument("--sensors", default="thesis-ch3")
    sp.add_argument("--rate", type=float, default=50.0, help="retrieval frame rate in Hz (default 50, as the thesis)")
    sp.add_argument("--smooth-hz", type=float, default=10.0, help="low-pass of virtual sensors (0: off; default 10)")
    sp.add_argument("--noise", type=float, default=0.0, help="sensor noise scale (0: clean)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")

    sp = verb("retrieve", "Rank the database's subsequences that match a query (subsequence DTW, eq. 3.10).",
              cmd_retrieve)
    sp.add_argument("database")
    sp.add_argument("query", help="IMU file (HDF5 /imu) or a mocap clip whose sensors are simulated")
    sp.add_argument("--asf")
    sp.add_argument("--feature", choices=("a", "ahat", "ghat"), default="ghat")
    sp.add_argument("--top", type=int, default=10)
    sp.add_argument("--max-cost", type=float, default=None)
    sp.add_argument("--start", type=float, default=None, help="use the query from this time on (s)")
    sp.add_argument("--end", type=float, default=None, help="use the query up to this time (s)")
    sp.add_argument("--plot", help="write the distance function as PNG")
    sp.add_argument("--force", action="store_true")

    sp = verb("evaluate-retrieval", "Quality measures α, β and maximum F per feature and class (thesis §3.2–3.4).",
              cmd_evaluate_retrieval)
    sp.add_argument("database")
    sp.add_argument("--queries", required=True, help="clip CSV (same layout as for db build)")
    sp.add_argument("--label-column", required=True)
    sp.add_argument("--out", required=True, help="folder for tables, figures and summary.json")
    sp.add_argument("--features", default="a,ahat,ghat")
    sp.add_argument("--exclude-self", action="store_true", help="remove each query's own clip from the document")
    sp.add_argument("--noise", type=float, default=0.0, help="add sensor noise to the queries (scale)")
    sp.add_argument("--seed", type=int, default=0)

    sp = verb("render", "Render a motion on the body model into a depth sequence with ground truth (+ virtual IMUs).",
              cmd_render)
    sp.add_argument("motion")
    motion_opts(sp)
    sp.add_argument("--shape", default=None, help="body shape: comma-separated σ of the first PCA components, or .npy φ")
    sp.add_argument("--camera", default="kinect1", help="kinect1 (640x480), kinect1-320, sr4000")
    sp.add_argument("--noise", default="structured-light", choices=("none", "structured-light", "tof"))
    sp.add_argument("--imu", default=None, help="also simulate virtual IMUs with this layout (e.g. thesis-ch6)")
    sp.add_argument("--max-frames", type=int, default=None, help="render only the first N frames")
    sp.add_argument("--no-floor", action="store_true", help="render the body alone (no floor plane)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--preview", default=None, help="PNG strip of colour-coded depth frames")
    sp.add_argument("--force", action="store_true")

    bp = sub.add_parser("body", help="The parametric body model (thesis §5.2).",
                        description="The parametric body model (thesis §5.2).",
                        epilog="example:\n  " + EXAMPLES["body"], formatter_class=argparse.RawDescriptionHelpFormatter)
    bp.set_defaults(func=lambda a: bp.print_help() or 2)
    bsub = bp.add_subparsers(dest="body_verb", metavar="ACTION")
    sp = bsub.add_parser("show", help="Render the body of a given shape (front and side) as PNG.",
                         description="Render the body of a given shape (front and side) as PNG.",
                         epilog="example:\n  motionfusion body show --shape 2,-1 -o body.png",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_body_show)
    sp.add_argument("--shape", default=None)
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp = bsub.add_parser("build", help="Rebuild the body model from anny (needs the [body] extra).",
                         description="Rebuild the body model by PCA over anny/MakeHuman bodies (needs "
                                     "pip install 'motionfusion[body]').",
                         epilog="example:\n  ANNY_CACHE_DIR=/tmp/anny_cache motionfusion body build --out body.npz",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_body_build)
    sp.add_argument("--out", default=None)
    sp.add_argument("--force", action="store_true")

    tp = sub.add_parser("templates", help="Motion templates (thesis ch. 4).", description="Motion templates (thesis ch. 4).",
                        epilog="example:\n  " + EXAMPLES["templates"], formatter_class=argparse.RawDescriptionHelpFormatter)
    tp.set_defaults(func=lambda a: tp.print_help() or 2)
    tsub = tp.add_subparsers(dest="templates_verb", metavar="ACTION")
    sp = tsub.add_parser("learn", help="Learn one real-valued motion template per class from labelled clips.",
                         epilog="example:\n  " + EXAMPLES["templates"], formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_templates_learn)
    sp.add_argument("clips", help="clip CSV: file (relative to the CSV), optional asf, a label column")
    sp.add_argument("--label-column", required=True)
    sp.add_argument("--sensors", default="thesis-ch4")
    sp.add_argument("--features", default="I5A3W", help="I5A3W, A3W, I5W, I5A3 or a user set like 'F1+F9'")
    sp.add_argument("--rate", type=float, default=100.0, help="feature rate in Hz (default 100)")
    sp.add_argument("--smooth-hz", type=float, default=10.0, help="low-pass of virtual sensors (0: off)")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--plot", default=None, help="folder for feature-matrix and template figures")
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")

    sp = verb("classify", "Segment an IMU stream (or a mocap file) and label each segment with motion templates.",
              cmd_classify)
    sp.add_argument("stream", help="IMU file (HDF5 /imu) or a mocap file whose sensors are simulated")
    sp.add_argument("--templates", required=True)
    sp.add_argument("--asf")
    sp.add_argument("--rate", "--fps", dest="rate", type=float, default=None, help="frame rate of an AMC stream in Hz")
    sp.add_argument("--segment", choices=("none", "contact", "templates"), default="none")
    sp.add_argument("--mask", choices=("none", "quantile", "weighted"), default=None)
    sp.add_argument("--tau", type=float, default=None,
                    help="contact threshold in m/s² (default 35, the thesis's trampoline value; ~15 for floor jumps)")
    sp.add_argument("--flight-below", type=float, default=None, help="require free fall below this |a| (m/s²)")
    sp.add_argument("--truth", default=None, help="CSV start_s,end_s,label to compute the accuracy")
    sp.add_argument("--tolerance", type=float, default=0.15, help="boundary tolerance in s (default 0.15)")
    sp.add_argument("--plot", default=None, help="PNG timeline (result vs ground truth)")
    sp.add_argument("--force", action="store_true")

    sp = verb("orient", "Estimate sensor orientations (sensor → ENU) from raw acc/gyr/mag (thesis §2.2.1–2.2.2).",
              cmd_orient)
    sp.add_argument("imu_file", help="BROAD .hdf5, motionfusion .h5 (/imu), IMU .csv, or qmt .mat")
    sp.add_argument("--method", choices=("ours", "vqf", "vqf_offline", "fusion", "madgwick"), default="ours")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--no-mag", action="store_true", help="6-D mode: ignore the magnetometer")
    sp.add_argument("--force", action="store_true")

    sp = verb("evaluate-orientation", "Orientation error (total, heading, inclination RMSE) on BROAD trials.",
              cmd_evaluate_orientation)
    sp.add_argument("files", nargs="+")
    sp.add_argument("--methods", default="ours,vqf,fusion")
    sp.add_argument("--out", default=None, help="folder for one error-over-time PNG per trial")
    sp.add_argument("--force", action="store_true", help="overwrite figures of an earlier run")

    sp = verb("demo", "Run the demo on the HDM05 clips shipped in the package.", cmd_demo)
    sp.add_argument("--out", default="demo_out", help="folder for the demo's files (default demo_out)")
    sp.add_argument("--force", action="store_true", help="overwrite files of an earlier demo run")
    return p


def main(argv=None) -> int:
    from .errors import FormatError
    from .io.atomic import OutputExistsError

    parser = _parser()
    a = parser.parse_args(argv)
    if not getattr(a, "func", None):
        parser.print_help()
        return 2
    try:
        return int(a.func(a) or 0)
    except (UserError, FormatError, OutputExistsError, FileNotFoundError, FileExistsError, IsADirectoryError,
            NotADirectoryError, PermissionError,
            KeyError, ValueError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
        print(f"motionfusion {a.verb}: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
