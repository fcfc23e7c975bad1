"""Numba kernels of :mod:`motionfusion.retrieval.dtw` (private; the API and its docs are there).

The plain-Python twins that these kernels are checked against live in
``tests/retrieval/test_dtw.py``. Layout of the rolling buffers (``Dbuf``, ``Sbuf``) and the
tie rules are described in :mod:`motionfusion.retrieval.dtw`.
"""
from __future__ import annotations

import numba
import numpy as np

# ---------------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------------
# Rolling buffers. ``Dbuf`` (accumulated cost) and ``Sbuf`` (start index a of the optimal path
# into the cell) have shape (W + 1, P + K) with P = max Δk and W = max Δℓ + 1. Database
# column ℓ lives in row ℓ % W; row W is a permanent +∞ column standing for ℓ < 0, and the
# first P entries of every row are a permanent +∞ padding standing for k < 0 (librosa's
# padding of D by max_0 rows and max_1 columns). Query index k sits at P + k. Memory: O(W (P + K)), i.e.
# O(K), independent of the database length L.


#: Upper bound on the number of database columns whose local costs are prepared together
#: in a (block, K) float64 buffer (the buffer is kept under ~1 MB): the matrix path then
#: reads C in row segments instead of one strided column at a time.
_BLOCK = 256


