"""Where batch work runs: ``--scheduler`` specs and executors over them.

=====================  ==================================================================
spec                   meaning
=====================  ==================================================================
``None`` / ``none``    in this process, one file after another (the default, as before)
``local``              a Dask ``LocalCluster`` with one single-threaded worker process per core
``local:N``            a ``LocalCluster`` with N single-threaded worker processes
``tcp://HOST:PORT``    an existing Dask scheduler (``dask scheduler`` + ``dask worker``)
=====================  ==================================================================

Workers are processes with one thread each: the numba kernels release nothing to share, and a
process per core gives each file a core of its own (and its own memory, measured per worker).

Examples
--------
>>> parse_scheduler("local:2")
SchedulerSpec(kind='local', workers=2, address=None)
>>> parse_scheduler(None).kind
'process'
"""
from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Callable, Iterable, Iterator
from typing import NamedTuple

from ..errors import ParameterError

__all__ = ["SchedulerSpec", "parse_scheduler", "executor"]


class SchedulerSpec(NamedTuple):
    """A parsed ``--scheduler`` value."""

    kind: str            # "process", "local" or "address"
    workers: int | None  # worker processes of a LocalCluster
    address: str | None  # tcp://HOST:PORT of an existing scheduler


def parse_scheduler(spec: str | None) -> SchedulerSpec:
    """Parse ``None``, ``"none"``, ``"local"``, ``"local:N"`` or ``"tcp://HOST:PORT"``.

    Parameters
    ----------
    spec : str or None

    Returns
    -------
    SchedulerSpec
    """
    if spec is None or str(spec).strip().lower() in ("", "none", "process"):
        return SchedulerSpec("process", None, None)
    s = str(spec).strip()
    m = re.fullmatch(r"local(?::(\d+))?", s)
    if m:
        n = int(m.group(1)) if m.group(1) else (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                                                 else os.cpu_count() or 1)
        if n < 1:
            raise ParameterError(f"--scheduler {s}: need at least one worker")
        return SchedulerSpec("local", n, None)
    if re.fullmatch(r"(tcp|tls|inproc|ucx)://[^\s/]+(:\d+)?", s):
        return SchedulerSpec("address", None, s)
    raise ParameterError(f"--scheduler {s!r}: expected local, local:N or tcp://HOST:PORT")


class _InProcess:
    """The executor of ``process``: runs each call here, in order."""

    dashboard_link = None

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator:
        for i, x in enumerate(items):
            try:
                yield i, fn(x), None
            except Exception as e:  # noqa: BLE001 - a failed file is reported, the batch goes on
                yield i, None, e


class _Dask:
    """The executor of a Dask client: submits every call, yields results as they complete."""

    def __init__(self, client):
        self.client = client
        self.dashboard_link = getattr(client, "dashboard_link", None)

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator:
        from distributed import as_completed

        items = list(items)
        futs = {self.client.submit(fn, x, key=f"motionfusion-{i}-{abs(hash(repr(x))) % 10**12}", pure=False): i
                for i, x in enumerate(items)}
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                yield i, fut.result(), None
            except Exception as e:  # noqa: BLE001 - KilledWorker, a task's exception …
                yield i, None, e


@contextlib.contextmanager
def executor(spec: str | SchedulerSpec | None):
    """Context manager yielding an executor with ``map_unordered(fn, items)`` → ``(index, result, error)``.

    Parameters
    ----------
    spec : str, SchedulerSpec, distributed.Client or None
        See the module docstring; a running ``Client`` is used as it is (and left open), so
        several jobs can share one cluster.
    """
    if hasattr(spec, "submit") and hasattr(spec, "scheduler_info"):  # a running distributed.Client: reuse it
        yield _Dask(spec)
        return
    spec = spec if isinstance(spec, SchedulerSpec) else parse_scheduler(spec)
    if spec.kind == "process":
        yield _InProcess()
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("--scheduler needs Dask: pip install 'motionfusion[cluster]'") from None
    if spec.kind == "local":
        with LocalCluster(n_workers=spec.workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=40) as cluster, Client(cluster) as client:
            yield _Dask(client)
    else:
        try:
            client = Client(spec.address, timeout=10)
        except OSError as e:
            raise ParameterError(f"--scheduler {spec.address}: cannot reach the scheduler ({e})") from None
        with client:
            yield _Dask(client)
