"""Numba kernels of the reconstruction room (plain-Python twins in ``tests/reconstruction``).

* :func:`lng_step` — one time step of the lazy neighbourhood graph (Krüger et al. 2010,
  Tautges et al. 2011): the K database frames retrieved now are linked to the K retrieved at the
  previous step when their index offset is an allowed step, and each keeps the longest (then the
  cheapest) path ending in it.
* :func:`fk_axes` — forward kinematics of one pose that also returns every DOF's world axis and
  pivot, the ingredients of the analytic Jacobians (a revolving DOF moves a point x by
  ``a × (x − o)`` per radian, a prismatic one by ``a`` per metre); the shared kernel of
  :mod:`motionfusion._quat_kernels`, re-exported here with its signature
  ``fk_axes(ch, parents, offsets, rest_q, dof_ptr, dof_kind, dof_axis, dof_channel)``.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .._quat_kernels import fk_axes

__all__ = ["LngParams", "accumulate_normal", "fk_axes", "lng_step"]


class LngParams(NamedTuple):
    """Parameters of :func:`lng_step`."""

    min_step: int  #: smallest allowed index offset between consecutive retrieved frames (1)
    max_step: int  #: largest allowed offset (2, as the DTW step sizes of §3.2.1)
    max_len: int  #: path lengths saturate here (a window of this many frames decides)
    decay: float  #: path cost c_t = d_t + decay · c_{t−1} (exponential forgetting)


@numba.njit(cache=True)
def lng_step(prev_idx, prev_len, prev_cost, cur_idx, cur_dist, clip_of, params):
    """Extend the lazy neighbourhood graph by one time step.

    Parameters
    ----------
    prev_idx : (K,) int64
        Database frames retrieved at t − 1 (−1: none).
    prev_len, prev_cost : (K,) int64, (K,) float64
        Length and cost of the best path ending in each of them.
    cur_idx : (K,) int64
        Database frames retrieved at t.
    cur_dist : (K,) float64
        Their feature distances to the query.
    clip_of : (N,) int64
        Clip of every database frame: paths never cross a clip boundary.
    params : LngParams

    Returns
    -------
    length : (K,) int64, cost : (K,) float64, parent : (K,) int64
        Best path through each current candidate (parent −1: the path starts here).
    """
    K = cur_idx.shape[0]
    length = np.ones(K, dtype=np.int64)
    cost = cur_dist.copy()
    parent = np.full(K, -1, dtype=np.int64)
    for k in range(K):
        n = cur_idx[k]
        if n < 0:
            continue
        best_len = 0
        best_cost = np.inf
        best_j = -1
        for j in range(prev_idx.shape[0]):
            m = prev_idx[j]
            if m < 0:
                continue
            d = n - m
            if d < params.min_step or d > params.max_step or clip_of[n] != clip_of[m]:
                continue
            L = prev_len[j]
            if L > best_len or (L == best_len and prev_cost[j] < best_cost):
                best_len = L
                best_cost = prev_cost[j]
                best_j = j
        if best_j >= 0:
            length[k] = min(best_len + 1, params.max_len)
            cost[k] = cur_dist[k] + params.decay * best_cost
            parent[k] = best_j
    return length, cost, parent


@numba.njit(cache=True)
def accumulate_normal(H, g, pts, res, wts, mask, axis, pivot, dof_kind, dof_channel, is_dir):
    """Add ``Jᵀ W J`` to ``H`` (C, C) and ``Jᵀ W r`` to ``g`` (C,) for M point or direction residuals.

    Parameters
    ----------
    H, g : (C, C), (C,) float64, updated in place
    pts : (M, 3)
        World points (``is_dir`` False) or world directions (``is_dir`` True) on the bones.
    res : (M, 3)
        Residuals r_m (the model value minus its target).
    wts : (M,)
        Weights (1/σ²).
    mask : (D, M) bool
        DOF k moves residual m (k's bone is the residual's bone or one of its ancestors).
    axis, pivot : (D, 3)
        World axis and pivot of every DOF (:func:`fk_axes`).
    dof_kind, dof_channel : (D,) int64
    is_dir : bool
        Directions rotate only: a revolving DOF gives ``a × v``, a prismatic one nothing; points
        get ``a × (x − o)`` and ``a``.
    """
    M = pts.shape[0]
    D = axis.shape[0]
    col = np.empty((D, 3))
    idx = np.empty(D, dtype=np.int64)
    for m in range(M):
        n = 0
        for k in range(D):
            if not mask[k, m]:
                continue
            ax, ay, az = axis[k, 0], axis[k, 1], axis[k, 2]
            if dof_kind[k] == 1:
                if is_dir:
                    continue
                col[n, 0], col[n, 1], col[n, 2] = ax, ay, az
            else:
                if is_dir:
                    vx, vy, vz = pts[m, 0], pts[m, 1], pts[m, 2]
                else:
                    vx, vy, vz = pts[m, 0] - pivot[k, 0], pts[m, 1] - pivot[k, 1], pts[m, 2] - pivot[k, 2]
                col[n, 0] = ay * vz - az * vy
                col[n, 1] = az * vx - ax * vz
                col[n, 2] = ax * vy - ay * vx
            idx[n] = dof_channel[k]
            n += 1
        w = wts[m]
        for i in range(n):
            ci0, ci1, ci2 = col[i, 0], col[i, 1], col[i, 2]
            g[idx[i]] += w * (ci0 * res[m, 0] + ci1 * res[m, 1] + ci2 * res[m, 2])
            for j in range(n):
                H[idx[i], idx[j]] += w * (ci0 * col[j, 0] + ci1 * col[j, 1] + ci2 * col[j, 2])
