"""What a body-worn user meets: absurd samples, saturation, clock jitter and dropped samples, a
new magnetic field, a magnet fixed to the sensor. For each: flagged, and ridden through.

Real BROAD recordings from ``../shared/data`` with the disturbance added (saturation by
clipping, a 1e30 glitch, jittered stamps, a scaled or offset magnetometer). Bounds are the
measured values (in the docstrings) with a margin; each test also runs a variant that fails the
bound (the disturbance unhandled) so that it can fail.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from motionfusion.evaluation.orientation import orientation_rmse
from motionfusion.sensors.imu import ImuStream
from motionfusion.sensors.orientation import (
    FLAG_ACC_USED, FLAG_GYR_INVALID, FLAG_HARD_IRON, FLAG_IMPOSSIBLE, FLAG_MAG_DISTURBED,
    FLAG_MAG_USED, ImplausibleSampleWarning, estimate_orientation, orient_stream,
)

from conftest import SHARED, needs_shared

BROAD = SHARED / "imu_broad"
DELAY = {"mag_delay": 0.035}  # BROAD's sensor profile (io.broad.BROAD_SENSOR_PARAMS)


def _trial(name, t0=None, t1=None):
    from motionfusion.io.broad import read_broad

    tr = read_broad(BROAD / f"{name}.hdf5")
    i0 = 0 if t0 is None else int(t0 * tr.rate)
    i1 = len(tr.movement) if t1 is None else int(t1 * tr.rate)
    s = tr.stream
    return dict(acc=s.acc[i0:i1, 0].copy(), gyr=s.gyr[i0:i1, 0].copy(), mag=s.mag[i0:i1, 0].copy(),
                ref=tr.opt_quat[i0:i1], mov=tr.movement[i0:i1], rate=tr.rate)


def _rmse(d, q, sel=None):
    sel = slice(None) if sel is None else sel
    return orientation_rmse(q, d["ref"][sel], d["mov"][sel])["total_rmse_deg"]


# ---------------------------------------------------------------------------------------------
# physically impossible samples (issue #15)
# ---------------------------------------------------------------------------------------------
@needs_shared
@pytest.mark.parametrize("method", ["ours", "vqf", "fusion", "madgwick"])
def test_one_absurd_sample_is_missing_for_every_method(method):
    """One 1e30 m/s² accelerometer value: a warning that counts it, then the clean result.

    Screened, every method is within 0.05° of its clean run on this excerpt. Unscreened, such
    a sample in the middle of trial 02 sends the VQF library to 69° (its low-pass state never
    recovers).
    """
    d = _trial("02_undisturbed_slow_rotation_B", 30.0, 45.0)
    p = DELAY if method == "ours" else {}
    clean = _rmse(d, estimate_orientation(d["acc"], d["gyr"], d["mag"], rate=d["rate"], method=method, **p))
    acc = d["acc"].copy()
    acc[len(acc) // 2, 2] = 1e30
    with pytest.warns(ImplausibleSampleWarning, match=r"acc: 1 sample\(s\) beyond ±2000"):
        q, info = estimate_orientation(acc, d["gyr"], d["mag"], rate=d["rate"], method=method,
                                       return_info=True, **p)
    assert info["impossible"] == {"acc": 1}
    assert abs(_rmse(d, q) - clean) < 0.05
    if method == "ours":
        assert info["flags"][len(acc) // 2] & FLAG_IMPOSSIBLE
    if method == "vqf":
        # the can-fail variant: the VQF library itself on the unscreened sample (the whole
        # trial, the sample in the middle of the motion as in the benchmark: 69°)
        import vqf

        full = _trial("02_undisturbed_slow_rotation_B")
        acc = full["acc"].copy()
        acc[len(acc) // 2, 2] = 1e30
        raw = vqf.VQF(1.0 / full["rate"]).updateBatch(np.ascontiguousarray(full["gyr"]), acc,
                                                      np.ascontiguousarray(full["mag"]))["quat9D"]
        assert _rmse(full, raw) > 20.0


def test_infinite_and_out_of_range_values_become_missing():
    n = 500
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    gyr = np.zeros((n, 3))
    mag = np.tile([0.0, 20.0, -40.0], (n, 1))
    gyr[10] = [np.inf, 0, 0]
    gyr[11] = [0, -150.0, 0]           # beyond any gyroscope: > 100 rad/s
    mag[20] = [0, 0, 1e7]              # > 100 × the median field norm
    acc[30] = [0, 0, 40.0]             # fine in general, but beyond 1.5 × a 2 g range
    with pytest.warns(ImplausibleSampleWarning) as rec:
        q, info = estimate_orientation(acc, gyr, mag, rate=100.0, acc_range=19.62, return_info=True)
    msg = str(rec[0].message)
    assert "gyr: 2 sample(s)" in msg and "mag: 1 sample(s)" in msg and "acc: 1 sample(s)" in msg
    assert info["impossible"] == {"acc": 1, "gyr": 2, "mag": 1}
    assert np.isfinite(q).all()
    assert (info["flags"][[10, 11, 20, 30]] & FLAG_IMPOSSIBLE).all()
    assert not (info["flags"][:10] & FLAG_IMPOSSIBLE).any()
    # a plain recording gives no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", ImplausibleSampleWarning)
        estimate_orientation(acc[:5], gyr[:5], mag[:5], rate=100.0)


def test_orient_stream_warning_names_the_sensor():
    n = 300
    acc = np.tile([0.0, 0.0, 9.81], (n, 2, 1))
    acc[5, 1] = [1e30, 0, 0]
    s = ImuStream(names=["wrist", "ankle"], rate=100.0, acc=acc, gyr=np.zeros((n, 2, 3)))
    for method in ("ours", "vqf"):
        with pytest.warns(ImplausibleSampleWarning, match="sensor 'ankle': .*acc: 1 sample"):
            o = orient_stream(s, method=method)
        assert np.isfinite(o.q).all()


# ---------------------------------------------------------------------------------------------
# saturation
# ---------------------------------------------------------------------------------------------
@needs_shared
def test_accelerometer_saturation_is_ridden_through():
    """Trial 16 (fast translation, up to 9.6 g), 20–80 s, clipped at ±3 g (16 % of samples).

    Measured with ``acc_range`` = 3 g: 2.1° (clean 0.78°); without telling the filter the
    range 15.3°, VQF 20.6°. A clipped sample biases the earth-frame low-pass of a, so the
    inclination update waits 2 ``acc_tau`` after the last one.
    """
    d = _trial("16_undisturbed_fast_translation_B", 20.0, 80.0)
    lim = 3 * 9.81
    acc = np.clip(d["acc"], -lim, lim)
    sat = (np.abs(acc) >= lim).any(axis=1)
    assert 0.1 < sat.mean() < 0.3
    q, info = estimate_orientation(acc, d["gyr"], d["mag"], rate=d["rate"], acc_range=lim,
                                   return_info=True, **DELAY)
    assert not (info["flags"][sat] & FLAG_ACC_USED).any()
    assert _rmse(d, q) < 4.0
    blind = estimate_orientation(acc, d["gyr"], d["mag"], rate=d["rate"], **DELAY)
    assert _rmse(d, blind) > 8.0


@needs_shared
def test_gyroscope_saturation_is_flagged():
    """Trial 07 (fast rotation, up to 24 rad/s), 20–80 s, clipped at ±21 rad/s (0.6 %).

    Measured 2.45° (clean 1.74°, VQF 2.66°; 2.42° without telling the filter the range — the
    clipped rotation is lost either way, the inflated attitude variance does not win it back
    here). What the range buys is the flag on exactly the saturated samples.
    """
    d = _trial("07_undisturbed_fast_rotation_B", 20.0, 80.0)
    lim = 21.0
    gyr = np.clip(d["gyr"], -lim, lim)
    sat = (np.abs(gyr) >= lim).any(axis=1)
    assert sat.any()
    q, info = estimate_orientation(d["acc"], gyr, d["mag"], rate=d["rate"], gyr_range=lim,
                                   return_info=True, **DELAY)
    assert (info["flags"][sat] & FLAG_GYR_INVALID).all()
    assert not (info["flags"][~sat] & FLAG_GYR_INVALID).any()
    assert _rmse(d, q) < 3.5


# ---------------------------------------------------------------------------------------------
# time stamps: jitter and dropped samples
# ---------------------------------------------------------------------------------------------
@needs_shared
def test_clock_jitter_and_dropped_samples():
    """Trial 02, 25–85 s. Stamps jittered by ±0.3 sample: 1.160° vs 1.159° clean. 30 % of the
    samples dropped at random, true stamps kept: 2.85°; the same with the stamps ignored (as
    if uniformly sampled): 24.5°."""
    d = _trial("02_undisturbed_slow_rotation_B", 25.0, 85.0)
    rate = d["rate"]
    n = len(d["acc"])
    t = np.arange(n) / rate
    rng = np.random.default_rng(0)
    clean = _rmse(d, estimate_orientation(d["acc"], d["gyr"], d["mag"], rate=rate, **DELAY))
    tj = t + rng.uniform(-0.3, 0.3, n) / rate
    assert _rmse(d, estimate_orientation(d["acc"], d["gyr"], d["mag"], t=tj, **DELAY)) < clean + 0.1
    keep = rng.random(n) > 0.3
    keep[0] = True
    kept = {k: d[k][keep] for k in ("acc", "gyr", "mag", "ref", "mov")}
    q = estimate_orientation(kept["acc"], kept["gyr"], kept["mag"], t=t[keep], **DELAY)
    assert _rmse(kept, q) < 4.0
    q_bad = estimate_orientation(kept["acc"], kept["gyr"], kept["mag"], rate=rate, **DELAY)
    assert _rmse(kept, q_bad) > 10.0


# ---------------------------------------------------------------------------------------------
# magnetic field: a new homogeneous field, a magnet fixed to the sensor
# ---------------------------------------------------------------------------------------------
@needs_shared
def test_new_homogeneous_field_is_accepted():
    """Trial 02: from 60 s on the field is 25 % stronger everywhere (a new room). It is flagged
    disturbed at once and accepted as the new reference after ``mag_new_time`` (20 s) of
    rotation — measured 25.5 s; the heading runs on the gyroscope in between (total 1.12°)."""
    d = _trial("02_undisturbed_slow_rotation_B")
    rate = d["rate"]
    mag = d["mag"].copy()
    i0 = int(60 * rate)
    mag[i0:] *= 1.25
    q, info = estimate_orientation(d["acc"], d["gyr"], mag, rate=rate, return_info=True, **DELAY)
    fl = info["flags"]
    assert (fl[i0 + int(0.5 * rate): i0 + int(5 * rate)] & FLAG_MAG_DISTURBED).all()
    back = np.flatnonzero(fl[i0 + int(rate):] & FLAG_MAG_USED)
    assert back.size and 20.0 <= back[0] / rate + 1.0 <= 40.0
    assert (fl[int(100 * rate): int(150 * rate)] & FLAG_MAG_USED).mean() > 0.8
    assert _rmse(d, q) < 2.0
    # without new-field acceptance the field stays rejected until the 60 s limit
    _, info2 = estimate_orientation(d["acc"], d["gyr"], mag, rate=rate, return_info=True,
                                    mag_new_time=1e9, **DELAY)
    back2 = np.flatnonzero(info2["flags"][i0 + int(rate):] & FLAG_MAG_USED)
    assert back2.size == 0 or back2[0] / rate > 55.0


@needs_shared
def test_magnet_fixed_to_the_sensor_hard_iron():
    """Trial 07: a 12 µT offset fixed to the sensor from 36 s (like BROAD's attached magnets).
    The online hard-iron fit finds it (measured (4.25, −2.73, 10.78) µT for (4, −3, 11)) and
    the corrected field is used: 1.68° total; with the fit off 10.0°."""
    d = _trial("07_undisturbed_fast_rotation_B")
    rate = d["rate"]
    mag = d["mag"].copy()
    o_true = np.array([4.0, -3.0, 11.0])
    mag[int(36 * rate):] += o_true
    q, info = estimate_orientation(d["acc"], d["gyr"], mag, rate=rate, return_info=True, **DELAY)
    o = info["mag_offset"]
    trusted = np.flatnonzero(np.isfinite(o[:, 0]))
    assert trusted.size and np.linalg.norm(o[trusted[-1]] - o_true) < 1.5
    assert (info["flags"] & FLAG_HARD_IRON).mean() > 0.3
    assert _rmse(d, q) < 3.0
    off = estimate_orientation(d["acc"], d["gyr"], mag, rate=rate, hard_iron_tau=0.0, **DELAY)
    assert _rmse(d, off) > 6.0
