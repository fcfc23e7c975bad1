"""CLI verbs — batch: run a per-file verb over many files, in process or on a Dask cluster."""
from __future__ import annotations

import glob
from pathlib import Path

from ._common import UserError, log, print_table

EXAMPLES = {
    "batch": "motionfusion batch simulate-imu --inputs 'clips/*.amc' --out imu/ --scheduler local:2 -- "
             "--sensors thesis-ch6\n"
             "  motionfusion batch render --clips ../shared/data/mocap_hdm05_cut/labels.csv --out renders/ "
             "--scheduler tcp://10.0.0.5:8786 -- --camera kinect1-320 --max-frames 60",
}

#: default output extension per verb
DEFAULT_EXT = {"render": ".h5", "simulate-imu": ".h5", "orient": ".h5", "scan": ".h5", "track": ".h5",
               "reconstruct": ".h5", "convert": ".bvh"}


def _inputs(a) -> tuple[list[str], dict]:
    files, asf = [], {}
    for pat in a.inputs or []:
        hits = sorted(glob.glob(pat)) if any(c in pat for c in "*?[") else [pat]
        if not hits:
            raise UserError(f"--inputs {pat}: no file matches")
        files += hits
    if a.clips:
        from ..retrieval.database import read_clip_list

        for r in read_clip_list(a.clips, "file"):
            files.append(r["path"])
            if r.get("asf_path"):
                asf[r["path"]] = r["asf_path"]
    if not files:
        raise UserError("give the files with --inputs PATTERN… or --clips CLIPS.csv")
    return files, asf


def cmd_batch(a) -> int:
    from ..batch.run import cli_tasks, run_batch

    verb_args = list(a.verb_args)
    if any(x in ("-o", "--output") for x in verb_args):
        raise UserError("batch names every file's output itself (OUT/NAME+EXT): leave -o out of the verb's options")
    files, asf = _inputs(a)
    ext = a.ext or DEFAULT_EXT.get(a.verb_name.split()[0])
    if ext is None:
        raise UserError(f"batch {a.verb_name}: give the output extension with --ext")
    tasks = cli_tasks(a.verb_name, files, a.out, ext=ext, verb_args=verb_args, force=a.force, asf=asf)
    res = run_batch(tasks, scheduler=a.scheduler, progress=True, log=log)
    log(f"batch: {len(res.done)} done, {len(res.skipped)} skipped, {len(res.failed)} failed in {res.seconds:.1f} s; "
        f"peak worker memory {res.peak_worker_rss_mb:.0f} MB; manifest {Path(a.out) / 'batch_manifest.json'}")
    print_table(res.summary_rows(), a.format)
    if res.failed:
        crashed = any(not m.startswith("motionfusion ") for _, m in res.failed)
        log(f"batch: {len(res.failed)} file(s) failed: " + "; ".join(f"{k}: {m}" for k, m in res.failed[:5]))
        return 1 if crashed else 2
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    sp = verb("batch", "Run a per-file verb over many files (resumable; in process or on a Dask cluster).", cmd_batch)
    sp.add_argument("verb_name", metavar="VERB", help="the per-file verb: render, simulate-imu, orient, convert, "
                                                       "scan, track, reconstruct …")
    sp.add_argument("--inputs", nargs="+", help="input files or glob patterns (quote them)")
    sp.add_argument("--clips", help="a clip list CSV (file column relative to the CSV, optional asf)")
    sp.add_argument("--out", required=True, help="output folder: one OUT/NAME+EXT per input, plus batch_manifest.json")
    sp.add_argument("--ext", default=None, help="output extension (default per verb, e.g. .h5)")
    sp.add_argument("--scheduler", default=None,
                    help="where to run: local (one worker per core), local:N, or tcp://HOST:PORT (default: here)")
    sp.add_argument("--force", action="store_true", help="redo and replace every file's output")
    sp.set_defaults(verb_args=[])  # cli.main hands over what follows a bare "--": the verb's options
