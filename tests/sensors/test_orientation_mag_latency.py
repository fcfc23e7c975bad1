"""A magnetometer latency that is not a whole number of samples (BROAD's 35 ms at 48 Hz is 1.67)."""
from __future__ import annotations

import numpy as np

from motionfusion import rotations as rot
from motionfusion.sensors.orientation import estimate_orientation


def _yaw(a):
    return np.stack([np.cos(a / 2), 0 * a, 0 * a, np.sin(a / 2)], -1)


def test_fractional_magnetometer_latency_is_interpolated():
    """A sensor turning about the vertical at 2 rad/s, its magnetometer 1.5 samples late: with the
    true latency the heading is exact (the blend of the orientations 1 and 2 samples back is the
    orientation 1.5 back, to the nlerp's O(Δθ²) ≈ 1e-4 rad); rounded to 1 or 2 samples the field is
    turned by half a sample (ω / 2 / rate = 1.1°), and the filter follows it about that much."""
    rate, w = 50.0, 2.0
    t = np.arange(int(60 * rate)) / rate
    q = _yaw(w * t)
    acc = rot.rotate(rot.conjugate(q), np.array([0.0, 0.0, 9.81]))
    gyr = np.tile([0.0, 0.0, w], (len(t), 1))
    mag = rot.rotate(rot.conjugate(_yaw(w * (t - 1.5 / rate))), np.array([0.0, 20.0, -40.0]))  # ENU field
    err = {}
    for d in (1.0, 1.5, 2.0):
        qe = estimate_orientation(acc, gyr, mag, rate=rate, method="ours", mag_delay=d / rate)
        err[d] = float(np.degrees(rot.angle_between(qe[len(t) // 2:], q[len(t) // 2:])).mean())
    half_sample = np.degrees(w / 2 / rate)
    assert err[1.5] < 0.05, err
    assert min(err[1.0], err[2.0]) > 0.5 * half_sample, err
