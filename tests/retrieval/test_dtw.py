"""Tests for motionfusion.retrieval.dtw.

Peers: librosa.sequence.dtw (same recursion, same tie rules) and a plain-Python twin of the
numba kernels written below (``ref_dp``), per CONVENTIONS.md.

Tolerances. The kernels evaluate every cell as ``D_prev + (w_mul * C + w_add)`` in float64
without reassociation or contraction, exactly like librosa and ``ref_dp``, so the values are
expected to agree bit for bit. The tests still allow the error bound of a differently
rounded evaluation: an accumulated cost is a sum of at most ``K + L`` non-negative terms, each
addition rounding with relative error ≤ eps, so two evaluations differ by at most
``(K + L) * eps`` relative (``rtol_sum`` below, with a factor 4 for the weight products). The
fused and the matrix path, and chunked versus one-shot, share the arithmetic exactly and are
compared with ``array_equal``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

librosa = pytest.importorskip("librosa")

from motionfusion.retrieval import dtw as mdtw  # noqa: E402
from motionfusion.retrieval.dtw import (  # noqa: E402
    STEPS_CLASSIC,
    STEPS_THESIS,
    Match,
    SubsequenceDTW,
    cost_matrix,
    dtw,
    find_matches,
    subsequence_dtw,
)

EPS = np.finfo(np.float64).eps
REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"
STEP_SETS = {"thesis": STEPS_THESIS, "classic": STEPS_CLASSIC}


def rtol_sum(K, L):
    """Relative bound for two roundings of a sum of ≤ K + L non-negative terms."""
    return 4 * (K + L) * EPS


# ---------------------------------------------------------------------------------------------
# plain-Python twins
# ---------------------------------------------------------------------------------------------
def ref_dp(C, steps, weights_add=None, weights_mul=None, subseq=True):
    """Plain-Python DTW accumulation (Müller 2007 / librosa recursion), NaN cost = +inf.

    Returns D (K, L), the start index A (K, L) of the optimal path into every cell (-1 where
    D is inf) and the chosen step B (K, L) (-1 at start cells).
    """
    C = np.where(np.isnan(C), np.inf, np.asarray(C, dtype=float))
    K, L = C.shape
    steps = [(int(a), int(b)) for a, b in np.asarray(steps)]
    wa = np.zeros(len(steps)) if weights_add is None else np.asarray(weights_add, float)
    wm = np.ones(len(steps)) if weights_mul is None else np.asarray(weights_mul, float)
    D = np.full((K, L), np.inf)
    A = np.full((K, L), -1, dtype=int)
    B = np.full((K, L), -1, dtype=int)
    for k in range(K):
        for m in range(L):
            if k == 0 and (subseq or m == 0):
                v, a = C[k, m], m
            else:
                v, a = math.inf, -1
            best = -1
            for s, (dk, dm) in enumerate(steps):
                pk, pm = k - dk, m - dm
                if pk < 0 or pm < 0:
                    continue
                cand = D[pk, pm] + (wm[s] * C[k, m] + wa[s])
                if cand < v:
                    v, a, best = cand, A[pk, pm], s
            D[k, m], A[k, m], B[k, m] = v, a, best
    A[~np.isfinite(D)] = -1
    return D, A, B


def ref_path(B, steps, k, m):
    """Backtrack the chosen steps from (k, m) to a start cell; forward order."""
    steps = np.asarray(steps)
    path = [(k, m)]
    while B[k, m] >= 0:
        dk, dm = steps[B[k, m]]
        k, m = k - dk, m - dm
        path.append((k, m))
    return np.array(path[::-1])


def ref_matches(delta, start, K, max_matches=None, max_cost=None, segment=None):
    """The thesis procedure (repeated argmin, neighbourhood set to inf) as find_matches
    documents it: the excluded neighbourhood is ℓ₀ ± K//2 (thesis) joined with the matched
    interval [a_ℓ₀, ℓ₀] (our addition); a minimum whose interval shares a frame with an accepted
    match is skipped (our addition: accepted matches are disjoint); with ``segment`` the
    neighbourhood stops where the segment (clip) of ℓ₀ ends."""
    d = np.where(np.isnan(delta), np.inf, np.array(delta, dtype=float))
    seg = np.zeros(len(d), int) if segment is None else np.asarray(segment)
    h = K // 2
    out = []
    while max_matches is None or len(out) < max_matches:
        e = int(np.argmin(d))
        if not np.isfinite(d[e]) or (max_cost is not None and d[e] > max_cost):
            break
        if any(start[e] <= m.end and m.start <= e for m in out):
            d[e] = np.inf
            continue
        out.append(Match(int(start[e]), e, float(d[e])))
        lo = max(0, min(int(start[e]), e - h))
        u = e
        while u <= min(len(d) - 1, e + h) and seg[u] == seg[e]:
            d[u] = np.inf
            u += 1
        u = e - 1
        while u >= lo and seg[u] == seg[e]:
            d[u] = np.inf
            u -= 1
    return out


def librosa_subseq(C, steps, wa=None, wm=None):
    """librosa's accumulated cost matrix, step matrix (C must not contain NaN)."""
    D, S = librosa.sequence.dtw(
        C=C, subseq=True, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm,
        backtrack=False, return_steps=True,
    )
    return D, S


