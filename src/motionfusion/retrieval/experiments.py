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


def query_features(db: Database, motion: Motion, *, noise: NoiseModel | None = None, rng=None,
                   speed: float = 1.0, smooth_hz="db", estimate_orientation: str | None = None,
                   progress=False) -> dict[str, np.ndarray]:
    """A query clip's features under the database's settings (layout, rate, smoothing).

    Parameters
    ----------
    db : Database or ShardedDatabase
        Supplies the sensor layout, rate and smoothing.
    motion : Motion
        The query clip.
    noise : NoiseModel, optional
        IMU noise on the simulated sensors.
    rng : numpy.random.Generator, optional
        Source of the noise.
    speed : float
        Re-time the motion physically (2 = twice as fast).
    smooth_hz : float, None or "db"
        Low-pass of the virtual sensors in Hz; ``"db"`` (default) takes the database's.
    estimate_orientation : str, optional
        Replace the exact orientation by this filter's estimate (e.g. ``"ours"``).
    progress : bool or callable

    Returns
    -------
    features : dict of str to ndarray
        ``{"a": (K, 3S), "ahat": (K, 2S), "ghat": (K, 2S)}`` at the database's rate.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import Database, bundled_database, read_clip_list
    >>> db = Database(bundled_database())
    >>> row = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[7]   # 105 frames at 120 Hz
    >>> F = query_features(db, load_query_motion(row))
    >>> F["ghat"].shape, query_features(db, load_query_motion(row), speed=2.0)["ghat"].shape
    ((44, 10), (22, 10))
    >>> db.close()
    """
    sm = db.smooth_hz if smooth_hz == "db" else smooth_hz
    s = clip_stream(motion, db.layout, rate=db.rate, smooth_hz=sm, noise=noise, rng=rng, speed=speed,
                    estimate_orientation=estimate_orientation, progress=progress)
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

    Parameters
    ----------
    db : Database or ShardedDatabase
    rows : list of dict
        Query clip-list rows (:func:`~.database.read_clip_list`).
    label_column : str
        The row key holding each query's class.
    features : sequence of str, keyword-only
        Representations to evaluate (default all three).
    exclude_self : bool, keyword-only
        Leave a query's own clip out of its true matches (:func:`~.evaluation.evaluate_query`).
    noise : NoiseModel, optional, keyword-only
        IMU noise on the queries' simulated sensors.
    seed : int, keyword-only
        Seed of that noise (one generator over all queries, in order).
    progress : bool or callable, keyword-only
        Progress over the queries.
    max_rank : int, keyword-only
        Ranks for the maximum F-measure (default 100).
    smooth_hz : float, None or "db", keyword-only
        Low-pass of the queries' sensors (default the database's).
    estimate_orientation : str, optional, keyword-only
        Orientation filter run on the queries' sensors (e.g. ``"ours"``).

    Returns
    -------
    results : list of QueryResult
        One per query and feature, queries in order.
    skipped : list of dict
        The rows whose class is not in the database.
    deltas : dict
        ``deltas[(i, feature)]``: Δ of query ``i``, shape (L,), for figures.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import Database, bundled_database, read_clip_list
    >>> db = Database(bundled_database())                      # clips GF, GF, EK, EK
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")
    >>> results, skipped, deltas = evaluate_queries(db, [rows[7], rows[12]], "thesis_class",
    ...                                             features=("ghat",))
    >>> [(r.label, r.max_f) for r in results], [r["thesis_class"] for r in skipped]
    ([('EK', 1.0)], ['-'])
    >>> deltas[(0, "ghat")].shape
    (366,)
    >>> db.close()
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
        X = query_features(db, m, noise=noise, rng=rng, smooth_hz=smooth_hz, estimate_orientation=estimate_orientation)
        sc = _self_clip(db, r)
        for f in features:
            res, d = evaluate_query(db, X[f], lab, f, name=r.get("file", str(i)), self_clip=sc,
                                    exclude_self=exclude_self, max_rank=max_rank)
            results.append(res)
            deltas[(i, f)] = d
    return results, skipped, deltas


