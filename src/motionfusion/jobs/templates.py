"""Whole jobs for the CLI, file to file with their figures (motion templates, thesis ch. 4).

* :func:`learn_templates_from_csv` — ``motionfusion templates learn CLIPS.csv --label-column COL
  --sensors PRESET --features I5A3W -o TEMPLATES.h5 [--plot DIR]``
* :func:`classify_file` — ``motionfusion classify STREAM [--asf ASF] --templates TEMPLATES.h5
  [--segment none|contact|templates] [--truth CSV] [--plot OUT.png]``

Both raise :class:`~motionfusion.errors.FormatError` for unreadable or invalid inputs (the CLI's
exit status 2) and :class:`~motionfusion.io.atomic.OutputExistsError` before doing any work
when an output exists and ``force`` is not given. The computing steps are in
:mod:`motionfusion.templates.jobs`; figures come from :mod:`motionfusion.viz.templates`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..features.motion_features import compute_features
from ..features.segmentation import TAU_TRAMPOLINE, TOLERANCE_S
from ..io.atomic import check_new, check_suffix
from ..progress import track
from ..retrieval.database import read_clip_list
from ..templates.data import DEFAULT_LAYOUT, DEFAULT_RATE, DEFAULT_SMOOTH_HZ, layout_spec, load_clip_motion, \
    motion_stream
from ..templates.io import load_templates, save_templates
from ..templates.jobs import SEGMENT_MODES, classify_stream, evaluate_segments, learn_templates, read_stream, \
    read_truth_csv
from ..viz.templates import plot_feature_matrix, plot_template, plot_templates_overview, plot_timeline

__all__ = ["learn_templates_from_csv", "classify_file"]


def _check_outputs(out, plot_dir, force, labels=()):
    """Refuse existing outputs (the template file and, with ``plot_dir``, the figures for the
    classes ``labels``) before any work is done, unless ``force``."""
    check_suffix(out, (".h5", ".hdf5"), "the templates (HDF5)")
    check_new([out], force=force)
    if plot_dir is not None:
        check_new(_plot_paths(plot_dir, labels), force=force, make_parents=True)  # the folder is created


def _plot_paths(plot_dir, labels):
    """The figures :func:`learn_templates_from_csv` writes for classes ``labels`` (sorted order)."""
    d = Path(plot_dir)
    return ([d / f"template_{i:02d}_{_safe(lab)}.png" for i, lab in enumerate(sorted({str(x) for x in labels}))]
            + [d / "templates_masked.png", d / "features_example.png"])


def learn_templates_from_csv(csv_path, label_column: str, *, out, sensors=DEFAULT_LAYOUT, features="I5A3W",
                             plot_dir=None, force: bool = False, rate: float = DEFAULT_RATE,
                             smooth_hz: float | None = DEFAULT_SMOOTH_HZ, progress=False) -> list[dict]:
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
    for r in track(rows, progress=progress, desc="learning templates", unit="clip"):
        m = load_clip_motion(r)
        F = compute_features(motion_stream(m, layout=spec, rate=rate, smooth_hz=smooth_hz), features=features)
        examples.append((r[label_column], F, r["file"]))
    tset = learn_templates(examples, features=features, layout=spec, rate=rate, smooth_hz=smooth_hz,
                           label_column=label_column, meta={"clip_list": str(csv_path)})
    save_templates(out, tset, force=force, sources=[str(csv_path)] + [r["file"] for r in rows])
    summary = [{"label": t.label, "examples": t.n_examples, "frames": t.length,
                "seconds": round(t.length / tset.rate, 3), "mean_variance": float(np.mean(t.variance)),
                "self_cost_max": float(np.max(t.self_costs)) if t.self_costs is not None else float("nan")}
               for t in tset.templates]
    if plot_dir is not None:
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


def classify_file(stream_path, templates_path, *, asf=None, segment: str = "none", truth_csv=None, plot=None,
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
    for name, v, lo in (("tolerance_s (--tolerance, s)", tolerance_s, 0.0), ("tau (--tau, m/s²)", tau, None),
                        ("flight_below (--flight-below, m/s²)", flight_below, None)):
        if v is None:
            continue
        if not np.isfinite(v) or (v < lo if lo is not None else v <= 0):
            raise ParameterError(f"{name}: expected a finite number {'≥ 0' if lo is not None else '> 0'}, got {v!r}")
    check_suffix(plot, (".png",), "the timeline (PNG)")
    check_new([plot], force=force)
    tset = load_templates(templates_path)
    truth = None
    if truth_csv is not None:
        name = Path(stream_path).name
        truth = read_truth_csv(truth_csv, sequence=name.split(".")[0] if "." in name else name)
        have = {lab for _, _, lab in truth}
        if truth and not have & set(tset.labels):
            raise FormatError(truth_csv, f"none of its labels ({', '.join(sorted(have)[:6])}"
                                         f"{', …' if len(have) > 6 else ''}) is a class of {templates_path} "
                                         f"({', '.join(tset.labels[:6])}{', …' if len(tset.labels) > 6 else ''}): "
                                         "the accuracy would be 0 by construction; label the truth with the "
                                         "templates' classes")
    stream = read_stream(stream_path, tset, asf=asf, rate=rate)
    res = classify_stream(stream, tset, segment=segment, mask=mask, tau=tau, flight_below=flight_below)
    if segment == "none":
        res[0].stop = stream.n_samples
    rows = [r.row(tset.rate) for r in res]
    acc = None
    if truth is not None:
        pred = [(r["start_s"], r["end_s"], r["label"]) for r in rows]
        acc = evaluate_segments(pred, truth, tol_s=tolerance_s, check_boundaries=segment != "none")["accuracy"]
    if plot is not None:
        plot_timeline(rows, truth, stream.duration, plot, classes=tset.labels,
                      title=f"{Path(stream_path).name}: segment={segment}" +
                            (f", accuracy {acc:.0%}" if acc is not None else ""))
    return rows, acc