def librosa_start(S, steps, end):
    wp = librosa.sequence.dtw_backtracking(S, step_sizes_sigma=steps, subseq=True, start=end)
    return int(wp[-1, 1])


def random_walk(rng, n, d, scale=1.0):
    return np.cumsum(rng.standard_normal((n, d)) * scale, axis=0)


def smooth_curve(rng, n, d):
    """A smooth, non-repeating feature curve (sum of random sinusoids), values O(1)."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    f = rng.uniform(0.5, 3.0, size=(1, d))
    p = rng.uniform(0, 2 * np.pi, size=(1, d))
    return np.sin(2 * np.pi * f * t + p) + 0.3 * np.cos(5 * np.pi * f * t)


def resample(Q, n):
    """Time-warp Q (K, d) to n frames by linear interpolation, ends kept."""
    K = Q.shape[0]
    t = np.linspace(0, K - 1, n)
    return np.stack([np.interp(t, np.arange(K), Q[:, i]) for i in range(Q.shape[1])], axis=1)


def read_amc_channels(path, bones, subsample=4):
    """Tiny AMC reader: selected bones' channels per frame, degrees → radians."""
    frames, cur = [], None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith(("#", ":")):
                continue
            if line.isdigit():
                cur = {}
                frames.append(cur)
                continue
            name, *vals = line.split()
            cur[name] = [float(v) for v in vals]
    rows = [np.concatenate([fr[b] for b in bones]) for fr in frames[::subsample]]
    return np.deg2rad(np.array(rows))


# ---------------------------------------------------------------------------------------------
# cost matrix
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("d", [1, 2, 3, 4, 7, 8, 13, 15, 16, 30])
def test_cost_matrix_equals_cdist(dtype, d):
    """All unrolling branches of the summation (8, 4 and 1–3 features per pass)."""
    from scipy.spatial.distance import cdist

    rng = np.random.default_rng(d)
    X = rng.standard_normal((23, d)).astype(dtype)
    Y = rng.standard_normal((301, d)).astype(dtype)
    C = cost_matrix(X, Y)
    ref = cdist(X.astype(np.float64), Y.astype(np.float64))
    assert C.shape == (23, 301) and C.dtype == np.float64
    # a sum of d squares plus a sqrt: relative error ≤ (d + 2) eps per evaluation
    np.testing.assert_allclose(C, ref, rtol=4 * (d + 2) * EPS, atol=0)


def test_cost_matrix_1d_and_nan():
    x = np.array([0.0, 1.0, np.nan])
    y = np.array([1.0, 3.0])
    C = cost_matrix(x, y)
    np.testing.assert_array_equal(C[:2], [[1.0, 3.0], [0.0, 2.0]])
    assert np.all(np.isnan(C[2]))


