"""BIDS motion (``*_motion.tsv`` + ``*_channels.tsv`` + ``*_motion.json``): IMU streams and markers.

BIDS motion (Jeung et al. 2024, the motion extension of the Brain Imaging Data Structure) is the
format in which open IMU and optical-mocap data sets are published. One recording of one tracking
system is three files with a common stem::

    sub-01_task-walk_tracksys-imu_motion.tsv      samples, one column per channel (tab-separated,
                                                   no header by the standard; a header row that
                                                   repeats the channel names is accepted), n/a = NaN
    sub-01_task-walk_tracksys-imu_channels.tsv     one row per column: name, type (ACC, ANGVEL,
                                                   MAGN, POS, ORNT, LATENCY, …), units, tracked_point,
                                                   component (x, y, z, quat_w …)
    sub-01_task-walk_tracksys-imu_motion.json      sidecar: SamplingFrequency [Hz], …

:func:`read_bids_motion` reads such a recording: accelerometer / gyroscope / magnetometer /
orientation channels become an :class:`~motionfusion.sensors.imu.ImuStream` (one sensor per
tracked point), position channels become :class:`~motionfusion.io.c3d.MarkerData` (the type
the C3D reader returns), a ``LATENCY`` channel (seconds) becomes the stream's ``t``.

Real-world metadata is checked against the data
------------------------------------------------
Published files are not always right about themselves (``../shared/data/README.md`` §7): the
Kiel sample declares ``m/s^2`` and ``m`` but holds g and mm, and its ``ANGVEL`` and ``MAGN``
columns are copies of the ``ACC`` columns. The reader therefore

* **detects the unit from the data** — accelerometers: the median ‖a‖ is ≈ 1 in g and ≈ 9.8 in
  m/s²; gyroscopes: peaks above 35 (2000 °/s in rad/s) mean °/s; magnetometers: the median ‖B‖
  of the Earth's field (25–65 µT) tells T, G, mT, nT, µT apart; positions: the median spread
  of the markers per frame must be a plausible lab size (0.3–15 m) — and warns
  (:class:`UnitMismatchWarning`) when the data contradicts the metadata, using the detected unit;
  an explicit ``units={"ACC": "g", "POS": "mm"}`` (CLI ``--units ACC=g,POS=mm``) overrides both;
* **drops duplicated channel groups** — a (tracked point, type) group whose samples equal those
  of an earlier group exactly is an export fault, not a second sensor; it is dropped with a
  :class:`DuplicateChannelsWarning` (so the Kiel file reads as accelerometers only).

Errors are :class:`~motionfusion.errors.FormatError` naming the file, the line and the column.

Examples
--------
>>> import tempfile, json, pathlib, warnings
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "x_channels.tsv").write_text("name\\ttype\\tunits\\ttracked_point\\tcomponent\\n"
...     "w_ACC_x\\tACC\\tm/s^2\\twrist\\tx\\nw_ACC_y\\tACC\\tm/s^2\\twrist\\ty\\nw_ACC_z\\tACC\\tm/s^2\\twrist\\tz\\n")
>>> _ = (d / "x_motion.json").write_text(json.dumps({"SamplingFrequency": 100}))
>>> _ = (d / "x_motion.tsv").write_text("0.0\\t0.1\\t9.8\\n0.1\\tn/a\\t9.7\\n")
>>> rec = read_bids_motion(d / "x_motion.tsv")
>>> rec.imu.names, rec.imu.rate, rec.imu.acc.shape, bool(np.isnan(rec.imu.acc[1, 0, 1]))
(['wrist'], 100.0, (2, 1, 3), True)
"""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..sensors.imu import ImuStream
from ._text import read_text
from .c3d import MarkerData

__all__ = ["BidsMotion", "read_bids_motion", "read_bids_imu", "read_bids_markers", "bids_paths",
           "is_bids_motion", "parse_units", "detect_unit", "UnitMismatchWarning", "DuplicateChannelsWarning",
           "UNIT_FACTORS"]

G0 = 9.80665

