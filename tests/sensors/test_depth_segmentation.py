"""Foreground/background segmentation: RANSAC floor plane, floor removal, background
difference — on a rendered, Kinect-noised scene."""
from __future__ import annotations

import numpy as np
import pytest

from motionfusion.sensors.depth import (
    background_difference_mask, fit_plane_lstsq, fit_plane_ransac, floor_mask, plane_distance,
    segment_foreground
)
from motionfusion.sensors.depth_camera import depth_to_points, KINECT_V1_320x240, look_at
from motionfusion.sensors.depth_noise import simulate_structured_light, StructuredLightModel
from motionfusion.sensors.raster import render_depth


def quad(p0, u, v):
    V = np.array([p0, p0 + u, p0 + u + v, p0 + v], float)
    return V, np.array([[0, 1, 2], [0, 2, 3]])


def box(center, size):
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h + c
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return V, F


def merge(*meshes):
    Vs, Fs, off = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
    return np.vstack(Vs), np.vstack(Fs)


CAM = KINECT_V1_320x240
POSE = look_at([0.4, -2.6, 1.5], [0.0, 0.0, 0.8])
FLOOR = quad(np.array([-4.0, -4.0, 0.0]), np.array([8.0, 0, 0]), np.array([0, 8.0, 0]))
WALL = quad(np.array([-4.0, 2.0, 0.0]), np.array([8.0, 0, 0]), np.array([0, 0, 3.0]))
PERSON = merge(box([0, 0, 0.85], [0.45, 0.3, 1.7]), box([0.0, 0.0, 1.8], [0.2, 0.2, 0.22]))


@pytest.fixture(scope="module")
def scene():
    V, F = merge(FLOOR, WALL, PERSON)
    n_bg = len(FLOOR[1]) + len(WALL[1])
    z, ti = render_depth(V, F, CAM, POSE)
    zb, _ = render_depth(*merge(FLOOR, WALL), CAM, POSE)
    truth = ti >= n_bg
    m = StructuredLightModel()
    noisy = simulate_structured_light(z, CAM, np.random.default_rng(11), model=m)
    noisy_bg = simulate_structured_light(zb, CAM, np.random.default_rng(12), model=m)
    return noisy, noisy_bg, truth


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_plane_fits_on_synthetic_points():
    rng = np.random.default_rng(0)
    n = np.array([0.1, -0.2, 1.0])
    n /= np.linalg.norm(n)
    a = np.cross(n, [1, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    uv = rng.uniform(-2, 2, (2000, 2))
    pts = 0.7 * n + uv[:, :1] * a + uv[:, 1:] * b + rng.normal(scale=0.005, size=(2000, 1)) * n
    outl = rng.uniform(-2, 2, (1500, 3))
    allp = np.vstack([pts, outl, np.full((10, 3), np.nan)])
    nn, d = fit_plane_lstsq(pts, up=n)
    assert nn @ n > np.cos(np.radians(0.2)) and d == pytest.approx(-0.7, abs=2e-3)
    nr, dr, inl = fit_plane_ransac(allp, rng, threshold=0.02, normal_hint=n)
    assert nr @ n > np.cos(np.radians(0.5)) and dr == pytest.approx(-0.7, abs=5e-3)
    assert inl[:2000].mean() > 0.99 and inl[2000:3500].mean() < 0.05 and not inl[3500:].any()
    np.testing.assert_allclose(plane_distance(pts, (nr, dr)), 0, atol=0.03)
    # a non-unit normal still gives distances in metres; a zero normal is an error
    q = np.array([[0.0, 0.0, 1.5]])
    np.testing.assert_allclose(plane_distance(q, ([0, 0, 4.0], -2.0)), [1.0])
    with pytest.raises(ValueError, match="normal"):
        plane_distance(q, ([0, 0, 0], 1.0))
    with pytest.raises(ValueError):
        fit_plane_ransac(allp, rng, normal_hint=[1, 0, 0], max_angle_deg=1.0, n_iter=5)


def test_floor_plane_recovered_from_noisy_scene(scene):
    noisy, _, truth = scene
    pts = depth_to_points(noisy, CAM, POSE).reshape(-1, 3)
    n, d, inl = fit_plane_ransac(pts, np.random.default_rng(1), threshold=0.03,
                                 normal_hint=[0, 0, 1], max_angle_deg=20)
    # the floor is z = 0: normal (0, 0, 1), offset 0
    assert np.degrees(np.arccos(min(1.0, n @ [0, 0, 1]))) < 1.0
    assert abs(d) < 0.01
    # the wall (vertical) is rejected by the tilt constraint even though it is large; of the
    # person only the band within 5 cm of the floor goes (5 cm of 1.7 m ≈ 3 % of its height)
    fm = floor_mask(noisy, CAM, (n, d), POSE, max_distance=0.05)
    assert (fm & truth).sum() / truth.sum() < 0.05


def test_segment_foreground_floor_and_background(scene):
    noisy, noisy_bg, truth = scene
    # floor removal alone leaves the wall: add a distance cut via the background frame
    mask, plane = segment_foreground(noisy, CAM, POSE, background=noisy_bg,
                                     background_threshold=0.1, floor="fit",
                                     floor_distance=0.05, rng=np.random.default_rng(2),
                                     min_blob_px=30, return_floor=True)
    assert plane is not None and plane[0] @ [0, 0, 1] > 0.999
    assert iou(mask, truth) > 0.85
    # background difference alone also finds the person
    bd = background_difference_mask(noisy, noisy_bg, threshold=0.1)
    assert iou(bd, truth) > 0.75
    # NaN is never foreground
    assert not mask[np.isnan(noisy)].any()
    with pytest.raises(ValueError):
        segment_foreground(noisy, CAM, POSE, floor="fit")  # rng missing