# ---------------------------------------------------------------------------------------------
# subsequence DTW against librosa
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["thesis", "classic"])
@pytest.mark.parametrize("weighted", [False, True])
def test_subsequence_equals_librosa_random(name, weighted):
    rng = np.random.default_rng(2)
    steps = STEP_SETS[name]
    K, L = 31, 400
    C = rng.random((K, L))
    wa = wm = None
    if weighted:
        wa = rng.uniform(0.0, 0.3, len(steps))
        wm = rng.uniform(0.5, 2.0, len(steps))
        if name == "classic":
            wm[1:] = np.maximum(wm[1:], 1.0)  # keep row 0 un-improvable (see docstring)
    D, S = librosa_subseq(C, steps, wa, wm)
    delta, start = subsequence_dtw(C=C, step_sizes_sigma=steps, weights_add=wa,
                                   weights_mul=wm, normalize=False)
    fin = np.isfinite(D[-1])
    np.testing.assert_array_equal(np.isfinite(delta), fin)
    assert fin.sum() > L // 2
    np.testing.assert_allclose(delta[fin], D[-1][fin], rtol=rtol_sum(K, L), atol=0)
    assert np.all(start[~fin] == -1)
    for e in np.flatnonzero(fin):
        assert start[e] == librosa_start(S, steps, e), e
    # the normalized distance function of eq. (3.10)
    dn, sn = subsequence_dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm)
    np.testing.assert_array_equal(dn, delta / K)
    np.testing.assert_array_equal(sn, start)


@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_ties_resolved_like_librosa(name):
    """Integer costs make many equal candidates: start indices and the full path must follow
    librosa's rule (first step in the given order wins, only a strictly smaller value
    replaces)."""
    rng = np.random.default_rng(13)
    steps = STEP_SETS[name]
    C = rng.integers(0, 3, size=(12, 150)).astype(float)
    D, S = librosa_subseq(C, steps)
    delta, start = subsequence_dtw(C=C, step_sizes_sigma=steps, normalize=False)
    fin = np.isfinite(D[-1])
    np.testing.assert_array_equal(delta[fin], D[-1][fin])
    for e in np.flatnonzero(fin):
        assert start[e] == librosa_start(S, steps, e), e
    Cf = C[:, :20]
    Df, wp = librosa.sequence.dtw(C=Cf, step_sizes_sigma=steps)
    cost, path = dtw(C=Cf, step_sizes_sigma=steps, backtrack=True)
    assert cost == Df[-1, -1]
    np.testing.assert_array_equal(path, wp[::-1])


def _subsequence_equals_librosa(X, Y, steps, every):
    """Δ of ``subsequence_dtw`` equals librosa's last row (finite where it is, to the rounding of
    the sums) and every ``every``-th finite end's start is librosa's; returns (delta, start)."""
    C = cost_matrix(X, Y)
    D, S = librosa_subseq(C, steps)
    delta, start = subsequence_dtw(X, Y, step_sizes_sigma=steps, normalize=False)
    fin = np.isfinite(D[-1])
    np.testing.assert_array_equal(np.isfinite(delta), fin)
    np.testing.assert_allclose(delta[fin], D[-1][fin], rtol=rtol_sum(*C.shape), atol=0)
    for e in np.flatnonzero(fin)[::every]:
        assert start[e] == librosa_start(S, steps, e)
    return delta, start


@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_subsequence_equals_librosa_random_walk(name):
    """Real-ish input: a random-walk database with a time-warped, noisy copy of a piece."""
    rng = np.random.default_rng(3)
    Y = random_walk(rng, 700, 6, 0.2)
    X = resample(Y[300:360], 48) + 0.02 * rng.standard_normal((48, 6))
    delta, start = _subsequence_equals_librosa(X, Y, STEP_SETS[name], every=7)
    e = int(np.argmin(delta))
    assert abs(e - 359) <= 2 and abs(start[e] - 300) <= 2


@pytest.mark.skipif(not (SHARED / "mocap_cmu_exercises").is_dir(),
                    reason="../shared/data/mocap_cmu_exercises not present")
@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_subsequence_equals_librosa_real_mocap(name):
    """Real data: CMU 13_29 (exercises) arm and leg joint angles at 30 Hz."""
    bones = ["rhumerus", "lhumerus", "rradius", "lradius", "rfemur", "lfemur", "rtibia", "ltibia"]
    Y = read_amc_channels(SHARED / "mocap_cmu_exercises" / "13_29.amc", bones)
    assert Y.shape[1] == 16 and Y.shape[0] > 1000
    Y = Y[:1500]
    X = Y[600:660]
    delta, start = _subsequence_equals_librosa(X, Y, STEP_SETS[name], every=11)
    best = find_matches(delta / 60, start, 60, max_matches=3)
    assert (best[0].start, best[0].end, best[0].cost) == (600, 659, 0.0)


