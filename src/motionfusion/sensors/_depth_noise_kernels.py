"""Numba kernels of the depth-sensor models (private; API in :mod:`.depth_noise`).

The NumPy versions of these steps built a dozen full-frame temporaries (back-projected cloud,
padded one-sided differences, cross products, norms, (4, H, W) sample stacks) per frame; a
rendered body covers ~5 % of a 640×480 frame. These kernels fuse the per-pixel arithmetic and,
for the structured-light model, visit only the bounding box of the finite pixels. They repeat
the NumPy expressions operation by operation (same order, no fast-math) so the results are the
same up to the last bit where libm and NumPy agree (``atan2``, ``cos``, ``sqrt`` …) — the
random draws stay in :mod:`.depth_noise` (NumPy ``Generator``), unchanged.

Structured light:

* :func:`shadow_mask` — projector shadow, one reverse running minimum per row (full frame);
* :func:`sl_geometry` — incidence cosine from one-sided-difference normals
  (``depth_camera.normals_from_depth`` + ``incidence_cosine``) and the 4-neighbour depth
  discontinuities (``depth_noise.depth_discontinuities``) in a box;
* :func:`dilate_disk` — pixels within a Euclidean radius of a discontinuity (what
  ``distance_transform_edt(~disc) <= r`` selected), in a box;
* :func:`sl_compose` — noise, quantization, angle term, dropouts and range cut from the draws
  (``arccos`` stays in NumPy: its SIMD version differs from libm's in the last bit).

Time of flight:

* :func:`tof_phasors` — per output pixel the mean of its k×k sub-pixel phasors ``S e^{iφ}``
  and offsets;
* :func:`tof_sample_stack` — the four noiseless samples ``B + S cos(φ + kπ/2)``;
* :func:`tof_finish` — noise (Gaussian shot-noise approximation and read noise, given the
  draws; drawn per sample pair, see there), demodulation (eq. 2.25), range → depth and the
  validity test.

Parameters come as the NamedTuples :class:`CamParams`, :class:`SlParams` and
:class:`TofParams`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np


class CamParams(NamedTuple):
    """Pinhole intrinsics (pixels) and image size of the array a kernel works on."""

    fx: float
    fy: float
    cx: float
    cy: float
    height: int
    width: int


class TofParams(NamedTuple):
    """ToF model constants (see ``depth_noise.TofModel``)."""

    amplitude_1m: float
    f_mod: float
    ambient: float
    modulation_contrast: float
    speed_of_light: float
    read_noise: float
    min_amplitude: float
    near: float
    far: float


# ----------------------------------------------------------------------- structured light
@numba.njit(cache=True)
def shadow_mask(z, fx, baseline, side):
    """Projector shadow (see ``depth_noise.projector_shadow_mask``); ``side`` = ±1."""
    H, W = z.shape
    out = np.zeros((H, W), dtype=np.bool_)
    fb = fx * baseline
    for i in range(H):
        if side > 0:
            later = np.inf
            for j in range(W - 1, -1, -1):
                zz = z[i, j]
                up = np.inf
                if zz > 0:
                    d = fb / zz
                    if math.isfinite(d):
                        up = (j + 0.5) - d
                if math.isfinite(zz) and up >= later:
                    out[i, j] = True
                if up < later:
                    later = up
        else:
            earlier = -np.inf
            for j in range(W):
                zz = z[i, j]
                up = -np.inf
                if zz > 0:
                    d = fb / zz
                    if math.isfinite(d):
                        up = (j + 0.5) + d
                if math.isfinite(zz) and up <= earlier:
                    out[i, j] = True
                if up > earlier:
                    earlier = up
    return out


@numba.njit(cache=True)
def sl_geometry(z, cam, r0, r1, c0, c1, rel_jump, want_cos, want_disc):
    """Incidence cosine (clipped to [0, 1], 1 where undefined) and discontinuities in the box
    ``[r0, r1) × [c0, c1)`` of the full image ``z``; returns two box-sized arrays."""
    h = r1 - r0
    w = c1 - c0
    cosb = np.ones((h if want_cos else 0, w if want_cos else 0))
    disc = np.zeros((h if want_disc else 0, w if want_disc else 0), dtype=np.bool_)
    H, W = z.shape
    for i in range(r0, r1):
        ry = (i + 0.5 - cam.cy) / cam.fy
        for j in range(c0, c1):
            zz = z[i, j]
            if not math.isfinite(zz):
                continue
            if want_disc:
                hit = False
                for (a, b) in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                    if a < 0 or a >= H or b < 0 or b >= W:
                        continue
                    zn = z[a, b]
                    if not math.isfinite(zn):
                        hit = True
                        break
                    if abs(zn - zz) > rel_jump * min(zn, zz):
                        hit = True
                        break
                disc[i - r0, j - c0] = hit
            if want_cos:
                # one-sided differences of the back-projected cloud P = z·(rx, ry, 1), as
                # normals_from_depth's diff(): backward if the forward one is missing (NaN or
                # the border) or the backward depth change is smaller; NaN if that is missing
                # (written out: small tuple-returning helpers made this loop ~4× slower)
                rx = (j + 0.5 - cam.cx) / cam.fx
                p0 = rx * zz
                p1 = ry * zz
                p2 = 1.0 * zz
                # along the row (axis 1)
                fz = np.nan
                bz = np.nan
                if j + 1 < W:
                    fz = abs(z[i, j + 1] - zz)
                if j >= 1:
                    bz = abs(zz - z[i, j - 1])
                if math.isnan(fz) or bz < fz:
                    if j >= 1:
                        zo = z[i, j - 1]
                        rxo = (j - 1 + 0.5 - cam.cx) / cam.fx
                        u0 = p0 - rxo * zo
                        u1 = p1 - ry * zo
                        u2 = p2 - 1.0 * zo
                    else:
                        u0 = u1 = u2 = np.nan
                else:
                    zo = z[i, j + 1]
                    rxo = (j + 1 + 0.5 - cam.cx) / cam.fx
                    u0 = rxo * zo - p0
                    u1 = ry * zo - p1
                    u2 = 1.0 * zo - p2
                # along the column (axis 0)
                fz = np.nan
                bz = np.nan
                if i + 1 < H:
                    fz = abs(z[i + 1, j] - zz)
                if i >= 1:
                    bz = abs(zz - z[i - 1, j])
                if math.isnan(fz) or bz < fz:
                    if i >= 1:
                        zo = z[i - 1, j]
                        ryo = (i - 1 + 0.5 - cam.cy) / cam.fy
                        v0 = p0 - rx * zo
                        v1 = p1 - ryo * zo
                        v2 = p2 - 1.0 * zo
                    else:
                        v0 = v1 = v2 = np.nan
                else:
                    zo = z[i + 1, j]
                    ryo = (i + 1 + 0.5 - cam.cy) / cam.fy
                    v0 = rx * zo - p0
                    v1 = ryo * zo - p1
                    v2 = 1.0 * zo - p2
                n0 = u1 * v2 - u2 * v1
                n1 = u2 * v0 - u0 * v2
                n2 = u0 * v1 - u1 * v0
                nn = math.sqrt((n0 * n0 + n1 * n1) + n2 * n2)
                n0 = n0 / nn
                n1 = n1 / nn
                n2 = n2 / nn
                if (n0 * p0 + n1 * p1) + n2 * p2 > 0:
                    n0 = -n0
                    n1 = -n1
                    n2 = -n2
                rn = math.sqrt((rx * rx + ry * ry) + 1.0)
                c = abs((n0 * (rx / rn) + n1 * (ry / rn)) + n2 * (1.0 / rn))
                if math.isfinite(c):
                    cosb[i - r0, j - c0] = min(c, 1.0)
    return cosb, disc


@numba.njit(cache=True)
def dilate_disk(disc, radius):
    """Pixels of ``disc``'s array within Euclidean distance ``radius`` of a True pixel."""
    h, w = disc.shape
    out = np.zeros((h, w), dtype=np.bool_)
    R = int(math.floor(radius))
    for i in range(h):
        for j in range(w):
            if not disc[i, j]:
                continue
            for di in range(-R, R + 1):
                a = i + di
                if a < 0 or a >= h:
                    continue
                for dj in range(-R, R + 1):
                    b = j + dj
                    if b < 0 or b >= w or out[a, b]:
                        continue
                    if math.sqrt(float(di * di + dj * dj)) <= radius:
                        out[a, b] = True
    return out


