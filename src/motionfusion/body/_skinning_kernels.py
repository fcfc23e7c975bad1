"""Numba kernels of linear blend skinning; the public API is :mod:`motionfusion.body.model`.

* :func:`lbs_kernel` — vertices Σ_k w_pk (R_{b_pk} x_p + t_{b_pk}) of N frames;
* :func:`lbs_normals_kernel` — normals normalize(Σ_k w_pk R_{b_pk} n_p) (thesis eq. 5.10).

They take contiguous float64 arrays and int32 bone indices (the wrappers
:func:`~motionfusion.body.model.skin_vertices` and :func:`~motionfusion.body.model.skin_normals`
convert); zero weights are skipped. The plain-Python twins are in ``tests/body/test_body_model.py``.
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=False)
def lbs_kernel(V, idx, w, R, t):
    N = R.shape[0]
    P = V.shape[0]
    K = idx.shape[1]
    out = np.empty((N, P, 3))
    for n in range(N):
        for p in range(P):
            vx, vy, vz = V[p, 0], V[p, 1], V[p, 2]
            x = 0.0
            y = 0.0
            z = 0.0
            for k in range(K):
                ww = w[p, k]
                if ww == 0.0:
                    continue
                b = idx[p, k]
                x += ww * (R[n, b, 0, 0] * vx + R[n, b, 0, 1] * vy + R[n, b, 0, 2] * vz + t[n, b, 0])
                y += ww * (R[n, b, 1, 0] * vx + R[n, b, 1, 1] * vy + R[n, b, 1, 2] * vz + t[n, b, 1])
                z += ww * (R[n, b, 2, 0] * vx + R[n, b, 2, 1] * vy + R[n, b, 2, 2] * vz + t[n, b, 2])
            out[n, p, 0] = x
            out[n, p, 1] = y
            out[n, p, 2] = z
    return out


@numba.njit(cache=True, fastmath=False)
def lbs_normals_kernel(Nr, idx, w, R):
    N = R.shape[0]
    P = Nr.shape[0]
    K = idx.shape[1]
    out = np.empty((N, P, 3))
    for n in range(N):
        for p in range(P):
            vx, vy, vz = Nr[p, 0], Nr[p, 1], Nr[p, 2]
            x = 0.0
            y = 0.0
            z = 0.0
            for k in range(K):
                ww = w[p, k]
                if ww == 0.0:
                    continue
                b = idx[p, k]
                x += ww * (R[n, b, 0, 0] * vx + R[n, b, 0, 1] * vy + R[n, b, 0, 2] * vz)
                y += ww * (R[n, b, 1, 0] * vx + R[n, b, 1, 1] * vy + R[n, b, 1, 2] * vz)
                z += ww * (R[n, b, 2, 0] * vx + R[n, b, 2, 1] * vy + R[n, b, 2, 2] * vz)
            s = np.sqrt(x * x + y * y + z * z)
            out[n, p, 0] = x / s
            out[n, p, 1] = y / s
            out[n, p, 2] = z / s
    return out