#: unit spelling → factor to the package's SI unit, per channel type
UNIT_FACTORS = {
    "ACC": {"m/s^2": 1.0, "m/s2": 1.0, "ms^-2": 1.0, "m s^-2": 1.0, "g": G0, "mg": G0 * 1e-3},
    "ANGVEL": {"rad/s": 1.0, "deg/s": np.pi / 180, "°/s": np.pi / 180, "dps": np.pi / 180},
    "MAGN": {"ut": 1.0, "µt": 1.0, "uT": 1.0, "t": 1e6, "mt": 1e3, "nt": 1e-3, "g": 100.0, "gauss": 100.0,
             "mg": 0.1, "mgauss": 0.1},
    "POS": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "dm": 0.1},
}
_FIELD = {"ACC": "acc", "ANGVEL": "gyr", "MAGN": "mag", "POS": "pos"}
_COMP = {"x": 0, "y": 1, "z": 2}
_QCOMP = {"quat_w": 0, "quat_x": 1, "quat_y": 2, "quat_z": 3, "w": 0}


class UnitMismatchWarning(UserWarning):
    """The data contradicts the unit the metadata declares; the detected unit is used."""


class DuplicateChannelsWarning(UserWarning):
    """A channel group repeats another group's samples exactly and was dropped."""


@dataclass
class BidsMotion:
    """One BIDS motion recording: its IMU stream and/or markers, channels and sidecar."""

    imu: ImuStream | None
    markers: MarkerData | None
    rate: float
    channels: list  # rows of *_channels.tsv (dicts), in column order
    sidecar: dict
    units: dict  # channel type → unit used
    dropped: list = field(default_factory=list)  # "tracked_point TYPE" groups dropped as duplicates
    meta: dict = field(default_factory=dict)


def bids_paths(path) -> tuple[Path, Path, Path]:
    """The (``_motion.tsv``, ``_channels.tsv``, ``_motion.json``) triple for any of the three or their stem."""
    p = Path(path)
    name = p.name
    for suf in ("_motion.tsv", "_channels.tsv", "_motion.json", "_motion.tsv.gz"):
        if name.endswith(suf):
            base = name[: -len(suf)]
            break
    else:
        base = name
    d = p.parent
    return d / f"{base}_motion.tsv", d / f"{base}_channels.tsv", d / f"{base}_motion.json"


def is_bids_motion(path) -> bool:
    """True if ``path`` names one file of a BIDS motion triple whose channels file exists."""
    n = Path(path).name
    if not (n.endswith("_motion.tsv") or n.endswith("_channels.tsv") or n.endswith("_motion.json")):
        return False
    return bids_paths(path)[1].is_file()


def parse_units(spec) -> dict:
    """``"ACC=g,POS=mm"`` (or a dict) → ``{"ACC": "g", "POS": "mm"}``, checked against :data:`UNIT_FACTORS`.

    Examples
    --------
    >>> parse_units("ACC=g, POS=mm")
    {'ACC': 'g', 'POS': 'mm'}
    """
    if not spec:
        return {}
    if isinstance(spec, dict):
        items = list(spec.items())
    else:
        items = []
        for part in str(spec).split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise ParameterError(f"--units: expected TYPE=UNIT pairs such as ACC=g,POS=mm, got {part!r}")
            k, v = part.split("=", 1)
            items.append((k.strip(), v.strip()))
    out = {}
    for k, v in items:
        k = k.upper()
        if k not in UNIT_FACTORS:
            raise ParameterError(f"--units: unknown channel type {k!r}; expected one of {', '.join(UNIT_FACTORS)}")
        if _factor(k, v) is None:
            raise ParameterError(f"--units: unknown unit {v!r} for {k}; expected one of {', '.join(UNIT_FACTORS[k])}")
        out[k] = v
    return out


def _factor(kind: str, unit: str):
    table = UNIT_FACTORS.get(kind, {})
    u = str(unit).strip()
    if u in table:
        return table[u]
    low = {k.lower(): v for k, v in table.items()}
    return low.get(u.lower())


