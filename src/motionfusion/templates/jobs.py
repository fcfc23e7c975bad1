"""Learning and classification steps on data: templates from examples, a stream from a file,
classification of a stream, evaluation of segments against ground truth.

The whole file-to-file jobs with their figures (``templates learn``, ``classify``) are in
:mod:`motionfusion.jobs.templates`; this module returns data only.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..features.motion_features import compute_features, feature_kinds, feature_names, feature_set_name, \
    required_sensors
from ..features.segmentation import TAU_TRAMPOLINE, TOLERANCE_S, WINDOW_S, match_intervals, segment_jumps
from ..sensors.imu import ImuStream
from .classify import SegmentResult, classify_segments, classify_whole, distances
from .data import DEFAULT_LAYOUT, DEFAULT_RATE, DEFAULT_SMOOTH_HZ, motion_stream, stream_at
from .model import TemplateSet, learn_template
from .search import segment_optimal

SEGMENT_MODES = ("none", "contact", "templates")


# ---------------------------------------------------------------------- learning
def learn_templates(examples, *, features="I5A3W", layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
                    smooth_hz: float | None = DEFAULT_SMOOTH_HZ, mask: str = "quantile", steps: str = "thesis",
                    rounds: int = 2, label_column: str = "", self_costs: bool = True, meta=None) -> TemplateSet:
    """A :class:`TemplateSet` from ``examples`` = ``[(label, F (frames, f), file), …]``.

    One template per label, classes in sorted order. With ``self_costs`` the distance Δ_C of each
    training example to its own class template (mask ``mask``) is stored: it sets the default
    reject threshold of template segmentation.
    """
    fs = feature_set_name(features)
    by = {}
    for lab, F, fl in examples:
        by.setdefault(str(lab), []).append((np.asarray(F, dtype=float), fl))
    if not by:
        raise ParameterError("learn_templates: no examples")
    temps = [learn_template(lab, [F for F, _ in v], rounds=rounds, files=[f for _, f in v])
             for lab, v in sorted(by.items())]
    tset = TemplateSet(temps, fs, feature_names(fs), feature_kinds(fs), float(rate),
                       layout if isinstance(layout, str) else "custom", smooth_hz, mask=mask, steps=steps,
                       rounds=rounds, label_column=label_column, meta=dict(meta or {}))
    if self_costs:
        for i, t in enumerate(temps):
            t.self_costs = np.array([distances(F, tset)[i] for F, _ in by[t.label]])
    return tset


# ---------------------------------------------------------------------- classification
def read_stream(path, tset: TemplateSet, *, asf=None, rate: float | None = None) -> ImuStream:
    """An IMU stream at the templates' rate from an IMU container (``/imu``) or a mocap file
    (virtual sensors in the templates' layout)."""
    from ..io import hdf5
    from ..io.formats import load_motion

    path = Path(path)
    if not path.exists():
        raise FormatError(path, "no such file")
    from ..io._text import fmt_suffix

    ext = fmt_suffix(path)
    is_imu = ext in (".csv", ".mat")  # IMU logs (CSV layouts, qmt .mat) through the one IMU loader
    if ext in (".h5", ".hdf5"):
        from ..io.broad import is_broad

        is_imu = is_broad(path)
        if not is_imu:
            with hdf5.open_checked(path) as f:
                is_imu, has_motion = "imu" in f, "motion" in f
            if not is_imu and not has_motion:
                raise FormatError(path, "neither an /imu nor a /motion group")
    if is_imu:
        from ..io.formats import load_imu
        from ..sensors.layouts import select_sensors

        s = load_imu(path)
        need = required_sensors(tset.features)
        if any(n not in s.names for n in need):  # real names (qmt forearm_left …) as retrieve maps them
            try:
                s, _ = select_sensors(s, need)
            except KeyError as e:
                raise FormatError(path, f"lacks sensor(s) that feature set {tset.features} reads: {e}") from None
        return stream_at(s, tset.rate)
    m = load_motion(path, asf=asf, rate=rate)
    return motion_stream(m, layout=tset.layout, rate=tset.rate, smooth_hz=tset.smooth_hz)


def read_truth_csv(path, *, sequence: str | None = None) -> list[tuple[float, float, str]]:
    """Ground truth ``start_s,end_s,label`` rows.

    A CSV with a ``sequence`` column holding several sequences (as the CMU ``segments.csv``) is
    cut to the rows of ``sequence`` (the stream file's name without extensions); without
    ``sequence`` such a file is refused: the times of different takes cannot be compared with one
    stream.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    with open(path, newline="") as fh:
        rd = csv.DictReader(fh)
        need = ("start_s", "end_s", "label")
        if rd.fieldnames is None or any(c not in rd.fieldnames for c in need):
            raise FormatError(path, f"expected columns start_s,end_s,label (got {rd.fieldnames})", 1)
        rows = list(enumerate(rd, 2))
        seqs = list(dict.fromkeys(r.get("sequence") or "" for _, r in rows)) if "sequence" in rd.fieldnames else []
        if len(seqs) > 1:
            if sequence is None or sequence not in seqs:
                raise FormatError(path, f"holds the moves of {len(seqs)} sequences ({', '.join(seqs[:6])}"
                                        f"{', …' if len(seqs) > 6 else ''}) in its 'sequence' column"
                                        + (f", none named {sequence!r} like the stream" if sequence else "")
                                        + "; keep the stream's rows only")
            rows = [(i, r) for i, r in rows if r.get("sequence") == sequence]
        out = []
        for i, r in rows:
            try:
                s, e = float(r["start_s"]), float(r["end_s"])
            except ValueError:
                raise FormatError(path, "start_s and end_s must be numbers (seconds)", i) from None
            if not e > s:
                raise FormatError(path, f"end_s {e} is not after start_s {s}", i)
            out.append((s, e, r["label"]))
    return out


def classify_stream(stream: ImuStream, tset: TemplateSet, *, segment: str = "none", mask: str | None = None,
                    tau: float = TAU_TRAMPOLINE, flight_below: float | None = None, window_s: float = WINDOW_S,
                    contact_sensor: str = "trunk", unlabelled_factor: float = 1.5,
                    decimate: int | None = None) -> list[SegmentResult]:
    """Segment (``none``, ``contact`` or ``templates``) and label a stream.

    ``contact``: jumps between contact phases of ``contact_sensor`` (§4.3; ``tau``,
    ``flight_below`` as in :func:`motionfusion.features.segmentation.segment_jumps`);
    ``templates``: optimal non-overlapping template occurrences (:func:`segment_optimal`,
    unlabelled cost λ = ``unlabelled_factor`` × the largest training self cost; the search, the
    end trimming and the per-segment costs run on every ``decimate``-th frame, by default
    rate / 50 Hz — 50 Hz is the rate of the thesis's retrieval experiments).
    """
    if segment not in SEGMENT_MODES:
        raise ParameterError(f"unknown segmentation {segment!r}; expected one of {', '.join(SEGMENT_MODES)}")
    s = stream_at(stream, tset.rate)
    F = compute_features(s, features=tset.features)
    bad = ~np.all(np.isfinite(F), axis=1)
    if bad.any():
        i = np.flatnonzero(bad)
        raise ParameterError(f"stream: {i.size} of {len(F)} samples have no valid features (NaN or missing "
                         f"orientation/acc), the first at {i[0] / tset.rate:.2f} s; cut the stream to its valid part "
                         "or fill the gaps first")
    if segment == "none":
        return [classify_whole(F, tset, mask=mask, rate=tset.rate)]
    if segment == "contact":
        jumps = segment_jumps(s, tau=tau, window_s=window_s, sensor=contact_sensor, flight_below=flight_below)
        return classify_segments(F, [(j.start, j.stop) for j in jumps], tset, mask=mask)
    from .search import default_unlabelled_cost

    dec = decimate if decimate is not None else max(1, int(round(tset.rate / 50.0)))
    segs = segment_optimal(F, tset, mask=mask, unlabelled_cost=default_unlabelled_cost(tset, factor=unlabelled_factor),
                           decimate=dec)
    out = []
    for lab, a, b in segs:
        d = distances(F[a:b], tset, mask=mask, decimate=dec)
        i = tset.labels.index(lab)
        others = [(v, lab2) for v, lab2 in zip(d, tset.labels) if lab2 != lab]
        rv, rl = min(others) if others else (float("inf"), "")
        out.append(SegmentResult(a, b, lab, float(d[i]), rl, float(rv), {t: float(v) for t, v in zip(tset.labels, d)}))
    return out


def evaluate_segments(pred, truth, *, tol_s: float = TOLERANCE_S, check_boundaries: bool = True) -> dict:
    """Routine accuracy (§4.6.2): a ground-truth move is correct when a computed segment has both
    ends within ``tol_s`` and the same label. ``pred``/``truth``: ``(start_s, end_s, label)``.

    Also returns ``segmented`` (boundaries right, any label) and ``overlap_label`` (the computed
    segment overlapping a move the most has its label — a boundary-free measure).
    """
    n = len(truth)
    if not check_boundaries:
        ok = sum(1 for _, _, lab in truth if pred and pred[0][2] == lab)
        return {"moves": n, "correct": ok, "accuracy": ok / n if n else float("nan"), "tolerance_s": None}
    pairs = match_intervals([p[:2] for p in pred], [t[:2] for t in truth], tol_s=tol_s)
    ok = sum(1 for i, j in pairs if pred[j][2] == truth[i][2])
    ol = 0
    for s, e, lab in truth:
        ov = [(min(pe, e) - max(ps, s), pl) for ps, pe, pl in pred]
        ov = [x for x in ov if x[0] > 0]
        if ov and max(ov)[1] == lab:
            ol += 1
    return {"moves": n, "computed": len(pred), "correct": ok, "accuracy": ok / n if n else float("nan"),
            "segmented": len(pairs), "overlap_label": ol / n if n else float("nan"), "tolerance_s": tol_s}
