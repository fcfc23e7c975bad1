"""Quality measures of a distance function (thesis §3.2.2, §3.4.2–3.4.3) and the evaluation protocol.

Definitions (fixed here; each moves the numbers, so each is documented):

* **Neighbourhood of a true clip** ``[s − h, e + h]`` for a clip ``[s, e]`` of the query's class,
  ``h = ⌊K/2⌋`` (half the query length, the thesis's exclusion width). The **true-match value**
  of a clip is min Δ over its neighbourhood; μ_T is their mean. The **false-alarm region** is
  every index outside all true neighbourhoods (and with finite Δ); μ_F is the mean of Δ there
  and μ_F^5% the mean of the values below its 5 % quantile. α = μ_T/μ_F, β = μ_T/μ_F^5%.
* **Self match.** With ``exclude_self=False`` (the thesis's protocol, §3.3.1) the query's own
  clip is one of its true matches. With ``exclude_self=True`` the neighbourhood of the query's
  own clip is removed from Δ (masked to ∞) before anything is measured — equivalent to cutting
  the clip out of the document, up to matches that would span the cut.
* **Class of a match**: majority of the frame labels in its interval.
* **Maximum F-measure** (§3.4.3): matches ranked by cost up to rank ``K_F`` (default 100); a
  match is *true* when its class is the query's class and it overlaps a true clip that no
  earlier match has counted; ``P_k = TP_k/k``, ``R_k = TP_k/|T|``, ``F = max_k 2PR/(P+R)``.
* **Confusion** (§3.4.2): classes of the top ten matches, per query class.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .database import Database
from .search import rank_matches


@dataclass
class QueryResult:
    """The measures of one query and one feature (:func:`evaluate_query`).

    Parameters
    ----------
    query : str
        The query's name (its clip file).
    label : str
        The query's class.
    feature : str
        The representation searched (``"a"``, ``"ahat"``, ``"ghat"``).
    mu_t, mu_f, mu_f5 : float
        μ_T, μ_F, μ_F^5% of Δ (module docstring; NaN without true clips / false-alarm region).
    alpha, beta : float
        α = μ_T/μ_F and β = μ_T/μ_F^5% (lower separates better).
    max_f : float
        Maximum F-measure over ranks 1…``max_rank``, in [0, 1].
    top_labels : list of str
        Classes of the ten best matches.
    rank_true : list of bool
        Per rank (≤ ``max_rank``): the match's class is the query's.

    Examples
    --------
    >>> r = QueryResult("q.amc", "EK", "ghat", 0.2, 0.5, 0.4, 0.4, 0.5, 1.0)
    >>> r.alpha == r.mu_t / r.mu_f, r.top_labels
    (True, [])
    """

    query: str
    label: str
    feature: str
    mu_t: float
    mu_f: float
    mu_f5: float
    alpha: float
    beta: float
    max_f: float
    top_labels: list = field(default_factory=list)
    rank_true: list = field(default_factory=list)  # per rank (≤ max_rank): match class == query class


def true_clips(db: Database, label: str) -> list[int]:
    """Indices of the database clips labelled ``label``."""
    return [i for i, c in enumerate(db.clips) if c.label == label]


def quality_measures(delta: np.ndarray, clips, K: int) -> tuple[float, float, float]:
    """μ_T, μ_F, μ_F^5% of a distance function for true clips ``[(start, stop), …]`` (stop exclusive).

    Parameters
    ----------
    delta : ndarray, shape (L,)
        Δ over the document; +∞ / NaN entries are left out.
    clips : list of (int, int)
        Frame ranges of the true clips (stop exclusive).
    K : int
        Query length in frames: the neighbourhoods reach ``h = ⌊K/2⌋`` frames beyond each clip.

    Returns
    -------
    mu_t : float
        Mean over the true clips of min Δ in their neighbourhood (NaN without true clips).
    mu_f : float
        Mean Δ in the false-alarm region (NaN if that is empty).
    mu_f5 : float
        Mean of the false-alarm values up to their 5 % quantile.

    Examples
    --------
    One true clip at frames 3–4 (minimum 1 there), the rest of Δ is 5 except one 2:

    >>> delta = np.full(15, 5.0); delta[3] = 1.0; delta[10] = 2.0
    >>> quality_measures(delta, [(3, 5)], K=2)            # neighbourhood 2…5 (h = 1)
    (1.0, 4.7, 2.0)
    """
    L = delta.shape[0]
    h = K // 2
    in_true = np.zeros(L, bool)
    mins = []
    for s, e in clips:
        a, b = max(0, s - h), min(L, e - 1 + h + 1)
        in_true[a:b] = True
        seg = delta[a:b]
        seg = seg[np.isfinite(seg)]
        if seg.size:
            mins.append(seg.min())
    fa = delta[~in_true & np.isfinite(delta)]
    mu_t = float(np.mean(mins)) if mins else np.nan
    if fa.size == 0:
        return mu_t, np.nan, np.nan
    q5 = np.quantile(fa, 0.05)
    low = fa[fa <= q5]
    return mu_t, float(fa.mean()), float(low.mean())


def max_f_measure(matches, db: Database, label: str, T: list[int], *, max_rank: int = 100) -> float:
    """Maximum F-measure over ranks 1…max_rank (each true clip counted at most once).

    Parameters
    ----------
    matches : list of RankedMatch
        Ranked matches (:func:`~motionfusion.retrieval.search.rank_matches`).
    db : Database or ShardedDatabase
    label : str
        The query's class.
    T : list of int
        Indices of the true clips (after removing the query's own clip where excluded).
    max_rank : int
        Ranks considered (``K_F``, default 100).

    Returns
    -------
    max_f : float
        ``max_k 2 P_k R_k / (P_k + R_k)`` in [0, 1]; NaN when ``T`` is empty.

    Examples
    --------
    >>> from motionfusion.retrieval.database import Database, bundled_database
    >>> from motionfusion.retrieval.search import RankedMatch
    >>> db = Database(bundled_database())                      # clips GF, GF, EK, EK
    >>> ms = [RankedMatch(1, 240, 270, 0.1, "EK", 2), RankedMatch(2, 10, 40, 0.2, "GF", 0),
    ...       RankedMatch(3, 300, 330, 0.3, "EK", 3)]
    >>> round(max_f_measure(ms, db, "EK", true_clips(db, "EK")), 3)   # P = 2/3, R = 1 at rank 3
    0.8
    >>> db.close()
    """
    if not T:
        return np.nan
    clip_ranges = [(db.clips[i].start, db.clips[i].stop) for i in T]
    counted = set()
    tp = 0
    best = 0.0
    for k, m in enumerate(matches[:max_rank], 1):
        if m.label == label:
            for i, (s, e) in zip(T, clip_ranges):
                if i not in counted and m.start < e and m.end >= s:
                    counted.add(i)
                    tp += 1
                    break
        p, r = tp / k, tp / len(T)
        if p + r > 0:
            best = max(best, 2 * p * r / (p + r))
    return best


def evaluate_query(db: Database, X: np.ndarray, label: str, feature: str, *, name: str = "",
                   self_clip: int | None = None, exclude_self: bool = False, max_rank: int = 100,
                   delta_start=None) -> tuple[QueryResult, np.ndarray]:
    """All measures for one query. ``self_clip`` is the query's own clip in the database (if any).

    Parameters
    ----------
    db : Database or ShardedDatabase
    X : ndarray, shape (K, d)
        Query features of representation ``feature``.
    label : str
        The query's class.
    feature : str
        The representation to search.
    name : str
        Name of the query in the result.
    self_clip : int, optional
        Index of the query's own clip in ``db`` (None: not in the database).
    exclude_self : bool
        Mask the own clip's neighbourhood out of Δ and drop it from the true clips.
    max_rank : int
        Ranks for the matches and the maximum F-measure (default 100).
    delta_start : (ndarray, ndarray), optional
        A precomputed ``distance_function(db, X, feature)``.

    Returns
    -------
    result : QueryResult
        The measures.
    delta : ndarray, shape (L,)
        Δ (a copy; with ``exclude_self`` the masked one).

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.retrieval.database import Database, bundled_database, read_clip_list
    >>> from motionfusion.retrieval.experiments import load_query_motion, query_features
    >>> db = Database(bundled_database())                      # clips GF, GF, EK, EK
    >>> row = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")[7]   # EK, another actor
    >>> X = query_features(db, load_query_motion(row))["ghat"]
    >>> res, delta = evaluate_query(db, X, "EK", "ghat", name="EK dg")
    >>> res.max_f, res.top_labels[:2], bool(res.alpha < 1)        # both EK clips found first
    (1.0, ['EK', 'EK'], True)
    >>> db.close()
    """
    from .search import distance_function

    K = len(X)
    delta, start = delta_start if delta_start is not None else distance_function(db, X, feature)
    delta = delta.copy()
    T = true_clips(db, label)
    if exclude_self and self_clip is not None:
        c = db.clips[self_clip]
        h = K // 2
        delta[max(0, c.start - h):min(len(delta), c.stop + h)] = np.inf
        T = [i for i in T if i != self_clip]
    mu_t, mu_f, mu_f5 = quality_measures(delta, [(db.clips[i].start, db.clips[i].stop) for i in T], K)
    matches = rank_matches(db, delta, start, K, top=max_rank)
    mf = max_f_measure(matches, db, label, T, max_rank=max_rank)
    res = QueryResult(name, label, feature, mu_t, mu_f, mu_f5, mu_t / mu_f if mu_f else np.nan,
                      mu_t / mu_f5 if mu_f5 else np.nan, mf, [m.label for m in matches[:10]],
                      [m.label == label for m in matches])
    return res, delta


def summarize(results: list[QueryResult]) -> dict:
    """Averages per feature, overall and per class (the thesis's Tables 3.2/3.3).

    Parameters
    ----------
    results : list of QueryResult

    Returns
    -------
    summary : dict
        ``{feature: {"mu_t", "mu_f", "mu_f5", "alpha", "beta", "max_f": NaN-ignoring means,
        "queries": count, "per_class": {label: {"alpha", "beta", "max_f", "queries"}}}}``.

    Examples
    --------
    >>> rs = [QueryResult("q1", "EK", "ghat", 0.2, 0.5, 0.4, 0.4, 0.5, 1.0),
    ...       QueryResult("q2", "GF", "ghat", 0.3, 0.5, 0.4, 0.6, 0.75, 0.5)]
    >>> s = summarize(rs)["ghat"]
    >>> round(s["alpha"], 3), s["queries"], s["per_class"]["GF"]["max_f"]
    (0.5, 2, 0.5)
    """
    out: dict = {}
    for feat in sorted({r.feature for r in results}):
        rs = [r for r in results if r.feature == feat]
        avg = lambda key, rr: float(np.nanmean([getattr(r, key) for r in rr])) if rr else np.nan  # noqa: E731
        per_class = {}
        for lab in sorted({r.label for r in rs}):
            rr = [r for r in rs if r.label == lab]
            per_class[lab] = {k: avg(k, rr) for k in ("alpha", "beta", "max_f")} | {"queries": len(rr)}
        out[feat] = {k: avg(k, rs) for k in ("mu_t", "mu_f", "mu_f5", "alpha", "beta", "max_f")}
        out[feat]["queries"] = len(rs)
        out[feat]["per_class"] = per_class
    return out


def confusion(results: list[QueryResult], classes: list[str], feature: str) -> np.ndarray:
    """Counts of top-ten match classes per query class (rows: query class, columns: match class).

    Parameters
    ----------
    results : list of QueryResult
    classes : list of str
        Row and column order; other classes are left out.
    feature : str
        Only results of this representation count.

    Returns
    -------
    counts : ndarray of int, shape (C, C)
        ``counts[i, j]``: matches of class ``classes[j]`` among the top ten of queries of class
        ``classes[i]``.

    Examples
    --------
    >>> r = QueryResult("q", "EK", "ghat", 0.2, 0.5, 0.4, 0.4, 0.5, 1.0, top_labels=["EK", "EK", "GF"])
    >>> confusion([r], ["EK", "GF"], "ghat").tolist()
    [[2, 1], [0, 0]]
    """
    idx = {c: i for i, c in enumerate(classes)}
    M = np.zeros((len(classes), len(classes)), int)
    for r in results:
        if r.feature != feature or r.label not in idx:
            continue
        for lab in r.top_labels:
            if lab in idx:
                M[idx[r.label], idx[lab]] += 1
    return M
