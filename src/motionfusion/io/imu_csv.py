"""IMU logs as CSV: our own layout (read and written) and the usual vendor exports (read).

Our layout
----------
* Optional comment lines starting with ``#`` before the header.
* A **header line is required**, comma-separated, with these column names (any order)::

      time_s, acc_x, acc_y, acc_z, gyr_x, gyr_y, gyr_z[, mag_x, mag_y, mag_z][, q_w, q_x, q_y, q_z][, pos_x, pos_y, pos_z]

  ``time_s`` in seconds (strictly increasing; gaps and jitter are allowed and are handled by
  :func:`~motionfusion.sensors.orientation.estimate_orientation`), ``acc_*`` in m/s² (specific
  force, +9.81 on the up axis at rest), ``gyr_*`` in rad/s, ``mag_*`` in µT, ``q_*`` the
  orientation sensor → global frame (w, x, y, z), ``pos_*`` in m. Each group of columns comes
  complete or not at all; ``acc`` and ``gyr`` come together, and a log holds them or ``q``
  (an orientation export). Several sensors: every column carries the sensor name as a prefix,
  ``forearm_l/acc_x`` (written for streams of more than one sensor; read back as one sensor
  each, in order of appearance). Other columns are ignored (their names are kept in
  ``meta["ignored_columns"]``).
* One sample per line. An empty field or ``nan``/``NaN`` is a missing value (NaN); anything
  else that is not a number is an error.

Example::

    # phone log, sensor frame = device frame
    time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z
    0.000,0.12,0.03,9.79,0.001,-0.002,0.000,12.1,20.3,-38.0
    0.010,0.11,0.04,9.80,0.002,-0.001,0.001,,,

Vendor exports (read, converted to SI)
--------------------------------------
The delimiter (``,`` ``;`` tab) is taken from the header line; quoted names are unquoted; with
``;`` or tab a decimal comma is accepted. Columns are recognized by name and by the unit in
parentheses or brackets:

==================  ===============================================================  =================================
dialect             header (example)                                                 units in the file → SI
==================  ===============================================================  =================================
x-io (Fusion,       ``Time (s), Gyroscope X (deg/s), …, Accelerometer X (g), …,``    s; °/s → rad/s; g → m/s²
NGIMU, x-IMU3)      ``Magnetometer X (uT)``                                          (×9.80665); µT
Xsens MT Manager    ``PacketCounter, SampleTimeFine, Acc_X, …, Gyr_X, …, Mag_X, …``  SampleTimeFine ticks of 100 µs
(export)            (``//`` comment lines, ``// Update Rate: 100.0Hz``)              (wrap at 2³² unwrapped); m/s²;
                                                                                     rad/s; Mag in a.u. (1 = the field
                                                                                     at calibration) × 50 µT nominal,
                                                                                     with a warning
phone apps          ``time, ax (m/s^2), ay …, wx (rad/s) …, Bx (µT) …`` (phyphox,    units as written: m/s², g, mg;
(phyphox, Sensor    Sensor Logger, Physics Toolbox ``gFx`` in g); ``Acceleration x   rad/s, °/s (deg/s, dps); µT, nT,
Logger …)           (m/s^2)``, ``Gyroscope x (rad/s)``                               mT, G (gauss), mG; time s, ms,
                                                                                     µs, ns
==================  ===============================================================  =================================

A name with ``lin``, ``linear``, ``user``, ``free``, ``gravity`` (gravity-free or gravity-only
acceleration), ``quat``, ``euler``, ``roll``/``pitch``/``yaw`` or ``temp`` is never taken for a
sensor channel. Without a unit, acc is read as m/s², gyr as rad/s, mag as µT (Xsens: a.u.) and
time as s — and the unit checks below catch the usual mistakes.

Unit checks (every dialect, after conversion): a log in m/s² holds gravity somewhere (no |a|
reaching 3 m/s²: acc in g?), its median |a| is not far below gravity (< 4 m/s²: the
gravity-free "linear acceleration" a phone app also exports?) nor far above it (> 30 m/s²: m/s²
values under a "(g)" header?), |ω| stays below 50 rad/s (else
°/s?), the median time step is below 1 s (else ms?).

Errors are :class:`~motionfusion.errors.FormatError` with ``path:line: column …: …``.
"""
from __future__ import annotations

