"""IMU orientation from raw accelerometer, gyroscope and magnetometer samples (thesis §2.2.1–2.2.2).

Every inertial feature in this package (the upward direction ĝ of §3.3, the virtual-sensor
comparison of §3.4, the inertial tracking constraints of §4) needs the orientation ``q`` of each
IMU with respect to a common earth frame F_GS. Commercial units (the thesis's Xsens MTx) compute
it on board; raw logs (BROAD, the qmt body-worn recording, phone logs) only give ``a``, ``ω``
and ``μ``. This module turns them into ``q``.

Why our own filter
------------------
* **It is the thesis's method, made explicit.** Helten 2013 §2.2.1 defines F_GS from the
  measured gravity and the horizontal part of the magnetic field (eq. 2.8–2.12) and §2.2.2
  stabilizes it with the integrated rate of turn (eq. 2.13–2.17) in a "predictor/corrector
  scheme using a Kalman filter" — without spelling out the filter. :func:`estimate_orientation`
  with ``method="ours"`` is that filter written down: an error-state (multiplicative) Kalman
  filter whose predictor is eq. 2.13–2.17 and whose correctors are eq. 2.8–2.10 (inclination)
  and eq. 2.11–2.12 (heading), plus the gyroscope bias as a state, rest detection, rejection of
  accelerations far from g and of magnetic disturbances.
* **Its magnetic rules follow physics, not a fit.** The field is judged by its norm and dip
  against a reference learned only while it is trustworthy; the heading runs on the
  gyroscope alone for a bounded time; a new homogeneous field (a new room, a magnet fixed to
  the sensor) is accepted after it stays stable while the sensor turns — the rules of VQF
  (Laidig & Seel 2023), written anew inside the Kalman filter — and an online hard-iron fit
  removes an offset fixed to the sensor where the motion makes it observable. Only three
  parameters (and BROAD's magnetometer latency) were tuned, by leave-one-trial-out
  cross-validation; ``benchmarks/bench_orientation.py`` recomputes it and says where VQF is
  better.
* **It has to be fast.** Body-worn setups run 10–20 IMUs at 50–300 Hz for hours, and the
  retrieval/tracking code runs the estimator inside parameter sweeps. The filter loop is one
  numba kernel (``@numba.njit(cache=True)``) running at several million samples per second on
  one core (``benchmarks/bench_orientation.py``), with no Python in the loop; the kernels are
  in :mod:`._orientation_kernels`, one function per step (predict / rest / gravity /
  magnetometer, like VQF's updateGyr/updateAcc/updateMag).
* **It has to be comparable.** The same call runs the established peers — VQF (Laidig & Seel
  2023, package ``vqf``), x-io Fusion (Madgwick et al. 2020, package ``imufusion``) and the
  Madgwick filter (Madgwick 2010, package ``ahrs``) — on the same arrays, with the same frame
  convention and the same NaN/gap rules, so estimators can be picked or compared per use.

Frames and conventions
----------------------
``q`` maps sensor coordinates F_LS to an East-North-Up earth frame (x = East, y = magnetic
North, z = Up), the convention of BROAD's ``opt_quat``: ``rotate(q, acc) ≈ [0, 0, 9.81]`` at
rest and ``rotate(q, mag) ≈ [0, B_h, B_z]``. The thesis's F_GS (eq. 2.10–2.12: Z = up,
X = horizontal field = North, Y = Z × X = West) is NWU; use :func:`convert_earth_frame` (or
:func:`enu_to_nwu`, :func:`enu_to_ned` and their inverses) to change the earth frame:
``q_NWU = q(−90°, e_z) ∘ q_ENU`` and ``q_NED = q(180°, (e_x + e_y)/√2) ∘ q_ENU``.
In 6-D mode (no magnetometer) the heading is arbitrary but consistent over time: the initial
heading puts the sensor's x axis (projected onto the horizontal plane) on East.

References
----------
* T. Helten, *Processing and Tracking Human Motions Using Optical, Inertial, and Depth Sensors*,
  PhD thesis, Saarland University 2013, §2.2.1–2.2.2, eq. 2.8–2.17.
* D. Laidig, T. Seel, "VQF: Highly accurate IMU orientation estimation with bias estimation and
  magnetic disturbance rejection", Information Fusion 91:187–204, 2023.
* S. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic sensor
  arrays", technical report, University of Bristol, 2010.
* S. Madgwick, S. Wilson, R. Turk, J. Burridge, C. Kapatos, R. Vaidyanathan, "An extended
  complementary filter for full-body MARG orientation estimation", IEEE/ASME Trans.
  Mechatronics 25(4):2054–2064, 2020 — the algorithm of x-io's Fusion library.
* F. L. Markley, "Attitude error representations for Kalman filtering", J. Guidance, Control,
  and Dynamics 26(2), 2003 (the multiplicative error state used here).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError
from . import _orientation_kernels as _kern
from .imu import ImuStream

__all__ = [
    "METHODS", "DEFAULT_PARAMS", "estimate_orientation", "orient_stream",
    "orientation_from_acc_mag", "orientation_from_acc",
    "convert_earth_frame", "enu_to_ned", "ned_to_enu", "enu_to_nwu", "nwu_to_enu",
    "FLAG_INITIALIZED", "FLAG_REST", "FLAG_ACC_USED", "FLAG_MAG_USED", "FLAG_MAG_DISTURBED",
    "FLAG_GYR_INVALID", "FLAG_IMPOSSIBLE", "FLAG_HARD_IRON", "PLAUSIBLE_LIMITS",
    "ImplausibleSampleWarning",
]

METHODS = ("ours", "vqf", "vqf_offline", "fusion", "madgwick")

# bits of the ``flags`` array returned with ``return_info=True`` (method "ours")
FLAG_INITIALIZED = _kern.F_INIT      #: the state was initialized at or before this sample
FLAG_REST = _kern.F_REST             #: rest detected: the zero-rate update of the bias was applied
FLAG_ACC_USED = _kern.F_ACC          #: the accelerometer (inclination) correction was applied
FLAG_MAG_USED = _kern.F_MAG          #: the magnetometer (heading) correction was applied
FLAG_MAG_DISTURBED = _kern.F_MAG_DIST  #: the field was judged disturbed (norm/dip vs. the reference)
FLAG_GYR_INVALID = _kern.F_GYR_INVALID  #: no usable gyroscope sample (NaN, time gap or saturation)
FLAG_IMPOSSIBLE = _kern.F_IMPOSSIBLE  #: a value beyond the plausible range was treated as missing
FLAG_HARD_IRON = _kern.F_HARD_IRON   #: the estimated hard-iron offset was subtracted from μ

#: Physically impossible magnitudes, per axis: beyond any MEMS sensor's range (accelerometers
#: reach ±200 g in high-g parts, gyroscopes ±4000 °/s ≈ 70 rad/s). A value beyond this (or
#: beyond 1.5 × ``acc_range``/``gyr_range`` when given) is a glitch — a bit flip, a parser or
#: transmission error — and is treated as a missing sample (NaN) with an
#: :class:`ImplausibleSampleWarning`. The magnetometer's unit is free, so its limit is relative:
#: 100 × the median field norm of the recording.
PLAUSIBLE_LIMITS = {"acc": 2000.0, "gyr": 100.0, "mag_relative": 100.0}


class ImplausibleSampleWarning(RuntimeWarning):
    """Input samples beyond a sensor's physical range were treated as missing (NaN)."""