class SlParams(NamedTuple):
    """Structured-light constants for :func:`sl_compose` (see ``StructuredLightModel``)."""

    fb: float            # focal_px · baseline
    sigma: float         # σ_d (native px); 0 = no disparity noise
    white: float         # √(1 − cloud_fraction)
    cloudy: float        # √cloud_fraction; 0 = no correlated part
    subpixel: float      # disparity quantum; 0 = none
    angle_noise: bool
    theta_cap: float     # 80° in radians
    edge_p: float        # edge dropout probability
    grazing: bool
    t0: float
    t1: float
    near: float
    far: float


@numba.njit(cache=True)
def sl_compose(zb, w1, corr, w3, theta, band, u_edge, u_graz, shadow, p):
    """Structured-light output in the box from the draws (``simulate_structured_light``'s
    NumPy expressions, operation by operation): returns depth (NaN = none) and the edge,
    grazing and range masks. Empty ``theta``/``band`` mean "not used"; ``shadow`` is the
    box of the projector-shadow mask."""
    h, w = zb.shape
    out = np.empty((h, w))
    edge = np.zeros((h, w), dtype=np.bool_)
    graz = np.zeros((h, w), dtype=np.bool_)
    rmask = np.zeros((h, w), dtype=np.bool_)
    has_theta = theta.shape[0] > 0
    has_band = band.shape[0] > 0
    half_pi = np.pi / 2
    for i in range(h):
        for j in range(w):
            z = zb[i, j]
            valid = math.isfinite(z) and z > 0
            d = p.fb / z if z > 0 else np.nan
            if p.sigma > 0:
                noise = p.white * w1[i, j]
                if p.cloudy > 0:
                    noise += p.cloudy * corr[i, j]
                d = d + p.sigma * noise
            if p.subpixel > 0:
                d = np.rint(d / p.subpixel) * p.subpixel
            o = p.fb / d if d > 0 else np.nan
            if p.angle_noise and has_theta:
                s_ang = 0.0
                if valid:
                    th = min(theta[i, j], p.theta_cap)
                    g = half_pi - th
                    s_ang = 1e-4 / math.sqrt(z) * (th * th) / (g * g)
                o = o + s_ang * w3[i, j]
            e = False
            if has_band and band[i, j] and valid:
                e = u_edge[i, j] < p.edge_p
            gz = False
            if p.grazing and has_theta and valid:
                pr = min(max((theta[i, j] - p.t0) / (p.t1 - p.t0), 0.0), 1.0)
                gz = u_graz[i, j] < pr
            r = valid and (o < p.near or o > p.far or not math.isfinite(o))
            edge[i, j] = e
            graz[i, j] = gz
            rmask[i, j] = r
            if shadow[i, j] or e or gz or r or not valid:
                o = np.nan
            out[i, j] = o
    return out, edge, graz, rmask