@pytest.mark.parametrize("name", ["thesis", "classic"])
@pytest.mark.parametrize("weighted", [False, True])
def test_full_dtw_equals_librosa(name, weighted):
    rng = np.random.default_rng(4)
    steps = STEP_SETS[name]
    X = random_walk(rng, 40, 3)
    Y = random_walk(rng, 57, 3)
    wa = rng.uniform(0, 0.5, len(steps)) if weighted else None
    wm = rng.uniform(0.5, 2, len(steps)) if weighted else None
    C = cost_matrix(X, Y)
    D, wp = librosa.sequence.dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm)
    cost, path = dtw(X, Y, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm,
                     backtrack=True)
    tol = rtol_sum(*C.shape) * D[-1, -1]
    assert abs(cost - D[-1, -1]) <= tol
    np.testing.assert_array_equal(path, wp[::-1])
    assert abs(dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm) - cost) <= tol
    assert dtw(X, Y, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm) == cost


# ---------------------------------------------------------------------------------------------
# against the plain-Python twin (named and arbitrary steps, edge shapes)
# ---------------------------------------------------------------------------------------------
ARBITRARY = [
    ("thesis", STEPS_THESIS, None, None),
    ("classic", STEPS_CLASSIC, None, None),
    ("classic-reordered", np.array([[1, 0], [0, 1], [1, 1]]), [0.1, 0.1, 0.0], [1.0, 1.0, 2.0]),
    ("wide", np.array([[1, 1], [2, 3], [3, 2], [1, 4], [0, 1]]), [0, 0.2, 0.2, 0.5, 0.1], None),
    ("weighted", np.array([[1, 2], [2, 1], [1, 1], [0, 1]]), [0.3, 0.2, 0.05, 0.4],
     [1.7, 1.3, 0.9, 2.5]),
    ("tall", np.array([[1, 1], [4, 1], [1, 0], [2, 1]]), None, [1, 3, 1.5, 2]),
]


@pytest.mark.parametrize("case", ARBITRARY, ids=[c[0] for c in ARBITRARY])
@pytest.mark.parametrize("shape", [(17, 90), (1, 20), (25, 12), (3, 3)])
def test_against_python_twin(case, shape):
    _, steps, wa, wm = case
    K, L = shape
    rng = np.random.default_rng(K * 1000 + L)
    C = rng.random((K, L))
    D, A, B = ref_dp(C, steps, wa, wm, subseq=True)
    delta, start = subsequence_dtw(C=C, step_sizes_sigma=steps, weights_add=wa,
                                   weights_mul=wm, normalize=False)
    fin = np.isfinite(D[-1])
    np.testing.assert_array_equal(np.isfinite(delta), fin)
    np.testing.assert_allclose(delta[fin], D[-1][fin], rtol=rtol_sum(K, L), atol=0)
    np.testing.assert_array_equal(start, A[-1])
    # full DTW: cost and path
    Df, _, Bf = ref_dp(C, steps, wa, wm, subseq=False)
    cost = dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm)
    if np.isfinite(Df[-1, -1]):
        assert abs(cost - Df[-1, -1]) <= rtol_sum(K, L) * Df[-1, -1]
        c2, path = dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm,
                       backtrack=True)
        assert c2 == cost
        np.testing.assert_array_equal(path, ref_path(Bf, steps, K - 1, L - 1))
        assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (K - 1, L - 1)
    else:
        assert cost == np.inf
        with pytest.raises(ValueError, match="no admissible warping path"):
            dtw(C=C, step_sizes_sigma=steps, weights_add=wa, weights_mul=wm, backtrack=True)


def test_thesis_steps_reachability():
    """With (3,1),(1,3),…, a query of K frames needs between ~K/3 and ~3K database frames."""
    C = np.ones((10, 40))
    delta, start = subsequence_dtw(C=C, normalize=False)
    # K − 1 = 9 query steps: fewest database steps is 3 (three (3,1) steps) → ℓ ≥ 3
    assert np.all(np.isinf(delta[:3])) and np.isfinite(delta[3])
    assert start[3] == 0
    assert dtw(C=np.ones((10, 2))) == np.inf
    assert dtw(C=np.ones((10, 4))) == 4.0  # (0,0) then three (3,1) steps: 4 cells


