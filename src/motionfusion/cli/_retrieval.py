"""CLI verbs — Cross-modal retrieval (thesis ch. 3): db build, retrieve, evaluate-retrieval."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import UserError, count_arg, kv_rows, log, motion_opts, print_table
from ._files import seed_arg

EXAMPLES = {'db': 'motionfusion db build ../shared/data/mocap_hdm05_cut/labels.csv --label-column hdm05_class --sensors thesis-ch3 -o hdm05.h5\n'
                  '  motionfusion db build library.csv --label-column class -o library_db/ --shard-clips 200 --scheduler local:2',
    'retrieve': 'motionfusion retrieve hdm05.h5 clip.amc --feature ghat --top 10 --plot delta.png',
    'evaluate-retrieval': 'motionfusion evaluate-retrieval hdm05.h5 --queries ../shared/data/mocap_hdm05_cut/labels.csv --label-column hdm05_class --out eval/'}


def cmd_db_build(a) -> int:
    from ..io.atomic import check_new, check_suffix
    from ..retrieval.database import build_database, read_clip_list
    from ..sensors.noise import NoiseModel

    from ..retrieval.shards import build_sharded_database, open_database

    rows = read_clip_list(a.clips, a.label_column)
    kw = dict(sensors=a.sensors, rate=a.rate, smooth_hz=None if a.smooth_hz <= 0 else a.smooth_hz,
              noise=NoiseModel().scaled(a.noise) if a.noise else None, seed=a.seed, force=a.force,
              sources=[a.clips])
    if a.shard_clips is not None or a.scheduler is not None:
        out = build_sharded_database(rows, a.output, a.label_column,
                                     shard_clips=64 if a.shard_clips is None else a.shard_clips,
                                     scheduler=a.scheduler, progress=True, **kw)
    else:
        check_suffix(a.output, (".h5", ".hdf5"), "the database (HDF5; --shard-clips writes a folder)")
        check_new([a.output], force=a.force)
        out = build_database(rows, a.output, a.label_column, progress=True, **kw)

    with open_database(out) as db:
        counts = {}
        for c in db.clips:
            counts[c.label] = counts.get(c.label, 0) + 1
        rows_out = [{"label": k, "clips": v} for k, v in sorted(counts.items())]
        log(f"wrote {out}: {len(db.clips)} clips, {db.n_frames} frames at {db.rate:g} Hz ({db.layout})")
    print_table(rows_out, a.format)
    return 0


def _query_features(db, path, asf):
    """Features of a query file: an IMU stream (HDF5 /imu) or a mocap clip whose sensors are simulated."""
    from ..io._text import fmt_suffix
    from ..retrieval.database import stream_features
    from ..retrieval.experiments import query_features

    ext = fmt_suffix(path)
    has_imu = ext in (".csv", ".mat")  # IMU logs (CSV layouts, qmt .mat) through the one IMU loader
    if ext in (".h5", ".hdf5"):
        from ..io.broad import is_broad
        from ..io.hdf5 import open_hdf5

        f = open_hdf5(path)  # FormatError for a missing or non-HDF5 file, naming it
        try:
            has_imu = "imu" in f
        finally:
            f.close()
        has_imu = has_imu or is_broad(path)
    if has_imu:
        from ..io.formats import load_imu

        s = load_imu(path)
        if db.sensor_names and s.names != db.sensor_names:
            from ..sensors.layouts import match_sensor_names

            try:
                picked = match_sensor_names(s.names, db.sensor_names)
            except KeyError as e:  # UnknownNameError: say which file lacks the database's sensors
                raise UserError(f"{path}: its sensors do not cover the database's ({db.layout}): "
                                f"{e.args[0] if e.args else e}") from None
            log(f"query sensors {', '.join(picked)} stand for the database's {', '.join(db.sensor_names)}")
            s = s.select(picked)
        if s.q is None:  # a raw log (CSV, qmt .mat): the features need the sensors' orientations
            from ..sensors.orientation import orient_stream

            log(f"{path}: no orientations in the query; estimating them (orient_stream, method 'ours')")
            s = orient_stream(s, method="ours", t=s.t)
        if s.rate != db.rate:
            s = s.resample(db.rate)
        return stream_features(s)
    from ..io.formats import load_motion

    return query_features(db, load_motion(path, asf=asf), progress=True)


def cmd_retrieve(a) -> int:
    from ..retrieval.search import match_rows, retrieve
    from ..retrieval.shards import open_database

    from ..io.atomic import check_new, check_suffix

    check_suffix(a.plot, (".png",), "the figure (PNG)")
    check_new([a.plot], force=a.force)
    if a.top < 1:
        raise UserError(f"--top must be at least 1, got {a.top}")
    if a.max_cost is not None and not a.max_cost >= 0:
        raise UserError(f"--max-cost must be a number >= 0, got {a.max_cost}")
    with open_database(a.database, scheduler=a.scheduler) as db:
        X = _query_features(db, a.query, a.asf)[a.feature]
        if a.start is not None or a.end is not None:
            s0 = int(round((a.start or 0.0) * db.rate))
            s1 = len(X) if a.end is None else int(round(a.end * db.rate))
            if not 0 <= s0 < s1 <= len(X):
                raise UserError(f"{a.query}: query window {a.start}–{a.end} s is outside its 0–{len(X) / db.rate:.2f} s")
            X = X[s0:s1]
        matches, delta = retrieve(db, X, a.feature, top=a.top, max_cost=a.max_cost, progress=True)  # NoMatchError: exit 2
        rows = match_rows(db, matches)
        if a.plot:
            from ..viz.retrieval import plot_distance_functions

            lab = rows[0]["label"] if rows else ""
            plot_distance_functions({a.feature: delta}, db, lab, a.plot, title=f"query {Path(a.query).name}")
            log(f"wrote {a.plot}")
    print_table(rows, a.format)
    return 0


def cmd_evaluate_retrieval(a) -> int:
    from ..io.atomic import check_new, check_suffix
    from ..jobs.retrieval import report_paths, write_report
    from ..retrieval.database import read_clip_list
    from ..retrieval.shards import open_database
    from ..retrieval.experiments import evaluate_queries
    from ..sensors.noise import NoiseModel

    feats = a.features.split(",")
    check_new(report_paths(a.out, feats), force=a.force, make_parents=True)
    rows = read_clip_list(a.queries, a.label_column)
    with open_database(a.database, scheduler=a.scheduler) as db:
        res, skipped, deltas = evaluate_queries(db, rows, a.label_column, features=feats,
                                                exclude_self=a.exclude_self,
                                                noise=NoiseModel().scaled(a.noise) if a.noise else None,
                                                seed=a.seed, progress=True)
        summary = write_report(a.out, res, skipped, db, deltas, rows, a.label_column, force=a.force)
    log(f"wrote {a.out}/summary.json, summary.md, queries.csv and figures")
    if skipped:
        log(f"{len(skipped)} queries have a class that is not in the database (listed in summary.json)")
    table = [{"feature": f, "alpha": s["alpha"], "beta": s["beta"], "max_f": s["max_f"], "mu_t": s["mu_t"],
              "mu_f": s["mu_f"], "queries": s["queries"]} for f, s in summary["features"].items()]
    print_table(table, a.format)
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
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
    sp.add_argument("--seed", type=seed_arg, default=0)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")
    sp.add_argument("--shard-clips", type=count_arg, default=None,
                    help="write a sharded database: -o names a folder of shard files with this many clips each "
                         "(a whole number ≥ 1; default 64 when only --scheduler is given)")
    sp.add_argument("--scheduler", default=None,
                    help="build the shards on local[:N] (a Dask LocalCluster) or tcp://HOST:PORT (implies sharding)")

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
    sp.add_argument("--scheduler", default=None, help="search a sharded database's shards on local[:N] or "
                                                      "tcp://HOST:PORT (default: here)")

    sp = verb("evaluate-retrieval", "Quality measures α, β and maximum F per feature and class (thesis §3.2–3.4).",
              cmd_evaluate_retrieval)
    sp.add_argument("database")
    sp.add_argument("--queries", required=True, help="clip CSV (same layout as for db build)")
    sp.add_argument("--label-column", required=True)
    sp.add_argument("--out", required=True, help="folder for tables, figures and summary.json")
    sp.add_argument("--features", default="a,ahat,ghat")
    sp.add_argument("--exclude-self", action="store_true", help="remove each query's own clip from the document")
    sp.add_argument("--noise", type=float, default=0.0, help="add sensor noise to the queries (scale)")
    sp.add_argument("--seed", type=seed_arg, default=0)
    sp.add_argument("--force", action="store_true", help="replace an earlier report in --out")
    sp.add_argument("--scheduler", default=None, help="search a sharded database's shards on local[:N] or "
                                                      "tcp://HOST:PORT (default: here)")

