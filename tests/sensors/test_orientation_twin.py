"""The numba kernel of ``method="ours"`` equals its plain-Python twin (``orientation_twin``).

Random inputs and real BROAD excerpts; every branch that matters is visited (checked through
the flags): rest, gravity, heading, disturbance, new-field acceptance, hard-iron correction,
magnetometer latency, NaN samples, gaps, saturation, impossible samples.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.sensors import orientation as ori
from motionfusion.sensors.orientation import (
    FLAG_ACC_USED, FLAG_GYR_INVALID, FLAG_HARD_IRON, FLAG_IMPOSSIBLE, FLAG_MAG_DISTURBED,
    FLAG_MAG_USED, FLAG_REST, estimate_orientation,
)

from conftest import SHARED, needs_shared
from orientation_twin import twin

BROAD = SHARED / "imu_broad"


def _excerpt(name, t0, t1):
    from motionfusion.io.broad import read_broad

    tr = read_broad(BROAD / f"{name}.hdf5")
    i0, i1 = int(t0 * tr.rate), int(t1 * tr.rate)
    s = tr.stream
    return s.acc[i0:i1, 0].copy(), s.gyr[i0:i1, 0].copy(), s.mag[i0:i1, 0].copy(), tr.rate


def _compare(acc, gyr, mag, rate, t=None, expect_warning=False, **params):
    """Run kernel (through the public call) and twin on the same input; assert equality."""
    n = len(acc)
    dt, rate_ = ori._time_steps(n, rate, t)
    with (pytest.warns(ori.ImplausibleSampleWarning) if expect_warning else _nullcontext()):
        q, info = estimate_orientation(acc, gyr, mag, rate=rate, t=t, return_info=True, **params)
    with warnings.catch_warnings():  # (already checked above)
        warnings.simplefilter("ignore", ori.ImplausibleSampleWarning)
        acc_s, gyr_s, mag_s, bad, _ = ori._screen_impossible(
            np.asarray(acc, float), np.asarray(gyr, float), None if mag is None else np.asarray(mag, float), params)
    flags_in = np.where(bad, FLAG_IMPOSSIBLE, 0).astype(np.uint8)
    qt, bt, ot, ft = twin(acc_s, gyr_s, mag_s, dt, mag_s is not None, ori._params(params, rate_), flags_in)
    np.testing.assert_array_equal(np.isnan(q), np.isnan(qt))
    np.testing.assert_allclose(np.nan_to_num(q), np.nan_to_num(qt), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.nan_to_num(info["bias"]), np.nan_to_num(bt), rtol=0, atol=1e-11)
    np.testing.assert_array_equal(np.isnan(info["mag_offset"]), np.isnan(ot))
    np.testing.assert_allclose(np.nan_to_num(info["mag_offset"]), np.nan_to_num(ot), rtol=0, atol=1e-8)
    np.testing.assert_array_equal(info["flags"], ft)
    return info["flags"]


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def _warned(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ori.ImplausibleSampleWarning)
        return fn()


@needs_shared
def test_twin_real_9d_fast_rotation_with_latency_and_hard_iron():
    """Trial 07, 25–45 s (rest → fast rotation): latency, disturbance flags, hard-iron fit."""
    acc, gyr, mag, rate = _excerpt("07_undisturbed_fast_rotation_B", 25.0, 45.0)
    # a 12 µT offset fixed to the sensor from 6 s on, and a fast (5 s) hard-iron fit, so that
    # the corrected field is used within the excerpt
    mag[int(6 * rate):] += [4.0, -3.0, 11.0]
    fl = _compare(acc, gyr, mag, rate, mag_delay=0.035, rest_min_t=0.5, hard_iron_tau=5.0,
                  hard_iron_max_sigma=0.05)
    for bit in (FLAG_REST, FLAG_ACC_USED, FLAG_MAG_USED, FLAG_MAG_DISTURBED, FLAG_HARD_IRON):
        assert (fl & bit).any(), bit


@needs_shared
def test_twin_real_with_nan_gaps_impossible_and_6d():
    """Trial 32 around the magnet: NaNs, a time gap, a 1e30 sample, and the 6-D mode."""
    acc, gyr, mag, rate = _excerpt("32_disturbed_attached_magnet_1cm", 28.0, 42.0)
    acc[100:103] = np.nan
    gyr[200:205] = np.nan
    mag[300:600] = np.nan
    acc[700, 1] = 1e30
    t = np.arange(len(acc)) / rate
    t[900:] += 0.5  # a 0.5 s gap
    fl = _compare(acc, gyr, mag, None, t=t, expect_warning=True, mag_min_undisturbed=0.2,
                  mag_new_time=1.0, mag_new_min_gyr=0.0)
    assert (fl & FLAG_MAG_DISTURBED).any() and (fl[200:205] & FLAG_GYR_INVALID).all()
    assert fl[900] & FLAG_GYR_INVALID and fl[700] & FLAG_IMPOSSIBLE and not fl[700] & FLAG_ACC_USED
    _warned(lambda: _compare(acc, gyr, None, rate))


@pytest.mark.parametrize("seed", [7, 8])
def test_twin_random(seed):
    rng = np.random.default_rng(seed)
    n = 1500
    q_true = rot.normalize(rng.standard_normal(4))
    acc = rot.rotate(rot.conjugate(q_true), [0, 0, 9.81]) + rng.standard_normal((n, 3)) * 2.0
    gyr = rng.standard_normal((n, 3)) * 0.5
    mag = rot.rotate(rot.conjugate(q_true), [0, 20, -40]) + rng.standard_normal((n, 3)) * 5.0
    mag[n // 2:] += [15.0, 0.0, 5.0]  # a new field: new-field acceptance
    fl = _compare(acc, gyr, mag, 100.0, expect_warning=True, gyr_range=1.0, acc_range=12.0, mag_delay=0.05,
                  hard_iron_tau=3.0, hard_iron_max_sigma=1.0, mag_new_time=2.0, mag_max_reject=3.0,
                  mag_bias_gain=0.5, motion_bias_gain=0.7)
    assert (fl & FLAG_GYR_INVALID).any() and (fl & FLAG_MAG_DISTURBED).any() and (fl & FLAG_MAG_USED).any()
