"""The shared numba quaternion / FK helpers (``motionfusion._quat_kernels``) against plain-Python twins
written with :mod:`motionfusion.rotations`, on random inputs and bundled HDM05 motions.

The helpers are ``inline="always"``: they are exercised the way the rooms' kernels use them,
inlined into small njit loops over arrays.
"""
from __future__ import annotations

import numba
import numpy as np
from motionfusion import _quat_kernels as QK
from motionfusion import rotations as rot
from motionfusion.datasets import bundled_clips
from motionfusion.io.formats import load_clip

rng = np.random.default_rng(11)
N = 500
# products and rotations of unit quaternions: a few ulps of the unit scale
TOL = 1e-14
#: the same for vectors of length up to ~20 (v ~ 5·N(0, 1))
TOL_V = TOL * 50


def unit_quats(n):
    return rot.normalize(rng.normal(size=(n, 4)))


@numba.njit
def _apply_all(a, b, raw, v, axis, angle, rv, R, t):
    """Every helper over arrays: a ∘ b, ā, raw/|raw|, a[v], (axis, angle), exp(rv), R(a),
    R_i v, R_i v + t_i, axis × v."""
    n = a.shape[0]
    mul, conj, unit, aa, ex = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    rot_v = np.empty((n, 3))
    mat = np.empty((n, 3, 3))
    mat_v, rig, cr = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        aw, ax, ay, az = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
        mul[i, 0], mul[i, 1], mul[i, 2], mul[i, 3] = QK.qmul(aw, ax, ay, az, b[i, 0], b[i, 1], b[i, 2], b[i, 3])
        conj[i, 0], conj[i, 1], conj[i, 2], conj[i, 3] = QK.qconj(aw, ax, ay, az)
        unit[i, 0], unit[i, 1], unit[i, 2], unit[i, 3] = QK.qnormalize(raw[i, 0], raw[i, 1], raw[i, 2], raw[i, 3])
        rot_v[i, 0], rot_v[i, 1], rot_v[i, 2] = QK.qrot(aw, ax, ay, az, v[i, 0], v[i, 1], v[i, 2])
        aa[i, 0], aa[i, 1], aa[i, 2], aa[i, 3] = QK.qaxis_angle(axis[i, 0], axis[i, 1], axis[i, 2], angle[i])
        ex[i, 0], ex[i, 1], ex[i, 2], ex[i, 3] = QK.qexp(rv[i, 0], rv[i, 1], rv[i, 2])
        m = QK.qmatrix(aw, ax, ay, az)
        for j in range(9):
            mat[i, j // 3, j % 3] = m[j]
        mat_v[i, 0], mat_v[i, 1], mat_v[i, 2] = QK.mat_apply(R, i, v[i, 0], v[i, 1], v[i, 2])
        rig[i, 0], rig[i, 1], rig[i, 2] = QK.rigid_apply(R, t, i, v[i, 0], v[i, 1], v[i, 2])
        cr[i, 0], cr[i, 1], cr[i, 2] = QK.cross(axis[i, 0], axis[i, 1], axis[i, 2], v[i, 0], v[i, 1], v[i, 2])
    return mul, conj, unit, rot_v, aa, ex, mat, mat_v, rig, cr


def _inputs():
    a, b = unit_quats(N), unit_quats(N)
    raw = rng.normal(size=(N, 4)) * rng.uniform(1e-3, 1e3, (N, 1))
    v = rng.normal(size=(N, 3)) * 5.0
    axis = rng.normal(size=(N, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(-2 * np.pi, 2 * np.pi, N)
    # rotation vectors on both sides of the series switch (|r| = 0.01 rad), down to 1e-9 rad
    mag = np.concatenate([10 ** rng.uniform(-9, -2, N // 2), rng.uniform(0.01, 3.0, N - N // 2)])
    R = rot.to_matrix(unit_quats(N))
    return a, b, raw, v, axis, angle, axis * mag[:, None], R, rng.normal(size=(N, 3))


def test_product_conjugate_and_normalize_equal_rotations():
    a, b, raw, *rest = _inputs()
    mul, conj, unit, *_ = _apply_all(a, b, raw, *rest)
    np.testing.assert_allclose(mul, rot.multiply(a, b), rtol=0, atol=TOL)
    np.testing.assert_array_equal(conj, rot.conjugate(a))
    # q ∘ q̄ is the identity: the conjugate is the inverse
    np.testing.assert_allclose(_apply_all(a, conj, raw, *rest)[0], rot.identity(N), rtol=0, atol=TOL)
    np.testing.assert_allclose(unit, rot.normalize(raw), rtol=0, atol=TOL)


def test_rotate_and_matrix_equal_rotations():
    a, b, raw, v, *rest = _inputs()
    got, _, _, mat = _apply_all(a, b, raw, v, *rest)[3:7]
    np.testing.assert_allclose(got, rot.rotate(a, v), rtol=0, atol=TOL_V)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), np.linalg.norm(v, axis=1), rtol=1e-14)
    np.testing.assert_allclose(mat, rot.to_matrix(a), rtol=0, atol=TOL)


def test_rigid_transforms_and_cross_equal_numpy():
    a, b, raw, v, axis, angle, rv, R, t = _inputs()
    Rv, rig, cr = _apply_all(a, b, raw, v, axis, angle, rv, R, t)[7:]
    np.testing.assert_allclose(Rv, np.einsum("nij,nj->ni", R, v), rtol=0, atol=TOL_V)
    np.testing.assert_allclose(rig, np.einsum("nij,nj->ni", R, v) + t, rtol=0, atol=TOL_V)
    np.testing.assert_allclose(cr, np.cross(axis, v), rtol=0, atol=TOL_V)


def test_axis_angle_and_rotation_vector_equal_rotations():
    a, b, raw, v, axis, angle, rv, R, t = _inputs()
    aa, ex = _apply_all(a, b, raw, v, axis, angle, rv, R, t)[4:6]
    np.testing.assert_allclose(aa, rot.from_axis_angle(axis, angle), rtol=0, atol=TOL)
    np.testing.assert_allclose(ex, rot.from_rotvec(rv), rtol=0, atol=TOL)
    np.testing.assert_allclose(np.linalg.norm(ex, axis=1), 1.0, atol=TOL)


@numba.njit
def _skin_all(V, idx, w, R, t):
    out = np.empty((V.shape[0], 6))
    for p in range(V.shape[0]):
        out[p, 0], out[p, 1], out[p, 2] = QK.skin_point(V, p, idx, w, R, t, True)
        out[p, 3], out[p, 4], out[p, 5] = QK.skin_point(V, p, idx, w, R, t, False)
    return out


def test_skin_point_is_the_weighted_blend_of_the_bone_transforms():
    B, K = 12, 4
    V = rng.normal(size=(N, 3))
    idx = rng.integers(0, B, (N, K))
    w = rng.random((N, K))
    w[rng.random((N, K)) < 0.3] = 0.0  # skipped, and a vertex may have no weight at all
    R, t = rot.to_matrix(unit_quats(B)), rng.normal(size=(B, 3))
    got = _skin_all(V, idx, w, R, t)
    moved = np.einsum("nkij,nj->nki", R[idx], V)
    np.testing.assert_allclose(got[:, :3], np.einsum("nk,nki->ni", w, moved + t[idx]), rtol=0, atol=TOL_V)
    np.testing.assert_allclose(got[:, 3:], np.einsum("nk,nki->ni", w, moved), rtol=0, atol=TOL_V)


# ----------------------------------------------------------------------------- forward kinematics
def fk_twin(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel):
    """Plain-Python twin of ``fk_axes``: a bone's joint is P[parent] + Q[parent][r_b], its rotation
    Q[parent] ∘ q_b ∘ (its DOFs in order); the axis and pivot of a DOF are taken before it acts."""
    B, D = len(parents), len(dof_kind)
    Q, P = np.zeros((B, 4)), np.zeros((B, 3))
    A, O = np.zeros((D, 3)), np.zeros((D, 3))
    for b in range(B):
        qp, pp = (Q[parents[b]], P[parents[b]]) if parents[b] >= 0 else (rot.identity(), np.zeros(3))
        p = pp + rot.rotate(qp, offsets[b])
        q = rot.multiply(qp, rest_q[b])
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            x = ch[dof_channel[k]]
            A[k], O[k] = rot.rotate(q, dof_axis[k]), p
            if dof_kind[k] == 0:
                q = rot.multiply(q, rot.from_axis_angle(dof_axis[k], x))
            else:
                p = p + x * A[k]
        Q[b], P[b] = q, p
    return Q, P, A, O


def random_chain(B=14):
    """Random tree with rest rotations; DOFs of random kinds in random order (translations after
    rotations and below the root too), channels shared by no two DOFs, in shuffled order."""
    parents = np.array([-1] + [int(rng.integers(0, b)) for b in range(1, B)], np.int64)
    kinds, axes, ptr = [], [], [0]
    for _ in range(B):
        n = int(rng.integers(0, 5))
        kinds += [int(k) for k in rng.random(n) < 0.3]
        a = rng.normal(size=(n, 3))
        axes += list(a / np.linalg.norm(a, axis=1, keepdims=True))
        ptr.append(len(kinds))
    D = len(kinds)
    return (parents, rng.normal(size=(B, 3)) * 0.3, unit_quats(B), np.array(ptr, np.int64),
            np.array(kinds, np.int64), np.array(axes).reshape(D, 3), rng.permutation(D).astype(np.int64))


def _compare(ch, chain):
    got = QK.fk_axes(np.ascontiguousarray(ch), *chain)
    want = fk_twin(ch, *chain)
    scale = 1.0 + np.abs(want[1]).max()
    for g, w, tol in zip(got, want, (TOL * 10, TOL * 10 * scale, TOL * 10, TOL * 10 * scale)):
        np.testing.assert_allclose(g, w, rtol=0, atol=tol)
    return got


def test_fk_axes_equals_twin_on_random_chains():
    for _ in range(5):
        chain = random_chain()
        for _ in range(4):
            _compare(rng.normal(size=len(chain[4])) * 2.0, chain)


def test_fk_axes_equals_twin_on_real_motions():
    """Three actors' skeletons (their own bone lengths and DOF axes) and motions."""
    for row in bundled_clips()[:3]:
        m = load_clip(row)
        sk = m.skeleton
        chain = (sk.parents, sk.offsets, sk.rest_rotations, sk.dof_ptr, sk.dof_kind, sk.dof_axis, sk.dof_channel)
        for ch in m.channels[::60]:
            _compare(ch, chain)


def test_axes_and_pivots_give_the_derivative_of_the_joint_positions():
    """a × (p_b − o) per radian, a per metre (the Jacobian the trackers build from A and O) equals
    central differences of P, for every DOF and every bone at or below it."""
    chain = random_chain(B=10)
    parents, dof_ptr, dof_kind, dof_channel = chain[0], chain[3], chain[4], chain[6]
    ch = rng.normal(size=len(dof_kind))
    _, P, A, O = QK.fk_axes(ch, *chain)
    bone_of = np.repeat(np.arange(len(parents)), np.diff(dof_ptr))
    eps = 1e-6
    for k in range(len(dof_kind)):
        d = np.zeros_like(ch)
        d[dof_channel[k]] = eps
        fd = (QK.fk_axes(ch + d, *chain)[1] - QK.fk_axes(ch - d, *chain)[1]) / (2 * eps)
        for b in range(len(parents)):
            a = b
            while a >= 0 and a != bone_of[k]:
                a = parents[a]
            if a < 0:
                want = np.zeros(3)  # k is not on b's path to the root
            elif dof_kind[k] == 0:
                # all that follows DOF k (later translations of its bone included) turns about a at o
                want = np.cross(A[k], P[b] - O[k])
            else:
                want = A[k]
            np.testing.assert_allclose(fd[b], want, atol=1e-7)