# ---------------------------------------------------------------------------------------------
# kernel variants agree exactly
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_generic_kernel_equals_specialized(name, monkeypatch):
    rng = np.random.default_rng(5)
    X = rng.standard_normal((29, 5))
    Y = rng.standard_normal((777, 5))
    wa = rng.uniform(0, 0.2, 5 if name == "thesis" else 3)
    fast = subsequence_dtw(X, Y, step_sizes_sigma=name, weights_add=wa)
    fast_full = dtw(X, Y[:40], step_sizes_sigma=name)
    fast_path = dtw(X, Y[:40], step_sizes_sigma=name, backtrack=True)
    monkeypatch.setattr(mdtw, "_SPECIALIZE", False)
    assert mdtw._kind(*mdtw._steps_and_weights(name, None, None)[:2]) == 0
    slow = subsequence_dtw(X, Y, step_sizes_sigma=name, weights_add=wa)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    assert dtw(X, Y[:40], step_sizes_sigma=name) == fast_full
    slow_path = dtw(X, Y[:40], step_sizes_sigma=name, backtrack=True)
    assert slow_path[0] == fast_path[0] == fast_full
    np.testing.assert_array_equal(slow_path[1], fast_path[1])


@pytest.mark.parametrize("name", ["thesis", "classic"])
@pytest.mark.parametrize("ydtype", [np.float64, np.float32])
def test_fused_equals_matrix_path(name, ydtype):
    """The O(K + L) fused kernel (costs on the fly) equals the precomputed-C path exactly."""
    rng = np.random.default_rng(6)
    X = rng.standard_normal((53, 15))
    Y = rng.standard_normal((3001, 15)).astype(ydtype)  # not a multiple of the block size
    fused = subsequence_dtw(X, Y, step_sizes_sigma=name)
    matrix = subsequence_dtw(C=cost_matrix(X, Y), step_sizes_sigma=name)
    np.testing.assert_array_equal(fused[0], matrix[0])
    np.testing.assert_array_equal(fused[1], matrix[1])
    assert np.isfinite(fused[0]).sum() > 2900


@pytest.mark.parametrize("name", ["thesis", "classic", "generic"])
def test_streaming_equals_one_shot(name):
    rng = np.random.default_rng(7)
    X = rng.standard_normal((40, 4))
    Y = rng.standard_normal((2000, 4))
    steps = ARBITRARY[3][1] if name == "generic" else name
    ref = subsequence_dtw(X, Y, step_sizes_sigma=steps)
    cuts = np.sort(rng.choice(np.arange(1, 2000), 25, replace=False))
    cuts = np.unique(np.concatenate([[0, 1, 2, 3, 5], cuts, [2000]]))  # chunks of 1, 2 frames too
    s = SubsequenceDTW(X, step_sizes_sigma=steps)
    parts = [s.update(Y[a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    assert s.n_frames == 2000
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), ref[0])
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), ref[1])
    # the same through cost-matrix columns
    C = cost_matrix(X, Y)
    s = SubsequenceDTW(40, step_sizes_sigma=steps)
    parts = [s.update_cost(C[:, a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), ref[0])
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), ref[1])


def test_docstring_example():
    rng = np.random.default_rng(0)
    Y = np.cumsum(rng.standard_normal((1000, 3)), axis=0)
    delta, start = subsequence_dtw(Y[400:460], Y)
    e = int(np.argmin(delta))
    assert (e, int(start[e]), delta[e]) == (459, 400, 0.0)


# ---------------------------------------------------------------------------------------------
# match extraction
# ---------------------------------------------------------------------------------------------
def planted_database(rng, K=80, d=8):
    """A random-walk background with the query planted 4 times (speeds 1, 0.8, 1.25, 1)."""
    Q = smooth_curve(rng, K, d)
    lengths = [K, 64, 100, K]
    pieces, truth, pos = [], [], 0
    for n in lengths:
        gap = random_walk(rng, int(rng.integers(150, 300)), d, 0.15) + rng.uniform(-2, 2, d)
        pieces.append(gap)
        pos += gap.shape[0]
        pieces.append(resample(Q, n) + 0.01 * rng.standard_normal((n, d)))
        truth.append((pos, pos + n - 1))
        pos += n
    pieces.append(random_walk(rng, 200, d, 0.15) + 3.0)
    return Q, np.concatenate(pieces), truth


