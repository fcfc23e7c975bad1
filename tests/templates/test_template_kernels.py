"""The masked local cost (eq. 4.11) and the segmentation DP against plain-Python twins."""
import math

import numpy as np
import pytest

from motionfusion.templates.costs import MaskedCost, masked_cost_matrix, segment_dp


def masked_cost_py(X, M, Y):
    """Plain-Python eq. (4.11): c(k, ℓ) = sqrt(Σ_i M(k,i)(X(k,i) − Y(ℓ,i))² / m(k)), 0 if m(k) = 0."""
    K, f = len(X), len(X[0])
    out = [[0.0] * len(Y) for _ in range(K)]
    for k in range(K):
        m = sum(M[k])
        for ell in range(len(Y)):
            if m == 0:
                out[k][ell] = 0.0
                continue
            s = 0.0
            for i in range(f):
                if M[k][i] != 0:
                    s += M[k][i] * (X[k][i] - Y[ell][i]) ** 2
            out[k][ell] = math.sqrt(s / m)
    return np.array(out)


def segment_dp_py(delta, start, lam, beta=0.0):
    """Plain-Python twin of _template_kernels.segment_dp (same recursion, same tie rule: strict <)."""
    C, L = delta.shape
    best = [0.0] + [0.0] * L
    arg = [-1] * (L + 1)
    for ell in range(L):
        v, a_best = best[ell] + lam, -1
        for c in range(C):
            a = int(start[c, ell])
            if a >= 0 and delta[c, ell] < math.inf:
                cand = best[a] + (ell - a + 1) * delta[c, ell] + beta
                if cand < v:
                    v, a_best = cand, c
        best[ell + 1], arg[ell + 1] = v, a_best
    rows, ell = [], L
    while ell > 0:
        c = arg[ell]
        if c < 0:
            ell -= 1
            continue
        a = int(start[c, ell - 1])
        rows.append((c, a, ell))
        ell = a
    return rows[::-1], best[L]


def test_masked_cost_equals_twin_on_random_inputs():
    rng = np.random.default_rng(3)
    for K, L, f in [(7, 11, 3), (20, 5, 9), (1, 1, 1)]:
        X = rng.uniform(-1, 1, (K, f))
        Y = rng.uniform(-1, 1, (L, f))
        M = (rng.random((K, f)) < 0.7).astype(float)
        M[rng.random((K, f)) < 0.2] = 5.0  # weighted entries
        if K > 1:
            M[0] = 0.0  # a fully masked template frame costs 0
        np.testing.assert_allclose(masked_cost_matrix(X, M, Y), masked_cost_py(X.tolist(), M.tolist(), Y.tolist()),
                                   rtol=1e-12, atol=1e-14)
    # with an all-ones mask the cost is the RMS difference ‖x − y‖ / √f
    X, Y = rng.standard_normal((4, 6)), rng.standard_normal((3, 6))
    from scipy.spatial.distance import cdist

    np.testing.assert_allclose(masked_cost_matrix(X, np.ones_like(X), Y), cdist(X, Y) / np.sqrt(6), rtol=1e-12)


