"""Numba kernels of the shape fit: posed vertices and their Jacobians w.r.t. φ and the active DOFs
for a subset of vertices, and the per-vertex 3×3 accumulation of the normal equations.

Plain-Python twins are in ``tests/shape/test_shape_kernels.py``. The full-mesh Jacobians of
:class:`~motionfusion.body.BodyModel` are the reference (they are dense over all vertices and
all 96 channels, ~0.4 s per pose; these kernels touch only the vertices that have a
correspondence and only the DOFs being fitted, ~1 ms).
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class PosedJacobianParams(NamedTuple):
    """Inputs of :func:`posed_jacobian`.

    rest (P,3) shaped rest vertices M_φ; basis (P,3,R) Φ; skin_index/skin_weight (P,K);
    R (B,3,3), t (B,3) bone skinning transforms; G (B,3,R) ∂t_b/∂φ (the joints moving with φ);
    dof_bone (D,) int, dof_rot (D,) bool, dof_axis (D,3) world axes, dof_pivot (D,3) joint
    positions; desc (B,B) bool, desc[b, c] = bone c is b or below b; subset (n,) vertex indices.
    """

    rest: np.ndarray
    basis: np.ndarray
    skin_index: np.ndarray
    skin_weight: np.ndarray
    R: np.ndarray
    t: np.ndarray
    G: np.ndarray
    dof_bone: np.ndarray
    dof_rot: np.ndarray
    dof_axis: np.ndarray
    dof_pivot: np.ndarray
    desc: np.ndarray
    subset: np.ndarray


@numba.njit(cache=True)
def _posed_jacobian(rest, basis, skin_index, skin_weight, R, t, G, dof_bone, dof_rot, dof_axis, dof_pivot, desc,
                    subset):
    n = subset.shape[0]
    Rn = basis.shape[2]
    D = dof_bone.shape[0]
    K = skin_index.shape[1]
    X = np.zeros((n, 3))
    J = np.zeros((n, 3, Rn + D))
    U = np.empty(3)
    for s in range(n):
        p = subset[s]
        for k in range(K):
            w = skin_weight[p, k]
            if w == 0.0:
                continue
            c = skin_index[p, k]
            for i in range(3):
                U[i] = R[c, i, 0] * rest[p, 0] + R[c, i, 1] * rest[p, 1] + R[c, i, 2] * rest[p, 2] + t[c, i]
                X[s, i] += w * U[i]
            # shape: w R_c Φ_p + w G_c
            for r in range(Rn):
                for i in range(3):
                    J[s, i, r] += w * (R[c, i, 0] * basis[p, 0, r] + R[c, i, 1] * basis[p, 1, r]
                                       + R[c, i, 2] * basis[p, 2, r] + G[c, i, r])
            # pose: Σ over DOFs whose bone is c or above c
            for d in range(D):
                if not desc[dof_bone[d], c]:
                    continue
                if dof_rot[d]:
                    ax, ay, az = dof_axis[d, 0], dof_axis[d, 1], dof_axis[d, 2]
                    vx = U[0] - dof_pivot[d, 0]
                    vy = U[1] - dof_pivot[d, 1]
                    vz = U[2] - dof_pivot[d, 2]
                    J[s, 0, Rn + d] += w * (ay * vz - az * vy)
                    J[s, 1, Rn + d] += w * (az * vx - ax * vz)
                    J[s, 2, Rn + d] += w * (ax * vy - ay * vx)
                else:
                    for i in range(3):
                        J[s, i, Rn + d] += w * dof_axis[d, i]
    return X, J


def posed_jacobian(prm: PosedJacobianParams):
    """Posed positions X (n,3) of ``prm.subset`` and ∂X/∂(φ, active DOFs) (n,3,R+D)."""
    return _posed_jacobian(*prm)


@numba.njit(cache=True)
def _posed_positions(rest, skin_index, skin_weight, R, t, subset):
    n = subset.shape[0]
    K = skin_index.shape[1]
    X = np.zeros((n, 3))
    for s in range(n):
        p = subset[s]
        for k in range(K):
            w = skin_weight[p, k]
            if w == 0.0:
                continue
            c = skin_index[p, k]
            for i in range(3):
                X[s, i] += w * (R[c, i, 0] * rest[p, 0] + R[c, i, 1] * rest[p, 1] + R[c, i, 2] * rest[p, 2] + t[c, i])
    return X


def posed_positions(rest, skin_index, skin_weight, R, t, subset):
    """LBS positions (n,3) of the vertices ``subset`` only."""
    return _posed_positions(rest, skin_index, skin_weight, R, t, subset)
