"""Run a verb over many files: tasks, the per-file worker and :func:`run_batch`.

A :class:`Task` is one file's work as the CLI argument list of a per-file verb (``render``,
``simulate-imu``, ``orient``, ``convert``, ``scan``, ``track``, ``reconstruct`` …) plus its
inputs and outputs. Each worker runs that verb in its own process exactly as a serial
``motionfusion VERB …`` would (same code, options and seeds), so the outputs are identical
whatever the scheduler. A verb that fails on a file (exit 2 with its message, or a crash) fails
that file only.

Examples
--------
>>> tasks = cli_tasks("simulate-imu", ["a.amc", "b.amc"], "out", ext=".h5", verb_args=["--sensors", "thesis-ch6"])
>>> [t.outputs[0].name for t in tasks]
['a.h5', 'b.h5']
>>> tasks[0].argv
['simulate-imu', 'a.amc', '--sensors', 'thesis-ch6', '-o', 'out/a.h5']
"""
from __future__ import annotations

import contextlib
import io
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError
from .manifest import MANIFEST_NAME, Manifest, file_digest
from .scheduler import executor

__all__ = ["Task", "BatchResult", "cli_tasks", "run_batch"]


@dataclass
class Task:
    """One file's work: the CLI argv of a per-file verb, its input files and its outputs."""

    key: str
    argv: list
    inputs: list
    outputs: list


@dataclass
class BatchResult:
    """What a batch did: finished, skipped (complete from an earlier run) and failed files."""

    done: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)  # (key, message)
    seconds: float = 0.0
    peak_worker_rss_mb: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary_rows(self) -> list[dict]:
        rows = [{"file": k, "status": "done"} for k in self.done] + [{"file": k, "status": "skipped"}
                                                                     for k in self.skipped]
        return rows + [{"file": k, "status": "failed", "reason": m} for k, m in self.failed]


def cli_tasks(verb: str, inputs, out_dir, *, ext: str, verb_args=(), force: bool = False,
              asf: dict | None = None) -> list[Task]:
    """Tasks running ``motionfusion VERB INPUT [VERB_ARGS] -o OUT_DIR/STEM+EXT`` per input.

    Parameters
    ----------
    verb : str
        A per-file verb (``render``, ``simulate-imu`` …); a group verb as ``"shape fit"``.
    inputs : list of path
    out_dir : path
    ext : str
        Output extension, with its dot (``.h5``).
    verb_args : list of str
        Options passed to every file's verb.
    force : bool
        Pass ``--force`` to the verb (replace outputs of earlier runs).
    asf : dict, optional
        Input path → ASF skeleton path (clip lists), passed as ``--asf``.

    Returns
    -------
    list of Task
    """
    if not ext.startswith("."):
        raise ParameterError(f"--ext {ext!r}: give the output extension with its dot, e.g. .h5")
    out_dir = Path(out_dir)
    stems, tasks = {}, []
    for p in inputs:
        p = Path(p)
        stem = p.name[: -len("".join(p.suffixes))] if p.suffixes else p.name
        if stem in stems:
            raise ParameterError(f"{p} and {stems[stem]} would both write {out_dir / (stem + ext)}; rename one")
        stems[stem] = p
        out = out_dir / (stem + ext)
        argv = [*verb.split(), str(p), *map(str, verb_args)]
        if asf and str(p) in asf:
            argv += ["--asf", str(asf[str(p)])]
        argv += ["-o", str(out)] + (["--force"] if force else [])
        ins = [str(p)] + ([str(asf[str(p)])] if asf and str(p) in asf else [])
        tasks.append(Task(stem, argv, ins, [out]))
    return tasks


def _run_cli(argv) -> dict:
    """Worker: run one CLI verb in this process, capture its output (never raises for exit 2)."""
    import resource

    from ..cli import main

    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as e:  # argparse errors
            code = e.code if isinstance(e.code, int) else 2
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB → MB on Linux
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    return {"code": int(code or 0), "stderr": "\n".join(lines[-5:]), "seconds": time.perf_counter() - t0,
            "peak_rss_mb": rss}


