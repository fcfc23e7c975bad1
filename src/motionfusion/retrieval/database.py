"""A motion database for cross-modal retrieval (thesis §3.3–3.4): one self-describing HDF5 file.

All clips are concatenated into one labelled document D (as in the thesis, no pre-segmentation
is assumed at query time). Layout inside the project's container (``io.hdf5``)::

    /database              attrs: layout (JSON of the sensor specs), rate [Hz], smooth_hz,
                                  label_column, features (JSON list), sources (JSON), noise
        clips/             one row per clip: file, label, start, stop (frames of D, stop
                           exclusive), rate_source, plus every extra CSV column as str
        labels   (L,)      str, the clip label of every frame
        clip_of  (L,)      int32, the clip index of every frame
        features/a     (L, 3S)  float32  v_a = a/C_a                (eq. 3.1)
        features/ahat  (L, 2S)  float32  pitch/roll from acc        (eq. 3.2–3.5)
        features/ghat  (L, 2S)  float32  pitch/roll from q          (eq. 3.6–3.9)

Writes are atomic (a temporary file renamed into place, so a crash leaves an older database
intact); :class:`Database` reads lazily — features are read in chunks during a search, so a
database larger than memory can be searched.
"""
from __future__ import annotations

import csv
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError, UnknownNameError
from ..features.inertial import FEATURES, compute
from ..io import hdf5
from ..io.formats import load_motion
from ..motion import Motion
from ..sensors.imu import ImuStream
from ..sensors.noise import NoiseModel
from ..sensors.virtual import DEFAULT_SMOOTH_HZ, simulate_imu  # 10 Hz: the one default of virtual sensors

DEFAULT_RATE = 50.0  # Hz: the thesis's Xsens sensors ran at 50 Hz (§3.3)


@dataclass
class Clip:
    """One source clip: where it came from and where it sits in the document.

    Parameters
    ----------
    file : str
        The clip's ``file`` entry of the clip list (as written there, relative to the CSV).
    label : str
        Its class label (the database's ``label_column``).
    start, stop : int
        Its frames ``start:stop`` of the document D (stop exclusive), at the database's rate.
    extra : dict of str to str
        The clip list's other columns, plus ``rate_source`` (the source rate in Hz).

    Examples
    --------
    >>> c = Clip("amc/x.amc", "GF", start=100, stop=160, extra={})
    >>> c.stop - c.start
    60
    """

    file: str
    label: str
    start: int
    stop: int
    extra: dict


def read_clip_list(csv_path, label_column: str) -> list[dict]:
    """Rows of a clip CSV: ``file`` (relative to the CSV), optional ``asf``, and ``label_column``.

    Parameters
    ----------
    csv_path : path
        The clip list. Columns ``file`` and ``label_column`` are required; ``asf`` (the ASF of an
        AMC clip) is optional; any other column is kept.
    label_column : str
        The column holding the class labels.

    Returns
    -------
    rows : list of dict
        One dict per row with the CSV's columns plus ``path`` (and ``asf_path`` where ``asf`` is
        given): the files resolved against the CSV's folder.

    Raises
    ------
    FormatError
        No such file, no rows, a missing column, or a listed file that does not exist
        (``path:line``). Clips with another actor's ASF give a ``UserWarning``.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")
    >>> len(rows), rows[0]["thesis_class"], rows[0]["path"].endswith(rows[0]["file"])
    (55, 'GF', True)
    """
    csv_path = Path(csv_path)
    if not csv_path.is_file():
        raise FormatError(csv_path, "no such file")
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise FormatError(csv_path, "no rows")
    for col in ("file", label_column):
        if col not in rows[0]:
            raise FormatError(csv_path, f"no column {col!r} (columns: {', '.join(rows[0])})", 1)
    base = csv_path.parent
    for i, r in enumerate(rows, 2):
        r["path"] = str(base / r["file"])
        if r.get("asf"):
            r["asf_path"] = str(base / r["asf"])
        if not Path(r["path"]).exists():
            raise FormatError(csv_path, f"file {r['file']!r} does not exist (relative to {base})", i)
    from ..io.formats import foreign_skeleton_warnings

    for msg in foreign_skeleton_warnings(rows):  # another actor's ASF: wrong bone lengths, silently
        warnings.warn(f"{csv_path}: {msg}", UserWarning, stacklevel=2)
    return rows


