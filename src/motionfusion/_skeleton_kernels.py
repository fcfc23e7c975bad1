"""Numba forward kinematics of :mod:`motionfusion.skeleton` (private; the API and docs are there).

The kernel takes the chain's arrays as one :class:`ChainArrays` NamedTuple; its plain-Python twin
is in ``tests/test_skeleton.py``.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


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
    """Bone orientations (N, B, 4) and positions (N, B, 3) of channels ``ch`` (N, C) on ``chain``."""
    parents, offsets, rest_q = chain.parents, chain.offsets, chain.rest_q
    dof_ptr, dof_kind, dof_axis, dof_channel = chain.dof_ptr, chain.dof_kind, chain.dof_axis, chain.dof_channel
    N = ch.shape[0]
    B = parents.shape[0]
    Q = np.empty((N, B, 4))
    P = np.empty((N, B, 3))
    for n in range(N):
        for b in range(B):
            # local joint transform (q_b, r_b) · Π dofs
            w, x, y, z = rest_q[b, 0], rest_q[b, 1], rest_q[b, 2], rest_q[b, 3]
            rx, ry, rz = offsets[b, 0], offsets[b, 1], offsets[b, 2]
            for k in range(dof_ptr[b], dof_ptr[b + 1]):
                v = ch[n, dof_channel[k]]
                ax, ay, az = dof_axis[k, 0], dof_axis[k, 1], dof_axis[k, 2]
                if dof_kind[k] == 0:
                    c = np.cos(0.5 * v)
                    s = np.sin(0.5 * v)
                    bw, bx, by, bz = c, s * ax, s * ay, s * az
                    nw = w * bw - x * bx - y * by - z * bz
                    nx = w * bx + x * bw + y * bz - z * by
                    ny = w * by - x * bz + y * bw + z * bx
                    nz = w * bz + x * by - y * bx + z * bw
                    w, x, y, z = nw, nx, ny, nz
                else:
                    vx, vy, vz = v * ax, v * ay, v * az
                    tx = 2.0 * (y * vz - z * vy)
                    ty = 2.0 * (z * vx - x * vz)
                    tz = 2.0 * (x * vy - y * vx)
                    rx += vx + w * tx + (y * tz - z * ty)
                    ry += vy + w * ty + (z * tx - x * tz)
                    rz += vz + w * tz + (x * ty - y * tx)
            pb = parents[b]
            if pb < 0:
                Q[n, b, 0] = w
                Q[n, b, 1] = x
                Q[n, b, 2] = y
                Q[n, b, 3] = z
                P[n, b, 0] = rx
                P[n, b, 1] = ry
                P[n, b, 2] = rz
            else:
                pw, px, py, pz = Q[n, pb, 0], Q[n, pb, 1], Q[n, pb, 2], Q[n, pb, 3]
                Q[n, b, 0] = pw * w - px * x - py * y - pz * z
                Q[n, b, 1] = pw * x + px * w + py * z - pz * y
                Q[n, b, 2] = pw * y - px * z + py * w + pz * x
                Q[n, b, 3] = pw * z + px * y - py * x + pz * w
                tx = 2.0 * (py * rz - pz * ry)
                ty = 2.0 * (pz * rx - px * rz)
                tz = 2.0 * (px * ry - py * rx)
                P[n, b, 0] = P[n, pb, 0] + rx + pw * tx + (py * tz - pz * ty)
                P[n, b, 1] = P[n, pb, 1] + ry + pw * ty + (pz * tx - px * tz)
                P[n, b, 2] = P[n, pb, 2] + rz + pw * tz + (px * ty - py * tx)
    return Q, P