import csv
import math
import re
import warnings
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
_GROUPS = {"acc": ("acc_x", "acc_y", "acc_z"), "gyr": ("gyr_x", "gyr_y", "gyr_z"), "mag": _MAG,
           "q": ("q_w", "q_x", "q_y", "q_z"), "pos": ("pos_x", "pos_y", "pos_z")}
_NATIVE = {c for g in _GROUPS.values() for c in g} | {"time_s"}
_NAN = {"", "nan", "NaN", "NAN"}
G0 = 9.80665
#: magnitude given to an Xsens "a.u." magnetometer (1 = the field at calibration), µT
NOMINAL_FIELD_UT = 50.0

#: unit checks: a log in m/s² holds gravity (|a| ≈ 9.81 at rest) somewhere, one in g does not
#: reach 3; a log in rad/s stays below 50 rad/s (8 turns/s, beyond a ±2000 °/s gyroscope), one
#: in °/s exceeds it at the first brisk turn; an IMU log is sampled faster than 1 Hz
_MIN_ACC_MAX = 3.0      # m/s²
_MIN_ACC_MEDIAN = 4.0   # m/s²: below, the log holds gravity-free acceleration
_MAX_ACC_MEDIAN = 30.0  # m/s² (≈ 3 g): above, the values were in m/s² under a g (or mg) header
_MAX_GYR = 50.0         # rad/s
_MAX_STEP_S = 1.0       # s

_UNIT_SI = {
    "acc": {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "ms^-2": 1.0, "m s^-2": 1.0, "m/s/s": 1.0, "g": G0,
            "mg": G0 * 1e-3},
    "gyr": {"rad/s": 1.0, "rad s^-1": 1.0, "deg/s": math.pi / 180, "°/s": math.pi / 180, "dps": math.pi / 180,
            "degrees/s": math.pi / 180, "deg s^-1": math.pi / 180, "mrad/s": 1e-3},
    "mag": {"ut": 1.0, "µt": 1.0, "μt": 1.0, "microtesla": 1.0, "nt": 1e-3, "mt": 1e3, "g": 100.0, "gauss": 100.0,
            "mg": 0.1, "mgauss": 0.1, "a.u.": None, "au": None, "a.u": None},
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9},
}
_EXCLUDE = ("lin", "linear", "user", "free", "grav", "gravity", "quat", "euler", "roll", "pitch", "yaw", "temp",
            "orient", "heading", "delta", "dq", "dv")
_KIND_WORDS = [  # (rank: lower is more explicit, kind, regex on the joined lower-case name without axis)
    (0, "acc", r"^(total)?acc(el(erometer|eration)?)?(acceleration|includinggravity)*$"),
    (0, "gyr", r"^(gyr(o(scope)?)?|angularvelocity|rateofturn|rotationrate)(rotationrate)?$"),
    (0, "mag", r"^(mag(n(etometer)?)?|magneticfield|compass)(magneticfield)?$"),
    (1, "acc", r"^gf$"),  # Physics Toolbox g-force (incl. gravity)
    (2, "acc", r"^a$"), (2, "gyr", r"^(w|omega|g)$"), (2, "mag", r"^(b|m|h)$"),
]


def _split_unit(name: str) -> tuple[str, str | None]:
    s = name.strip().strip('"').strip("'").strip()
    m = re.match(r"^(.*?)[\s_]*[(\[]([^)\]]*)[)\]]\s*$", s)
    return (m.group(1).strip(), m.group(2).strip()) if m else (s, None)


def _parse_column(name: str):
    """(kind, axis, unit text, rank) of a vendor column name, or None."""
    base, unit = _split_unit(name)
    low = base.lower()
    toks = [t for t in re.split(r"[\s_.\-:/]+", re.sub(r"([a-z])([A-Z])", r"\1 \2", base).lower()) if t]
    if not toks or any(t in _EXCLUDE or t.startswith(("lin", "grav")) for t in toks):
        return None
    if low in ("time", "time_s", "t", "timestamp", "seconds_elapsed", "elapsed", "sampletimefine", "time_stamp") \
            or toks[0] == "time":
        return ("time", None, unit, 0 if low != "time" else 1)
    axis = None
    if toks[-1] in ("x", "y", "z") and len(toks) > 1:
        axis, toks = toks[-1], toks[:-1]
    elif len(toks[-1]) > 1 and toks[-1][-1] in "xyz":
        axis, toks = toks[-1][-1], toks[:-1] + [toks[-1][:-1]]
    if axis is None:
        return None
    word = "".join(toks)
    for rank, kind, rx in _KIND_WORDS:
        if re.match(rx, word):
            return (kind, axis, unit, rank)
    return None