#: Parameters of ``method="ours"`` with their defaults (SI units; densities are per √Hz).
#: Physical and sensor-data-sheet values where they exist; the few that were tuned are marked
#: "(CV)": they were chosen by leave-one-trial-out cross-validation over the five BROAD
#: trials in ``../shared/data/imu_broad`` (``benchmarks/bench_orientation.py`` recomputes it).
#: The magnetic disturbance rules follow VQF's defaults (Laidig & Seel 2023), not a fit.
DEFAULT_PARAMS = {
    # process model (predictor, eq. 2.13–2.17)
    "gyr_noise": 0.1,           # rad/s/√Hz   attitude process noise (gyro noise + model errors)
    "gyr_scale_noise": 5e-4,    # 1/√Hz       extra noise ∝ |ω| (scale-factor/misalignment errors)
    "bias_noise": 1e-4,         # rad/s/√s    random walk of the gyroscope bias
    "bias_init_sigma": 0.07,    # rad/s       prior std of the bias (also the cap of its variance)
    "bias_max": 2.0 * math.pi / 180,         # rad/s  |b_i| is clipped to this
    "init_sigma": 1.6,          # rad         prior std of the initial inclination/heading
    # accelerometer corrector (eq. 2.8–2.10)
    "gravity": 9.81,            # m/s²        |g|
    "acc_tau": 1.5,             # s           time constant of each of the two low-pass stages (CV)
    "acc_noise": 0.07,          # rad·√s      inclination measurement noise density (CV)
    "acc_reject": 2.0,          # m/s²        skip the update if |‖ā_E‖ − g| exceeds this
    # magnetometer corrector (eq. 2.11–2.12) and magnetic disturbances
    "mag_noise": 0.47,          # rad·√s      heading measurement noise density
    "mag_norm_th": 0.1,         # 1           disturbed if |norm/ref − 1| exceeds this
    "mag_dip_th": 10.0 * math.pi / 180,  # rad  disturbed if the dip differs more from the ref
    "mag_current_tau": 0.05,    # s           low-pass of the current norm and dip
    "mag_ref_tau": 20.0,        # s           reference norm/dip adapt with this (undisturbed only)
    "mag_min_undisturbed": 0.5,  # s          undisturbed this long before the field is used again
    "mag_max_reject": 60.0,     # s           longest gyro-only heading; then the field is used
    "mag_reject_factor": 2.0,   # 1           ... with its noise × this factor
    "mag_new_time": 20.0,       # s           a stable new field is accepted after this much rotation
    "mag_new_min_gyr": 20.0 * math.pi / 180,  # rad/s  rotation counted for new-field acceptance
    "mag_tau_min": 9.0,         # s           the heading never converges faster (once known; VQF's tauMag)
    "mag_bias_gain": 0.0,       # 1           gain of the heading update on the bias (CV)
    "mag_delay": 0.0,           # s           latency of the magnetometer w.r.t. the gyroscope
    "hard_iron_tau": 10.0,      # s           forgetting time of the online hard-iron fit (0: off) (CV)
    "hard_iron_max_sigma": 0.01,  # 1         the offset is used while its std < this × |field|
    # rest detection → zero-rate bias update
    "rest_gyr_th": 2.0 * math.pi / 180,  # rad/s  max deviation of ω from its low-pass
    "rest_acc_th": 0.5,         # m/s²        max deviation of a from its low-pass
    "rest_min_t": 1.5,          # s           rest must last this long
    "rest_tau": 0.5,            # s           low-pass time constant of the rest detector
    "rest_noise": 1.4e-4,       # rad/s/√Hz   gyro white noise: floor of the zero-rate update noise
    "rest_gate": 5.0,           # σ           innovation gate of the zero-rate update
    "rest_gate_timeout": 5.0,   # s           rest that fails the gate this long is trusted
    "motion_bias_gain": 1.0,    # 1           gain factor of the bias in the inclination update
    # robustness
    "max_dt": 0.0,              # s           dt above this is a gap (0 → 5 / rate)
    "gap_rate": 1.0,            # rad/s       attitude std growth during gaps/saturation
    "gyr_range": 0.0,           # rad/s       saturation level of the gyroscope (0: unknown)
    "acc_range": 0.0,           # m/s²        saturation level of the accelerometer (0: unknown)
}
_PARAM_ORDER = tuple(DEFAULT_PARAMS)
# every kernel parameter has a user-facing default and vice versa (checked at import: a
# renamed field would otherwise surface only as a numba typing error)
if set(_PARAM_ORDER) != set(_kern.Params._fields):
    raise ImportError(f"DEFAULT_PARAMS and Params differ: {set(_PARAM_ORDER) ^ set(_kern.Params._fields)}")


