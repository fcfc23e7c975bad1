"""Numba kernels of the shape fit: posed vertices and their Jacobians w.r.t. φ and the active DOFs
for a subset of vertices, and the per-vertex 3×3 accumulation of the normal equations.

Plain-Python twins are in ``tests/shape/test_shape_kernels.py``. The full-mesh Jacobians of
:class:`~motionfusion.body.BodyModel` are the reference (they are dense over all vertices and
all 96 channels, ~0.4 s per pose; these kernels touch only the vertices that have a
correspondence and only the DOFs being fitted, ~1 ms). R_c x + t_c and a × (x − o) are the shared
helpers of :mod:`motionfusion._quat_kernels`.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .._quat_kernels import cross, mat_apply, rigid_apply, skin_point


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
    for s in range(n):
        p = subset[s]
        for k in range(K):
            w = skin_weight[p, k]
            if w == 0.0:
                continue
            c = skin_index[p, k]
            ux, uy, uz = rigid_apply(R, t, c, rest[p, 0], rest[p, 1], rest[p, 2])
            X[s, 0] += w * ux
            X[s, 1] += w * uy
            X[s, 2] += w * uz
            # shape: w R_c Φ_p + w G_c
            for r in range(Rn):
                jx, jy, jz = mat_apply(R, c, basis[p, 0, r], basis[p, 1, r], basis[p, 2, r])
                J[s, 0, r] += w * (jx + G[c, 0, r])
                J[s, 1, r] += w * (jy + G[c, 1, r])
                J[s, 2, r] += w * (jz + G[c, 2, r])
            # pose: Σ over DOFs whose bone is c or above c
            for d in range(D):
                if not desc[dof_bone[d], c]:
                    continue
                if dof_rot[d]:
                    cx, cy, cz = cross(dof_axis[d, 0], dof_axis[d, 1], dof_axis[d, 2],
                                       ux - dof_pivot[d, 0], uy - dof_pivot[d, 1], uz - dof_pivot[d, 2])
                    J[s, 0, Rn + d] += w * cx
                    J[s, 1, Rn + d] += w * cy
                    J[s, 2, Rn + d] += w * cz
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
    X = np.empty((n, 3))
    for s in range(n):
        X[s, 0], X[s, 1], X[s, 2] = skin_point(rest, subset[s], skin_index, skin_weight, R, t, True)
    return X


def posed_positions(rest, skin_index, skin_weight, R, t, subset):
    """LBS positions (n,3) of the vertices ``subset`` only."""
    return _posed_positions(rest, skin_index, skin_weight, R, t, subset)