def clip_stream(motion: Motion, sensors, *, rate: float = DEFAULT_RATE, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
                noise: NoiseModel | None = None, rng=None, speed: float = 1.0,
                estimate_orientation: str | None = None, progress=False) -> ImuStream:
    """Virtual IMUs of a clip at the retrieval rate.

    ``speed`` re-times the motion physically (2 = twice as fast) by resampling the motion
    before the sensors are simulated (thesis §3.3.1). Smoothing happens at the source rate.
    ``estimate_orientation`` (e.g. ``"ours"``) replaces the exact virtual orientation by the
    estimate of that filter run on the (noisy) simulated acc/gyr/mag — what a real IMU reports.
    Only the up direction of q enters the features, so the ENU frame of the estimate and the
    mocap frame F_GO of the database (both z-up) are comparable.
    """
    src = motion
    if speed != 1.0:
        src = Motion(motion.skeleton, motion.channels, motion.rate * speed, motion.labels, motion.name,
                     dict(motion.meta)).resample(motion.rate)
    s = simulate_imu(src, sensors, smooth_hz=smooth_hz, noise=noise, rng=rng, progress=progress)
    if estimate_orientation:
        from ..sensors.orientation import orient_stream

        s = orient_stream(s, method=estimate_orientation)
    if abs(rate - src.rate) > 1e-9:
        s = s.resample(rate)
    return s


def stream_features(s: ImuStream, *, features=FEATURES) -> dict[str, np.ndarray]:
    """The retrieval features of an IMU stream (:func:`motionfusion.features.inertial.compute`).

    Parameters
    ----------
    s : ImuStream
        N samples of S sensors (virtual or real).
    features : sequence of str
        Names of the representations (default all: ``"a"``, ``"ahat"``, ``"ghat"``).

    Returns
    -------
    features : dict of str to ndarray
        ``{"a": (N, 3S) a/C_a (C_a = 20 m/s²), "ahat": (N, 2S), "ghat": (N, 2S)}``; pitch and
        roll in [−1, 1], NaN where the stream has NaN.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.formats import load_motion
    >>> row = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[5]
    >>> s = clip_stream(load_motion(row["path"], asf=row["asf_path"]), "thesis-ch3")   # 5 IMUs at 50 Hz
    >>> F = stream_features(s)
    >>> {k: v.shape for k, v in F.items()}
    {'a': (53, 15), 'ahat': (53, 10), 'ghat': (53, 10)}
    >>> g = np.linalg.norm(F["a"].reshape(53, 5, 3), axis=2).mean() * 20   # mean |a| ≈ gravity
    >>> bool(8 < g < 12)
    True
    """
    return {f: compute(s, f) for f in features}


