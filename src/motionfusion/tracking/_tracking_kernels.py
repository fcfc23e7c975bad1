"""Numba kernels of the depth tracker (plain-Python twins in ``tests/tracking/test_tracking_kernels.py``).

* :func:`block_mean_depth` — downsample a depth image by averaging the valid pixels of s×s blocks;
* :func:`grid_dijkstra` — incremental multi-source Dijkstra on the 8-neighbour grid graph of a
  point grid (edge weight = 3-D distance, edges longer than ``max_edge`` cut), the core of the
  geodesic extrema (Plagemann 2010, Baak 2011);
* :func:`fk_axes` — forward kinematics of a body skeleton with, per DOF, the world axis and pivot;
* :func:`skin_subset` — LBS of a vertex subset with its blended normals;
* :func:`pose_jacobian_subset` — ∂v/∂χ for a vertex subset and a subset of channels (χ_act);
* :func:`point_mesh_distance` — exact distance of points to a triangle mesh, restricted to the
  triangles around the k nearest vertices (the surface error of thesis §5.3.2).

Parameters travel as NamedTuples (:class:`GraphParams`).
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .._quat_kernels import fk_axes as _fk_axes
from .._quat_kernels import cross, mat_apply, qmatrix, rigid_apply


class GraphParams(NamedTuple):
    """Grid graph: edges between 8-neighbours shorter than ``max_edge`` metres."""

    max_edge: float = 0.08


# ------------------------------------------------------------------------------ depth grid
@numba.njit(cache=True)
def block_mean_depth(depth, mask, s):
    """Mean depth of the masked, finite pixels of every ``s``×``s`` block, NaN for an empty block.

    ``depth`` (H, W) float, ``mask`` (H, W) bool; returns (H // s, W // s).
    """
    H, W = depth.shape
    h, w = H // s, W // s
    out = np.empty((h, w))
    for i in range(h):
        for j in range(w):
            acc = 0.0
            n = 0
            for a in range(i * s, i * s + s):
                for b in range(j * s, j * s + s):
                    z = depth[a, b]
                    if mask[a, b] and z == z:
                        acc += z
                        n += 1
            out[i, j] = acc / n if n > 0 else np.nan
    return out


# ------------------------------------------------------------------------------ Dijkstra
@numba.njit(cache=True)
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@numba.njit(cache=True)
def _heap_pop(hk, hv, n):
    key = hk[0]
    val = hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        l = 2 * i + 1
        r = l + 1
        m = i
        if l < n and hk[l] < hk[m]:
            m = l
        if r < n and hk[r] < hk[m]:
            m = r
        if m == i:
            break
        hk[m], hk[i] = hk[i], hk[m]
        hv[m], hv[i] = hv[i], hv[m]
        i = m
    return key, val, n


@numba.njit(cache=True)
def grid_dijkstra(P, valid, dist, w, seeds, seed_dist, max_edge):
    """Lower ``dist`` (n,) in place to the geodesic distance from ``seeds``.

    The graph is the 8-neighbour grid of width ``w`` over the flat nodes ``P`` (n, 3) with
    ``valid`` (n,) bool; an edge is the 3-D distance of its nodes, edges longer than
    ``max_edge`` are cut. ``seeds`` (S,) are node indices with start distances ``seed_dist``.
    Only nodes whose distance improves are expanded, so calling it again with a new seed at
    distance 0 turns ``dist`` into the distance to the nearest of all seeds so far (the iterated
    Dijkstra of Baak 2011). Returns the number of settled nodes.
    """
    N = valid.shape[0]
    h = N // w
    cap = 8 * N + seeds.shape[0] + 8
    hk = np.empty(cap)
    hv = np.empty(cap, dtype=np.int64)
    n = 0
    for k in range(seeds.shape[0]):
        s = seeds[k]
        if seed_dist[k] < dist[s]:
            dist[s] = seed_dist[k]
            n = _heap_push(hk, hv, n, seed_dist[k], s)
    settled = 0
    me2 = max_edge * max_edge
    while n > 0:
        d, u, n = _heap_pop(hk, hv, n)
        if d > dist[u]:
            continue
        settled += 1
        ui = u // w
        uj = u - ui * w
        px = P[u, 0]
        py = P[u, 1]
        pz = P[u, 2]
        for di in range(-1, 2):
            vi = ui + di
            if vi < 0 or vi >= h:
                continue
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                vj = uj + dj
                if vj < 0 or vj >= w:
                    continue
                v = vi * w + vj
                if not valid[v]:
                    continue
                ex = P[v, 0] - px
                ey = P[v, 1] - py
                ez = P[v, 2] - pz
                e2 = ex * ex + ey * ey + ez * ez
                if e2 > me2:
                    continue
                nd = d + np.sqrt(e2)
                if nd < dist[v]:
                    dist[v] = nd
                    if n < cap:
                        n = _heap_push(hk, hv, n, nd, v)
    return settled


@numba.njit(cache=True)
def bridge_components(P, valid, dist, w, max_edge, bridge_max, min_nodes):
    """Connect valid nodes that the first Dijkstra did not reach (a hand in front of the torso,
    cut off by a depth jump) to the reached graph by their shortest 3-D jump if it is shorter
    than ``bridge_max``; components of fewer than ``min_nodes`` nodes, or farther away, stay
    unreached (``inf``). Repeats until nothing changes. Returns the number of bridges."""
    N = valid.shape[0]
    h = N // w
    comp = np.full(N, -1, dtype=np.int64)
    stack = np.empty(N, dtype=np.int64)
    members = np.empty(N, dtype=np.int64)
    me2 = max_edge * max_edge
    bridges = 0
    for _round in range(32):
        changed = False
        comp[:] = -1
        ncomp = 0
        for s in range(N):
            if not valid[s] or dist[s] < np.inf or comp[s] >= 0:
                continue
            top = 0
            stack[top] = s
            top += 1
            comp[s] = ncomp
            nm = 0
            members[nm] = s
            nm += 1
            while top > 0:
                top -= 1
                u = stack[top]
                ui = u // w
                uj = u - ui * w
                for di in range(-1, 2):
                    for dj in range(-1, 2):
                        vi = ui + di
                        vj = uj + dj
                        if vi < 0 or vi >= h or vj < 0 or vj >= w:
                            continue
                        v = vi * w + vj
                        if not valid[v] or dist[v] < np.inf or comp[v] >= 0:
                            continue
                        ex = P[v, 0] - P[u, 0]
                        ey = P[v, 1] - P[u, 1]
                        ez = P[v, 2] - P[u, 2]
                        if ex * ex + ey * ey + ez * ez > me2:
                            continue
                        comp[v] = ncomp
                        stack[top] = v
                        top += 1
                        members[nm] = v
                        nm += 1
            ncomp += 1
            if nm < min_nodes:
                continue
            best = np.inf
            bu = -1
            bv = -1
            for q in range(nm):
                u = members[q]
                for r in range(N):
                    if not dist[r] < np.inf:
                        continue
                    ex = P[r, 0] - P[u, 0]
                    ey = P[r, 1] - P[u, 1]
                    ez = P[r, 2] - P[u, 2]
                    e = ex * ex + ey * ey + ez * ez
                    if e < best:
                        best = e
                        bu = u
                        bv = r
            best = np.sqrt(best)
            if bu >= 0 and best < bridge_max:
                seeds = np.array([bu], dtype=np.int64)
                sd = np.array([dist[bv] + best])
                grid_dijkstra(P, valid, dist, w, seeds, sd, max_edge)
                bridges += 1
                changed = True
                break  # the component labels are stale now: start over
        if not changed:
            break
    return bridges


# ------------------------------------------------------------------------------ kinematics
@numba.njit(cache=True)
def fk_axes(ch, parents, offsets, dof_ptr, dof_kind, dof_axis, dof_channel):
    """World rotations Q (B, 4), joint positions P (B, 3), per DOF world axis A (D, 3) and pivot
    O (D, 3) of one pose ``ch`` (C,) of a skeleton with identity rest rotations (the body's).

    The shared :func:`motionfusion._quat_kernels.fk_axes` (product order, as
    :func:`motionfusion.skeleton.forward_kinematics`): a bone's DOFs are applied in order after
    its parent's rotation; the axis of DOF k is the parent rotation times the DOFs before k
    applied to ``dof_axis[k]``; the body's translations come first (root only), so they move the
    joint in the parent frame. Every DOF's pivot is its bone's joint P[b] (the rotations follow
    the translations; a translation has no pivot, the Jacobians read it only for rotations).
    """
    B = parents.shape[0]
    rest = np.zeros((B, 4))
    rest[:, 0] = 1.0
    Q, P, A, O = _fk_axes(ch, parents, offsets, rest, dof_ptr, dof_kind, dof_axis, dof_channel)
    for b in range(B):
        for k in range(dof_ptr[b], dof_ptr[b + 1]):
            O[k, 0], O[k, 1], O[k, 2] = P[b, 0], P[b, 1], P[b, 2]
    return Q, P, A, O


@numba.njit(cache=True)
def bone_matrices(Q, P, rest_joints):
    """Skinning transforms x ↦ R_b x + t_b: R (B, 3, 3) from Q, t = P − R·h (h = rest joints)."""
    B = Q.shape[0]
    R = np.empty((B, 3, 3))
    t = np.empty((B, 3))
    for b in range(B):
        (R[b, 0, 0], R[b, 0, 1], R[b, 0, 2], R[b, 1, 0], R[b, 1, 1], R[b, 1, 2],
         R[b, 2, 0], R[b, 2, 1], R[b, 2, 2]) = qmatrix(Q[b, 0], Q[b, 1], Q[b, 2], Q[b, 3])
        for i in range(3):
            t[b, i] = P[b, i] - (R[b, i, 0] * rest_joints[b, 0] + R[b, i, 1] * rest_joints[b, 1]
                                 + R[b, i, 2] * rest_joints[b, 2])
    return R, t


@numba.njit(cache=True)
def skin_subset(V, Nr, idx, wts, R, t):
    """LBS of the rest vertices ``V`` (S, 3) and normals ``Nr`` (S, 3) with weights ``idx``/``wts``
    (S, K); returns posed vertices (S, 3) and unit normals (S, 3)."""
    S, K = idx.shape
    out = np.empty((S, 3))
    nout = np.empty((S, 3))
    for p in range(S):
        # vertex and normal in one pass over the weights (two calls of _quat_kernels.skin_point
        # take 9 % longer)
        x = 0.0
        y = 0.0
        z = 0.0
        nx = 0.0
        ny = 0.0
        nz = 0.0
        for k in range(K):
            ww = wts[p, k]
            if ww == 0.0:
                continue
            b = idx[p, k]
            rx, ry, rz = rigid_apply(R, t, b, V[p, 0], V[p, 1], V[p, 2])
            mx, my, mz = mat_apply(R, b, Nr[p, 0], Nr[p, 1], Nr[p, 2])
            x += ww * rx
            y += ww * ry
            z += ww * rz
            nx += ww * mx
            ny += ww * my
            nz += ww * mz
        out[p, 0] = x
        out[p, 1] = y
        out[p, 2] = z
        s = np.sqrt(nx * nx + ny * ny + nz * nz)
        if s > 0:
            s = 1.0 / s
        nout[p, 0] = nx * s
        nout[p, 1] = ny * s
        nout[p, 2] = nz * s
    return out, nout


@numba.njit(cache=True)
def pose_jacobian_subset(V, idx, wts, R, t, A, O, dof_kind, dof_bone, desc, cols):
    """∂v/∂χ (S, 3, len(cols)) of the skinned subset for the DOFs ``cols`` (DOF indices).

    Rotational DOF k: Σ_b w_pb·desc[bone_k, b]·a_k × (R_b x_p + t_b − o_k); prismatic: s·a_k
    (eq. 5.14, the same formula as :meth:`BodyModel.jacobian_pose`). ``desc[a, b]`` = 1 if
    bone b is a or below a.
    """
    S, K = idx.shape
    M = cols.shape[0]
    J = np.zeros((S, 3, M))
    # the posed vertex in a 3-array, not three scalars: LLVM schedules the DOF loop below 25 %
    # slower with the scalars live across it
    U = np.empty(3)
    for p in range(S):
        for k in range(K):
            ww = wts[p, k]
            if ww == 0.0:
                continue
            b = idx[p, k]
            U[0], U[1], U[2] = rigid_apply(R, t, b, V[p, 0], V[p, 1], V[p, 2])
            for m in range(M):
                d = cols[m]
                if desc[dof_bone[d], b] == 0.0:
                    continue
                ax, ay, az = A[d, 0], A[d, 1], A[d, 2]
                if dof_kind[d] == 0:
                    cx, cy, cz = cross(ax, ay, az, U[0] - O[d, 0], U[1] - O[d, 1], U[2] - O[d, 2])
                    J[p, 0, m] += ww * cx
                    J[p, 1, m] += ww * cy
                    J[p, 2, m] += ww * cz
                else:
                    J[p, 0, m] += ww * ax
                    J[p, 1, m] += ww * ay
                    J[p, 2, m] += ww * az
    return J


# ------------------------------------------------------------------------------ point ↔ mesh
@numba.njit(cache=True)
def _point_triangle_sq(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0 and d2 <= 0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        v = d1 / (d1 - d3)
        qx, qy, qz = ax + v * abx - px, ay + v * aby - py, az + v * abz - pz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        w_ = d2 / (d2 - d6)
        qx, qy, qz = ax + w_ * acx - px, ay + w_ * acy - py, az + w_ * acz - pz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w_ = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        qx = bx + w_ * (cx - bx) - px
        qy = by + w_ * (cy - by) - py
        qz = bz + w_ * (cz - bz) - pz
        return qx * qx + qy * qy + qz * qz
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w_ = vc * denom
    qx = ax + abx * v + acx * w_ - px
    qy = ay + aby * v + acy * w_ - py
    qz = az + abz * v + acz * w_ - pz
    return qx * qx + qy * qy + qz * qz


@numba.njit(cache=True)
def point_mesh_distance(points, near_vertices, verts, faces, vf_ptr, vf_idx):
    """Distance of each point (N, 3) to the mesh: min over the triangles incident to its
    candidate vertices ``near_vertices`` (N, k) (CSR vertex → faces ``vf_ptr``/``vf_idx``)."""
    N, k = near_vertices.shape
    out = np.empty(N)
    for n in range(N):
        best = np.inf
        px, py, pz = points[n, 0], points[n, 1], points[n, 2]
        for c in range(k):
            v = near_vertices[n, c]
            if v < 0:
                continue
            for e in range(vf_ptr[v], vf_ptr[v + 1]):
                f = vf_idx[e]
                a, b, cc = faces[f, 0], faces[f, 1], faces[f, 2]
                d = _point_triangle_sq(px, py, pz, verts[a, 0], verts[a, 1], verts[a, 2], verts[b, 0], verts[b, 1],
                                       verts[b, 2], verts[cc, 0], verts[cc, 1], verts[cc, 2])
                if d < best:
                    best = d
        out[n] = np.sqrt(best)
    return out


# ------------------------------------------------------------------------------ normal equations
@numba.njit(cache=True)
def normal_equations(J, N, E, rows, wgt, pw2):
    """JᵀWJ (A, A) and JᵀWr (A,) of point-to-plane plus ``pw2``-weighted point-to-point residuals.

    Correspondence m: model sample ``rows[m]`` with Jacobian ``J[rows[m]]`` (3, A), normal
    ``N[rows[m]]``, residual vector ``E[m]`` = v − target (3,), weight ``wgt[m]``.
    """
    A = J.shape[2]
    H = np.zeros((A, A))
    g = np.zeros(A)
    jp = np.empty(A)
    for m in range(rows.shape[0]):
        r = rows[m]
        w = wgt[m]
        nx, ny, nz = N[r, 0], N[r, 1], N[r, 2]
        rp = nx * E[m, 0] + ny * E[m, 1] + nz * E[m, 2]
        for a in range(A):
            jp[a] = nx * J[r, 0, a] + ny * J[r, 1, a] + nz * J[r, 2, a]
        for a in range(A):
            ja = jp[a] * w
            g[a] += ja * rp + pw2 * w * (J[r, 0, a] * E[m, 0] + J[r, 1, a] * E[m, 1] + J[r, 2, a] * E[m, 2])
            for b in range(a, A):
                H[a, b] += ja * jp[b] + pw2 * w * (J[r, 0, a] * J[r, 0, b] + J[r, 1, a] * J[r, 1, b]
                                                   + J[r, 2, a] * J[r, 2, b])
    for a in range(A):
        for b in range(a):
            H[a, b] = H[b, a]
    return H, g


@numba.njit(cache=True)
def stack_residuals(J, N, E, rows, wgt, pw):
    """Rows of the weighted least-squares system: per correspondence one point-to-plane row and
    three point-to-point rows scaled by ``pw``, all multiplied by √w. Returns (4M, A), (4M,)."""
    A = J.shape[2]
    M = rows.shape[0]
    Jo = np.empty((4 * M, A))
    ro = np.empty(4 * M)
    for m in range(M):
        r = rows[m]
        sw = np.sqrt(wgt[m])
        nx, ny, nz = N[r, 0], N[r, 1], N[r, 2]
        ro[4 * m] = sw * (nx * E[m, 0] + ny * E[m, 1] + nz * E[m, 2])
        for a in range(A):
            Jo[4 * m, a] = sw * (nx * J[r, 0, a] + ny * J[r, 1, a] + nz * J[r, 2, a])
        s2 = sw * pw
        for i in range(3):
            ro[4 * m + 1 + i] = s2 * E[m, i]
            for a in range(A):
                Jo[4 * m + 1 + i, a] = s2 * J[r, i, a]
    return Jo, ro


# ------------------------------------------------------------------------------ correspondences
@numba.njit(cache=True)
def projective_nearest(V, use, G, gvalid, w, Rc, tc, fx, fy, cx, cy, step, radius, gate):
    """Model → data: for each vertex ``V[k]`` with ``use[k]``, the nearest grid point within a
    (2·radius+1)² window of grid cells around its projection (grid of width ``w``, cells of
    ``step`` pixels; camera → world ``Rc``, ``tc``). Returns (index (S,), distance (S,)); −1 / inf
    where nothing lies within ``gate``."""
    S = V.shape[0]
    N = gvalid.shape[0]
    h = N // w
    idx = np.full(S, -1, dtype=np.int64)
    dist = np.full(S, np.inf)
    g2 = gate * gate
    for k in range(S):
        if not use[k]:
            continue
        dx = V[k, 0] - tc[0]
        dy = V[k, 1] - tc[1]
        dz = V[k, 2] - tc[2]
        X = Rc[0, 0] * dx + Rc[1, 0] * dy + Rc[2, 0] * dz
        Y = Rc[0, 1] * dx + Rc[1, 1] * dy + Rc[2, 1] * dz
        Z = Rc[0, 2] * dx + Rc[1, 2] * dy + Rc[2, 2] * dz
        if Z <= 0.05:
            continue
        gj = int(np.floor((fx * X / Z + cx) / step))
        gi = int(np.floor((fy * Y / Z + cy) / step))
        best = g2
        bi = -1
        for i in range(max(gi - radius, 0), min(gi + radius + 1, h)):
            for j in range(max(gj - radius, 0), min(gj + radius + 1, w)):
                q = i * w + j
                if not gvalid[q]:
                    continue
                ex = G[q, 0] - V[k, 0]
                ey = G[q, 1] - V[k, 1]
                ez = G[q, 2] - V[k, 2]
                d = ex * ex + ey * ey + ez * ez
                if d < best:
                    best = d
                    bi = q
        if bi >= 0:
            idx[k] = bi
            dist[k] = np.sqrt(best)
    return idx, dist


@numba.njit(cache=True)
def nearest_masked(D, V, use, gate):
    """Data → model: for each point ``D[n]`` the nearest ``V[k]`` with ``use[k]`` (brute force:
    a few hundred points against a few hundred samples). Returns (index, distance); −1 / inf
    beyond ``gate``."""
    Nd = D.shape[0]
    idx = np.full(Nd, -1, dtype=np.int64)
    dist = np.full(Nd, np.inf)
    g2 = gate * gate
    for n in range(Nd):
        best = g2
        bi = -1
        for k in range(V.shape[0]):
            if not use[k]:
                continue
            ex = V[k, 0] - D[n, 0]
            ey = V[k, 1] - D[n, 1]
            ez = V[k, 2] - D[n, 2]
            d = ex * ex + ey * ey + ez * ez
            if d < best:
                best = d
                bi = k
        if bi >= 0:
            idx[n] = bi
            dist[n] = np.sqrt(best)
    return idx, dist
