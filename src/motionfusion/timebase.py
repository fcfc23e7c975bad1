"""One clock for every stream: sample times, resampling grids and interpolation weights.

Every stream (``Motion``, ``ImuStream``, ``DepthSequence``) has ``rate`` in Hz and optional time
stamps ``t`` (``CONVENTIONS.md``). Resampling of all of them goes through the two functions
here, so they agree on where new samples sit and on what happens at gaps:

* the new samples sit at ``t₀ + k / rate`` from the first source time ``t₀`` up to the last
  (no extrapolation beyond ``GRID_END_TOLERANCE`` of a new sample period, see
  :func:`resample_grid`);
* each new sample is interpolated between the two source samples around it (weights ``w``);
* where the source has time stamps with a gap longer than ``max_gap`` seconds, new samples
  inside the gap are marked invalid (the caller writes NaN there) instead of being drawn across
  the gap. The default ``max_gap`` is 2.5 nominal sample periods.

Shapes: N source samples, M new samples.

Examples
--------
>>> import numpy as np
>>> t = np.array([0.0, 0.1, 0.2, 0.6, 0.7])          # a 10 Hz log with a 0.4 s dropout
>>> grid = resample_grid(t, rate=20.0)
>>> grid[:5].tolist()
[0.0, 0.05, 0.1, 0.15, 0.2]
>>> i0, w, ok = interpolation_weights(t, grid, max_gap=0.25)
>>> ok.astype(int).tolist()                           # 0.25 … 0.55 fall into the gap
[1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1]
>>> float(w[1])
0.5
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError, check_positive

__all__ = ["GRID_END_TOLERANCE", "sample_times", "check_time_stamps", "resample_grid", "interpolation_weights", "lerp",
           "correlation_lag"]

#: How far (as a fraction of the new sample period) the last grid point may lie beyond the last
#: source time and still be drawn; see :func:`resample_grid`.
GRID_END_TOLERANCE = 0.01


def sample_times(n: int, rate: float, t=None) -> np.ndarray:
    """Times in seconds of ``n`` samples: the stamps ``t`` if given, else ``k / rate``.

    Parameters
    ----------
    n : int
        Number of samples N.
    rate : float
        Nominal rate in Hz (> 0; only used without ``t``).
    t : array_like, shape (N,), optional
        Time stamps in seconds.

    Returns
    -------
    times : ndarray, shape (N,)
        A copy of ``t``, or ``arange(N) / rate``.

    Raises
    ------
    ParameterError
        If ``t`` does not have N entries, or ``rate`` is not positive.

    Examples
    --------
    >>> from motionfusion.timebase import sample_times
    >>> sample_times(3, rate=10.0).tolist()
    [0.0, 0.1, 0.2]
    >>> sample_times(2, rate=10.0, t=[1.0, 1.5]).tolist()
    [1.0, 1.5]
    """
    if t is not None:
        t = np.asarray(t, dtype=float)
        if t.shape != (n,):
            raise ParameterError(f"sample_times: {t.shape[0] if t.ndim else 0} time stamps for {n} samples")
        return t.copy()
    return np.arange(n) / check_positive("rate", rate)


def check_time_stamps(t, n: int, where: str, unit: str = "samples") -> np.ndarray:
    """A stream's time stamps, checked: ``n`` of them, finite and strictly increasing.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps in seconds.
    n : int
        Number of samples (frames) of the stream.
    where : str
        Names the stamps in messages (``"ImuStream.t"``).
    unit : {"samples", "frames"}, optional
        What the stream counts, for messages.

    Returns
    -------
    t : ndarray, shape (N,)
        float64.

    Raises
    ------
    ParameterError
        If there are not ``n`` stamps, or one is not finite or not later than the one before
        (the message names the first such sample).

    Examples
    --------
    >>> from motionfusion.timebase import check_time_stamps
    >>> check_time_stamps([0.0, 0.5, 1.0], 3, "ImuStream.t").tolist()
    [0.0, 0.5, 1.0]
    >>> try:
    ...     check_time_stamps([0.0, 0.5, 0.5], 3, "ImuStream.t")
    ... except ValueError as e:
    ...     print(e)
    ImuStream.t: time stamps must be finite and strictly increasing (sample 2)
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.shape[0] != n:
        raise ParameterError(f"{where}: {t.shape[0]} time stamps for {n} {unit}")
    finite = np.isfinite(t)
    if not np.all(finite) or np.any(np.diff(t) <= 0):
        k = int(np.argmax(~finite)) if not np.all(finite) else int(np.argmax(np.diff(t) <= 0)) + 1
        raise ParameterError(f"{where}: time stamps must be finite and strictly increasing ({unit[:-1]} {k})")
    return t


