"""TRACK.h5: the tracker's output as group ``/tracking`` of the project container.

Layout (root ``format_version`` as in :mod:`motionfusion.io.hdf5`)::

    /tracking   attrs: tracking_format (1), rate [Hz], mode, phi (R,), labels (JSON), winners (JSON),
                       part_names (JSON), meta (JSON: camera pose, database size …)
        channels         (N, C)    pose channels of body.skeleton(phi) [rad, m]; NaN = failed frame
        joints           (N, B, 3) joint positions [m]
        energy           (N,)      eq. 6.3 of the winner [m]; energy_previous, energy_database (N,)
        winner           (N,) int8 index into ``winners`` ("none", "previous", "database")
        visibility       (N, 5)    fraction of each body part's vertices visible (eq. 6.2)
        extrema_labels   (N, E) int8  index into ``labels``; −1 unlabelled, −2 empty slot
        extrema_uv       (N, E, 2) pixel coordinates (u, v) [px]
        extrema_xyz      (N, E, 3) world points [m]
        seconds          (N,)      processing time per frame [s]
        failed, lost     (N,) bool
        db_index         (N,)      database pose of the lookup (−1 none)
        channel_names (C,), bone_names (B,) str
    /motion     the tracked channels as a motion on the body skeleton (readable by every motion verb)

Examples
--------
>>> import numpy as np, tempfile, os
>>> from motionfusion.body import load
>>> from motionfusion.tracking.tracker import TrackResult
>>> from motionfusion.tracking.io import write_track, read_track
>>> b = load()
>>> N, C, B = 2, b.n_channels, b.n_bones
>>> r = TrackResult(np.zeros((N, C)), np.zeros((N, B, 3)), np.zeros(N), np.zeros(N), np.zeros(N),
...                 np.ones(N, np.int8), np.ones((N, 5)), np.zeros((N, 5), np.int8), np.zeros((N, 5, 2)),
...                 np.zeros((N, 5, 3)), np.zeros(N), np.zeros(N, bool), np.zeros(N, bool), np.zeros(N, np.int64),
...                 b.channel_names, b.bone_names, np.zeros(13), 30.0)
>>> p = os.path.join(tempfile.mkdtemp(), "t.h5")
>>> write_track(p, r, body=b)
>>> read_track(p).channels.shape
(2, 96)
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import FormatError
from .extrema import LABELS
from .tracker import WINNERS, TrackResult

__all__ = ["write_track", "read_track", "TRACKING_FORMAT"]

TRACKING_FORMAT = 1
_ARRAYS = {"channels": "rad, m", "joints": "m", "energy": "m", "energy_previous": "m", "energy_database": "m",
           "winner": "index", "visibility": "fraction", "extrema_labels": "index", "extrema_uv": "px",
           "extrema_xyz": "m", "seconds": "s", "failed": "bool", "lost": "bool", "db_index": "index"}


def write_track(path, result: TrackResult, *, body=None, force: bool = False, sources=()) -> None:
    """Write a :class:`TrackResult` (atomic; ``body`` also writes ``/motion``).

    Parameters
    ----------
    path : path
        The TRACK.h5 file to write (layout in the module notes).
    result : TrackResult
    body : BodyModel, optional, keyword-only
        With it the tracked channels are also written as ``/motion`` on ``body.skeleton(phi)``.
    force, sources : keyword-only
        Replace an existing file; the source files to record (:func:`motionfusion.io.hdf5.create`).

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> N, z = 2, np.zeros(2)
    >>> r = TrackResult(np.zeros((N, 6)), np.zeros((N, 1, 3)), z, z, z, np.array([2, 1], np.int8), np.ones((N, 5)),
    ...                 np.zeros((N, 5), np.int8), np.zeros((N, 5, 2)), np.zeros((N, 5, 3)), z, z > 1, z > 1,
    ...                 z.astype(int), ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"], ["root"],
    ...                 np.zeros(13), 30.0)
    >>> tmp = tempfile.TemporaryDirectory()
    >>> write_track(os.path.join(tmp.name, "track.h5"), r)
    >>> back = read_track(os.path.join(tmp.name, "track.h5"))
    >>> back.n_frames, back.rate, back.winner.tolist(), back.channel_names == r.channel_names
    (2, 30.0, [2, 1], True)
    >>> tmp.cleanup()
    """
    from ..body.model import PART_NAMES
    from ..io import hdf5

    with hdf5.create(path, force=force, sources=list(sources)) as f:
        g = f.create_group("tracking")
        g.attrs["tracking_format"] = TRACKING_FORMAT
        g.attrs["rate"] = float(result.rate)
        g.attrs["mode"] = result.mode
        g.attrs["phi"] = np.asarray(result.phi, float)
        g.attrs["labels"] = json.dumps(list(LABELS))
        g.attrs["winners"] = json.dumps(list(WINNERS))
        g.attrs["part_names"] = json.dumps(list(PART_NAMES))
        g.attrs["meta"] = hdf5.dumps_json(result.meta)
        for k, u in _ARRAYS.items():
            g.create_dataset(k, data=np.asarray(getattr(result, k)), compression="gzip",
                             compression_opts=4).attrs["units"] = u
        g.create_dataset("channel_names", data=np.array(result.channel_names, dtype=object), dtype=hdf5.STRING_DTYPE)
        g.create_dataset("bone_names", data=np.array(result.bone_names, dtype=object), dtype=hdf5.STRING_DTYPE)
        if body is not None:
            from ..motion import Motion

            m = Motion(body.skeleton(result.phi), np.asarray(result.channels, float), float(result.rate),
                       name="tracked", meta={"tracker": "motionfusion.tracking", "mode": result.mode})
            hdf5.write_motion_group(f, m)


def read_track(path) -> TrackResult:
    """Read TRACK.h5 (see the module notes).

    Parameters
    ----------
    path : path
        A file written by :func:`write_track`.

    Returns
    -------
    result : TrackResult

    Raises
    ------
    FormatError
        No ``/tracking`` group, another ``tracking_format``, or missing datasets.

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.errors import FormatError
    >>> from motionfusion.io import hdf5
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "other.h5")
    >>> with hdf5.create(p) as f:
    ...     _ = f.create_group("motion")
    >>> try:
    ...     read_track(p)
    ... except FormatError as err:
    ...     print("tracking" in str(err))
    True
    >>> tmp.cleanup()
    """
    from ..io import hdf5

    with hdf5.open_checked(path, "tracking") as f:
        g = f["tracking"]
        v = int(g.attrs.get("tracking_format", 0))
        if v != TRACKING_FORMAT:
            raise FormatError(path, f"/tracking has tracking_format {v}; this motionfusion reads {TRACKING_FORMAT}")
        missing = [k for k in _ARRAYS if k not in g]
        if missing:
            raise FormatError(path, f"/tracking lacks {', '.join(missing)}")
        arrays = {k: g[k][()] for k in _ARRAYS}
        return TrackResult(**arrays, channel_names=hdf5.read_strings(g["channel_names"]),
                           bone_names=hdf5.read_strings(g["bone_names"]), phi=np.asarray(g.attrs["phi"], float),
                           rate=float(g.attrs["rate"]), mode=str(g.attrs.get("mode", "fusion")),
                           meta=json.loads(g.attrs.get("meta", "{}")))
