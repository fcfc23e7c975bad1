"""Numba kernels for motion-template matching: the masked local cost of Helten 2013, eq. (4.11).

For a template ``X`` (K × f, time first), a mask ``M`` (K × f, entries ≥ 0; 0 masks out, >1
weights up) and a feature sequence ``Y`` (L × f):

.. math::

    c(k, \\ell) = \\Bigl(\\frac{1}{m(k)} \\sum_{i=1}^{f} M(k, i)\\,(X(k, i) - Y(\\ell, i))^2\\Bigr)^{1/2},
    \\qquad m(k) = \\sum_i M(k, i),

and ``c(k, ℓ) = 0`` where ``m(k) = 0`` (a template frame with every feature masked out costs
nothing). A feature with weight 0 is skipped, so a NaN there does not matter; a NaN in a feature
with positive weight makes the cost NaN, which the DTW functions of
:mod:`motionfusion.retrieval.dtw` treat as +∞ (no path through that cell).

The plain-Python twin lives in the tests (``tests/templates/test_template_kernels.py``) and is
compared on random and real inputs (``CONVENTIONS.md``).
"""
from __future__ import annotations

import numba
import numpy as np
from ..errors import ParameterError


@numba.njit(cache=True)
def _inv_mass(M):
    K, f = M.shape
    inv = np.empty(K)
    for k in range(K):
        s = 0.0
        for i in range(f):
            s += M[k, i]
        inv[k] = 1.0 / s if s > 0.0 else 0.0
    return inv


@numba.njit(cache=True, fastmath={"contract"})
def _masked_cost_block(XT, MT, inv, Y, j0, out):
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


def _prep(X, M, Y):
    X = np.ascontiguousarray(np.asarray(X, dtype=np.float64))
    M = np.ascontiguousarray(np.asarray(M, dtype=np.float64))
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim == 1:
        Y = Y[:, None]
    Y = np.ascontiguousarray(Y)
    if X.ndim != 2 or M.shape != X.shape:
        raise ParameterError(f"template and mask must both be (K, f); got {X.shape} and {M.shape}")
    if Y.ndim != 2 or Y.shape[1] != X.shape[1]:
        raise ParameterError(f"features Y must be (L, {X.shape[1]}), got {Y.shape}")
    if np.any(M < 0) or not np.all(np.isfinite(M)):
        raise ParameterError("mask entries must be finite and >= 0")
    return X, M, Y


def masked_cost_matrix(X, M, Y) -> np.ndarray:
    """The masked local cost matrix ``C[k, ℓ] = c(k, ℓ)`` of eq. (4.11), shape ``(K, L)``."""
    X, M, Y = _prep(X, M, Y)
    out = np.empty((Y.shape[0], X.shape[0]))
    if Y.shape[0]:
        _masked_cost_block(np.ascontiguousarray(X.T), np.ascontiguousarray(M.T), _inv_mass(M), Y, 0, out)
    return out.T


class MaskedCost:
    """Masked costs of one template against many sequences or many chunks of one stream."""

    def __init__(self, X, M):
        self.X, self.M, _ = _prep(X, M, np.zeros((1, np.asarray(X).shape[-1])))
        self.inv = _inv_mass(self.M)
        self._XT = np.ascontiguousarray(self.X.T)
        self._MT = np.ascontiguousarray(self.M.T)

    @property
    def K(self) -> int:
        return self.X.shape[0]

    def matrix(self, Y, start: int = 0, stop: int | None = None, out=None) -> np.ndarray:
        """Columns ``start:stop`` of the cost matrix against ``Y``, shape ``(K, stop − start)``
        (a transposed view of a time-major buffer; ``out`` may pass a previous result back in)."""
        Y = np.ascontiguousarray(np.asarray(Y, dtype=np.float64))
        stop = Y.shape[0] if stop is None else stop
        buf = None if out is None else out.T
        if buf is None or buf.shape != (stop - start, self.K) or not buf.flags.c_contiguous:
            buf = np.empty((stop - start, self.K))
        if stop > start:
            _masked_cost_block(self._XT, self._MT, self.inv, Y, start, buf)
        return buf.T


@numba.njit(cache=True)
def segment_dp(delta, start, unlabelled_cost, segment_cost=0.0):
    """Optimal non-overlapping segmentation from per-class distance functions.

    ``delta`` (C, L) holds Δ_c(ℓ) and ``start`` (C, L) the start a_ℓ of the best match of class
    c ending at ℓ (subsequence DTW; −1 / ∞ where none). Minimizes

        Σ_segments [(ℓ − a + 1) · Δ_c(ℓ) + segment_cost]  +  unlabelled_cost · #(frames in no segment)

    by dynamic programming over end frames, B(ℓ+1) = min(B(ℓ) + λ, min_c B(a_c(ℓ)) + (ℓ − a_c(ℓ) + 1)·Δ_c(ℓ)).
    Returns (class, start, stop) rows (stop exclusive), sorted by start.
    """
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
