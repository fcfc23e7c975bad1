"""The depth-sensor models' fast paths (numba kernels in ``_depth_noise_kernels``, bounding box,
ToF noise per sample pair) against their plain-NumPy twins: the full-frame implementations the
module had before, kept here. Random scenes and a rendered body (HDM05 clip on the body model,
alone and in front of a wall).

Structured light must be bit-identical for a seed (same draws, same arithmetic). ToF is
compared to round-off for the ideal model and the exact (all-Poisson) model; its default fast
noise (Gaussian shot noise above ``gaussian_shot_above``, drawn per sample pair) has a
different stream, so there the statistics are compared.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from motionfusion.sensors import _depth_noise_kernels as _k
from motionfusion.sensors.depth_camera import (
    CameraIntrinsics, KINECT_V1_320x240, KINECT_V1_640x480, SR4000, depth_to_range, incidence_cosine,
    normals_from_depth, range_to_depth
)
from motionfusion.sensors.depth_noise import (
    _cam, correlated_noise, depth_discontinuities, depth_from_disparity, disparity_from_depth,
    projector_shadow_mask, simulate_structured_light, simulate_tof, StructuredLightModel, tof_amplitude,
    tof_demodulate, tof_distance, tof_phase, tof_samples, TofModel
)


# --------------------------------------------------------------------------- NumPy twins
def twin_structured_light(depth, intrinsics, rng, m=StructuredLightModel(), *, normals=None):
    """The full-frame NumPy implementation (before the kernels); returns (depth, masks)."""
    z = np.asarray(depth, dtype=float)
    scale = intrinsics.fx / m.focal_px
    valid = np.isfinite(z) & (z > 0)
    need_angle = m.angle_noise or m.grazing_start_deg < 90.0
    theta = None
    if need_angle and np.any(valid):
        n = normals_from_depth(z, intrinsics) if normals is None else np.asarray(normals, float)
        cos = np.clip(incidence_cosine(n, intrinsics), 0.0, 1.0)
        theta = np.arccos(np.where(np.isfinite(cos), cos, 1.0))
    d = disparity_from_depth(z, m.focal_px, m.baseline)
    if m.sigma_disparity > 0:
        cf = min(max(m.cloud_fraction, 0.0), 1.0)
        noise = np.sqrt(1.0 - cf) * rng.standard_normal(z.shape)
        if cf > 0:
            noise += np.sqrt(cf) * correlated_noise(z.shape, m.cloud_sigma_px * scale, rng)
        d = d + m.sigma_disparity * noise
    if m.subpixel > 0:
        d = np.round(d / m.subpixel) * m.subpixel
    out = depth_from_disparity(d, m.focal_px, m.baseline)
    if m.angle_noise and theta is not None:
        with np.errstate(invalid="ignore", divide="ignore"):
            th = np.minimum(theta, math.radians(80.0))
            s_ang = 1e-4 / np.sqrt(z) * th ** 2 / (np.pi / 2 - th) ** 2
        out = out + np.where(valid, s_ang, 0.0) * rng.standard_normal(z.shape)
    shadow = projector_shadow_mask(z, intrinsics, baseline=m.baseline, projector_side=m.projector_side)
    edge = np.zeros(z.shape, dtype=bool)
    if m.edge_dropout > 0 and m.edge_width_px > 0:
        disc = depth_discontinuities(z, m.edge_jump)
        if np.any(disc):
            band = (ndimage.distance_transform_edt(~disc) <= m.edge_width_px * scale) & valid
            edge = band & (rng.random(z.shape) < m.edge_dropout)
    grazing = np.zeros(z.shape, dtype=bool)
    if theta is not None and m.grazing_start_deg < 90.0:
        t0 = math.radians(m.grazing_start_deg)
        t1 = math.radians(max(m.grazing_stop_deg, m.grazing_start_deg + 1e-6))
        grazing = valid & (rng.random(z.shape) < np.clip((theta - t0) / (t1 - t0), 0.0, 1.0))
    with np.errstate(invalid="ignore"):
        rng_mask = valid & ((out < intrinsics.near) | (out > intrinsics.far) | ~np.isfinite(out))
    out = np.where(shadow | edge | grazing | rng_mask | ~valid, np.nan, out)
    return out, {"shadow": shadow, "edge": edge, "grazing": grazing, "range": rng_mask}


def twin_tof(depth, intrinsics, rng, model=TofModel(), *, supersample=1, reflectivity=1.0, normals=None):
    """The NumPy ToF implementation (Poisson shot noise everywhere); returns (depth, details)."""
    k = supersample
    fine = intrinsics.scaled(k) if k > 1 else intrinsics
    z = np.asarray(depth, dtype=float)
    r = depth_to_range(z, fine)
    cos = 1.0 if normals is None else np.nan_to_num(incidence_cosine(normals, fine), nan=0.0)
    S = tof_amplitude(r, model=model, reflectivity=reflectivity, cos_incidence=cos)
    P = S * np.exp(1j * tof_phase(np.nan_to_num(r, nan=0.0), model.f_mod))
    Boff = model.ambient + S / model.modulation_contrast
    H, W = intrinsics.shape
    if k > 1:
        P = P.reshape(H, k, W, k).mean(axis=(1, 3))
        Boff = Boff.reshape(H, k, W, k).mean(axis=(1, 3))
    if model.mixing_sigma_px > 0:
        P = ndimage.gaussian_filter(P.real, model.mixing_sigma_px) + \
            1j * ndimage.gaussian_filter(P.imag, model.mixing_sigma_px)
        Boff = ndimage.gaussian_filter(Boff, model.mixing_sigma_px)
    noisy = model.shot_noise or model.read_noise > 0
    samples = tof_samples(np.angle(P), np.abs(P), Boff, rng=rng if noisy else None, read_noise=model.read_noise,
                          shot_noise=model.shot_noise)
    phase, amp, off = tof_demodulate(samples)
    rng_m = tof_distance(phase, model.f_mod)
    out = range_to_depth(rng_m, intrinsics)
    bad = (amp < model.min_amplitude) | (amp <= 0) | (out < intrinsics.near) | (out > intrinsics.far)
    return np.where(bad, np.nan, out), {"range": rng_m, "amplitude": amp, "offset": off, "samples": samples}


# --------------------------------------------------------------------------- inputs
def random_scene(cam, seed, *, holes=True, odd=True, inf=True):
    """Wall + floor-like ramp + boxes at random depths, NaN holes, a few z ≤ 0 / inf pixels."""
    g = np.random.default_rng(seed)
    H, W = cam.shape
    z = np.full((H, W), g.uniform(2.5, 4.4)) + np.linspace(0, g.uniform(-0.5, 0.5), W)[None, :]
    for _ in range(4):
        r0, c0 = g.integers(0, H - 10), g.integers(0, W - 10)
        z[r0:r0 + g.integers(5, H // 2), c0:c0 + g.integers(5, W // 2)] = g.uniform(0.6, 2.5)
    if holes:
        z[g.random((H, W)) < 0.02] = np.nan
        z[: g.integers(0, H // 3)] = np.nan
    if odd:
        idx = g.integers(0, z.size, 6)
        z.flat[idx[:2]] = 0.0
        z.flat[idx[2:4]] = -1.0
        if inf:
            z.flat[idx[4:]] = np.inf
    return z


@pytest.fixture(scope="module")
def body_frames():
    """A rendered body (HDM05 kick on the mean body) at 320×240 and 640×480, alone and in front
    of a wall at 3.6 m."""
    from motionfusion.body import load
    from motionfusion.body.recording import _facing_camera
    from motionfusion.body.retarget import retarget
    from motionfusion.datasets import bundled
    from motionfusion.io.formats import load_motion
    from motionfusion.sensors.raster import render_depth

    body = load()
    m = load_motion(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))
    ch = retarget(m, body).channels
    pose = _facing_camera(body, body.pose(None, ch[:1]).joint_positions)
    F = body.mesh("decimated").faces
    V = body.pose(None, ch[len(ch) // 2], mesh="decimated").vertices
    out = []
    for cam in (KINECT_V1_320x240, KINECT_V1_640x480):
        d = render_depth(V, F, cam, pose, cull_backfaces=True)[0]
        assert 0.01 < np.isfinite(d).mean() < 0.5
        out.append((cam, d))
        out.append((cam, np.fmin(d, 3.6)))
    return out


SL_MODELS = [
    StructuredLightModel(),
    StructuredLightModel(projector_side=-1, cloud_fraction=1.0, edge_width_px=3.5),
    StructuredLightModel(projector_side=0, cloud_fraction=0.0, angle_noise=False),
    StructuredLightModel(sigma_disparity=0.0, subpixel=0.0, edge_dropout=0.0),
    StructuredLightModel().ideal(),
]


def _same_sl(z, cam, model, seed, **kw):
    a, ma = twin_structured_light(z, cam, np.random.default_rng(seed), model, **kw)
    rng = np.random.default_rng(seed)
    b, mb = simulate_structured_light(z, cam, rng, model=model, return_masks=True, **kw)
    np.testing.assert_array_equal(a, b)  # bit-identical, NaN where NaN
    for name in ma:
        np.testing.assert_array_equal(ma[name], mb[name], err_msg=name)
    # the generator is left in the same state (same number of draws)
    r2 = np.random.default_rng(seed)
    twin_structured_light(z, cam, r2, model)
    assert rng.random() == r2.random()


# --------------------------------------------------------------------------- structured light
@pytest.mark.parametrize("mi", range(len(SL_MODELS)))
def test_structured_light_bit_identical_random_scenes(mi):
    for seed, cam in enumerate((KINECT_V1_320x240, CameraIntrinsics(70.0, 70.0, 31.0, 26.0, 61, 47, 0.5, 4.5))):
        _same_sl(random_scene(cam, 10 * mi + seed), cam, SL_MODELS[mi], seed)


def test_structured_light_bit_identical_body(body_frames):
    for k, (cam, z) in enumerate(body_frames):
        for model in SL_MODELS[:3]:
            _same_sl(z, cam, model, k)
    # with given normals, and an empty frame
    cam, z = body_frames[0]
    _same_sl(z, cam, StructuredLightModel(), 3, normals=normals_from_depth(np.fmin(z, 3.0), cam))
    _same_sl(np.full(cam.shape, np.nan), cam, StructuredLightModel(), 4)


def test_structured_light_kernels_against_numpy():
    for seed in range(4):
        cam = KINECT_V1_320x240
        z = random_scene(cam, 100 + seed)
        for side in (1, -1):
            np.testing.assert_array_equal(_k.shadow_mask(z, cam.fx, 0.075, side),
                                          projector_shadow_mask(z, cam, baseline=0.075, projector_side=side))
        H, W = z.shape
        cos, disc = _k.sl_geometry(z, _cam(cam), 0, H, 0, W, 0.04, True, True)
        ref = np.clip(incidence_cosine(normals_from_depth(z, cam), cam), 0.0, 1.0)
        fin = np.isfinite(ref)
        np.testing.assert_array_equal(cos[fin], ref[fin])
        assert np.all(cos[~fin] == 1.0)
        np.testing.assert_array_equal(disc, depth_discontinuities(z, 0.04))
        for r in (1.0, 1.1, 2.0, 3.5):
            np.testing.assert_array_equal(_k.dilate_disk(disc, r),
                                          ndimage.distance_transform_edt(~disc) <= r)


# --------------------------------------------------------------------------- time of flight
TOF_EXACT = replace(TofModel(), gaussian_shot_above=math.inf)


def _close_tof(a, da, b, db, rtol=1e-9):
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a, b, rtol=rtol, atol=1e-12)
    for n in ("range", "amplitude", "offset", "samples"):
        np.testing.assert_allclose(da[n], db[n], rtol=rtol, atol=1e-6, err_msg=n)


@pytest.mark.parametrize("model", [TofModel().ideal(), TOF_EXACT, replace(TOF_EXACT, read_noise=0.0),
                                   replace(TOF_EXACT, shot_noise=False)])
def test_tof_matches_twin_to_roundoff(model, body_frames):
    cases = [(cam, z, 1) for cam, z in body_frames[:2]]
    cam = CameraIntrinsics(40.0, 40.0, 20.0, 15.0, 40, 30, 0.1, 10.0)
    # (no inf pixels: the twin's phasor of an infinitely far point is NaN, Poisson(NaN) fails;
    # the kernel treats it as no return)
    cases.append((cam, random_scene(cam.scaled(3), 7, inf=False), 3))
    for k, (cam, z, ss) in enumerate(cases):
        kw = dict(supersample=ss)
        if ss > 1:
            kw["reflectivity"] = np.random.default_rng(k).uniform(0.2, 1.0, z.shape)
        a, da = twin_tof(z, cam, np.random.default_rng(k), model, **kw)
        b, db = simulate_tof(z, cam, np.random.default_rng(k), model=model, return_details=True, **kw)
        _close_tof(a, da, b, db)
    # mixing blur and given normals
    cam, z = body_frames[0]
    n = normals_from_depth(z, cam)
    m = replace(model, mixing_sigma_px=0.8)
    a, da = twin_tof(z, cam, np.random.default_rng(9), m, normals=n)
    b, db = simulate_tof(z, cam, np.random.default_rng(9), model=m, normals=n, return_details=True)
    _close_tof(a, da, b, db)


def test_tof_fast_noise_has_the_twins_statistics():
    """Gaussian shot noise (per sample pair) against Poisson draws: range σ, mean and the
    no-return amplitude (which sets the dropout) agree within sampling error."""
    cam = replace(SR4000, far=20.0)
    for dist, refl in ((1.3, 1.0), (2.0, 0.3), (4.0, 0.2)):
        z = range_to_depth(np.full(cam.shape, dist), cam)
        _, da = twin_tof(z, cam, np.random.default_rng(1), TofModel(), reflectivity=refl)
        _, db = simulate_tof(z, cam, np.random.default_rng(1), model=TofModel(), reflectivity=refl,
                             return_details=True)
        n = z.size
        sa, sb = np.std(da["range"]), np.std(db["range"])
        assert sb == pytest.approx(sa, rel=5 / math.sqrt(n))  # σ of a std estimate ≈ 1/√(2n)
        assert abs(np.mean(db["range"]) - np.mean(da["range"])) < 5 * sa / math.sqrt(n)
        for key in ("offset", "amplitude"):
            assert np.std(db[key]) == pytest.approx(np.std(da[key]), rel=5 / math.sqrt(n))
        np.testing.assert_allclose(np.std(db["samples"], axis=(1, 2)), np.std(da["samples"], axis=(1, 2)),
                                   rtol=5 / math.sqrt(n))
        # independent samples: correlation between A_1 and A_3 (split from their difference) ≈ 0
        c = np.corrcoef(db["samples"][1].ravel(), db["samples"][3].ravel())[0, 1]
        assert abs(c) < 5 / math.sqrt(n)
    # nothing seen: the recovered amplitude of pure offset noise (½·Rayleigh(√(2B)))
    zn = np.full(cam.shape, np.nan)
    _, da = twin_tof(zn, cam, np.random.default_rng(2), TofModel())
    _, db = simulate_tof(zn, cam, np.random.default_rng(2), model=TofModel(), return_details=True)
    assert np.mean(db["amplitude"]) == pytest.approx(np.mean(da["amplitude"]), rel=5 / math.sqrt(zn.size))


def test_tof_depth_does_not_depend_on_details_and_low_counts_use_poisson():
    cam, z = SR4000, np.full(SR4000.shape, 1.5)
    a = simulate_tof(z, cam, np.random.default_rng(3))
    b, _ = simulate_tof(z, cam, np.random.default_rng(3), return_details=True)
    np.testing.assert_array_equal(a, b)
    # dim light (ambient 20 e⁻, far dark target): samples below the threshold draw Poisson —
    # integer counts, the twin's mean and variance
    m = replace(TofModel(), ambient=20.0, amplitude_1m=200.0, read_noise=0.0, min_amplitude=0.0)
    zf = range_to_depth(np.full(cam.shape, 2.0), cam)
    _, db = simulate_tof(zf, cam, np.random.default_rng(4), model=m, return_details=True)
    _, da = twin_tof(zf, cam, np.random.default_rng(4), m)
    s = db["samples"]
    np.testing.assert_array_equal(s, np.round(s))
    n = zf.size
    np.testing.assert_allclose(s.mean(axis=(1, 2)), da["samples"].mean(axis=(1, 2)), rtol=5 / math.sqrt(n))
    np.testing.assert_allclose(s.var(axis=(1, 2)), da["samples"].var(axis=(1, 2)), rtol=10 / math.sqrt(n))
