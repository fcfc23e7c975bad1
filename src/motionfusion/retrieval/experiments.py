"""The thesis's retrieval experiments (§3.3–3.4) on any clip list, as library functions.

* :func:`query_features` — a query clip's features under the database's own settings (layout,
  rate, smoothing), optionally with the IMU noise model or re-timed (speed factor).
* :func:`evaluate_queries` — every query against a database: per-query measures, summary,
  confusion; queries whose class is not in the database are returned separately.
* :func:`speed_experiment` — one instance re-timed to several speeds inside a document with
  distractors, queried at 1× (Table 3.1 in spirit): the cost of each re-timed instance
  relative to the false-alarm mean, per feature.

The CLI (``evaluate-retrieval``) and ``benchmarks/bench_retrieval.py`` call these.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..features.inertial import FEATURES
from ..io.formats import load_clip
from ..motion import Motion
from ..sensors.noise import NoiseModel
from .database import Database, clip_stream, stream_features
from .evaluation import QueryResult, confusion, evaluate_query, summarize


load_query_motion = load_clip  # one implementation, in motionfusion.io.formats


def query_features(db: Database, motion: Motion, noise: NoiseModel | None = None, rng=None,
                   speed: float = 1.0, smooth_hz="db", estimate_orientation: str | None = None) -> dict[str, np.ndarray]:
    sm = db.smooth_hz if smooth_hz == "db" else smooth_hz
    s = clip_stream(motion, db.layout, db.rate, sm, noise, rng, speed, estimate_orientation)
    return stream_features(s)


def _self_clip(db: Database, row: dict) -> int | None:
    f = row.get("file")
    for i, c in enumerate(db.clips):
        if c.file == f:
            return i
    return None


def evaluate_queries(db: Database, rows: list[dict], label_column: str, features=FEATURES, exclude_self=False,
                     noise: NoiseModel | None = None, seed: int = 0, progress: bool = True, max_rank: int = 100,
                     smooth_hz="db", estimate_orientation: str | None = None):
    """Run every query row against ``db``; returns ``(results, skipped_rows, deltas)``.

    ``deltas[(i, feature)]`` keeps the distance function of query ``i`` for figures.
    """
    classes = set(db.class_names())
    rng = np.random.default_rng(seed)
    results: list[QueryResult] = []
    skipped = []
    deltas = {}
    for i, r in enumerate(tqdm(rows, desc="queries", unit="query", disable=not progress)):
        lab = str(r[label_column])
        if lab not in classes:
            skipped.append(r)
            continue
        m = load_query_motion(r)
        X = query_features(db, m, noise, rng, smooth_hz=smooth_hz, estimate_orientation=estimate_orientation)
        sc = _self_clip(db, r)
        for f in features:
            res, d = evaluate_query(db, X[f], lab, f, r.get("file", str(i)), self_clip=sc,
                                    exclude_self=exclude_self, max_rank=max_rank)
            results.append(res)
            deltas[(i, f)] = d
    return results, skipped, deltas


def speed_experiment(db_rows: list[dict], instance_row: dict, label_column: str, sensors="thesis-ch3",
                     speeds=(0.5, 0.75, 1.0, 1.5, 2.0), rate: float = 50.0, smooth_hz: float | None = 10.0,
                     features=FEATURES) -> dict:
    """Cost of re-timed instances of one motion, relative to the false-alarm mean (per feature).

    The document holds the instance at every speed, separated by the ``db_rows`` distractors;
    the query is the instance at 1×. Returns ``{feature: {speed: Δ_min / μ_F}}`` and α, β.
    """
    from .dtw import SubsequenceDTW
    from .evaluation import quality_measures

    inst = load_query_motion(instance_row)
    parts, spans, pos = {f: [] for f in features}, [], 0
    distract = [load_query_motion(r) for r in db_rows]
    for k, sp in enumerate(speeds):
        s = clip_stream(inst, sensors, rate, smooth_hz, speed=sp)
        F = stream_features(s)
        for f in features:
            parts[f].append(F[f])
        spans.append((pos, pos + s.n_samples))
        pos += s.n_samples
        if k < len(distract):
            D = stream_features(clip_stream(distract[k], sensors, rate, smooth_hz))
            for f in features:
                parts[f].append(D[f])
            pos += D[features[0]].shape[0]
    for d in distract[len(speeds):]:
        D = stream_features(clip_stream(d, sensors, rate, smooth_hz))
        for f in features:
            parts[f].append(D[f])
    Q = stream_features(clip_stream(inst, sensors, rate, smooth_hz))
    out = {}
    for f in features:
        Y = np.concatenate(parts[f])
        delta, _ = SubsequenceDTW(Q[f]).update(Y)
        K = len(Q[f])
        mu_t, mu_f, mu_f5 = quality_measures(delta, spans, K)
        h = K // 2
        per = {}
        for sp, (a, b) in zip(speeds, spans):
            seg = delta[max(0, a - h):b + h]
            per[str(sp)] = float(np.nanmin(seg) / mu_f)
        out[f] = {"relative_cost_by_speed": per, "alpha": mu_t / mu_f, "beta": mu_t / mu_f5}
    return out


def report_paths(out_dir, features=FEATURES) -> list[Path]:
    """The files :func:`write_report` writes into ``out_dir`` for ``features`` (to check them first)."""
    out = Path(out_dir)
    return ([out / n for n in ("queries.csv", "summary.md", "summary.json", "distance_function.png")]
            + [out / f"{k}_{f}.png" for f in features for k in ("confusion", "true_matches")])


def write_report(out_dir, results, skipped, db: Database, deltas=None, rows=None, label_column="", extra=None,
                 force: bool = False) -> dict:
    """Tables (CSV, Markdown), figures and ``summary.json`` of an evaluation; returns the summary.

    An earlier report in ``out_dir`` is replaced only with ``force`` (checked before anything is
    written, :func:`~motionfusion.io.atomic.check_new`); the folder is created if needed.
    """
    from ..io.atomic import atomic_path, check_new
    from ..viz import retrieval as vz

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
    import csv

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