@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_find_matches_planted(name):
    rng = np.random.default_rng(8)
    Q, Y, truth = planted_database(rng)
    delta, start = subsequence_dtw(Q, Y, step_sizes_sigma=name)
    matches = find_matches(delta, start, Q.shape[0], max_matches=6)
    top = sorted(matches[:4], key=lambda m: m.start)
    for m, (a, b) in zip(top, truth):
        assert abs(m.start - a) <= 2 and abs(m.end - b) <= 2, (m, (a, b))
    costs = [m.cost for m in matches]
    assert costs == sorted(costs)
    # the planted copies are clearly better than anything in the background
    assert matches[4].cost > 3 * matches[3].cost
    # a threshold between them stops after the four planted matches
    cut = 0.5 * (matches[3].cost + matches[4].cost)
    assert len(find_matches(delta, start, Q.shape[0], max_cost=cut)) == 4


def test_find_matches_equals_thesis_procedure():
    rng = np.random.default_rng(9)
    K, L = 30, 2000
    delta = rng.random(L)
    delta[rng.choice(L, 300, replace=False)] = np.inf
    delta[[100, 700, 701]] = 0.001  # ties: the smaller end index first
    start = np.maximum(np.arange(L) - rng.integers(10, 60, L), 0)
    start[np.isinf(delta)] = -1
    for mm, mc in [(None, None), (5, None), (None, 0.2), (1000, 0.5)]:
        got = find_matches(delta, start, K, max_matches=mm, max_cost=mc)
        assert got == ref_matches(delta, start, K, mm, mc)
    got = find_matches(delta, start, K, max_matches=3)
    assert [m.end for m in got][:2] == [100, 700]
    # clips: exclusion zones stop at clip boundaries (matches inside one clip, as the per-clip search gives)
    bounds = np.sort(rng.choice(np.arange(50, L - 50), 40, replace=False))
    segment = np.searchsorted(bounds, np.arange(L), side="right")
    first = np.concatenate([[0], bounds])[segment]
    start_c = np.where(np.isfinite(delta), np.maximum(start, first), -1)
    for mm, mc in [(None, None), (7, 0.3)]:
        got = find_matches(delta, start_c, K, max_matches=mm, max_cost=mc, segment=segment)
        assert got == ref_matches(delta, start_c, K, mm, mc, segment)
        assert all(segment[m.start] == segment[m.end] for m in got)
    assert len(find_matches(delta, start_c, K, segment=segment)) > len(find_matches(delta, start_c, K))


def test_find_matches_exclusion_and_edges():
    delta = np.full(100, np.inf)
    delta[50] = 1.0      # best: start 40, excludes [min(40, 45), 55] = [40, 55] for K = 10
    delta[56] = 2.0      # just outside: kept
    delta[41] = 0.5 + 1  # inside [a, ℓ]: dropped
    delta[55] = 1.5      # inside ℓ + K//2: dropped
    start = np.where(np.isfinite(delta), np.arange(100) - 3, -1)
    start[50] = 40
    got = find_matches(delta, start, 10)
    assert got == [Match(40, 50, 1.0), Match(53, 56, 2.0)]
    assert got[0].length == 11
    assert find_matches(np.full(10, np.inf), np.full(10, -1), 4) == []
    assert find_matches(delta, start, 10, max_matches=0) == []
    assert find_matches(delta, start, 10, max_cost=0.9) == []


# ---------------------------------------------------------------------------------------------
# NaN handling
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["thesis", "classic"])
def test_nan_cost_is_infinite_cost(name):
    """A NaN local cost behaves exactly like +inf (librosa accepts inf, refuses NaN)."""
    rng = np.random.default_rng(10)
    steps = STEP_SETS[name]
    C = rng.random((20, 300))
    C[rng.random(C.shape) < 0.05] = np.nan
    D, S = librosa_subseq(np.where(np.isnan(C), np.inf, C), steps)
    delta, start = subsequence_dtw(C=C, step_sizes_sigma=steps, normalize=False)
    fin = np.isfinite(D[-1])
    np.testing.assert_array_equal(np.isfinite(delta), fin)
    assert np.all(np.isposinf(delta[~fin])) and (~fin).sum() > 0  # +inf, never NaN
    np.testing.assert_allclose(delta[fin], D[-1][fin], rtol=rtol_sum(*C.shape), atol=0)
    np.testing.assert_array_equal(start, ref_dp(C, steps)[1][-1])
    with pytest.raises(Exception):
        librosa.sequence.dtw(C=C, subseq=True, step_sizes_sigma=steps)
    # a one-frame query: Δ is the cost row itself, with NaN reported as +inf
    row = C[:1]
    d1, s1 = subsequence_dtw(C=row, step_sizes_sigma=steps)
    assert np.isnan(row).any()
    np.testing.assert_array_equal(np.isposinf(d1), np.isnan(row[0]))
    np.testing.assert_array_equal(s1, np.where(np.isnan(row[0]), -1, np.arange(row.shape[1])))
    d1, s1 = subsequence_dtw(np.array([[0.0, np.nan]]), np.array([[0.0, 1.0], [1.0, 1.0]]))
    assert np.all(np.isposinf(d1)) and np.all(s1 == -1)


