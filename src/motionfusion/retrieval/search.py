"""Searching a :class:`~motionfusion.retrieval.database.Database` with a query (thesis §3.2.1).

The query's feature sequence X is matched against the whole document by subsequence DTW
(eq. 3.10, :mod:`motionfusion.retrieval.dtw`), streaming the database features from disk in
chunks; matches are read off Δ by best-minimum-and-exclude (half a query length on each side).
Each match gets the clip it lies in and its class by the majority of its frame labels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .database import Database
from .dtw import SubsequenceDTW, find_matches
from ..errors import ParameterError


@dataclass
class RankedMatch:
    rank: int
    start: int  # database frame, inclusive
    end: int  # database frame, inclusive
    cost: float
    label: str  # majority label of the matched frames
    clip: int  # clip holding most of the matched frames


def distance_function(db: Database, X: np.ndarray, feature: str, steps="thesis", chunk: int = 1 << 20):
    """Δ and a_ℓ of query features ``X (K, d)`` over the whole database document."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 2:
        raise ParameterError(f"query features must be (frames ≥ 2, d), got shape {X.shape}")
    search = SubsequenceDTW(X, step_sizes_sigma=steps)
    ds, ss = [], []
    for Y in db.iter_features(feature, chunk):
        if Y.shape[1] != X.shape[1]:
            raise ParameterError(f"query has {X.shape[1]} feature dimensions, database feature {feature!r} has "
                             f"{Y.shape[1]} (a different sensor layout?)")
        d, s = search.update(Y)
        ds.append(d)
        ss.append(s)
    return np.concatenate(ds), np.concatenate(ss)


def rank_matches(db: Database, delta, start, K: int, top: int | None = 10, max_cost=None) -> list[RankedMatch]:
    """Matches with their clip and majority label.

    Every frame of a clip carries the clip's label, so the majority is counted over the clip
    index of the frames (int32 per frame) — the per-frame label strings are never loaded.
    """
    ms = find_matches(delta, start, K, max_matches=top, max_cost=max_cost)
    clip_of = db.clip_of
    out = []
    for i, m in enumerate(ms, 1):
        ids, counts = np.unique(clip_of[m.start:m.end + 1], return_counts=True)
        per_label: dict = {}
        for c, n in zip(ids, counts):
            lab = db.clips[c].label
            per_label[lab] = per_label.get(lab, 0) + int(n)
        label = max(sorted(per_label), key=per_label.__getitem__)
        out.append(RankedMatch(i, m.start, m.end, m.cost, label, int(ids[np.argmax(counts)])))
    return out


def retrieve(db: Database, X: np.ndarray, feature: str, top: int = 10, max_cost=None, steps="thesis"):
    """Ranked matches of a query: ``(matches, delta)``."""
    delta, start = distance_function(db, X, feature, steps)
    return rank_matches(db, delta, start, len(X), top, max_cost), delta


def match_rows(db: Database, matches: list[RankedMatch]) -> list[dict]:
    """Table rows (clip, label, start/end time in the clip and in the document, cost)."""
    rows = []
    for m in matches:
        c = db.clips[m.clip]
        rows.append({"rank": m.rank, "clip": c.file, "label": m.label,
                     "start_s": round((m.start - c.start) / db.rate, 3), "end_s": round((m.end - c.start) / db.rate, 3),
                     "doc_start_s": round(m.start / db.rate, 3), "doc_end_s": round(m.end / db.rate, 3),
                     "cost": round(m.cost, 5)})
    return rows