def detect_unit(kind: str, values: np.ndarray) -> str | None:
    """The unit the samples of one channel type are evidently in, or None if the data cannot tell.

    ``values``: (samples, groups, 3) for ACC/ANGVEL/MAGN/POS. See the module docstring for the rules.

    Examples
    --------
    >>> detect_unit("ACC", np.array([[[0.0, 0.02, 1.01]]]))
    'g'
    >>> detect_unit("ACC", np.array([[[0.1, 0.2, 9.78]]]))
    'm/s^2'
    """
    v = np.asarray(values, dtype=float)
    if not np.isfinite(v).any():
        return None
    norm = np.linalg.norm(v, axis=-1)
    if kind == "ACC":
        med = float(np.nanmedian(norm))
        if 0.5 <= med <= 2.0:
            return "g"
        if 5.0 <= med <= 20.0:
            return "m/s^2"
        if 500 <= med <= 2000:
            return "mg"
        return None
    if kind == "ANGVEL":
        peak = float(np.nanmax(np.abs(v)))
        return "deg/s" if peak > 35.0 else None  # rad/s and slow deg/s cannot be told apart below
    if kind == "MAGN":
        med = float(np.nanmedian(norm))
        for unit, lo, hi in (("uT", 10, 150), ("T", 1e-5, 1.5e-4), ("gauss", 0.1, 1.5), ("mT", 0.01, 0.15),
                             ("nT", 1e4, 1.5e5)):
            if lo <= med <= hi:
                return unit
        return None
    if kind == "POS":
        ext = np.nanmax(v, axis=1) - np.nanmin(v, axis=1)  # (samples, 3) spread of all markers per frame
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            spread = float(np.nanmedian(np.nanmax(ext, axis=1)))
        if not np.isfinite(spread) or spread == 0:
            return None
        for unit in ("m", "mm", "cm"):  # mm before cm: mocap systems write mm
            if 0.3 <= spread * UNIT_FACTORS["POS"][unit] <= 15.0:
                return unit
        return None
    return None


def _read_channels(path: Path) -> list[dict]:
    text = read_text(path)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise FormatError(path, "empty channels file; expected a header 'name\\ttype\\tunits …'", 1)
    head = [h.strip() for h in lines[0].split("\t")]
    for col in ("name", "type", "units"):
        if col not in head:
            raise FormatError(path, f"no column {col!r} in the header (columns: {', '.join(head)})", 1)
    rows = []
    for i, ln in enumerate(lines[1:], 2):
        cells = [c.strip() for c in ln.split("\t")]
        if len(cells) != len(head):
            raise FormatError(path, f"{len(cells)} fields, the header has {len(head)}", i)
        r = dict(zip(head, cells))
        r["type"] = r["type"].upper()
        r["_line"] = i
        rows.append(r)
    if not rows:
        raise FormatError(path, "no channels listed", 2)
    return rows


def _read_samples(path: Path, names: list[str]) -> np.ndarray:
    text = read_text(path)
    lines = text.splitlines()
    start = 0
    while start < len(lines) and not lines[start].strip():
        start += 1
    if start < len(lines):
        first = [c.strip() for c in lines[start].split("\t")]
        if first == names:
            start += 1  # a header row that repeats the channel names (not in the standard, but common)
        elif first and first[0] == names[0]:
            raise FormatError(path, "header row does not match the channel names of the channels file", start + 1)
    ncol = len(names)
    rows = []
    for i in range(start, len(lines)):
        ln = lines[i]
        if not ln.strip():
            continue
        cells = ln.split("\t")
        if len(cells) != ncol:
            raise FormatError(path, f"{len(cells)} columns, the channels file lists {ncol}", i + 1)
        try:
            rows.append([float(c) if c.strip() not in ("n/a", "") else np.nan for c in cells])
        except ValueError:
            for j, c in enumerate(cells):
                try:
                    if c.strip() not in ("n/a", ""):
                        float(c)
                except ValueError:
                    raise FormatError(path, f"column {j + 1} ({names[j]}): expected a number or n/a, got {c.strip()!r}",
                                      i + 1) from None
    if not rows:
        raise FormatError(path, "no samples")
    a = np.asarray(rows, dtype=float)
    if np.isinf(a).any():
        r, c = np.argwhere(np.isinf(a))[0]
        raise FormatError(path, f"column {c + 1} ({names[c]}): infinite value (use n/a for missing samples)",
                          start + 1 + int(r))
    return a


