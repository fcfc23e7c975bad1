"""Whole jobs for the CLI, file to file with their figures (cross-modal retrieval, thesis ch. 3).

* :func:`write_report` — the ``evaluate-retrieval`` report: per-query CSV, Markdown tables,
  ``summary.json`` and the figures (confusion, true-match distribution, distance functions).

The measures are computed in :mod:`motionfusion.retrieval.experiments` and
:mod:`motionfusion.retrieval.evaluation`; the figures come from :mod:`motionfusion.viz.retrieval`.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..features.inertial import FEATURES
from ..io.atomic import atomic_path, check_new
from ..retrieval.database import Database
from ..retrieval.evaluation import confusion, summarize
from ..viz import retrieval as vz

__all__ = ["report_paths", "write_report"]


def report_paths(out_dir, features=FEATURES) -> list[Path]:
    """The files :func:`write_report` writes into ``out_dir`` for ``features`` (to check them first)."""
    out = Path(out_dir)
    return ([out / n for n in ("queries.csv", "summary.md", "summary.json", "distance_function.png")]
            + [out / f"{k}_{f}.png" for f in features for k in ("confusion", "true_matches")])


def write_report(out_dir, results, skipped, db: Database, deltas=None, rows=None, label_column="", *, extra=None,
                 force: bool = False) -> dict:
    """Tables (CSV, Markdown), figures and ``summary.json`` of an evaluation; returns the summary.

    An earlier report in ``out_dir`` is replaced only with ``force`` (checked before anything is
    written, :func:`~motionfusion.io.atomic.check_new`); the folder is created if needed.
    """
    out = Path(out_dir)
    check_new(report_paths(out, sorted({r.feature for r in results}) or FEATURES), force=force, make_parents=True)
    out.mkdir(parents=True, exist_ok=True)
    summ = summarize(results)
    classes = db.class_names()
    summary = {"database": str(db.path), "layout": db.layout, "rate_hz": db.rate, "smooth_hz": db.smooth_hz,
               "queries": len({r.query for r in results}), "features": {}, "skipped_queries": [
                   {"file": r.get("file"), "label": r.get(label_column)} for r in skipped]}
    for f, s in summ.items():
        summary["features"][f] = {k: s[k] for k in ("mu_t", "mu_f", "mu_f5", "alpha", "beta", "max_f", "queries")}
        summary["features"][f]["per_class"] = s["per_class"]
    if extra:
        summary.update(extra)
    # per-query CSV
    with atomic_path(out / "queries.csv", force=True) as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["query", "label", "feature", "mu_t", "mu_f", "mu_f5", "alpha", "beta", "max_f"])
            for r in results:
                w.writerow([r.query, r.label, r.feature] + [f"{getattr(r, k):.5f}" for k in
                                                           ("mu_t", "mu_f", "mu_f5", "alpha", "beta", "max_f")])
    md = ["| feature | μ_T | μ_F | μ_F^5% | α | β | max F | queries |", "|---|---|---|---|---|---|---|---|"]
    for f, s in summary["features"].items():
        md.append(f"| {f} | {s['mu_t']:.3f} | {s['mu_f']:.3f} | {s['mu_f5']:.3f} | {s['alpha']:.3f} | "
                  f"{s['beta']:.3f} | {s['max_f']:.3f} | {s['queries']} |")
    cls = sorted({c for s in summary["features"].values() for c in s["per_class"]})
    md += ["", "Maximum F-measure per class", "", "| feature | " + " | ".join(cls) + " | mean |",
           "|---" * (len(cls) + 2) + "|"]
    for f, s in summary["features"].items():
        vals = [s["per_class"].get(c, {}).get("max_f", np.nan) for c in cls]
        md.append(f"| {f} | " + " | ".join(f"{v:.2f}" for v in vals) + f" | {np.nanmean(vals):.2f} |")
    with atomic_path(out / "summary.md", force=True) as tmp:
        Path(tmp).write_text("\n".join(md) + "\n")
    with atomic_path(out / "summary.json", force=True) as tmp:
        Path(tmp).write_text(json.dumps(summary, indent=2, default=float))
    # figures
    for f in summ:
        vz.plot_confusion(confusion(results, classes, f), classes, out / f"confusion_{f}.png", title=f"v_{f}")
        vz.plot_true_match_distribution([r for r in results if r.feature == f], classes,
                                        out / f"true_matches_{f}.png", title=f"v_{f}")
    if deltas and rows:
        i0 = next(iter(k[0] for k in deltas))
        lab = str(rows[i0][label_column])
        vz.plot_distance_functions({f: deltas[(i0, f)] for f in summ if (i0, f) in deltas}, db, lab,
                                   out / "distance_function.png", title=f"query {rows[i0].get('file')}")
    return summary
