"""Numba kernels of the reconstruction room against plain-Python twins (random and real inputs)."""
from __future__ import annotations

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.datasets import bundled
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.reconstruction import _reconstruction_kernels as K


def lng_step_twin(prev_idx, prev_len, prev_cost, cur_idx, cur_dist, clip_of, p):
    """The lazy neighbourhood graph step written plainly: every allowed edge, best (longest, cheapest) kept."""
    length, cost, parent = [], [], []
    for k, n in enumerate(cur_idx):
        cands = [(int(prev_len[j]), -float(prev_cost[j]), -j) for j, m in enumerate(prev_idx)
                 if m >= 0 and n >= 0 and p.min_step <= n - m <= p.max_step and clip_of[n] == clip_of[m]]
        if not cands:
            length.append(1)
            cost.append(float(cur_dist[k]))
            parent.append(-1)
            continue
        L, negc, negj = max(cands)
        length.append(min(L + 1, p.max_len))
        cost.append(float(cur_dist[k]) + p.decay * -negc)
        parent.append(-negj)
    return np.array(length), np.array(cost), np.array(parent)


def test_lng_step_matches_twin_random():
    rng = np.random.default_rng(3)
    clip_of = np.repeat(np.arange(5), 40)
    p = K.LngParams(1, 2, 12, 0.8)
    for _ in range(50):
        prev = rng.integers(0, 200, 16)
        cur = np.clip(prev[rng.permutation(16)] + rng.integers(-1, 4, 16), 0, 199)
        pl = rng.integers(1, 12, 16)
        pc = np.round(rng.uniform(0, 2, 16), 1)  # ties in cost happen: the twin breaks them like the kernel
        d = rng.uniform(0, 1, 16)
        got = K.lng_step(prev.astype(np.int64), pl.astype(np.int64), pc, cur.astype(np.int64), d, clip_of, p)
        want = lng_step_twin(prev, pl, pc, cur, d, clip_of, p)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_allclose(got[1], want[1])
        # the chosen parent is one of the equally good ones
        for k in range(16):
            if want[2][k] >= 0:
                j = got[2][k]
                assert pl[j] == pl[want[2][k]] and pc[j] == pc[want[2][k]]


def test_lng_paths_grow_on_a_contiguous_query_and_stop_at_clip_ends():
    clip_of = np.repeat([0, 1], 50).astype(np.int64)
    p = K.LngParams(1, 2, 100, 1.0)
    idx, L, c = np.array([40], np.int64), np.array([1], np.int64), np.array([0.0])
    for t in range(9):  # frames 42, 44, … step 2: allowed, inside clip 0
        idx2 = idx + 2
        L, c, par = K.lng_step(idx, L, c, idx2, np.array([0.5]), clip_of, p)
        idx = idx2
        if idx[0] >= 50:  # crossed into clip 1: the path restarts
            assert L[0] == 1 and par[0] == -1
            break
        assert L[0] == t + 2
    assert idx[0] >= 50


@pytest.fixture(scope="module")
def kick():
    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    return read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), sk)


def _args(sk):
    return sk.parents, sk.offsets, sk.rest_rotations, sk.dof_ptr, sk.dof_kind, sk.dof_axis, sk.dof_channel


def test_fk_axes_equals_skeleton_fk(kick):
    sk = kick.skeleton
    Q, P = kick.forward_kinematics()
    rng = np.random.default_rng(0)
    for ch in list(kick.channels[::40]) + [rng.normal(0, 1, sk.n_channels)]:
        q, p, axis, pivot = K.fk_axes(np.ascontiguousarray(ch), *_args(sk))
        Qr, Pr = sk.forward_kinematics(ch[None])
        np.testing.assert_allclose(p, Pr[0], atol=1e-12)
        np.testing.assert_allclose(np.abs(np.sum(q * Qr[0], -1)), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, atol=1e-12)


def _numeric_normal(sk, ch, pts_fn, res, w):
    """JᵀWJ, JᵀWr by central differences of the point function."""
    eps = 1e-6
    J = np.zeros(res.shape + (sk.n_channels,))
    for c in range(sk.n_channels):
        a, b = ch.copy(), ch.copy()
        a[c] += eps
        b[c] -= eps
        J[..., c] = (pts_fn(a) - pts_fn(b)) / (2 * eps)
    return np.einsum("m,mic,mid->cd", w, J, J), np.einsum("m,mic,mi->c", w, J, res)


def test_accumulate_normal_equals_finite_differences(kick):
    """Analytic Jacobian columns a×(x−o), a (points) and a×v (directions) against numerical ones."""
    sk = kick.skeleton
    B = sk.n_bones
    anc = np.zeros((B, B), bool)
    for b in range(B):
        a = b
        while a >= 0:
            anc[a, b] = True
            a = sk.parents[a]
    mask = np.ascontiguousarray(anc[sk.dof_bone])
    rng = np.random.default_rng(1)
    ch = kick.channels[60].copy()
    q, p, axis, pivot = K.fk_axes(ch, *_args(sk))
    res = rng.normal(size=(B, 3))
    w = rng.uniform(0.5, 2.0, B)
    H = np.zeros((sk.n_channels,) * 2)
    g = np.zeros(sk.n_channels)
    K.accumulate_normal(H, g, p, res, w, mask, axis, pivot, sk.dof_kind, sk.dof_channel, False)
    Hn, gn = _numeric_normal(sk, ch, lambda c: sk.forward_kinematics(c[None])[1][0], res, w)
    np.testing.assert_allclose(H, Hn, atol=1e-5 * np.abs(Hn).max())
    np.testing.assert_allclose(g, gn, atol=1e-5 * np.abs(gn).max())
    # directions: a fixed vector u in each bone frame, v = R_b u
    u = rng.normal(size=(B, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = rot.rotate(q, u)
    H = np.zeros((sk.n_channels,) * 2)
    g = np.zeros(sk.n_channels)
    K.accumulate_normal(H, g, v, res, w, mask, axis, pivot, sk.dof_kind, sk.dof_channel, True)
    Hn, gn = _numeric_normal(sk, ch, lambda c: rot.rotate(sk.forward_kinematics(c[None])[0][0], u), res, w)
    np.testing.assert_allclose(H, Hn, atol=1e-5 * np.abs(Hn).max())
    np.testing.assert_allclose(g, gn, atol=1e-5 * np.abs(gn).max())