def _check_units(path, acc, gyr, lineno):
    """Reject columns that are evidently in another unit (g, °/s) instead of garbage later."""
    if acc is not None:
        an = np.linalg.norm(acc, axis=-1)
        if np.isfinite(an).any() and np.nanmax(an) < _MIN_ACC_MAX:
            raise FormatError(path, f"columns acc_*: the largest |a| is {np.nanmax(an):.3g}, far below gravity; "
                                    "acc_* must be in m/s² (in g? multiply by 9.81)")
        if np.isfinite(an).any() and np.nanmedian(an) < _MIN_ACC_MEDIAN:
            raise FormatError(path, f"columns acc_*: the median |a| is {np.nanmedian(an):.3g} m/s², far below gravity: "
                                    "gravity-free ('linear'/'user') acceleration? the specific force the "
                                    "accelerometer measures is needed (a phone app's 'acceleration including "
                                    "gravity' / total acceleration)")
        if np.isfinite(an).any() and np.nanmedian(an) > _MAX_ACC_MEDIAN:
            raise FormatError(path, f"columns acc_*: the median |a| is {np.nanmedian(an):.4g} m/s² "
                                    f"({np.nanmedian(an) / G0:.3g} g) after unit conversion, no body motion keeps "
                                    "that up: a header that says g (or mg) over values in m/s²?")
    if gyr is not None:
        g = np.abs(np.where(np.isnan(gyr), 0.0, gyr)).reshape(len(gyr), -1)
        big = np.flatnonzero(g.max(axis=1) > _MAX_GYR)
        if big.size:
            i = int(big[0])
            raise FormatError(path, f"columns gyr_*: |ω| = {g[i].max():.4g} exceeds {_MAX_GYR:g} rad/s; "
                                    "gyr_* must be in rad/s (in °/s? multiply by π/180)", line=lineno[i])


def _float(s: str, decimal_comma: bool) -> float:
    try:
        return float(s)
    except ValueError:
        if decimal_comma and "," in s:
            return float(s.replace(",", "."))
        raise


