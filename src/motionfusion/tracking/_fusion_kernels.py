"""Numba kernels of the fusion tracker: forward kinematics with the world axis and pivot of every DOF.

The plain-Python twin is :meth:`motionfusion.body.model.BodyModel._frame` (same quantities, built
with :mod:`motionfusion.rotations`); ``tests/tracking/test_fusion_kernels.py`` compares them on
random and real poses.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class ChainParams(NamedTuple):
    """The kinematic chain as flat arrays (from a :class:`~motionfusion.skeleton.Skeleton`)."""

    parents: np.ndarray  # (B,) int64
    offsets: np.ndarray  # (B, 3)
    rest_q: np.ndarray  # (B, 4)
    dof_ptr: np.ndarray  # (B+1,) int64
    dof_kind: np.ndarray  # (D,) int64, 0 = revolving, 1 = prismatic
    dof_axis: np.ndarray  # (D, 3)
    dof_channel: np.ndarray  # (D,) int64


def chain_params(skeleton) -> ChainParams:
    return ChainParams(np.ascontiguousarray(skeleton.parents, dtype=np.int64),
                       np.ascontiguousarray(skeleton.offsets, dtype=float),
                       np.ascontiguousarray(skeleton.rest_rotations, dtype=float),
                       np.ascontiguousarray(skeleton.dof_ptr, dtype=np.int64),
                       np.ascontiguousarray(skeleton.dof_kind, dtype=np.int64),
                       np.ascontiguousarray(skeleton.dof_axis, dtype=float),
                       np.ascontiguousarray(skeleton.dof_channel, dtype=np.int64))


@numba.njit(cache=True, inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@numba.njit(cache=True, inline="always")
def _qrot(w, x, y, z, vx, vy, vz):
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


@numba.njit(cache=True)
def _fk_axes(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel):
    B = parents.shape[0]
    D = dof_kind.shape[0]
    Q = np.empty((B, 4))
    P = np.empty((B, 3))
    A = np.empty((D, 3))
    O = np.empty((D, 3))
    for b in range(B):
        pb = parents[b]
        if pb < 0:
            pw, px, py, pz = 1.0, 0.0, 0.0, 0.0
            ox, oy, oz = 0.0, 0.0, 0.0
        else:
            pw, px, py, pz = Q[pb, 0], Q[pb, 1], Q[pb, 2], Q[pb, 3]
            ox, oy, oz = P[pb, 0], P[pb, 1], P[pb, 2]
        # joint position: parent position + parent rotation (offset + translations in the rest frame)
        rw, rx, ry, rz = rest_q[b, 0], rest_q[b, 1], rest_q[b, 2], rest_q[b, 3]
        lw, lx, ly, lz = rw, rx, ry, rz  # local rotation so far
        tx, ty, tz = offsets[b, 0], offsets[b, 1], offsets[b, 2]
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            if dof_kind[k] == 1:
                v = ch[dof_channel[k]]
                a0, a1, a2 = _qrot(lw, lx, ly, lz, dof_axis[k, 0] * v, dof_axis[k, 1] * v, dof_axis[k, 2] * v)
                tx += a0
                ty += a1
                tz += a2
        wx, wy, wz = _qrot(pw, px, py, pz, tx, ty, tz)
        P[b, 0] = ox + wx
        P[b, 1] = oy + wy
        P[b, 2] = oz + wz
        cw, cx, cy, cz = _qmul(pw, px, py, pz, rw, rx, ry, rz)
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            a0, a1, a2 = _qrot(cw, cx, cy, cz, dof_axis[k, 0], dof_axis[k, 1], dof_axis[k, 2])
            A[k, 0] = a0
            A[k, 1] = a1
            A[k, 2] = a2
            if dof_kind[k] == 0:
                v = ch[dof_channel[k]]
                c = np.cos(0.5 * v)
                s = np.sin(0.5 * v)
                cw, cx, cy, cz = _qmul(cw, cx, cy, cz, c, s * dof_axis[k, 0], s * dof_axis[k, 1], s * dof_axis[k, 2])
        Q[b, 0] = cw
        Q[b, 1] = cx
        Q[b, 2] = cy
        Q[b, 3] = cz
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            O[k, 0] = P[b, 0]
            O[k, 1] = P[b, 1]
            O[k, 2] = P[b, 2]
    return Q, P, A, O


def fk_axes(channels, prm: ChainParams):
    """World rotation (B, 4) and joint position (B, 3) of every bone, world axis (D, 3) and pivot (D, 3)
    of every DOF, for one pose ``channels`` (C,)."""
    return _fk_axes(np.ascontiguousarray(channels, dtype=float), *prm)


@numba.njit(cache=True)
def _skin_points(rest, idx, skin_index, skin_weight, R, t):
    S = idx.shape[0]
    K = skin_index.shape[1]
    out = np.zeros((S, 3))
    for s in range(S):
        p = idx[s]
        x, y, z = rest[p, 0], rest[p, 1], rest[p, 2]
        for j in range(K):
            w = skin_weight[p, j]
            if w == 0.0:
                continue
            b = skin_index[p, j]
            out[s, 0] += w * (R[b, 0, 0] * x + R[b, 0, 1] * y + R[b, 0, 2] * z + t[b, 0])
            out[s, 1] += w * (R[b, 1, 0] * x + R[b, 1, 1] * y + R[b, 1, 2] * z + t[b, 1])
            out[s, 2] += w * (R[b, 2, 0] * x + R[b, 2, 1] * y + R[b, 2, 2] * z + t[b, 2])
    return out


@numba.njit(cache=True)
def _jacobian_points(rest, idx, skin_index, skin_weight, R, t, A, O, dofs, dof_bone, dof_kind, desc):
    S = idx.shape[0]
    K = skin_index.shape[1]
    M = dofs.shape[0]
    J = np.zeros((S, 3, M))
    for s in range(S):
        p = idx[s]
        x, y, z = rest[p, 0], rest[p, 1], rest[p, 2]
        for j in range(K):
            w = skin_weight[p, j]
            if w == 0.0:
                continue
            b = skin_index[p, j]
            ux = R[b, 0, 0] * x + R[b, 0, 1] * y + R[b, 0, 2] * z + t[b, 0]
            uy = R[b, 1, 0] * x + R[b, 1, 1] * y + R[b, 1, 2] * z + t[b, 1]
            uz = R[b, 2, 0] * x + R[b, 2, 1] * y + R[b, 2, 2] * z + t[b, 2]
            for m in range(M):
                k = dofs[m]
                if desc[dof_bone[k], b] == 0.0:
                    continue
                ax, ay, az = A[k, 0], A[k, 1], A[k, 2]
                if dof_kind[k] == 0:
                    dx, dy, dz = ux - O[k, 0], uy - O[k, 1], uz - O[k, 2]
                    J[s, 0, m] += w * (ay * dz - az * dy)
                    J[s, 1, m] += w * (az * dx - ax * dz)
                    J[s, 2, m] += w * (ax * dy - ay * dx)
                else:
                    J[s, 0, m] += w * ax
                    J[s, 1, m] += w * ay
                    J[s, 2, m] += w * az
    return J


def skin_points(rest, idx, skin_index, skin_weight, R, t) -> np.ndarray:
    """Skinned positions (S, 3) of the rest vertices ``rest[idx]`` under bone transforms R (B,3,3), t (B,3)."""
    return _skin_points(rest, np.ascontiguousarray(idx, dtype=np.int64), skin_index, skin_weight, R, t)


def jacobian_points(rest, idx, skin_index, skin_weight, R, t, A, O, dofs, dof_bone, dof_kind, desc) -> np.ndarray:
    """∂v/∂χ (S, 3, k) of skinned vertices w.r.t. DOFs ``dofs``: Σ_b w_b (a_k × (u_b − o_k)) for revolving,
    Σ_b w_b a_k for prismatic DOFs, over the vertex's bones b below DOF k's bone (eq. 5.14)."""
    return _jacobian_points(rest, np.ascontiguousarray(idx, dtype=np.int64), skin_index, skin_weight, R, t, A, O,
                            np.ascontiguousarray(dofs, dtype=np.int64), dof_bone, dof_kind, desc)
