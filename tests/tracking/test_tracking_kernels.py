"""The tracker's numba kernels against plain-Python twins, on random and real inputs."""
from __future__ import annotations

import heapq

import numpy as np
import pytest

from motionfusion.tracking import _tracking_kernels as K


# ----------------------------------------------------------------------------- twins
def dijkstra_twin(P, valid, w, seeds, max_edge):
    N = len(valid)
    h = N // w
    dist = np.full(N, np.inf)
    pq = [(0.0, s) for s in seeds]
    for s in seeds:
        dist[s] = 0.0
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        ui, uj = divmod(u, w)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                vi, vj = ui + di, uj + dj
                if (di or dj) and 0 <= vi < h and 0 <= vj < w and valid[vi * w + vj]:
                    v = vi * w + vj
                    e = float(np.linalg.norm(P[v] - P[u]))
                    if e <= max_edge and d + e < dist[v]:
                        dist[v] = d + e
                        heapq.heappush(pq, (d + e, v))
    return dist


def block_mean_twin(z, m, s):
    H, W = z.shape
    out = np.full((H // s, W // s), np.nan)
    for i in range(H // s):
        for j in range(W // s):
            blk = z[i * s:(i + 1) * s, j * s:(j + 1) * s][m[i * s:(i + 1) * s, j * s:(j + 1) * s]]
            blk = blk[np.isfinite(blk)]
            if blk.size:
                out[i, j] = blk.mean()
    return out


def point_triangle_twin(p, a, b, c):
    """Distance by dense barycentric sampling refined on the edges (slow, exact enough)."""
    best = min(np.linalg.norm(p - a), np.linalg.norm(p - b), np.linalg.norm(p - c))
    for x, y in ((a, b), (b, c), (c, a)):
        t = np.clip(np.dot(p - x, y - x) / max(np.dot(y - x, y - x), 1e-300), 0, 1)
        best = min(best, np.linalg.norm(p - (x + t * (y - x))))
    n = np.cross(b - a, c - a)
    n = n / np.linalg.norm(n)
    q = p - np.dot(p - a, n) * n
    M = np.stack([b - a, c - a], 1)
    uv = np.linalg.lstsq(M, q - a, rcond=None)[0]
    if uv[0] >= 0 and uv[1] >= 0 and uv.sum() <= 1:
        best = min(best, abs(np.dot(p - a, n)))
    return best


# ----------------------------------------------------------------------------- tests
def _random_grid(rng, h=14, w=17, hole=0.2):
    Z = 2.0 + 0.05 * rng.normal(size=(h, w))
    gi, gj = np.mgrid[0:h, 0:w]
    P = np.stack([gj * 0.03, gi * 0.03, Z], -1).reshape(-1, 3)
    valid = rng.random(h * w) > hole
    return np.ascontiguousarray(P), valid


def test_grid_dijkstra_matches_twin_random():
    rng = np.random.default_rng(1)
    for trial in range(5):
        P, valid = _random_grid(rng)
        seeds = np.flatnonzero(valid)[:1]
        d = np.full(len(valid), np.inf)
        K.grid_dijkstra(P, valid, d, 17, seeds.astype(np.int64), np.zeros(1), 0.12)
        np.testing.assert_allclose(d, dijkstra_twin(P, valid, 17, list(seeds), 0.12))


def test_grid_dijkstra_incremental_is_min_over_sources():
    rng = np.random.default_rng(2)
    P, valid = _random_grid(rng, hole=0.05)
    s = np.flatnonzero(valid)
    d = np.full(len(valid), np.inf)
    K.grid_dijkstra(P, valid, d, 17, s[:1].astype(np.int64), np.zeros(1), 0.12)
    K.grid_dijkstra(P, valid, d, 17, s[-1:].astype(np.int64), np.zeros(1), 0.12)
    want = np.minimum(dijkstra_twin(P, valid, 17, [s[0]], 0.12), dijkstra_twin(P, valid, 17, [s[-1]], 0.12))
    np.testing.assert_allclose(d, want)


def test_bridge_joins_a_component_behind_a_depth_jump():
    h, w = 10, 20
    gi, gj = np.mgrid[0:h, 0:w]
    Z = np.where(gj < 10, 2.0, 1.8)  # right half 20 cm nearer: cut by max_edge 0.08
    P = np.ascontiguousarray(np.stack([gj * 0.02, gi * 0.02, Z], -1).reshape(-1, 3))
    valid = np.ones(h * w, bool)
    d = np.full(h * w, np.inf)
    K.grid_dijkstra(P, valid, d, w, np.array([0], np.int64), np.zeros(1), 0.08)
    assert np.isinf(d.reshape(h, w)[:, 10:]).all()
    n = K.bridge_components(P, valid, d, w, 0.08, 0.35, 5)
    assert n == 1 and np.isfinite(d).all()
    # the bridge is the shortest 3-D jump (~0.2 m) from the reached half
    assert d.reshape(h, w)[0, 10] == pytest.approx(d.reshape(h, w)[0, 9] + np.hypot(0.02, 0.2), rel=1e-6)


def test_block_mean_depth_matches_twin():
    rng = np.random.default_rng(3)
    z = 1 + rng.random((24, 32))
    z[rng.random(z.shape) < 0.3] = np.nan
    m = rng.random(z.shape) < 0.8
    np.testing.assert_allclose(K.block_mean_depth(z, m, 4), block_mean_twin(z, m, 4), equal_nan=True)


def test_point_mesh_distance_matches_twin():
    rng = np.random.default_rng(4)
    V = rng.normal(size=(12, 3))
    F = np.array([[0, 1, 2], [2, 3, 4], [5, 6, 7], [8, 9, 10], [1, 4, 11]], np.int64)
    pts = rng.normal(size=(30, 3))
    order = np.argsort(F.ravel(), kind="stable")
    vf_idx = (order // 3).astype(np.int64)
    vf_ptr = np.searchsorted(F.ravel()[order], np.arange(13)).astype(np.int64)
    near = np.tile(np.arange(12), (30, 1)).astype(np.int64)  # all vertices: exact distance to the mesh
    d = K.point_mesh_distance(pts, near, V, F, vf_ptr, vf_idx)
    want = [min(point_triangle_twin(p, *V[f]) for f in F) for p in pts]
    np.testing.assert_allclose(d, want, rtol=1e-9, atol=1e-12)


def test_nearest_masked_and_projective_nearest():
    rng = np.random.default_rng(5)
    V = rng.normal(size=(50, 3))
    D = rng.normal(size=(40, 3))
    use = rng.random(50) > 0.3
    idx, dist = K.nearest_masked(D, V, use, 10.0)
    cand = np.flatnonzero(use)
    dd = np.linalg.norm(D[:, None] - V[None, cand], axis=-1)
    np.testing.assert_array_equal(idx, cand[np.argmin(dd, 1)])
    np.testing.assert_allclose(dist, dd.min(1))
    # projective search: a grid seen by a camera at the origin looking along +z (identity pose)
    h, w, s, f = 12, 16, 4, 40.0
    gi, gj = np.mgrid[0:h, 0:w]
    Z = 2.0 + 0.1 * rng.random((h, w))
    X = ((gj + 0.5) * s - w * s / 2) / f * Z
    Y = ((gi + 0.5) * s - h * s / 2) / f * Z
    G = np.ascontiguousarray(np.stack([X, Y, Z], -1).reshape(-1, 3))
    gv = np.ones(h * w, bool)
    Q = G[[20, 77, 140]] + [0.01, -0.02, 0.03]
    pi, pd = K.projective_nearest(Q, np.ones(3, bool), G, gv, w, np.eye(3), np.zeros(3), f, f, w * s / 2, h * s / 2,
                                  float(s), 3, 1.0)
    full = np.linalg.norm(Q[:, None] - G[None], axis=-1)
    np.testing.assert_array_equal(pi, np.argmin(full, 1))
    np.testing.assert_allclose(pd, full.min(1))


def test_stack_residuals_is_the_weighted_system():
    rng = np.random.default_rng(6)
    J = rng.normal(size=(9, 3, 5))
    N = rng.normal(size=(9, 3))
    rows = np.array([0, 3, 3, 8], np.int64)
    E = rng.normal(size=(4, 3))
    w = rng.random(4)
    Js, rs = K.stack_residuals(J, N, E, rows, w, 0.5)
    H = sum(w[m] * (np.outer(N[r] @ J[r], N[r] @ J[r]) + 0.25 * J[r].T @ J[r]) for m, r in enumerate(rows))
    g = sum(w[m] * ((N[r] @ J[r]) * (N[r] @ E[m]) + 0.25 * J[r].T @ E[m]) for m, r in enumerate(rows))
    np.testing.assert_allclose(Js.T @ Js, H, rtol=1e-10)
    np.testing.assert_allclose(Js.T @ rs, g, rtol=1e-10)


@pytest.fixture(scope="module")
def body():
    from motionfusion.body import load

    return load()


def test_fk_skinning_and_jacobian_match_the_body_model(body):
    from motionfusion.tracking.optimize import BodyRig

    rng = np.random.default_rng(7)
    phi = rng.normal(size=body.n_shape) * body.shape_std * 0.5
    rig = BodyRig.build(body, phi, n_model=150)
    ch = rng.normal(size=body.n_channels) * 0.4
    pb = body.pose(phi, ch, normals=True)
    V, N, (Q, P, A, O, R, t) = rig.skin_samples(ch)
    np.testing.assert_allclose(V, pb.vertices[rig.samples], atol=1e-12)
    np.testing.assert_allclose(N, pb.normals[rig.samples], atol=1e-12)
    np.testing.assert_allclose(P, pb.joint_positions, atol=1e-12)
    cols = np.arange(len(rig.dof_kind))
    J = K.pose_jacobian_subset(rig.V, rig.idx, rig.wts, R, t, A, O, rig.dof_kind, rig.dof_bone, rig.desc, cols)
    Jc = np.zeros((len(rig.samples), 3, body.n_channels))
    Jc[:, :, rig.dof_channel] = J
    dV, _ = body.jacobian_pose(phi, ch, normals=False)
    np.testing.assert_allclose(Jc, dV[rig.samples], atol=1e-12)
    # and against central differences (a real derivative, not just the same formula)
    k = body.channel_names.index("lfemur.rx")
    e = np.zeros(body.n_channels)
    e[k] = 1e-6
    fd = (rig.skin_samples(ch + e)[0] - rig.skin_samples(ch - e)[0]) / 2e-6
    np.testing.assert_allclose(Jc[:, :, k], fd, atol=1e-6)
