"""Numba kernels of motion-template matching; the public API is :mod:`motionfusion.templates.costs`.

* :func:`inv_mass`, :func:`masked_cost_block` — the masked local cost of Helten 2013, eq. (4.11)
  (see :mod:`~motionfusion.templates.costs` for the formula and the NaN rules);
* :func:`segment_dp` — the optimal non-overlapping segmentation from per-class distance
  functions, its two cost parameters passed as one :class:`SegmentCosts` NamedTuple.

Callers go through the wrappers in :mod:`~motionfusion.templates.costs`, which check and convert
the inputs (contiguous float64 / int64 arrays). The plain-Python twins live in the tests
(``tests/templates/test_template_kernels.py``) and are compared on random and real inputs
(``CONVENTIONS.md``).
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class SegmentCosts(NamedTuple):
    """Parameters of :func:`segment_dp`: λ per unlabelled frame and β per segment."""

    unlabelled: float
    segment: float = 0.0


@numba.njit(cache=True)
def inv_mass(M):
    """1 / m(k), m(k) = Σ_i M(k, i), per template frame of a (K, f) mask; 0 where m(k) = 0."""
    K, f = M.shape
    inv = np.empty(K)
    for k in range(K):
        s = 0.0
        for i in range(f):
            s += M[k, i]
        inv[k] = 1.0 / s if s > 0.0 else 0.0
    return inv


@numba.njit(cache=True, fastmath={"contract"})
def masked_cost_block(XT, MT, inv, Y, j0, out):
    """out[b, k] = c(k, j0 + b) for b < out.shape[0] (time-major, so rows are written contiguously).

    ``XT``/``MT`` are the template and mask transposed to (f, K), so the innermost loop runs
    over template frames k with unit stride (it vectorizes). A feature of ``Y`` that is NaN is
    skipped where its weight is 0 (0·NaN would be NaN)."""
    f, K = XT.shape
    nb = out.shape[0]
    for b in range(nb):
        j = j0 + b
        acc = out[b]
        for k in range(K):
            acc[k] = 0.0
        for i in range(f):
            y = Y[j, i]
            if y != y:  # NaN: only the template frames that weight this feature become NaN
                for k in range(K):
                    if MT[i, k] != 0.0:
                        acc[k] = np.nan
                continue
            for k in range(K):
                d = XT[i, k] - y
                acc[k] += MT[i, k] * d * d
        for k in range(K):
            acc[k] = np.sqrt(acc[k] * inv[k]) if inv[k] != 0.0 else 0.0


@numba.njit(cache=True)
def segment_dp(delta, start, costs):
    """Optimal non-overlapping segmentation; see :func:`motionfusion.templates.costs.segment_dp`.

    ``delta`` (C, L) float64, ``start`` (C, L) int64, ``costs`` a :class:`SegmentCosts`.
    Returns (class, start, stop) rows (stop exclusive), sorted by start.
    """
    unlabelled_cost = costs.unlabelled
    segment_cost = costs.segment
    C, L = delta.shape
    best = np.empty(L + 1)
    best[0] = 0.0
    arg = np.full(L + 1, -1, dtype=np.int64)
    for l in range(L):
        v = best[l] + unlabelled_cost
        a_best = -1
        for c in range(C):
            a = start[c, l]
            d = delta[c, l]
            if a >= 0 and d < np.inf:
                cand = best[a] + (l - a + 1) * d + segment_cost
                if cand < v:
                    v = cand
                    a_best = c
        best[l + 1] = v
        arg[l + 1] = a_best
    rows = []
    l = L
    while l > 0:
        c = arg[l]
        if c < 0:
            l -= 1
            continue
        a = start[c, l - 1]
        rows.append((c, a, l))
        l = a
    out = np.empty((len(rows), 3), dtype=np.int64)
    for i in range(len(rows)):
        r = rows[len(rows) - 1 - i]
        out[i, 0] = r[0]
        out[i, 1] = r[1]
        out[i, 2] = r[2]
    return out
