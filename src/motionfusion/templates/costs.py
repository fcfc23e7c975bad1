"""Masked local costs of motion templates (Helten 2013, eq. 4.11) and the segmentation DP.

For a template ``X`` (K, f), a mask ``M`` (K, f) with entries ≥ 0 (0 masks out, > 1 weights
up) and a feature sequence ``Y`` (L, f) — K template frames, L sequence frames, f features,
time first:

.. math::

    c(k, \\ell) = \\Bigl(\\frac{1}{m(k)} \\sum_{i=1}^{f} M(k, i)\\,(X(k, i) - Y(\\ell, i))^2\\Bigr)^{1/2},
    \\qquad m(k) = \\sum_i M(k, i),

and ``c(k, ℓ) = 0`` where ``m(k) = 0`` (a template frame with every feature masked out costs
nothing). A feature with weight 0 is skipped, so a NaN there does not matter; a NaN in a feature
with positive weight makes the cost NaN, which the DTW functions of
:mod:`motionfusion.retrieval.dtw` treat as +∞ (no path through that cell).

The loops run in numba kernels in :mod:`motionfusion.templates._template_kernels`; the
functions here check and convert the inputs. The plain-Python twins are in
``tests/templates/test_template_kernels.py``.
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ._template_kernels import SegmentCosts, inv_mass, masked_cost_block
from ._template_kernels import segment_dp as _segment_dp_kernel

__all__ = ["masked_cost_matrix", "MaskedCost", "segment_dp"]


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
    """The masked local cost matrix ``C[k, ℓ] = c(k, ℓ)`` of eq. (4.11).

    Parameters
    ----------
    X : array_like, shape (K, f)
        Template.
    M : array_like, shape (K, f)
        Mask, finite entries ≥ 0.
    Y : array_like, shape (L, f) or (L,)
        Feature sequence (1-D for f = 1).

    Returns
    -------
    C : ndarray, shape (K, L)
        Costs; NaN where ``Y`` is NaN in a weighted feature.

    Raises
    ------
    ParameterError
        For mismatched shapes or a negative or non-finite mask.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.costs import masked_cost_matrix
    >>> X = np.array([[0.0, 0.0], [1.0, 1.0]])
    >>> M = np.array([[1.0, 1.0], [1.0, 0.0]])       # frame 1 ignores feature 1
    >>> Y = np.array([[0.0, 2.0], [1.0, np.nan]])
    >>> np.round(masked_cost_matrix(X, M, Y), 6).tolist()
    [[1.414214, nan], [1.0, 0.0]]
    """
    X, M, Y = _prep(X, M, Y)
    return MaskedCost(X, M).matrix(Y)


class MaskedCost:
    """Masked costs of one template against many sequences or many chunks of one stream.

    Parameters
    ----------
    X : array_like, shape (K, f)
        Template.
    M : array_like, shape (K, f)
        Mask, finite entries ≥ 0.

    Raises
    ------
    ParameterError
        For mismatched shapes or a negative or non-finite mask.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.costs import MaskedCost, masked_cost_matrix
    >>> rng = np.random.default_rng(0)
    >>> X, M, Y = rng.normal(size=(4, 3)), np.ones((4, 3)), rng.normal(size=(10, 3))
    >>> mc = MaskedCost(X, M)
    >>> mc.K, mc.matrix(Y, 2, 5).shape
    (4, (4, 3))
    >>> bool(np.allclose(mc.matrix(Y), masked_cost_matrix(X, M, Y)))
    True
    """

    def __init__(self, X, M):
        self.X, self.M, _ = _prep(X, M, np.zeros((1, np.asarray(X).shape[-1])))
        self.inv = inv_mass(self.M)
        self._XT = np.ascontiguousarray(self.X.T)
        self._MT = np.ascontiguousarray(self.M.T)

    @property
    def K(self) -> int:
        """Number of template frames K."""
        return self.X.shape[0]

    def matrix(self, Y, start: int = 0, stop: int | None = None, *, out=None) -> np.ndarray:
        """Columns ``start:stop`` of the cost matrix against ``Y``.

        Parameters
        ----------
        Y : array_like, shape (L, f)
            Feature sequence.
        start, stop : int, optional
            Column range (default all L).
        out : ndarray, shape (K, stop − start), optional
            A previous result of this method to reuse as the buffer.

        Returns
        -------
        C : ndarray, shape (K, stop − start)
            A transposed view of a time-major buffer.

        Raises
        ------
        ParameterError
            ``Y`` of another feature width than the template's.
        """
        Y = np.ascontiguousarray(np.asarray(Y, dtype=np.float64))
        if Y.ndim != 2 or Y.shape[1] != self.X.shape[1]:  # the kernel would read past the rows
            raise ParameterError(f"features Y must be (L, {self.X.shape[1]}), got {Y.shape}")
        stop = Y.shape[0] if stop is None else stop
        buf = None if out is None else out.T
        if buf is None or buf.shape != (stop - start, self.K) or not buf.flags.c_contiguous:
            buf = np.empty((stop - start, self.K))
        if stop > start:
            masked_cost_block(self._XT, self._MT, self.inv, Y, start, buf)
        return buf.T


def segment_dp(delta, start, unlabelled_cost: float, *, segment_cost: float = 0.0) -> np.ndarray:
    """Optimal non-overlapping segmentation from per-class distance functions.

    Minimizes

        Σ_segments [(ℓ − a + 1) · Δ_c(ℓ) + segment_cost]  +  unlabelled_cost · #(frames in no segment)

    by dynamic programming over end frames,
    B(ℓ+1) = min(B(ℓ) + λ, min_c B(a_c(ℓ)) + (ℓ − a_c(ℓ) + 1)·Δ_c(ℓ) + β).

    Parameters
    ----------
    delta : array_like, shape (C, L)
        Δ_c(ℓ): the distance of the best match of class c ending at frame ℓ (subsequence DTW;
        ∞ where none). C classes, L frames.
    start : array_like of int, shape (C, L)
        Start frame a_c(ℓ) of that match (−1 where none).
    unlabelled_cost : float
        λ, the cost of a frame in no segment.
    segment_cost : float, optional
        β, a cost per segment (default 0).

    Returns
    -------
    rows : ndarray of int64, shape (n, 3)
        ``(class, start, stop)`` per segment, stop exclusive, sorted by start.

    Raises
    ------
    ParameterError
        If ``delta`` and ``start`` are not two arrays of the same (C, L) shape.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.costs import segment_dp
    >>> delta = np.full((2, 6), np.inf); start = np.full((2, 6), -1)
    >>> delta[0, 2], start[0, 2] = 0.1, 0      # class 0 matches frames 0..2
    >>> delta[1, 5], start[1, 5] = 0.2, 3      # class 1 matches frames 3..5
    >>> segment_dp(delta, start, unlabelled_cost=1.0).tolist()
    [[0, 0, 3], [1, 3, 6]]
    >>> segment_dp(delta, start, unlabelled_cost=0.05).tolist()  # cheaper to leave frames unlabelled
    []
    """
    delta = np.ascontiguousarray(np.asarray(delta, dtype=np.float64))
    start = np.ascontiguousarray(np.asarray(start, dtype=np.int64))
    if delta.ndim != 2 or start.shape != delta.shape:
        raise ParameterError(f"segment_dp: delta and start must both be (C, L); got {delta.shape} and {start.shape}")
    return _segment_dp_kernel(delta, start, SegmentCosts(float(unlabelled_cost), float(segment_cost)))
