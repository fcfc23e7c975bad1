"""A plain CSV layout for one raw IMU log (phones, loggers, exports).

Layout
------
* Optional comment lines starting with ``#`` before the header.
* A **header line is required**, comma-separated, with these column names (any order)::

      time_s, acc_x, acc_y, acc_z, gyr_x, gyr_y, gyr_z[, mag_x, mag_y, mag_z]

  ``time_s`` in seconds (strictly increasing; gaps and jitter are allowed and are handled by
  :func:`~motionfusion.sensors.orientation.estimate_orientation`), ``acc_*`` in m/s² (specific
  force, +9.81 on the up axis at rest), ``gyr_*`` in rad/s, ``mag_*`` in µT. The three
  ``mag_*`` columns are optional but come together. Other columns are ignored (their names are
  kept in ``meta["ignored_columns"]``). Columns evidently in another unit (acc in g, gyr in
  °/s, time in ms) are rejected (see :func:`read_imu_csv`).
* One sample per line. An empty field or ``nan``/``NaN`` is a missing value (NaN); anything
  else that is not a number is an error.

Example::

    # phone log, sensor frame = device frame
    time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z
    0.000,0.12,0.03,9.79,0.001,-0.002,0.000,12.1,20.3,-38.0
    0.010,0.11,0.04,9.80,0.002,-0.001,0.001,,,

Errors are :class:`~motionfusion.errors.FormatError` with ``path:line: column …: …``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..sensors.imu import ImuStream
from ._text import read_text, stem
from .atomic import atomic_path

__all__ = ["CSV_COLUMNS", "read_imu_csv", "write_imu_csv"]

CSV_COLUMNS = ("time_s", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z",
               "mag_x", "mag_y", "mag_z")
_REQUIRED = CSV_COLUMNS[:7]
_MAG = CSV_COLUMNS[7:]
_NAN = {"", "nan", "NaN", "NAN"}


#: unit checks: a log in m/s² holds gravity (|a| ≈ 9.81 at rest) somewhere, one in g does not
#: reach 3; a log in rad/s stays below 50 rad/s (8 turns/s, beyond a ±2000 °/s gyroscope), one
#: in °/s exceeds it at the first brisk turn; an IMU log is sampled faster than 1 Hz
_MIN_ACC_MAX = 3.0      # m/s²
_MAX_GYR = 50.0         # rad/s
_MAX_STEP_S = 1.0       # s


def _check_units(path, a, lineno):
    """Reject columns that are evidently in another unit (g, °/s) instead of garbage later."""
    an = np.linalg.norm(a[:, 1:4], axis=1)
    if np.isfinite(an).any() and np.nanmax(an) < _MIN_ACC_MAX:
        raise FormatError(path, f"columns acc_*: the largest |a| is {np.nanmax(an):.3g}, far below gravity; "
                                "acc_* must be in m/s² (in g? multiply by 9.81)")
    big = np.flatnonzero(np.nanmax(np.abs(np.where(np.isnan(a[:, 4:7]), 0.0, a[:, 4:7])), axis=1) > _MAX_GYR)
    if big.size:
        i = int(big[0])
        raise FormatError(path, f"columns gyr_*: |ω| = {np.nanmax(np.abs(a[i, 4:7])):.4g} exceeds {_MAX_GYR:g} rad/s; "
                                "gyr_* must be in rad/s (in °/s? multiply by π/180)", line=lineno[i])


def read_imu_csv(path, name: str | None = None) -> tuple[ImuStream, np.ndarray]:
    """Read a CSV IMU log in the layout of this module.

    Parameters
    ----------
    path : str or Path
        CSV file (``.csv`` or ``.csv.gz``).
    name : str, optional
        Sensor name (default: the file stem).

    Returns
    -------
    stream : ImuStream
        One sensor; ``acc``, ``gyr`` and (if present) ``mag``; ``rate`` = 1 / median step.
    t : ndarray (N,)
        The time stamps in s (pass them on as ``t=`` to keep gaps and jitter).

    Raises
    ------
    FormatError
        With file, line and column: no header, missing/duplicate columns, incomplete ``mag_*``
        group, wrong field count, unparsable numbers, ±inf, missing or non-increasing time;
        and columns evidently in another unit: no |a| reaching 3 m/s² (acc in g), |ω| above
        50 rad/s (gyr in °/s), a median time step above 1 s (time in ms).
    """
    path = Path(path)
    lines = read_text(path).splitlines()
    li = 0
    while li < len(lines) and (not lines[li].strip() or lines[li].lstrip().startswith("#")):
        li += 1
    if li == len(lines):
        raise FormatError(path, "empty file: expected a header line "
                                f"({','.join(CSV_COLUMNS)})")
    header = [h.strip() for h in lines[li].split(",")]
    hline = li + 1
    try:
        [float(h) for h in header if h]
        numeric = bool(header) and all(h for h in header)
    except ValueError:
        numeric = False
    if numeric:
        raise FormatError(path, "the first line holds numbers; a header line naming the columns "
                                f"({','.join(CSV_COLUMNS)}) is required", line=hline)
    seen = set()
    for h in header:
        if h in seen:
            raise FormatError(path, f"column {h!r} appears twice in the header", line=hline)
        seen.add(h)
    missing = [c for c in _REQUIRED if c not in seen]
    if missing:
        raise FormatError(path, f"header lacks column(s) {', '.join(missing)} "
                                f"(required: {', '.join(_REQUIRED)}; found: {', '.join(header)})", line=hline)
    mag_present = [c for c in _MAG if c in seen]
    if mag_present and len(mag_present) != 3:
        raise FormatError(path, f"mag columns come as a group: found {', '.join(mag_present)} only", line=hline)
    cols = list(_REQUIRED) + (list(_MAG) if mag_present else [])
    idx = [header.index(c) for c in cols]
    ignored = [h for h in header if h not in cols]
    rows = []
    lineno = []
    for k in range(li + 1, len(lines)):
        raw = lines[k]
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        fields = raw.split(",")
        if len(fields) != len(header):
            raise FormatError(path, f"{len(fields)} fields, the header has {len(header)}", line=k + 1)
        vals = []
        for c, j in zip(cols, idx):
            s = fields[j].strip()
            if s in _NAN:
                v = math.nan
            else:
                try:
                    v = float(s)
                except ValueError:
                    raise FormatError(path, f"column {c}: cannot read {s!r} as a number", line=k + 1) from None
                if math.isinf(v):
                    raise FormatError(path, f"column {c}: infinite value {s!r} (use an empty field or nan "
                                            "for a missing value)", line=k + 1)
            vals.append(v)
        rows.append(vals)
        lineno.append(k + 1)
    if not rows:
        raise FormatError(path, "no samples after the header", line=hline)
    a = np.asarray(rows, dtype=float)
    t = a[:, 0]
    bad = np.flatnonzero(np.isnan(t))
    if bad.size:
        raise FormatError(path, "column time_s: missing time stamp", line=lineno[int(bad[0])])
    if t.size > 1:
        d = np.diff(t)
        nonpos = np.flatnonzero(d <= 0)
        if nonpos.size:
            i = int(nonpos[0]) + 1
            raise FormatError(path, f"column time_s: time stamps must increase ({t[i]!r} after {t[i - 1]!r})",
                              line=lineno[i])
        med = float(np.median(d))
        if med > _MAX_STEP_S:
            raise FormatError(path, f"column time_s: the median step is {med:.6g}, i.e. {1.0 / med:.3g} Hz; "
                                    "time_s must be in seconds (milliseconds? divide by 1000)", line=lineno[1])
        rate = 1.0 / med
    else:
        rate = 1.0
    _check_units(path, a, lineno)
    stream = ImuStream(
        names=[name or stem(path)], rate=rate,
        acc=a[:, 1:4], gyr=a[:, 4:7], mag=a[:, 7:10] if mag_present else None, frame="ENU",
        meta={"source": str(path), "format": "imu_csv", "t0": float(t[0]),
              "ignored_columns": ignored},
    )
    stream.t = t  # the stream carries its time stamps; also returned for convenience
    return stream, t


def write_imu_csv(path, stream: ImuStream, t=None, sensor: int = 0, force: bool = False) -> None:
    """Write one sensor of ``stream`` in the layout of this module (NaN → empty field).

    ``t`` defaults to ``stream.times``. The write is atomic and refuses to overwrite an
    existing file unless ``force``.
    """
    n = stream.n_samples
    t = stream.times if t is None else np.asarray(t, dtype=float)
    if t.shape != (n,):
        raise ParameterError(f"t: expected shape ({n},), got {t.shape}")
    if stream.acc is None or stream.gyr is None:
        raise ParameterError("write_imu_csv: the stream needs acc and gyr")
    cols = [t[:, None], stream.acc[:, sensor], stream.gyr[:, sensor]]
    names = list(_REQUIRED)
    if stream.mag is not None:
        cols.append(stream.mag[:, sensor])
        names += list(_MAG)
    a = np.hstack(cols)

    def fmt(v):
        return "" if np.isnan(v) else repr(float(v))

    with atomic_path(path, force=force) as tmp:
        with open(tmp, "w") as fh:
            fh.write(",".join(names) + "\n")
            for row in a:
                fh.write(",".join(fmt(v) for v in row) + "\n")
