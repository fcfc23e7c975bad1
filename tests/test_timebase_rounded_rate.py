"""Resampling a stream whose rate comes from a rounded frame time keeps its last sample.

A BVH ``Frame Time: 0.0333333`` is 30.00003 Hz: N frames span (N − 1) × 0.0333333 s, a hair less
than (N − 1) / 30 s, and a grid end computed without tolerance drops the last frame. The rule
lives in :func:`motionfusion.timebase.resample_grid`, so every stream gets it.
"""
import numpy as np
import pytest

from conftest import SHARED
from motionfusion.sensors.depth_camera import KINECT_V1_320x240
from motionfusion.sensors.depth_sequence import DepthSequence
from motionfusion.sensors.imu import ImuStream
from motionfusion.timebase import GRID_END_TOLERANCE, resample_grid

FRAME_TIME = 0.0333333                     # as Bandai Namco's BVH files write it
BANDAI = SHARED / "mocap_bandai_namco_1" / "data" / "dataset-1_bow_active_001.bvh"


@pytest.mark.parametrize("n", [2, 128, 301, 3000])
def test_grid_of_a_rounded_rate_keeps_every_frame(n):
    times = np.arange(n) * FRAME_TIME
    grid = resample_grid(times, 30.0)
    assert grid.size == n
    # the last grid point overshoots by (n − 1) × 1e-6 periods: within the documented tolerance
    assert 0 <= grid[-1] - times[-1] <= GRID_END_TOLERANCE / 30.0


def test_grid_still_stops_short_of_a_real_partial_period():
    # 120 → 50 Hz: 13 frames span 0.1 s = 5 new periods exactly; 12 frames span 11/120 s = 4.58 periods
    assert resample_grid(np.arange(13) / 120.0, 50.0).size == 6
    assert resample_grid(np.arange(12) / 120.0, 50.0).size == 5
    # a point short of the end by more than the tolerance is not drawn (no extrapolation)
    span = 1.0 - 2 * GRID_END_TOLERANCE / 10.0
    assert resample_grid([0.0, span], 10.0).size == 10
    assert resample_grid([0.0, 1.0], 10.0).size == 11


def _check_motion(m):
    r = m.resample(30.0)
    assert r.n_frames == m.n_frames
    # the new frames sit at k/30 s, the old at k × 0.0333333 s: at most (N − 1) × 1e-6 of a frame
    # apart, so joints move by at most that fraction of one frame's displacement
    p, pr = m.joint_positions(), r.joint_positions()
    step = np.max(np.linalg.norm(np.diff(p, axis=0), axis=-1))
    np.testing.assert_allclose(pr, p, atol=max(1e-12, 2 * (m.n_frames - 1) * 1e-6 * step + 1e-9))


def test_motion_at_a_rounded_rate_keeps_its_last_frame(hdm05_bd):
    _, m = hdm05_bd
    m = type(m)(m.skeleton, m.channels[:128], rate=1.0 / FRAME_TIME)
    _check_motion(m)
    mt = type(m)(m.skeleton, m.channels, rate=m.rate, t=2.0 + np.arange(m.n_frames) * FRAME_TIME)
    rt = mt.resample(30.0)
    assert rt.n_frames == m.n_frames and rt.t[0] == 2.0


def test_bvh_with_a_rounded_frame_time_resampled_to_30_hz_keeps_its_last_frame(hdm05_bd, tmp_path):
    """A BVH written with ``Frame Time: 0.0333333`` (as Bandai Namco's) read back and resampled."""
    from motionfusion.io import read_bvh
    from motionfusion.io.bvh import write_bvh

    _, m = hdm05_bd
    m = type(m)(m.skeleton, m.channels[:97], rate=30.0)
    p = tmp_path / "rounded.bvh"
    write_bvh(p, m)
    text = p.read_text().splitlines()
    k = next(i for i, line in enumerate(text) if line.startswith("Frame Time:"))
    text[k] = f"Frame Time: {FRAME_TIME}"
    p.write_text("\n".join(text) + "\n")
    r = read_bvh(p)
    assert abs(r.rate - 30.00003) < 1e-4
    _check_motion(r)


@pytest.mark.skipif(not BANDAI.is_file(),
                    reason="the Bandai Namco BVH set (../shared/data/mocap_bandai_namco_1) is not present")
def test_bandai_bvh_resampled_to_30_hz_keeps_its_last_frame():
    from motionfusion.io import read_bvh

    m = read_bvh(BANDAI)
    assert abs(m.rate - 30.00003) < 1e-4
    _check_motion(m)


def test_imu_and_depth_streams_at_a_rounded_rate_keep_their_last_sample():
    n = 90
    acc = np.random.default_rng(3).normal(size=(n, 1, 3))
    s = ImuStream(["x"], rate=1.0 / FRAME_TIME, acc=acc)
    r = s.resample(30.0)
    assert r.n_samples == n
    np.testing.assert_allclose(r.acc[-1], acc[-1], atol=1e-12)
    z = np.stack([np.full(KINECT_V1_320x240.shape, 1.0 + i) for i in range(n)])
    d = DepthSequence(z, KINECT_V1_320x240, rate=1.0 / FRAME_TIME).resample(30.0)
    assert d.n_frames == n and float(d.frame(n - 1)[0, 0]) == float(n)
