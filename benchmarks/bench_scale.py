"""Benchmark: batch jobs and sharded databases on Dask LocalClusters of 1 and 2 workers.

Three jobs, each run serially in this process and on a ``LocalCluster`` of 1 and of 2 single-
threaded worker processes (workers warmed up first, so numba compilation is not timed):

* ``db_build`` — a sharded retrieval database over every shared HDM05 clip (110 ASF/AMC) and
  every Bandai Namco take (174 BVH), thesis-ch3 virtual sensors with the noise model on;
* ``render`` — ``motionfusion batch render`` of 20 HDM05 clips (Kinect v1 320×240, structured
  light, 30 Hz);
* ``evaluate_retrieval`` — the 110 HDM05 clips as queries against the sharded database, its
  shards searched on the workers.

For each: wall time per worker count, speed-up of 2 workers over 1, whether every output equals
the serial run's (content hashes of every file; for the evaluation, every query's α, β and max F),
and the peak resident memory of a worker. The per-file costs measured here give the plan for a
100-hour library printed at the end (and in the README).

Usage: ``python benchmarks/bench_scale.py [--quick]`` (``--quick``: fewer clips, for a smoke run).
The last line is one JSON object.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from motionfusion.batch.manifest import content_digest  # noqa: E402
from motionfusion.batch.run import cli_tasks, run_batch  # noqa: E402
from motionfusion.retrieval.database import read_clip_list  # noqa: E402
from motionfusion.retrieval.experiments import evaluate_queries  # noqa: E402
from motionfusion.retrieval.shards import ShardedDatabase, build_sharded_database  # noqa: E402
from motionfusion.sensors.noise import NoiseModel  # noqa: E402

SHARED = REPO.parent / "shared" / "data"
HDM05 = SHARED / "mocap_hdm05_cut"
BANDAI = SHARED / "mocap_bandai_namco_1" / "data"


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def _warm(x):
    """Worker warm-up: import the package and compile the kernels the jobs use."""
    import numpy as np

    from motionfusion.io.formats import load_motion
    from motionfusion.retrieval.dtw import subsequence_dtw
    from motionfusion.sensors.virtual import simulate_imu

    subsequence_dtw(np.random.default_rng(0).normal(size=(8, 4)), np.random.default_rng(1).normal(size=(40, 4)))
    m = load_motion(str(x))
    simulate_imu(m[:10], "thesis-ch3")
    return True


def clip_list(tmp: Path, quick: bool) -> Path:
    """One CSV over the HDM05 clips and the Bandai takes (label: HDM05 class / Bandai content)."""
    rows = []
    for r in csv.DictReader(open(HDM05 / "labels.csv")):
        rows.append({"file": str(HDM05 / r["file"]), "asf": str(HDM05 / r["asf"]), "label": r["hdm05_class"]})
    for p in sorted(BANDAI.glob("*.bvh")):
        rows.append({"file": str(p), "asf": "", "label": p.stem.split("_")[1]})
    if quick:
        rows = rows[:12] + rows[-6:]
    out = tmp / "library.csv"
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["file", "asf", "label"])
        w.writeheader()
        w.writerows(rows)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if not HDM05.is_dir() or not BANDAI.is_dir():
        sys.exit(f"needs {HDM05} and {BANDAI}")
    tmp = Path(tempfile.mkdtemp(prefix="bench_scale_"))
    csv_path = clip_list(tmp, args.quick)
    rows = read_clip_list(csv_path, "label")
    res = {"clips": len(rows), "speedup_2_workers": {}, "identical_to_serial": {}, "seconds": {},
           "peak_worker_rss_mb": {}}
    kw = dict(sensors="thesis-ch3", noise=NoiseModel(), seed=1, sources=[str(csv_path)])
    shard_clips = 8 if args.quick else 24
    # one LocalCluster per worker count, started and warmed once (numba kernels compiled or loaded
    # from the disk cache in every worker) and shared by the three jobs; start-up is reported apart
    from distributed import Client, LocalCluster

    clusters, schedulers = [], {"serial": None}
    for name, n in (("1_worker", 1), ("2_workers", 2)):
        t0 = time.perf_counter()
        cl = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40)
        client = Client(cl)
        client.run(_warm, rows[0]["path"])
        res.setdefault("cluster_start_and_warm_s", {})[name] = round(time.perf_counter() - t0, 2)
        clusters.append((cl, client))
        schedulers[name] = client

    # ------------------------------------------------------------------ db build
    digests = {}
    for name, sch in schedulers.items():
        log(f"db build, {name} …")
        t0 = time.perf_counter()
        out = build_sharded_database(rows, tmp / f"db_{name}", "label", shard_clips=shard_clips, scheduler=sch, **kw)
        res["seconds"].setdefault("db_build", {})[name] = round(time.perf_counter() - t0, 2)
        digests[name] = {p.name: content_digest(p) for p in sorted(out.glob("shard-*.h5"))}
        if sch:
            shards = json.loads((out / "shards.json").read_text())["shards"]
            res["peak_worker_rss_mb"]["db_build"] = max(res["peak_worker_rss_mb"].get("db_build", 0),
                                                        max(x.get("peak_rss_mb", 0) for x in shards))
    with ShardedDatabase(tmp / "db_serial") as db:
        n_db_frames = db.n_frames
    res["identical_to_serial"]["db_build"] = all(digests[n] == digests["serial"] for n in digests)
    s = res["seconds"]["db_build"]
    res["speedup_2_workers"]["db_build"] = round(s["1_worker"] / s["2_workers"], 2)

    # ------------------------------------------------------------------ render (batch verb)
    hdm = [r for r in rows if r["path"].endswith((".amc", ".amc.gz"))][: (6 if args.quick else 20)]
    files = [r["path"] for r in hdm]
    asf = {r["path"]: r["asf_path"] for r in hdm}
    verb_args = ["--camera", "kinect1-320", "--noise", "structured-light", "--seed", "3"]
    digests, peak = {}, {}
    for name, sch in schedulers.items():
        log(f"render, {name} …")
        tasks = cli_tasks("render", files, tmp / f"render_{name}", ext=".h5", verb_args=verb_args, asf=asf)
        t0 = time.perf_counter()
        r = run_batch(tasks, scheduler=sch, progress=False)
        res["seconds"].setdefault("render", {})[name] = round(time.perf_counter() - t0, 2)
        if not r.ok:
            sys.exit(f"render failed: {r.failed[:3]}")
        digests[name] = {p.name: content_digest(p) for p in sorted((tmp / f"render_{name}").glob("*.h5"))}
        peak[name] = r.peak_worker_rss_mb
    res["identical_to_serial"]["render"] = all(digests[n] == digests["serial"] for n in digests)
    s = res["seconds"]["render"]
    res["speedup_2_workers"]["render"] = round(s["1_worker"] / s["2_workers"], 2)
    res["peak_worker_rss_mb"]["render"] = round(max(peak["1_worker"], peak["2_workers"]), 1)
    import h5py

    render_frames = 0
    for p in (tmp / "render_serial").glob("*.h5"):
        with h5py.File(p) as f:
            render_frames += int(f["depth/depth"].shape[0])

    # ------------------------------------------------------------------ sharded evaluate-retrieval
    queries = [r for r in rows if r["path"].endswith((".amc", ".amc.gz"))]
    outcome = {}
    for name, sch in schedulers.items():
        log(f"evaluate-retrieval, {name} …")
        with ShardedDatabase(tmp / "db_serial", scheduler=sch) as db:
            evaluate_queries(db, queries[:1], "label", features=("ghat",))  # start the cluster, compile (untimed)
            t0 = time.perf_counter()
            rs, _, _ = evaluate_queries(db, queries, "label", features=("ghat",), progress=False)
            res["seconds"].setdefault("evaluate_retrieval", {})[name] = round(time.perf_counter() - t0, 2)
        outcome[name] = [(r.query, r.alpha, r.beta, r.max_f) for r in rs]
    res["peak_worker_rss_mb"]["evaluate_retrieval"] = None  # searched in the scheduler's workers; not reported
    res["identical_to_serial"]["evaluate_retrieval"] = all(outcome[n] == outcome["serial"] for n in outcome)
    s = res["seconds"]["evaluate_retrieval"]
    res["speedup_2_workers"]["evaluate_retrieval"] = round(s["1_worker"] / s["2_workers"], 2)

    # ------------------------------------------------------------------ per-file costs → a 100-hour plan
    dur_s = n_db_frames / 50.0  # database frames at 50 Hz = seconds of source motion
    per_hour_db = res["seconds"]["db_build"]["1_worker"] / (dur_s / 3600.0)
    per_frame_render = res["seconds"]["render"]["1_worker"] / max(1, render_frames)
    res["per_file_costs"] = {"db_build_s_per_motion_hour_one_core": round(per_hour_db, 1),
                             "render_ms_per_frame_one_core": round(1000 * per_frame_render, 2),
                             "db_frames": n_db_frames, "render_frames": render_frames}
    hours = 100.0
    res["plan_100_hours"] = {f"{n}_machines_x_2_cores_db_build_min": round(hours * per_hour_db / (2 * n) / 60, 1)
                             for n in (1, 4, 16)}
    res["plan_100_hours"].update({f"{n}_machines_x_2_cores_render_30hz_h": round(
        hours * 3600 * 30 * per_frame_render / (2 * n) / 3600, 1) for n in (1, 4, 16)})
    print(f"{'job':20s} {'serial s':>9s} {'1 worker':>9s} {'2 workers':>9s} {'speed-up':>9s} identical")
    for job in ("db_build", "render", "evaluate_retrieval"):
        s = res["seconds"][job]
        print(f"{job:20s} {s['serial']:9.2f} {s['1_worker']:9.2f} {s['2_workers']:9.2f} "
              f"{res['speedup_2_workers'][job]:9.2f} {res['identical_to_serial'][job]}")
    print(f"clips {len(rows)}, database {n_db_frames} frames ({dur_s / 3600:.2f} h of motion at 50 Hz), "
          f"rendered {render_frames} frames; peak worker RSS {res['peak_worker_rss_mb']}")
    print("plan for 100 h:", res["plan_100_hours"])
    for cl, client in clusters:
        client.close()
        cl.close()
    print(json.dumps(res))


if __name__ == "__main__":
    main()
