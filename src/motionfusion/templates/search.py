"""Segmentation of streams without contact phases: template occurrences by subsequence DTW.

For every class template X_C (K × f) with mask M_C, the distance function of the retrieval
chapter (Helten 2013, eq. 3.10) is evaluated along the whole feature stream Y under the masked
local cost of eq. (4.11):

.. math::

    \\Delta_C(\\ell) = \\frac{1}{K} \\min_{a \\le \\ell} \\mathrm{DTW}(X_C, Y(a:\\ell)),

with the same (template-weighted) steps as the classifier
(:data:`~motionfusion.templates.classify.STEP_SETS`), so Δ_C(ℓ) of a match equals the
classifier's Δ_C of the segment [a_ℓ, ℓ].

:func:`segment_optimal` (the default) picks the non-overlapping set of occurrences that minimizes

    Σ_segments (segment length) · Δ_C  +  λ · (frames left unlabelled)

exactly, by dynamic programming over end frames (:func:`~motionfusion.templates.costs.segment_dp`),
using for every class and end frame ℓ the best start a_ℓ of the subsequence DTW. λ is the reject
threshold per frame: a stretch of stream matching no template better than λ stays unlabelled;
by default λ = 1.5 × the largest Δ of a training example to its own template (stored with the
templates as ``self_costs``). Then (our additions, not in the thesis):

* matches shorter than ½ × the shortest or longer than 2 × the longest training example of
  their class are not admitted (``duration_range``);
* segment ends are trimmed (:func:`trim_segment`): the thesis steps let a template stretch over
  up to three stream frames per template frame and pay for one, so a template's last frame can
  be smeared over unrelated frames that then cost less than λ; frames at either end whose local
  cost to the template frame they are aligned with exceeds λ are dropped.

:func:`segment_greedy` is the simpler alternative: the local minima of every Δ_C
(:func:`~motionfusion.retrieval.dtw.find_matches`) accepted by increasing cost unless they overlap
an accepted one by more than ``max_overlap`` or exceed a per-class reject cost.

Cost: O(Σ_C K_C · L · f) for the masked costs plus the DTW over the same cells; the stream is
processed in chunks (memory O(K · chunk)). ``decimate`` > 1 runs the search on every
``decimate``-th frame (templates decimated the same way) and maps the boundaries back — a
``decimate``²-fold saving at a boundary resolution of ``decimate`` frames.
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..retrieval.dtw import SubsequenceDTW, dtw, find_matches
from .classify import SegmentResult, distances, step_config
from .costs import MaskedCost
from .model import TemplateSet

CHUNK = 4096
#: plausible match durations relative to the shortest / longest training example
DURATION_RANGE = (0.5, 2.0)


def masked_subsequence_dtw(Y, cost: MaskedCost, *, steps="thesis", chunk: int = CHUNK):
    """Δ_C(ℓ) and start indices a_ℓ of one masked template along ``Y`` (L × f)."""
    st, wm = step_config(steps)
    search = SubsequenceDTW(cost.K, step_sizes_sigma=st, weights_mul=wm, normalize=True)
    Y = np.ascontiguousarray(np.asarray(Y, dtype=np.float64))
    L = Y.shape[0]
    deltas, starts = [], []
    buf = None
    for j0 in range(0, L, chunk):
        j1 = min(L, j0 + chunk)
        buf = cost.matrix(Y, j0, j1, out=buf if buf is not None and buf.shape[1] == j1 - j0 else None)
        d, s = search.update_cost(buf)
        deltas.append(d)
        starts.append(s)
    if not deltas:
        return np.empty(0), np.empty(0, dtype=np.int64)
    return np.concatenate(deltas), np.concatenate(starts)


def reject_thresholds(tset: TemplateSet, *, reject_factor: float | None = 1.5) -> dict:
    """Per-class reject cost: ``reject_factor × max self cost`` (∞ without self costs or factor)."""
    out = {}
    for t in tset.templates:
        if reject_factor is None or t.self_costs is None or len(t.self_costs) == 0:
            out[t.label] = float("inf")
        else:
            out[t.label] = float(reject_factor * np.max(t.self_costs))
    return out


def candidates(Y, tset: TemplateSet, *, mask: str | None = None, reject=None, decimate: int = 1,
               per_class: int | None = None):
    """Candidate occurrences ``(cost, label, start, stop)`` (stop exclusive, full-rate frames)."""
    decimate = max(1, int(decimate))
    Yd = np.asarray(Y, dtype=float)[::decimate]
    rej = reject if isinstance(reject, dict) else reject_thresholds(tset, reject_factor=reject)
    out = []
    for t, cost in zip(tset.templates, tset.costs(strategy=mask, decimate=decimate)):
        if cost.K < 2:
            continue
        delta, start = masked_subsequence_dtw(Yd, cost, steps=tset.steps)
        for m in find_matches(delta, start, cost.K, max_matches=per_class, max_cost=rej.get(t.label, np.inf)):
            s = m.start * decimate
            e = min(len(Y), (m.end + 1) * decimate)
            out.append((m.cost, t.label, s, e))
    out.sort(key=lambda c: (c[0], c[2]))
    return out


def select_non_overlapping(cands, *, max_overlap: float = 0.2):
    """Greedy acceptance by cost of candidates that overlap accepted ones by at most
    ``max_overlap`` × the shorter length; returned sorted by start."""
    acc = []
    for c in cands:
        _, _, s, e = c
        ok = True
        for _, _, s2, e2 in acc:
            ov = min(e, e2) - max(s, s2)
            if ov > max_overlap * min(e - s, e2 - s2):
                ok = False
                break
        if ok:
            acc.append(c)
    acc.sort(key=lambda c: c[2])
    # trim the small overlaps that were allowed: split at the middle of the shared frames
    out = [list(c) for c in acc]
    for a, b in zip(out[:-1], out[1:]):
        if a[3] > b[2]:
            mid = (a[3] + b[2]) // 2
            a[3], b[2] = mid, mid
    return [tuple(c) for c in out]


def distance_functions(Y, tset: TemplateSet, *, mask: str | None = None, decimate: int = 1):
    """Δ_C(ℓ) and a_ℓ of every template along ``Y``: two ``(C, ⌈L/decimate⌉)`` arrays."""
    decimate = max(1, int(decimate))
    Yd = np.asarray(Y, dtype=float)[::decimate]
    D = np.full((len(tset.templates), Yd.shape[0]), np.inf)
    S = np.full((len(tset.templates), Yd.shape[0]), -1, dtype=np.int64)
    for i, cost in enumerate(tset.costs(strategy=mask, decimate=decimate)):
        D[i], S[i] = masked_subsequence_dtw(Yd, cost, steps=tset.steps)
    return D, S


def segment_optimal(Y, tset: TemplateSet, *, mask: str | None = None, unlabelled_cost: float | None = None,
                    segment_cost: float = 0.0, decimate: int = 1, duration_range=DURATION_RANGE,
                    trim: bool = True):
    """(label, start, stop) rows of the optimal segmentation (:func:`costs.segment_dp`)."""
    from .costs import segment_dp

    decimate = max(1, int(decimate))
    D, S = distance_functions(Y, tset, mask=mask, decimate=decimate)
    if duration_range is not None:
        limit_durations(D, S, tset, duration_range=duration_range, decimate=decimate)
    lam = default_unlabelled_cost(tset) if unlabelled_cost is None else float(unlabelled_cost)
    if not np.isfinite(lam) or lam < 0:
        # an infinite λ makes the DP compare ∞ with ∞ and return one arbitrary segment
        raise ParameterError("segment_optimal: the cost of an unlabelled frame must be a finite number >= 0 "
                             f"(got {lam}); templates learned without self costs need unlabelled_cost")
    rows = segment_dp(D, S, lam, segment_cost=float(segment_cost) / decimate)
    L = np.asarray(Y).shape[0]
    out = [(tset.labels[c], int(a) * decimate, min(L, int(b) * decimate)) for c, a, b in rows]
    if trim and np.isfinite(lam):
        costs = tset.costs(strategy=mask, decimate=decimate)
        idx = {lab: i for i, lab in enumerate(tset.labels)}
        Yd = np.asarray(Y, dtype=float)
        out = [(lab,) + trim_segment(Yd, costs[idx[lab]], a, b, lam, steps=tset.steps, decimate=decimate)
               for lab, a, b in out]
        out = [r for r in out if r[2] > r[1]]
    return out


def aligned_costs(Y, cost: MaskedCost, *, steps="thesis") -> np.ndarray:
    """Local cost of every frame of ``Y`` to the template frame the optimal (full) DTW path pairs
    it with; frames skipped by the path take the template frame of the preceding path point."""
    st, wm = step_config(steps)
    C = cost.matrix(Y)
    try:
        _, path = dtw(C=C, step_sizes_sigma=st, weights_mul=wm, backtrack=True)
    except ValueError:
        return np.full(Y.shape[0], np.inf)
    k_of = np.zeros(Y.shape[0], dtype=np.int64)
    k_of[path[:, 1]] = path[:, 0]
    k_of = np.maximum.accumulate(k_of)
    return C[k_of, np.arange(Y.shape[0])]


def trim_segment(Y, cost: MaskedCost, a: int, b: int, lam: float, *, steps="thesis",
                 decimate: int = 1) -> tuple[int, int]:
    """Drop leading and trailing frames of ``[a, b)`` whose aligned cost exceeds ``lam`` — frames
    a template end was stretched over (the thesis steps skip stream frames without paying for
    them), which cost more than leaving them unlabelled. ``cost`` is the template decimated by
    ``decimate``; the segment is then read at the same step."""
    d = max(1, int(decimate))
    c = aligned_costs(np.asarray(Y[a:b:d], dtype=float), cost, steps=steps)
    ok = np.flatnonzero(c <= lam)
    if ok.size == 0:
        return a, a
    return a + int(ok[0]) * d, min(b, a + (int(ok[-1]) + 1) * d)


def limit_durations(D, S, tset: TemplateSet, *, duration_range=DURATION_RANGE, decimate: int = 1) -> None:
    """Set Δ_c(ℓ) = ∞ (in place) where the match [a_ℓ, ℓ] is shorter than ``lo ×`` the shortest or
    longer than ``hi ×`` the longest training example of class c (``duration_range = (lo, hi)``)."""
    lo, hi = duration_range
    ell = np.arange(D.shape[1])
    for i, t in enumerate(tset.templates):
        lens = np.asarray(t.example_lengths if t.example_lengths else [t.length], dtype=float) / decimate
        n = ell - S[i] + 1
        bad = (S[i] < 0) | (n < lo * lens.min()) | (n > hi * lens.max())
        D[i, bad] = np.inf


def default_unlabelled_cost(tset: TemplateSet, *, factor: float = 1.5) -> float:
    """λ = factor × the largest training self cost over all classes (∞ without self costs)."""
    sc = [np.max(t.self_costs) for t in tset.templates if t.self_costs is not None and len(t.self_costs)]
    return float(factor * max(sc)) if sc else float("inf")


def segment_greedy(Y, tset: TemplateSet, *, mask: str | None = None, reject=1.5,
                   max_overlap: float = 0.2, decimate: int = 1) -> list[SegmentResult]:
    """Greedy alternative to :func:`segment_optimal`: labelled segments sorted by start.

    ``reject``: a factor on the training self costs (see the module docstring), a dict
    label → cost, or None (accept every candidate). Returns labelled segments sorted by start,
    each with its cost and the runner-up among the other classes on the same frames.
    """
    Y = np.asarray(Y, dtype=float)
    chosen = select_non_overlapping(candidates(Y, tset, mask=mask, reject=reject, decimate=decimate),
                                    max_overlap=max_overlap)
    out = []
    for cost, label, s, e in chosen:
        d = distances(Y[s:e], tset, mask=mask)
        own = float(d[tset.labels.index(label)])
        others = [(v, lab) for v, lab in zip(d, tset.labels) if lab != label]
        rv, rl = min(others) if others else (float("inf"), "")
        out.append(SegmentResult(s, e, label, own if np.isfinite(own) else float(cost), rl, float(rv),
                                 {t: float(v) for t, v in zip(tset.labels, d)}))
    return out
