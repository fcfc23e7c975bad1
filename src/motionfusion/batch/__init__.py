"""Batch jobs over many files, in process or on a Dask cluster (``dask.distributed``).

Users outgrow a laptop by running one verb over a whole library: rendering thousands of clips,
simulating sensors, tracking hundreds of recordings. Each file is independent, so the batch layer
maps the verb's per-file work over a scheduler — the running process (default), a
``LocalCluster`` (``local`` or ``local:N``) or any scheduler a user runs (``tcp://HOST:PORT``) —
and adds what a long batch needs:

* **resumable**: a manifest next to the outputs records each finished file with the hashes of
  its inputs, the options and its output; a rerun skips what is complete and redoes the rest;
* **isolated failures**: a file that fails (or whose worker dies) is reported with its reason,
  the other files go on, and the batch exits non-zero — never a silent partial result;
* **identical to serial**: every file runs the same verb code with the same options (and seeds)
  as a serial run, so outputs are byte-identical whatever the scheduler (tested);
* **progress**: files done / failed and throughput on stderr; the Dask dashboard address.

* :mod:`.scheduler` — ``--scheduler`` parsing and the executors;
* :mod:`.manifest` — the resume manifest and content digests;
* :mod:`.run` — :func:`run_batch` and the per-file CLI task.

Names are loaded on first use (``lazy_loader``): importing this package does not import Dask.
"""
import lazy_loader as _lazy

_SUBMODULES = ["scheduler", "manifest", "run"]
_ATTRS = {
    "scheduler": ["parse_scheduler", "executor", "SchedulerSpec"],
    "manifest": ["Manifest", "file_digest", "content_digest"],
    "run": ["Task", "BatchResult", "run_batch", "cli_tasks"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