# ---------------------------------------------------------------------------------------------
# earth-frame conversions
# ---------------------------------------------------------------------------------------------
_S2 = math.sqrt(0.5)
# q_dst_src for earth frames: v_dst = rotate(Q, v_src)
_EARTH = {
    ("ENU", "NWU"): np.array([_S2, 0.0, 0.0, -_S2]),   # −90° about Up: (x, y, z) → (y, −x, z)
    ("ENU", "NED"): np.array([0.0, _S2, _S2, 0.0]),     # π about (1,1,0)/√2: (x, y, z) → (y, x, −z)
}


def _earth_q(src: str, dst: str) -> np.ndarray:
    src, dst = src.upper(), dst.upper()
    if src == dst:
        return np.array([1.0, 0.0, 0.0, 0.0])
    if (src, dst) in _EARTH:
        return _EARTH[(src, dst)]
    if (dst, src) in _EARTH:
        return rot.conjugate(_EARTH[(dst, src)])
    if "ENU" not in (src, dst):
        return rot.multiply(_earth_q("ENU", dst), _earth_q(src, "ENU"))
    raise ParameterError(f"unknown earth frame {src!r} or {dst!r} (use 'ENU', 'NED' or 'NWU')")


def convert_earth_frame(q, *, src: str = "ENU", dst: str = "NED") -> np.ndarray:
    """Re-express sensor→earth quaternions in another earth frame.

    ``q_dst = Q_dst_src ∘ q_src`` with the constant rotation ``Q_dst_src`` between the earth
    frames (ENU: x East, y North, z Up; NED: x North, y East, z Down; NWU: x North, y West,
    z Up — the thesis's F_GS of eq. 2.10–2.12). The sensor frame is unchanged.

    Parameters
    ----------
    q : array_like (..., 4)
        Sensor → ``src`` quaternions (w, x, y, z). NaN propagates.
    src, dst : {"ENU", "NED", "NWU"}

    Examples
    --------
    >>> import numpy as np
    >>> q_enu = np.array([1.0, 0.0, 0.0, 0.0])      # sensor axes = East, North, Up
    >>> np.round(convert_earth_frame(q_enu, src="ENU", dst="NED"), 4)
    array([0.    , 0.7071, 0.7071, 0.    ])
    """
    return rot.multiply(_earth_q(src, dst), np.asarray(q, dtype=float))


def enu_to_ned(q):
    """Sensor→ENU to sensor→NED: ``q(π, (1,1,0)/√2) ∘ q`` (x↔y, z flipped).

    Examples
    --------
    >>> import numpy as np
    >>> np.allclose(ned_to_enu(enu_to_ned([1.0, 0, 0, 0])), [1, 0, 0, 0])
    True
    """
    return convert_earth_frame(q, src="ENU", dst="NED")


def ned_to_enu(q):
    """Sensor→NED to sensor→ENU (inverse of :func:`enu_to_ned`).

    Examples
    --------
    >>> import numpy as np
    >>> np.round(ned_to_enu([1.0, 0, 0, 0]), 4)    # NED axes seen from ENU (q ≡ −q)
    array([ 0.    , -0.7071, -0.7071,  0.    ])
    """
    return convert_earth_frame(q, src="NED", dst="ENU")


def enu_to_nwu(q):
    """Sensor→ENU to sensor→NWU (the thesis's F_GS): ``q(−90°, z) ∘ q``.

    Examples
    --------
    >>> import numpy as np
    >>> np.round(enu_to_nwu([1.0, 0, 0, 0]), 4)
    array([ 0.7071,  0.    ,  0.    , -0.7071])
    """
    return convert_earth_frame(q, src="ENU", dst="NWU")


def nwu_to_enu(q):
    """Sensor→NWU to sensor→ENU: ``q(+90°, z) ∘ q`` (BROAD's premultiplication).

    Examples
    --------
    >>> import numpy as np
    >>> np.allclose(nwu_to_enu(enu_to_nwu([1.0, 0, 0, 0])), [1, 0, 0, 0])
    True
    """
    return convert_earth_frame(q, src="NWU", dst="ENU")