def read_imu_csv(path, name: str | None = None) -> tuple[ImuStream, np.ndarray]:
    """Read a CSV IMU log: our layout or a vendor export (see the module docstring).

    Parameters
    ----------
    path : str or Path
        CSV file (``.csv`` or ``.csv.gz``).
    name : str, optional
        Sensor name (default: the file stem; for a multi-sensor log, the column prefixes).

    Returns
    -------
    stream : ImuStream
        ``acc``, ``gyr`` and (if present) ``mag``, ``q``, ``pos`` in SI; ``rate`` = 1 / median step;
        ``meta["dialect"]`` names the layout recognized.
    t : ndarray (N,)
        The time stamps in s (pass them on as ``t=`` to keep gaps and jitter).

    Raises
    ------
    FormatError
        With file, line and column: no header, missing/duplicate columns, incomplete groups,
        wrong field count, unparsable numbers, ±inf, missing or non-increasing time; columns
        evidently in another unit (see the unit checks).
    """
    path = Path(path)
    lines = read_text(path).splitlines()
    li = 0
    update_rate = None
    while li < len(lines) and (not lines[li].strip() or lines[li].lstrip().startswith(("#", "//"))):
        m = re.search(r"update rate\s*:\s*([\d.]+)\s*hz", lines[li], re.I)
        if m:
            update_rate = float(m.group(1))
        li += 1
    if li == len(lines):
        raise FormatError(path, "empty file: expected a header line "
                                f"({','.join(CSV_COLUMNS)})")
    hline = li + 1
    head_txt = lines[li]
    delim = max((",", ";", "\t"), key=head_txt.count) if any(d in head_txt for d in ",;\t") else ","
    header = [h.strip().strip('"').strip() for h in next(csv.reader([head_txt], delimiter=delim))]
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
    plan = _plan_native(path, header, hline)
    if plan is None:
        plan = _plan_vendor(path, header, hline, update_rate)
    # ---- rows
    want = sorted({j for s in plan["sensors"] for g in s["cols"].values() for j in g} | set(plan["time_cols"]))
    decimal_comma = delim != ","
    rows, lineno = [], []
    for k, fields in enumerate(csv.reader(lines[li + 1:], delimiter=delim), start=li + 2):
        if not fields or all(not f.strip() for f in fields) or fields[0].lstrip().startswith(("#", "//")):
            continue
        if len(fields) != len(header):
            if len(fields) == len(header) + 1 and not fields[-1].strip():
                fields = fields[:-1]  # a trailing delimiter
            else:
                raise FormatError(path, f"{len(fields)} fields, the header has {len(header)}", line=k)
        vals = np.full(len(header), np.nan)
        for j in want:
            s = fields[j].strip().strip('"')
            if s in _NAN:
                continue
            try:
                v = _float(s, decimal_comma)
            except ValueError:
                raise FormatError(path, f"column {header[j]}: cannot read {s!r} as a number", line=k) from None
            if math.isinf(v):
                raise FormatError(path, f"column {header[j]}: infinite value {s!r} (use an empty field or nan "
                                        "for a missing value)", line=k)
            vals[j] = v
        rows.append(vals)
        lineno.append(k)
    if not rows:
        raise FormatError(path, "no samples after the header", line=hline)
    a = np.asarray(rows, dtype=float)
    t = plan["time"](a, lineno)
    if t.size > 1:
        d = np.diff(t)
        nonpos = np.flatnonzero(d <= 0)
        if nonpos.size:
            i = int(nonpos[0]) + 1
            raise FormatError(path, f"column {plan['time_name']}: time stamps must increase ({float(t[i]):.9g} after "
                                    f"{float(t[i - 1]):.9g})", line=lineno[i])
        med = float(np.median(d))
        if med > _MAX_STEP_S:
            raise FormatError(path, f"column {plan['time_name']}: the median step is {med:.6g}, i.e. {1.0 / med:.3g} "
                                    "Hz; time_s must be in seconds (milliseconds? divide by 1000)", line=lineno[1])
        rate = 1.0 / med
    else:
        rate = 1.0
    fields_out: dict[str, list] = {f: [] for f in _GROUPS}
    for s in plan["sensors"]:
        for f in _GROUPS:
            if f in s["cols"]:
                fields_out[f].append(a[:, s["cols"][f]] * s["scale"].get(f, 1.0))
    arrays = {f: (np.stack(v, axis=1) if v else None) for f, v in fields_out.items()}
    if any(arrays[f] is not None and len(fields_out[f]) != len(plan["sensors"]) for f in _GROUPS):
        raise FormatError(path, "every sensor needs the same column groups", line=hline)
    _check_units(path, arrays["acc"], arrays["gyr"], lineno)
    names = [s["name"] for s in plan["sensors"]]
    if len(names) == 1:
        names = [name or names[0] or stem(path)]
    stream = ImuStream(
        names=names, rate=rate, q=arrays["q"], acc=arrays["acc"], gyr=arrays["gyr"], mag=arrays["mag"],
        pos=arrays["pos"], frame="ENU",
        meta={"source": str(path), "format": "imu_csv", "dialect": plan["dialect"], "t0": float(t[0]),
              "ignored_columns": [h for j, h in enumerate(header) if j not in set(want)],
              "units_in_file": plan.get("units", {})},
    )
    stream.t = t  # the stream carries its time stamps; also returned for convenience
    return stream, t