# ----------------------------------------------------------------------- time of flight
@numba.njit(cache=True)
def tof_phasors(z, refl, cos, fine, k, p):
    """Mean phasor (real, imaginary) and offset of every output pixel's k×k sub-pixels."""
    H = fine.height // k
    W = fine.width // k
    Pr = np.zeros((H, W))
    Pi = np.zeros((H, W))
    Bo = np.zeros((H, W))
    kk = float(k * k)
    big = np.finfo(np.float64).max
    for I in range(H):
        for J in range(W):
            sr = 0.0
            si = 0.0
            sb = 0.0
            for a in range(k):
                i = I * k + a
                ry = (i + 0.5 - fine.cy) / fine.fy
                for b in range(k):
                    j = J * k + b
                    if not z[i, j] > 0:  # NaN / no return (r ≤ 0 or NaN gives S = 0)
                        sb += p.ambient
                        continue
                    rx = (j + 0.5 - fine.cx) / fine.fx
                    r = z[i, j] * math.sqrt((rx * rx + ry * ry) + 1.0)
                    S = p.amplitude_1m * refl[i, j] * cos[i, j] / (r * r)
                    if not (math.isfinite(S) and r > 0):
                        S = 0.0
                    if S == 0.0:  # no return: a zero phasor, the offset only
                        sb += p.ambient
                        continue
                    rr = r
                    if math.isnan(rr):
                        rr = 0.0
                    elif rr == np.inf:
                        rr = big
                    elif rr == -np.inf:
                        rr = -big
                    phi = 4.0 * np.pi * p.f_mod * rr / p.speed_of_light
                    sr += S * math.cos(phi)
                    si += S * math.sin(phi)
                    sb += p.ambient + S / p.modulation_contrast
            if k == 1:
                Pr[I, J] = sr
                Pi[I, J] = si
                Bo[I, J] = sb
            else:
                Pr[I, J] = sr / kk
                Pi[I, J] = si / kk
                Bo[I, J] = sb / kk
    return Pr, Pi, Bo