def read_bids_motion(path, *, units=None, drop_duplicates: bool = True, rate: float | None = None) -> BidsMotion:
    """Read one BIDS motion recording.

    Parameters
    ----------
    path : str or Path
        Any of the ``*_motion.tsv``, ``*_channels.tsv``, ``*_motion.json`` files (or their stem).
    units : dict or str, optional
        Explicit units per channel type (``{"ACC": "g"}`` or ``"ACC=g,POS=mm"``); they override the
        metadata and the detection from the data.
    drop_duplicates : bool
        Drop channel groups that repeat an earlier group exactly (with a warning).
    rate : float, optional
        Sampling rate in Hz if the sidecar and channels file do not give one.

    Returns
    -------
    BidsMotion
        ``imu`` (ImuStream, SI units, one sensor per tracked point; None without IMU channels),
        ``markers`` (MarkerData in metres; None without POS channels), ``rate``, ``units``,
        ``dropped``.
    """
    tsv, chan, js = bids_paths(path)
    for p in (tsv, chan):
        if not p.is_file():
            raise FormatError(p, "no such file (a BIDS motion recording needs *_motion.tsv and *_channels.tsv)")
    override = parse_units(units)
    channels = _read_channels(chan)
    sidecar = {}
    if js.is_file():
        try:
            sidecar = json.loads(read_text(js))
        except json.JSONDecodeError as e:
            raise FormatError(js, f"not JSON ({e.msg})", e.lineno) from None
        if not isinstance(sidecar, dict):
            raise FormatError(js, f"expected a JSON object (BIDS sidecar) with \"SamplingFrequency\", "
                                  f"got a {type(sidecar).__name__}")
    where = "rate"
    if rate is None:
        where, rate = "SamplingFrequency", sidecar.get("SamplingFrequency")
        if rate in (None, "n/a"):
            sf = {r.get("sampling_frequency") for r in channels} - {None, "n/a", ""}
            where, rate = "sampling_frequency (channels file)", (next(iter(sf)) if len(sf) == 1 else None)
    if rate is None:
        raise FormatError(js, "no SamplingFrequency (sidecar) or sampling_frequency (channels file); pass rate=")
    raw = rate
    try:
        rate = float(rate)
    except (TypeError, ValueError):
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        if where == "rate":
            raise ParameterError(f"rate: expected a sampling rate > 0 Hz, got {raw!r}")
        raise FormatError(js, f"{where}: expected a sampling rate > 0 Hz, got {raw!r}")
    names = [r["name"] for r in channels]
    data = _read_samples(tsv, names)

    # group columns by (type, tracked point)
    groups: dict = {}
    t = None
    for j, r in enumerate(channels):
        kind = r["type"]
        if kind == "LATENCY":
            f = {"s": 1.0, "ms": 1e-3}.get(r["units"].lower())
            if f is None:
                raise FormatError(chan, f"LATENCY channel {r['name']!r}: unit {r['units']!r}; expected s or ms", r["_line"])
            t = data[:, j] * f
            continue
        if kind not in _FIELD and kind != "ORNT":
            continue
        tp = r.get("tracked_point") or r["name"].rsplit("_", 2)[0]
        comp = (r.get("component") or "").lower()
        idx = _QCOMP.get(comp) if kind == "ORNT" else _COMP.get(comp)
        if idx is None:
            if kind == "ORNT":
                continue  # Euler-angle orientations are not read (no convention to rely on)
            raise FormatError(chan, f"channel {r['name']!r}: component {comp!r}; expected x, y or z", r["_line"])
        g = groups.setdefault((kind, tp), {"cols": {}, "units": r["units"], "line": r["_line"]})
        g["cols"][idx] = j

    dropped = []
    if drop_duplicates:
        seen = []
        for key in list(groups):
            g = groups[key]
            arr = data[:, [g["cols"][k] for k in sorted(g["cols"])]]
            dup = next((k2 for k2, a2 in seen if a2.shape == arr.shape and np.array_equal(a2, arr, equal_nan=True)), None)
            if dup is not None:
                dropped.append(f"{key[1]} {key[0]} (= {dup[1]} {dup[0]})")
                del groups[key]
            else:
                seen.append((key, arr))
        if dropped:
            warnings.warn(f"{tsv}: {len(dropped)} channel groups repeat other groups' samples exactly (export fault) "
                          f"and were dropped: {', '.join(dropped[:6])}" + (" …" if len(dropped) > 6 else ""),
                          DuplicateChannelsWarning, stacklevel=2)

    used_units = {}
    kinds = sorted({k for k, _ in groups})
    stacked = {}
    for kind in kinds:
        keys = [k for k in groups if k[0] == kind]
        width = 4 if kind == "ORNT" else 3
        arr = np.full((data.shape[0], len(keys), width), np.nan)
        for i, k in enumerate(keys):
            for c, j in groups[k]["cols"].items():
                arr[:, i, c] = data[:, j]
        declared = {groups[k]["units"] for k in keys}
        if kind != "ORNT":
            decl = next(iter(declared)) if len(declared) == 1 else None
            if kind in override:
                unit = override[kind]
            else:
                det = detect_unit(kind, arr)
                unit = decl
                if decl is None or _factor(kind, decl) is None:
                    if det is None:
                        raise FormatError(chan, f"{kind} channels: unit(s) {sorted(declared)} unknown and not "
                                                f"detectable from the data; pass units={{'{kind}': …}} (--units)")
                    unit = det
                elif det is not None and abs(_factor(kind, det) - _factor(kind, decl)) > 1e-12 * _factor(kind, decl):
                    warnings.warn(f"{tsv}: {kind} channels are declared in {decl!r} but the data are evidently in "
                                  f"{det!r}; reading them as {det!r} (override with --units {kind}=UNIT)",
                                  UnitMismatchWarning, stacklevel=2)
                    unit = det
            arr = arr * _factor(kind, unit)
            used_units[kind] = unit
        stacked[kind] = (keys, arr)

    imu = None
    imu_kinds = [k for k in ("ACC", "ANGVEL", "MAGN", "ORNT") if k in stacked]
    if imu_kinds:
        order = []
        for k in imu_kinds:
            for key in stacked[k][0]:
                if key[1] not in order:
                    order.append(key[1])
        kw = {}
        for k in imu_kinds:
            keys, arr = stacked[k]
            full = np.full((data.shape[0], len(order), arr.shape[2]), np.nan)
            for i, key in enumerate(keys):
                full[:, order.index(key[1])] = arr[:, i]
            kw[{"ORNT": "q"}.get(k, _FIELD.get(k))] = full
        if t is not None and not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            warnings.warn(f"{tsv}: LATENCY time stamps are not strictly increasing; ignored", UserWarning, stacklevel=2)
            t = None
        imu = ImuStream(names=order, rate=rate, frame="sensor" if "q" not in kw else "ENU", t=t,
                        meta={"source": str(tsv), "format": "bids-motion", "units_used": dict(used_units),
                              "dropped_duplicate_groups": list(dropped)}, **kw)
    markers = None
    if "POS" in stacked:
        keys, arr = stacked["POS"]
        markers = MarkerData(labels=[k[1] for k in keys], positions=arr, rate=rate,
                             meta={"source": str(tsv), "format": "bids-motion",
                                   "units_in_file": used_units.get("POS"), "t": t})
    if imu is None and markers is None:
        raise FormatError(chan, "no ACC, ANGVEL, MAGN, ORNT or POS channels to read")
    return BidsMotion(imu=imu, markers=markers, rate=rate, channels=channels, sidecar=sidecar, units=used_units,
                      dropped=dropped, meta={"source": str(tsv), "samples": int(data.shape[0])})


def read_bids_imu(path, **kw) -> ImuStream:
    """The IMU stream of a BIDS motion recording (see :func:`read_bids_motion`)."""
    rec = read_bids_motion(path, **kw)
    if rec.imu is None:
        raise FormatError(bids_paths(path)[1], "no IMU channels (ACC, ANGVEL, MAGN, ORNT) in this recording")
    return rec.imu


def read_bids_markers(path, **kw) -> MarkerData:
    """The marker trajectories (metres) of a BIDS motion recording (see :func:`read_bids_motion`)."""
    rec = read_bids_motion(path, **kw)
    if rec.markers is None:
        raise FormatError(bids_paths(path)[1], "no POS channels in this recording")
    return rec.markers