# ---------------------------------------------------------------------------------------------
# static orientation from one acc/mag sample (eq. 2.8–2.12)
# ---------------------------------------------------------------------------------------------
def orientation_from_acc_mag(acc, mag) -> np.ndarray:
    """Sensor→ENU orientation from gravity and the horizontal magnetic field (eq. 2.8–2.12).

    With the motion acceleration neglected (eq. 2.8) the up axis is ĝ = a/‖a‖ (eq. 2.9–2.10);
    the horizontal part of the field μ⊥g = μ − ĝ⟨μ, ĝ⟩ (eq. 2.11) gives North
    N = μ⊥g/‖μ⊥g‖ (eq. 2.12), and East = N × Up. The rows (E, N, U), written in sensor
    coordinates, form the matrix that maps F_LS → ENU. (The thesis's X := N, Y := Z × X is
    NWU; see :func:`enu_to_nwu`.)

    Parameters
    ----------
    acc, mag : array_like (..., 3)
        Specific force (m/s², +g on the up axis at rest) and magnetic field (any unit).

    Returns
    -------
    q : ndarray (..., 4)
        Unit quaternions, w ≥ 0; NaN where an input is NaN, zero, or the two are parallel.

    Examples
    --------
    Lying flat with the x axis pointing North (field: North and down):

    >>> import numpy as np
    >>> q = orientation_from_acc_mag([0, 0, 9.81], [16.0, 0, -41.0])
    >>> np.round(q, 4)                     # 90° about Up: x_s → North
    array([0.7071, 0.    , 0.    , 0.7071])
    """
    acc = np.asarray(acc, dtype=float)
    mag = np.asarray(mag, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        up = acc / np.linalg.norm(acc, axis=-1, keepdims=True)
        mh = mag - up * np.sum(mag * up, axis=-1, keepdims=True)
        north = mh / np.linalg.norm(mh, axis=-1, keepdims=True)
    east = np.cross(north, up)
    M = np.stack([east, north, up], axis=-2)
    bad = ~np.isfinite(M).all(axis=(-2, -1))
    M = np.where(bad[..., None, None], np.eye(3), M)
    q = rot.from_matrix(M)
    return np.where(bad[..., None], np.nan, q)


def orientation_from_acc(acc) -> np.ndarray:
    """Sensor→earth inclination from gravity alone (6-D, eq. 2.8–2.10), zero heading.

    The shortest rotation taking ĝ = a/‖a‖ to the up axis; the sensor's x axis then lies in
    the vertical East–Up plane (its horizontal projection points East), which fixes the
    otherwise arbitrary heading.

    Parameters
    ----------
    acc : array_like (..., 3)
        Specific force (m/s²).

    Returns
    -------
    q : ndarray (..., 4)
        Sensor → earth quaternions (zero heading).

    Examples
    --------
    >>> import numpy as np
    >>> np.round(orientation_from_acc([0, 0, 9.81]), 4)
    array([1., 0., 0., 0.])
    """
    acc = np.asarray(acc, dtype=float)
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), acc.shape)
    return rot.from_two_vectors(acc, up)


