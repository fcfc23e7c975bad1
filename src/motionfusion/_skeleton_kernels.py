"""Numba forward kinematics of :mod:`motionfusion.skeleton` (private; the API and docs are there).

The kernel takes the chain's arrays as one :class:`ChainArrays` NamedTuple and runs the shared
per-pose FK of :mod:`motionfusion._quat_kernels` on every frame; its plain-Python twin is in
``tests/test_skeleton.py``.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ._quat_kernels import fk_pose_into


class ChainArrays(NamedTuple):
    """The arrays of a kinematic chain the kernel reads (see :class:`motionfusion.skeleton.Skeleton`)."""

    parents: np.ndarray      # (B,) int, -1 for the root
    offsets: np.ndarray      # (B, 3) joint offsets r_b in the parent frame, metres
    rest_q: np.ndarray       # (B, 4) joint rest rotations q_b (w, x, y, z)
    dof_ptr: np.ndarray      # (B + 1,) int: the DOFs of bone b are dof_ptr[b]:dof_ptr[b + 1]
    dof_kind: np.ndarray     # (D,) int: 0 revolving, 1 prismatic
    dof_axis: np.ndarray     # (D, 3) unit axes in the joint frame
    dof_channel: np.ndarray  # (D,) int: channel of each DOF


@numba.njit(cache=True, fastmath=False)
def fk_kernel(ch, chain):
    """Bone orientations (N, B, 4) and positions (N, B, 3) of channels ``ch`` (N, C) on ``chain``.

    One :func:`motionfusion._quat_kernels.fk_pose_into` per frame (inlined, without the axes).
    """
    N = ch.shape[0]
    B = chain.parents.shape[0]
    Q = np.empty((N, B, 4))
    P = np.empty((N, B, 3))
    none = np.empty((0, 3))
    for n in range(N):
        fk_pose_into(ch[n], chain.parents, chain.offsets, chain.rest_q, chain.dof_ptr, chain.dof_kind, chain.dof_axis,
                     chain.dof_channel, Q[n], P[n], none, none, False)
    return Q, P
