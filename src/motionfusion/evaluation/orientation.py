"""Evaluating IMU orientation estimates: BROAD's metrics, file-level jobs, body-worn sanity checks.

Metrics (BROAD, Laidig et al. 2021, ``example_code/broad_utils.py``)
-------------------------------------------------------------------
With both quaternions normalized, the error in the earth frame is

    q_err = q_imu ∘ q̄_opt,

and from its components (w, x, y, z)

    total       = 2 acos |w|,
    heading     = 2 atan |z / w|            (rotation about the vertical),
    inclination = 2 acos √(w² + z²)         (the rest),

each summarized as RMSE = √(nanmean(e²)) over the ``movement`` samples, in degrees. NaN
reference samples (no optical data) are ignored by the nanmean, exactly as in BROAD.

Body-worn sanity checks (no ground truth)
-----------------------------------------
For body-worn IMUs without a reference (the qmt recording) two physical facts are checked:

* **Gravity at rest.** When a segment rests, the specific force is gravity, so
  R(q)·a ≈ (0, 0, g): the angle between R(q)·a and e_z is the inclination error.
* **Neighbours at rest.** While two segments joined by a joint both rest, their relative
  orientation q̄_b ∘ q_a is constant; its change over a rest phase, in degrees per minute, is
  drift of one of the two estimates (heading drift dominates in 6-D fusion). Short of a
  reference, it is the consistency of neighbouring headings over time.

The file-level jobs with their figures (``orient``, ``evaluate-orientation``, the body-worn
report) are in :mod:`motionfusion.jobs.orientation`; this module computes and returns data.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..errors import FormatError, ParameterError
from ..sensors.imu import ImuStream
from ..sensors.orientation import METHODS, estimate_orientation

__all__ = [
    "orientation_errors", "rmse_deg", "orientation_rmse", "load_reference_results",
    "evaluate_trial",
    "rest_mask", "rest_inclination", "neighbour_rest_drift", "body_sanity",
    "format_table",
]

METRICS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")


# ---------------------------------------------------------------------------------------------
# BROAD's metrics
# ---------------------------------------------------------------------------------------------
def orientation_errors(q_est, q_ref) -> dict:
    """Per-sample orientation errors (rad) with BROAD's definitions.

    ``q_err = q_est ∘ q̄_ref`` (both normalized; an error expressed in the earth frame), then
    total = 2 acos|w|, heading = 2 atan|z/w|, inclination = 2 acos √(w² + z²).

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Sensor → earth quaternions (w, x, y, z) in the same earth frame. NaN rows give NaN.

    Returns
    -------
    errors : dict
        ``total``, ``heading``, ``inclination``: ndarray, shape (N,), in rad.

    Examples
    --------
    >>> e = orientation_errors([[1.0, 0, 0, 0]], [[np.cos(0.05), 0, 0, np.sin(0.05)]])   # 0.1 rad about z
    >>> {k: np.round(v, 6).tolist() for k, v in e.items()}
    {'total': [0.1], 'heading': [0.1], 'inclination': [0.0]}
    """
    q_est = rot.normalize(np.asarray(q_est, dtype=float))
    q_ref = rot.normalize(np.asarray(q_ref, dtype=float))
    e = rot.multiply(q_est, rot.conjugate(q_ref))
    with np.errstate(invalid="ignore", divide="ignore"):
        e = e / np.linalg.norm(e, axis=-1, keepdims=True)
        w, z = e[..., 0], e[..., 3]
        total = 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
        heading = 2.0 * np.arctan(np.abs(z / w))
        incl = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
    return {"total": total, "heading": heading, "inclination": incl}


def rmse_deg(e, mask=None) -> float:
    """√(nanmean(e²)) in degrees of the errors ``e`` (rad), over ``mask`` if given.

    Parameters
    ----------
    e : array_like, shape (N,)
        Errors in radians; NaN entries are ignored.
    mask : array_like of bool, shape (N,), optional
        Samples to include (BROAD's ``movement``).

    Returns
    -------
    rmse : float
        Degrees; NaN when no finite sample is left.

    Examples
    --------
    >>> round(rmse_deg(np.radians([3.0, 4.0, np.nan])), 6), rmse_deg([1.0], mask=[False])
    (3.535534, nan)
    """
    e = np.asarray(e, dtype=float)
    if mask is not None:
        e = e[np.asarray(mask, dtype=bool)]
    if e.size == 0 or np.all(np.isnan(e)):
        return math.nan
    return float(np.degrees(np.sqrt(np.nanmean(e * e))))


def orientation_rmse(q_est, q_ref, movement=None) -> dict:
    """BROAD's total/heading/inclination RMSE (degrees) over the ``movement`` samples.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Sensor → earth quaternions (w, x, y, z); see :func:`orientation_errors`.
    movement : array_like of bool, shape (N,), optional
        Samples to score (default all).

    Returns
    -------
    rmse : dict
        ``{"total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"}``.

    Examples
    --------
    >>> tilt = np.tile([np.cos(0.05), np.sin(0.05), 0, 0], (3, 1))     # 0.1 rad about x: inclination only
    >>> r = orientation_rmse(np.tile([1.0, 0, 0, 0], (3, 1)), tilt)
    >>> {k: round(v, 4) for k, v in r.items()}
    {'total_rmse_deg': 5.7296, 'heading_rmse_deg': 0.0, 'inclination_rmse_deg': 5.7296}
    """
    e = orientation_errors(q_est, q_ref)
    return {"total_rmse_deg": rmse_deg(e["total"], movement),
            "heading_rmse_deg": rmse_deg(e["heading"], movement),
            "inclination_rmse_deg": rmse_deg(e["inclination"], movement)}


def load_reference_results(folder) -> dict:
    """BROAD's published results (``reference_results/results_*_average_rmse.json``).

    Parameters
    ----------
    folder : path
        BROAD's ``reference_results`` folder.

    Returns
    -------
    results : dict
        ``{"madgwick": {trial: {metric: value}}, "madgwick_params": {...}, "mahony": …}`` with
        the TAGP (single best parameter set over all 39 trials) values; ``{}`` for a missing
        folder.

    Raises
    ------
    FormatError
        A results file that is not BROAD's JSON.

    Examples
    --------
    >>> import json, os, tempfile
    >>> tmp = tempfile.TemporaryDirectory()
    >>> doc = {"tagp_parameters": {"beta": 0.05}, "trials": {"01_x": {"tagp_parameters": {"total_rmse_deg": 2.5}}}}
    >>> with open(os.path.join(tmp.name, "results_madgwick_average_rmse.json"), "w") as fh:
    ...     json.dump(doc, fh)
    >>> ref = load_reference_results(tmp.name)
    >>> ref["madgwick"]["01_x"], ref["madgwick_params"], "mahony" in ref
    ({'total_rmse_deg': 2.5}, {'beta': 0.05}, False)
    >>> tmp.cleanup()
    """
    folder = Path(folder)
    out = {}
    for name in ("madgwick", "mahony"):
        p = folder / f"results_{name}_average_rmse.json"
        if not p.is_file():
            continue
        try:
            d = json.loads(p.read_text())
            out[name] = {t: v["tagp_parameters"] for t, v in d["trials"].items()}
            out[name + "_params"] = d.get("tagp_parameters", {})
        except (ValueError, KeyError) as e:
            raise FormatError(p, f"not a BROAD results file ({e})") from None
    return out


# ---------------------------------------------------------------------------------------------
# running estimators on a trial / on files
# ---------------------------------------------------------------------------------------------
def warmup():
    """Compile the numba kernel before anything is timed (cached on disk after the first run)."""
    rng = np.random.default_rng(0)
    a = np.tile([0.0, 0.0, 9.81], (20, 1)) + 0.01 * rng.standard_normal((20, 3))
    estimate_orientation(a, np.zeros((20, 3)), np.tile([0.0, 20.0, -40.0], (20, 1)), rate=100.0)
    estimate_orientation(a, np.zeros((20, 3)), None, rate=100.0)


def evaluate_trial(trial, *, methods=("ours", "vqf", "fusion"), params=None,
                   use_sensor_params: bool = True, keep_errors: bool = False):
    """Run estimators on one BROAD trial and score them with BROAD's metrics.

    Parameters
    ----------
    trial : BroadTrial
        From :func:`motionfusion.io.broad.read_broad`.
    methods : sequence of str
        Estimators (see :data:`~motionfusion.sensors.orientation.METHODS`).
    params : dict, optional
        ``{method: {param: value}}`` passed to :func:`estimate_orientation`.
    use_sensor_params : bool
        Add BROAD's sensor profile (:data:`~motionfusion.io.broad.BROAD_SENSOR_PARAMS`, the
        magnetometer latency) to ``"ours"``; explicit ``params`` win.
    keep_errors : bool
        Also return the per-sample errors (deg) for figures.

    Returns
    -------
    rows : list of dict
        One per method: ``trial, method, total_rmse_deg, heading_rmse_deg,
        inclination_rmse_deg, samples_per_s, seconds, n_samples, n_movement``.
    errors : dict
        Only with ``keep_errors``: ``{method: {"total", "heading", "inclination"}}`` (deg).

    Raises
    ------
    ParameterError
        An unknown method.

    Examples
    --------
    A sensor standing still, tilted by 10° and turned by 30°: every estimator recovers the
    reference from gravity and the magnetic field:

    >>> from motionfusion import rotations as rot
    >>> from motionfusion.io.broad import BroadTrial
    >>> from motionfusion.sensors.imu import ImuStream
    >>> q = rot.multiply(rot.from_axis_angle([0, 0, 1], np.radians(30)), rot.from_axis_angle([1, 0, 0], np.radians(10)))
    >>> n = 1000
    >>> acc = np.tile(rot.rotate(rot.conjugate(q), [0.0, 0.0, 9.81]), (n, 1))
    >>> mag = np.tile(rot.rotate(rot.conjugate(q), [0.0, 20.0, -40.0]), (n, 1))   # µT, ENU
    >>> s = ImuStream(["imu"], rate=100.0, acc=acc, gyr=np.zeros((n, 3)), mag=mag, frame="ENU")
    >>> trial = BroadTrial("still", s, np.tile(q, (n, 1)), None, np.ones(n, bool), 100.0, "", "")
    >>> rows = evaluate_trial(trial, methods=("ours", "madgwick"))
    >>> [(r["method"], round(r["total_rmse_deg"], 3), r["n_movement"]) for r in rows]
    [('ours', 0.0, 1000), ('madgwick', 0.0, 1000)]
    """
    from ..io.broad import BROAD_SENSOR_PARAMS

    params = params or {}
    s = trial.stream
    acc, gyr, mag = s.acc[:, 0], s.gyr[:, 0], s.mag[:, 0]
    rows, errs = [], {}
    if "ours" in methods:
        warmup()
    for m in methods:
        if m not in METHODS:
            raise ParameterError(f"method: unknown orientation estimator {m!r} (choose from {METHODS})")
        p = dict(BROAD_SENSOR_PARAMS) if (m == "ours" and use_sensor_params) else {}
        p.update(params.get(m, {}))
        t0 = time.perf_counter()
        q = estimate_orientation(acc, gyr, mag, rate=s.rate, method=m, **p)
        dt = time.perf_counter() - t0
        r = orientation_rmse(q, trial.opt_quat, trial.movement)
        rows.append({"trial": trial.name, "method": m, **r, "samples_per_s": len(q) / dt,
                     "seconds": dt, "n_samples": int(len(q)), "n_movement": int(trial.movement.sum())})
        if keep_errors:
            e = orientation_errors(q, trial.opt_quat)
            errs[m] = {k: np.degrees(v) for k, v in e.items()}
    return (rows, errs) if keep_errors else rows


def format_table(rows, *, methods=None) -> str:
    """A plain-text table (trial × method: total / heading / inclination RMSE, rate).

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`evaluate_trial`.
    methods : sequence of str, optional
        Only these methods (default all rows).

    Returns
    -------
    table : str
        A header and one line per row; the rate in million samples per second (``-`` if unknown).

    Examples
    --------
    >>> rows = [{"trial": "01_x", "method": "ours", "total_rmse_deg": 1.5, "heading_rmse_deg": 1.0,
    ...          "inclination_rmse_deg": 0.5, "samples_per_s": 2e6}]
    >>> print(format_table(rows))
    trial                                method           total  heading    incl  Msamples/s
    01_x                                 ours             1.500    1.000   0.500       2.000
    """
    lines = [f"{'trial':36s} {'method':14s} {'total':>7s} {'heading':>8s} {'incl':>7s} {'Msamples/s':>11s}"]
    for r in rows:
        if methods and r["method"] not in methods:
            continue
        sps = r.get("samples_per_s", math.nan)
        sps = f"{sps / 1e6:11.3f}" if np.isfinite(sps) else f"{'-':>11s}"
        lines.append(f"{r['trial'][:36]:36s} {r['method']:14s} {r['total_rmse_deg']:7.3f} "
                     f"{r['heading_rmse_deg']:8.3f} {r['inclination_rmse_deg']:7.3f} {sps}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# body-worn sanity checks
# ---------------------------------------------------------------------------------------------
def _moving_mean(x, n):
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(x, size=max(1, int(n)), axis=0, mode="nearest")


def rest_mask(stream: ImuStream, *, gyr_th: float = 0.1, acc_th: float = 0.5, window: float = 0.5,
              gravity: float = 9.81) -> np.ndarray:
    """Samples at which each sensor rests: (N, S) bool.

    Rest = the moving mean (``window`` s) of ‖ω‖ is below ``gyr_th`` rad/s and that of
    |‖a‖ − g| below ``acc_th`` m/s². NaN samples are never at rest.

    Parameters
    ----------
    stream : ImuStream
        With ``acc`` (m/s²) and ``gyr`` (rad/s), N samples of S sensors.
    gyr_th : float
        Angular-speed threshold in rad/s.
    acc_th : float
        Threshold of |‖a‖ − g| in m/s².
    window : float
        Length of the moving means in seconds.
    gravity : float
        g in m/s².

    Returns
    -------
    rest : ndarray of bool, shape (N, S)

    Examples
    --------
    >>> from motionfusion.sensors.imu import ImuStream
    >>> acc = np.zeros((1000, 2, 3)); acc[..., 2] = 9.81               # 10 s at 100 Hz, upright
    >>> q = np.zeros((1000, 2, 4)); q[..., 0] = 1.0
    >>> gyr = np.zeros((1000, 2, 3)); gyr[500:, 1, 0] = 1.0                # the shank turns after 5 s
    >>> rest_mask(ImuStream(["thigh", "shank"], rate=100.0, acc=acc, gyr=gyr, q=q)).sum(axis=0).tolist()
    [1000, 480]
    """
    n = int(round(window * stream.rate))
    gn = np.linalg.norm(stream.gyr, axis=-1)
    ad = np.abs(np.linalg.norm(stream.acc, axis=-1) - gravity)
    bad = np.isnan(gn) | np.isnan(ad)
    gm = _moving_mean(np.where(bad, 1e3, gn), n)
    am = _moving_mean(np.where(bad, 1e3, ad), n)
    return (gm < gyr_th) & (am < acc_th) & ~bad


def rest_inclination(stream: ImuStream, rest=None) -> dict:
    """Angle (deg) between R(q)·a and e_z at rest, per sensor: ``{name: {median, p95, n}}``.

    At rest the specific force is gravity, so a correct orientation puts it on the up axis.

    Parameters
    ----------
    stream : ImuStream
        With ``q`` (sensor → earth), ``acc`` and ``gyr``.
    rest : ndarray of bool, shape (N, S), optional
        Rest samples (default :func:`rest_mask`).

    Returns
    -------
    inclination : dict
        ``{sensor name: {"median": deg, "p95": deg, "n": rest samples}}`` (NaN without rest).

    Raises
    ------
    ParameterError
        The stream has no orientations.

    Examples
    --------
    >>> from motionfusion.sensors.imu import ImuStream
    >>> acc = np.zeros((1000, 2, 3)); acc[..., 2] = 9.81               # 10 s at 100 Hz, upright
    >>> q = np.zeros((1000, 2, 4)); q[..., 0] = 1.0
    >>> q[:, 1] = [np.cos(np.radians(5)), np.sin(np.radians(5)), 0, 0]        # shank estimate 10° off
    >>> r = rest_inclination(ImuStream(["thigh", "shank"], rate=100.0, acc=acc, gyr=0 * acc, q=q))
    >>> round(r["thigh"]["median"], 6), round(r["shank"]["median"], 6), r["shank"]["n"]
    (0.0, 10.0, 1000)
    """
    if stream.q is None:
        raise ParameterError("stream: needs orientations q (run orient_stream first)")
    rest = rest_mask(stream) if rest is None else rest
    up = rot.rotate(stream.q, stream.acc)
    with np.errstate(invalid="ignore", divide="ignore"):
        ang = np.degrees(np.arccos(np.clip(up[..., 2] / np.linalg.norm(up, axis=-1), -1.0, 1.0)))
    out = {}
    for j, name in enumerate(stream.names):
        a = ang[rest[:, j], j]
        a = a[np.isfinite(a)]
        out[name] = {"median": float(np.median(a)) if a.size else math.nan,
                     "p95": float(np.percentile(a, 95)) if a.size else math.nan, "n": int(a.size)}
    return out


def _runs(mask, min_len):
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    st, en = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(a, b) for a, b in zip(st, en) if b - a >= min_len]


def neighbour_rest_drift(stream: ImuStream, pairs, rest=None, *, min_rest: float = 5.0,
                         edge: float = 0.25) -> dict:
    """Drift (deg/min) of the relative orientation of neighbouring segments while both rest.

    For each pair (a, b) and each common rest phase of at least ``min_rest`` s, the relative
    orientation q̄_b ∘ q_a at the start and at the end (``edge`` s inside the phase) must be
    equal; their angle divided by the time between those two samples is the drift. Returns
    ``{"a–b": {"max_deg_per_min", "phases"}}`` (NaN without a long enough common rest; a phase
    with a NaN orientation at either end is not counted).

    Parameters
    ----------
    stream : ImuStream
        With ``q``, ``acc`` and ``gyr``.
    pairs : sequence of (str, str)
        Neighbouring sensors by name.
    rest : ndarray of bool, shape (N, S), optional
        Rest samples (default :func:`rest_mask`).
    min_rest : float
        Shortest common rest phase in seconds.
    edge : float
        Seconds inside the phase at which the relative orientation is read at each end.

    Returns
    -------
    drift : dict
        ``{"a–b": {"max_deg_per_min": float, "phases": int}}``.

    Raises
    ------
    ParameterError
        No orientations, or ``min_rest`` not longer than ``2 · edge``.

    Examples
    --------
    The shank's estimate turns about the vertical by 3°/min while both segments rest:

    >>> from motionfusion import rotations as rot
    >>> from motionfusion.sensors.imu import ImuStream
    >>> acc = np.zeros((1000, 2, 3)); acc[..., 2] = 9.81               # 10 s at 100 Hz, upright
    >>> q = np.zeros((1000, 2, 4)); q[..., 0] = 1.0
    >>> q[:, 1] = rot.from_axis_angle([0, 0, 1], np.radians(3.0) * np.arange(1000) / 100.0 / 60.0)
    >>> s = ImuStream(["thigh", "shank"], rate=100.0, acc=acc, gyr=0 * acc, q=q)
    >>> d = neighbour_rest_drift(s, [("thigh", "shank")])["thigh–shank"]
    >>> round(float(d["max_deg_per_min"]), 6), d["phases"]
    (3.0, 1)
    """
    if stream.q is None:
        raise ParameterError("stream: needs orientations q (run orient_stream first)")
    rest = rest_mask(stream) if rest is None else rest
    e = int(round(edge * stream.rate))
    n_min = int(round(min_rest * stream.rate))
    if n_min <= 2 * e + 1:
        raise ParameterError(f"min_rest ({min_rest} s) must be longer than twice edge ({edge} s)")
    out = {}
    for a, b in pairs:
        ia, ib = stream.names.index(a), stream.names.index(b)
        rel = rot.multiply(rot.conjugate(stream.q[:, ib]), stream.q[:, ia])
        drifts = []
        for x, y in _runs(rest[:, ia] & rest[:, ib], n_min):
            i0, i1 = x + e, y - 1 - e
            d = float(np.degrees(rot.angle_between(rel[i0], rel[i1]))) / ((i1 - i0) / stream.rate / 60.0)
            if np.isfinite(d):
                drifts.append(d)
        out[f"{a}–{b}"] = {"max_deg_per_min": max(drifts) if drifts else math.nan, "phases": len(drifts)}
    return out


def body_sanity(stream: ImuStream, *, pairs=None) -> dict:
    """Both body-worn checks on a stream with orientations: ``{"rest_inclination", "rest_drift"}``.

    Parameters
    ----------
    stream : ImuStream
        With ``q``, ``acc`` and ``gyr``.
    pairs : sequence of (str, str), optional
        Neighbouring sensors (default the qmt recording's neighbours present in the stream).

    Returns
    -------
    checks : dict
        ``{"rest_inclination": …}`` of :func:`rest_inclination` and ``{"rest_drift": …}`` of
        :func:`neighbour_rest_drift`.

    Examples
    --------
    >>> from motionfusion.sensors.imu import ImuStream
    >>> acc = np.zeros((1000, 2, 3)); acc[..., 2] = 9.81               # 10 s at 100 Hz, upright
    >>> q = np.zeros((1000, 2, 4)); q[..., 0] = 1.0
    >>> r = body_sanity(ImuStream(["thigh", "shank"], rate=100.0, acc=acc, gyr=0 * acc, q=q), pairs=[("thigh", "shank")])
    >>> r["rest_inclination"]["shank"]["median"], float(r["rest_drift"]["thigh–shank"]["max_deg_per_min"])
    (0.0, 0.0)
    """
    if pairs is None:
        from ..io.qmt_mat import QMT_NEIGHBOURS

        pairs = [p for p in QMT_NEIGHBOURS if p[0] in stream.names and p[1] in stream.names]
    rest = rest_mask(stream)
    return {"rest_inclination": rest_inclination(stream, rest),
            "rest_drift": neighbour_rest_drift(stream, pairs, rest)}


def _nanmax(values) -> float:
    """Largest finite value (NaN — a segment without rest samples — is skipped; NaN if none)."""
    v = [x for x in values if np.isfinite(x)]
    return float(max(v)) if v else math.nan