def resample_grid(times, rate: float) -> np.ndarray:
    """New sample times ``t₀ + k / rate`` covering ``[times[0], times[-1]]``.

    A grid point up to ``GRID_END_TOLERANCE`` (1 %) of a new sample period beyond ``times[-1]``
    still belongs to the grid (interpolation then takes the last source sample). Rates read
    from rounded frame times are a hair off: a BVH ``Frame Time: 0.0333333`` is 30.00003 Hz, so
    N frames span (N − 1) × 10⁻⁶ periods less than (N − 1) / 30 s, and a strict end would drop
    the last frame when resampling to 30 Hz. 1 % covers a relative rate error ε for clips of up
    to 0.01 / ε samples (10⁴ for this one) and stays far below the smallest real shortfall of
    common rate pairs (1/12 of a period for 120 → 50 Hz), which is not extrapolated.

    Parameters
    ----------
    times : array_like, shape (N,)
        Source times in seconds, increasing.
    rate : float
        New rate in Hz.

    Returns
    -------
    grid : ndarray, shape (M,)
        ``times[0] + arange(M) / rate``, the last one not beyond ``times[-1]`` by more than
        ``GRID_END_TOLERANCE / rate``; empty for N = 0.

    Raises
    ------
    ParameterError
        If ``rate`` is not positive.

    Examples
    --------
    >>> from motionfusion.timebase import resample_grid
    >>> resample_grid([0.0, 0.1, 0.25], rate=10.0).tolist()
    [0.0, 0.1, 0.2]
    >>> resample_grid([0.0, 0.0333333, 0.0666666], rate=30.0).size   # BVH 'Frame Time: 0.0333333'
    3
    """
    rate = check_positive("rate", rate)
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        return times.copy()
    span = times[-1] - times[0]
    m = int(np.floor(span * rate + GRID_END_TOLERANCE)) + 1
    return times[0] + np.arange(m) / rate


def interpolation_weights(times, new_times, *, max_gap: float | None = None):
    """Source indices and weights to interpolate at ``new_times``.

    Parameters
    ----------
    times : array_like, shape (N,)
        Source times, strictly increasing, N ≥ 1.
    new_times : array_like, shape (M,)
        Where to interpolate (clipped to the source's span).
    max_gap : float, optional
        Source intervals longer than this (seconds) are gaps: new samples strictly inside one are
        invalid. Default: 2.5 × the median source interval.

    Returns
    -------
    i0 : ndarray of int, shape (M,)
        Left source sample; the right one is ``i0 + 1`` (``i0 = N - 2`` at the end).
    w : ndarray, shape (M,)
        Weight of the right sample, in [0, 1].
    valid : ndarray of bool, shape (M,)
        False inside gaps.

    Raises
    ------
    ParameterError
        If there are no source samples.

    Examples
    --------
    >>> from motionfusion.timebase import interpolation_weights
    >>> i0, w, ok = interpolation_weights([0.0, 1.0, 2.0], [0.25, 1.5, 2.0])
    >>> i0.tolist(), w.tolist(), ok.tolist()
    ([0, 1, 1], [0.25, 0.5, 1.0], [True, True, True])
    """
    times = np.asarray(times, dtype=float)
    new_times = np.asarray(new_times, dtype=float)
    n = times.size
    if n == 0:
        raise ParameterError("interpolation_weights: no source samples")
    if n == 1:
        return np.zeros(new_times.size, int), np.zeros(new_times.size), np.ones(new_times.size, bool)
    dt = np.diff(times)
    if max_gap is None:
        max_gap = 2.5 * float(np.median(dt))
    i0 = np.clip(np.searchsorted(times, new_times, side="right") - 1, 0, n - 2)
    w = np.clip((new_times - times[i0]) / dt[i0], 0.0, 1.0)
    valid = ~((dt[i0] > max_gap) & (w > 1e-9) & (w < 1 - 1e-9))
    return i0, w, valid