@numba.njit(cache=True)
def tof_sample_stack(Pr, Pi, Bo):
    """Noiseless samples ``A_k = B + |P| cos(arg P + kπ/2)``, k = 0…3, shape (4, H, W).

    ``|P| cos(arg P + kπ/2)`` is Re P, −Im P, −Re P, Im P: the NumPy version's
    ``np.abs``/``np.angle``/``np.cos`` round trip equals them to round-off (a few ulp of |P|).
    """
    H, W = Pr.shape
    s = np.empty((4, H, W))
    for i in range(H):
        for j in range(W):
            b = Bo[i, j]
            s[0, i, j] = b + Pr[i, j]
            s[1, i, j] = b - Pi[i, j]
            s[2, i, j] = b - Pr[i, j]
            s[3, i, j] = b + Pi[i, j]
    return s


@numba.njit(cache=True)
def tof_min_sample(Pr, Pi, Bo):
    """Smallest noiseless sample ``min_k A_k`` of the frame (decides whether any sample needs
    an exact Poisson draw)."""
    lo = np.inf
    H, W = Pr.shape
    for i in range(H):
        for j in range(W):
            v = Bo[i, j] - max(abs(Pr[i, j]), abs(Pi[i, j]))
            if v < lo:
                lo = v
    return lo