def test_nan_database_frame():
    """Classic steps visit every database frame, so no match spans a NaN frame; the thesis
    steps (1,2),(1,3) may jump over one."""
    rng = np.random.default_rng(11)
    Q, Y, truth = planted_database(rng)
    a, b = truth[0]
    j = (a + b) // 2
    Y = Y.copy()
    Y[j, 3] = np.nan
    for name in ["thesis", "classic"]:
        delta, start = subsequence_dtw(Q, Y, step_sizes_sigma=name)
        assert delta[j] == np.inf and start[j] == -1
        assert not np.isnan(delta).any()
        spans = np.isfinite(delta) & (start < j) & (np.arange(len(Y)) > j)
        if name == "classic":
            assert not spans.any()
        else:
            assert spans.any()
            m = find_matches(delta, start, Q.shape[0], max_matches=4)
            assert any(abs(x.start - a) <= 2 and abs(x.end - b) <= 2 for x in m)


def test_nan_query_frame():
    rng = np.random.default_rng(12)
    Y = random_walk(rng, 500, 3)
    X = Y[100:150].copy()
    X0 = X.copy()
    X0[0, 1] = np.nan  # the first query frame is on every path
    d0, s0 = subsequence_dtw(X0, Y)
    assert np.all(np.isposinf(d0)) and np.all(s0 == -1)
    Xi = X.copy()
    Xi[20] = np.nan  # an interior frame: (2,1) and (3,1) steps can skip it
    di, si = subsequence_dtw(Xi, Y)
    e = int(np.argmin(di))
    assert np.isfinite(di[e]) and abs(e - 149) <= 1 and abs(si[e] - 100) <= 1
    dc, sc = subsequence_dtw(Xi, Y, step_sizes_sigma="classic")
    assert np.all(np.isinf(dc))
    assert dtw(Xi, Y[100:150], step_sizes_sigma="classic") == np.inf
    with pytest.raises(ValueError, match="no admissible warping path"):
        dtw(Xi, Y[100:150], step_sizes_sigma="classic", backtrack=True)
    assert find_matches(dc, sc, 50) == []


# ---------------------------------------------------------------------------------------------
# argument checking
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(step_sizes_sigma=[[0, 0], [1, 1]]), r"\(0, 0\)"),
        (dict(step_sizes_sigma=[[1, -1]]), "non-negative"),
        (dict(step_sizes_sigma=[1, 1]), "shape"),
        (dict(step_sizes_sigma=[[1.5, 1]]), "integers"),
        (dict(step_sizes_sigma="diagonal"), "unknown name"),
        (dict(weights_add=[0, 0]), "weights_add"),
        (dict(weights_mul=[1, 1, 1, 1, np.nan]), "NaN"),
    ],
)
def test_bad_arguments(kwargs, msg):
    X = np.zeros((5, 2))
    with pytest.raises(ValueError, match=msg):
        subsequence_dtw(X, X, **kwargs)


def test_bad_inputs():
    X = np.zeros((5, 2))
    with pytest.raises(ValueError, match="not both"):
        subsequence_dtw(X, X, C=np.zeros((5, 5)))
    with pytest.raises(ValueError, match="feature dimensions"):
        subsequence_dtw(X, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="both"):
        dtw(X)
    with pytest.raises(ValueError, match="feature dimension"):
        SubsequenceDTW(X).update(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="update_cost"):
        SubsequenceDTW(5).update(X)
    with pytest.raises(ValueError, match="differ in length"):
        find_matches(np.zeros(4), np.zeros(3), 2)
    with pytest.raises(ValueError, match="dimension 0"):
        subsequence_dtw(np.zeros((5, 0)), np.zeros((7, 0)))
