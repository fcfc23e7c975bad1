"""Dynamic time warping (DTW) and subsequence DTW for motion retrieval.

This module implements the distance function of Helten (2013), §3.2.1, eq. (3.10):

.. math::

    \\Delta(\\ell) = \\frac{1}{K} \\min_{a \\in [1:\\ell]} \\mathrm{DTW}(X, Y(a:\\ell)),

where a query feature sequence ``X`` (``K`` frames) is matched against every subsequence
``Y(a:ℓ)`` of a database feature sequence ``Y`` (``L`` frames) under the L² local cost
``c(x, y) = ‖x − y‖₂``. The minimizing start index is :math:`a_\\ell`; a small
:math:`\\Delta(\\ell)` says that ``Y[a_ℓ : ℓ+1]`` resembles ``X``. Matches are read off Δ by
:func:`find_matches` (best minimum, exclude a neighbourhood, repeat).

Functions
---------
cost_matrix
    L² local cost matrix ``C[k, ℓ] = ‖X[k] − Y[ℓ]‖₂`` of shape ``(K, L)``.
subsequence_dtw
    Δ and a_ℓ from features (fused: never builds the ``K × L`` matrix, O(K) working
    memory) or from a precomputed cost matrix ``C``.
SubsequenceDTW
    The same computation fed with the database in chunks (for databases that do not fit in
    memory, e.g. a day of 120 Hz data, ``L ≈ 10⁷``).
dtw
    Full (start-to-end) DTW cost between two sequences, optionally with its warping path.
find_matches
    Ranked matches ``(start, end, cost)`` from Δ and a_ℓ.

Conventions
-----------
* Time is the first axis: ``X`` is ``(K, d)``, ``Y`` is ``(L, d)``; 1-D inputs are ``d = 1``.
* Indices are 0-based and **inclusive**: a match ``(start, end)`` covers ``Y[start:end + 1]``
  (the thesis writes ``[a_ℓ : ℓ]`` with 1-based indices).
* Step sizes are ``(Δk, Δℓ)`` pairs: ``Δk`` along the query axis (rows of ``C``), ``Δℓ``
  along the database axis (columns of ``C``), exactly as librosa's ``step_sizes_sigma``
  ``(n, m)`` for ``C`` of shape ``(N, M)``. The two named sets are symmetric, so the
  orientation only matters for user-defined sets.
* Recursion (Müller 2007, Ch. 4, with librosa's step weights): for every cell,

  .. math::

      D(k, \\ell) = \\min_{s} \\; D(k - \\Delta k_s, \\ell - \\Delta\\ell_s)
                    + w^{\\mathrm{mul}}_s \\, C(k, \\ell) + w^{\\mathrm{add}}_s,

  starting from ``D(0, 0) = C(0, 0)`` (full DTW) or ``D(0, ℓ) = C(0, ℓ)`` for every ``ℓ``
  (subsequence DTW), with ``D = +∞`` outside the matrix. A cell keeps its starting value
  unless a step gives a *strictly* smaller value, and among equal candidates the first step
  in the given order wins (this decides ``a_ℓ`` and the path on ties). With these rules
  ``D`` equals librosa's accumulated cost matrix value for value, and the unnormalized
  ``Δ`` equals ``librosa.sequence.dtw(C=C, subseq=True, ...)[0][-1]``.

NaN handling
------------
Missing data is NaN (``CONVENTIONS.md``). A local cost that is NaN — because a query or
database feature vector contains a NaN — is treated as **+∞**: no warping path may pass
through that cell. Consequences:

* a database frame with a NaN feature is a column of ``+∞``. Steps with ``Δℓ ≥ 2`` (the
  thesis set contains ``(1, 2)`` and ``(1, 3)``) can jump over up to ``Δℓ − 1`` such frames,
  so matches may still span short gaps; with the classic steps ``(1,0), (0,1), (1,1)`` every
  path has to visit every database frame between its ends, so no match spans a NaN frame;
* a query frame with a NaN is a row of ``+∞``; with the thesis steps the ``(3, 1)`` and
  ``(2, 1)`` steps can skip interior query frames, otherwise ``Δ = +∞`` everywhere;
* where no path exists, ``Δ(ℓ) = +∞`` and ``a_ℓ = −1``.

``cost_matrix`` itself returns the NaN costs unchanged (it is the honest L² distance).
librosa, by contrast, refuses a cost matrix containing NaN.

References
----------
.. [1] Helten, T. (2013). *Processing and Tracking Human Motions Using Optical, Inertial, and
       Depth Sensors*. Dissertation, Universität des Saarlandes / MPI Informatik. §3.2.1,
       eq. (3.10).
.. [2] Müller, M. (2007). *Information Retrieval for Music and Motion*. Springer.
       Chapter 4 (dynamic time warping, step size conditions, subsequence DTW).
.. [3] Müller, M. (2015). *Fundamentals of Music Processing*. Springer. §3.2, §7.2.
.. [4] McFee, B. et al. librosa, ``librosa.sequence.dtw``
       (https://librosa.org/doc/latest/generated/librosa.sequence.dtw.html).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ._dtw_kernels import _cost_matrix_kernel, _full_with_steps, _greedy_matches, _sweep

__all__ = [
    "STEPS_THESIS",
    "STEPS_CLASSIC",
    "Match",
    "cost_matrix",
    "subsequence_dtw",
    "SubsequenceDTW",
    "dtw",
    "find_matches",
]

#: Step sizes of Helten (2013) §3.2.1 (after Müller 2007), in the thesis's order.
STEPS_THESIS = np.array([[3, 1], [1, 3], [2, 1], [1, 2], [1, 1]], dtype=np.int64)
#: Classic step sizes ``(1,1), (0,1), (1,0)``, in librosa's default order.
STEPS_CLASSIC = np.array([[1, 1], [0, 1], [1, 0]], dtype=np.int64)

_NAMED_STEPS = {"thesis": STEPS_THESIS, "classic": STEPS_CLASSIC}


# ---------------------------------------------------------------------------------------------
# argument handling
# ---------------------------------------------------------------------------------------------
def _steps_and_weights(step_sizes_sigma, weights_add, weights_mul):
    """Validate steps and weights; return (sn, sm, wmul, wadd) as contiguous arrays."""
    if step_sizes_sigma is None:
        step_sizes_sigma = "thesis"
    if isinstance(step_sizes_sigma, str):
        try:
            steps = _NAMED_STEPS[step_sizes_sigma]
        except KeyError:
            raise ParameterError(
                f"step_sizes_sigma: unknown name {step_sizes_sigma!r}; "
                f"use one of {sorted(_NAMED_STEPS)} or an (n, 2) integer array"
            ) from None
    else:
        raw = np.asarray(step_sizes_sigma)
        if raw.ndim != 2 or raw.shape[1] != 2 or raw.shape[0] == 0:
            raise ParameterError(f"step_sizes_sigma: expected shape (n, 2) with n >= 1, got {raw.shape}")
        if not np.issubdtype(raw.dtype, np.integer):
            if not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw)):
                raise ParameterError("step_sizes_sigma: entries must be integers")
        steps = raw.astype(np.int64)
        if np.any(steps < 0):
            raise ParameterError("step_sizes_sigma: entries must be non-negative")
        if np.any(np.all(steps == 0, axis=1)):
            raise ParameterError("step_sizes_sigma: the step (0, 0) is not allowed")
    n = steps.shape[0]
    if weights_add is None:
        wadd = np.zeros(n)
    else:
        wadd = np.asarray(weights_add, dtype=np.float64).reshape(-1)
    if weights_mul is None:
        wmul = np.ones(n)
    else:
        wmul = np.asarray(weights_mul, dtype=np.float64).reshape(-1)
    if wadd.shape != (n,):
        raise ParameterError(f"weights_add: expected {n} values (one per step), got {wadd.shape[0]}")
    if wmul.shape != (n,):
        raise ParameterError(f"weights_mul: expected {n} values (one per step), got {wmul.shape[0]}")
    if np.any(np.isnan(wadd)) or np.any(np.isnan(wmul)):
        raise ParameterError("weights_add / weights_mul must not contain NaN")
    return (
        np.ascontiguousarray(steps[:, 0]),
        np.ascontiguousarray(steps[:, 1]),
        np.ascontiguousarray(wmul),
        np.ascontiguousarray(wadd),
    )


def _as_features(a, name):
    a = np.asarray(a)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ParameterError(f"{name}: expected shape (frames, d) or (frames,), got {a.shape}")
    if a.shape[0] == 0:
        raise ParameterError(f"{name}: empty sequence")
    if a.shape[1] == 0:
        raise ParameterError(f"{name}: feature vectors have dimension 0")
    if a.dtype not in (np.float32, np.float64):
        a = a.astype(np.float64)
    return np.ascontiguousarray(a)


def _as_cost(C):
    C = np.asarray(C)
    if C.ndim != 2 or C.shape[0] == 0 or C.shape[1] == 0:
        raise ParameterError(f"C: expected a non-empty (K, L) cost matrix, got shape {C.shape}")
    if C.dtype not in (np.float32, np.float64):
        C = C.astype(np.float64)
    return C


def _inputs(X, Y, C):
    if C is not None:
        if X is not None or Y is not None:
            raise ParameterError("give either features X and Y, or a cost matrix C, not both")
        return None, None, _as_cost(C)
    if X is None or Y is None:
        raise ParameterError("give features X and Y (both), or a cost matrix C")
    X = _as_features(X, "X")
    Y = _as_features(Y, "Y")
    if X.shape[1] != Y.shape[1]:
        raise ParameterError(f"X and Y have different feature dimensions: {X.shape[1]} vs {Y.shape[1]}")
    return X, Y, None


def _query_T(X):
    """Query features as a (d, K) float64 array: the fused kernel reads X[:, k] rows
    contiguously along the query axis."""
    return np.ascontiguousarray(np.asarray(X, dtype=np.float64).T)


def _buffers(K, sn, sm):
    """Rolling buffers (D, start) for a query of K frames (layout: :mod:`._dtw_kernels`)."""
    P = int(sn.max())
    W = int(sm.max()) + 1
    return (np.full((W + 1, P + K), np.inf), np.full((W + 1, P + K), -1, dtype=np.int64))




#: Use the hand-unrolled kernels for the two named step sets (tests switch this off to
#: check them against the generic kernel).
_SPECIALIZE = True


def _kind(sn, sm):
    if not _SPECIALIZE:
        return 0
    steps = np.stack([sn, sm], axis=1)
    if steps.shape == STEPS_THESIS.shape and np.array_equal(steps, STEPS_THESIS):
        return 1
    if steps.shape == STEPS_CLASSIC.shape and np.array_equal(steps, STEPS_CLASSIC):
        return 2
    return 0


_EMPTY_F = np.empty((1, 1), dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------
def cost_matrix(X, Y):
    """L² local cost matrix between two feature sequences.

    .. math:: C[k, \\ell] = \\lVert X[k] - Y[\\ell] \\rVert_2

    Parameters
    ----------
    X : ndarray, shape (K, d) or (K,)
        Query features, time first. float32 or float64 (others are converted).
    Y : ndarray, shape (L, d) or (L,)
        Database features, time first, same ``d``.

    Returns
    -------
    C : ndarray of float64, shape (K, L)
        Local cost matrix. A pair involving a NaN feature gives NaN (the DTW functions treat
        it as +∞).

    Notes
    -----
    Evaluated as ``sqrt(Σ_i (X[k, i] − Y[ℓ, i])²)`` in float64 — not through the expansion
    ``‖x‖² + ‖y‖² − 2x·y``, which loses accuracy for close vectors — and with exactly the
    arithmetic of the fused kernel used by :func:`subsequence_dtw` and :func:`dtw` when they
    are given features, so both paths give identical results. For long databases use those
    fused paths instead of building this ``K × L`` matrix.

    See Also
    --------
    scipy.spatial.distance.cdist : ``cdist(X, Y)`` gives the same matrix up to rounding.

    Examples
    --------
    >>> X = np.array([[0.0, 0.0], [3.0, 4.0]])
    >>> Y = np.array([[0.0, 0.0], [0.0, 4.0], [np.nan, 0.0]])
    >>> cost_matrix(X, Y).round(3).tolist()
    [[0.0, 4.0, nan], [5.0, 3.0, nan]]
    """
    X, Y, _ = _inputs(X, Y, None)
    out = np.empty((X.shape[0], Y.shape[0]), dtype=np.float64)
    _cost_matrix_kernel(_query_T(X), Y, out)
    return out


def subsequence_dtw(
    X=None,
    Y=None,
    *,
    C=None,
    step_sizes_sigma="thesis",
    weights_add=None,
    weights_mul=None,
    normalize=True,
):
    """Subsequence DTW distance function Δ and start indices a_ℓ (Helten 2013, eq. 3.10).

    .. math::

        \\Delta(\\ell) = \\frac{1}{K} \\min_{a \\le \\ell} \\mathrm{DTW}(X, Y(a:\\ell)),
        \\qquad a_\\ell = \\operatorname{argmin}_{a \\le \\ell} \\mathrm{DTW}(X, Y(a:\\ell)).

    The query ``X`` must be matched completely, the start and end in the database ``Y`` are
    free. Given features, the local cost ``‖X[k] − Y[ℓ]‖₂`` is computed on the fly and only
    a few columns of the accumulated cost are kept (O(K + L) memory, no ``K × L`` matrix);
    given ``C``, it is read in blocks of columns. The database axis is the outer loop, so
    :class:`SubsequenceDTW` can take ``Y`` in chunks.

    Parameters
    ----------
    X : ndarray, shape (K, d) or (K,), optional
        Query features, time first.
    Y : ndarray, shape (L, d) or (L,), optional
        Database features, time first. float32 (C-contiguous) is read as is, without a
        float64 copy; the arithmetic is float64 either way.
    C : ndarray, shape (K, L), optional
        Precomputed local cost matrix instead of ``X`` and ``Y``.
    step_sizes_sigma : {"thesis", "classic"} or ndarray, shape (n, 2)
        Allowed steps ``(Δk, Δℓ)`` (query, database). ``"thesis"`` (default):
        ``(3,1), (1,3), (2,1), (1,2), (1,1)`` (Helten 2013, §3.2.1; Müller 2007);
        ``"classic"``: ``(1,1), (0,1), (1,0)`` (librosa's default). The order decides ties.
    weights_add : ndarray, shape (n,), optional
        Additive weight per step (default 0), as librosa's ``weights_add``.
    weights_mul : ndarray, shape (n,), optional
        Multiplicative weight of the local cost per step (default 1), as librosa's
        ``weights_mul``.
    normalize : bool
        Divide by the query length ``K`` as in eq. (3.10) (default). With ``False`` the
        result is the raw accumulated cost ``D(K−1, ℓ)``.

    Returns
    -------
    delta : ndarray of float64, shape (L,)
        Distance function Δ; ``+∞`` where no admissible path ends.
    start : ndarray of int64, shape (L,)
        ``a_ℓ``, the first database frame of the optimal subsequence ending at ``ℓ``
        (0-based, inclusive); ``−1`` where ``delta`` is ``+∞``.

    Notes
    -----
    Equal to librosa: ``D = librosa.sequence.dtw(C=C, subseq=True,
    step_sizes_sigma=steps, weights_add=wa, weights_mul=wm, backtrack=False)`` gives
    ``D[-1] == delta`` with ``normalize=False`` (``D[-1] / K`` otherwise), and librosa's backtracked path from any end ``ℓ`` starts at
    ``start[ℓ]`` (ties resolved identically). Deviations: NaN costs are +∞ here (librosa
    raises); with weights that make a step cheaper than the start value of row 0 (e.g.
    ``weights_mul < 1`` on a ``(0, 1)`` step) ``start`` follows the actual optimal path,
    whereas librosa's backtracking stops at the first row it reaches.

    Cost: ``O(K L |steps|)`` time, ``O(K max Δℓ)`` working memory plus the two outputs.
    NaN features: see the module docstring (NaN local cost = +∞).

    References
    ----------
    Helten (2013), §3.2.1, eq. (3.10); Müller (2007), Chapter 4 (subsequence DTW);
    librosa ``sequence.dtw(subseq=True)``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> Y = np.cumsum(rng.standard_normal((1000, 3)), axis=0)
    >>> X = Y[400:460]
    >>> delta, start = subsequence_dtw(X, Y)
    >>> int(np.argmin(delta)), int(start[np.argmin(delta)])
    (459, 400)
    """
    X, Y, C = _inputs(X, Y, C)
    search = SubsequenceDTW(
        X if C is None else C.shape[0],
        step_sizes_sigma=step_sizes_sigma,
        weights_add=weights_add,
        weights_mul=weights_mul,
        normalize=normalize,
    )
    if C is None:
        return search.update(Y)
    return search.update_cost(C)


class SubsequenceDTW:
    """Streaming subsequence DTW: the database is fed in consecutive chunks.

    Feeding ``Y`` in pieces gives exactly the result of :func:`subsequence_dtw` on the
    concatenation (same arithmetic; the rolling DP columns are carried across chunks), so a
    database of any length can be searched with memory for one chunk plus the outputs.

    Parameters
    ----------
    X : ndarray, shape (K, d) or (K,) or int
        Query features; or the query length ``K`` when only cost-matrix columns will be fed
        through :meth:`update_cost`.
    step_sizes_sigma, weights_add, weights_mul, normalize
        As in :func:`subsequence_dtw`.

    Attributes
    ----------
    n_frames : int
        Database frames consumed so far (the index of the next frame).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = rng.standard_normal((50, 4))
    >>> search = SubsequenceDTW(X)
    >>> parts = [search.update(rng.standard_normal((1000, 4))) for _ in range(3)]
    >>> delta = np.concatenate([p[0] for p in parts])
    >>> delta.shape, search.n_frames
    ((3000,), 3000)
    """

    def __init__(self, X, *, step_sizes_sigma="thesis", weights_add=None, weights_mul=None,
                 normalize=True):
        self._sn, self._sm, self._wmul, self._wadd = _steps_and_weights(
            step_sizes_sigma, weights_add, weights_mul
        )
        if isinstance(X, (int, np.integer)):
            if X < 1:
                raise ParameterError(f"query length must be >= 1, got {X}")
            self.K = int(X)
            self._XT = None
            self.d = None
        else:
            Xf = _as_features(X, "X")
            self.K, self.d = Xf.shape
            self._XT = _query_T(Xf)
        self.normalize = bool(normalize)
        self._kind = _kind(self._sn, self._sm)
        self._D, self._S = _buffers(self.K, self._sn, self._sm)
        self.n_frames = 0

    def reset(self):
        """Forget the database seen so far: the next frame starts a new, independent document.

        No warping path links frames fed before and after the reset (used to keep every match
        inside one clip of a database); ``n_frames`` and the absolute indices of ``start``
        keep counting. The result after a reset equals that of a fresh search fed only the new
        frames, with ``start`` offset by ``n_frames``.
        """
        self._D.fill(np.inf)
        self._S.fill(-1)

    def skip(self, n: int):
        """Pass over ``n`` database frames that cannot hold a match: ``(delta, start)`` = (+∞, −1)
        for them, and the state is reset (no path runs through them).

        For a clip too short for the query (see :meth:`min_match_length`) this gives exactly
        what :meth:`update` would, without the O(K n) work.
        """
        n = int(n)
        self.reset()
        self.n_frames += n
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)

    def min_match_length(self) -> int:
        """The fewest database frames any match of this query covers (1 when the steps allow a
        step that does not advance along the database, e.g. the classic (1, 0))."""
        if np.any((self._sm == 0) & (self._sn > 0)):
            return 1
        ratio = float(np.max(self._sn / np.maximum(self._sm, 1)))  # query frames per database frame
        return int(np.ceil((self.K - 1) / ratio)) + 1 if ratio > 0 else 1

    def _run(self, XT, Y, C, use_matrix, n):
        out_d = np.empty(n, dtype=np.float64)
        out_s = np.empty(n, dtype=np.int64)
        if n:
            _sweep(XT, Y, C, use_matrix, self.n_frames, self._D, self._S, self._sn, self._sm,
                   self._wmul, self._wadd, self._kind, True, out_d, out_s)
        self.n_frames += n
        if self.normalize:
            out_d /= self.K
        return out_d, out_s

    def update(self, Y):
        """Consume database features ``Y`` (``(n, d)``); return ``(delta, start)`` for them.

        ``start`` holds absolute database indices (counted from the first chunk).
        """
        if self._XT is None:
            raise ParameterError("this search was built from a query length; feed cost columns "
                             "with update_cost()")
        Y = np.asarray(Y)
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.shape[0] == 0:
            return np.empty(0), np.empty(0, dtype=np.int64)
        Y = _as_features(Y, "Y")
        if Y.shape[1] != self.d:
            raise ParameterError(f"Y has feature dimension {Y.shape[1]}, the query has {self.d}")
        return self._run(self._XT, Y, _EMPTY_F, False, Y.shape[0])

    def update_cost(self, C):
        """Consume cost-matrix columns ``C`` (``(K, n)``); return ``(delta, start)``."""
        C = np.asarray(C)
        if C.ndim != 2 or C.shape[0] != self.K:
            raise ParameterError(f"C: expected shape ({self.K}, n), got {C.shape}")
        if C.shape[1] == 0:
            return np.empty(0), np.empty(0, dtype=np.int64)
        C = _as_cost(C)
        return self._run(_EMPTY_F, _EMPTY_F, C, True, C.shape[1])


def dtw(
    X=None,
    Y=None,
    *,
    C=None,
    step_sizes_sigma="thesis",
    weights_add=None,
    weights_mul=None,
    backtrack=False,
):
    """Full DTW between two sequences (both aligned from first to last frame).

    .. math::

        \\mathrm{DTW}(X, Y) = D(K-1, L-1), \\quad
        D(k, \\ell) = \\min_s D(k - \\Delta k_s, \\ell - \\Delta \\ell_s)
                     + w^{\\mathrm{mul}}_s C(k, \\ell) + w^{\\mathrm{add}}_s,
        \\quad D(0, 0) = C(0, 0).

    Parameters
    ----------
    X : ndarray, shape (K, d) or (K,), optional
        First sequence, time first.
    Y : ndarray, shape (L, d) or (L,), optional
        Second sequence, time first.
    C : ndarray, shape (K, L), optional
        Precomputed local cost matrix instead of ``X`` and ``Y``.
    step_sizes_sigma, weights_add, weights_mul
        As in :func:`subsequence_dtw` (default: the thesis steps). With the thesis steps a
        path exists only if ``L/3 ≲ K ≲ 3L`` (roughly); otherwise the cost is ``+∞``.
    backtrack : bool
        Also return the optimal warping path. This needs a ``(K, L)`` int16 step matrix;
        without it the cost is computed in O(K) working memory.

    Returns
    -------
    cost : float
        Total (unnormalized) accumulated cost ``D(K−1, L−1)``; ``+∞`` if no path exists
        (including paths blocked by NaN costs, which count as +∞).
    path : ndarray of int64, shape (P, 2)
        Only with ``backtrack=True``: index pairs ``(k, ℓ)`` from ``(0, 0)`` to
        ``(K−1, L−1)`` in forward order (librosa's ``wp`` is the same path reversed).

    Raises
    ------
    ParameterError
        With ``backtrack=True`` when no admissible path exists (a ``ValueError``).

    Notes
    -----
    Equal to ``librosa.sequence.dtw(C=C, step_sizes_sigma=..., weights_add=...,
    weights_mul=...)``: ``D[-1, -1] == cost`` and ``wp[::-1] == path``.

    References
    ----------
    Müller (2007), Chapter 4; librosa ``sequence.dtw``.

    Examples
    --------
    A sequence and the same sequence played at half speed align at zero cost; the path starts
    at ``(0, 0)`` and ends at ``(K−1, L−1)``:

    >>> X = np.sin(np.linspace(0, 3, 40))
    >>> Y = np.sin(np.linspace(0, 3, 79))[::2]        # 40 frames of the same curve
    >>> round(dtw(X, Y, step_sizes_sigma="classic"), 6)
    0.0
    >>> cost, path = dtw(X, np.repeat(X, 2), step_sizes_sigma="classic", backtrack=True)
    >>> cost, path[0].tolist(), path[-1].tolist(), len(path)
    (0.0, [0, 0], [39, 79], 80)
    """
    X, Y, C = _inputs(X, Y, C)
    sn, sm, wmul, wadd = _steps_and_weights(step_sizes_sigma, weights_add, weights_mul)
    if backtrack:
        if C is None:
            C = cost_matrix(X, Y)
        total, path = _full_with_steps(C, sn, sm, wmul, wadd, _kind(sn, sm))
        if path.shape[0] == 0:
            raise ParameterError(
                f"dtw: no admissible warping path between sequences of lengths {C.shape[0]} and "
                f"{C.shape[1]} with these step sizes (or NaN costs block every path)"
            )
        return float(total), path
    K = C.shape[0] if C is not None else X.shape[0]
    kind = _kind(sn, sm)
    Dbuf, Sbuf = _buffers(K, sn, sm)
    n = C.shape[1] if C is not None else Y.shape[0]
    out_d = np.empty(n)
    out_s = np.empty(n, dtype=np.int64)
    if C is None:
        _sweep(_query_T(X), Y, _EMPTY_F, False, 0, Dbuf, Sbuf, sn, sm, wmul, wadd,
               kind, False, out_d, out_s)
    else:
        _sweep(_EMPTY_F, _EMPTY_F, C, True, 0, Dbuf, Sbuf, sn, sm, wmul, wadd,
               kind, False, out_d, out_s)
    return float(out_d[-1])


@dataclass(frozen=True)
class Match:
    """One retrieved subsequence ``Y[start:end + 1]`` (0-based, inclusive) and its cost Δ(end).

    Parameters
    ----------
    start : int
        First database frame of the match (0-based, inclusive).
    end : int
        Last database frame (inclusive): the ``ℓ`` where Δ was minimal.
    cost : float
        Δ(end), the query-length-normalized DTW cost.

    Examples
    --------
    >>> m = Match(start=10, end=19, cost=0.5)
    >>> m.length
    10
    """

    start: int
    end: int
    cost: float

    @property
    def length(self):
        """Number of database frames covered."""
        return self.end - self.start + 1


def find_matches(delta, start, query_length, *, max_matches=None, max_cost=None, exclusion=None,
                 segment=None):
    """Ranked matches from a distance function (Helten 2013, §3.2.1): one hit per neighbourhood.

    Take the end index ``ℓ₀`` minimizing Δ; the match is ``[a_ℓ₀, ℓ₀]`` with cost Δ(ℓ₀).
    Then set Δ to ∞ on ``[min(a_ℓ₀, ℓ₀ − h), ℓ₀ + h]`` — ``h`` = half the query length on
    either side of ``ℓ₀``, and the whole matched interval — and repeat until ``max_matches``
    matches are found, the next cost exceeds ``max_cost``, or Δ is ∞ everywhere. A candidate
    whose interval ``[a_ℓ, ℓ]`` shares a frame with an accepted match is skipped as well (our
    addition: with the thesis steps a match may be up to three query lengths long, so an end
    just outside ``ℓ₀ + h`` can start inside the first match — the same hit ranked twice);
    accepted matches are therefore disjoint.

    Parameters
    ----------
    delta : ndarray, shape (L,)
        Distance function from :func:`subsequence_dtw`. NaN counts as ∞.
    start : ndarray, shape (L,)
        Start indices ``a_ℓ`` from :func:`subsequence_dtw`.
    query_length : int
        ``K``, the query length (in database frames).
    max_matches : int, optional
        Stop after this many matches (default: no limit).
    max_cost : float, optional
        Keep only matches with ``cost <= max_cost`` (default: no limit).
    exclusion : int, optional
        ``h``, frames excluded on each side of a match's end (default ``query_length // 2``).
    segment : ndarray, shape (L,), optional
        Segment (clip) index of every frame: an exclusion zone does not reach into another
        segment. Matches themselves never cross segments when Δ was computed per segment
        (:meth:`SubsequenceDTW.reset` at every segment start).

    Returns
    -------
    matches : list of Match
        Sorted by increasing cost (ties: smaller end index first), i.e. ranked.

    Notes
    -----
    Implemented as one stable sort of the admissible end indices followed by a greedy walk
    that skips excluded indices — the same matches as the repeated argmin of the thesis, in
    ``O(L log L)`` instead of ``O(L · #matches)``.

    Examples
    --------
    A query hidden twice in a random walk is found at both places, best first:

    >>> rng = np.random.default_rng(1)
    >>> Y = np.cumsum(rng.standard_normal((600, 2)), axis=0)
    >>> X = Y[100:140].copy()
    >>> Y[400:440] = X                            # a second copy
    >>> ms = find_matches(*subsequence_dtw(X, Y), len(X), max_matches=2)
    >>> [(m.start, m.end, round(m.cost, 3)) for m in ms]
    [(100, 139, 0.0), (400, 439, 0.0)]
    >>> len(find_matches(*subsequence_dtw(X, Y), len(X), max_cost=1e-9))   # only the exact copies
    2
    """
    delta = np.asarray(delta, dtype=np.float64).reshape(-1)
    start = np.asarray(start, dtype=np.int64).reshape(-1)
    if start.shape != delta.shape:
        raise ParameterError(f"delta and start differ in length: {delta.shape[0]} vs {start.shape[0]}")
    if int(query_length) < 1:
        raise ParameterError(f"query_length must be >= 1, got {query_length}")
    half = int(query_length) // 2 if exclusion is None else int(exclusion)
    if half < 0:
        raise ParameterError(f"exclusion must be >= 0, got {exclusion}")
    if max_cost is not None and not float(max_cost) >= 0:
        raise ParameterError(f"max_cost must be a number >= 0, got {max_cost}")
    if max_matches is None:
        max_matches = delta.shape[0]
    max_matches = int(max_matches)
    if max_matches <= 0 or delta.shape[0] == 0:
        return []
    if segment is None:
        segment = np.zeros(delta.shape[0], dtype=np.int64)
    else:
        segment = np.ascontiguousarray(segment, dtype=np.int64).reshape(-1)
        if segment.shape != delta.shape:
            raise ParameterError(f"segment has {segment.shape[0]} frames, delta {delta.shape[0]}")
    ok = np.isfinite(delta)
    if max_cost is not None:
        ok &= delta <= max_cost
    cand = np.flatnonzero(ok)
    order = cand[np.argsort(delta[cand], kind="stable")]
    # a start index of -1 with a finite cost cannot come from subsequence_dtw; guard anyway
    safe_start = np.where(start < 0, np.arange(delta.shape[0]), start)
    ends = _greedy_matches(order, delta.shape[0], safe_start, half, max_matches, segment)
    return [Match(int(safe_start[e]), int(e), float(delta[e])) for e in ends]
