"""Numba kernels of the orientation filter ``method="ours"`` (private; API in :mod:`.orientation`).

The filter is split like VQF's ``updateGyr`` / ``updateAcc`` / ``updateMag`` (Laidig & Seel
2023) into one function per step, all working on one state vector ``S`` (indices below), the
6 × 6 error covariance ``P`` and the per-sample correction ``dx``:

* :func:`predict`       — gyroscope strapdown step and covariance propagation (eq. 2.13–2.17),
  gaps and saturation;
* :func:`rest_update`   — rest detection and the zero-rate update of the bias;
* :func:`gravity_update` — inclination from the earth-frame low-passed specific force
  (eq. 2.8–2.10);
* :func:`mag_update`    — hard-iron estimate, magnetic disturbance detection against a
  reference learned while the field is trustworthy, new-field acceptance, heading update
  (eq. 2.11–2.12);
* :func:`apply_correction` — q ← exp(δθ) ∘ q, b ← b + δb and covariance conditioning.

:func:`run_filter` is the loop. Parameters come as the NamedTuple :class:`Params` (SI units,
``mag_delay`` in samples), built by ``orientation._params``. Why our own kernel rather than a
library: see the module docstring of :mod:`motionfusion.sensors.orientation`.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

# quaternion product, rotation and exponential: the shared inline helpers (the caller's
# fast-math flags and error model apply to them once inlined)
from .._quat_kernels import qexp, qmul, qnormalize
from .._quat_kernels import qrot as rotate

# fast-math flags that keep NaN/inf semantics (the kernel tests for NaN samples): contraction to
# FMA and reassociation let LLVM vectorize the small matrix loops. The step functions are
# inlined into the loop (inline="always"): a call would pass the 36-field Params by value and
# cost a quarter of the throughput.
_FM = {"contract", "reassoc", "nsz", "arcp"}

# bits of the ``flags`` array (mirrored as FLAG_* in orientation.py)
F_INIT = 1
F_REST = 2
F_ACC = 4
F_MAG = 8
F_MAG_DIST = 16
F_GYR_INVALID = 32
F_IMPOSSIBLE = 64   # set in Python (orientation.py): a sample beyond the plausible range
F_HARD_IRON = 128   # the hard-iron offset estimate was subtracted from this magnetometer sample


class Params(NamedTuple):
    """Parameters of the kernel (see ``orientation.DEFAULT_PARAMS`` for their meaning)."""
    gyr_noise: float
    gyr_scale_noise: float
    bias_noise: float
    bias_init_sigma: float
    bias_max: float
    init_sigma: float
    gravity: float
    acc_tau: float
    acc_noise: float
    acc_reject: float
    mag_noise: float
    mag_norm_th: float
    mag_dip_th: float
    mag_current_tau: float
    mag_ref_tau: float
    mag_min_undisturbed: float
    mag_max_reject: float
    mag_reject_factor: float
    mag_new_time: float
    mag_new_min_gyr: float
    mag_bias_gain: float
    mag_tau_min: float
    hard_iron_tau: float
    hard_iron_max_sigma: float
    rest_gyr_th: float
    rest_acc_th: float
    rest_min_t: float
    rest_tau: float
    rest_noise: float
    rest_gate: float
    rest_gate_timeout: float
    motion_bias_gain: float
    max_dt: float
    gap_rate: float
    gyr_range: float
    acc_range: float
    mag_delay: float


# ---- layout of the state vector S -------------------------------------------------------------
Q = 0            # q (w, x, y, z), sensor → ENU                       0..3
B = 4            # gyroscope bias (rad/s)                               4..6
QI = 7           # uncorrected gyro integration (for the mag latency)  7..10
GL = 11          # rest detector: low-pass of ω                        11..13
AL = 14          # rest detector: low-pass of a                        14..16
VG = 17          # rest detector: running variance of ω                17..19
L1 = 20          # gravity: first low-pass stage of q[a]               20..22
L2 = 23          # gravity: second stage                               23..25
LW = 26          # last valid gyro sample                              26..28
HI = 29          # hard-iron offset (units of MSCALE)                  29..31
HI_C = 32        # sphere fit constant c = r² − |o|²
LP_INIT = 33
REST_T = 34
GATE_FAIL_T = 35
ACC_LP_INIT = 36
MREF_NORM = 37
MREF_DIP = 38
MREF_OK = 39
MCUR_NORM = 40
MCUR_DIP = 41
MCUR_OK = 42
MCAND_NORM = 43
MCAND_DIP = 44
MCAND_T = 45
MAG_DIST = 46
UNDIST_T = 47
DIST_T = 48
GAP_T = 49
HAVE_W = 50
MISS_T = 51
INITIALIZED = 52
HEADING_KNOWN = 53
N_RING = 54
MSCALE = 55      # field scale (norm of the first field sample) for the hard-iron fit
HI_VAR = 56      # running variance of the sphere-fit residual (units of MSCALE⁴)
HI_OK = 57       # 1 while the hard-iron estimate is trusted
MCURC_NORM = 58  # current norm/dip of the hard-iron corrected field
MCURC_DIP = 59
MCURC_OK = 60
HEADING_CONV = 61  # 1 once the heading variance came within 2× its steady state
SAT_HOLD_T = 62  # time left without inclination updates after a saturated acc sample
ACC_LP_T = 63    # seconds of data in the gravity low-pass since its (re)start
N_STATE = 64


@numba.njit(cache=True)
def beyond(x, lim, bad):
    """bad[i] |= any |x[i, j]| > lim (±inf included, NaN not); returns how many rows of x."""
    count = 0
    for i in range(x.shape[0]):
        hit = False
        for j in range(x.shape[1]):
            if abs(x[i, j]) > lim:
                hit = True
        if hit:
            count += 1
            bad[i] = True
    return count


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def quat_from_acc_mag(ax, ay, az, mx, my, mz, use_mag):
    """q (sensor → ENU) from one acc sample and, if use_mag, one mag sample (eq. 2.8–2.12)."""
    an = math.sqrt(ax * ax + ay * ay + az * az)
    ux, uy, uz = ax / an, ay / an, az / an
    nx, ny, nz = 0.0, 0.0, 0.0
    if use_mag:
        d = mx * ux + my * uy + mz * uz
        nx, ny, nz = mx - d * ux, my - d * uy, mz - d * uz
    if nx * nx + ny * ny + nz * nz < 1e-12 * (mx * mx + my * my + mz * mz + 1e-300):
        use_mag = False  # no horizontal field (or none given): 6-D initialization
    if not use_mag:
        # 6-D: North = Up × x_s, so that East = North × Up is the horizontal part of the
        # sensor's x axis; if x_s is (nearly) vertical use y_s instead: North = Up × y_s.
        nx, ny, nz = 0.0, uz, -uy
        if ny * ny + nz * nz < 1e-6:
            nx, ny, nz = -uz, 0.0, ux
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    ex = ny * uz - nz * uy      # East = North × Up
    ey = nz * ux - nx * uz
    ez = nx * uy - ny * ux
    # rows E, N, U → matrix m (sensor → ENU); Shepperd's method
    m00, m01, m02 = ex, ey, ez
    m10, m11, m12 = nx, ny, nz
    m20, m21, m22 = ux, uy, uz
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def scalar_update(P, dx, i, z, r, W, gxy, gz, gb):
    """Kalman update for the scalar measurement z = δx[i] + noise (variance r), in place.

    ``z`` is measured against the error state, zero after the prediction; earlier sequential
    updates of this sample moved it to ``dx``, so the innovation is z − dx[i]. The gain is
    scaled per state by γ = (gxy, gxy, gz, gb, gb, gb) (a partial update, Brink 2017):
    δx_a += γ_a K_a ν and P_ab −= (γ_a + γ_b − γ_a γ_b) K_a S K_b, the exact covariance of
    that sub-optimal gain (γ ≡ 1 is the ordinary update). ``W`` is a work vector of length 6.
    Returns False if the innovation variance is not positive.
    """
    s = P[i, i] + r
    if not s > 0.0:
        return False
    nu = z - dx[i]
    for a in range(6):
        W[a] = P[a, i]
    if gxy == 1.0 and gz == 1.0 and gb == 1.0:
        # ordinary update (γ ≡ 1): the common case, without the γ arithmetic
        for a in range(6):
            ka = W[a] / s
            dx[a] += ka * nu
            for b in range(6):
                P[a, b] -= ka * W[b]
        return True
    if gxy == 0.0 and gb == 0.0 and gz == 1.0 and i == 2:
        # heading only (the magnetometer with mag_bias_gain = 0): γ_a + γ_b − γ_a γ_b is 1 in
        # row and column 2 and 0 elsewhere
        k2 = W[2] / s
        dx[2] += k2 * nu
        for a in range(6):
            if a != 2:
                d = W[a] / s * W[2]
                P[a, 2] -= d
                P[2, a] -= d
        P[2, 2] -= k2 * W[2]
        return True
    gam = (gxy, gxy, gz, gb, gb, gb)
    for a in range(6):
        ka = W[a] / s
        dx[a] += gam[a] * ka * nu
        for b in range(6):
            P[a, b] -= (gam[a] + gam[b] - gam[a] * gam[b]) * ka * W[b]
    return True


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def step_coeffs(C, prm, h):
    """Low-pass coefficients 1 − exp(−Δt/τ) for this Δt, recomputed only when Δt changes.

    C[0] = the Δt they hold; C[1] rest detector, C[2] gravity low-pass, C[3] hard-iron
    forgetting factor exp(−Δt/τ), C[4] current field norm/dip, C[5] field reference.
    """
    if h == C[0] or not h > 0.0:
        return
    C[0] = h
    C[1] = 1.0 - math.exp(-h / prm.rest_tau)
    C[2] = 1.0 - math.exp(-h / prm.acc_tau)
    C[3] = math.exp(-h / prm.hard_iron_tau) if prm.hard_iron_tau > 0.0 else 0.0
    C[4] = 1.0 - math.exp(-h / prm.mag_current_tau) if prm.mag_current_tau > 0.0 else 1.0
    C[5] = 1.0 - math.exp(-h / prm.mag_ref_tau)


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def initialize(S, P, prm, ax, ay, az, mx, my, mz, mag_ok, mn):
    """First usable accelerometer sample: q from eq. 2.8–2.12, prior covariance."""
    qw, qx, qy, qz = quat_from_acc_mag(ax, ay, az, mx, my, mz, mag_ok)
    S[Q], S[Q + 1], S[Q + 2], S[Q + 3] = qw, qx, qy, qz
    for a in range(6):
        for b in range(6):
            P[a, b] = 0.0
    v0 = prm.init_sigma * prm.init_sigma
    P[0, 0] = v0
    P[1, 1] = v0
    P[2, 2] = v0 if mag_ok else math.pi * math.pi
    for a in range(3, 6):
        P[a, a] = prm.bias_init_sigma * prm.bias_init_sigma
    S[HEADING_KNOWN] = 1.0 if mag_ok else 0.0
    S[INITIALIZED] = 1.0
    if mag_ok:
        ex, ey, ez = rotate(qw, qx, qy, qz, mx, my, mz)
        S[MREF_NORM] = mn
        S[MREF_DIP] = math.asin(max(-1.0, min(1.0, ez / mn)))
        S[MREF_OK] = 1.0


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def predict(S, P, A, T, prm, wx, wy, wz, gyr_ok, h):
    """Gyroscope step (eq. 2.13–2.17): q ← q ∘ exp((ω − b)Δt), P ← Φ P Φᵀ + Q.

    A missing rate (NaN) for at most ``max_dt`` s is bridged by the last valid one; a longer
    run or a time-stamp gap (Δt > ``max_dt``) integrates nothing and grows the attitude
    variance by (``gap_rate``·Δt)². Saturated (|ω_i| ≥ ``gyr_range``) or held samples are
    integrated with that extra variance. After a gap the gravity low-pass and the rest
    detector restart, and the heading may converge at the Kalman rate again (``mag_tau_min``
    does not hold it back).
    Returns (flag bits, gap).
    """
    fl = 0
    held = False
    if gyr_ok:
        S[LW], S[LW + 1], S[LW + 2] = wx, wy, wz
        S[HAVE_W] = 1.0
        S[MISS_T] = 0.0
    elif h > 0.0:
        S[MISS_T] += h
        if S[HAVE_W] > 0.0 and S[MISS_T] <= prm.max_dt:
            wx, wy, wz = S[LW], S[LW + 1], S[LW + 2]
            held = True
    gap = (not (gyr_ok or held)) or h > prm.max_dt or not h > 0.0
    if gap:
        fl |= F_GYR_INVALID
        hh = h if h > 0.0 else 0.0
        S[GAP_T] += hh
        var = min((prm.gap_rate * hh) ** 2, math.pi * math.pi)
        for a in range(3):
            P[a, a] += var
    else:
        sat = False
        if gyr_ok and prm.gyr_range > 0.0:
            sat = (abs(wx) >= prm.gyr_range) or (abs(wy) >= prm.gyr_range) or (abs(wz) >= prm.gyr_range)
        if S[GAP_T] > prm.max_dt:
            # after a real gap the low-passed earth-frame acc and the rest detector hold data
            # from before an unknown rotation: restart them; the heading error is an unknown
            # rotation, not a disturbance: let it re-converge at the Kalman rate
            S[ACC_LP_INIT] = 0.0
            S[LP_INIT] = 0.0
            S[REST_T] = 0.0
            S[HEADING_CONV] = 0.0
        S[GAP_T] = 0.0
        bx, by, bz = S[B], S[B + 1], S[B + 2]
        ew, ex, ey, ez = qexp((wx - bx) * h, (wy - by) * h, (wz - bz) * h)
        qw, qx, qy, qz = qmul(S[Q], S[Q + 1], S[Q + 2], S[Q + 3], ew, ex, ey, ez)
        S[Q], S[Q + 1], S[Q + 2], S[Q + 3] = qw, qx, qy, qz
        iw, ix, iy, iz = qmul(S[QI], S[QI + 1], S[QI + 2], S[QI + 3], ew, ex, ey, ez)
        S[QI], S[QI + 1], S[QI + 2], S[QI + 3] = qnormalize(iw, ix, iy, iz)
        # Φ = [[I, A], [0, I]], A = −R(q) h : δθ (earth frame) accumulates −R δb h
        A[0, 0] = -(1.0 - 2.0 * (qy * qy + qz * qz)) * h
        A[0, 1] = -2.0 * (qx * qy - qw * qz) * h
        A[0, 2] = -2.0 * (qx * qz + qw * qy) * h
        A[1, 0] = -2.0 * (qx * qy + qw * qz) * h
        A[1, 1] = -(1.0 - 2.0 * (qx * qx + qz * qz)) * h
        A[1, 2] = -2.0 * (qy * qz - qw * qx) * h
        A[2, 0] = -2.0 * (qx * qz - qw * qy) * h
        A[2, 1] = -2.0 * (qy * qz + qw * qx) * h
        A[2, 2] = -(1.0 - 2.0 * (qx * qx + qy * qy)) * h
        # T = P12 + A P22 ; P11' = P11 + A P21 + T Aᵀ ; P12' = T
        for a in range(3):
            for b in range(3):
                s = P[a, 3 + b]
                for c in range(3):
                    s += A[a, c] * P[3 + c, 3 + b]
                T[a, b] = s
        for a in range(3):
            for b in range(a, 3):
                s = P[a, b]
                for c in range(3):
                    s += A[a, c] * P[3 + c, b] + T[a, c] * A[b, c]
                P[a, b] = s
                P[b, a] = s
        for a in range(3):
            for b in range(3):
                P[a, 3 + b] = T[a, b]
                P[3 + b, a] = T[a, b]
        wn2 = wx * wx + wy * wy + wz * wz
        var = (prm.gyr_noise * prm.gyr_noise + prm.gyr_scale_noise * prm.gyr_scale_noise * wn2) * h
        if sat or held:
            fl |= F_GYR_INVALID
            var += (prm.gap_rate * h) ** 2
        for a in range(3):
            P[a, a] += var
    hb = h if h > 0.0 else 0.0
    for a in range(3, 6):
        P[a, a] += prm.bias_noise * prm.bias_noise * hb
    return fl, gap


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def rest_update(S, P, dx, W, C, prm, wx, wy, wz, ax, ay, az, h):
    """Rest detection → zero-rate update z = ω − b of the bias (gated on the low-passed rate)."""
    if S[LP_INIT] == 0.0:
        S[GL], S[GL + 1], S[GL + 2] = wx, wy, wz
        S[AL], S[AL + 1], S[AL + 2] = ax, ay, az
        S[VG], S[VG + 1], S[VG + 2] = 0.0, 0.0, 0.0
        S[LP_INIT] = 1.0
    else:
        al = C[1]
        S[GL] += al * (wx - S[GL])
        S[GL + 1] += al * (wy - S[GL + 1])
        S[GL + 2] += al * (wz - S[GL + 2])
        S[AL] += al * (ax - S[AL])
        S[AL + 1] += al * (ay - S[AL + 1])
        S[AL + 2] += al * (az - S[AL + 2])
        # running variance of ω about its low-pass: the noise of a "rest" sample
        S[VG] += al * ((wx - S[GL]) ** 2 - S[VG])
        S[VG + 1] += al * ((wy - S[GL + 1]) ** 2 - S[VG + 1])
        S[VG + 2] += al * ((wz - S[GL + 2]) ** 2 - S[VG + 2])
    glx, gly, glz = S[GL], S[GL + 1], S[GL + 2]
    dg = (wx - glx) ** 2 + (wy - gly) ** 2 + (wz - glz) ** 2
    da = (ax - S[AL]) ** 2 + (ay - S[AL + 1]) ** 2 + (az - S[AL + 2]) ** 2
    bm = prm.bias_max
    if (dg < prm.rest_gyr_th * prm.rest_gyr_th and da < prm.rest_acc_th * prm.rest_acc_th
            and abs(glx) < bm and abs(gly) < bm and abs(glz) < bm):
        S[REST_T] += h
    else:
        S[REST_T] = 0.0
    rest_ok = S[REST_T] >= prm.rest_min_t
    bx, by, bz = S[B], S[B + 1], S[B + 2]
    vgx, vgy, vgz = S[VG], S[VG + 1], S[VG + 2]
    if rest_ok:
        # a slow start of a motion can pass the deviation test, but its rate is then far from
        # the (known) bias; a rest failing the gate for rest_gate_timeout s means the bias
        # estimate is wrong: widen its variance to the innovation and accept
        r_lp = prm.rest_noise * prm.rest_noise / (2.0 * prm.rest_tau)
        kk = h / (2.0 * prm.rest_tau)
        g2 = prm.rest_gate * prm.rest_gate
        if ((glx - bx) ** 2 > g2 * (P[3, 3] + max(r_lp, kk * vgx))
                or (gly - by) ** 2 > g2 * (P[4, 4] + max(r_lp, kk * vgy))
                or (glz - bz) ** 2 > g2 * (P[5, 5] + max(r_lp, kk * vgz))):
            S[GATE_FAIL_T] += h
            if S[GATE_FAIL_T] >= prm.rest_gate_timeout:
                P[3, 3] += (glx - bx) ** 2
                P[4, 4] += (gly - by) ** 2
                P[5, 5] += (glz - bz) ** 2
                S[GATE_FAIL_T] = 0.0
            else:
                rest_ok = False
        else:
            S[GATE_FAIL_T] = 0.0
    else:
        S[GATE_FAIL_T] = 0.0
    if not rest_ok:
        return 0
    r = prm.rest_noise * prm.rest_noise / h
    scalar_update(P, dx, 3, wx - bx, max(r, vgx), W, 1.0, 1.0, 1.0)
    scalar_update(P, dx, 4, wy - by, max(r, vgy), W, 1.0, 1.0, 1.0)
    scalar_update(P, dx, 5, wz - bz, max(r, vgz), W, 1.0, 1.0, 1.0)
    return F_REST


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def gravity_update(S, P, dx, W, C, prm, ax, ay, az, h):
    """Inclination from ā_E, the two-stage low-pass of a_E = q[a] (eq. 2.8–2.10).

    The motion part of a = q̄[m + g] is the derivative of a velocity and averages out in the
    earth frame (the idea of VQF's inertial-frame low-pass), gravity does not. Each stage
    starts as the running time-average of its input (gain max(1 − e^(−Δt/τ), Δt/T) after
    T s of data), so the first sample weighs its Δt, not ~2 τ. The update is
    skipped while |‖ā_E‖ − g| > ``acc_reject``, and for 2 ``acc_tau`` after a saturated sample
    (|a_i| ≥ ``acc_range``): a clipped sample — fed in as it is — biases ā_E until the two
    stages have forgotten it, and leaving it out would bias it too (the clipped part of a
    motion is always the large one).
    """
    if prm.acc_range > 0.0 and ((abs(ax) >= prm.acc_range) or (abs(ay) >= prm.acc_range)
                                or (abs(az) >= prm.acc_range)):
        S[SAT_HOLD_T] = 2.0 * prm.acc_tau
    elif S[SAT_HOLD_T] > 0.0:
        S[SAT_HOLD_T] = max(S[SAT_HOLD_T] - h, 0.0)
    gx, gy, gz = rotate(S[Q], S[Q + 1], S[Q + 2], S[Q + 3], ax, ay, az)
    if S[ACC_LP_INIT] == 0.0:
        S[L1], S[L1 + 1], S[L1 + 2] = gx, gy, gz
        S[L2], S[L2 + 1], S[L2 + 2] = gx, gy, gz
        S[ACC_LP_INIT] = 1.0
        S[ACC_LP_T] = h
    else:
        # for the first acc_tau seconds each stage is the running time-average of its input
        # (gain Δt / elapsed time, as VQF's low-pass initialization): started at the first
        # sample the stages would hold that one sample — motion acceleration included — for
        # ~2 acc_tau however short the sampling interval it stands for, and the inclination
        # would lock onto it; the mean of a_E converges as Δv / T at any rate
        S[ACC_LP_T] += h
        al = max(C[2], h / S[ACC_LP_T])
        S[L1] += al * (gx - S[L1])
        S[L1 + 1] += al * (gy - S[L1 + 1])
        S[L1 + 2] += al * (gz - S[L1 + 2])
        S[L2] += al * (S[L1] - S[L2])
        S[L2 + 1] += al * (S[L1 + 1] - S[L2 + 1])
        S[L2 + 2] += al * (S[L1 + 2] - S[L2 + 2])
    lx, ly, lz = S[L2], S[L2 + 1], S[L2 + 2]
    ln = math.sqrt(lx * lx + ly * ly + lz * lz)
    if not abs(ln - prm.gravity) <= prm.acc_reject or S[SAT_HOLD_T] > 0.0:
        return 0
    # rotation vector taking the measured up direction onto e_z, in the earth frame:
    # (ā × e_z)·θ/sin θ = (ā_y, −ā_x, 0)·θ/(‖ā‖ sin θ)
    sn2 = lx * lx + ly * ly
    if lz > 0.0 and sn2 < 1e-4 * lz * lz:
        # θ/sin θ · 1/‖ā‖ = atan(u)/u / lz with u = sn/lz < 0.01: series to u⁴ (error < 1e-14)
        u2 = sn2 / (lz * lz)
        f = (1.0 - u2 * (1.0 / 3.0 - u2 / 5.0)) / lz
    else:
        sn = math.sqrt(sn2)
        f = math.atan2(sn, lz) / sn if sn > 1e-12 else 1.0 / ln
    r = prm.acc_noise * prm.acc_noise / h
    scalar_update(P, dx, 0, ly * f, r, W, 1.0, 1.0, prm.motion_bias_gain)
    scalar_update(P, dx, 1, -lx * f, r, W, 1.0, 1.0, prm.motion_bias_gain)
    return F_ACC


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def hard_iron_update(S, H, C, prm, mx, my, mz, h):
    """Recursive least-squares sphere fit |μ − o|² = r² of the magnetometer, in place.

    Linear in x = (o, c = r² − |o|²): |μ|² = 2 μ·o + c. Samples are scaled by the first
    field norm (MSCALE) so the prior (H = I) does not depend on the unit; the forgetting time
    is ``hard_iron_tau`` (a magnet fixed to the sensor shifts o, and o must follow). The
    estimate is trusted (HI_OK) while the standard deviation of o from the residual variance
    and the covariance H is below ``hard_iron_max_sigma`` (relative to the field norm) and the
    residual is small against ``mag_norm_th``: the sensor has turned about enough axes and the
    fit is consistent (a homogeneous field, an offset that no longer changes). The fit only
    runs while the sensor turns (``mag_update``).
    """
    sc = S[MSCALE]
    ux, uy, uz = mx / sc, my / sc, mz / sc
    p0, p1, p2, p3 = 2.0 * ux, 2.0 * uy, 2.0 * uz, 1.0
    y = ux * ux + uy * uy + uz * uz
    e = y - (p0 * S[HI] + p1 * S[HI + 1] + p2 * S[HI + 2] + p3 * S[HI_C])
    lam = C[3]
    # g = H φ
    g0 = H[0, 0] * p0 + H[0, 1] * p1 + H[0, 2] * p2 + H[0, 3] * p3
    g1 = H[1, 0] * p0 + H[1, 1] * p1 + H[1, 2] * p2 + H[1, 3] * p3
    g2 = H[2, 0] * p0 + H[2, 1] * p1 + H[2, 2] * p2 + H[2, 3] * p3
    g3 = H[3, 0] * p0 + H[3, 1] * p1 + H[3, 2] * p2 + H[3, 3] * p3
    den = lam + p0 * g0 + p1 * g1 + p2 * g2 + p3 * g3
    # residual variance (one-step prediction error, normalized by den) for the trust test
    a_v = 1.0 - lam
    S[HI_VAR] += a_v * (e * e / den - S[HI_VAR])
    k0, k1, k2, k3 = g0 / den, g1 / den, g2 / den, g3 / den
    S[HI] += k0 * e
    S[HI + 1] += k1 * e
    S[HI + 2] += k2 * e
    S[HI_C] += k3 * e
    inv = 1.0 / lam
    for a in range(4):
        ga = g0 if a == 0 else (g1 if a == 1 else (g2 if a == 2 else g3))
        ka = ga / den
        for b in range(4):
            gb = g0 if b == 0 else (g1 if b == 1 else (g2 if b == 2 else g3))
            H[a, b] = (H[a, b] - ka * gb) * inv
    # no excitation → the forgetting makes H grow without bound: cap it at the prior
    for a in range(4):
        if H[a, a] > 1.0:
            s = math.sqrt(1.0 / H[a, a])
            for b in range(4):
                H[a, b] *= s
                H[b, a] *= s
    # trusted when the offset is determined in every direction (H ≪ its prior 1: the sensor
    # turned about enough axes), its standard deviation from the residual variance is small,
    # and the sphere explains the norm to within half the disturbance threshold (the residual
    # of |μ|²/|μ₀|² is ≈ 2 × the relative norm error) — not so while the offset changes
    hmax = max(H[0, 0], max(H[1, 1], H[2, 2]))
    var = max(S[HI_VAR], 0.0)
    S[HI_OK] = 1.0 if (math.sqrt(var * hmax) < prm.hard_iron_max_sigma and hmax < 1e-2
                       and var < prm.mag_norm_th * prm.mag_norm_th) else 0.0


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def mag_update(S, P, dx, W, C, ring, H, prm, mx, my, mz, mn, h, k):
    """Heading from the horizontal field (eq. 2.11–2.12) with disturbance handling.

    1. Hard-iron offset o (if ``hard_iron_tau`` > 0, fitted while the sensor turns): while it
       is trusted, μ − o replaces a raw μ that fails the norm/dip test when μ − o passes it.
    2. μ_E = q[μ], with ``mag_delay`` > 0 taken with the orientation of that many samples
       earlier (from the uncorrected gyro integration, so current corrections are kept).
    3. Norm and dip of μ_E, low-passed (``mag_current_tau``), against a reference that is
       learned (``mag_ref_tau``) only while the field is judged undisturbed: disturbed when
       the norm differs by more than ``mag_norm_th`` (relative) or the dip by more than
       ``mag_dip_th``; undisturbed again after ``mag_min_undisturbed`` s within both.
    4. New field acceptance (after VQF): a candidate norm/dip that stays stable for
       ``mag_new_time`` s of rotation (low-passed |ω| ≥ ``mag_new_min_gyr``) while disturbed
       becomes the reference — a magnet fixed to the sensor, or a new room, shifts the field
       for good, and a field that looks the same from every orientation is homogeneous.
    5. While disturbed the heading runs on the gyroscope alone, for at most
       ``mag_max_reject`` s; after that the field is used with its noise × ``mag_reject_factor``
       (the timer runs down ``mag_reject_factor`` times faster than it ran up).
    The update corrects δθ_z and, with gain ``mag_bias_gain``, the bias — never the
    inclination (γ = 0 for δθ_x, δθ_y: a disturbed field must not tilt the estimate). Returns the flag bits.
    """
    fl = 0
    # low-passed rate of turn (rest detector's low-pass, bias removed): drives the hard-iron
    # fit (only a turning sensor tells an offset from the field) and new-field acceptance
    gn = 0.0
    if S[LP_INIT] > 0.0:
        gn = math.sqrt((S[GL] - S[B]) ** 2 + (S[GL + 1] - S[B + 1]) ** 2 + (S[GL + 2] - S[B + 2]) ** 2)
    if prm.hard_iron_tau > 0.0 and gn >= prm.mag_new_min_gyr:
        hard_iron_update(S, H, C, prm, mx, my, mz, h)
    # μ_E: with a latency, μ_k is rotated with the orientation of k − d (seen with today's
    # corrections: q_k ∘ q̄_I,k ∘ q_I,k−d)
    # A fractional latency d = nd + f blends q_I of k − nd and k − nd − 1 (normalized linear
    # interpolation: consecutive samples are close rotations).
    qw, qx, qy, qz = S[Q], S[Q + 1], S[Q + 2], S[Q + 3]
    nd = int(math.floor(prm.mag_delay))
    f = prm.mag_delay - nd
    m = nd + 2
    if prm.mag_delay > 0.0 and S[N_RING] >= nd + (2.0 if f > 0.0 else 1.0):
        a = (k - nd) % m
        ow, ox, oy, oz = ring[a, 0], ring[a, 1], ring[a, 2], ring[a, 3]
        if f > 0.0:
            b = (k - nd - 1) % m
            sg = 1.0 if ow * ring[b, 0] + ox * ring[b, 1] + oy * ring[b, 2] + oz * ring[b, 3] >= 0.0 else -1.0
            ow, ox, oy, oz = qnormalize((1.0 - f) * ow + f * sg * ring[b, 0], (1.0 - f) * ox + f * sg * ring[b, 1],
                                        (1.0 - f) * oy + f * sg * ring[b, 2], (1.0 - f) * oz + f * sg * ring[b, 3])
        rw, rx, ry, rz = qmul(S[QI], -S[QI + 1], -S[QI + 2], -S[QI + 3], ow, ox, oy, oz)
        qw, qx, qy, qz = qmul(qw, qx, qy, qz, rw, rx, ry, rz)
    ex, ey, ez = rotate(qw, qx, qy, qz, mx, my, mz)
    dip = math.asin(max(-1.0, min(1.0, ez / mn)))
    if S[MREF_OK] == 0.0:
        S[MREF_NORM], S[MREF_DIP], S[MREF_OK] = mn, dip, 1.0
    # current norm and dip (first-order low-pass)
    ac = C[4]
    if S[MCUR_OK] == 0.0:
        S[MCUR_NORM], S[MCUR_DIP], S[MCUR_OK] = mn, dip, 1.0
    else:
        S[MCUR_NORM] += ac * (mn - S[MCUR_NORM])
        S[MCUR_DIP] += ac * (dip - S[MCUR_DIP])
    cn, cd = S[MCUR_NORM], S[MCUR_DIP]
    if S[HI_OK] > 0.0:
        # the hard-iron corrected field μ − o replaces a raw field that fails the disturbance
        # test when it passes it: a magnet fixed to the sensor is removed. An offset too small
        # to fail the test cannot be told from an inhomogeneous field over the fitting window,
        # so an undisturbed raw field is always used as it is.
        sc = S[MSCALE]
        cx, cy, cz = mx - S[HI] * sc, my - S[HI + 1] * sc, mz - S[HI + 2] * sc
        mnc = math.sqrt(cx * cx + cy * cy + cz * cz)
        if mnc > 0.0:
            fx, fy, fz = rotate(qw, qx, qy, qz, cx, cy, cz)
            dipc = math.asin(max(-1.0, min(1.0, fz / mnc)))
            if S[MCURC_OK] == 0.0:
                S[MCURC_NORM], S[MCURC_DIP], S[MCURC_OK] = mnc, dipc, 1.0
            else:
                S[MCURC_NORM] += ac * (mnc - S[MCURC_NORM])
                S[MCURC_DIP] += ac * (dipc - S[MCURC_DIP])
            rn, rd = S[MREF_NORM], S[MREF_DIP]
            raw_bad = abs(cn / rn - 1.0) >= prm.mag_norm_th or abs(cd - rd) >= prm.mag_dip_th
            cor_ok = (abs(S[MCURC_NORM] / rn - 1.0) < prm.mag_norm_th
                      and abs(S[MCURC_DIP] - rd) < prm.mag_dip_th)
            if raw_bad and cor_ok:
                ex, ey, ez = fx, fy, fz
                cn, cd = S[MCURC_NORM], S[MCURC_DIP]
                fl |= F_HARD_IRON
    else:
        S[MCURC_OK] = 0.0
    a_ref = C[5]
    if abs(cn - S[MREF_NORM]) < prm.mag_norm_th * S[MREF_NORM] and abs(cd - S[MREF_DIP]) < prm.mag_dip_th:
        S[UNDIST_T] += h
        if S[UNDIST_T] >= prm.mag_min_undisturbed:
            S[MAG_DIST] = 0.0
            S[MREF_NORM] += a_ref * (cn - S[MREF_NORM])
            S[MREF_DIP] += a_ref * (cd - S[MREF_DIP])
    else:
        S[UNDIST_T] = 0.0
        S[MAG_DIST] = 1.0
    # new magnetic field acceptance
    if abs(cn - S[MCAND_NORM]) < prm.mag_norm_th * S[MCAND_NORM] and abs(cd - S[MCAND_DIP]) < prm.mag_dip_th:
        if gn >= prm.mag_new_min_gyr:
            S[MCAND_T] += h
        S[MCAND_NORM] += a_ref * (cn - S[MCAND_NORM])
        S[MCAND_DIP] += a_ref * (cd - S[MCAND_DIP])
        if S[MAG_DIST] > 0.0 and S[MCAND_T] >= prm.mag_new_time:
            S[MREF_NORM], S[MREF_DIP] = S[MCAND_NORM], S[MCAND_DIP]
            S[MAG_DIST] = 0.0
            S[UNDIST_T] = prm.mag_min_undisturbed
    else:
        S[MCAND_T] = 0.0
        S[MCAND_NORM], S[MCAND_DIP] = cn, cd
    r = prm.mag_noise * prm.mag_noise / h
    if S[MAG_DIST] > 0.0 and S[HEADING_KNOWN] > 0.0:
        fl |= F_MAG_DIST
        if S[DIST_T] <= prm.mag_max_reject:
            S[DIST_T] += h
            return fl
        r *= prm.mag_reject_factor * prm.mag_reject_factor
    else:
        S[DIST_T] = max(S[DIST_T] - prm.mag_reject_factor * h, 0.0)
    # once acquired (P[2, 2] came within twice its steady state σ_ω σ_μ once — the stationary
    # variance of a random walk of density σ_ω seen through white noise of density σ_μ), the
    # heading never converges faster than mag_tau_min: after a gyro-only stretch P[2, 2] is
    # large again, and a few samples of a biased field that happen to look undisturbed must
    # not turn the heading at once
    if S[HEADING_CONV] > 0.0 and prm.mag_tau_min > 0.0:
        kmax = h / prm.mag_tau_min
        if P[2, 2] > kmax * (P[2, 2] + r):
            r = P[2, 2] * (1.0 / kmax - 1.0)
    # heading error: angle of the horizontal field east of North (series of atan for the
    # usual small error, |u| < 0.01: error < 1e-14 rad)
    if ey > 0.0 and ex * ex < 1e-4 * ey * ey:
        u = ex / ey
        u2 = u * u
        psi = u * (1.0 - u2 * (1.0 / 3.0 - u2 / 5.0))
    else:
        psi = math.atan2(ex, ey)
    if scalar_update(P, dx, 2, psi, r, W, 0.0, 1.0, prm.mag_bias_gain):
        S[HEADING_KNOWN] = 1.0
        if P[2, 2] < 2.0 * prm.gyr_noise * prm.mag_noise:
            S[HEADING_CONV] = 1.0
        fl |= F_MAG
    return fl


@numba.njit(cache=True, error_model="numpy", fastmath=_FM, inline="always")
def apply_correction(S, P, dx, prm, corrected):
    """q ← exp(δθ) ∘ q, b ← b + δb (clipped), then keep P symmetric and bounded."""
    if corrected:
        ew, ex, ey, ez = qexp(dx[0], dx[1], dx[2])
        qw, qx, qy, qz = qmul(ew, ex, ey, ez, S[Q], S[Q + 1], S[Q + 2], S[Q + 3])
        S[Q], S[Q + 1], S[Q + 2], S[Q + 3] = qw, qx, qy, qz
        if S[ACC_LP_INIT] > 0.0:
            # the low-pass state holds earth-frame vectors: re-express them in the corrected
            # earth frame so the correction is not fed back into the filter
            S[L1], S[L1 + 1], S[L1 + 2] = rotate(ew, ex, ey, ez, S[L1], S[L1 + 1], S[L1 + 2])
            S[L2], S[L2 + 1], S[L2 + 2] = rotate(ew, ex, ey, ez, S[L2], S[L2 + 1], S[L2 + 2])
        bm = prm.bias_max
        for a in range(3):
            S[B + a] = min(max(S[B + a] + dx[3 + a], -bm), bm)
    S[Q], S[Q + 1], S[Q + 2], S[Q + 3] = qnormalize(S[Q], S[Q + 1], S[Q + 2], S[Q + 3])
    for a in range(6):
        for b in range(a + 1, 6):
            s = 0.5 * (P[a, b] + P[b, a])
            P[a, b] = s
            P[b, a] = s
    # the bias block stays bounded (unobservable vertical bias in 6-D), the heading ≤ π
    bmax2 = prm.bias_init_sigma * prm.bias_init_sigma
    for a in range(3, 6):
        if P[a, a] > bmax2:
            sc = math.sqrt(bmax2 / P[a, a])
            for b in range(6):
                P[a, b] *= sc
                P[b, a] *= sc
    if P[2, 2] > math.pi * math.pi:
        sc = math.sqrt(math.pi * math.pi / P[2, 2])
        for b in range(6):
            P[2, b] *= sc
            P[b, 2] *= sc


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def run_filter(acc, gyr, mag, dt, use_mag, prm, q_out, b_out, o_out, flags):
    """The filter loop over N samples; all arrays preallocated.

    acc, gyr, mag : (N, 3) float64, NaN = missing sample (mag ignored unless use_mag)
    dt : (N,) float64, dt[k] = t[k] − t[k−1] (dt[0] unused)
    prm : Params
    q_out (N, 4), b_out (N, 3), o_out (N, 3), flags (N,) uint8 : outputs — orientation, bias,
    hard-iron offset (NaN while not trusted) and flag bits (F_IMPOSSIBLE bits set on entry
    are kept)
    """
    n = acc.shape[0]
    S = np.zeros(N_STATE)
    S[Q] = 1.0
    S[QI] = 1.0
    P = np.zeros((6, 6))
    H = np.eye(4)
    dx = np.zeros(6)
    W = np.empty(6)
    C = np.zeros(6)
    A = np.empty((3, 3))
    T = np.empty((3, 3))
    nd = int(math.floor(prm.mag_delay))
    # ring buffer of the uncorrected gyro integration q_I (for the magnetometer latency):
    # the orientation at sample k − d, seen with today's corrections, is q_k ∘ q̄_I,k ∘ q_I,k−d
    ring = np.empty((nd + 2, 4))
    for k in range(n):
        fl = int(flags[k]) & F_IMPOSSIBLE
        h = dt[k]
        ax, ay, az = acc[k, 0], acc[k, 1], acc[k, 2]
        wx, wy, wz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        acc_ok = not (math.isnan(ax) or math.isnan(ay) or math.isnan(az))
        an = math.sqrt(ax * ax + ay * ay + az * az) if acc_ok else 0.0
        if an == 0.0:
            acc_ok = False
        gyr_ok = not (math.isnan(wx) or math.isnan(wy) or math.isnan(wz))
        mx, my, mz, mn = 0.0, 0.0, 0.0, 0.0
        mag_ok = False
        if use_mag:
            mx, my, mz = mag[k, 0], mag[k, 1], mag[k, 2]
            mag_ok = not (math.isnan(mx) or math.isnan(my) or math.isnan(mz))
            mn = math.sqrt(mx * mx + my * my + mz * mz) if mag_ok else 0.0
            if mn == 0.0:
                mag_ok = False
            if mag_ok and S[MSCALE] == 0.0:
                S[MSCALE] = mn
                S[HI_C] = 1.0

        if S[INITIALIZED] == 0.0:
            if acc_ok:
                initialize(S, P, prm, ax, ay, az, mx, my, mz, mag_ok, mn)
                fl |= F_INIT
                for c in range(4):
                    q_out[k, c] = S[Q + c]
                for c in range(3):
                    b_out[k, c] = S[B + c]
                    o_out[k, c] = math.nan
            else:
                for c in range(4):
                    q_out[k, c] = math.nan
                for c in range(3):
                    b_out[k, c] = math.nan
                    o_out[k, c] = math.nan
            flags[k] = fl
            continue

        step_coeffs(C, prm, h)
        f, gap = predict(S, P, A, T, prm, wx, wy, wz, gyr_ok, h)
        fl |= f
        for a in range(6):
            dx[a] = 0.0
        if gyr_ok and acc_ok and not gap:
            fl |= rest_update(S, P, dx, W, C, prm, wx, wy, wz, ax, ay, az, h)
        elif gap:
            S[REST_T] = 0.0  # (a single missing acc/gyr sample neither counts nor resets)
        if acc_ok and h > 0.0:
            fl |= gravity_update(S, P, dx, W, C, prm, ax, ay, az, h)
        slot = k % (nd + 2)
        for c in range(4):
            ring[slot, c] = S[QI + c]
        S[N_RING] = min(S[N_RING] + 1.0, nd + 2.0)
        if mag_ok and h > 0.0:
            fl |= mag_update(S, P, dx, W, C, ring, H, prm, mx, my, mz, mn, h, k)
        apply_correction(S, P, dx, prm, (fl & (F_REST | F_ACC | F_MAG)) != 0)
        for c in range(4):
            q_out[k, c] = S[Q + c]
        for c in range(3):
            b_out[k, c] = S[B + c]
            o_out[k, c] = S[HI + c] * S[MSCALE] if S[HI_OK] > 0.0 else math.nan
        flags[k] = fl | F_INIT
