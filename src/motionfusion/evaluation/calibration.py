"""Calibration between a tracker and a mocap system from corresponding trajectories (thesis §5.3.2).

* **Temporal**: the clocks are related by the lag that maximizes the cross-correlation of a
  *space-invariant* feature of two corresponding trajectories — their absolute velocity (speed),
  which does not depend on either system's frame and is robust to tracking errors (the thesis's
  choice). Both speeds are resampled to a common rate, made zero-mean / unit-variance, correlated
  over all lags up to ``max_lag_s`` and the peak refined by a parabola through its neighbours.
* **Spatial**: a rigid transform fitted to the time-aligned point pairs by the Kabsch / Umeyama
  least-squares method (SVD of the cross-covariance, reflection excluded).

The result is a :class:`motionfusion.sensors.calibration.Calibration` relating system *b*
(the tracker) to system *a* (the mocap): ``p_a = q_a_b[p_b] + t_a_b``, ``time_a = time_b + offset_s``.

Examples
--------
>>> import numpy as np
>>> from motionfusion.evaluation.calibration import temporal_offset, rigid_fit
>>> rng = np.random.default_rng(0)
>>> walk = np.cumsum(rng.normal(size=(400, 3)), axis=0) * 1e-2          # a random path at 30 Hz ...
>>> walk = np.stack([np.convolve(w, np.ones(9) / 9, "valid") for w in walk.T], 1)   # ... smoothed
>>> a, b = walk[12:], walk[:-12]       # b sees the same motion 12 frames (0.4 s) later on its clock
>>> round(temporal_offset(a, 30.0, b, 30.0), 2)
-0.4
>>> R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
>>> q, tr, rms = rigid_fit(a @ R.T + [1.0, 2.0, 3.0], a)
>>> np.round(tr, 6).tolist(), round(rms, 9)
([1.0, 2.0, 3.0], 0.0)
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError
from ..timebase import correlation_lag

__all__ = ["speed", "temporal_offset", "rigid_fit", "calibrate_trajectories"]


def speed(traj, rate: float) -> np.ndarray:
    """Absolute velocity |ṗ| (N,) of a trajectory (N, 3) by central differences [m/s]; NaN kept.

    Parameters
    ----------
    traj : array_like, shape (N, 3)
        Positions in metres, N ≥ 3.
    rate : float
        Sampling rate in Hz.

    Returns
    -------
    speed : ndarray, shape (N,)
        ``|ṗ|`` in m/s (one-sided differences at the ends); NaN next to NaN samples.

    Raises
    ------
    ParameterError
        ``traj`` not ``(N ≥ 3, 3)``.

    Examples
    --------
    >>> p = np.c_[np.arange(5) * 0.1, np.zeros(5), np.zeros(5)]    # 0.1 m per sample at 10 Hz
    >>> speed(p, rate=10.0).round(6).tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    p = np.asarray(traj, float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ParameterError(f"trajectory must be (N, 3), got {p.shape}")
    if len(p) < 3:
        raise ParameterError("trajectory needs at least 3 samples")
    v = np.gradient(p, 1.0 / float(rate), axis=0)
    return np.linalg.norm(v, axis=1)




def temporal_offset(traj_a, rate_a: float, traj_b, rate_b: float, *, max_lag_s: float = 5.0,
                    rate: float | None = None) -> float:
    """Clock offset (s) with ``time_a = time_b + offset``: the lag maximizing the cross-correlation
    of the two trajectories' speeds (thesis §5.3.2; :func:`motionfusion.timebase.correlation_lag`).

    A positive offset means b's clock runs behind: an event at b-time τ happens at a-time τ + offset.

    Parameters
    ----------
    traj_a : array_like, shape (N_a, 3)
        The point seen by system a, metres (any frame).
    rate_a : float
        Its rate in Hz.
    traj_b : array_like, shape (N_b, 3)
        The same point seen by system b (any frame: only speeds are compared).
    rate_b : float
        Its rate in Hz.
    max_lag_s : float, keyword-only
        Largest offset searched, seconds (default 5).
    rate : float, optional, keyword-only
        Common rate of the correlation in Hz (default the higher of the two).

    Returns
    -------
    offset : float
        Seconds, refined below one sample by a parabola through the peak.

    Raises
    ------
    ParameterError
        Fewer than 2 finite speed samples on either side, or too little overlap.

    Examples
    --------
    >>> t = np.arange(300) / 30.0
    >>> path = np.stack([np.sin(1.3 * t) + 0.3 * np.sin(3.1 * t), np.cos(0.7 * t), 0.2 * np.sin(2.3 * t)], 1)
    >>> a, b = path[15:], path[:-15]          # b sees each event 15 samples (0.5 s) later
    >>> round(temporal_offset(a, 30.0, b, 30.0), 2)
    -0.5
    """
    r = float(rate or max(rate_a, rate_b))
    sa, sb = speed(traj_a, rate_a), speed(traj_b, rate_b)
    if np.isfinite(sa).sum() < 2 or np.isfinite(sb).sum() < 2:
        raise ParameterError("trajectory has fewer than 2 finite samples")
    return correlation_lag(np.arange(len(sa)) / float(rate_a), sa, np.arange(len(sb)) / float(rate_b), sb,
                           max_lag=max_lag_s, rate=r, min_overlap=0.2)[0]


def rigid_fit(points_a, points_b, weights=None):
    """Rigid transform (q_a_b (4,), t_a_b (3,), rms [m]) with p_a ≈ q_a_b[p_b] + t_a_b (Kabsch).

    Rows with NaN on either side are ignored; needs three non-collinear pairs.

    Parameters
    ----------
    points_a : array_like, shape (N, 3)
        Points in frame a, metres.
    points_b : array_like, shape (N, 3)
        The corresponding points in frame b.
    weights : array_like, shape (N,), optional
        Non-negative pair weights (zero or NaN drops a pair); default all 1.

    Returns
    -------
    q_a_b : ndarray, shape (4,)
        Rotation b → a, (w, x, y, z); never a reflection.
    t_a_b : ndarray, shape (3,)
        Translation in metres.
    rms : float
        Weighted RMS residual in metres.

    Raises
    ------
    ParameterError
        Shapes differ, fewer than 3 usable pairs, or collinear points.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> b = rng.normal(size=(10, 3))
    >>> R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])             # 90° about z
    >>> q, t, rms = rigid_fit(b @ R.T + [0.5, 0.0, 1.0], b)
    >>> np.round(q, 6).tolist(), np.round(t, 6).tolist(), rms < 1e-12
    ([0.707107, 0.0, 0.0, 0.707107], [0.5, 0.0, 1.0], True)
    """
    A = np.asarray(points_a, float).reshape(-1, 3)
    B = np.asarray(points_b, float).reshape(-1, 3)
    if A.shape != B.shape:
        raise ParameterError(f"point sets differ in shape: {A.shape} vs {B.shape}")
    ok = np.all(np.isfinite(A), 1) & np.all(np.isfinite(B), 1)
    w = np.ones(len(A)) if weights is None else np.asarray(weights, float).reshape(-1)
    ok &= np.isfinite(w) & (w > 0)
    if ok.sum() < 3:
        raise ParameterError("rigid_fit: fewer than 3 finite point pairs")
    A, B, w = A[ok], B[ok], w[ok]
    w = w / w.sum()
    ca, cb = w @ A, w @ B
    H = ((B - cb) * w[:, None]).T @ (A - ca)
    U, S, Vt = np.linalg.svd(H)
    if S[1] < 1e-12 * max(S[0], 1e-300):
        raise ParameterError("rigid_fit: the points are collinear; the rotation is not determined")
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    t = ca - R @ cb
    res = A - (B @ R.T + t)
    rms = float(np.sqrt(np.sum(w * np.sum(res ** 2, axis=1))))
    return rot.from_matrix(R), t, rms


def calibrate_trajectories(traj_a, rate_a: float, traj_b, rate_b: float, *, a: str = "mocap", b: str = "tracker",
                           max_lag_s: float = 5.0):
    """Temporal offset, then a rigid fit on the time-aligned pairs: a :class:`Calibration` (b → a).

    a is interpolated linearly at b's samples shifted onto a's clock; b samples outside a's time
    span are left out.

    Parameters
    ----------
    traj_a : array_like, shape (N_a, 3)
        The point (a joint, a marker, an LED) seen by system a, metres.
    rate_a : float
        Rate of ``traj_a`` in Hz.
    traj_b : array_like, shape (N_b, 3)
        The same point seen by system b.
    rate_b : float
        Rate of ``traj_b`` in Hz.
    a, b : str, keyword-only
        Names of the two systems in the result (default ``"mocap"``, ``"tracker"``).
    max_lag_s : float, keyword-only
        Largest clock offset searched, seconds.

    Returns
    -------
    calibration : Calibration
        ``q_a_b``, ``t_a_b`` (m), ``offset_s`` (``time_a = time_b + offset_s``); ``meta`` holds
        ``rms_m`` (the rigid fit's residual), ``pairs`` and ``method``.

    Examples
    --------
    >>> t = np.arange(300) / 30.0
    >>> path = np.stack([np.sin(1.3 * t) + 0.3 * np.sin(3.1 * t), np.cos(0.7 * t), 0.2 * np.sin(2.3 * t)], 1)
    >>> R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> cal = calibrate_trajectories(path[15:] @ R.T + [1.0, 2.0, 3.0], 30.0, path[:-15], 30.0)
    >>> round(cal.offset_s, 2), np.round(cal.t_a_b, 3).tolist(), np.round(cal.q_a_b[[0, 3]], 3).tolist()
    (-0.5, [1.0, 2.0, 3.0], [0.707, 0.707])
    >>> cal.meta["rms_m"] < 0.002                     # sub-sample offset error, linear interpolation
    True
    """
    from ..sensors.calibration import Calibration

    off = temporal_offset(traj_a, rate_a, traj_b, rate_b, max_lag_s=max_lag_s)
    A = np.asarray(traj_a, float)
    B = np.asarray(traj_b, float)
    tb = np.arange(len(B)) / rate_b + off  # b samples on a's clock
    ta = np.arange(len(A)) / rate_a
    inside = (tb >= ta[0]) & (tb <= ta[-1])
    Ai = np.stack([np.interp(tb[inside], ta, A[:, k]) for k in range(3)], axis=1)
    q, t, rms = rigid_fit(Ai, B[inside])
    return Calibration(a=a, b=b, q_a_b=q, t_a_b=t, offset_s=off,
                       meta={"rms_m": rms, "pairs": int(inside.sum()), "method": "speed cross-correlation + Kabsch"})
