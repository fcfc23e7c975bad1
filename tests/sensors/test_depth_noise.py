"""Sensor models: ToF four-sample phase measurement (thesis eq. 2.19–2.26) and structured
light (Kinect v1) quantization, noise, shadows and dropouts."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from motionfusion.sensors.depth_camera import (
    CameraIntrinsics, KINECT_V1_320x240, KINECT_V1_640x480, pixel_rays, range_to_depth, SR4000
)
from motionfusion.sensors.depth_noise import (
    correlated_noise, depth_discontinuities, depth_quantization_step, projector_shadow_mask, quantize_depth,
    simulate_depth_sensor, simulate_structured_light, simulate_tof, structured_light_sigma,
    StructuredLightModel, tof_demodulate, tof_distance, tof_phase, tof_range_sigma, tof_samples, TofModel,
    unambiguous_range
)

WIDE = replace(SR4000, far=20.0, name="sr4000_far")  # SR4000 without the 5 m range cut


def wall(cam, distance):
    """Depth image of a wall perpendicular to the optical axis at range r along the axis."""
    return np.full(cam.shape, float(distance))


# --------------------------------------------------------------------------- ToF
def test_tof_four_samples_recover_phase_exactly():
    phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    s = tof_samples(phi, 100.0, 300.0)
    assert s.shape == (4, 50)
    # thesis eq. 2.24: A = a/2 cos φ, B = −a/2 sin φ, C = −a/2 cos φ, D = a/2 sin φ (+ offset)
    np.testing.assert_allclose(s[0] - 300, 100 * np.cos(phi), atol=1e-9)
    np.testing.assert_allclose(s[1] - 300, -100 * np.sin(phi), atol=1e-9)
    np.testing.assert_allclose(s[3] - 300, 100 * np.sin(phi), atol=1e-9)
    p, a, b = tof_demodulate(s)
    np.testing.assert_allclose(p, phi, atol=1e-12)
    np.testing.assert_allclose(a, 100.0)
    np.testing.assert_allclose(b, 300.0)
    r = np.linspace(0.1, 4.9, 30)
    np.testing.assert_allclose(tof_distance(tof_phase(r, 30e6), 30e6), r)


def test_tof_phase_wraps_at_c_over_2f():
    cam = WIDE
    model = TofModel(f_mod=30e6).ideal()
    z = range_to_depth(np.full(cam.shape, 6.0), cam)  # every pixel 6 m away along its ray
    out, det = simulate_tof(z, cam, np.random.default_rng(0), model=model, return_details=True)
    L = unambiguous_range(30e6)
    np.testing.assert_allclose(det["range"], 6.0 - L, atol=1e-9)  # ≈ 1.0035 m
    assert np.allclose(det["range"], 1.0, atol=0.01)
    # with noise (default SR4000-like model) the wall still reads ≈1 m
    out, det = simulate_tof(z, cam, np.random.default_rng(1), model=TofModel(), return_details=True)
    assert np.nanmedian(det["range"]) == pytest.approx(1.0035, abs=0.01)
    # 15 MHz: 12 m appears at 2 m (thesis §2.3.1)
    z12 = range_to_depth(np.full(cam.shape, 12.0), cam)
    _, det = simulate_tof(z12, cam, None, model=TofModel(f_mod=15e6).ideal(), return_details=True)
    np.testing.assert_allclose(det["range"], 12.0 - unambiguous_range(15e6), atol=1e-9)


def test_tof_noise_shrinks_with_amplitude_and_matches_theory():
    cam = WIDE
    z = range_to_depth(np.full(cam.shape, 2.0), cam)
    stds, predicted = [], []
    for refl in (0.1, 0.4, 1.0):
        m = TofModel(read_noise=0.0, min_amplitude=0.0)
        out, det = simulate_tof(z, cam, np.random.default_rng(7), model=m, reflectivity=refl,
                                return_details=True)
        stds.append(np.std(det["range"] - 2.0))
        S = m.amplitude_1m * refl / 4.0
        predicted.append(tof_range_sigma(S, m.ambient + S, m.f_mod))
    assert stds[0] > stds[1] > stds[2]
    np.testing.assert_allclose(stds, predicted, rtol=0.1)
    # a white target at 2 m has the documented few-millimetre repeatability
    assert 0.002 < stds[2] < 0.008


def test_tof_flying_pixels_at_silhouette():
    cam = CameraIntrinsics(40.0, 40.0, 20.0, 15.0, 40, 30, 0.1, 10.0)
    k = 3
    fine = cam.scaled(k)
    z = np.full(fine.shape, 3.0)
    z[:, : 20 * k + 1] = 1.0  # foreground edge one sub-pixel into output column 20
    out = simulate_tof(z, cam, None, model=TofModel().ideal(), supersample=k)
    # (sub-pixel rays differ slightly in length: a 1e-5 relative blur of flat surfaces)
    assert np.allclose(out[:, :20], 1.0, atol=1e-3) and np.allclose(out[:, 21:], 3.0, atol=1e-3)
    mixed = out[:, 20]
    assert np.all((mixed > 1.05) & (mixed < 2.95))  # neither surface: a flying pixel
    # without supersampling there is no mixing
    z1 = np.full(cam.shape, 3.0)
    z1[:, :20] = 1.0
    out1 = simulate_tof(z1, cam, None, model=TofModel().ideal())
    assert set(np.round(np.unique(out1), 9)) == {1.0, 3.0}
    # nothing seen → no amplitude → no measurement
    znan = np.full(cam.shape, np.nan)
    assert np.all(np.isnan(simulate_tof(znan, cam, np.random.default_rng(0), model=TofModel())))


def test_tof_seeded_and_deterministic():
    z = np.full(SR4000.shape, 1.5)
    a = simulate_tof(z, SR4000, np.random.default_rng(5))
    b = simulate_tof(z, SR4000, np.random.default_rng(5))
    c = simulate_tof(z, SR4000, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


# --------------------------------------------------------------------------- structured light
def test_quantization_step_grows_with_z_squared():
    f, b, q = 580.0, 0.075, 1 / 8
    steps = []
    zs = np.array([0.8, 1.5, 2.5, 3.5, 4.5])
    for z0 in zs:
        zz = np.linspace(z0 * 0.97, z0 * 1.03, 20001)
        levels = np.unique(quantize_depth(zz, focal_px=f, baseline=b, subpixel=q))
        steps.append(np.median(np.diff(levels)))
    steps = np.array(steps)
    ratio = steps / zs ** 2
    np.testing.assert_allclose(ratio, ratio.mean(), rtol=0.04)
    np.testing.assert_allclose(steps, depth_quantization_step(zs, focal_px=f, baseline=b, subpixel=q), rtol=0.04)
    assert 0.002 < depth_quantization_step(1.0) < 0.004  # ≈2.9 mm at 1 m
    # in the full model, ideal (noise-free) output takes only those levels
    cam = KINECT_V1_320x240
    ramp = np.tile(np.linspace(1.0, 4.0, cam.width), (cam.height, 1))
    out = simulate_structured_light(ramp, cam, np.random.default_rng(0),
                                    model=StructuredLightModel().ideal())
    ok = np.isfinite(out)
    d = 580.0 * 0.075 / out[ok]
    np.testing.assert_allclose(d * 8, np.round(d * 8), atol=1e-9)


def test_structured_light_noise_follows_khoshelham():
    cam = KINECT_V1_320x240
    m = StructuredLightModel(subpixel=0.0, angle_noise=False, edge_dropout=0.0,
                             grazing_start_deg=90.0, grazing_stop_deg=91.0, projector_side=0)
    assert structured_light_sigma(1.0, model=m) == pytest.approx(1.43e-3, rel=0.01)
    for z0 in (1.0, 3.0):
        out = simulate_structured_light(wall(cam, z0), cam, np.random.default_rng(2), model=m)
        # pixel-to-pixel std over the frame (the cloudy part makes it slightly biased low)
        assert np.std(out) == pytest.approx(1.43e-3 * z0 ** 2, rel=0.2)
    # the "cloudy" part is spatially correlated; the white part is not
    cloudy = simulate_structured_light(wall(cam, 2.0), cam, np.random.default_rng(3), model=m) - 2.0
    white = simulate_structured_light(wall(cam, 2.0), cam, np.random.default_rng(3),
                                      model=replace(m, cloud_fraction=0.0)) - 2.0

    def lag1(x):
        return np.corrcoef(x[:, 1:].ravel(), x[:, :-1].ravel())[0, 1]

    assert lag1(cloudy) > 0.5 and abs(lag1(white)) < 0.05


def test_correlated_noise_unit_variance():
    n = correlated_noise((300, 300), 3.0, np.random.default_rng(0))
    assert np.std(n) == pytest.approx(1.0, rel=0.1)
    assert abs(np.mean(n)) < 0.1


def test_projector_shadow_left_of_foreground():
    cam = KINECT_V1_640x480
    z = np.full(cam.shape, 3.0)
    z[:, 300:400] = 1.0  # a 1 m board in front of a 3 m wall
    sh = projector_shadow_mask(z, cam, baseline=0.075, projector_side=+1)
    width = 580 * 0.075 * (1 / 1.0 - 1 / 3.0)  # 29 px
    cols = np.flatnonzero(sh[240])
    assert cols.max() == 299  # shadow ends where the board starts
    assert abs(len(cols) - width) <= 1.0
    assert not sh[:, 300:].any()
    # mirror layout casts the shadow on the other side
    sh2 = projector_shadow_mask(z, cam, baseline=0.075, projector_side=-1)
    assert np.flatnonzero(sh2[240]).min() == 400


def test_structured_light_dropouts_edges_grazing_range():
    cam = KINECT_V1_320x240
    z = np.full(cam.shape, 2.5)
    z[80:160, 120:200] = 1.2
    z[:20] = 5.0  # beyond far
    out, masks = simulate_structured_light(z, cam, np.random.default_rng(4),
                                           model=StructuredLightModel(), return_masks=True)
    assert masks["range"][:20].all() and np.isnan(out[:20]).all()
    disc = depth_discontinuities(z, 0.04)
    assert disc[80, 150] and disc[79, 150] and not disc[120, 160]
    # edge dropouts only near discontinuities, at roughly the configured rate
    assert masks["edge"].any()
    from scipy import ndimage
    near = ndimage.distance_transform_edt(~disc) <= 2.0 * cam.fx / 580.0 + 1e-9
    assert not (masks["edge"] & ~near).any()
    frac = masks["edge"][near & np.isfinite(z)].mean()
    assert 0.35 < frac < 0.65
    assert masks["shadow"][100, 100:120].any()  # left of the box
    # grazing: a floor seen at a very flat angle drops out, a frontal wall does not
    rays = pixel_rays(cam)
    with np.errstate(divide="ignore"):
        floor = np.where(rays[..., 1] > 0.01, 0.3 / rays[..., 1], np.nan)  # camera 0.3 m up
    floor[(floor > 4.4)] = np.nan
    _, m2 = simulate_structured_light(floor, cam, np.random.default_rng(5),
                                      model=StructuredLightModel(), return_masks=True)
    far_rows = np.isfinite(floor) & (floor > 2.5)  # incidence > 83°
    assert m2["grazing"][far_rows].mean() > 0.6
    assert not masks["grazing"][120:140, 20:60].any()


def test_switching_models_and_seeding():
    cam = KINECT_V1_320x240
    z = np.full(cam.shape, 2.0)
    ideal = simulate_depth_sensor(z, cam, None, None)
    np.testing.assert_array_equal(ideal, z)
    a = simulate_depth_sensor(z, cam, StructuredLightModel(), np.random.default_rng(9))
    b = simulate_depth_sensor(z, cam, StructuredLightModel(), np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
    zt = np.full(SR4000.shape, 2.0)
    t = simulate_depth_sensor(zt, SR4000, TofModel(), np.random.default_rng(9))
    assert t.shape == SR4000.shape
    with pytest.raises(TypeError):
        simulate_depth_sensor(z, cam, "kinect", np.random.default_rng(0))
    with pytest.raises(ValueError):
        simulate_tof(z, SR4000, np.random.default_rng(0))


def test_structured_light_needs_rng_for_random_effects():
    cam = KINECT_V1_320x240
    z = np.full(cam.shape, 2.0)
    with pytest.raises(ValueError, match="Generator"):
        simulate_structured_light(z, cam, None)
    # the ideal model has no random effect: no generator needed, only quantization remains
    out = simulate_structured_light(z, cam, None, model=StructuredLightModel().ideal())
    np.testing.assert_allclose(out, quantize_depth(z), rtol=1e-12)


def test_noise_model_names_are_the_ones_every_room_takes():
    """One name → model table serves render (body.recording) and scan (shape.scan)."""
    from motionfusion.body import recording
    from motionfusion.errors import ParameterError
    from motionfusion.sensors.depth_noise import NOISES, noise_model
    from motionfusion.shape import scan

    assert noise_model("structured-light") == StructuredLightModel() and noise_model("tof") == TofModel()
    assert noise_model("none") is None and noise_model(None) is None
    assert recording.NOISES == scan.NOISES == NOISES
    assert recording.noise_model is noise_model and scan.sensor_model is noise_model
    with pytest.raises(ParameterError, match="expected one of none, structured-light, tof"):
        noise_model("lidar")
    assert scan.camera_preset("Kinect1-320") == recording.camera_intrinsics("kinect1-320")