@numba.njit(cache=True)
def _block_size(K):
    return max(1, min(_BLOCK, 131072 // K))


@numba.njit(cache=True, fastmath={"contract"})
def _l2_sq_block(XT, Y, j0, nb, cc):
    """cc[b, k] = Σ_i (X[k, i] − Y[j0 + b, i])² for b < nb. XT is (d, K) float64.

    Summed over the feature index in order, float64, with fused multiply-add allowed
    (``fastmath={"contract"}`` only: no reassociation). Features are taken 8, then 4, then
    the remaining 1–3 per pass over k, so ``cc`` is loaded and stored about d/8 + 2 times.
    The fused kernel and :func:`cost_matrix` both use this function, so they agree exactly.
    """
    d, K = XT.shape
    for b in range(nb):
        j = j0 + b
        for k in range(K):
            cc[b, k] = 0.0
        i = 0
        while i + 8 <= d:
            y0 = np.float64(Y[j, i])
            y1 = np.float64(Y[j, i + 1])
            y2 = np.float64(Y[j, i + 2])
            y3 = np.float64(Y[j, i + 3])
            y4 = np.float64(Y[j, i + 4])
            y5 = np.float64(Y[j, i + 5])
            y6 = np.float64(Y[j, i + 6])
            y7 = np.float64(Y[j, i + 7])
            for k in range(K):
                acc = cc[b, k]
                t = XT[i, k] - y0
                acc += t * t
                t = XT[i + 1, k] - y1
                acc += t * t
                t = XT[i + 2, k] - y2
                acc += t * t
                t = XT[i + 3, k] - y3
                acc += t * t
                t = XT[i + 4, k] - y4
                acc += t * t
                t = XT[i + 5, k] - y5
                acc += t * t
                t = XT[i + 6, k] - y6
                acc += t * t
                t = XT[i + 7, k] - y7
                acc += t * t
                cc[b, k] = acc
            i += 8
        if i + 4 <= d:
            y0 = np.float64(Y[j, i])
            y1 = np.float64(Y[j, i + 1])
            y2 = np.float64(Y[j, i + 2])
            y3 = np.float64(Y[j, i + 3])
            for k in range(K):
                acc = cc[b, k]
                t = XT[i, k] - y0
                acc += t * t
                t = XT[i + 1, k] - y1
                acc += t * t
                t = XT[i + 2, k] - y2
                acc += t * t
                t = XT[i + 3, k] - y3
                acc += t * t
                cc[b, k] = acc
            i += 4
        r = d - i
        if r == 3:
            y0 = np.float64(Y[j, i])
            y1 = np.float64(Y[j, i + 1])
            y2 = np.float64(Y[j, i + 2])
            for k in range(K):
                acc = cc[b, k]
                t = XT[i, k] - y0
                acc += t * t
                t = XT[i + 1, k] - y1
                acc += t * t
                t = XT[i + 2, k] - y2
                acc += t * t
                cc[b, k] = acc
        elif r == 2:
            y0 = np.float64(Y[j, i])
            y1 = np.float64(Y[j, i + 1])
            for k in range(K):
                acc = cc[b, k]
                t = XT[i, k] - y0
                acc += t * t
                t = XT[i + 1, k] - y1
                acc += t * t
                cc[b, k] = acc
        elif r == 1:
            y0 = np.float64(Y[j, i])
            for k in range(K):
                t = XT[i, k] - y0
                cc[b, k] += t * t


@numba.njit(cache=True)
def _l2_block(XT, Y, j0, nb, cc):
    """cc[b, k] = ‖X[k] − Y[j0 + b]‖₂ for b < nb, NaN mapped to +∞."""
    _l2_sq_block(XT, Y, j0, nb, cc)
    K = cc.shape[1]
    for b in range(nb):
        for k in range(K):
            v = np.sqrt(cc[b, k])
            cc[b, k] = v if v == v else np.inf


@numba.njit(cache=True)
def _matrix_block(C, j0, nb, cc):
    """cc[b, k] = C[k, j0 + b] as float64 for b < nb, NaN mapped to +∞.

    Transposes in tiles of 8 query rows, so C is read in contiguous row segments.
    """
    K = C.shape[0]
    for k0 in range(0, K, 8):
        k1 = min(K, k0 + 8)
        for b in range(nb):
            for k in range(k0, k1):
                v = np.float64(C[k, j0 + b])
                cc[b, k] = v if v == v else np.inf


@numba.njit(cache=True)
def _step_rows(m, sm, W, prow):
    for s in range(sm.shape[0]):
        j = m - sm[s]
        prow[s] = W if j < 0 else j % W


# The relaxations below are branch-free (selects instead of ``if cand < v:`` blocks): on real
# data the winning step is unpredictable and mispredicted branches cost more than the rest of
# the cell. ``lt = cand < v`` is False for NaN, so a NaN candidate never wins.


@numba.njit(cache=True)
def _relax_generic(cc, b, m, Dbuf, Sbuf, prow, sn, wmul, wadd, P, W, subseq):
    """One database column of the DP for arbitrary steps (query axis inside)."""
    K = cc.shape[1]
    S = sn.shape[0]
    cur = m % W
    first = subseq or m == 0
    for k in range(K):
        ck = cc[b, k]
        i = P + k
        on = first and k == 0
        v = ck if on else np.inf
        st = m if on else -1
        for s in range(S):
            r = prow[s]
            q = i - sn[s]  # >= 0: P >= sn[s]
            cand = Dbuf[r, q] + (wmul[s] * ck + wadd[s])
            sv = Sbuf[r, q]
            lt = cand < v
            v = cand if lt else v
            st = sv if lt else st
        Dbuf[cur, i] = v
        Sbuf[cur, i] = st


@numba.njit(cache=True)
def _relax_thesis(cc, b, m, Dbuf, Sbuf, wmul, wadd, W, subseq):
    """One column for the thesis steps (3,1),(1,3),(2,1),(1,2),(1,1), in that order.

    Here P = max Δk = 3, so query index k sits at buffer index k + 3. No step has Δℓ = 0:
    the column depends only on the three previous columns and the loop over k vectorizes.
    Indices are written as ``k + constant`` (provably non-negative, so numba's
    negative-index wraparound disappears) and no array views are created (no reference
    counting per column). Same arithmetic and tie rules as :func:`_relax_generic`.
    """
    K = cc.shape[1]
    # W == 4 here (max Δℓ = 3); a literal modulus compiles to a bit mask
    cur = m % 4
    r1 = W if m < 1 else (m - 1) % 4
    r2 = W if m < 2 else (m - 2) % 4
    r3 = W if m < 3 else (m - 3) % 4
    m0, m1, m2, m3, m4 = wmul[0], wmul[1], wmul[2], wmul[3], wmul[4]
    a0, a1, a2, a3, a4 = wadd[0], wadd[1], wadd[2], wadd[3], wadd[4]
    first = subseq or m == 0
    for k in range(K):
        ck = cc[b, k]
        on = first and k == 0
        v = ck if on else np.inf
        st = m if on else -1
        cand = Dbuf[r1, k] + (m0 * ck + a0)  # (3, 1)
        sv = Sbuf[r1, k]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = Dbuf[r3, k + 2] + (m1 * ck + a1)  # (1, 3)
        sv = Sbuf[r3, k + 2]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = Dbuf[r1, k + 1] + (m2 * ck + a2)  # (2, 1)
        sv = Sbuf[r1, k + 1]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = Dbuf[r2, k + 2] + (m3 * ck + a3)  # (1, 2)
        sv = Sbuf[r2, k + 2]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = Dbuf[r1, k + 2] + (m4 * ck + a4)  # (1, 1)
        sv = Sbuf[r1, k + 2]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        Dbuf[cur, k + 3] = v
        Sbuf[cur, k + 3] = st


@numba.njit(cache=True)
def _relax_classic(cc, b, m, Dbuf, Sbuf, wmul, wadd, W, subseq):
    """One column for the classic steps (1,1),(0,1),(1,0), in that order (P = 1).

    The (1, 0) step chains the cells of a column, so this loop is inherently sequential;
    D(k−1, ℓ) is carried in a register.
    """
    K = cc.shape[1]
    cur = m % 2  # W == 2 here (max Δℓ = 1)
    r1 = W if m < 1 else (m - 1) % 2
    m0, m1, m2 = wmul[0], wmul[1], wmul[2]
    a0, a1, a2 = wadd[0], wadd[1], wadd[2]
    first = subseq or m == 0
    vprev = np.inf
    sprev = -1
    for k in range(K):
        ck = cc[b, k]
        on = first and k == 0
        v = ck if on else np.inf
        st = m if on else -1
        cand = Dbuf[r1, k] + (m0 * ck + a0)  # (1, 1)
        sv = Sbuf[r1, k]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = Dbuf[r1, k + 1] + (m1 * ck + a1)  # (0, 1)
        sv = Sbuf[r1, k + 1]
        lt = cand < v
        v = cand if lt else v
        st = sv if lt else st
        cand = vprev + (m2 * ck + a2)  # (1, 0)
        lt = cand < v
        v = cand if lt else v
        st = sprev if lt else st
        Dbuf[cur, k + 1] = v
        Sbuf[cur, k + 1] = st
        vprev = v
        sprev = st




@numba.njit(cache=True)
def _sweep(
    XT, Y, C, use_matrix, m_offset, Dbuf, Sbuf, sn, sm, wmul, wadd, kind, subseq, out_d, out_s
):
    """Run the DP over database columns m_offset .. m_offset + n - 1.

    Either ``C[:, j]`` (use_matrix) or ``‖X − Y[j]‖`` (fused) is the local cost of column
    ``m_offset + j``. Writes the last query row (D(K−1, ℓ), a_ℓ) to out_d / out_s; a_ℓ = −1
    where D is +∞. ``kind``: 0 generic, 1 thesis steps, 2 classic steps.
    """
    K = C.shape[0] if use_matrix else XT.shape[1]
    P = Dbuf.shape[1] - K
    W = Dbuf.shape[0] - 1
    n = C.shape[1] if use_matrix else Y.shape[0]
    B = _block_size(K)
    cc = np.empty((B, K))
    prow = np.empty(sn.shape[0], dtype=np.int64)
    last = P + K - 1
    for j0 in range(0, n, B):
        nb = min(B, n - j0)
        if use_matrix:
            _matrix_block(C, j0, nb, cc)
        else:
            _l2_block(XT, Y, j0, nb, cc)
        for b in range(nb):
            j = j0 + b
            m = m_offset + j
            if kind == 1:
                _relax_thesis(cc, b, m, Dbuf, Sbuf, wmul, wadd, W, subseq)
            elif kind == 2:
                _relax_classic(cc, b, m, Dbuf, Sbuf, wmul, wadd, W, subseq)
            else:
                _step_rows(m, sm, W, prow)
                _relax_generic(cc, b, m, Dbuf, Sbuf, prow, sn, wmul, wadd, P, W, subseq)
            r = m % W
            v = Dbuf[r, last]
            out_d[j] = v
            out_s[j] = Sbuf[r, last] if v < np.inf else -1


@numba.njit(cache=True)
def _relax_thesis_steps(cc, b, m, Dbuf, steps, wmul, wadd, W):
    """Full-DTW column for the thesis steps, recording the chosen step index in steps[m]."""
    K = cc.shape[1]
    cur = m % 4
    r1 = W if m < 1 else (m - 1) % 4
    r2 = W if m < 2 else (m - 2) % 4
    r3 = W if m < 3 else (m - 3) % 4
    m0, m1, m2, m3, m4 = wmul[0], wmul[1], wmul[2], wmul[3], wmul[4]
    a0, a1, a2, a3, a4 = wadd[0], wadd[1], wadd[2], wadd[3], wadd[4]
    for k in range(K):
        ck = cc[b, k]
        v = ck if (m == 0 and k == 0) else np.inf
        best = -1
        cand = Dbuf[r1, k] + (m0 * ck + a0)  # (3, 1)
        lt = cand < v
        v = cand if lt else v
        best = 0 if lt else best
        cand = Dbuf[r3, k + 2] + (m1 * ck + a1)  # (1, 3)
        lt = cand < v
        v = cand if lt else v
        best = 1 if lt else best
        cand = Dbuf[r1, k + 1] + (m2 * ck + a2)  # (2, 1)
        lt = cand < v
        v = cand if lt else v
        best = 2 if lt else best
        cand = Dbuf[r2, k + 2] + (m3 * ck + a3)  # (1, 2)
        lt = cand < v
        v = cand if lt else v
        best = 3 if lt else best
        cand = Dbuf[r1, k + 2] + (m4 * ck + a4)  # (1, 1)
        lt = cand < v
        v = cand if lt else v
        best = 4 if lt else best
        Dbuf[cur, k + 3] = v
        steps[m, k] = best


@numba.njit(cache=True)
def _relax_classic_steps(cc, b, m, Dbuf, steps, wmul, wadd, W):
    """Full-DTW column for the classic steps, recording the chosen step index in steps[m]."""
    K = cc.shape[1]
    cur = m % 2
    r1 = W if m < 1 else (m - 1) % 2
    m0, m1, m2 = wmul[0], wmul[1], wmul[2]
    a0, a1, a2 = wadd[0], wadd[1], wadd[2]
    vprev = np.inf
    for k in range(K):
        ck = cc[b, k]
        v = ck if (m == 0 and k == 0) else np.inf
        best = -1
        cand = Dbuf[r1, k] + (m0 * ck + a0)  # (1, 1)
        lt = cand < v
        v = cand if lt else v
        best = 0 if lt else best
        cand = Dbuf[r1, k + 1] + (m1 * ck + a1)  # (0, 1)
        lt = cand < v
        v = cand if lt else v
        best = 1 if lt else best
        cand = vprev + (m2 * ck + a2)  # (1, 0)
        lt = cand < v
        v = cand if lt else v
        best = 2 if lt else best
        Dbuf[cur, k + 1] = v
        steps[m, k] = best
        vprev = v


@numba.njit(cache=True)
def _full_with_steps(C, sn, sm, wmul, wadd, kind):
    """Full DTW on a cost matrix, recording the chosen step per cell, then backtrack.

    Returns (total cost, path as (P, 2) int64 array from (0, 0) to (K−1, L−1)); the path is
    empty when the total cost is +∞. The step matrix is stored database-major, (L, K) int16,
    so that it is written contiguously in the column order of the DP.
    """
    K, L = C.shape
    S = sn.shape[0]
    P = 0
    W = 0
    for s in range(S):
        P = max(P, sn[s])
        W = max(W, sm[s])
    W += 1
    Dbuf = np.full((W + 1, P + K), np.inf)
    steps = np.empty((L, K), dtype=np.int16)
    prow = np.empty(S, dtype=np.int64)
    B = _block_size(K)
    cc = np.empty((B, K))
    for j0 in range(0, L, B):
        nb = min(B, L - j0)
        _matrix_block(C, j0, nb, cc)
        for b in range(nb):
            m = j0 + b
            if kind == 1:
                _relax_thesis_steps(cc, b, m, Dbuf, steps, wmul, wadd, W)
                continue
            if kind == 2:
                _relax_classic_steps(cc, b, m, Dbuf, steps, wmul, wadd, W)
                continue
            _step_rows(m, sm, W, prow)
            cur = m % W
            for k in range(K):
                ck = cc[b, k]
                i = P + k
                v = ck if (k == 0 and m == 0) else np.inf
                best = -1
                for s in range(S):
                    cand = Dbuf[prow[s], i - sn[s]] + (wmul[s] * ck + wadd[s])
                    lt = cand < v
                    v = cand if lt else v
                    best = s if lt else best
                Dbuf[cur, i] = v
                steps[m, k] = best
    total = Dbuf[(L - 1) % W, P + K - 1]
    if not total < np.inf:
        return total, np.empty((0, 2), dtype=np.int64)
    path = np.empty((K + L, 2), dtype=np.int64)
    n_pts = 0
    k = K - 1
    m = L - 1
    while True:
        path[n_pts, 0] = k
        path[n_pts, 1] = m
        n_pts += 1
        s = steps[m, k]
        if s < 0:  # the start cell (0, 0)
            break
        k -= sn[s]
        m -= sm[s]
    return total, path[:n_pts][::-1].copy()


@numba.njit(cache=True)
def _cost_matrix_kernel(XT, Y, out):
    """out[k, j] = ‖X[k] − Y[j]‖₂ with the arithmetic of the fused kernel, NaN kept."""
    K = XT.shape[1]
    n = Y.shape[0]
    B = _block_size(K)
    cc = np.empty((B, K))
    for j0 in range(0, n, B):
        nb = min(B, n - j0)
        _l2_sq_block(XT, Y, j0, nb, cc)
        for k in range(K):
            for b in range(nb):
                out[k, j0 + b] = np.sqrt(cc[b, k])


@numba.njit(cache=True)
def _greedy_matches(order, L, start, half, max_matches, segment):
    """Walk candidate end indices by increasing cost; keep those not yet excluded.

    A candidate ``[start[e], e]`` is dropped when its end lies in the exclusion zone of an
    accepted match or when it shares a frame with an accepted match (a Fenwick tree counts the
    covered frames of an interval in O(log L)). Exclusion zones stop at the ends of the
    accepted match's segment (``segment[u]`` = clip index of frame u).
    """
    excluded = np.zeros(L, dtype=np.bool_)
    covered = np.zeros(L, dtype=np.bool_)
    tree = np.zeros(L + 1, dtype=np.int64)
    ends = np.empty(min(order.shape[0], max_matches), dtype=np.int64)
    n = 0
    for t in range(order.shape[0]):
        if n >= max_matches:
            break
        e = order[t]
        if excluded[e]:
            continue
        a = start[e]
        # covered frames in [a, e] = prefix(e) - prefix(a - 1)
        c = 0
        i = e + 1
        while i > 0:
            c += tree[i]
            i -= i & (-i)
        i = a
        while i > 0:
            c -= tree[i]
            i -= i & (-i)
        if c > 0:
            continue
        ends[n] = e
        n += 1
        for u in range(a, e + 1):
            if not covered[u]:
                covered[u] = True
                i = u + 1
                while i <= L:
                    tree[i] += 1
                    i += i & (-i)
        sg = segment[e]
        lo = min(a, e - half)
        for u in range(e, min(L - 1, e + half) + 1):
            if segment[u] != sg:
                break
            excluded[u] = True
        for u in range(e - 1, max(0, lo) - 1, -1):
            if segment[u] != sg:
                break
            excluded[u] = True
    return ends[:n]
