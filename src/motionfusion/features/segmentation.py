"""Segmentation of jump sequences by contact phases (Helten 2013, §4.3) and its evaluation.

A trampoline jump is the concatenation of a *takeoff* phase, a *flight* phase and a *landing*
phase (thesis §4.1, Fig. 4.2); landing and the next takeoff form one *contact* phase, during
which the bed decelerates and re-launches the whole body. The thesis detects contact phases
from the trunk sensor s₁:

    a := L(‖a_{s₁}‖₂),     frame k is a contact frame  ⇔  a^k > τ,

with L a low-pass filter of width 0.1 s and τ = 35 m/s² ("turned out to be reasonable" for
trampoline landings). Here L is a centred moving average over ``round(window_s · rate)``
samples (a box filter; edges use the nearest value). Runs of contact frames are the contact
phases C₁ … C_n; the gap between C_i and C_{i+1} is a flight phase and the jump is

    jump_i = [mid(C_i), mid(C_{i+1})),    mid(C) = ⌊(start + stop) / 2⌋,

i.e. the second half of a contact phase is the takeoff, its first half the landing (the thesis
does not say where a contact phase splits; its midpoint is our choice).

On a floor (hops, jumping jacks) a person stands between jumps with ‖a‖ ≈ g, so not every gap
between two high-acceleration phases is a flight. ``flight_below`` (m/s²) makes a gap count as a
flight only if the filtered ‖a‖ drops below it inside the gap: free fall reads ‖a‖ ≈ 0 on an
accelerometer, standing reads ≈ 9.81. Trampoline data does not need it (the default is None).

Floor jumps (measured with ``benchmarks/bench_classification.py`` on virtual trunk sensors of
real mocap: 11 HDM05 hops, CMU 13_39 and CMU jumping jacks, 28 flights from the feet): the filtered
‖a‖ peaks at about 24–40 m/s² at push-off and landing, so τ = 35 finds none of them; τ = 15 m/s²
with ``flight_below`` = 3 m/s² finds 24 of 28 flights with both ends within 0.15 s (precision
0.96) and produces 4 false jumps on the 90 clips of non-jumping classes (jogging has real flights and triggers
it too). :data:`TAU_FLOOR` and :data:`FLIGHT_BELOW_FLOOR` hold these values.

Evaluation (§4.3): a ground-truth jump counts as segmented correctly when a computed segment
has both ends within ``tol_s`` (0.15 s in the thesis) of the ground-truth ends; each computed
segment may match one ground-truth jump.

Shapes: N samples; intervals are ``(start, stop)`` pairs with ``stop`` exclusive.

NaN: a NaN acceleration makes the filtered value NaN in its window; NaN never counts as contact
(the comparison is False) and never as free fall.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from ..sensors.imu import ImuStream
from ..errors import ParameterError, UnknownNameError

TAU_TRAMPOLINE = 35.0  # m/s², thesis §4.3
TAU_FLOOR = 15.0  # m/s², measured for hops and jumping jacks on a floor (see above)
FLIGHT_BELOW_FLOOR = 3.0  # m/s², free fall inside a floor flight
WINDOW_S = 0.1  # s, width of the low-pass filter L
TOLERANCE_S = 0.15  # s, boundary tolerance of the evaluation


@dataclass(frozen=True)
class JumpSegment:
    """One jump in samples (``stop`` exclusive).

    Takeoff is ``[start, flight_start)``, flight ``[flight_start, flight_stop)``, landing
    ``[flight_stop, stop)``.

    Parameters
    ----------
    start, stop : int
        The jump, from the middle of one contact phase to the middle of the next.
    flight_start, flight_stop : int
        The flight phase between the two contacts.

    Examples
    --------
    >>> from motionfusion.features.segmentation import JumpSegment
    >>> JumpSegment(10, 110, 30, 90).seconds(100.0)
    (0.1, 1.1)
    """

    start: int
    stop: int
    flight_start: int
    flight_stop: int

    def seconds(self, rate: float) -> tuple[float, float]:
        """Start and stop of the jump in seconds at ``rate`` Hz.

        Parameters
        ----------
        rate : float
            Sampling rate in Hz.

        Returns
        -------
        start_s, stop_s : float
        """
        return self.start / rate, self.stop / rate


def _samples(seconds: float, rate: float) -> int:
    """A duration in seconds as a whole number of samples, at least one."""
    return max(1, int(round(seconds * rate)))


def filtered_norm(acc, rate: float, *, window_s: float = WINDOW_S) -> np.ndarray:
    """Low-passed acceleration norm a = L(‖acc‖₂): a centred moving average.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Accelerations in m/s².
    rate : float
        Sampling rate in Hz.
    window_s : float, optional
        Filter width in seconds (default 0.1 s, ``round(window_s · rate)`` samples).

    Returns
    -------
    a : ndarray, shape (N,)
        NaN over the window around a NaN sample.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.features.segmentation import filtered_norm
    >>> acc = np.zeros((6, 3)); acc[:, 2] = [0, 0, 30, 30, 0, 0]
    >>> filtered_norm(acc, rate=30.0).tolist()  # 3-sample box
    [0.0, 10.0, 20.0, 20.0, 10.0, 0.0]
    """
    a = np.linalg.norm(np.asarray(acc, dtype=float), axis=-1)
    w = _samples(window_s, rate)
    if w == 1:
        return a
    bad = ~np.isfinite(a)
    out = uniform_filter1d(np.where(bad, 0.0, a), w, mode="nearest")
    if bad.any():  # NaN spreads over the window it falls in
        spread = uniform_filter1d(bad.astype(float), w, mode="nearest") > 0.5 / w
        out[spread] = np.nan
    return out


def runs(mask) -> list[tuple[int, int]]:
    """Maximal runs of True as ``(start, stop)`` with ``stop`` exclusive.

    Parameters
    ----------
    mask : array_like of bool, shape (N,)

    Returns
    -------
    runs : list of (int, int)

    Examples
    --------
    >>> from motionfusion.features.segmentation import runs
    >>> runs([0, 1, 1, 0, 1])
    [(1, 3), (4, 5)]
    """
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def trunk_acceleration(stream: ImuStream, *, sensor: str | int = "trunk") -> np.ndarray:
    """The accelerations of the segmentation sensor.

    Parameters
    ----------
    stream : ImuStream
        N samples with ``acc``.
    sensor : str or int, optional
        Sensor name or index (default ``"trunk"``).

    Returns
    -------
    acc : ndarray, shape (N, 3)

    Raises
    ------
    ParameterError
        If the stream has no accelerations.
    UnknownNameError
        If no sensor has that name.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.segmentation import trunk_acceleration
    >>> s = ImuStream(["hip", "trunk"], rate=100.0, acc=np.arange(12.0).reshape(2, 2, 3))
    >>> trunk_acceleration(s).tolist()
    [[3.0, 4.0, 5.0], [9.0, 10.0, 11.0]]
    """
    if stream.acc is None:
        raise ParameterError("contact-phase segmentation needs accelerations (stream.acc is missing)")
    if isinstance(sensor, str):
        if sensor not in stream.names:
            raise UnknownNameError(f"segmentation sensor {sensor!r} not in stream (has {', '.join(stream.names)}); "
                           "pass sensor= one of them (the thesis uses the trunk sensor)")
        sensor = stream.names.index(sensor)
    return stream.acc[:, sensor]


def contact_phases(a_filtered, *, tau: float = TAU_TRAMPOLINE, min_samples: int = 1) -> list[tuple[int, int]]:
    """Contact phases: runs with ``a > tau``, dropping runs shorter than ``min_samples``.

    Parameters
    ----------
    a_filtered : array_like, shape (N,)
        Filtered acceleration norm (:func:`filtered_norm`), m/s².
    tau : float, optional
        Threshold in m/s² (default 35, the thesis's trampoline value).
    min_samples : int, optional
        Shortest run kept.

    Returns
    -------
    contacts : list of (int, int)
        ``(start, stop)`` in samples; NaN never counts as contact.

    Examples
    --------
    >>> from motionfusion.features.segmentation import contact_phases
    >>> contact_phases([40, 40, 5, 50, 5, 45, 45], tau=35.0, min_samples=2)
    [(0, 2), (5, 7)]
    """
    a = np.asarray(a_filtered, dtype=float)
    with np.errstate(invalid="ignore"):
        return [(s, e) for s, e in runs(a > tau) if e - s >= min_samples]


def jumps_from_contacts(contacts, a_filtered=None, *, flight_below: float | None = None,
                        min_flight: int = 1) -> list[JumpSegment]:
    """Jumps between consecutive contact phases (see the module docstring).

    A gap shorter than ``min_flight`` (samples) is no flight but a brief dip of ``a`` below τ
    inside one contact: the two runs around it are joined into one contact phase (so its
    midpoint, the boundary between two jumps, is that of the whole contact). ``flight_below``
    needs ``a_filtered`` and keeps only gaps in which ``a`` falls below it (free fall); a gap
    failing it (standing between floor jumps) separates two contacts but is no jump.

    Parameters
    ----------
    contacts : list of (int, int)
        Contact phases, from :func:`contact_phases`.
    a_filtered : array_like, shape (N,), optional
        Filtered acceleration norm (needed with ``flight_below``).
    flight_below : float, optional
        Free-fall threshold in m/s² (None: every gap is a flight).
    min_flight : int, optional
        Shortest gap in samples that counts as a flight.

    Returns
    -------
    jumps : list of JumpSegment

    Raises
    ------
    ParameterError
        If ``flight_below`` is given without ``a_filtered``.

    Examples
    --------
    >>> from motionfusion.features.segmentation import jumps_from_contacts
    >>> jumps_from_contacts([(0, 10), (50, 60), (100, 110)])
    [JumpSegment(start=5, stop=55, flight_start=10, flight_stop=50), JumpSegment(start=55, stop=105, flight_start=60, flight_stop=100)]
    """
    merged = []
    for s, e in contacts:
        if merged and s - merged[-1][1] < min_flight:
            merged[-1] = (merged[-1][0], e)
        else:
            merged.append((s, e))
    out = []
    for (s0, e0), (s1, e1) in zip(merged[:-1], merged[1:]):
        if flight_below is not None:
            if a_filtered is None:
                raise ParameterError("flight_below needs the filtered acceleration a_filtered")
            gap = np.asarray(a_filtered[e0:s1], dtype=float)
            if not np.any(gap < flight_below):
                continue
        out.append(JumpSegment((s0 + e0) // 2, (s1 + e1) // 2, e0, s1))
    return out


def segment_jumps(stream: ImuStream, *, tau: float = TAU_TRAMPOLINE, window_s: float = WINDOW_S,
                  sensor: str | int = "trunk", flight_below: float | None = None,
                  min_flight_s: float = 0.05, min_contact_s: float = 0.0) -> list[JumpSegment]:
    """Contact-phase segmentation of a stream (thesis §4.3): the jumps, in samples.

    Parameters
    ----------
    stream : ImuStream
        N samples with ``acc``.
    tau : float, optional
        Contact threshold in m/s² (default 35; :data:`TAU_FLOOR` for floor jumps).
    window_s : float, optional
        Width of the low-pass filter in seconds.
    sensor : str or int, optional
        Segmentation sensor (default ``"trunk"``).
    flight_below : float, optional
        Free-fall threshold in m/s² for floor jumps (:data:`FLIGHT_BELOW_FLOOR`).
    min_flight_s, min_contact_s : float, optional
        Shortest flight and contact phase in seconds.

    Returns
    -------
    jumps : list of JumpSegment

    Raises
    ------
    ParameterError, UnknownNameError
        See :func:`trunk_acceleration`.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.segmentation import segment_jumps
    >>> a = np.full(300, 9.81); a[40:60] = a[140:160] = a[240:260] = 60.0  # three landings at 100 Hz
    >>> acc = np.stack([0 * a, 0 * a, a], axis=1)[:, None]
    >>> [(j.start, j.stop) for j in segment_jumps(ImuStream(["trunk"], rate=100.0, acc=acc))]
    [(50, 150), (150, 250)]
    """
    a = filtered_norm(trunk_acceleration(stream, sensor=sensor), stream.rate, window_s=window_s)
    contacts = contact_phases(a, tau=tau, min_samples=_samples(min_contact_s, stream.rate))
    return jumps_from_contacts(contacts, a, flight_below=flight_below,
                               min_flight=_samples(min_flight_s, stream.rate))


def flight_phases(stream: ImuStream, below: float, *, window_s: float = WINDOW_S, sensor: str | int = "trunk",
                  min_flight_s: float = 0.05) -> list[tuple[int, int]]:
    """Free-fall phases: runs with filtered ‖a‖ < ``below`` (for floor jumps), in samples.

    Parameters
    ----------
    stream : ImuStream
        N samples with ``acc``.
    below : float
        Free-fall threshold in m/s².
    window_s : float, optional
        Width of the low-pass filter in seconds.
    sensor : str or int, optional
        Segmentation sensor (default ``"trunk"``).
    min_flight_s : float, optional
        Shortest phase in seconds.

    Returns
    -------
    flights : list of (int, int)

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.segmentation import flight_phases
    >>> a = np.full(100, 9.81); a[40:70] = 0.5
    >>> acc = np.stack([0 * a, 0 * a, a], axis=1)[:, None]
    >>> flight_phases(ImuStream(["trunk"], rate=100.0, acc=acc), below=3.0)  # shrunk by the 0.1 s filter
    [(43, 68)]
    """
    a = filtered_norm(trunk_acceleration(stream, sensor=sensor), stream.rate, window_s=window_s)
    n_min = _samples(min_flight_s, stream.rate)
    with np.errstate(invalid="ignore"):
        return [(s, e) for s, e in runs(a < below) if e - s >= n_min]


# ---------------------------------------------------------------------- ground truth and evaluation
_FOOT_BONES = (("ltoes", "rtoes", "lfoot", "rfoot"),
               ("LeftToeBase", "RightToeBase", "LeftFoot", "RightFoot"),
               ("LeftToe", "RightToe", "LeftAnkle", "RightAnkle"))


def flights_from_motion(motion, *, clearance: float = 0.03, min_duration_s: float = 0.05,
                        floor_quantile: float = 0.1) -> list[tuple[float, float]]:
    """Ground-truth flight phases from mocap foot heights.

    The lowest point of the feet (joints and tips of toe and foot bones) per frame is compared
    with the floor height, taken as the ``floor_quantile`` quantile of that lowest point over the
    clip (the clip must stand on the floor most of the time); flight is ``lowest > floor +
    clearance`` for at least ``min_duration_s``. This is an approximation: skeleton fits put the
    toes a few centimetres above or below the floor and a foot rolls off its toes.

    Parameters
    ----------
    motion : Motion
        A clip whose skeleton has foot and toe bones (ASF, BVH or body-model names).
    clearance : float, optional
        Height above the floor in metres that counts as flight.
    min_duration_s : float, optional
        Shortest flight in seconds.
    floor_quantile : float, optional
        Quantile of the lowest foot point taken as the floor.

    Returns
    -------
    flights : list of (float, float)
        ``(start, stop)`` in seconds, stop exclusive.

    Raises
    ------
    UnknownNameError
        If the skeleton has no foot bones.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf, read_amc
    >>> from motionfusion.features.segmentation import flights_from_motion
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
    >>> [(round(a, 2), round(b, 2)) for a, b in flights_from_motion(m)]  # one hop
    [(0.18, 0.6)]
    """
    sk = motion.skeleton
    for names in _FOOT_BONES:
        idx = [sk.names.index(n) for n in names if n in sk.names]
        if len(idx) >= 2:
            break
    else:
        raise UnknownNameError(f"no foot bones in skeleton (looked for {_FOOT_BONES})")
    q, p = motion.forward_kinematics()
    tips = sk.tip_positions(q, p)
    z = np.minimum(tips[:, idx, 2].min(axis=1), p[:, idx, 2].min(axis=1))
    floor = np.nanquantile(z, floor_quantile)
    n_min = _samples(min_duration_s, motion.rate)
    return [(s / motion.rate, e / motion.rate) for s, e in runs(z > floor + clearance) if e - s >= n_min]


def match_intervals(pred, truth, *, tol_s: float = TOLERANCE_S):
    """One-to-one matching of intervals whose *both* ends differ by at most ``tol_s``.

    Greedy by the larger of the two end errors, smallest first.

    Parameters
    ----------
    pred, truth : list of (float, float)
        Computed and ground-truth intervals in seconds.
    tol_s : float, optional
        Tolerance in seconds (default 0.15).

    Returns
    -------
    pairs : list of (int, int)
        ``(truth_index, pred_index)``, sorted.

    Examples
    --------
    >>> from motionfusion.features.segmentation import match_intervals
    >>> match_intervals([(0.0, 1.0), (1.05, 2.1)], [(1.0, 2.0), (3.0, 4.0)])
    [(0, 1)]
    """
    cands = []
    for i, (ts, te) in enumerate(truth):
        for j, (ps, pe) in enumerate(pred):
            err = max(abs(ps - ts), abs(pe - te))
            if err <= tol_s + 1e-9:
                cands.append((err, i, j))
    cands.sort()
    used_t, used_p, out = set(), set(), []
    for _, i, j in cands:
        if i in used_t or j in used_p:
            continue
        used_t.add(i)
        used_p.add(j)
        out.append((i, j))
    return sorted(out)


def evaluate_boundaries(pred, truth, *, tol_s: float = TOLERANCE_S) -> dict:
    """Segmentation quality against ground truth (intervals in seconds).

    ``correct`` = ground-truth intervals with a computed interval whose both ends lie within
    ``tol_s``; ``recall`` = correct / truth (the thesis's "94 % segmented correctly"),
    ``precision`` = correct / computed, ``f1`` their harmonic mean.

    Parameters
    ----------
    pred, truth : list of (float, float)
        Computed and ground-truth intervals in seconds.
    tol_s : float, optional
        Tolerance in seconds (default 0.15).

    Returns
    -------
    result : dict
        ``truth``, ``computed``, ``correct``, ``recall``, ``precision``, ``f1`` (NaN where
        undefined), ``pairs`` (from :func:`match_intervals`) and ``tolerance_s``.

    Examples
    --------
    >>> from motionfusion.features.segmentation import evaluate_boundaries
    >>> ev = evaluate_boundaries([(0.0, 1.0), (1.05, 2.1)], [(1.0, 2.0), (3.0, 4.0)])
    >>> ev["correct"], ev["recall"], ev["precision"]
    (1, 0.5, 0.5)
    """
    pairs = match_intervals(pred, truth, tol_s=tol_s)
    n_t, n_p, c = len(truth), len(pred), len(pairs)
    rec = c / n_t if n_t else float("nan")
    prec = c / n_p if n_p else float("nan")
    f1 = 2 * c / (n_t + n_p) if (n_t + n_p) else float("nan")
    return {"truth": n_t, "computed": n_p, "correct": c, "recall": rec, "precision": prec, "f1": f1,
            "pairs": pairs, "tolerance_s": tol_s}