def build_database(rows: list[dict], out, label_column: str, *, sensors="thesis-ch3", rate: float = DEFAULT_RATE,
                   smooth_hz: float | None = DEFAULT_SMOOTH_HZ, noise: NoiseModel | None = None, seed: int = 0,
                   force: bool = False, progress=False, sources=(), clip_offset: int = 0) -> Path:
    """Simulate sensors for every clip, compute all features and write the database file.

    Parameters
    ----------
    rows : list of dict
        Clip-list rows (:func:`read_clip_list`): ``path``, optional ``asf_path``, ``file`` and the
        label column; other columns are stored as clip extras.
    out : path
        The database file to write (HDF5, layout in the module docstring).
    label_column : str
        The row key holding each clip's label.
    sensors : str or list, keyword-only
        Sensor layout: a preset name of :mod:`motionfusion.sensors.layouts` (default
        ``"thesis-ch3"``, the thesis's five IMUs) or a list of sensor specs.
    rate : float, keyword-only
        Rate of the virtual sensors and the features in Hz (default 50).
    smooth_hz : float or None, keyword-only
        Low-pass cut-off of the virtual sensors in Hz (None: no smoothing).
    noise : NoiseModel, optional, keyword-only
        IMU noise added to the virtual sensors (default none).
    seed : int, keyword-only
        Seed of the noise (see below).
    force : bool, keyword-only
        Replace an existing ``out``.
    progress : bool or callable, keyword-only
        Progress over the clips' frames (:func:`motionfusion.progress.track`).
    sources : sequence of str, keyword-only
        Source files recorded in the container (default the clips' files).
    clip_offset : int, keyword-only
        Index of ``rows[0]`` in a larger clip list (for the noise seed).

    Returns
    -------
    path : Path
        ``out``.

    Raises
    ------
    OutputExistsError
        ``out`` exists and ``force`` is false (checked before any work).
    ParameterError
        No rows.

    Notes
    -----
    ``out`` is checked first (:func:`~motionfusion.io.atomic.check_new`: exists without
    ``force``, folder missing or read-only), before any clip is simulated. With a noise model,
    clip ``i`` draws its noise from ``default_rng([seed, clip_offset + i])``: a clip gets the same
    noise whatever else is in the database (a shard of a sharded database, :mod:`.shards`,
    passes its first clip's index in the whole list as ``clip_offset``).

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.datasets import bundled
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[4:6]
    >>> [(r["thesis_class"], r["n_frames"]) for r in rows]           # two clips at 120 Hz
    [('GF', '321'), ('EK', '128')]
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = build_database(rows, os.path.join(tmp.name, "db.h5"), "thesis_class")
    >>> with Database(path) as db:                                   # 50 Hz: 134 + 53 frames
    ...     [(c.label, c.start, c.stop) for c in db.clips], db.n_frames
    ([('GF', 0, 134), ('EK', 134, 187)], 187)
    >>> tmp.cleanup()
    """
    from ..io.atomic import check_new

    out = check_new([out], force=force)[0]
    feats = {f: [] for f in FEATURES}
    clips: list[Clip] = []
    pos = 0
    from ..progress import meter
    from ..sensors.virtual import FK_CHUNK

    bar = meter(progress=progress, total=0, desc="building database", unit="frame")  # frames, not clips:
    for r in rows:                                                                # one long clip moves too
        m = load_motion(r["path"], asf=r.get("asf_path"))
        bar.add_total(m.n_frames)
        base = bar.done

        def within(done, total, desc, base=base, n=m.n_frames):  # kinematics chunks of this clip
            bar.update(min(n, done * FK_CHUNK) - (bar.done - base))

        s = clip_stream(m, sensors, rate=rate, smooth_hz=smooth_hz, noise=noise,
                        rng=np.random.default_rng([seed, clip_offset + len(clips)]), progress=within if progress else False)
        bar.update(m.n_frames - (bar.done - base))
        for f, v in stream_features(s).items():
            feats[f].append(v.astype(np.float32))
        n = s.n_samples
        extra = {k: str(v) for k, v in r.items() if k not in ("path", "asf_path", "file", label_column)}
        extra["rate_source"] = str(m.rate)
        clips.append(Clip(r["file"], str(r[label_column]), pos, pos + n, extra))
        pos += n
    bar.close()
    if not clips:
        raise ParameterError("build_database: no clips")
    layout_desc = sensors if isinstance(sensors, str) else "custom"
    out = Path(out)
    with hdf5.create(out, force=force, sources=list(sources) or [c.file for c in clips]) as f:
        g = f.create_group("database")
        g.attrs["layout"] = layout_desc
        g.attrs["sensor_names"] = json.dumps(_sensor_names(rows, sensors))
        g.attrs["rate"] = rate
        g.attrs["smooth_hz"] = -1.0 if smooth_hz is None else float(smooth_hz)
        g.attrs["label_column"] = label_column
        g.attrs["features"] = json.dumps(list(FEATURES))
        g.attrs["noise"] = json.dumps(None if noise is None else {k: vars(getattr(noise, k)) for k in ("acc", "gyr", "mag")})
        c = g.create_group("clips")
        str_dt = hdf5._STR
        c.create_dataset("file", data=np.array([x.file for x in clips], dtype=object), dtype=str_dt)
        c.create_dataset("label", data=np.array([x.label for x in clips], dtype=object), dtype=str_dt)
        c.create_dataset("start", data=np.array([x.start for x in clips], dtype=np.int64))
        c.create_dataset("stop", data=np.array([x.stop for x in clips], dtype=np.int64))
        for k in clips[0].extra:
            c.create_dataset(k, data=np.array([x.extra.get(k, "") for x in clips], dtype=object), dtype=str_dt)
        lab = np.concatenate([np.full(x.stop - x.start, x.label, dtype=object) for x in clips])
        g.create_dataset("labels", data=lab, dtype=str_dt, compression="gzip")
        g.create_dataset("clip_of", data=np.concatenate([np.full(x.stop - x.start, i, np.int32)
                                                         for i, x in enumerate(clips)]), compression="gzip")
        fg = g.create_group("features")
        for k, parts in feats.items():
            d = fg.create_dataset(k, data=np.concatenate(parts), chunks=(min(pos, 65536), parts[0].shape[1]),
                                  compression="gzip", compression_opts=1)
            d.attrs["units"] = "1"
    return out