def run_batch(tasks: list[Task], *, scheduler=None, manifest=None, progress=False, log=None) -> BatchResult:
    """Run ``tasks`` on ``scheduler``; skip those the manifest says are complete.

    Parameters
    ----------
    tasks : list of Task
    scheduler : str or None
        ``None`` (this process), ``local[:N]`` or ``tcp://HOST:PORT``.
    manifest : path, optional
        Resume manifest (default: ``batch_manifest.json`` in the first task's output folder).
    progress : bool or callable
        ``True``: one line per file on stderr (and the dashboard address); a callable gets
        ``(done, total, key)``; ``False``: silent.
    log : callable, optional
        Where progress lines go (default: stderr).

    Returns
    -------
    BatchResult
    """
    log = log or (lambda m: print(m, file=sys.stderr))
    if not tasks:
        raise ParameterError("batch: no input files")
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ParameterError("batch: two tasks have the same key")
    out_dirs = {Path(o).parent for t in tasks for o in t.outputs}
    for d in out_dirs:
        d.mkdir(parents=True, exist_ok=True)
    man = Manifest(manifest or (Path(tasks[0].outputs[0]).parent / MANIFEST_NAME))
    res = BatchResult()
    todo, prints = [], {}
    for t in tasks:
        missing = [p for p in t.inputs if not Path(p).is_file()]
        if missing:
            res.failed.append((t.key, f"{missing[0]}: no such file"))
            continue
        ins = {p: file_digest(p) for p in t.inputs}
        argv_id = [a for a in t.argv if a != "--force"]
        fp = Manifest.fingerprint(argv_id, ins)
        prints[t.key] = (fp, ins)
        forced = "--force" in t.argv
        if not forced and man.is_complete(t.key, fp, t.outputs):
            res.skipped.append(t.key)
            continue
        todo.append(t)
    stale = [t for t in todo if "--force" not in t.argv and any(Path(o).exists() for o in t.outputs)]
    if stale:
        # one message before any work, not one "output exists" failure per file
        t = stale[0]
        o = next(o for o in t.outputs if Path(o).exists())
        e = man.tasks.get(t.key)
        why = (f"written by an earlier run with other options or inputs ({' '.join(e['argv'])})"
               if e and e.get("fingerprint") != prints[t.key][0] and man.owns_outputs(t.key, t.outputs)
               else "not written by this batch, or changed since")
        raise ParameterError(f"{o}: output exists, {why}"
                             + (f"; so do {len(stale) - 1} more" if len(stale) > 1 else "")
                             + ". Pass --force to redo and replace them, or choose another --out")
    total = len(todo)
    t0 = time.perf_counter()
    if progress and res.skipped:
        log(f"batch: {len(res.skipped)} of {len(tasks)} files complete from an earlier run (skipped)")
    with executor(scheduler) as ex:
        if progress is True and getattr(ex, "dashboard_link", None):
            log(f"batch: Dask dashboard at {ex.dashboard_link}")
        for n, (i, out, err) in enumerate(ex.map_unordered(_run_cli, [t.argv for t in todo]), 1):
            t = todo[i]
            if err is not None:
                msg = f"{type(err).__name__}: {err}"
            elif out["code"] != 0:
                msg = out["stderr"].splitlines()[-1] if out["stderr"] else f"exit status {out['code']}"
            else:
                msg = None
            if msg is None:
                fp, ins = prints[t.key]
                man.record(t.key, fp, ins, t.argv, t.outputs, out["seconds"])
                res.done.append(t.key)
                res.peak_worker_rss_mb = max(res.peak_worker_rss_mb, out["peak_rss_mb"])
            else:
                res.failed.append((t.key, msg))
            if progress is True:
                el = time.perf_counter() - t0
                log(f"[{n}/{total}] {t.key}: {'ok' if msg is None else 'FAILED: ' + msg} "
                    f"({len(res.done)} done, {len(res.failed)} failed, {n / el:.2f} files/s)")
            elif callable(progress):
                progress(n, total, t.key)
    res.seconds = time.perf_counter() - t0
    return res
