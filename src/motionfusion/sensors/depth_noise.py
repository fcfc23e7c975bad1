"""Depth-sensor models: structured light (Kinect v1) and time of flight (SR4000).

Both take an ideal depth image (e.g. from :func:`~.raster.render_depth`), the camera
intrinsics and a seeded :class:`numpy.random.Generator`, and return what the sensor would
report: depth (z, metres) with NaN where it reports nothing. Parameters live in small frozen
dataclasses, :class:`StructuredLightModel` and :class:`TofModel`; :func:`simulate_depth_sensor`
switches between them. Nothing is global; the same generator state gives the same image.

Structured light (thesis §2.3.2, Fig. 2.9/2.10c)
------------------------------------------------
The Kinect v1 triangulates a projected speckle pattern against the IR camera over a baseline
``b ≈ 7.5 cm`` and reports disparity ``d = f b / z`` in steps of 1/8 pixel, correlating 9×9
(or 9×7) windows (ROS ``kinect_calibration/technical``, Konolige & Mihelich). Hence

* **quantization**: ``z = f b / (q·round(d/q))`` with ``q = 1/8`` px; the depth step grows
  with the square of the distance, ``Δz ≈ q z² / (f b)`` (≈2.9 mm at 1 m, ≈46 mm at 4 m with
  f = 580 px, b = 7.5 cm; cf. the 7 cm resolution at 5 m reported by Khoshelham & Elberink,
  *Sensors* 12(2):1437–1454, 2012);
* **random error**: disparity noise of σ_d = 1/16 px (half a disparity step) gives
  ``σ_z = σ_d z² / (f b) ≈ 1.43·10⁻³ z²`` m, the theoretical model that Khoshelham & Elberink
  (2012) fit to their measurements (σ_z = (m / f b) z² σ_d' with m/fb = 2.85·10⁻³ m⁻¹,
  σ_d' = 0.5) — a few mm at 1 m and ≈4 cm at 5 m;
* **cloudy** appearance: most of that disparity noise is spatially correlated — the
  correlation window shares speckles between neighbouring pixels — modelled as white noise
  low-pass filtered with a Gaussian of ``cloud_sigma_px`` pixels (renormalised to unit
  variance) and mixed with a white part; ``cloud_fraction`` is the correlated share of the
  variance (our choice, not a published number);
* **angle-dependent noise** (optional): the incidence-angle term of Nguyen, Izadi & Lovell
  (3DIMPVT 2012), ``0.0001/√z · θ²/(π/2 − θ)²`` m at incidence angle θ (θ capped at 80°, past
  the range of their fit; beyond that the grazing dropout takes over). Nguyen et al. add it to
  their axial σ; here it is an independent Gaussian error on top of the disparity noise, so
  the *variances* add (σ² = σ_z² + σ_θ²);
* **missing pixels**: (i) *projector shadow*: surface points the projector cannot see,
  found by a sweep along each image row (the epipolar lines are rows), see
  :func:`projector_shadow_mask`; (ii) *depth discontinuities*: the correlation window
  straddling a silhouette fails, modelled as random dropout (probability ``edge_dropout``)
  within ``edge_width_px`` pixels of a depth jump; (iii) *grazing angles*: dropout
  probability rising linearly from 0 at ``grazing_start_deg`` to 1 at ``grazing_stop_deg``
  of incidence (the pattern is too stretched to match);
* **range**: outside ``[near, far]`` of the intrinsics nothing is reported.

Pixel-scale parameters (``cloud_sigma_px``, ``edge_width_px``) are given at the native
640×480 resolution (focal length ``focal_px``) and scaled by ``fx / focal_px`` for other
output resolutions; the disparity quantum is always that of the native sensor.

Time of flight (thesis §2.3.1, eq. 2.19–2.26)
---------------------------------------------
The emitted light is modulated with ``s(t) = cos ωt``, ``ω = 2π f_mod`` (2.19–2.20); a pixel
receives ``r(t) = b + a cos(ωt + φ)`` (2.21) and samples the correlation
``m(τ) = (a/2) cos(ωτ + φ)`` (2.22–2.24) at ``ωτ_k = kπ/2``, k = 0…3, on top of an offset
(ambient light plus the mean of the active light):

.. math::  A_k = B + S \\cos(φ + kπ/2), \\qquad
           φ = \\operatorname{atan2}(A_3 − A_1, A_0 − A_2) \\bmod 2π, \\qquad
           r = \\frac{c}{4π f_{mod}} φ

(2.25–2.26; A, B, C, D of the thesis are A_0…A_3, S = a/2). The phase of a target at
distance r is ``φ = 4π f_mod r / c``; it wraps, so distances are only known modulo
``c / (2 f_mod)`` (5.0 m at 30 MHz, 10 m at 15 MHz; the thesis's interval bound
``c/(4π f_mod)`` is the factor in front of φ, the interval is [0, 2π)·that).

* **amplitude**: ``S = amplitude_1m · ρ · cos θ / r²`` photo-electrons (Lambertian target of
  reflectivity ρ, co-located source), offset ``B = ambient + S / modulation_contrast``;
* **shot noise**: each sample is Poisson(A_k) electrons plus Gaussian read noise (above
  ``gaussian_shot_above`` = 1000 e⁻ the Gaussian N(A_k, A_k) stands in for the Poisson law,
  and the noise of the two differences that give the phase is drawn directly), so
  ``σ_φ ≈ √B / (√2 S)`` and ``σ_r = c σ_φ / (4π f_mod)``: the noise shrinks as the amplitude
  grows (:func:`tof_range_sigma`). The default amplitudes give σ_r ≈ 3.4 mm at 1.3 m and
  ≈5.4 mm at 2 m on a white target, the few-millimetre repeatability reported for the
  SR4000 (e.g. Chiabrando et al., *Sensors* 9(12):10080–10096, 2009: ≈4 mm at 1.3 m);
  they are a plausible operating point, not a calibration;
* **flying pixels**: a pixel integrates light from its whole footprint. Rendering the ideal
  depth at ``supersample`` × the resolution and summing the sub-pixel phasors
  ``S_i e^{iφ_i}`` (and offsets) before sampling mixes foreground and background at
  silhouettes, giving depths in between (thesis Fig. 2.10a). An optional Gaussian blur of
  the phasors (``mixing_sigma_px``) models lens scattering on top;
* **confidence**: pixels whose recovered amplitude is below ``min_amplitude`` electrons are
  reported as NaN (the SR4000's confidence map plays that role).
* Not modelled: multi-path (thesis Fig. 2.10b), motion artefacts, saturation, systematic
  "wiggling" error, temperature drift.

Implementation
--------------
Sensor simulators (e.g. BlenSor, Gazebo's depth-camera plugins) are whole applications, not
functions on a depth image with these physics, so the per-pixel work is our own: numba kernels in :mod:`._depth_noise_kernels` (normals,
discontinuities, shadow sweep, edge band; ToF phasors, demodulation). Structured light works
in the bounding box of the finite pixels (a rendered body fills ~5 % of a frame) but keeps
every random draw full frame and in the original order, so a seed gives bit-for-bit the image
of the straightforward full-frame NumPy version (kept as a twin in the tests); what remains is
mostly drawing the three normal fields. ToF's reference stream (Poisson per sample) is
``gaussian_shot_above=math.inf``. At 640×480 on one core: structured light ≈ 15 ms per body
frame (was ≈ 110 ms), ToF ≈ 11 ms (was ≈ 113 ms); see ``benchmarks/bench_body_depth.py``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from .depth_camera import SPEED_OF_LIGHT, CameraIntrinsics, incidence_cosine
from ..errors import ParameterError
from . import _depth_noise_kernels as _k

__all__ = [
    "StructuredLightModel", "TofModel", "simulate_depth_sensor",
    "simulate_structured_light", "disparity_from_depth", "depth_from_disparity",
    "quantize_depth", "depth_quantization_step", "structured_light_sigma",
    "projector_shadow_mask", "depth_discontinuities", "correlated_noise",
    "simulate_tof", "tof_phase", "tof_samples", "tof_demodulate", "tof_distance",
    "unambiguous_range", "tof_range_sigma", "tof_amplitude", "noise_model", "NOISES",
]

#: names of the sensor models :func:`noise_model` makes (the CLI's ``--noise``)
NOISES = ("none", "structured-light", "tof")


# =========================================================================== structured light
@dataclass(frozen=True)
class StructuredLightModel:
    """Parameters of the structured-light (Kinect v1) sensor model; see the module docstring.

    Parameters
    ----------
    baseline : float
        Projector–camera baseline in metres (7.5 cm, ROS kinect_calibration).
    focal_px : float
        Focal length (px) at which the sensor measures disparity (native 640×480: 580 px).
    subpixel : float
        Disparity quantum in pixels (1/8, ROS kinect_calibration). 0 disables quantization.
    sigma_disparity : float
        Standard deviation of the disparity noise in native pixels (1/16 px → σ_z ≈
        1.43e-3 z², Khoshelham & Elberink 2012). 0 disables the noise.
    cloud_fraction : float
        Share of the disparity-noise variance that is spatially correlated (0…1).
    cloud_sigma_px : float
        Correlation length of the "cloudy" part (Gaussian σ, native pixels).
    angle_noise : bool
        Add the incidence-angle term of Nguyen et al. (2012).
    projector_side : int
        +1 if the projector sits at +x of the IR camera in the camera frame (Kinect v1: the
        projector is at the camera's right looking out, so shadows fall left of objects),
        −1 for the mirror layout, 0 disables shadowing.
    edge_jump : float
        Relative depth jump |Δz| / z between neighbours that counts as a discontinuity.
    edge_width_px : float
        Dropout band half-width around discontinuities (native pixels; the 9×9 window
        reaches ±4 px, the default 2 px is milder).
    edge_dropout : float
        Probability that a pixel in that band is missing.
    grazing_start_deg, grazing_stop_deg : float
        Incidence angles where grazing dropout starts (probability 0) and becomes certain.
    """

    baseline: float = 0.075
    focal_px: float = 580.0
    subpixel: float = 1.0 / 8.0
    sigma_disparity: float = 1.0 / 16.0
    cloud_fraction: float = 0.7
    cloud_sigma_px: float = 3.0
    angle_noise: bool = True
    projector_side: int = 1
    edge_jump: float = 0.04
    edge_width_px: float = 2.0
    edge_dropout: float = 0.5
    grazing_start_deg: float = 70.0
    grazing_stop_deg: float = 85.0

    def ideal(self) -> "StructuredLightModel":
        """Same geometry with every random effect off (quantization and shadows stay)."""
        return replace(self, sigma_disparity=0.0, angle_noise=False, edge_dropout=0.0,
                       grazing_start_deg=90.0, grazing_stop_deg=91.0)


def disparity_from_depth(depth, focal_px: float, baseline: float) -> np.ndarray:
    """Disparity ``d = f b / z`` in pixels (NaN propagates; z ≤ 0 gives NaN)."""
    z = np.asarray(depth, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(z > 0, focal_px * baseline / z, np.nan)


def depth_from_disparity(disparity, focal_px: float, baseline: float) -> np.ndarray:
    """Depth ``z = f b / d`` in metres (d ≤ 0 or NaN gives NaN)."""
    d = np.asarray(disparity, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d > 0, focal_px * baseline / d, np.nan)


def quantize_depth(depth, *, focal_px: float = 580.0, baseline: float = 0.075,
                   subpixel: float = 1.0 / 8.0) -> np.ndarray:
    """Depth after rounding disparity to multiples of ``subpixel`` pixels (NaN kept)."""
    if subpixel <= 0:
        return np.asarray(depth, dtype=float).copy()
    d = disparity_from_depth(depth, focal_px, baseline)
    return depth_from_disparity(np.round(d / subpixel) * subpixel, focal_px, baseline)


def depth_quantization_step(z, *, focal_px: float = 580.0, baseline: float = 0.075,
                            subpixel: float = 1.0 / 8.0) -> np.ndarray:
    """Spacing of representable depths near ``z``: ``Δz ≈ q z² / (f b)`` (first order)."""
    z = np.asarray(z, dtype=float)
    return subpixel * z * z / (focal_px * baseline)


def structured_light_sigma(z, *, model: StructuredLightModel = StructuredLightModel()):
    """Axial noise σ_z = σ_d z² / (f b) of the model at depth ``z`` (no angle term)."""
    z = np.asarray(z, dtype=float)
    return model.sigma_disparity * z * z / (model.focal_px * model.baseline)


def correlated_noise(shape, sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-variance, zero-mean Gaussian noise with Gaussian autocorrelation of ``sigma_px``.

    White noise filtered by a Gaussian kernel (``scipy.ndimage.gaussian_filter``, reflecting
    borders) and divided by the kernel's L2 norm, so every pixel has variance 1 (exactly, up
    to the border treatment). ``sigma_px <= 0`` returns white noise.
    """
    w = rng.standard_normal(shape)
    if sigma_px <= 0:
        return w
    out = ndimage.gaussian_filter(w, sigma_px, mode="reflect")
    # L2 norm of the (separable, truncated) kernel: filter a unit impulse
    return out / _gauss_l2(sigma_px, len(shape))


def depth_discontinuities(depth, rel_jump: float) -> np.ndarray:
    """Pixels with a 4-neighbour whose depth differs by more than ``rel_jump·z``, or whose
    4-neighbour has no measurement (silhouette against nothing). NaN pixels are False."""
    z = np.asarray(depth, dtype=float)
    valid = np.isfinite(z)
    out = np.zeros(z.shape, dtype=bool)
    for axis in (0, 1):
        a = np.swapaxes(z, 0, axis)
        o = np.swapaxes(out, 0, axis)
        va = np.swapaxes(valid, 0, axis)
        with np.errstate(invalid="ignore"):
            jump = np.abs(a[1:] - a[:-1]) > rel_jump * np.fmin(a[1:], a[:-1])
        jump |= va[1:] != va[:-1]
        o[1:] |= jump
        o[:-1] |= jump
    return out & valid


def projector_shadow_mask(depth, intrinsics: CameraIntrinsics, *, baseline: float = 0.075,
                          projector_side: int = 1) -> np.ndarray:
    """Pixels whose surface point the projector cannot see (occluded from the projector).

    The projector sits at ``projector_side·baseline`` along the camera x axis, so with rows as
    epipolar lines the point seen at column u with disparity ``d = f_x b / z`` lies on projector
    column ``u_p = u − s·d`` (s = ±1). Surfaces the projector lights keep their left-to-right
    order, so for s = +1 a pixel is shadowed iff a pixel further right has an equal or smaller
    ``u_p`` (a closer surface covers it from the projector): ``u_p(j) ≥ min_{k>j} u_p(k)``,
    one reverse cumulative minimum per row (mirror image for s = −1). For s = +1 shadows
    therefore fall on the background just left of foreground objects, about
    ``f_x b (1/z_fg − 1/z_bg)`` pixels wide. NaN pixels are never shadowed and cast no
    shadow.
    """
    if projector_side == 0:
        return np.zeros(np.shape(depth), dtype=bool)
    z = np.asarray(depth, dtype=float)
    d = disparity_from_depth(z, intrinsics.fx, baseline)
    u = np.arange(z.shape[1]) + 0.5
    if projector_side > 0:
        up = np.where(np.isfinite(d), u[None, :] - d, np.inf)
        # min over k > j: reverse cumulative minimum, shifted by one
        rev = np.minimum.accumulate(up[:, ::-1], axis=1)[:, ::-1]
        later = np.concatenate([rev[:, 1:], np.full((z.shape[0], 1), np.inf)], axis=1)
        shadow = up >= later
    else:
        up = np.where(np.isfinite(d), u[None, :] + d, -np.inf)
        cm = np.maximum.accumulate(up, axis=1)
        earlier = np.concatenate([np.full((z.shape[0], 1), -np.inf), cm[:, :-1]], axis=1)
        shadow = up <= earlier
    return shadow & np.isfinite(z)


def simulate_structured_light(depth, intrinsics: CameraIntrinsics, rng: np.random.Generator,
                              *, model: StructuredLightModel = StructuredLightModel(), normals=None,
                              return_masks: bool = False):
    """What a structured-light sensor reports for the ideal depth image ``depth``.

    Parameters
    ----------
    depth : (H, W) float
        Ideal depth (z, metres), NaN where nothing is seen.
    intrinsics : CameraIntrinsics
        Output camera (its ``near``/``far`` are the working range).
    rng : numpy.random.Generator
    model : StructuredLightModel
    normals : (H, W, 3) float, optional
        Camera-frame surface normals (e.g. :func:`~.raster.pixel_normals`); estimated from
        ``depth`` by :func:`~.depth_camera.normals_from_depth` if omitted.
    return_masks : bool
        Also return a dict of the boolean masks ``shadow``, ``edge``, ``grazing``, ``range``
        (pixels removed by each effect).

    Returns
    -------
    (H, W) float depth in metres with NaN for missing pixels [, masks].
    """
    z = np.ascontiguousarray(depth, dtype=float)
    if z.shape != intrinsics.shape:
        raise ParameterError(f"depth shape {z.shape} does not match camera {intrinsics.shape}")
    m = model
    random = m.sigma_disparity > 0 or m.angle_noise or m.edge_dropout > 0 \
        or m.grazing_start_deg < 90.0
    if random and rng is None:
        raise ParameterError("this StructuredLightModel has random effects: pass a "
                         "numpy.random.Generator (or use model.ideal())")
    scale = intrinsics.fx / m.focal_px
    # Everything but the projector shadow and the random draws happens in the bounding box
    # of the finite pixels (every pixel outside is NaN in the output); the draws stay full
    # frame, in the original order, so a seed gives the same image as the full-frame version.
    fin = np.isfinite(z)
    rows = np.flatnonzero(fin.any(axis=1))
    if rows.size:
        cols = np.flatnonzero(fin[rows[0]:rows[-1] + 1].any(axis=0))
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    else:
        r0 = r1 = c0 = c1 = 0
    box = (slice(r0, r1), slice(c0, c1))
    zb = z[box]
    valid = np.isfinite(zb) & (zb > 0)
    any_valid = bool(valid.any())
    need_angle = m.angle_noise or m.grazing_start_deg < 90.0
    want_disc = m.edge_dropout > 0 and m.edge_width_px > 0
    cosb, disc = _k.sl_geometry(z, _cam(intrinsics), r0, r1, c0, c1, float(m.edge_jump),
                                need_angle and any_valid and normals is None, want_disc)
    theta = None
    if need_angle and any_valid:
        if normals is not None:
            cos = np.clip(incidence_cosine(normals, intrinsics), 0.0, 1.0)[box]
            cosb = np.where(np.isfinite(cos), cos, 1.0)
        theta = np.arccos(cosb)

    # the draws, in the full-frame version's order (only their box is used)
    e2 = np.zeros((0, 0))
    w1 = corr = w3 = u_edge = u_graz = band = e2
    cf = min(max(m.cloud_fraction, 0.0), 1.0)
    if m.sigma_disparity > 0:
        w1 = _box_copy(rng.standard_normal(z.shape), box)
        if cf > 0:
            corr = _correlated_noise_box(z.shape, m.cloud_sigma_px * scale, rng, box)
    angle = m.angle_noise and theta is not None
    if angle:
        w3 = _box_copy(rng.standard_normal(z.shape), box)
    if want_disc and disc.any():
        band = _k.dilate_disk(disc, float(m.edge_width_px * scale))
        u_edge = _box_copy(rng.random(z.shape), box)
    grazing_on = theta is not None and m.grazing_start_deg < 90.0
    if grazing_on:
        u_graz = _box_copy(rng.random(z.shape), box)
    if m.projector_side == 0:
        shadow = np.zeros(z.shape, dtype=bool)
    else:
        shadow = _k.shadow_mask(z, float(intrinsics.fx), float(m.baseline),
                                1 if m.projector_side > 0 else -1)
    t0 = math.radians(m.grazing_start_deg)
    t1 = math.radians(max(m.grazing_stop_deg, m.grazing_start_deg + 1e-6))
    p = _k.SlParams(float(m.focal_px * m.baseline), float(m.sigma_disparity),
                    math.sqrt(1.0 - cf), math.sqrt(cf), float(m.subpixel), bool(angle),
                    math.radians(80.0), float(m.edge_dropout), bool(grazing_on), t0, t1,
                    float(intrinsics.near), float(intrinsics.far))
    outb, edgeb, grazb, rangeb = _k.sl_compose(
        zb, w1, corr, w3, e2 if theta is None else theta, band, u_edge, u_graz, shadow[box], p)
    out = np.full(z.shape, np.nan)
    out[box] = outb
    edge = np.zeros(z.shape, dtype=bool)
    grazing = np.zeros(z.shape, dtype=bool)
    rng_mask = np.zeros(z.shape, dtype=bool)
    edge[box], grazing[box], rng_mask[box] = edgeb, grazb, rangeb
    if return_masks:
        return out, {"shadow": shadow, "edge": edge, "grazing": grazing, "range": rng_mask}
    return out


def _box_copy(a, box):
    """The box of a full-frame draw as its own array (the frame is freed at once: holding five
    full-frame draws alive cost more in fresh-page faults than the copies)."""
    return np.ascontiguousarray(a[box])


def _gauss_l2(sigma_px: float, ndim: int) -> float:
    """L2 norm of ``gaussian_filter``'s truncated kernel in ``ndim`` dimensions."""
    n = int(4 * sigma_px + 0.5) * 2 + 1
    imp = np.zeros(n)
    imp[n // 2] = 1.0
    k = ndimage.gaussian_filter1d(imp, sigma_px, mode="constant")
    return np.sum(k * k) ** (ndim / 2)


def _correlated_noise_box(shape, sigma_px, rng, box):
    """``correlated_noise(shape, sigma_px, rng)[box]`` (same draws, same values) filtering
    only the box and the kernel's reach around it (reflecting borders only at the image's)."""
    w = rng.standard_normal(shape)
    if sigma_px <= 0:
        return w[box]
    R = int(4.0 * sigma_px + 0.5)  # scipy's radius for truncate = 4
    outer = tuple(slice(max(s.start - R, 0), min(s.stop + R, n)) for s, n in zip(box, shape))
    f = ndimage.gaussian_filter(w[outer], sigma_px, mode="reflect")
    inner = tuple(slice(s.start - o.start, s.stop - o.start) for s, o in zip(box, outer))
    return np.ascontiguousarray(f[inner] / _gauss_l2(sigma_px, len(shape)))


# =========================================================================== time of flight
@dataclass(frozen=True)
class TofModel:
    """Parameters of the four-sample continuous-wave ToF model; see the module docstring.

    Parameters
    ----------
    f_mod : float
        Modulation frequency in Hz (SR4000 default 30 MHz → 5.0 m unambiguous range).
    amplitude_1m : float
        Sample amplitude S (electrons) of a white (ρ = 1) target at 1 m, normal incidence.
    ambient : float
        Offset electrons per sample from background light.
    modulation_contrast : float
        S / (mean active signal); the active light adds ``S / contrast`` to the offset.
    read_noise : float
        Gaussian read noise per sample, electrons rms.
    shot_noise : bool
        Poisson statistics of every sample. With ``read_noise = 0`` and ``shot_noise=False``
        the model is deterministic (wrap-around and mixing only).
    min_amplitude : float
        Pixels whose recovered amplitude is below this (electrons) are reported as NaN. With
        no return the recovered amplitude is ½·Rayleigh(σ = √(2B)), which exceeds t with
        probability exp(−t²/B): ≈ 2·10⁻⁹ for the default t = 200 e⁻ at B = 2000 e⁻.
    mixing_sigma_px : float
        Gaussian blur (output pixels) of the phasors: lens scattering / crosstalk.
    gaussian_shot_above : float
        Samples whose expected count λ is at least this many electrons draw their shot noise
        from the Gaussian N(λ, λ) instead of Poisson(λ): same mean and variance, skewness
        1/√λ ≤ 3 % at the default 1000 e⁻, and one normal draw instead of a Poisson draw plus
        one (the Poisson draws were a third of the model's time). With the default
        ``ambient`` every sample is above it. The noise of the two differences
        ``A_3 − A_1``, ``A_0 − A_2`` that give phase and amplitude is drawn directly (two
        normals per pixel, four with ``return_details``; see
        ``_depth_noise_kernels.tof_finish``). ``math.inf`` instead draws Poisson everywhere
        and read noise per sample: the random stream (and output, to round-off) of the
        reference implementation, about 3× slower.
    """

    f_mod: float = 30e6
    amplitude_1m: float = 5.0e4
    ambient: float = 2.0e3
    modulation_contrast: float = 1.0
    read_noise: float = 10.0
    shot_noise: bool = True
    min_amplitude: float = 200.0
    mixing_sigma_px: float = 0.0
    gaussian_shot_above: float = 1000.0

    def ideal(self) -> "TofModel":
        """Same model without noise (and without the amplitude threshold)."""
        return replace(self, read_noise=0.0, shot_noise=False, min_amplitude=0.0)


def unambiguous_range(f_mod: float) -> float:
    """Largest distance measured without wrap-around, ``c / (2 f_mod)`` (m)."""
    return SPEED_OF_LIGHT / (2.0 * f_mod)


def tof_phase(distance, f_mod: float) -> np.ndarray:
    """Phase offset ``φ = 4π f_mod r / c`` (rad, not wrapped) of a target at distance r."""
    return 4.0 * np.pi * f_mod * np.asarray(distance, dtype=float) / SPEED_OF_LIGHT


def tof_distance(phase, f_mod: float) -> np.ndarray:
    """Thesis eq. 2.26: ``Δx = c φ / (4π f_mod)``."""
    return SPEED_OF_LIGHT * np.asarray(phase, dtype=float) / (4.0 * np.pi * f_mod)


def tof_samples(phase, amplitude, offset, *, rng: np.random.Generator | None = None,
                read_noise: float = 0.0, shot_noise: bool = True) -> np.ndarray:
    """The four correlation samples ``A_k = B + S cos(φ + kπ/2)``, k = 0…3 (eq. 2.24).

    Parameters
    ----------
    phase, amplitude, offset : arrays (broadcast)
        φ (rad), S and B in electrons (B ≥ S keeps the samples non-negative).
    rng : numpy.random.Generator, optional
        If given, add shot noise (Poisson) and Gaussian ``read_noise``; else noiseless.

    Returns
    -------
    (4, ...) float array: A_0 … A_3 (the thesis's A, B, C, D).
    """
    phase, amplitude, offset = np.broadcast_arrays(
        np.asarray(phase, dtype=float), np.asarray(amplitude, dtype=float),
        np.asarray(offset, dtype=float))
    k = np.arange(4).reshape((4,) + (1,) * phase.ndim)
    s = offset[None] + amplitude[None] * np.cos(phase[None] + k * (np.pi / 2))
    if rng is None:
        return s
    s = np.maximum(s, 0.0)
    if shot_noise:
        s = rng.poisson(s).astype(float)
    if read_noise > 0:
        s = s + read_noise * rng.standard_normal(s.shape)
    return s


def tof_demodulate(samples):
    """Phase, amplitude and offset from the four samples (thesis eq. 2.25).

    ``φ = atan2(A_3 − A_1, A_0 − A_2)`` mapped to [0, 2π); ``S = ½·√((A_3 − A_1)² +
    (A_0 − A_2)²)``; ``B = mean(A_k)``.
    """
    A0, A1, A2, A3 = np.asarray(samples, dtype=float)
    q = A3 - A1
    i = A0 - A2
    phi = np.mod(np.arctan2(q, i), 2.0 * np.pi)
    phi = np.where(phi >= 2.0 * np.pi, 0.0, phi)  # mod can round up to 2π
    return phi, 0.5 * np.hypot(q, i), 0.25 * (A0 + A1 + A2 + A3)


def tof_range_sigma(amplitude, offset, f_mod: float, *, read_noise: float = 0.0) -> np.ndarray:
    """Shot-noise-limited range σ (m): ``c/(4π f_mod) · √(B + σ_read²) / (√2 S)``."""
    S = np.asarray(amplitude, dtype=float)
    B = np.asarray(offset, dtype=float)
    with np.errstate(divide="ignore"):
        return SPEED_OF_LIGHT / (4 * np.pi * f_mod) * np.sqrt(B + read_noise ** 2) / (np.sqrt(2) * S)


def tof_amplitude(distance, *, model: TofModel = TofModel(), reflectivity=1.0, cos_incidence=1.0):
    """Sample amplitude S = amplitude_1m · ρ · cos θ / r² (electrons); 0 where r is NaN."""
    r = np.asarray(distance, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        S = model.amplitude_1m * np.asarray(reflectivity, float) * np.asarray(cos_incidence, float) / (r * r)
    return np.where(np.isfinite(S) & (r > 0), S, 0.0)


def simulate_tof(depth, intrinsics: CameraIntrinsics, rng: np.random.Generator,
                 *, model: TofModel = TofModel(), supersample: int = 1, reflectivity=1.0,
                 normals=None, return_details: bool = False):
    """What a continuous-wave ToF camera reports for the ideal depth image ``depth``.

    Parameters
    ----------
    depth : (H·k, W·k) float
        Ideal depth (z, metres) rendered with ``intrinsics.scaled(supersample)``; NaN where
        nothing is seen (no light comes back: offset only).
    intrinsics : CameraIntrinsics
        The sensor's (output) intrinsics; its ``near``/``far`` apply to the output.
    rng : numpy.random.Generator
    model : TofModel
    supersample : int
        k ≥ 1 sub-pixels per output pixel and axis. k > 1 produces flying pixels at
        silhouettes by mixing the returns within each pixel.
    reflectivity : float or (H·k, W·k) array
        Target reflectivity ρ (0…1).
    normals : (H·k, W·k, 3) array, optional
        Camera-frame normals at the input resolution for the cos θ amplitude term. If
        omitted cos θ = 1 (normal incidence everywhere).
    return_details : bool
        Also return a dict with ``range`` (measured distance along the ray, wrapped),
        ``amplitude``, ``offset`` and ``samples`` (4, H, W).

    Returns
    -------
    (H, W) float depth (z, metres) with NaN where the amplitude is too low or the measured
    depth is outside ``[near, far]`` [, details].
    """
    k = int(supersample)
    if k < 1:
        raise ParameterError("supersample must be a positive integer")
    fine = intrinsics.scaled(k) if k > 1 else intrinsics
    z = np.asarray(depth, dtype=float)
    if z.shape != fine.shape:
        raise ParameterError(f"depth shape {z.shape} does not match the {k}× supersampled camera "
                         f"{fine.shape}")
    noisy = model.shot_noise or model.read_noise > 0
    if noisy and rng is None:
        raise ParameterError("this TofModel has noise: pass a numpy.random.Generator (or use "
                         "model.ideal())")
    cos = np.broadcast_to(np.float64(1.0), z.shape)
    if normals is not None:
        cos = np.nan_to_num(incidence_cosine(normals, fine), nan=0.0)
    refl = np.broadcast_to(np.asarray(reflectivity, dtype=float), z.shape)
    p = _k.TofParams(float(model.amplitude_1m), float(model.f_mod), float(model.ambient),
                     float(model.modulation_contrast), float(SPEED_OF_LIGHT),
                     float(model.read_noise), float(model.min_amplitude),
                     float(intrinsics.near), float(intrinsics.far))
    # received light per sub-pixel as a phasor; the pixel integrates (averages) its footprint
    Pr, Pi, Boff = _k.tof_phasors(z, refl, cos, _cam(fine), k, p)
    if model.mixing_sigma_px > 0:
        Pr = ndimage.gaussian_filter(Pr, model.mixing_sigma_px)
        Pi = ndimage.gaussian_filter(Pi, model.mixing_sigma_px)
        Boff = ndimage.gaussian_filter(Boff, model.mixing_sigma_px)
    e3 = np.zeros((0, 0, 0))
    s, base, low, noise, split = e3, e3, np.zeros((0, 0, 0), dtype=bool), e3, e3
    use_s = has_low = False
    if noisy and not model.gaussian_shot_above < math.inf:
        # exact model: Poisson draws everywhere, then read noise per sample (tof_samples' stream)
        s = np.maximum(_k.tof_sample_stack(Pr, Pi, Boff), 0.0)
        if model.shot_noise:
            s = rng.poisson(s).astype(float)
        if model.read_noise > 0:
            s = s + model.read_noise * rng.standard_normal(s.shape)
        noisy, use_s = False, True
    elif noisy:
        noise = rng.standard_normal((2,) + Pr.shape)  # A_3 − A_1, A_0 − A_2 (tof_finish)
        if model.shot_noise and _k.tof_min_sample(Pr, Pi, Boff) < model.gaussian_shot_above:
            s = _k.tof_sample_stack(Pr, Pi, Boff)
            low = s < model.gaussian_shot_above
            base = np.zeros(s.shape)
            base[low] = rng.poisson(np.maximum(s[low], 0.0))
            use_s = has_low = True
        if return_details:
            split = rng.standard_normal((2,) + Pr.shape)
    out, rng_m, amp, off, samples = _k.tof_finish(
        Pr, Pi, Boff, s, use_s, base, low, has_low, noise, split, _cam(intrinsics), p,
        bool(model.shot_noise), noisy, bool(return_details))
    if return_details:
        return out, {"range": rng_m, "amplitude": amp, "offset": off, "samples": samples}
    return out


def _cam(c: CameraIntrinsics) -> "_k.CamParams":
    return _k.CamParams(float(c.fx), float(c.fy), float(c.cx), float(c.cy), int(c.height),
                        int(c.width))


# =========================================================================== switch
def noise_model(name: str | None):
    """The sensor model of a ``--noise`` name, with its default parameters.

    Parameters
    ----------
    name : {"none", "structured-light", "tof"} or None
        One of :data:`NOISES`.

    Returns
    -------
    model : StructuredLightModel, TofModel or None
        None (an ideal sensor) for ``"none"`` or None.

    Raises
    ------
    ParameterError
        For any other name.

    Examples
    --------
    >>> from motionfusion.sensors.depth_noise import noise_model
    >>> type(noise_model("tof")).__name__, noise_model("none")
    ('TofModel', None)
    """
    if name in (None, "none"):
        return None
    if name == "structured-light":
        return StructuredLightModel()
    if name == "tof":
        return TofModel()
    raise ParameterError(f"unknown depth noise {name!r}; expected one of {', '.join(NOISES)}")


def simulate_depth_sensor(depth, intrinsics: CameraIntrinsics, model, rng: np.random.Generator,
                          **kwargs):
    """Apply the sensor ``model`` to an ideal depth image.

    ``model`` is a :class:`StructuredLightModel`, a :class:`TofModel`, or ``None`` (ideal
    sensor: the input with depths outside ``[near, far]`` set to NaN). Extra keyword
    arguments go to :func:`simulate_structured_light` / :func:`simulate_tof`.
    """
    if model is None:
        z = np.array(depth, dtype=float)
        with np.errstate(invalid="ignore"):
            z[(z < intrinsics.near) | (z > intrinsics.far)] = np.nan
        return z
    if isinstance(model, StructuredLightModel):
        return simulate_structured_light(depth, intrinsics, rng, model=model, **kwargs)
    if isinstance(model, TofModel):
        return simulate_tof(depth, intrinsics, rng, model=model, **kwargs)
    raise TypeError(f"unknown sensor model {type(model).__name__}")
