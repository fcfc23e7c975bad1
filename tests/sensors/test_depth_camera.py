"""Camera model: presets, look_at, depth image ↔ point cloud, uint16 mm, normals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from motionfusion import rotations
from motionfusion.sensors.depth_camera import (
    CameraIntrinsics, CameraPose, depth_from_mm, depth_to_mm, depth_to_points, depth_to_range, incidence_cosine,
    KINECT_V1_320x240, KINECT_V1_640x480, look_at, normals_from_depth, pixel_rays, points_to_depth,
    points_to_pixels, preset, range_to_depth, SR4000
)
from motionfusion.sensors.depth_noise import unambiguous_range


def test_presets_match_documented_values():
    k = KINECT_V1_640x480
    assert (k.width, k.height) == (640, 480)
    assert 575 <= k.fx <= 586 and k.fx == k.fy
    assert (k.near, k.far) == (0.5, 4.5)
    k2 = KINECT_V1_320x240
    assert (k2.width, k2.height, k2.fx, k2.cx, k2.cy) == (320, 240, k.fx / 2, 160.0, 120.0)
    h, v = SR4000.fov_deg
    assert (SR4000.width, SR4000.height) == (176, 144)
    assert h == pytest.approx(43.6) and v == pytest.approx(34.6)
    assert unambiguous_range(30e6) == pytest.approx(4.9965, abs=1e-4)
    assert preset("SR4000") is SR4000
    with pytest.raises(ValueError):
        preset("kinect_v3")


def test_look_at_axes_and_upright_image():
    eye = np.array([1.0, -3.0, 1.5])
    target = np.array([0.0, 0.0, 1.0])
    pose = look_at(eye, target)
    R = pose.R
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    np.testing.assert_allclose(R[:, 2], fwd, atol=1e-12)
    assert abs(R[:, 0] @ [0, 0, 1]) < 1e-12  # image x is horizontal
    cam = KINECT_V1_320x240
    u, v, z = points_to_pixels(target, cam, pose)
    assert u == pytest.approx(cam.cx) and v == pytest.approx(cam.cy)
    u2, v2, _ = points_to_pixels(target + [0, 0, 0.3], cam, pose)
    assert v2 < v  # higher in the world = higher in the image (smaller row)
    # a point to the camera's right (forward × up) lands right of the centre
    u3, _, _ = points_to_pixels(target + 0.3 * R[:, 0], cam, pose)
    assert u3 > u
    with pytest.raises(ValueError):
        look_at([0, 0, 0], [0, 0, 5])  # looking along up


def test_pose_inverse_and_transforms():
    rng = np.random.default_rng(3)
    pose = CameraPose(rotations.from_rotvec(rng.normal(size=3)), rng.normal(size=3))
    p = rng.normal(size=(10, 3))
    np.testing.assert_allclose(pose.world_to_camera(pose.camera_to_world(p)), p, atol=1e-12)
    inv = pose.inverse()
    np.testing.assert_allclose(inv.camera_to_world(p), pose.world_to_camera(p), atol=1e-12)
    np.testing.assert_allclose(pose.matrix[:3, 3], pose.t)


@pytest.mark.parametrize("with_pose", [False, True])
def test_backprojection_projection_round_trip(with_pose):
    rng = np.random.default_rng(0)
    cam = KINECT_V1_320x240
    depth = rng.uniform(0.6, 4.0, cam.shape)
    depth[rng.random(cam.shape) < 0.2] = np.nan
    pose = look_at([0.5, -2.5, 1.3], [0, 0, 1.0]) if with_pose else None
    pts = depth_to_points(depth, cam, pose)
    assert pts.shape == cam.shape + (3,)
    assert np.all(np.isnan(pts[np.isnan(depth)]))
    # projection returns the pixel centres and the depth
    u, v, z = points_to_pixels(pts, cam, pose)
    ok = np.isfinite(depth)
    jj, ii = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    np.testing.assert_allclose(u[ok], jj[ok], atol=1e-9)
    np.testing.assert_allclose(v[ok], ii[ok], atol=1e-9)
    np.testing.assert_allclose(z[ok], depth[ok], rtol=1e-12)
    # splatting the cloud gives the image back, NaN where there was no measurement
    back = points_to_depth(pts, cam, pose)
    np.testing.assert_array_equal(np.isnan(back), np.isnan(depth))
    np.testing.assert_allclose(back[ok], depth[ok], rtol=1e-12)
    flat = depth_to_points(depth, cam, pose, flat=True)
    assert flat.shape == (ok.sum(), 3)


def test_backprojection_formula_single_pixel():
    cam = CameraIntrinsics(500.0, 400.0, 100.0, 80.0, 200, 160)
    depth = np.full(cam.shape, np.nan)
    depth[10, 20] = 2.0
    p = depth_to_points(depth, cam)[10, 20]
    np.testing.assert_allclose(p, [(20.5 - 100) / 500 * 2, (10.5 - 80) / 400 * 2, 2.0])


def test_range_depth_conversion():
    cam = SR4000
    z = np.full(cam.shape, 2.0)
    r = depth_to_range(z, cam)
    assert r.min() == pytest.approx(2.0, rel=1e-3)  # centre pixels: ray ≈ axis
    assert r.max() > 2.2  # corners
    np.testing.assert_allclose(range_to_depth(r, cam), z)


def test_uint16_mm_round_trip():
    rng = np.random.default_rng(1)
    z = rng.uniform(0.3, 8.0, (50, 60))
    z[rng.random(z.shape) < 0.3] = np.nan
    mm = depth_to_mm(z)
    assert mm.dtype == np.uint16
    assert np.all(mm[np.isnan(z)] == 0)
    back = depth_from_mm(mm)
    np.testing.assert_array_equal(np.isnan(back), np.isnan(z))
    assert np.nanmax(np.abs(back - z)) <= 0.0005 + 1e-12
    # every uint16 value survives mm → m → mm exactly
    allv = np.arange(65536, dtype=np.uint16)
    np.testing.assert_array_equal(depth_to_mm(depth_from_mm(allv)), allv)
    # unrepresentable values are "no measurement"
    np.testing.assert_array_equal(depth_to_mm([-1.0, 0.0, 0.0004, 70.0, np.inf]), 0)
    with pytest.raises(TypeError):
        depth_from_mm(np.array([1.5]))


def test_normals_of_tilted_plane_and_incidence():
    cam = KINECT_V1_320x240
    n_true = np.array([0.3, -0.2, -1.0])
    n_true /= np.linalg.norm(n_true)  # faces the camera (n·p < 0 for p on the plane)
    d0 = 2.0  # plane n·p = -d0
    rays = pixel_rays(cam)
    depth = -d0 / (rays @ n_true)
    depth[:, :100] = np.where(depth[:, :100] > 0, depth[:, :100] + 1.0, np.nan)  # a jump
    n = normals_from_depth(depth, cam)
    right = n[:, 110:]
    np.testing.assert_allclose(right.reshape(-1, 3), np.tile(n_true, (right.size // 3, 1)),
                               atol=1e-9)
    # next to the discontinuity the one-sided difference keeps the surface's own normal
    np.testing.assert_allclose(n[5, 100], n_true, atol=1e-9)
    c = incidence_cosine(n, cam)
    cos_true = np.abs((rays / np.linalg.norm(rays, axis=-1, keepdims=True)) @ n_true)
    np.testing.assert_allclose(c[:, 110:], cos_true[:, 110:], atol=1e-9)


def test_intrinsics_scaling():
    k = KINECT_V1_640x480
    s = k.scaled(0.5)
    assert s.shape == (240, 320) and s.fx == 290.0
    # a point projects to the same relative position at both resolutions
    p = np.array([0.3, -0.2, 2.0])
    u1, v1, _ = points_to_pixels(p, k)
    u2, v2, _ = points_to_pixels(p, s)
    assert u2 == pytest.approx(u1 / 2) and v2 == pytest.approx(v1 / 2)
    with pytest.raises(ValueError):
        SR4000.scaled(0.3)
    assert math.isclose(SR4000.scaled(3).fx, 3 * SR4000.fx)


def test_bad_camera_inputs_raise():
    good = dict(fx=500.0, fy=500.0, cx=100.0, cy=80.0, width=200, height=160)
    for bad in (dict(fx=0.0), dict(fy=-1.0), dict(fx=np.nan), dict(cx=np.inf), dict(width=0),
                dict(height=2.5), dict(near=2.0, far=1.0), dict(near=np.nan), dict(far=np.nan)):
        with pytest.raises(ValueError, match="CameraIntrinsics"):
            CameraIntrinsics(**{**good, **bad})
    assert CameraIntrinsics(**{**good, "width": 200.0}).width == 200  # integral floats are fine
    with pytest.raises(ValueError, match="finite"):
        CameraPose([1.0, 0, 0, 0], [np.nan, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        look_at([np.nan, 0, 1], [0, 0, 1])
    with pytest.raises(ValueError, match="negative"):
        depth_from_mm(np.array([1200, -5], dtype=np.int16))
    np.testing.assert_allclose(depth_from_mm(np.array([1200, 0], dtype=np.int32)), [1.2, np.nan])
    with pytest.raises(ValueError, match="single"):
        normals_from_depth(np.ones((2,) + KINECT_V1_320x240.shape), KINECT_V1_320x240)