#: clips of the bundled excerpt in :func:`bundled_database`: GF (actors mm, tr), EK (bd, bk)
BUNDLED_EXAMPLE_CLIPS = (3, 4, 5, 6)


_EXAMPLE_DB: dict = {}  # bundled_database() without a path: one temporary file per process and settings


def bundled_database(out=None, *, clips=BUNDLED_EXAMPLE_CLIPS, label_column: str = "thesis_class",
                     force: bool = False, **kwargs) -> Path:
    """A small database of clips of the bundled HDM05 excerpt, for examples and quick checks.

    Parameters
    ----------
    out : path, optional
        The database file to write. Default: a temporary file, built on the first call and
        reused by later calls with the same settings in this process (removed at exit).
    clips : sequence of int, keyword-only
        Row indices into the bundled ``clips.csv`` (default: two ``GF`` and two ``EK`` clips,
        about 7 s at 50 Hz).
    label_column : str, keyword-only
        ``"thesis_class"`` (default) or ``"hdm05_class"``.
    force : bool, keyword-only
        Replace an existing ``out``.
    **kwargs
        Passed to :func:`build_database` (``sensors``, ``rate``, ``noise``, …).

    Returns
    -------
    path : Path
        ``out``.

    Examples
    --------
    >>> with Database(bundled_database()) as db:
    ...     [(c.label, c.start, c.stop) for c in db.clips]
    [('GF', 0, 101), ('GF', 101, 235), ('EK', 235, 288), ('EK', 288, 366)]
    """
    from ..datasets import bundled

    rows = read_clip_list(bundled("hdm05", "clips.csv"), label_column)
    if out is not None:
        return build_database([rows[i] for i in clips], out, label_column, force=force, **kwargs)
    key = repr((tuple(clips), label_column, sorted(kwargs.items())))
    path = _EXAMPLE_DB.get(key)
    if path is None or not path.is_file():
        import atexit
        import shutil
        import tempfile

        folder = tempfile.mkdtemp(prefix="motionfusion-example-")
        atexit.register(shutil.rmtree, folder, True)
        path = _EXAMPLE_DB[key] = build_database([rows[i] for i in clips], Path(folder) / "db.h5", label_column,
                                                 **kwargs)
    return path


