"""Z-buffer renderer: exact depth, coverage rule, triangle ids vs a pure-Python ray caster,
clipping, culling, visibility (thesis eq. 6.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from motionfusion import rotations
from motionfusion.sensors.depth_camera import CameraIntrinsics, CameraPose, KINECT_V1_320x240, look_at, pixel_rays
from motionfusion.sensors.raster import (
    face_pixel_counts, label_visibility, pixel_normals, render_depth, visible_faces, visible_vertices
)


# --------------------------------------------------------------------------- meshes
def icosphere(subdiv=2, radius=1.0, center=(0.0, 0.0, 0.0)):
    """Closed, outward counter-clockwise icosphere."""
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdiv):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = v[a] + v[b]
                v.append(m / np.linalg.norm(m))
                cache[key] = len(v) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(v) * radius + np.asarray(center, float), np.array(f)


def box_per_face(center=(0, 0, 0), size=(1, 1, 1)):
    """Cube with 4 own vertices per face (24 vertices, 12 triangles, CCW outward); labels
    0..5 = +x, −x, +y, −y, +z, −z."""
    c = np.asarray(center, float)
    h = np.asarray(size, float) / 2
    V, F, L = [], [], []
    for lab, (axis, sign) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)]):
        n = np.zeros(3)
        n[axis] = sign
        u = np.zeros(3)
        u[(axis + 1) % 3] = 1
        w = np.cross(n, u)
        base = len(V)
        for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]:
            V.append(c + h * (n + a * u + b * w))
            L.append(lab)
        F += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(V), np.array(F), np.array(L)


# --------------------------------------------------------------------------- reference
def raycast_reference(vertices_cam, faces, intr: CameraIntrinsics, eps=1e-9):
    """Plain-Python/numpy twin of the rasterizer: Möller–Trumbore ray casting of every pixel
    centre against every triangle (camera frame), no numba. Returns depth, id and a flag per
    pixel telling whether the nearest hit is within ``eps`` (barycentric) of a triangle edge,
    where coverage rules may legitimately differ. Ties in depth go to the lower index."""
    H, W = intr.shape
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    d = np.stack([(jj + 0.5 - intr.cx) / intr.fx, (ii + 0.5 - intr.cy) / intr.fy,
                  np.ones((H, W))], -1).reshape(-1, 1, 3)          # (P, 1, 3)
    P0 = vertices_cam[faces[:, 0]][None]                            # (1, F, 3)
    E1 = vertices_cam[faces[:, 1]][None] - P0
    E2 = vertices_cam[faces[:, 2]][None] - P0
    with np.errstate(invalid="ignore", divide="ignore"):
        pv = np.cross(d, E2)
        det = np.sum(E1 * pv, -1)
        tv = -P0
        u = np.sum(tv * pv, -1) / det
        qv = np.cross(tv, E1)
        v = np.sum(d * qv, -1) / det
        t = np.sum(E2 * qv, -1) / det                               # = z since d_z = 1
        hit = (np.abs(det) > 1e-15) & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t > 0)
        edge = np.minimum(np.minimum(u, v), 1 - u - v) < eps
    t = np.where(hit, t, np.inf)
    best = np.argmin(t, axis=1)                                     # first minimum: lower id
    tb = t[np.arange(len(t)), best]
    # ambiguous: nearest hit touches an edge, or another triangle is within 1e-12 of it
    with np.errstate(invalid="ignore"):
        close = np.sum(hit & (np.abs(t - tb[:, None]) <= 1e-12 * np.abs(tb[:, None])), 1) > 1
    near_edge = (edge[np.arange(len(t)), best] & np.isfinite(tb)) | close
    depth = np.where(np.isfinite(tb), tb, np.nan).reshape(H, W)
    idx = np.where(np.isfinite(tb), best, -1).reshape(H, W)
    return depth, idx, near_edge.reshape(H, W)


def test_reference_raycaster_basics():
    """The twin itself: one fronto-parallel triangle, hit inside, miss outside."""
    intr = CameraIntrinsics(2.0, 2.0, 2.0, 2.0, 4, 4)
    V = np.array([[-3.0, -3.0, 2.0], [3.0, -3.0, 2.0], [-3.0, 3.0, 2.0]])
    d, idx, edge = raycast_reference(V, np.array([[0, 1, 2]]), intr)
    assert idx[0, 0] == 0 and d[0, 0] == pytest.approx(2.0)
    assert idx[3, 3] == -1 and np.isnan(d[3, 3])


TINY = CameraIntrinsics(36.0, 36.0, 20.0, 15.0, 40, 30, 0.0, math.inf, "tiny")


def test_plane_depth_exact_fronto_parallel_and_tilted():
    cam = KINECT_V1_320x240
    # fronto-parallel quad at z = 2.345 m in the camera frame
    z0 = 2.345
    V = np.array([[-10, -10, z0], [10, -10, z0], [10, 10, z0], [-10, 10, z0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    d, ti = render_depth(V, F, cam)
    assert np.all(ti >= 0)
    np.testing.assert_allclose(d, z0, rtol=1e-12)
    # tilted world plane seen from a posed camera: analytic z = (n·p0 − n·t) / (n·R ray)
    pose = look_at([0.3, -2.0, 1.4], [0.0, 0.0, 1.0])
    n = np.array([0.2, -1.0, 0.3])
    n /= np.linalg.norm(n)
    p0 = np.array([0.0, 0.5, 1.0])
    a = np.cross(n, [0, 0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    Vw = np.array([p0 + 30 * (sa * a + sb * b) for sa, sb in [(-1, -1), (1, -1), (1, 1), (-1, 1)]])
    d, ti = render_depth(Vw, F, cam, pose)
    rays = pixel_rays(cam) @ pose.R.T
    z_true = (n @ p0 - n @ pose.t) / (rays @ n)
    ok = (z_true >= cam.near) & (z_true <= cam.far)
    assert ok.mean() > 0.5
    np.testing.assert_array_equal(np.isfinite(d), ok)
    np.testing.assert_allclose(d[ok], z_true[ok], rtol=1e-9)


def test_floor_through_camera_plane_is_clipped_exactly():
    """A floor quad reaching behind the camera (crossing z = 0) renders with exact depth."""
    cam = KINECT_V1_320x240
    h = 1.2
    pose = look_at([0, 0, h], [0, 5, h])  # horizontal optical axis
    V = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    d, ti = render_depth(V, F, cam, pose, clip_range=False)
    rays = pixel_rays(cam)
    # camera y is down: the floor is below the horizon where ray_y > 0; z = h / ray_y
    with np.errstate(divide="ignore"):
        z_true = np.where(rays[..., 1] > 0, h / rays[..., 1], np.nan)
    # rays towards the far edge of the 20 m quad miss it: keep z below its reach
    sel = np.isfinite(z_true) & (z_true < 15)
    assert sel.sum() > 1000
    np.testing.assert_allclose(d[sel], z_true[sel], rtol=1e-9)
    assert np.all(np.isnan(d[rays[..., 1] < 0]))  # sky


def test_sphere_silhouette_area_and_depth():
    cam = KINECT_V1_320x240
    R, D = 0.3, 2.0
    V, F = icosphere(4, R, (0, 0, D))  # 5120 faces, camera frame
    d, ti = render_depth(V, F, cam)
    # analytic silhouette: circle of radius f·tan(asin(R/D)) pixels
    alpha = math.asin(R / D)
    area = math.pi * (cam.fx * math.tan(alpha)) ** 2
    measured = np.isfinite(d).sum()
    # the inscribed polyhedron is slightly smaller than the sphere (chord error ≈ 0.1 %)
    assert measured == pytest.approx(area, rel=0.01)
    # depth vs the analytic ray–sphere intersection (tessellation error < 2 mm)
    rays = pixel_rays(cam)
    a = np.sum(rays ** 2, -1)
    b = -2 * D * rays[..., 2]
    disc = b * b - 4 * a * (D * D - R * R)
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    both = np.isfinite(d) & np.isfinite(t)
    assert both.sum() > 0.97 * measured
    # away from the silhouette (where a chord error turns into a long step along a grazing
    # ray) the polyhedron is within a fraction of a millimetre of the sphere
    r_px = np.hypot(*(np.indices(cam.shape) + 0.5 - [[[cam.cy]], [[cam.cx]]]))
    inner = both & (r_px < 0.8 * cam.fx * math.tan(alpha))
    assert np.max(np.abs(d[inner] - t[inner])) < 1e-3
    assert np.max(np.abs(d[both] - t[both])) < 0.03


def _random_soup(rng, n=25):
    """Random overlapping triangles in front of the tiny camera (camera frame)."""
    c = np.column_stack([rng.uniform(-0.6, 0.6, n), rng.uniform(-0.45, 0.45, n),
                         rng.uniform(1.0, 3.0, n)])
    V = (c[:, None, :] + rng.normal(scale=0.35, size=(n, 3, 3)) * [1, 1, 0.4]).reshape(-1, 3)
    F = np.arange(3 * n).reshape(n, 3)
    return V, F


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tri_index_matches_python_raycaster_random_soup(seed):
    rng = np.random.default_rng(seed)
    V, F = _random_soup(rng)
    d, ti = render_depth(V, F, TINY)
    dr, tr, edge = raycast_reference(V, F, TINY)
    sure = ~edge
    assert sure.mean() > 0.95
    np.testing.assert_array_equal(ti[sure], tr[sure])
    hit = sure & (tr >= 0)
    np.testing.assert_allclose(d[hit], dr[hit], rtol=1e-9)
    assert np.all(np.isnan(d[sure & (tr < 0)]))


def test_tri_index_matches_python_raycaster_posed_closed_mesh():
    V, F = icosphere(1, 0.5, (0.1, 0.0, 1.0))  # world frame, 80 faces
    pose = look_at([0.9, -1.6, 1.5], [0.1, 0.0, 1.0])
    d, ti = render_depth(V, F, TINY, pose)
    Vc = pose.world_to_camera(V)
    dr, tr, edge = raycast_reference(Vc, F, TINY)
    sure = ~edge
    np.testing.assert_array_equal(ti[sure], tr[sure])
    hit = sure & (tr >= 0)
    assert hit.sum() > 100
    np.testing.assert_allclose(d[hit], dr[hit], rtol=1e-9)
    # only front faces are ever visible on a closed convex mesh, and culling changes nothing
    d2, ti2 = render_depth(V, F, TINY, pose, cull_backfaces=True)
    np.testing.assert_array_equal(ti, ti2)
    nrm = pixel_normals(ti, V, F, pose)
    assert np.all(np.isnan(nrm[ti < 0]))


def test_coverage_rule_no_cracks_no_double_hits():
    """Grid whose edges (horizontal, vertical, diagonal) pass exactly through pixel centres:
    every centre inside the grid is owned by exactly one triangle."""
    cam = CameraIntrinsics(10.0, 10.0, 5.0, 5.0, 10, 10)
    us = np.array([-0.5, 2.5, 5.5, 7.5, 10.5])  # pixel centres lie on u = k + 0.5
    vs = np.array([-0.5, 1.5, 4.5, 10.5])
    z = 1.0
    V = np.array([[(u - cam.cx) / cam.fx * z, (v - cam.cy) / cam.fy * z, z] for v in vs for u in us])
    F = []
    nu = len(us)
    for r in range(len(vs) - 1):
        for c in range(nu - 1):
            a, b, cc, dd = r * nu + c, r * nu + c + 1, (r + 1) * nu + c + 1, (r + 1) * nu + c
            if (r + c) % 2:
                F += [[a, b, cc], [a, cc, dd]]
            else:
                F += [[a, b, dd], [b, cc, dd]]
    F = np.array(F)
    F[::3] = F[::3, ::-1]  # mixed windings must not matter
    count = np.zeros(cam.shape, int)
    for f in range(len(F)):
        _, ti = render_depth(V, F[f:f + 1], cam)
        count += ti >= 0
    np.testing.assert_array_equal(count, 1)
    _, ti = render_depth(V, F, cam)
    assert np.all(ti >= 0)


def test_watertight_closed_mesh_has_no_holes():
    V, F = icosphere(3, 0.4, (0.0, 0.0, 1.5))
    for k in range(5):
        q = rotations.from_rotvec(np.random.default_rng(k).normal(size=3))
        Vr = rotations.rotate(q, V - [0, 0, 1.5]) + [0, 0, 1.5]
        d, ti = render_depth(Vr, F, KINECT_V1_320x240)
        from scipy import ndimage
        filled = ndimage.binary_fill_holes(ti >= 0)
        assert np.array_equal(filled, ti >= 0)


def test_range_clip_and_nan_vertices():
    cam = KINECT_V1_320x240  # 0.5 … 4.5 m
    V = np.array([[-10, -10, 5.0], [10, -10, 5.0], [10, 10, 5.0], [-10, 10, 5.0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    d, ti = render_depth(V, F, cam)
    assert np.all(np.isnan(d)) and np.all(ti == -1)
    d, ti = render_depth(V, F, cam, clip_range=False)
    np.testing.assert_allclose(d, 5.0)
    V[0] = np.nan
    d, ti = render_depth(V, F, cam, clip_range=False)
    assert set(np.unique(ti)) <= {-1, 1}  # triangle 0 (with the NaN vertex) draws nothing
    with pytest.raises(ValueError):
        render_depth(V, np.array([[0, 1, 7]]), cam)


def test_cube_back_faces_invisible():
    V, F, L = box_per_face(center=(0, 0, 1.0), size=(0.5, 0.5, 0.5))
    # camera off the +x, −y, +z diagonal: sees faces +x (0), −y (3), +z (4)
    pose = look_at([1.5, -2.0, 2.2], [0, 0, 1.0])
    d, ti = render_depth(V, F, KINECT_V1_320x240, pose)
    vis = label_visibility(ti, F, L, n_labels=6)
    np.testing.assert_array_equal(vis, [1, 0, 0, 1, 1, 0])
    vf = visible_faces(ti, len(F))
    assert vf.sum() == 6
    vv = visible_vertices(ti, F, V)
    np.testing.assert_array_equal(vv, np.isin(L, [0, 3, 4]))
    counts = face_pixel_counts(ti, len(F))
    assert counts.sum() == (ti >= 0).sum()
    # an absent label gives NaN
    assert np.isnan(label_visibility(ti, F, L, n_labels=7)[6])
    # per-pixel normals point towards the camera
    nrm = pixel_normals(ti, V, F, pose)
    P = pixel_rays(KINECT_V1_320x240)
    m = ti >= 0
    assert np.all(np.sum(nrm[m] * P[m], -1) < 0)


def test_occlusion_partial_visibility():
    """A small cube hidden behind a bigger one has visibility 0; moved aside, 1/3."""
    Vb, Fb, Lb = box_per_face(center=(0, 0, 2.0), size=(1, 1, 0.2))
    Vs, Fs, Ls = box_per_face(center=(0, 0, 3.0), size=(0.2, 0.2, 0.2))
    V = np.vstack([Vb, Vs])
    F = np.vstack([Fb, Fs + len(Vb)])
    L = np.concatenate([np.zeros(len(Vb), int), np.ones(len(Vs), int)])
    _, ti = render_depth(V, F, KINECT_V1_320x240)
    assert label_visibility(ti, F, L)[1] == 0.0
    Vs2 = Vs + [0.9, 0, 0]
    _, ti = render_depth(np.vstack([Vb, Vs2]), F, KINECT_V1_320x240)
    # off to the right of the optical axis the small cube shows its −z (front) and −x (left)
    # faces: 8 of its 24 vertices
    assert label_visibility(ti, F, L)[1] == pytest.approx(8 / 24)


def test_out_buffers_and_pose_tuple():
    V, F = icosphere(1, 0.5, (0, 0, 2.0))
    cam = KINECT_V1_320x240
    out = (np.empty(cam.shape), np.empty(cam.shape, np.int32))
    d, ti = render_depth(V, F, cam, (rotations.identity(), np.zeros(3)), out=out)
    assert d is out[0] and ti is out[1]
    d2, ti2 = render_depth(V, F, cam, CameraPose())
    np.testing.assert_array_equal(ti, ti2)


def test_matches_trimesh_ray_caster_if_installed():
    """Optional third-party cross-check (skipped without trimesh + embreex/rtree)."""
    trimesh = pytest.importorskip("trimesh")
    if not trimesh.ray.has_embree:
        pytest.importorskip("rtree")
    V, F = icosphere(3, 0.5, (0.0, 0.0, 1.0))
    V = V * [1.0, 0.6, 1.4]
    pose = look_at([0.7, -2.2, 1.6], [0.0, 0.0, 1.0])
    cam = KINECT_V1_320x240
    d, ti = render_depth(V, F, cam, pose)
    rays = pixel_rays(cam).reshape(-1, 3) @ pose.R.T
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    mesh = trimesh.Trimesh(V, F, process=False)
    loc, iray, itri = mesh.ray.intersects_location(np.tile(pose.t, (len(rays), 1)), rays,
                                                   multiple_hits=False)
    zt = np.full(len(rays), np.nan)
    tt = np.full(len(rays), -1)
    zt[iray] = (loc - pose.t) @ pose.R[:, 2]
    tt[iray] = itri
    zt, tt = zt.reshape(cam.shape), tt.reshape(cam.shape)
    either = np.isfinite(d) | np.isfinite(zt)
    assert np.mean(ti[either] == tt[either]) > 0.995
    both = np.isfinite(d) & np.isfinite(zt)
    assert np.max(np.abs(d[both] - zt[both])) < 1e-4  # Embree works in float32


def test_face_indices_must_be_integers():
    V, F = icosphere(1, 0.5, (0, 0, 2.0))
    cam = KINECT_V1_320x240
    _, ti = render_depth(V, F, cam)
    _, ti_f = render_depth(V, F.astype(float), cam)  # integral floats: same mesh
    np.testing.assert_array_equal(ti, ti_f)
    Fb = F.astype(float)
    Fb[3, 1] += 0.5
    with pytest.raises(ValueError, match="integer"):
        render_depth(V, Fb, cam)
    # no vertices, no labels: an empty visibility vector rather than a crash
    assert label_visibility(ti, np.zeros((0, 3), int), np.zeros(0, int)).shape == (0,)
