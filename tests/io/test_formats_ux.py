"""Regression tests from a new user's session on ``formats.describe`` (``motionfusion info``)."""
from pathlib import Path

import pytest

from motionfusion.io import hdf5
from motionfusion.io.formats import describe, load_motion
from motionfusion.sensors.virtual import simulate_imu

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


def test_info_of_motion_and_imu_at_different_rates_keeps_each_clock(tmp_path):
    # `render --imu` writes the motion at the depth rate (30 Hz) and the IMU at the mocap rate;
    # info used to print the motion's frame count with the IMU's rate (15 frames "at 120 Hz", 0.5 s)
    m = load_motion(DATA / "HDM_dg_06-03_03_120.amc.gz")[:60]
    imu = simulate_imu(m, "thesis-ch3")
    m30 = m.resample(30.0)
    out = tmp_path / "both.h5"
    with hdf5.create(out) as f:
        hdf5.write_motion_group(f, m30)
        hdf5.write_imu_group(f, imu)
    d = describe(out)
    assert d["frames"] == len(m30) and d["rate_hz"] == pytest.approx(30.0)
    assert d["duration_s"] == pytest.approx(d["frames"] / 30.0, abs=1e-3)
    assert d["imu_rate_hz"] == pytest.approx(120.0) and d["samples"] == 60
    assert d["imu_duration_s"] == pytest.approx(0.5)
