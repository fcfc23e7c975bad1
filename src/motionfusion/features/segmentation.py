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
    """One jump in samples (``stop`` exclusive): takeoff [start, flight_start), flight
    [flight_start, flight_stop), landing [flight_stop, stop)."""

    start: int
    stop: int
    flight_start: int
    flight_stop: int

    def seconds(self, rate: float) -> tuple[float, float]:
        return self.start / rate, self.stop / rate


def filtered_norm(acc, rate: float, window_s: float = WINDOW_S) -> np.ndarray:
    """a = L(‖acc‖₂): centred moving average of the acceleration norm, ``acc (N, 3)`` → ``(N,)``."""
    a = np.linalg.norm(np.asarray(acc, dtype=float), axis=-1)
    w = max(1, int(round(window_s * rate)))
    if w == 1:
        return a
    bad = ~np.isfinite(a)
    out = uniform_filter1d(np.where(bad, 0.0, a), w, mode="nearest")
    if bad.any():  # NaN spreads over the window it falls in
        spread = uniform_filter1d(bad.astype(float), w, mode="nearest") > 0.5 / w
        out[spread] = np.nan
    return out


def runs(mask) -> list[tuple[int, int]]:
    """Maximal runs of True as ``(start, stop)`` with ``stop`` exclusive."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def trunk_acceleration(stream: ImuStream, sensor: str | int = "trunk") -> np.ndarray:
    """The accelerations of the segmentation sensor (by name or index) as ``(N, 3)``."""
    if stream.acc is None:
        raise ParameterError("contact-phase segmentation needs accelerations (stream.acc is missing)")
    if isinstance(sensor, str):
        if sensor not in stream.names:
            raise UnknownNameError(f"segmentation sensor {sensor!r} not in stream (has {', '.join(stream.names)}); "
                           "pass sensor= one of them (the thesis uses the trunk sensor)")
        sensor = stream.names.index(sensor)
    return stream.acc[:, sensor]


def contact_phases(a_filtered, tau: float = TAU_TRAMPOLINE, min_samples: int = 1) -> list[tuple[int, int]]:
    """Runs with ``a > tau`` (contact phases), dropping runs shorter than ``min_samples``."""
    a = np.asarray(a_filtered, dtype=float)
    with np.errstate(invalid="ignore"):
        return [(s, e) for s, e in runs(a > tau) if e - s >= min_samples]


def jumps_from_contacts(contacts, a_filtered=None, flight_below: float | None = None,
                        min_flight: int = 1) -> list[JumpSegment]:
    """Jumps between consecutive contact phases (see the module docstring).

    A gap shorter than ``min_flight`` (samples) is no flight but a brief dip of ``a`` below τ
    inside one contact: the two runs around it are joined into one contact phase (so its
    midpoint, the boundary between two jumps, is that of the whole contact). ``flight_below``
    needs ``a_filtered`` and keeps only gaps in which ``a`` falls below it (free fall); a gap
    failing it (standing between floor jumps) separates two contacts but is no jump.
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


def segment_jumps(stream: ImuStream, tau: float = TAU_TRAMPOLINE, window_s: float = WINDOW_S,
                  sensor: str | int = "trunk", flight_below: float | None = None,
                  min_flight_s: float = 0.05, min_contact_s: float = 0.0) -> list[JumpSegment]:
    """Contact-phase segmentation of a stream (thesis §4.3): the jumps, in samples."""
    a = filtered_norm(trunk_acceleration(stream, sensor), stream.rate, window_s)
    contacts = contact_phases(a, tau, max(1, int(round(min_contact_s * stream.rate))))
    return jumps_from_contacts(contacts, a, flight_below, max(1, int(round(min_flight_s * stream.rate))))


def flight_phases(stream: ImuStream, below: float, window_s: float = WINDOW_S, sensor: str | int = "trunk",
                  min_flight_s: float = 0.05) -> list[tuple[int, int]]:
    """Free-fall phases, runs with filtered ‖a‖ < ``below`` (for floor jumps), in samples."""
    a = filtered_norm(trunk_acceleration(stream, sensor), stream.rate, window_s)
    with np.errstate(invalid="ignore"):
        return [(s, e) for s, e in runs(a < below) if (e - s) >= max(1, int(round(min_flight_s * stream.rate)))]


# ---------------------------------------------------------------------- ground truth and evaluation
_FOOT_BONES = (("ltoes", "rtoes", "lfoot", "rfoot"),
               ("LeftToeBase", "RightToeBase", "LeftFoot", "RightFoot"),
               ("LeftToe", "RightToe", "LeftAnkle", "RightAnkle"))


def flights_from_motion(motion, clearance: float = 0.03, min_duration_s: float = 0.05,
                        floor_quantile: float = 0.1) -> list[tuple[float, float]]:
    """Ground-truth flight phases (seconds, end exclusive) from mocap foot heights.

    The lowest point of the feet (joints and tips of toe and foot bones) per frame is compared
    with the floor height, taken as the ``floor_quantile`` quantile of that lowest point over the
    clip (the clip must stand on the floor most of the time); flight is ``lowest > floor +
    clearance`` for at least ``min_duration_s``. This is an approximation: skeleton fits put the
    toes a few centimetres above or below the floor and a foot rolls off its toes.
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
    n_min = max(1, int(round(min_duration_s * motion.rate)))
    return [(s / motion.rate, e / motion.rate) for s, e in runs(z > floor + clearance) if e - s >= n_min]


def match_intervals(pred, truth, tol_s: float = TOLERANCE_S):
    """One-to-one matching of intervals (seconds) whose *both* ends differ by at most ``tol_s``.

    Returns a list of ``(truth_index, pred_index)``; greedy by the larger of the two end
    errors, smallest first.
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


def evaluate_boundaries(pred, truth, tol_s: float = TOLERANCE_S) -> dict:
    """Segmentation quality against ground truth (intervals in seconds).

    ``correct`` = ground-truth intervals with a computed interval whose both ends lie within
    ``tol_s``; ``recall`` = correct / truth (the thesis's "94 % segmented correctly"),
    ``precision`` = correct / computed, ``f1`` their harmonic mean.
    """
    pairs = match_intervals(pred, truth, tol_s)
    n_t, n_p, c = len(truth), len(pred), len(pairs)
    rec = c / n_t if n_t else float("nan")
    prec = c / n_p if n_p else float("nan")
    f1 = 2 * c / (n_t + n_p) if (n_t + n_p) else float("nan")
    return {"truth": n_t, "computed": n_p, "correct": c, "recall": rec, "precision": prec, "f1": f1,
            "pairs": pairs, "tolerance_s": tol_s}
