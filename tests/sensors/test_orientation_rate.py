"""The orientation filter ``method="ours"`` at other sampling rates than the one it was tuned at.

Its few tuned parameters were chosen on BROAD at 285.7 Hz; users record at 30–200 Hz. Every time
constant and noise density of the filter is in seconds (√Hz), so a lower rate must cost only
what the physics costs (coarser gyro integration, fewer accelerometer samples), not a lock-on
or a time constant counted in samples. No parameter is tuned here.

Bounds: BROAD trial 02 measured 1.05° at the full rate, 1.05° at 1/3 and 1.23° at 1/6 (total
RMSE over the movement); the bound 1.5 × full + 0.3° leaves room for a machine's rounding and
fails for a time constant counted in samples (acc_tau per sample: 1/6 rate → 6 × as slow). The
virtual test measured (8 bundled HDM05 clips, thesis-ch6 layout, NoiseModel on): 6.83° at
120 Hz, 7.64° at 30 Hz (VQF 6.47° / 6.92°); before the fix 5.63° / 9.82°, i.e. +4.2°.
"""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from motionfusion.evaluation.orientation import orientation_rmse
from motionfusion.sensors.orientation import estimate_orientation, orient_stream

from conftest import SHARED, needs_shared

BROAD = SHARED / "imu_broad"


@needs_shared
@pytest.mark.parametrize("step", [3, 6])
def test_broad_downsampled_keeps_accuracy(step):
    """Trial 02 (slow rotation), every 3rd / 6th sample (95 / 48 Hz), reference downsampled alike."""
    from motionfusion.io.broad import BROAD_SENSOR_PARAMS, read_broad

    tr = read_broad(BROAD / "02_undisturbed_slow_rotation_B.hdf5")
    s = tr.stream

    def rmse(k):
        q = estimate_orientation(s.acc[::k, 0], s.gyr[::k, 0], s.mag[::k, 0], rate=s.rate / k,
                                 **BROAD_SENSOR_PARAMS)
        return orientation_rmse(q, tr.opt_quat[::k], tr.movement[::k])["total_rmse_deg"]

    full = rmse(1)
    assert full < 1.5  # measured 1.05°
    low = rmse(step)
    assert low <= 1.5 * full + 0.3, (full, low)
    # the same bound fails for a low-pass whose time constant is counted in samples
    from motionfusion.sensors.orientation import DEFAULT_PARAMS
    q = estimate_orientation(s.acc[::step, 0], s.gyr[::step, 0], s.mag[::step, 0], rate=s.rate / step,
                             **BROAD_SENSOR_PARAMS, acc_tau=DEFAULT_PARAMS["acc_tau"] * step,
                             acc_noise=DEFAULT_PARAMS["acc_noise"] * step ** 0.5)
    wrong = orientation_rmse(q, tr.opt_quat[::step], tr.movement[::step])["total_rmse_deg"]
    assert wrong > low


def _tilted(rate, dur, kick):
    """A sensor at rest, tilted 20° about x; its first two samples carry a horizontal kick (m/s²).

    The first sample initializes the state, the second is the first the gravity low-pass sees.
    """
    n = int(dur * rate)
    th = np.radians(20.0)
    g_s = 9.81 * np.array([0.0, np.sin(th), np.cos(th)])       # specific force in the sensor
    acc = np.tile(g_s, (n, 1))
    acc[:2, 0] += kick
    gyr = np.zeros((n, 3))
    return acc, gyr, g_s / 9.81


@pytest.mark.parametrize("rate", [30.0, 120.0, 286.0])
def test_first_samples_motion_is_forgotten(rate):
    """The inclination must not lock onto the first samples (the cause of the rate dependence).

    A kick of 5 m/s² tilts the first two samples by 27°. The gravity low-pass used to start at
    the second and hold it for ~2 acc_tau whatever Δt it stood for: 1.5 s later the estimate was
    still off by 23°, 3 s later by 14° (at every rate). Now the low-pass starts as a running
    time-average in which the samples weigh their Δt: measured 3.9° / 1.3° / 0.6° at 1.5 s
    (30 / 120 / 286 Hz; the kick lasts 2 Δt, so it is a larger Δv at 30 Hz) and ≤ 0.5° at 3 s.
    """
    from motionfusion import rotations as rot

    acc, gyr, up = _tilted(rate, 3.0, 5.0)
    q = estimate_orientation(acc, gyr, None, rate=rate)
    up_est = rot.rotate(rot.conjugate(q), np.array([0.0, 0.0, 1.0]))
    err = np.degrees(np.arccos(np.clip(up_est @ up, -1, 1)))
    assert err[0] > 20.0  # the kicked sample initializes the state (so the test can fail)
    assert err[int(1.5 * rate)] < 6.0, err[int(1.5 * rate)]
    assert err[-1] < 1.5, err[-1]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_virtual_imus_30hz_close_to_120hz():
    """8 bundled HDM05 clips, thesis-ch6 IMUs with sensor noise: mean inclination error over the
    last 2/3 of each clip, ours at 30 Hz no worse than at 120 Hz by more than 1.5° (measured
    +0.8°; VQF +0.45° on the same input; before the fix +4.2°)."""
    from motionfusion.datasets import bundled
    from motionfusion.io.asf_amc import read_amc, read_asf
    from motionfusion.rotations import conjugate, rotate
    from motionfusion.sensors.noise import NoiseModel
    from motionfusion.sensors.virtual import simulate_imu

    files = sorted(glob.glob(str(bundled("hdm05", "amc") / "*.amc.gz")))[:8]
    assert len(files) == 8, "the HDM05 excerpt ships with the package"
    z = np.array([0.0, 0.0, 1.0])
    err = {}
    for rate in (120, 30):
        e = []
        for fn in files:
            actor = os.path.basename(fn).split("_")[1]
            sk = read_asf(str(bundled("hdm05", "asf") / f"HDM_{actor}.asf.gz"))
            s = simulate_imu(read_amc(fn, sk).resample(rate), "thesis-ch6", noise=NoiseModel(),
                             rng=np.random.default_rng(0))
            up_t = rotate(conjugate(s.q), z)
            up_e = rotate(conjugate(orient_stream(s, method="ours", use_mag=True).q), z)
            ang = np.degrees(np.arccos(np.clip((up_t * up_e).sum(-1), -1, 1)))
            e.append(np.nanmean(ang[len(ang) // 3:]))
        err[rate] = float(np.mean(e))
    assert err[120] < 9.0, err
    assert err[30] <= err[120] + 1.5, err
