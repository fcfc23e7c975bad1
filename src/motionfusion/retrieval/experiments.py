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


import numpy as np

from ..features.inertial import FEATURES
from ..io.formats import load_clip
from ..motion import Motion
from ..progress import track
from ..sensors.noise import NoiseModel
from .database import Database, clip_stream, stream_features
from .evaluation import QueryResult, evaluate_query


load_query_motion = load_clip  # one implementation, in motionfusion.io.formats


def query_features(db: Database, motion: Motion, noise: NoiseModel | None = None, rng=None,
                   speed: float = 1.0, smooth_hz="db", estimate_orientation: str | None = None,
                   progress=False) -> dict[str, np.ndarray]:
    """A query clip's features under the database's settings (layout, rate, smoothing)."""
    sm = db.smooth_hz if smooth_hz == "db" else smooth_hz
    s = clip_stream(motion, db.layout, db.rate, sm, noise, rng, speed, estimate_orientation, progress=progress)
    return stream_features(s)


def _self_clip(db: Database, row: dict) -> int | None:
    f = row.get("file")
    for i, c in enumerate(db.clips):
        if c.file == f:
            return i
    return None


def evaluate_queries(db: Database, rows: list[dict], label_column: str, *, features=FEATURES, exclude_self=False,
                     noise: NoiseModel | None = None, seed: int = 0, progress=False, max_rank: int = 100,
                     smooth_hz="db", estimate_orientation: str | None = None):
    """Run every query row against ``db``; returns ``(results, skipped_rows, deltas)``.

    ``deltas[(i, feature)]`` keeps the distance function of query ``i`` for figures.
    """
    classes = set(db.class_names())
    rng = np.random.default_rng(seed)
    results: list[QueryResult] = []
    skipped = []
    deltas = {}
    for i, r in enumerate(track(rows, progress=progress, desc="queries", unit="query")):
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