def test_masked_cost_nan_only_counts_where_weighted():
    X = np.zeros((2, 3))
    M = np.array([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    Y = np.array([[1.0, np.nan, 1.0]])
    C = masked_cost_matrix(X, M, Y)
    assert C[0, 0] == pytest.approx(1.0)  # the NaN feature is masked out in template frame 0
    assert np.isnan(C[1, 0])  # … but not in frame 1 (the DTW treats NaN as +∞)
    with pytest.raises(ValueError, match=">= 0"):
        masked_cost_matrix(X, -M, Y)


def _real_features(name):
    from motionfusion.datasets import bundled_clips
    from motionfusion.templates.data import clip_features, load_clip_motion

    row = next(r for r in bundled_clips() if r["file"].endswith(name))
    return clip_features(load_clip_motion(row))[0]


def test_masked_cost_equals_twin_on_real_template():
    from motionfusion.templates.model import learn_template, weighted_mask

    A = _real_features("HDM_bd_squat1Reps_001_120.amc.gz")
    B = _real_features("HDM_bk_squat1Reps_013_120.amc.gz")
    F = _real_features("HDM_tr_kickLFront1Reps_025_120.amc.gz")
    t = learn_template("squat", [A, B])
    M = weighted_mask(t.mask(strategy="quantile"), [8])
    assert set(np.unique(M)) == {0.0, 1.0, 5.0}
    Y = F[:40]
    expect = masked_cost_py(t.average.tolist(), M.tolist(), Y.tolist())
    np.testing.assert_allclose(masked_cost_matrix(t.average, M, Y), expect, rtol=1e-12, atol=1e-14)
    mc = MaskedCost(t.average, M)
    np.testing.assert_allclose(mc.matrix(F, 10, 40), expect[:, 10:], rtol=1e-12, atol=1e-14)


def test_segment_dp_equals_twin_and_brute_force():
    rng = np.random.default_rng(5)
    for trial in range(20):
        C, L = 3, 14
        delta = rng.uniform(0.0, 1.0, (C, L))
        start = np.empty((C, L), dtype=np.int64)
        for c in range(C):
            for ell in range(L):
                start[c, ell] = rng.integers(0, ell + 1)
        delta[rng.random((C, L)) < 0.2] = np.inf
        start[~np.isfinite(delta)] = -1
        lam, beta = 0.6, (0.0 if trial % 2 else 0.3)
        rows = segment_dp(delta, start, lam, segment_cost=beta)
        twin, best = segment_dp_py(delta, start, lam, beta)
        assert [tuple(r) for r in rows.tolist()] == twin
        # the returned segmentation attains the optimum of the objective
        cov = sum(b - a for _, a, b in twin)
        obj = sum((b - a) * delta[c, b - 1] + beta for c, a, b in twin) + lam * (L - cov)
        assert obj == pytest.approx(best)
        # non-overlapping, in order
        assert all(r1[2] <= r2[1] for r1, r2 in zip(twin[:-1], twin[1:]))


def test_segment_dp_equals_twin_on_real_distance_functions():
    from motionfusion.templates.jobs import learn_templates
    from motionfusion.templates.search import default_unlabelled_cost, distance_functions

    names = {"squat": ("HDM_bd_squat1Reps_001_120.amc.gz", "HDM_bk_squat1Reps_013_120.amc.gz"),
             "kick": ("HDM_bd_kickLFront1Reps_001_120.amc.gz", "HDM_bk_kickLFront1Reps_007_120.amc.gz")}
    tset = learn_templates([(lab, _real_features(f), f) for lab, fs in names.items() for f in fs])
    Y = np.concatenate([_real_features("HDM_tr_kickLFront1Reps_025_120.amc.gz"),
                        _real_features("HDM_tr_squat1Reps_041_120.amc.gz")])
    D, S = distance_functions(Y, tset, decimate=2)
    lam = 2 * default_unlabelled_cost(tset)
    rows = segment_dp(D, S, lam, segment_cost=0.0)
    twin, _ = segment_dp_py(D, S, lam, 0.0)
    assert [tuple(r) for r in rows.tolist()] == twin and len(twin) >= 2


def test_masked_cost_matrix_refuses_another_feature_width():
    """``MaskedCost.matrix`` checks Y's width itself (the numba kernel would read past each row)."""
    import numpy as np
    import pytest

    from motionfusion.errors import ParameterError
    from motionfusion.templates.costs import MaskedCost

    mc = MaskedCost(np.zeros((4, 3)), np.ones((4, 3)))
    assert mc.matrix(np.zeros((5, 3))).shape == (4, 5)
    with pytest.raises(ParameterError, match=r"\(L, 3\)"):
        mc.matrix(np.zeros((5, 2)))