def _plan_native(path, header, hline):
    """Column plan for our own layout (None when the header is not ours)."""
    def split(h):
        return tuple(h.rsplit("/", 1)) if "/" in h else ("", h)

    cols = [split(h) for h in header]
    if not any(c in _NATIVE for _, c in cols):
        return None
    tcol = [j for j, (p, c) in enumerate(cols) if c == "time_s"]
    prefixes = list(dict.fromkeys(p for p, c in cols if c in _NATIVE and c != "time_s"))
    if not prefixes:
        prefixes = [""]
    if not tcol:
        raise FormatError(path, f"header lacks column(s) time_s (required: {', '.join(_REQUIRED)}; found: "
                                f"{', '.join(header)})", line=hline)
    sensors = []
    for pre in prefixes:
        have = {c: j for j, (p, c) in enumerate(cols) if p == pre and c in _NATIVE}
        pres = {f: [c for c in g if c in have] for f, g in _GROUPS.items()}
        orientation_only = pres["q"] and not pres["acc"] and not pres["gyr"]
        missing = [c for c in _REQUIRED[1:] if c not in have]
        if missing and not orientation_only:
            raise FormatError(path, f"header lacks column(s) {', '.join((pre + '/' if pre else '') + c for c in missing)}"
                                    f" (required: {', '.join(_REQUIRED)}; found: {', '.join(header)})", line=hline)
        for f, g in _GROUPS.items():
            if pres[f] and len(pres[f]) != len(g):
                what = "mag columns come as a group" if f == "mag" else f"{f}_* columns come as a group"
                raise FormatError(path, f"{what}: found {', '.join(pres[f])} only", line=hline)
        sensors.append({"name": pre or None, "cols": {f: [have[c] for c in g] for f, g in _GROUPS.items() if pres[f]},
                        "scale": {}})
    j = tcol[0]

    def time(a, lineno):
        t = a[:, j]
        bad = np.flatnonzero(np.isnan(t))
        if bad.size:
            raise FormatError(path, "column time_s: missing time stamp", line=lineno[int(bad[0])])
        return t

    return {"dialect": "motionfusion", "sensors": sensors, "time": time, "time_cols": [j], "time_name": "time_s"}


def _plan_vendor(path, header, hline, update_rate):
    """Column plan for a vendor export (x-io, Xsens, phone apps); FormatError naming what is missing."""
    parsed = [_parse_column(h) for h in header]
    low = [h.lower() for h in header]
    xsens = "packetcounter" in low or "sampletimefine" in low
    groups: dict[str, dict[int, dict]] = {}
    for j, p in enumerate(parsed):
        if p is None or p[0] == "time":
            continue
        kind, axis, unit, rank = p
        groups.setdefault(kind, {}).setdefault(rank, {})
        if axis in groups[kind][rank]:
            continue
        groups[kind][rank][axis] = (j, unit)
    chosen, units, scale = {}, {}, {}
    for kind in ("acc", "gyr", "mag"):
        full = {r: g for r, g in groups.get(kind, {}).items() if set(g) == {"x", "y", "z"}}
        if not full:
            continue
        r = min(full)
        g = full[r]
        chosen[kind] = [g[ax][0] for ax in "xyz"]
        u = {g[ax][1] for ax in "xyz"}
        if len(u) > 1:
            raise FormatError(path, f"{kind} columns in different units: {', '.join(sorted(map(str, u)))}", line=hline)
        u = u.pop()
        default = {"acc": "g" if r == 1 else "m/s^2", "gyr": "rad/s", "mag": "a.u." if xsens else "ut"}[kind]
        key = (u or default).strip().lower().replace(" ", "") if u else default
        key = {"m/s^2": "m/s^2"}.get(key, key)
        table = {k.replace(" ", ""): v for k, v in _UNIT_SI[kind].items()}
        if key not in table:
            raise FormatError(path, f"column {header[g['x'][0]]}: unknown unit {u!r} for {kind} (known: "
                                    f"{', '.join(_UNIT_SI[kind])})", line=hline)
        f = table[key]
        if f is None:  # Xsens a.u.: 1 = the field magnitude at calibration
            f = NOMINAL_FIELD_UT
            warnings.warn(f"{path}: magnetometer in arbitrary units (1 = the field at calibration); scaled by "
                          f"{NOMINAL_FIELD_UT:g} µT (a nominal Earth field): its direction is exact, its magnitude "
                          "nominal", UserWarning, stacklevel=3)
        units[kind], scale[kind] = u or f"{default} (assumed)", f
    if "acc" not in chosen or "gyr" not in chosen:
        lack = [k for k in ("acc", "gyr") if k not in chosen]
        raise FormatError(path, f"header lacks column(s) {', '.join(f'{k}_x, {k}_y, {k}_z' for k in lack)}: no "
                                f"{' and no '.join({'acc': 'accelerometer', 'gyr': 'gyroscope'}[k] for k in lack)} "
                                f"x/y/z columns recognized (ours: {','.join(CSV_COLUMNS)}; x-io, Xsens and phone-app "
                                f"exports are read too, see motionfusion.io.imu_csv; found: {', '.join(header)})",
                          line=hline)
    # time
    tcands = [(p[3], j) for j, p in enumerate(parsed) if p is not None and p[0] == "time"]
    prefer = [j for j in range(len(header)) if low[j] in ("seconds_elapsed",)]
    if prefer:
        tj, tunit = prefer[0], "s"
    elif "sampletimefine" in low:
        tj, tunit = low.index("sampletimefine"), "xsens"
    elif tcands:
        tj = min(tcands)[1]
        tunit = _split_unit(header[tj])[1] or "s"
    elif "packetcounter" in low:
        if not update_rate:
            raise FormatError(path, "column PacketCounter but no SampleTimeFine and no '// Update Rate: …Hz' line: "
                                    "the sample times are unknown", line=hline)
        tj, tunit = low.index("packetcounter"), "counter"
    else:
        raise FormatError(path, f"no time column recognized (Time (s), time_s, seconds_elapsed, SampleTimeFine; "
                                f"found: {', '.join(header)})", line=hline)
    if tunit not in ("xsens", "counter"):
        tf = _UNIT_SI["time"].get(tunit.strip().lower())
        if tf is None:
            raise FormatError(path, f"column {header[tj]}: unknown time unit {tunit!r} (s, ms, us, ns)", line=hline)
    tname = header[tj]

    def time(a, lineno):
        raw = a[:, tj]
        bad = np.flatnonzero(np.isnan(raw))
        if bad.size:
            raise FormatError(path, f"column {tname}: missing time stamp", line=lineno[int(bad[0])])
        if tunit == "xsens":  # 10 kHz ticks in a uint32 that wraps
            ticks = raw.copy()
            ticks[1:] += np.cumsum(np.where(np.diff(raw) < -2 ** 31, 2.0 ** 32, 0.0))
            return (ticks - ticks[0]) * 1e-4
        if tunit == "counter":  # uint16 packet counter
            c = raw.copy()
            c[1:] += np.cumsum(np.where(np.diff(raw) < -2 ** 15, 2.0 ** 16, 0.0))
            return (c - c[0]) / update_rate
        return raw * tf

    dialect = "xsens" if xsens else ("x-io" if any(h.lower().startswith(("gyroscope x", "accelerometer x"))
                                                   for h in header) else "vendor")
    sensors = [{"name": None, "cols": chosen, "scale": scale}]
    return {"dialect": dialect, "sensors": sensors, "time": time, "time_cols": [tj], "time_name": tname,
            "units": units}


