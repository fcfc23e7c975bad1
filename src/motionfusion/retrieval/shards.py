"""Sharded retrieval databases: a folder of database files searched shard by shard, exactly.

A library too large for one file (or one machine) becomes a folder::

    DB_DIR/shards.json       {"format": "motionfusion-sharded-database", "version": 1,
                              "shards": [{"file": "shard-00000.h5", "clips": …, "frames": …}, …]}
    DB_DIR/shard-00000.h5    an ordinary database (:mod:`.database`) of a contiguous slice of
    DB_DIR/shard-00001.h5    the clip list, in the list's order

:func:`build_sharded_database` builds every shard on its own worker (``--scheduler``), so no
process ever holds more than one shard's clips. :class:`ShardedDatabase` reads such a folder with
the interface of :class:`~.database.Database` (global clip and frame indices), and
:func:`~.search.distance_function` computes Δ of each shard on a worker and concatenates them.

**Exactly the single-file result.** Δ is computed per clip (the search restarts at every clip,
:mod:`.search`), and the match selection (:func:`~.dtw.find_matches`) keeps exclusion zones and
covered frames inside a clip — so the matches of a clip do not depend on the other clips, and
concatenating the shards' Δ in clip-list order gives the very array the single file gives. With
the noise model, each clip's noise is drawn from a generator seeded by the seed and the clip's
index in the whole list (:func:`~.database.build_database`'s ``clip_offset``), so shards and the
single file draw the same noise.

Examples
--------
>>> shard_slices(10, 4)
[(0, 4), (4, 8), (8, 10)]
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from .database import Clip, Database

__all__ = ["SHARDS_NAME", "shard_slices", "build_sharded_database", "ShardedDatabase", "open_database",
           "is_sharded"]

SHARDS_NAME = "shards.json"


def shard_slices(n: int, size: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` slices of ``n`` clips, ``size`` per shard.

    Parameters
    ----------
    n : int
        Number of clips.
    size : int
        Clips per shard (≥ 1); the last shard may hold fewer.

    Returns
    -------
    slices : list of (int, int)
        ``(start, stop)`` clip indices of every shard (stop exclusive), in order.

    Raises
    ------
    ParameterError
        ``size`` < 1.

    Examples
    --------
    >>> shard_slices(5, 2), shard_slices(2, 64)
    ([(0, 2), (2, 4), (4, 5)], [(0, 2)])
    """
    if size < 1:
        raise ParameterError(f"shard size must be at least one clip, got {size}")
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def _build_one(job: dict) -> dict:
    """Worker: build one shard file; returns its clip and frame counts."""
    from .database import build_database

    import resource

    out = build_database(job["rows"], job["out"], job["label_column"], progress=False, **job["kwargs"])
    with Database(out) as db:
        return {"file": Path(out).name, "clips": len(db.clips), "frames": db.n_frames,
                "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)}


def build_sharded_database(rows: list[dict], out_dir, label_column: str, *, shard_clips: int = 64,
                           scheduler=None, force: bool = False, progress=False, **kwargs) -> Path:
    """Build a sharded database in ``out_dir`` (see the module docstring).

    Parameters
    ----------
    rows : list of dict
        Clip-list rows (:func:`~.database.read_clip_list`).
    out_dir : path
        A new folder (or an existing sharded database with ``force``).
    label_column : str
        The row key holding each clip's label.
    shard_clips : int, keyword-only
        Clips per shard (default 64).
    scheduler : str, optional, keyword-only
        ``None`` (this process), ``local[:N]`` or ``tcp://HOST:PORT`` (:mod:`motionfusion.batch`).
    force : bool, keyword-only
        Replace an existing database folder's shards.
    progress : bool or callable, keyword-only
        Progress over the shards.
    **kwargs
        Passed to :func:`~.database.build_database` (``sensors``, ``rate``, ``smooth_hz``,
        ``noise``, ``seed``, ``sources``).

    Returns
    -------
    path : Path
        The folder (``shards.json`` is written last, once every shard is complete).

    Raises
    ------
    OutputExistsError
        The folder holds a sharded database and ``force`` is false.
    ParameterError
        The folder exists and is something else, no rows, or a shard failed.

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import read_clip_list
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[3:7]
    >>> tmp = tempfile.TemporaryDirectory()
    >>> out = build_sharded_database(rows, os.path.join(tmp.name, "db"), "thesis_class", shard_clips=3)
    >>> sorted(os.listdir(out)), is_sharded(out)
    (['shard-00000.h5', 'shard-00001.h5', 'shards.json'], True)
    >>> tmp.cleanup()
    """
    from ..batch.scheduler import executor
    from ..progress import track

    out_dir = Path(out_dir)
    if out_dir.exists() and not (out_dir / SHARDS_NAME).exists() and any(out_dir.iterdir()):
        raise ParameterError(f"{out_dir}: folder exists and is not a sharded database; choose a new folder")
    if (out_dir / SHARDS_NAME).exists() and not force:
        from ..io.atomic import OutputExistsError

        raise OutputExistsError(out_dir / SHARDS_NAME)
    if not rows:
        raise ParameterError("build_sharded_database: no clips")
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [{"rows": rows[a:b], "out": str(out_dir / f"shard-{k:05d}.h5"), "label_column": label_column,
             "kwargs": {**kwargs, "force": force, "clip_offset": a}} for k, (a, b) in
            enumerate(shard_slices(len(rows), shard_clips))]
    done = [None] * len(jobs)
    errors = []
    with executor(scheduler) as ex:
        for i, res, err in track(ex.map_unordered(_build_one, jobs), progress=progress, total=len(jobs),
                                 desc="building shards", unit="shard"):
            if err is not None:
                errors.append(f"{Path(jobs[i]['out']).name}: {err}")
            done[i] = res
    if errors:
        raise ParameterError("sharded database incomplete (shards.json not written): " + "; ".join(errors))
    meta = {"format": "motionfusion-sharded-database", "version": 1, "label_column": label_column,
            "shard_clips": shard_clips, "shards": done}
    tmp = out_dir / f".{SHARDS_NAME}.tmp"
    tmp.write_text(json.dumps(meta, indent=1))
    tmp.replace(out_dir / SHARDS_NAME)
    return out_dir


def is_sharded(path) -> bool:
    """True for a folder holding ``shards.json``.

    Parameters
    ----------
    path : path
        A database file or folder.

    Returns
    -------
    sharded : bool

    Examples
    --------
    >>> from motionfusion.retrieval.database import bundled_database
    >>> is_sharded(bundled_database())                 # a single file
    False
    """
    return (Path(path) / SHARDS_NAME).is_file()


class ShardedDatabase:
    """A sharded database folder with the interface of :class:`~.database.Database`.

    ``clips`` (global frame ranges), ``n_frames``, ``rate``, ``layout``, ``smooth_hz``,
    ``label_column``, ``feature_names``, ``sensor_names``, ``labels``, ``clip_of``,
    :meth:`features`, :meth:`iter_features`, :meth:`class_names`; and :meth:`shard_distance_functions`
    to compute Δ shard by shard on a scheduler.

    Parameters
    ----------
    path : path
        The folder written by :func:`build_sharded_database`.
    scheduler : str, optional, keyword-only
        Where searches compute the shards' Δ: ``None`` (this process), ``local[:N]`` or
        ``tcp://HOST:PORT``; one cluster serves all searches until :meth:`close`.

    Attributes
    ----------
    shards : list of Database
        The open shard files, in clip-list order.
    frame_offsets : list of int
        The first global frame of every shard.

    Raises
    ------
    FormatError
        No or a bad ``shards.json``, a missing shard, or shards built with other settings.

    Examples
    --------
    The same Δ as the single file of the same clips:

    >>> import os, tempfile
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import Database, bundled_database, read_clip_list
    >>> from motionfusion.retrieval.search import distance_function
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[3:7]   # bundled_database's
    >>> tmp = tempfile.TemporaryDirectory()
    >>> folder = build_sharded_database(rows, os.path.join(tmp.name, "db"), "thesis_class", shard_clips=3)
    >>> with ShardedDatabase(folder) as sdb, Database(bundled_database()) as db:
    ...     X = db.features("ghat", 290, 330)
    ...     same = np.array_equal(distance_function(sdb, X, "ghat")[0], distance_function(db, X, "ghat")[0])
    ...     print(len(sdb.shards), sdb.n_frames, sdb.clips[3].start, same)
    2 366 288 True
    >>> tmp.cleanup()
    """

    def __init__(self, path, *, scheduler=None):
        self.path = Path(path)
        f = self.path / SHARDS_NAME
        if not f.is_file():
            raise FormatError(self.path, f"not a sharded database (no {SHARDS_NAME})")
        try:
            meta = json.loads(f.read_text())
        except json.JSONDecodeError as e:
            raise FormatError(f, f"bad JSON: {e.msg}", line=e.lineno) from None
        if not isinstance(meta, dict) or meta.get("format") != "motionfusion-sharded-database":
            raise FormatError(f, "not a motionfusion sharded database index")
        shards = meta.get("shards")
        if (not isinstance(shards, list) or not shards
                or not all(isinstance(s, dict) and isinstance(s.get("file"), str) for s in shards)):
            raise FormatError(f, '"shards": expected a non-empty list of {"file": "shard-00000.h5", …}')
        self.scheduler = scheduler
        self.shard_paths = [self.path / s["file"] for s in shards]
        missing = [p for p in self.shard_paths if not p.is_file()]
        if missing:
            raise FormatError(self.path, f"shard {missing[0].name} is missing")
        self.shards = [Database(p) for p in self.shard_paths]
        d0 = self.shards[0]
        for d in self.shards[1:]:
            if (d.rate, d.layout, d.smooth_hz, d.feature_names) != (d0.rate, d0.layout, d0.smooth_hz, d0.feature_names):
                raise FormatError(d.path, "shard was built with other settings than the first shard")
        self.rate, self.layout, self.smooth_hz = d0.rate, d0.layout, d0.smooth_hz
        self.label_column, self.feature_names, self.sensor_names = d0.label_column, d0.feature_names, d0.sensor_names
        self.clips, self.frame_offsets = [], []
        pos = 0
        for d in self.shards:
            self.frame_offsets.append(pos)
            self.clips += [Clip(c.file, c.label, c.start + pos, c.stop + pos, c.extra) for c in d.clips]
            pos += d.n_frames
        self.n_frames = pos

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for d in self.shards:
            d.close()
        if getattr(self, "_ex_cm", None) is not None:  # the scheduler's cluster, started on first search
            self._ex_cm.__exit__(None, None, None)
            self._ex_cm = self._ex = None

    @property
    def labels(self) -> np.ndarray:
        """Per-frame labels of the whole document."""
        return np.concatenate([d.labels for d in self.shards])

    @property
    def clip_of(self) -> np.ndarray:
        """Per-frame global clip indices."""
        out, k = [], 0
        for d in self.shards:
            out.append(d.clip_of.astype(np.int64) + k)
            k += len(d.clips)
        return np.concatenate(out)

    def features(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Feature rows ``start:stop`` (global frames) of representation ``name``, across shards."""
        stop = self.n_frames if stop is None else stop
        parts = []
        for d, off in zip(self.shards, self.frame_offsets):
            a, b = max(start, off), min(stop, off + d.n_frames)
            if a < b:
                parts.append(d.features(name, a - off, b - off))
        return np.concatenate(parts) if parts else np.empty((0, 0), np.float32)

    def iter_features(self, name: str, *, chunk: int = 1 << 20):
        """Feature rows in consecutive chunks, shard by shard (a chunk never spans two shards)."""
        for d in self.shards:
            yield from d.iter_features(name, chunk=chunk)

    def class_names(self) -> list[str]:
        """The distinct clip labels, sorted."""
        return sorted({c.label for c in self.clips})

    def shard_distance_functions(self, X, feature: str, *, steps="thesis"):
        """Δ and start indices (global frames) of every shard, computed on the scheduler."""
        from ..batch.scheduler import executor

        jobs = [(str(p), np.asarray(X, dtype=np.float64), feature, steps) for p in self.shard_paths]
        out = [None] * len(jobs)
        if getattr(self, "_ex", None) is None:  # one cluster for all searches of this database
            self._ex_cm = executor(self.scheduler)
            self._ex = self._ex_cm.__enter__()
        for i, res, err in self._ex.map_unordered(_shard_delta, jobs):
            if err is not None:
                raise err
            out[i] = res
        deltas = [d for d, _ in out]
        starts = [s + (off if off else 0) for (_, s), off in zip(out, self.frame_offsets)]
        for s, d in zip(starts, deltas):
            s[~np.isfinite(d)] = -1
        return np.concatenate(deltas), np.concatenate(starts)


_OPEN: dict = {}  # shard databases a worker process keeps open between searches


def _shard_delta(job):
    """Worker: Δ and start indices of one shard (shard-local frames)."""
    import os

    from .search import distance_function

    path, X, feature, steps = job
    key = (path, os.stat(path).st_mtime_ns)
    db = _OPEN.get(key)
    if db is None:
        db = _OPEN[key] = Database(path)
    return distance_function(db, X, feature, steps=steps)


def open_database(path, *, scheduler=None):
    """A :class:`~.database.Database` for a file, a :class:`ShardedDatabase` for a shard folder.

    Parameters
    ----------
    path : path
        A database file or a sharded database folder.
    scheduler : str, optional, keyword-only
        Passed to :class:`ShardedDatabase` (ignored for a file).

    Returns
    -------
    db : Database or ShardedDatabase
        Open; use as a context manager or call ``close()``.

    Examples
    --------
    >>> from motionfusion.retrieval.database import bundled_database
    >>> with open_database(bundled_database()) as db:
    ...     type(db).__name__, db.n_frames
    ('Database', 366)
    """
    p = Path(path)
    if p.is_dir():
        return ShardedDatabase(p, scheduler=scheduler)
    return Database(p)