def lerp(a, i0, w, valid=None) -> np.ndarray:
    """Linear interpolation ``a[i0] (1 − w) + a[i0 + 1] w`` along the first axis; NaN where not valid.

    Parameters
    ----------
    a : array_like, shape (N, ...)
        Source samples, time first.
    i0, w, valid : ndarray, shape (M,)
        From :func:`interpolation_weights`; ``valid`` is optional.

    Returns
    -------
    out : ndarray, shape (M, ...)
        Interpolated samples (float).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.timebase import interpolation_weights, lerp
    >>> a = np.array([[0.0, 10.0], [1.0, 20.0]])
    >>> i0, w, ok = interpolation_weights([0.0, 1.0], [0.0, 0.5])
    >>> lerp(a, i0, w, ok).tolist()
    [[0.0, 10.0], [0.5, 15.0]]
    """
    a = np.asarray(a, dtype=float)
    if a.shape[0] == 1:
        out = np.repeat(a, len(i0), axis=0)
    else:
        ww = np.asarray(w).reshape((-1,) + (1,) * (a.ndim - 1))
        out = a[i0] * (1 - ww) + a[i0 + 1] * ww
    if valid is not None and not np.all(valid):
        out[~np.asarray(valid)] = np.nan
    return out


def correlation_lag(t_a, a, t_b, b, *, max_lag: float, rate: float | None = None, smooth_s: float = 0.0,
                    min_overlap: float = 0.25) -> tuple[float, float]:
    """Clock offset between two recordings of one signal, by cross-correlation.

    Both signals are put on one grid of ``rate`` Hz over ``a``'s span; for every lag ``s`` in
    ``±max_lag`` (grid steps) the Pearson correlation of ``a(t)`` and ``b(t − s)`` is taken over
    their overlap, and the best lag is refined to a fraction of a step by a parabola through its
    neighbours. The result relates the clocks as ``time_a = time_b + s`` (CONVENTIONS.md: the
    offset added to the second system's time stamps). NaN samples are left out.

    Parameters
    ----------
    t_a, a : (N,) arrays
        Times (s, increasing) and samples of the first recording.
    t_b, b : (M,) arrays
        Times and samples of the second.
    max_lag : float
        Search range in seconds.
    rate : float, optional
        Grid rate in Hz (default: the faster of the two recordings).
    smooth_s : float
        Width (s) of a moving average applied to both signals on the grid before correlating.
    min_overlap : float
        Least overlap, as a fraction of the grid, for a lag to count.

    Returns
    -------
    offset : float
        Seconds ``s`` with ``time_a = time_b + s``.
    correlation : float
        The Pearson correlation at the best whole-step lag.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 4, 0.01)
    >>> x = np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 3.1 * t)
    >>> s, c = correlation_lag(t + 0.25, x, t, x, max_lag=0.5)     # a's clock reads 0.25 s later
    >>> round(s, 3), c > 0.99
    (0.25, True)
    """
    t_a, a, t_b, b = (np.asarray(x, dtype=float).reshape(-1) for x in (t_a, a, t_b, b))
    oka, okb = np.isfinite(t_a) & np.isfinite(a), np.isfinite(t_b) & np.isfinite(b)
    t_a, a, t_b, b = t_a[oka], a[oka], t_b[okb], b[okb]
    if t_a.size < 4 or t_b.size < 4:
        raise ParameterError("correlation_lag: each signal needs at least 4 finite samples")
    if rate is None:
        rate = 1.0 / min(float(np.median(np.diff(t_a))), float(np.median(np.diff(t_b))))
    rate = check_positive("rate", rate)
    g = np.arange(t_a[0], t_a[-1] + 0.5 / rate, 1.0 / rate)
    n = max(1, int(round(smooth_s * rate)))
    ker = np.ones(n) / n

    def smooth(x):
        return np.convolve(x, ker, mode="same") if n > 1 else x

    xa = smooth(np.interp(g, t_a, a))
    nlag = int(round(check_positive("max_lag", max_lag) * rate))
    lags = np.arange(-nlag, nlag + 1)
    score = np.full(lags.size, -np.inf)
    need = max(8, min_overlap * g.size)
    for k, L in enumerate(lags):
        ts = g - L / rate
        m = (ts >= t_b[0]) & (ts <= t_b[-1])
        if m.sum() < need:
            continue
        xb = smooth(np.interp(ts, t_b, b))
        u, v = xa[m] - xa[m].mean(), xb[m] - xb[m].mean()
        den = np.sqrt(float(u @ u) * float(v @ v))
        if den > 0:
            score[k] = float(u @ v) / den
    if not np.isfinite(score).any():
        raise ParameterError("correlation_lag: the recordings do not overlap within ±max_lag")
    k = int(np.argmax(score))
    frac = 0.0
    if 0 < k < lags.size - 1 and np.isfinite(score[k - 1]) and np.isfinite(score[k + 1]):
        den = score[k - 1] - 2 * score[k] + score[k + 1]
        if den < 0:
            frac = 0.5 * (score[k - 1] - score[k + 1]) / den
    return float((lags[k] + frac) / rate), float(score[k])