def speed_experiment(db_rows: list[dict], instance_row: dict, label_column: str, *, sensors="thesis-ch3",
                     speeds=(0.5, 0.75, 1.0, 1.5, 2.0), rate: float = 50.0, smooth_hz: float | None = 10.0,
                     features=FEATURES) -> dict:
    """Cost of re-timed instances of one motion, relative to the false-alarm mean (per feature).

    The document holds the instance at every speed, each followed by one of the ``db_rows``
    distractors while they last (the rest at the end); the query is the instance at 1×. The
    cost of an instance is min Δ over its neighbourhood (half a query length on each side),
    never reaching into a neighbouring instance, and no warping path runs from one instance
    into the next. Without distractors there is no false-alarm region: the ratios are NaN.

    Parameters
    ----------
    db_rows : list of dict
        Distractor clip rows (:func:`~.database.read_clip_list`).
    instance_row : dict
        The clip row of the motion to re-time.
    label_column : str
        Unused; kept for a uniform signature with :func:`evaluate_queries`.
    sensors : str or list
        Sensor layout (default ``"thesis-ch3"``).
    speeds : sequence of float
        Speed factors of the instances in the document (2 = twice as fast).
    rate : float
        Rate of sensors and features in Hz.
    smooth_hz : float or None
        Low-pass of the virtual sensors in Hz.
    features : sequence of str
        Representations to evaluate.

    Returns
    -------
    result : dict
        ``{feature: {"relative_cost_by_speed": {str(speed): Δ_min / μ_F}, "alpha": μ_T/μ_F,
        "beta": μ_T/μ_F^5%}}``; 0 at speed 1 (the query itself), lower is a better match.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import read_clip_list
    >>> rows = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")
    >>> out = speed_experiment(rows[10:12], rows[5], "thesis_class", speeds=(0.5, 1.0, 2.0),
    ...                        features=("a", "ghat"))
    >>> a, g = out["a"]["relative_cost_by_speed"], out["ghat"]["relative_cost_by_speed"]
    >>> a["1.0"], round(a["0.5"], 2), round(a["2.0"], 2)      # accelerations change with speed …
    (0.0, 0.56, 1.02)
    >>> bool(max(g.values()) < 0.01)                       # … the orientation features hardly
    True
    """
    from .dtw import SubsequenceDTW
    from .evaluation import quality_measures

    inst = load_query_motion(instance_row)
    parts, spans, pos = {f: [] for f in features}, [], 0
    distract = [load_query_motion(r) for r in db_rows]
    for k, sp in enumerate(speeds):
        s = clip_stream(inst, sensors, rate=rate, smooth_hz=smooth_hz, speed=sp)
        F = stream_features(s)
        for f in features:
            parts[f].append(F[f])
        spans.append((pos, pos + s.n_samples))
        pos += s.n_samples
        if k < len(distract):
            D = stream_features(clip_stream(distract[k], sensors, rate=rate, smooth_hz=smooth_hz))
            for f in features:
                parts[f].append(D[f])
            pos += D[features[0]].shape[0]
    for d in distract[len(speeds):]:
        D = stream_features(clip_stream(d, sensors, rate=rate, smooth_hz=smooth_hz))
        for f in features:
            parts[f].append(D[f])
    Q = stream_features(clip_stream(inst, sensors, rate=rate, smooth_hz=smooth_hz))
    out = {}
    for f in features:
        Y = np.concatenate(parts[f])
        # no path runs from one instance into the next: where two instances touch (fewer
        # distractors than speeds) the search restarts (a path from a distractor still counts,
        # as in the thesis's one document)
        cuts = [0] + [a for (a, _), (_, e) in zip(spans[1:], spans[:-1]) if a == e] + [len(Y)]
        search = SubsequenceDTW(Q[f])
        ds = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            search.reset()
            ds.append(search.update(Y[a:b])[0])
        delta = np.concatenate(ds)
        K = len(Q[f])
        mu_t, mu_f, mu_f5 = quality_measures(delta, spans, K)
        h = K // 2
        per = {}
        for j, (sp, (a, b)) in enumerate(zip(speeds, spans)):
            # the neighbourhood stops at the neighbouring instances (else the 1× query's own zero
            # would be read as the cost of the instance beside it)
            lo = max(a - h, spans[j - 1][1] if j else 0)
            hi = min(b + h, spans[j + 1][0] if j + 1 < len(spans) else len(delta))
            seg = delta[lo:hi]
            per[str(sp)] = float(np.nanmin(seg) / mu_f)
        out[f] = {"relative_cost_by_speed": per, "alpha": mu_t / mu_f, "beta": mu_t / mu_f5}
    return out