def write_imu_csv(path, stream: ImuStream, t=None, sensor: int | None = 0, force: bool = False) -> None:
    """Write ``stream`` in our layout (NaN → empty field): every field it has (acc, gyr, mag, q, pos).

    ``sensor`` picks one sensor (plain column names); ``None`` writes all of them with
    ``name/`` prefixes (plain names when there is only one). ``t`` defaults to
    ``stream.times``. The write is atomic and refuses to overwrite an existing file unless
    ``force``.
    """
    n = stream.n_samples
    t = stream.times if t is None else np.asarray(t, dtype=float)
    if t.shape != (n,):
        raise ParameterError(f"t: expected shape ({n},), got {t.shape}")
    have = [f for f in ("acc", "gyr", "mag", "q", "pos") if getattr(stream, f) is not None]
    if ("acc" in have) != ("gyr" in have) or not ({"acc", "q"} & set(have)):
        raise ParameterError("write_imu_csv: the stream needs acc and gyr, or q")
    sensors = list(range(len(stream.names))) if sensor is None else [sensor]
    prefix = sensor is None and len(sensors) > 1
    cols, names = [t[:, None]], ["time_s"]
    for s in sensors:
        for f in have:
            cols.append(getattr(stream, f)[:, s])
            names += [(f"{stream.names[s]}/" if prefix else "") + c for c in _GROUPS[f]]
    a = np.hstack(cols)

    def fmt(v):
        return "" if np.isnan(v) else repr(float(v))

    with atomic_path(path, force=force) as tmp:
        with open(tmp, "w") as fh:
            fh.write(",".join(names) + "\n")
            for row in a:
                fh.write(",".join(fmt(v) for v in row) + "\n")
