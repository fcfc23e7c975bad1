"""Searching a :class:`~motionfusion.retrieval.database.Database` with a query (thesis §3.2.1).

The query's feature sequence X is matched against the document by subsequence DTW
(eq. 3.10, :mod:`motionfusion.retrieval.dtw`), streaming the database features from disk in
chunks. **Every match lies inside one clip**: the DTW state is reset at each clip start
(:meth:`~motionfusion.retrieval.dtw.SubsequenceDTW.reset`), so no warping path links two clips
— the thesis's document is one concatenation, but a path across the seam would be a motion no
recording holds. (A separator of +∞ frames between clips would be the other standard trick; the
thesis steps jump over up to two frames, so it would need three, and it would shift the frame
indices of the stored document.) Matches are read off Δ by best-minimum-and-exclude (half a
query length on each side, never reaching into the next clip) and are disjoint
(:func:`~motionfusion.retrieval.dtw.find_matches`). Each match carries its clip and the clip's
label.

An empty result is an error with a reason (:class:`NoMatchError`): the query is too long for
every clip, or no match is below ``max_cost``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .database import Database
from .dtw import SubsequenceDTW, find_matches
from ..errors import ParameterError
from ..progress import meter

__all__ = ["RankedMatch", "NoMatchError", "distance_function", "rank_matches", "retrieve", "match_rows"]

#: the thesis steps compress a query by at most 3 (the (1, 3) step), so a clip shorter than a
#: third of the query cannot hold a match
MAX_COMPRESSION = 3


class NoMatchError(ParameterError):
    """The search found nothing; the message says why (too long a query, too low a max cost).

    A :class:`~motionfusion.errors.ParameterError`, so the CLI reports it with exit status 2.

    Examples
    --------
    >>> issubclass(NoMatchError, ValueError)
    True
    """


@dataclass
class RankedMatch:
    """One ranked match of a search (:func:`rank_matches`), inside one clip.

    Parameters
    ----------
    rank : int
        1 for the best (lowest-cost) match.
    start, end : int
        Database frames of the match, both inclusive.
    cost : float
        Δ(end), the query-length-normalized DTW cost.
    label : str
        The label of the clip holding the match.
    clip : int
        Index of that clip in ``Database.clips``.

    Examples
    --------
    >>> RankedMatch(1, start=134, end=170, cost=0.0, label="EK", clip=1).label
    'EK'
    """

    rank: int
    start: int  # database frame, inclusive
    end: int  # database frame, inclusive
    cost: float
    label: str  # the label of the clip holding the match
    clip: int  # index of the clip holding the match


def distance_function(db: Database, X: np.ndarray, feature: str, *, steps="thesis", chunk: int = 1 << 20, progress=False):
    """Δ and a_ℓ of query features ``X (K, d)`` over the database, clip by clip.

    Paths never cross a clip boundary (the search is reset at every clip start), so
    ``start[ℓ]`` lies in the clip of ``ℓ`` wherever ``delta[ℓ]`` is finite. Clips shorter than
    the shortest possible match are skipped (Δ = +∞ there).

    Parameters
    ----------
    db : Database or ShardedDatabase
        The database (a sharded one computes Δ shard by shard on its scheduler).
    X : ndarray, shape (K, d)
        Query features of representation ``feature``, K ≥ 2.
    feature : str
        The database representation to search (``"a"``, ``"ahat"``, ``"ghat"``).
    steps : str or ndarray, shape (n, 2)
        DTW step sizes (:func:`~motionfusion.retrieval.dtw.subsequence_dtw`; default the thesis's).
    chunk : int
        Database frames read from disk at a time.
    progress : bool or callable, keyword-only
        Progress over the database frames.

    Returns
    -------
    delta : ndarray, shape (L,)
        Δ (eq. 3.10) at every document frame; +∞ where no path ends.
    start : ndarray of int64, shape (L,)
        a_ℓ, the first frame of the best subsequence ending at ℓ; −1 where ``delta`` is +∞.

    Raises
    ------
    ParameterError
        ``X`` not ``(K ≥ 2, d)``, or ``d`` differs from the database feature's.

    Examples
    --------
    >>> from motionfusion.retrieval.database import bundled_database
    >>> db = Database(bundled_database())          # clips GF, GF, EK (frames 235–287), EK
    >>> X = db.features("ghat", 240, 280)          # 0.8 s of the first EK clip as the query
    >>> delta, start = distance_function(db, X, "ghat")
    >>> delta.shape == (db.n_frames,), int(np.argmin(delta)), int(start[np.argmin(delta)])
    (True, 279, 240)
    >>> db.close()
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 2:
        raise ParameterError(f"query features must be (frames ≥ 2, d), got shape {X.shape}")
    if hasattr(db, "shard_distance_functions"):  # a sharded database: shard by shard, on its scheduler
        return db.shard_distance_functions(X, feature, steps=steps)
    search = SubsequenceDTW(X, step_sizes_sigma=steps)
    # a clip shorter than the shortest possible match (a third of the query with the thesis
    # steps) is passed over: its Δ is +∞ whatever the DTW, and a long query is cheap to refuse
    min_len = search.min_match_length()
    clip_len = {c.start: c.stop - c.start for c in db.clips}
    starts_set = set(clip_len)
    short = False
    clip_starts = np.array(sorted(starts_set), dtype=np.int64)
    ds, ss = [], []
    pos = 0
    # a bar for long searches (cost ∝ K·L): count database frames, in pieces of ~10⁸ cells
    piece = max(1000, int(1e8 // max(1, X.shape[0])))
    bar = meter(progress=progress, total=db.n_frames, desc="searching", unit="frame")
    try:
        for Y in db.iter_features(feature, chunk=chunk):
            if Y.shape[1] != X.shape[1]:
                raise ParameterError(f"query has {X.shape[1]} feature dimensions, database feature {feature!r} has "
                                     f"{Y.shape[1]} (a different sensor layout?)")
            n = Y.shape[0]
            inner = clip_starts[(clip_starts > pos) & (clip_starts < pos + n)] - pos
            cuts = np.unique(np.concatenate([[0, n], inner, np.arange(0, n, piece)]))
            for a, b in zip(cuts[:-1], cuts[1:]):
                if int(pos + a) in starts_set:
                    search.reset()
                    short = clip_len[int(pos + a)] < min_len
                d, s = search.skip(b - a) if short else search.update(Y[a:b])
                ds.append(d)
                ss.append(s)
                bar.update(b - a)
            pos += n
    finally:
        bar.close()
    if not ds:
        return np.empty(0), np.empty(0, dtype=np.int64)
    return np.concatenate(ds), np.concatenate(ss)


def rank_matches(db: Database, delta, start, K: int, *, top: int | None = 10, max_cost=None) -> list[RankedMatch]:
    """Ranked, disjoint matches with their clip and its label (``delta`` from :func:`distance_function`).

    Parameters
    ----------
    db : Database or ShardedDatabase
    delta : ndarray, shape (L,)
        Δ over the document (:func:`distance_function`).
    start : ndarray of int, shape (L,)
        The start indices a_ℓ that came with it.
    K : int
        Query length in frames (sets the exclusion width ⌊K/2⌋).
    top : int or None
        Keep at most this many matches (None: all).
    max_cost : float, optional
        Keep only matches with Δ ≤ ``max_cost``.

    Returns
    -------
    matches : list of RankedMatch
        By increasing cost; each inside one clip, disjoint.

    Raises
    ------
    ParameterError
        ``top`` < 1.

    Examples
    --------
    A hand-made Δ with three finite ends; the one at 305 lies within half a query length of the
    better one at 300 and is excluded:

    >>> from motionfusion.retrieval.database import bundled_database
    >>> db = Database(bundled_database())          # clips GF 0–100, GF 101–234, EK 235–287, EK 288–365
    >>> delta = np.full(db.n_frames, np.inf); delta[[50, 300, 305]] = [0.2, 0.1, 0.15]
    >>> ms = rank_matches(db, delta, np.arange(db.n_frames) - 10, K=20)
    >>> [(m.rank, m.label, m.clip, m.start, m.end) for m in ms]
    [(1, 'EK', 3, 290, 300), (2, 'GF', 0, 40, 50)]
    >>> db.close()
    """
    if top is not None and int(top) < 1:
        raise ParameterError(f"top must be at least 1, got {top}")
    clip_of = db.clip_of
    ms = find_matches(delta, start, K, max_matches=top, max_cost=max_cost, segment=clip_of)
    out = []
    for i, m in enumerate(ms, 1):
        c = int(clip_of[m.end])
        if int(clip_of[m.start]) != c:  # cannot happen with distance_function's per-clip search
            raise RuntimeError(f"match {m} crosses clips {int(clip_of[m.start])} and {c}")
        out.append(RankedMatch(i, m.start, m.end, m.cost, db.clips[c].label, c))
    return out


def no_match_reason(db: Database, delta, K: int, *, max_cost=None) -> str:
    """Why ``delta`` gives no match: the query is too long for every clip, NaN features block
    every path, or nothing is below ``max_cost``."""
    finite = np.isfinite(delta)
    q = f"query of {K / db.rate:.2f} s"
    if not finite.any():
        longest = max((c.stop - c.start for c in db.clips), default=0)
        if K > MAX_COMPRESSION * longest:
            return (f"no match: {q} is longer than every clip allows (longest clip {longest / db.rate:.2f} s; "
                    f"the warping compresses a query at most {MAX_COMPRESSION}×); cut the query with --start/--end")
        return f"no match: no alignment of the {q} with any clip (missing features in the query or the database?)"
    best = float(np.min(delta[finite]))
    return f"no match below --max-cost {max_cost:g} (the best match costs {best:.4g})"


def retrieve(db: Database, X: np.ndarray, feature: str, *, top: int = 10, max_cost=None, steps="thesis", progress=False):
    """Ranked matches of a query: ``(matches, delta)``.

    :func:`distance_function` followed by :func:`rank_matches`.

    Parameters
    ----------
    db : Database or ShardedDatabase
    X : ndarray, shape (K, d)
        Query features of representation ``feature``.
    feature : str
        ``"a"``, ``"ahat"`` or ``"ghat"``.
    top : int
        At most this many matches (default 10).
    max_cost : float, optional
        Keep only matches with Δ ≤ ``max_cost`` (≥ 0).
    steps : str or ndarray, shape (n, 2)
        DTW step sizes (default the thesis's).
    progress : bool or callable, keyword-only
        Progress over the database frames.

    Returns
    -------
    matches : list of RankedMatch
        Ranked, disjoint, at least one.
    delta : ndarray, shape (L,)
        Δ over the document.

    Raises
    ------
    NoMatchError
        Nothing matched (the message says why).
    ParameterError
        ``max_cost`` negative or NaN, ``top`` < 1, or the query's features do not fit the database.

    Examples
    --------
    >>> from motionfusion.retrieval.database import bundled_database
    >>> db = Database(bundled_database())          # clips GF, GF, EK (frames 235–287), EK
    >>> X = db.features("ghat", 240, 280)          # 0.8 s of the first EK clip as the query
    >>> matches, delta = retrieve(db, X, "ghat", top=3)
    >>> [(m.rank, m.label) for m in matches][0], round(matches[0].cost, 6)
    ((1, 'EK'), 0.0)
    >>> [m.start for m in retrieve(db, X, "ghat", max_cost=0.0)[0]]   # only the exact copy costs 0
    [240]
    >>> try:
    ...     retrieve(db, X[:2].repeat(400, axis=0), "ghat")    # 16 s: longer than any clip allows
    ... except NoMatchError as e:
    ...     print(str(e)[:40])
    no match: query of 16.00 s is longer tha
    >>> db.close()
    """
    if max_cost is not None and not float(max_cost) >= 0:
        raise ParameterError(f"--max-cost must be a number >= 0, got {max_cost}")
    delta, start = distance_function(db, X, feature, steps=steps, progress=progress)
    matches = rank_matches(db, delta, start, len(X), top=top, max_cost=max_cost)
    if not matches:
        raise NoMatchError(no_match_reason(db, delta, len(X), max_cost=max_cost))
    return matches, delta


def match_rows(db: Database, matches: list[RankedMatch]) -> list[dict]:
    """Table rows (clip, label, start/end time in the clip and in the document, cost).

    Parameters
    ----------
    db : Database or ShardedDatabase
    matches : list of RankedMatch
        From :func:`retrieve` or :func:`rank_matches`.

    Returns
    -------
    rows : list of dict
        Per match: ``rank``, ``clip`` (the clip's file), ``label``, ``start_s``/``end_s`` (seconds
        from the clip's start), ``doc_start_s``/``doc_end_s`` (seconds in the document), ``cost``
        (rounded to 5 decimals).

    Examples
    --------
    >>> from motionfusion.retrieval.database import bundled_database
    >>> db = Database(bundled_database())          # clips GF, GF, EK (frames 235–287), EK
    >>> X = db.features("ghat", 240, 280)          # 0.8 s of the first EK clip as the query
    >>> row = match_rows(db, retrieve(db, X, "ghat", top=1)[0])[0]
    >>> row["label"], row["start_s"], row["end_s"], row["doc_start_s"]   # 240 − 235 frames = 0.1 s
    ('EK', 0.1, 0.88, 4.8)
    >>> db.close()
    """
    rows = []
    for m in matches:
        c = db.clips[m.clip]
        rows.append({"rank": m.rank, "clip": c.file, "label": m.label,
                     "start_s": round((m.start - c.start) / db.rate, 3), "end_s": round((m.end - c.start) / db.rate, 3),
                     "doc_start_s": round(m.start / db.rate, 3), "doc_end_s": round(m.end / db.rate, 3),
                     "cost": round(m.cost, 5)})
    return rows
