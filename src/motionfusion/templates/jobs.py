"""Whole jobs for the CLI: learn templates from a clip list, classify a stream file.

* :func:`learn_templates_from_csv` — ``motionfusion templates learn CLIPS.csv --label-column COL
  --sensors PRESET --features I5A3W -o TEMPLATES.h5 [--plot DIR]``
* :func:`classify_file` — ``motionfusion classify STREAM [--asf ASF] --templates TEMPLATES.h5
  [--segment none|contact|templates] [--truth CSV] [--plot OUT.png]``

Both raise :class:`~motionfusion.errors.FormatError` for unreadable or invalid inputs (the CLI's
exit status 2) and :class:`~motionfusion.io.atomic.OutputExistsError` before doing any work
when an output exists and ``force`` is not given.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import FormatError, ParameterError
from ..features.motion_features import compute_features, feature_kinds, feature_names, feature_set_name, \
    required_sensors
from ..features.segmentation import TAU_TRAMPOLINE, TOLERANCE_S, WINDOW_S, match_intervals, segment_jumps
from ..io.atomic import check_new
from ..retrieval.database import read_clip_list
from ..sensors.imu import ImuStream
from .classify import SegmentResult, classify, classify_segments, distances
from .data import DEFAULT_LAYOUT, DEFAULT_RATE, DEFAULT_SMOOTH_HZ, layout_spec, load_clip_motion, motion_stream, \
    stream_at
from .io import load_templates, save_templates
from .model import TemplateSet, learn_template
from .search import segment_optimal

SEGMENT_MODES = ("none", "contact", "templates")


# ---------------------------------------------------------------------- learning
def learn_templates(examples, features="I5A3W", layout=DEFAULT_LAYOUT, rate: float = DEFAULT_RATE,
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


def _check_outputs(out, plot_dir, force, labels=()):
    """Refuse existing outputs (the template file and, with ``plot_dir``, the figures for the
    classes ``labels``) before any work is done, unless ``force``."""
    check_new([out], force=force)
    if plot_dir is not None:
        check_new(_plot_paths(plot_dir, labels), force=force, make_parents=True)  # the folder is created


def _plot_paths(plot_dir, labels):
    """The figures :func:`learn_templates_from_csv` writes for classes ``labels`` (sorted order)."""
    d = Path(plot_dir)
    return ([d / f"template_{i:02d}_{_safe(lab)}.png" for i, lab in enumerate(sorted({str(x) for x in labels}))]
            + [d / "templates_masked.png", d / "features_example.png"])


def learn_templates_from_csv(csv_path, label_column: str, sensors=DEFAULT_LAYOUT, features="I5A3W", out=None,
                             plot_dir=None, force: bool = False, rate: float = DEFAULT_RATE,
                             smooth_hz: float | None = DEFAULT_SMOOTH_HZ, progress: bool = False) -> list[dict]:
    """Learn one template per class from a clip list and write ``out``; returns summary rows.

    The CSV needs ``file`` (relative to the CSV, ASF/AMC, BVH or HDF5 mocap) and
    ``label_column``; an ``asf`` column names the skeleton. Virtual sensors in layout
    ``sensors`` are simulated on each clip (the layout is stored, so ``classify`` can simulate the
    same sensors). Rows: ``label, examples, frames, seconds, mean_variance, self_cost_max``.
    """
    if out is None:
        raise ParameterError("learn_templates_from_csv: give an output path")
    _check_outputs(out, plot_dir, force)
    spec = layout_spec(sensors)
    rows = read_clip_list(csv_path, label_column)
    _check_outputs(out, plot_dir, force, [r[label_column] for r in rows])
    examples = []
    for r in tqdm(rows, desc="learning templates", unit="clip", disable=not progress):
        m = load_clip_motion(r)
        F = compute_features(motion_stream(m, spec, rate, smooth_hz), features)
        examples.append((r[label_column], F, r["file"]))
    tset = learn_templates(examples, features, spec, rate, smooth_hz, label_column=label_column,
                           meta={"clip_list": str(csv_path)})
    save_templates(out, tset, force=force, sources=[str(csv_path)] + [r["file"] for r in rows])
    summary = [{"label": t.label, "examples": t.n_examples, "frames": t.length,
                "seconds": round(t.length / tset.rate, 3), "mean_variance": float(np.mean(t.variance)),
                "self_cost_max": float(np.max(t.self_costs)) if t.self_costs is not None else float("nan")}
               for t in tset.templates]
    if plot_dir is not None:
        from ..viz.templates import plot_feature_matrix, plot_template, plot_templates_overview

        d = Path(plot_dir)
        d.mkdir(parents=True, exist_ok=True)
        for i, t in enumerate(tset.templates):
            plot_template(t, tset, d / f"template_{i:02d}_{_safe(t.label)}.png", force=force)
        plot_templates_overview(tset, d / "templates_masked.png", force=force)
        lab, F, fl = examples[0]
        plot_feature_matrix(F, tset.feature_names, tset.rate, d / "features_example.png",
                            title=f"{Path(fl).name} ({lab}), feature set {tset.features}", force=force)
    return summary


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in s)[:40]


# ---------------------------------------------------------------------- classification
def read_stream(path, tset: TemplateSet, asf=None, rate: float | None = None) -> ImuStream:
    """An IMU stream at the templates' rate from an IMU container (``/imu``) or a mocap file
    (virtual sensors in the templates' layout)."""
    from ..io import hdf5
    from ..io.formats import load_motion

    path = Path(path)
    if not path.exists():
        raise FormatError(path, "no such file")
    if path.suffix.lower() in (".h5", ".hdf5"):
        with hdf5.open_checked(path) as f:
            has_imu, has_motion = "imu" in f, "motion" in f
        if has_imu:
            s = hdf5.read_imu_h5(path)
            missing = [n for n in required_sensors(tset.features) if n not in s.names]
            if missing:
                raise FormatError(path, f"/imu lacks sensor(s) {missing} that feature set {tset.features} reads "
                                        f"(has {', '.join(s.names)})")
            return stream_at(s, tset.rate)
        if not has_motion:
            raise FormatError(path, "neither an /imu nor a /motion group")
    m = load_motion(path, asf=asf, rate=rate)
    return motion_stream(m, tset.layout, tset.rate, tset.smooth_hz)


def read_truth_csv(path) -> list[tuple[float, float, str]]:
    """Ground truth ``start_s,end_s,label`` rows."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    with open(path, newline="") as fh:
        rd = csv.DictReader(fh)
        need = ("start_s", "end_s", "label")
        if rd.fieldnames is None or any(c not in rd.fieldnames for c in need):
            raise FormatError(path, f"expected columns start_s,end_s,label (got {rd.fieldnames})", 1)
        out = []
        for i, r in enumerate(rd, 2):
            try:
                s, e = float(r["start_s"]), float(r["end_s"])
            except ValueError:
                raise FormatError(path, "start_s and end_s must be numbers (seconds)", i) from None
            if not e > s:
                raise FormatError(path, f"end_s {e} is not after start_s {s}", i)
            out.append((s, e, r["label"]))
    return out


def classify_stream(stream: ImuStream, tset: TemplateSet, segment: str = "none", mask: str | None = None,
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
    F = compute_features(s, tset.features)
    bad = ~np.all(np.isfinite(F), axis=1)
    if bad.any():
        i = np.flatnonzero(bad)
        raise ParameterError(f"stream: {i.size} of {len(F)} samples have no valid features (NaN or missing "
                         f"orientation/acc), the first at {i[0] / tset.rate:.2f} s; cut the stream to its valid part "
                         "or fill the gaps first")
    if segment == "none":
        return [classify(F, tset, mask)]
    if segment == "contact":
        jumps = segment_jumps(s, tau=tau, window_s=window_s, sensor=contact_sensor, flight_below=flight_below)
        return classify_segments(F, [(j.start, j.stop) for j in jumps], tset, mask)
    from .search import default_unlabelled_cost

    dec = decimate if decimate is not None else max(1, int(round(tset.rate / 50.0)))
    segs = segment_optimal(F, tset, mask, default_unlabelled_cost(tset, unlabelled_factor), decimate=dec)
    out = []
    for lab, a, b in segs:
        d = distances(F[a:b], tset, mask, decimate=dec)
        i = tset.labels.index(lab)
        others = [(v, lab2) for v, lab2 in zip(d, tset.labels) if lab2 != lab]
        rv, rl = min(others) if others else (float("inf"), "")
        out.append(SegmentResult(a, b, lab, float(d[i]), rl, float(rv), {t: float(v) for t, v in zip(tset.labels, d)}))
    return out


def evaluate_segments(pred, truth, tol_s: float = TOLERANCE_S, check_boundaries: bool = True) -> dict:
    """Routine accuracy (§4.6.2): a ground-truth move is correct when a computed segment has both
    ends within ``tol_s`` and the same label. ``pred``/``truth``: ``(start_s, end_s, label)``.

    Also returns ``segmented`` (boundaries right, any label) and ``overlap_label`` (the computed
    segment overlapping a move the most has its label — a boundary-free measure).
    """
    n = len(truth)
    if not check_boundaries:
        ok = sum(1 for _, _, lab in truth if pred and pred[0][2] == lab)
        return {"moves": n, "correct": ok, "accuracy": ok / n if n else float("nan"), "tolerance_s": None}
    pairs = match_intervals([p[:2] for p in pred], [t[:2] for t in truth], tol_s)
    ok = sum(1 for i, j in pairs if pred[j][2] == truth[i][2])
    ol = 0
    for s, e, lab in truth:
        ov = [(min(pe, e) - max(ps, s), pl) for ps, pe, pl in pred]
        ov = [x for x in ov if x[0] > 0]
        if ov and max(ov)[1] == lab:
            ol += 1
    return {"moves": n, "computed": len(pred), "correct": ok, "accuracy": ok / n if n else float("nan"),
            "segmented": len(pairs), "overlap_label": ol / n if n else float("nan"), "tolerance_s": tol_s}


def classify_file(stream_path, templates_path, asf=None, segment: str = "none", truth_csv=None, plot=None,
                  mask: str | None = None, tau: float = TAU_TRAMPOLINE, flight_below: float | None = None,
                  tolerance_s: float = TOLERANCE_S, rate: float | None = None, force: bool = False):
    """Classify a stream file with a template file; returns ``(rows, accuracy)``.

    ``rows``: one dict per segment — ``start_s, end_s, label, cost, runner_up, runner_up_cost``.
    ``accuracy``: None without ``truth_csv``; else the fraction of ground-truth moves whose
    boundaries (within ``tolerance_s``) and label were found (with ``segment="none"`` the single
    segment's label is compared with every ground-truth row, boundaries unchecked).
    ``plot``: a PNG timeline of the result (and the ground truth).
    """
    if segment not in SEGMENT_MODES:
        raise ParameterError(f"unknown segmentation {segment!r}; expected one of {', '.join(SEGMENT_MODES)}")
    check_new([plot], force=force)
    tset = load_templates(templates_path)
    truth = read_truth_csv(truth_csv) if truth_csv is not None else None
    stream = read_stream(stream_path, tset, asf=asf, rate=rate)
    res = classify_stream(stream, tset, segment, mask=mask, tau=tau, flight_below=flight_below)
    if segment == "none":
        res[0].stop = stream.n_samples
    rows = [r.row(tset.rate) for r in res]
    acc = None
    if truth is not None:
        pred = [(r["start_s"], r["end_s"], r["label"]) for r in rows]
        acc = evaluate_segments(pred, truth, tolerance_s, check_boundaries=segment != "none")["accuracy"]
    if plot is not None:
        from ..viz.templates import plot_timeline

        plot_timeline(rows, truth, stream.duration, plot, classes=tset.labels,
                      title=f"{Path(stream_path).name}: segment={segment}" +
                            (f", accuracy {acc:.0%}" if acc is not None else ""))
    return rows, acc
