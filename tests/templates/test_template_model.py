"""Template averaging (Müller & Röder 2006), variance templates and masks (Helten 2013, §4.5)."""
import numpy as np
import pytest

from motionfusion.templates.model import (align_to, average_template, learn_template, quantile_mask, warp_to,
                                          weighted_mask)


def _curve(t):
    """A smooth 3-feature sequence in [−1, 1] sampled at times t ∈ [0, 1]."""
    return np.stack([np.sin(2 * np.pi * t), np.cos(3 * np.pi * t) * 0.8, np.tanh(4 * (t - 0.5))], axis=1)


def _warped_copy(n, power):
    u = np.linspace(0, 1, n) ** power  # a monotone time warp of the unit interval
    return _curve(u)


def test_average_of_two_time_warped_copies_reproduces_the_sequence():
    A = _warped_copy(90, 1.4)
    B = _warped_copy(130, 0.7)
    X, V, W = average_template([A, B])
    assert W.shape == (2, X.shape[0], 3) and X.shape[0] in (90, 130)
    # every template frame lies on the original curve: distance to the densely sampled curve is
    # at the level of the sampling step of the coarser copy (≤ 1/90 in time ⇒ ≲ 0.1 in value at
    # the curve's steepest point, far less on average)
    ref = _curve(np.linspace(0, 1, 5000))
    d = np.min(np.linalg.norm(X[:, None, :] - ref[None], axis=2), axis=1)
    assert d.mean() < 0.02 and d.max() < 0.1
    # … and runs from the curve's start to its end
    np.testing.assert_allclose(X[0], ref[0], atol=0.05)
    np.testing.assert_allclose(X[-1], ref[-1], atol=0.05)
    # the two copies agree after warping: the variance is small everywhere
    assert V.max() < 0.01
    # a different sequence averaged in does not reproduce the curve (the check can fail)
    X2, V2, _ = average_template([A, -B])
    d2 = np.min(np.linalg.norm(X2[:, None, :] - ref[None], axis=2), axis=1)
    assert d2.mean() > 0.1 and V2.max() > 0.1


def test_warping_contracts_and_stretches():
    R = np.zeros((4, 1))
    X = np.arange(6.0)[:, None]
    path = np.array([[0, 0], [0, 1], [1, 2], [2, 3], [3, 4], [3, 5]])
    np.testing.assert_allclose(warp_to(X, path, 4)[:, 0], [0.5, 2.0, 3.0, 4.5])
    path2 = align_to(X, R, steps="classic")
    assert path2[0].tolist() == [0, 0] and path2[-1].tolist() == [3, 5]
    with pytest.raises(ValueError, match="cover every reference frame"):
        warp_to(X, np.array([[0, 0], [2, 5]]), 4)


def test_identical_examples_give_zero_variance_and_the_example():
    A = _warped_copy(60, 1.0)
    t = learn_template("c", [A, A, A])
    np.testing.assert_allclose(t.average, A, atol=1e-12)
    assert np.all(t.variance < 1e-20) and t.n_examples == 3 and t.example_lengths == [60, 60, 60]
    # Δ_C of an example to its template under the weighted thesis steps is 0, and a constant
    # offset δ in every feature costs at most δ (mask "none": c = δ on the diagonal path, and
    # the thesis weights along any path add up to K, so Δ_C is a mean local cost)
    from motionfusion.templates.classify import template_distance
    from motionfusion.templates.costs import MaskedCost

    mc = MaskedCost(t.average, t.mask(strategy="none"))
    assert template_distance(mc, A, steps="thesis") == pytest.approx(0.0, abs=1e-12)
    d = template_distance(mc, A + 0.1, steps="thesis")
    assert 0.09 < d <= 0.1 + 1e-12  # measured 0.0986; with unit step weights 0.062


def test_quantile_and_weighted_masks():
    rng = np.random.default_rng(0)
    V = rng.random((40, 5))
    M = quantile_mask(V, q=0.75)
    assert M.mean() == pytest.approx(0.75, abs=1 / 200 + 1e-9)  # eq. 4.10: 25 % most variant out
    assert V[M == 1].max() <= V[M == 0].min()
    W = weighted_mask(M, [4], weight=5.0)
    assert set(np.unique(W[:, 4])) <= {0.0, 5.0} and np.array_equal(W[:, :4], M[:, :4])
    assert np.array_equal(W[:, 4] > 0, M[:, 4] > 0)
    t = learn_template("c", [_warped_copy(50, 1.2), _warped_copy(70, 0.8), _warped_copy(60, 1.0) * 0.9])
    assert t.mask(strategy="none").min() == 1.0 and t.mask(strategy="quantile").mean() == pytest.approx(0.75, abs=0.02)
    with pytest.raises(ValueError, match="unknown mask"):
        t.mask(strategy="median")
    with pytest.raises(ValueError, match="NaN"):
        learn_template("c", [_warped_copy(50, 1.0), np.full((10, 3), np.nan)])