def _sensor_names(rows, sensors):
    from ..sensors.layouts import PRESETS

    if isinstance(sensors, str) and sensors in PRESETS:
        return [n for n, *_ in PRESETS[sensors]]
    return []


class Database:
    """Lazy reader of a database file (use as a context manager or call :meth:`close`).

    Parameters
    ----------
    path : path
        A file written by :func:`build_database`.

    Attributes
    ----------
    path : Path
    rate : float
        Rate of the features in Hz.
    layout : str
        The sensor layout it was built with (a preset name, or ``"custom"``).
    smooth_hz : float or None
        Low-pass of the virtual sensors in Hz.
    label_column : str
    feature_names : list of str
        The stored representations (``"a"``, ``"ahat"``, ``"ghat"``).
    sensor_names : list of str
        The layout's sensors (empty for a custom layout).
    clips : list of Clip
        The clips in document order.
    n_frames : int
        L, frames of the document.
    labels : ndarray of str, shape (L,)
        Every frame's clip label (read on first use).
    clip_of : ndarray of int32, shape (L,)
        Every frame's clip index (read on first use).

    Raises
    ------
    FormatError
        Not a database file (or a newer format).

    Examples
    --------
    >>> with Database(bundled_database()) as db:   # 4 clips, 366 frames
    ...     print(db.rate, db.class_names(), db.features("ghat", 0, 10).shape, db.clip_of[[100, 101]])
    50.0 ['EK', 'GF'] (10, 10) [0 1]
    """

    def __init__(self, path):
        import h5py

        self.path = Path(path)
        with hdf5.open_checked(self.path, "database"):
            pass
        self._f = h5py.File(self.path, "r")
        g = self._f["database"]
        self._g = g
        self.rate = float(g.attrs["rate"])
        self.layout = str(g.attrs["layout"])
        sm = float(g.attrs["smooth_hz"])
        self.smooth_hz = None if sm < 0 else sm
        self.label_column = str(g.attrs["label_column"])
        self.feature_names = json.loads(g.attrs["features"])
        self.sensor_names = json.loads(g.attrs.get("sensor_names", "[]"))
        c = g["clips"]
        dec = lambda ds: [s.decode() if isinstance(s, bytes) else str(s) for s in ds[()]]  # noqa: E731
        self.clips = []
        extra_cols = [k for k in c.keys() if k not in ("file", "label", "start", "stop")]
        extra_vals = {k: dec(c[k]) for k in extra_cols}
        for i, (fl, lb, s, e) in enumerate(zip(dec(c["file"]), dec(c["label"]), c["start"][()], c["stop"][()])):
            self.clips.append(Clip(fl, lb, int(s), int(e), {k: extra_vals[k][i] for k in extra_cols}))
        self.n_frames = int(g["clip_of"].shape[0])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._f.close()

    @property
    def labels(self) -> np.ndarray:
        """Per-frame labels (read on first use)."""
        if not hasattr(self, "_labels"):
            self._labels = np.array([s.decode() if isinstance(s, bytes) else s for s in self._g["labels"][()]])
        return self._labels

    @property
    def clip_of(self) -> np.ndarray:
        """Per-frame clip indices (read on first use)."""
        if not hasattr(self, "_clip_of"):
            self._clip_of = self._g["clip_of"][()]
        return self._clip_of

    def features(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Feature rows ``start:stop`` of representation ``name`` (read from disk)."""
        if name not in self._g["features"]:
            raise UnknownNameError(f"{self.path}: no feature {name!r} (has {', '.join(self._g['features'])})")
        return self._g["features"][name][start:stop]

    def iter_features(self, name: str, *, chunk: int = 1 << 20):
        """Feature rows in consecutive chunks (for searching databases larger than memory)."""
        for s in range(0, self.n_frames, chunk):
            yield self.features(name, s, min(s + chunk, self.n_frames))

    def class_names(self) -> list[str]:
        """The distinct clip labels, sorted."""
        return sorted({c.label for c in self.clips})