@numba.njit(cache=True)
def tof_finish(Pr, Pi, Bo, s, use_s, base, low, has_low, noise, split, out_cam, p, shot,
               noisy, details):
    """Noise, demodulation (eq. 2.25), range → depth and the validity test.

    The noiseless samples are ``s`` if ``use_s`` else those of :func:`tof_sample_stack`
    (computed on the fly). Without ``noisy`` they are used as they are. With it each sample
    is a mean (``max(s, 0)``, or the Poisson draw ``base`` where ``has_low`` and ``low``) plus
    Gaussian noise of variance ``read_noise²`` (+ ``s`` for the Gaussian shot-noise
    approximation where not ``low``). Only the differences ``A_3 − A_1`` and ``A_0 − A_2``
    enter phase and amplitude, and the two are independent, so their noise is drawn
    directly: ``noise[0]``, ``noise[1]`` are unit normals scaled by ``√(v_a + v_b)``. With
    ``details`` the individual samples are recovered from the pair difference D and one more
    normal each (``split``): ``e_a = v_a/(v_a+v_b)·D + √(v_a v_b/(v_a+v_b))·n``,
    ``e_b = e_a − D`` — exactly the joint law of two independent noises given their
    difference, so the depth does not depend on whether details are asked for. Returns depth
    (NaN = no measurement), range, amplitude, offset and the (4, H, W) samples (the last four
    empty without ``details``).
    """
    H, W = Pr.shape
    hd = H if details else 0
    wd = W if details else 0
    A = np.empty((4, hd, wd))
    rng_m = np.empty((hd, wd))
    amp = np.empty((hd, wd))
    off = np.empty((hd, wd))
    depth = np.empty((H, W))
    two_pi = 2.0 * np.pi
    r2 = p.read_noise * p.read_noise
    for i in range(H):
        ry = (i + 0.5 - out_cam.cy) / out_cam.fy
        for j in range(W):
            if use_s:
                s0 = s[0, i, j]
                s1 = s[1, i, j]
                s2 = s[2, i, j]
                s3 = s[3, i, j]
            else:  # tof_sample_stack's values
                s0 = Bo[i, j] + Pr[i, j]
                s1 = Bo[i, j] - Pi[i, j]
                s2 = Bo[i, j] - Pr[i, j]
                s3 = Bo[i, j] + Pi[i, j]
            if noisy:
                # (written out: a helper returning (mean, var) made the loop 4× slower)
                m0 = max(s0, 0.0)
                m1 = max(s1, 0.0)
                m2 = max(s2, 0.0)
                m3 = max(s3, 0.0)
                if shot:
                    v0 = m0 + r2
                    v1 = m1 + r2
                    v2 = m2 + r2
                    v3 = m3 + r2
                    if has_low:
                        if low[0, i, j]:
                            m0 = base[0, i, j]
                            v0 = r2
                        if low[1, i, j]:
                            m1 = base[1, i, j]
                            v1 = r2
                        if low[2, i, j]:
                            m2 = base[2, i, j]
                            v2 = r2
                        if low[3, i, j]:
                            m3 = base[3, i, j]
                            v3 = r2
                else:
                    v0 = v1 = v2 = v3 = r2
                Dq = math.sqrt(v3 + v1) * noise[0, i, j]
                Di = math.sqrt(v0 + v2) * noise[1, i, j]
                qq = (m3 - m1) + Dq
                ii = (m0 - m2) + Di
                if details:
                    e3 = 0.0
                    if v3 + v1 > 0:
                        e3 = v3 / (v3 + v1) * Dq + math.sqrt(v3 * v1 / (v3 + v1)) * split[0, i, j]
                    e0 = 0.0
                    if v0 + v2 > 0:
                        e0 = v0 / (v0 + v2) * Di + math.sqrt(v0 * v2 / (v0 + v2)) * split[1, i, j]
                    A[3, i, j] = m3 + e3
                    A[1, i, j] = m1 + (e3 - Dq)
                    A[0, i, j] = m0 + e0
                    A[2, i, j] = m2 + (e0 - Di)
            else:
                qq = s3 - s1
                ii = s0 - s2
                if details:
                    A[0, i, j] = s0
                    A[1, i, j] = s1
                    A[2, i, j] = s2
                    A[3, i, j] = s3
            a = 0.5 * math.sqrt(qq * qq + ii * ii)  # np.hypot to an ulp, twice as fast
            d = np.nan
            ok = not (a < p.min_amplitude or a <= 0)
            if ok or details:
                ph = math.atan2(qq, ii)
                m = ph  # np.mod(ph, 2π): |ph| ≤ π, so fmod is the identity
                if m < 0.0:
                    m += two_pi
                elif m == 0.0:
                    m = 0.0  # np.mod gives +0 for −0
                rm = p.speed_of_light * m / (4.0 * np.pi * p.f_mod)
                if ok:
                    rx = (j + 0.5 - out_cam.cx) / out_cam.fx
                    d = rm / math.sqrt((rx * rx + ry * ry) + 1.0)
                    if d < p.near or d > p.far:
                        d = np.nan
                if details:
                    rng_m[i, j] = rm
                    amp[i, j] = a
                    off[i, j] = 0.25 * (A[0, i, j] + A[1, i, j] + A[2, i, j] + A[3, i, j])
            depth[i, j] = d
    return depth, rng_m, amp, off, A