# ---------------------------------------------------------------------------------------------
# input checking shared by all methods
# ---------------------------------------------------------------------------------------------
def _check_vec(name, a, n=None):
    if a is None:
        return None
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ParameterError(f"{name}: expected shape (samples, 3), got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ParameterError(f"{name}: {a.shape[0]} samples, acc has {n}")
    return np.ascontiguousarray(a)


def _screen_impossible(acc, gyr, mag, params):
    """Rows with a value beyond :data:`PLAUSIBLE_LIMITS` (or ±inf) → NaN, counted and warned.

    Returns ``(acc, gyr, mag, bad)`` with copies where something was replaced and ``bad`` (N,)
    bool marking the affected samples.
    """
    lim = {"acc": PLAUSIBLE_LIMITS["acc"], "gyr": PLAUSIBLE_LIMITS["gyr"]}
    for f, key in (("acc", "acc_range"), ("gyr", "gyr_range")):
        r = params.get(key, 0.0)
        try:
            r = float(r)
        except (TypeError, ValueError):
            r = 0.0
        if r > 0 and np.isfinite(r):
            lim[f] = min(lim[f], 1.5 * r)
    if mag is not None:
        # the median field norm (of ≤ 2000 evenly spaced samples: a robust scale, cheaply)
        sub = mag[:: max(1, mag.shape[0] // 2000)]
        sub = sub[np.isfinite(sub).all(axis=1)]
        nm = np.sqrt(np.einsum("ij,ij->i", sub, sub)) if sub.size else np.zeros(0)
        nm = nm[nm > 0]
        lim["mag"] = PLAUSIBLE_LIMITS["mag_relative"] * float(np.median(nm)) if nm.size else np.inf
    out, bad_any, counts = {}, np.zeros(acc.shape[0], bool), {}
    for f, x in (("acc", acc), ("gyr", gyr), ("mag", mag)):
        if x is None:
            out[f] = None
            continue
        bad = np.zeros(x.shape[0], bool)
        # ±inf included; NaN is a missing sample, not an impossible one (one numba pass)
        c = _kern.beyond(x, float(lim[f]), bad)
        if c:
            x = x.copy()
            x[bad] = np.nan
            counts[f] = int(c)
            bad_any |= bad
        out[f] = x
    if counts:
        units = {"acc": "m/s²", "gyr": "rad/s", "mag": "(100 × the median field norm)"}
        what = "; ".join(f"{f}: {c} sample(s) beyond ±{lim[f]:.4g} {units[f]}" for f, c in counts.items())
        warnings.warn(f"physically impossible samples treated as missing (NaN) — {what}",
                      ImplausibleSampleWarning, stacklevel=4)
    return out["acc"], out["gyr"], out["mag"], bad_any, counts


def _time_steps(n, rate, t):
    """dt per sample (dt[0] = 1/rate) and the nominal rate, from ``rate`` or stamps ``t``."""
    if t is None:
        if rate is None or not (np.isfinite(rate) and rate > 0):
            raise ParameterError(f"rate: a positive sampling rate in Hz is required (got {rate!r}), "
                             "or give the time stamps t")
        return np.full(n, 1.0 / float(rate)), float(rate)
    t = np.asarray(t, dtype=float)
    if t.shape != (n,):
        raise ParameterError(f"t: expected shape ({n},) like acc, got {t.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        raise ParameterError(f"t: time stamp at sample {int(np.argmax(bad))} is not finite")
    dt = np.empty(n)
    dt[1:] = np.diff(t)
    nonpos = np.flatnonzero(dt[1:] <= 0)
    if nonpos.size:
        i = int(nonpos[0]) + 1
        raise ParameterError(f"t: time stamps must increase; t[{i}] = {t[i]!r} <= t[{i - 1}] = {t[i - 1]!r}")
    med = float(np.median(dt[1:])) if n > 1 else (1.0 / rate if rate else 0.01)
    if rate is None:
        rate = 1.0 / med
    dt[0] = 1.0 / float(rate)
    return dt, float(rate)


def _params(params, rate) -> _kern.Params:
    """User parameters (dict, SI) → the kernel's NamedTuple (``mag_delay`` in samples)."""
    unknown = set(params) - set(DEFAULT_PARAMS)
    if unknown:
        raise ParameterError(f"unknown parameter(s) {sorted(unknown)} for method 'ours' "
                             f"(known: {', '.join(_PARAM_ORDER)})")
    p = dict(DEFAULT_PARAMS)
    for k, v in params.items():
        try:
            p[k] = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"parameter {k}: expected a number, got {v!r}") from None
    if p["max_dt"] <= 0:
        p["max_dt"] = 5.0 / rate
    if not 0 <= p["mag_delay"] * rate <= 1000:
        raise ParameterError(f"parameter mag_delay must be between 0 and 1000 samples, got {p['mag_delay']!r} s")
    for k in ("gyr_noise", "acc_noise", "mag_noise", "rest_tau", "mag_ref_tau", "rest_noise",
              "gravity", "bias_init_sigma", "init_sigma", "acc_tau", "mag_reject_factor",
              "hard_iron_max_sigma"):
        if not p[k] > 0:
            raise ParameterError(f"parameter {k} must be positive, got {p[k]!r}")
    # every other parameter is a noise density, threshold, time or level: ≥ 0 (+inf disables a
    # test); NaN or a negative value would silently disable or invert a step of the filter
    for k in _PARAM_ORDER:
        if not p[k] >= 0:
            raise ParameterError(f"parameter {k} must be >= 0, got {p[k]!r}")
    p["mag_delay"] = float(p["mag_delay"] * rate)  # samples, fractional (interpolated in the kernel)
    return _kern.Params(**p)


# ---------------------------------------------------------------------------------------------
# the estimators
# ---------------------------------------------------------------------------------------------
def _ours(acc, gyr, mag, dt, rate, params, impossible=None):
    n = acc.shape[0]
    prm = _params(params, rate)
    q = np.empty((n, 4))
    b = np.empty((n, 3))
    flags = np.zeros(n, dtype=np.uint8)
    if impossible is not None:
        flags[impossible] = FLAG_IMPOSSIBLE
    use_mag = mag is not None
    mag_arr = mag if use_mag else np.zeros((1, 3))
    o = np.empty((n, 3))
    _kern.run_filter(acc, gyr, mag_arr, dt, use_mag, prm, q, b, o, flags)
    return q, {"bias": b, "flags": flags, "mag_offset": o}


def _fill_for_peer(acc, gyr, mag):
    """NaN → 0 for the peers: VQF, Fusion and ahrs skip zero acc/mag vectors; ω = 0 holds q."""
    out = []
    for a in (acc, gyr, mag):
        if a is None:
            out.append(None)
            continue
        bad = np.isnan(a).any(axis=1)
        if bad.any():
            a = a.copy()
            a[bad] = 0.0
        out.append(np.ascontiguousarray(a))
    return out


def _require_uniform(method, dt):
    if dt.size > 1 and (dt[1:].max() - dt[1:].min()) > 1e-3 * dt[1:].mean():
        i = int(np.argmax(np.abs(dt[1:] - np.median(dt[1:])))) + 1
        raise ParameterError(f"t: method {method!r} needs uniformly sampled data, but the step before "
                         f"sample {i} is {dt[i]:.6g} s (median {np.median(dt[1:]):.6g} s); use "
                         "method='ours' or resample")


def _vqf(acc, gyr, mag, dt, rate, params, offline=False):
    import vqf as _vqflib

    _require_uniform("vqf_offline" if offline else "vqf", dt)
    acc0, gyr0, mag0 = _fill_for_peer(acc, gyr, mag)
    ts = 1.0 / rate
    if offline:
        out = _vqflib.offlineVQF(gyr0, acc0, mag0, ts, dict(params) or None)
    else:
        f = _vqflib.VQF(ts, **params)
        out = f.updateBatch(gyr0, acc0, mag0) if mag0 is not None else f.updateBatch(gyr0, acc0)
    q = out["quat9D"] if mag0 is not None else out["quat6D"]  # VQF's earth frame is ENU
    info = {"bias": out["bias"], "rest": out["restDetected"]}
    if mag0 is not None:
        info["mag_disturbed"] = out["magDistDetected"]
    return np.asarray(q, dtype=float), info


_FUSION_DEFAULTS = {"gain": 0.5, "gyroscope_range": 2000.0, "acceleration_rejection": 10.0,
                    "magnetic_rejection": 10.0, "rejection_timeout_s": 5.0, "bias": True,
                    "bias_threshold": 3.0, "bias_period": 3.0}


def _fusion(acc, gyr, mag, dt, rate, params):
    import imufusion

    unknown = set(params) - set(_FUSION_DEFAULTS)
    if unknown:
        raise ParameterError(f"unknown parameter(s) {sorted(unknown)} for method 'fusion' "
                         f"(known: {', '.join(_FUSION_DEFAULTS)})")
    p = dict(_FUSION_DEFAULTS, **params)
    acc0, gyr0, mag0 = _fill_for_peer(acc, gyr, mag)
    # the AhrsSettings constructor ignores keywords in imufusion 1.3: set attributes explicitly
    s = imufusion.AhrsSettings()
    s.convention = imufusion.CONVENTION_ENU
    s.sample_rate = rate
    s.gain = p["gain"]
    s.gyroscope_range = p["gyroscope_range"]
    s.acceleration_rejection = p["acceleration_rejection"]
    s.magnetic_rejection = p["magnetic_rejection"]
    s.rejection_timeout = int(round(p["rejection_timeout_s"] * rate))
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(s)
    bias = None
    if p["bias"]:
        bs = imufusion.BiasSettings()
        bs.sample_rate = rate
        bs.stationary_threshold = p["bias_threshold"]
        bs.stationary_period = p["bias_period"]
        bias = imufusion.Bias()
        bias.set_settings(bs)
    g = np.degrees(gyr0)             # Fusion: deg/s, g, any magnetometer unit
    a = acc0 / 9.80665
    n = acc.shape[0]
    q = np.empty((n, 4))
    uniform = dt.size < 2 or (dt[1:].max() - dt[1:].min()) <= 1e-3 * dt[1:].mean()
    for i in range(n):
        gi = bias.update(g[i]) if bias is not None else g[i]
        if not uniform:
            ahrs.set_sample_period(float(dt[i]))
        if mag0 is not None:
            ahrs.update(gi, a[i], mag0[i])
        else:
            ahrs.update_no_magnetometer(gi, a[i])
        q[i] = ahrs.get_quaternion()
    return q, {}


def _madgwick(acc, gyr, mag, dt, rate, params):
    from ahrs.filters import Madgwick

    unknown = set(params) - {"beta"}
    if unknown:
        raise ParameterError(f"unknown parameter(s) {sorted(unknown)} for method 'madgwick' (known: beta)")
    beta = float(params.get("beta", 0.12))     # BROAD's TAGP value
    acc0, gyr0, mag0 = _fill_for_peer(acc, gyr, mag)
    n = acc.shape[0]
    f = Madgwick(frequency=rate, gain=beta)
    # ahrs' Madgwick uses an NWU earth frame (gravity +z, field in the x–z plane). Start, like
    # BROAD's process_data.py, from the static acc/mag orientation (here written in NWU) of the
    # first usable accelerometer sample; without a usable field there, from gravity alone (a
    # missing field must not make the start — and with it every later sample — NaN).
    acc_ok = np.linalg.norm(acc0, axis=1) > 0
    if not acc_ok.any():
        return np.full((n, 4), np.nan), {}
    i0 = int(np.argmax(acc_ok))
    q0 = None
    if mag0 is not None and np.any(mag0[i0]):
        q0 = orientation_from_acc_mag(acc0[i0], mag0[i0])
    if q0 is None or np.isnan(q0).any():
        q0 = orientation_from_acc(acc0[i0])
    q = np.empty((n, 4))
    qc = enu_to_nwu(q0)
    q[:i0] = np.nan
    q[i0] = qc
    for i in range(i0 + 1, n):
        if mag0 is not None and np.any(mag0[i]):
            qc = f.updateMARG(qc, gyr0[i], acc0[i], mag0[i], dt=float(dt[i]))
        else:
            qc = f.updateIMU(qc, gyr0[i], acc0[i], dt=float(dt[i]))
        q[i] = qc
    return nwu_to_enu(q), {}


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------
def estimate_orientation(acc, gyr, mag=None, *, rate=None, t=None, method: str = "ours",
                         return_info: bool = False, **params):
    r"""Sensor → ENU orientation of one IMU from raw samples.

    ``method="ours"`` is the predictor/corrector of Helten 2013 §2.2.2 written as an
    error-state (multiplicative) Kalman filter. State: q (sensor → ENU) and the gyroscope bias
    b; error state δx = (δθ, δb) ∈ ℝ⁶ with q_true = exp(δθ) ∘ q, δθ in the earth frame, and
    covariance P (6 × 6). Per sample k (Δt = t_k − t_{k−1}):

    * **Predictor** (eq. 2.13–2.17). The thesis integrates the axes of F_GS as seen from the
      sensor, Ẋ = −ω_GS × X with ω_GS = q[ω]; for ω constant over the step this is exactly
      q_k = q_{k−1} ∘ exp((ω_k − b) Δt). Covariance: P ← Φ P Φᵀ + Q with
      Φ = [[I, −R(q)Δt], [0, I]] and Q = diag((σ_ω² + σ_s²‖ω‖²)Δt · I, σ_b²Δt · I)
      (``gyr_noise``, ``gyr_scale_noise``, ``bias_noise``).
    * **Inclination corrector** (eq. 2.8–2.10, g ≈ a). The earth-frame specific force
      a_E = q[a] is low-passed by two first-order stages (``acc_tau`` each) to ā_E: the
      motion part m of a = q̄[m + g] is the derivative of a velocity and averages out in the
      earth frame (the idea of VQF's inertial-frame low-pass, Laidig & Seel 2023), the
      gravity part does not. For the first ``acc_tau`` seconds (and after a gap) each stage
      is the running time-average of its input, so a sample weighs its Δt at any rate (a
      stage started at its first sample would hold that one sample, motion included, for
      ~2 ``acc_tau``, and the inclination would lock onto it). The rotation vector taking ā_E onto e_z,
      (ā_y, −ā_x)·θ/(‖ā‖ sin θ), measures (δθ_x, δθ_y) with variance σ_a²/Δt
      (``acc_noise``). It is skipped while |‖ā_E‖ − g| > ``acc_reject`` (sustained
      acceleration far from g) and for 2 ``acc_tau`` after a saturated sample
      (``acc_range``). The low-pass state is rotated with every correction, so corrections
      are not fed back.
    * **Heading corrector** (eq. 2.11–2.12). The horizontal part of μ_E = q[μ] must point
      North, so ψ = atan2(μ_E,x, μ_E,y) measures δθ_z (variance σ_μ²/Δt, ``mag_noise``); it
      corrects the heading only (and the bias with gain ``mag_bias_gain``), never the
      inclination, and once the heading is acquired never faster than the time constant
      ``mag_tau_min``. With ``mag_delay`` > 0 (a sensor property: BROAD's magnetometer lags
      by 35 ms), μ_k is rotated with the orientation of ``mag_delay``·rate samples earlier
      (a fraction of a sample interpolated between the two neighbouring orientations).
    * **Magnetic disturbances** (after VQF's rules, Laidig & Seel 2023; our implementation).
      The field's norm and dip angle (low-passed, ``mag_current_tau``) are compared with a
      reference that is learned (``mag_ref_tau``) only while the field is judged undisturbed:
      a relative norm change above ``mag_norm_th`` or a dip change above ``mag_dip_th``
      marks it disturbed, and the heading then runs on the gyroscope alone — for at most
      ``mag_max_reject`` s, after which the field is used with its noise × ``mag_reject_factor``.
      A field that stays stable (within the same thresholds of a running candidate) during
      ``mag_new_time`` s of rotation (≥ ``mag_new_min_gyr``) is accepted as a new homogeneous
      field: a magnet fixed to the sensor or a new room shifts the field for good.
      **Hard iron**: with ``hard_iron_tau`` > 0 a recursive least-squares sphere fit
      |μ − o|² = r² (forgetting time ``hard_iron_tau``) estimates the offset o while the
      sensor turns; while it is determined (std below ``hard_iron_max_sigma`` × |μ|) and
      consistent, μ − o replaces a raw field that fails the disturbance test but passes it
      after the correction (returned as ``info["mag_offset"]``).
    * **Bias.** Observable through the correctors via the cross-covariance (its gain there
      scaled by ``motion_bias_gain``/``mag_bias_gain``, a partial update with consistent
      covariance); in
      addition a zero-rate update z = ω − b is applied at rest: ω and a within
      ``rest_gyr_th``/``rest_acc_th`` of their low-pass (``rest_tau``) for ``rest_min_t`` s,
      and the low-passed rate within ``rest_gate`` σ of the bias (so that the slow start of a
      motion is not taken for bias; a rest failing the gate for ``rest_gate_timeout`` s widens
      the bias variance instead). Its noise variance is the running variance of ω about its
      low-pass (sway and tremor of a body-worn sensor), at least ``rest_noise``²/Δt.

    Measurements are applied as sequential scalar updates, then q ← exp(δθ) ∘ q and
    b ← b + δb (clipped to ±``bias_max``). Noises are densities, so the behaviour does not
    depend on the sampling rate. Of the defaults (:data:`DEFAULT_PARAMS`) only ``acc_tau``,
    ``acc_noise`` and ``hard_iron_tau`` (and BROAD's ``mag_delay``) were tuned, by
    leave-one-trial-out cross-validation over five BROAD trials
    (``benchmarks/bench_orientation.py``); the rest are physical, data-sheet or VQF values.

    Parameters
    ----------
    acc : array_like (N, 3)
        Specific force in m/s² in the sensor frame (+9.81 on the up axis at rest).
    gyr : array_like (N, 3)
        Angular rate in rad/s in the sensor frame, **with** its bias (it is estimated).
    mag : array_like (N, 3), optional
        Magnetic field (µT, any unit works). ``None`` → 6-D mode: the heading starts with the
        sensor's x axis pointing East and then follows the gyroscope only.
    rate : float, optional
        Sampling rate in Hz. Required unless ``t`` is given.
    t : array_like (N,), optional
        Time stamps in s (strictly increasing). Irregular steps are integrated with their own
        Δt; a step above ``max_dt`` (default 5/rate) is a gap (see Notes). Only ``"ours"``,
        ``"fusion"`` and ``"madgwick"`` accept irregular stamps.
    method : {"ours", "vqf", "vqf_offline", "fusion", "madgwick"}
        ``"vqf"``: VQF (Laidig & Seel 2023), causal; ``"vqf_offline"``: its acausal offline
        variant; ``"fusion"``: x-io Fusion AHRS (Madgwick et al. 2020) with its gyroscope
        bias module; ``"madgwick"``: Madgwick 2010 gradient-descent filter (``ahrs``),
        β = 0.12 (BROAD's TAGP), started from the acc/mag orientation of the first sample.
    return_info : bool
        Also return a dict of internal signals: for every method ``impossible`` (samples
        treated as missing, per field); ``"ours"``: ``bias`` (N, 3) in rad/s, ``mag_offset``
        (N, 3) (hard-iron estimate in the unit of ``mag``, NaN while not determined) and
        ``flags`` (N,) uint8 with the ``FLAG_*`` bits; VQF: ``bias``, ``rest``,
        ``mag_disturbed``.
    **params
        Method parameters. ``"ours"``: see :data:`DEFAULT_PARAMS`; ``"vqf"``: VQF keyword
        arguments (``tauAcc``, ``tauMag``, …); ``"fusion"``: ``gain``, ``gyroscope_range``
        (deg/s), ``acceleration_rejection``, ``magnetic_rejection`` (deg),
        ``rejection_timeout_s``, ``bias`` (bool); ``"madgwick"``: ``beta``.

    Returns
    -------
    q : ndarray (N, 4)
        Unit quaternions (w, x, y, z), sensor → ENU. NaN before the first usable sample.
    info : dict
        Only with ``return_info=True``.

    Notes
    -----
    Real logs (``"ours"``; the peers get the same rules where their libraries allow):

    * **Impossible samples** (every method): a value beyond :data:`PLAUSIBLE_LIMITS` (or
      1.5 × ``acc_range``/``gyr_range`` when given), ±inf included, makes that sample of that
      sensor missing (NaN), with one :class:`ImplausibleSampleWarning` counting them;
      ``"ours"`` flags the samples ``FLAG_IMPOSSIBLE``.
    * **NaN acc / mag sample**: that correction is skipped for the sample (a NaN mag for a
      stretch of time means gyro-only heading; when the field returns, the grown heading
      variance lets it pull the heading back). A magnetometer missing at the start gives a
      6-D start; the heading is acquired from the first usable field.
    * **NaN gyr samples**: a run of at most ``max_dt`` s is bridged by holding the last
      valid rate (attitude variance + (``gap_rate``·Δt)²); a longer run, or a **time-stamp
      gap** (Δt > ``max_dt``), integrates no rotation, grows the attitude variance by
      (``gap_rate``·Δt)² (capped at π²) and restarts the accelerometer low-pass and the rest
      detector, so that acc/mag pull the estimate back quickly. Both are flagged
      ``FLAG_GYR_INVALID``.
    * **Saturation**: with ``gyr_range`` > 0 a sample with |ω_i| ≥ ``gyr_range`` is
      integrated but inflates the attitude variance like a gap (``FLAG_GYR_INVALID``); with
      ``acc_range`` > 0 the inclination update pauses for 2 ``acc_tau`` after a sample with
      |a_i| ≥ ``acc_range``. Without those levels, saturated accelerations are still
      rejected by ``acc_reject``.
    * **Clock jitter**: each step is integrated with its own Δt from ``t``.
    * **Errors** (:class:`~motionfusion.errors.ParameterError`, a ``ValueError``, naming the
      field and sample): wrong shapes, non-finite or non-increasing time stamps, unknown
      method or parameter.

    Peers: NaN acc/mag samples are passed as zero vectors, which VQF, Fusion and ``ahrs``
    skip; a NaN gyr sample is passed as ω = 0 (no integration). VQF needs uniform sampling.

    References
    ----------
    Helten 2013 §2.2.1–2.2.2 (eq. 2.8–2.17); Markley 2003 (multiplicative error state);
    Laidig & Seel 2023 (VQF; rest detection and magnetic-disturbance ideas); Madgwick 2010;
    Madgwick et al. 2020 (Fusion).

    Examples
    --------
    A sensor lying still, turned 30° about the vertical, with a gyroscope bias:

    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> q0 = rot.from_axis_angle([0, 0, 1], np.radians(30))
    >>> n = 1000
    >>> acc = np.tile(rot.rotate(rot.conjugate(q0), [0, 0, 9.81]), (n, 1))
    >>> mag = np.tile(rot.rotate(rot.conjugate(q0), [0, 16, -41]), (n, 1))
    >>> gyr = np.tile([0.002, -0.001, 0.003], (n, 1))
    >>> q, info = estimate_orientation(acc, gyr, mag, rate=100.0, return_info=True)   # 9-D, ours
    >>> round(float(np.degrees(rot.angle_between(q[-1], q0))), 1)
    0.0
    >>> np.round(info["bias"][-1], 4)
    array([ 0.002, -0.001,  0.003])
    >>> q6 = estimate_orientation(acc, gyr, rate=100.0, method="vqf")   # 6-D, VQF
    >>> q6.shape
    (1000, 4)
    """
    acc = _check_vec("acc", acc)
    if acc is None:
        raise ParameterError("acc: accelerometer samples are required")
    n = acc.shape[0]
    gyr = _check_vec("gyr", gyr, n)
    if gyr is None:
        raise ParameterError("gyr: gyroscope samples are required")
    mag = _check_vec("mag", mag, n)
    if method not in METHODS:
        raise ParameterError(f"method: unknown orientation estimator {method!r} (choose from {METHODS})")
    dt, rate = _time_steps(n, rate, t)
    if n == 0:
        q = np.empty((0, 4))
        return (q, {}) if return_info else q
    acc, gyr, mag, impossible, counts = _screen_impossible(acc, gyr, mag, params)
    if mag is not None and np.isnan(mag).all():
        mag = None
    if method == "ours":
        q, info = _ours(acc, gyr, mag, dt, rate, params, impossible)
    elif method == "vqf":
        q, info = _vqf(acc, gyr, mag, dt, rate, params)
    elif method == "vqf_offline":
        q, info = _vqf(acc, gyr, mag, dt, rate, params, offline=True)
    elif method == "fusion":
        q, info = _fusion(acc, gyr, mag, dt, rate, params)
    elif method == "madgwick":
        q, info = _madgwick(acc, gyr, mag, dt, rate, params)
    info["impossible"] = counts
    return (q, info) if return_info else q


def orient_stream(stream: ImuStream, *, method: str = "ours", t=None, use_mag: bool = True,
                  **params) -> ImuStream:
    """Run :func:`estimate_orientation` on every sensor of an :class:`ImuStream`.

    Parameters
    ----------
    stream : ImuStream
        Needs ``acc`` and ``gyr``; ``mag`` is used when present (and ``use_mag``).
    method, t, **params
        As in :func:`estimate_orientation` (the stream's ``rate`` is used); ``t`` defaults to the
        stream's own time stamps ``stream.t`` when it has them.
    use_mag : bool
        ``False`` forces 6-D fusion even when the stream has a magnetometer.

    Returns
    -------
    ImuStream
        A copy with ``q`` (samples, sensors, 4) filled (sensor → ENU), ``frame="ENU"`` and
        ``meta["orientation_method"]`` set. Other fields are shared, not copied.

    Warns
    -----
    ImplausibleSampleWarning
        Per sensor with physically impossible samples (named in the message).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> n = 500
    >>> s = ImuStream(names=["a", "b"], rate=100.0, acc=np.tile([0, 0, 9.81], (n, 2, 1)),
    ...               gyr=np.zeros((n, 2, 3)))
    >>> o = orient_stream(s, method="ours")
    >>> o.q.shape, o.frame, o.meta["orientation_6d"]
    ((500, 2, 4), 'ENU', True)
    """
    if stream.acc is None or stream.gyr is None:
        raise ParameterError(f"stream: orientation estimation needs acc and gyr (stream has {stream.fields()})")
    n, s = stream.n_samples, stream.n_sensors
    if t is None:
        t = stream.t
    q = np.empty((n, s, 4))
    for j in range(s):
        mag = stream.mag[:, j] if (use_mag and stream.mag is not None) else None
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ImplausibleSampleWarning)
                q[:, j] = estimate_orientation(stream.acc[:, j], stream.gyr[:, j], mag, rate=stream.rate,
                                               t=t, method=method, **params)
        except ValueError as e:
            raise type(e)(f"sensor {stream.names[j]!r}: {e}") from None
        for w in caught:  # name the sensor in the warning (others pass through unchanged)
            if issubclass(w.category, ImplausibleSampleWarning):
                warnings.warn(f"sensor {stream.names[j]!r}: {w.message}", ImplausibleSampleWarning,
                              stacklevel=2)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    meta = dict(stream.meta)
    meta["orientation_method"] = method
    meta["orientation_6d"] = bool(not use_mag or stream.mag is None)
    return replace(stream, q=q, frame="ENU", meta=meta)
