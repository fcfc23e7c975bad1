"""Numba kernels of linear blend skinning; the public API is :mod:`motionfusion.body.model`.

* :func:`lbs_kernel` — for N frames, Σ_k w_pk (R_{b_pk} x_p + t_{b_pk}) per vertex
  (:func:`~motionfusion.body.model.skin_vertices`);
* :func:`lbs_normals_kernel` — normalize(Σ_k w_pk R_{b_pk} n_p), the posed normals of thesis
  eq. 5.10 (:func:`~motionfusion.body.model.skin_normals`).

Both are one loop (:func:`_blend`, inlined with constant flags so each compiles without the
branches of the other; the blend of one vertex is the shared :func:`motionfusion._quat_kernels.skin_point`).
They take contiguous float64 arrays and int32 bone indices (the wrappers convert); zero weights
are skipped. The plain-Python twins are in
``tests/body/test_body_model.py``. Shapes: N frames, P vertices, B bones, K weights per vertex.
"""
from __future__ import annotations

import numba
import numpy as np

from .._quat_kernels import skin_point


@numba.njit(inline="always", fastmath=False)
def _blend(V, idx, w, R, t, translate, normalize):
    """Blend ``V`` (P, 3) by weights ``w`` (P, K) of bones ``idx`` (P, K) with the rotations ``R``
    (N, B, 3, 3) and, if ``translate``, the translations ``t`` (N, B, 3); returns (N, P, 3)."""
    N = R.shape[0]
    P = V.shape[0]
    out = np.empty((N, P, 3))
    for n in range(N):
        Rn = R[n]
        tn = t[n]
        for p in range(P):
            x, y, z = skin_point(V, p, idx, w, Rn, tn, translate)
            if normalize:
                s = np.sqrt(x * x + y * y + z * z)
                x /= s
                y /= s
                z /= s
            out[n, p, 0] = x
            out[n, p, 1] = y
            out[n, p, 2] = z
    return out


@numba.njit(cache=True, fastmath=False)
def lbs_kernel(V, idx, w, R, t):
    """Skinned vertices (N, P, 3) of rest vertices ``V`` (P, 3)."""
    return _blend(V, idx, w, R, t, True, False)


@numba.njit(cache=True, fastmath=False)
def lbs_normals_kernel(Nr, idx, w, R):
    """Skinned unit normals (N, P, 3) of rest normals ``Nr`` (P, 3)."""
    return _blend(Nr, idx, w, R, R[:, :, 0, :], False, True)
