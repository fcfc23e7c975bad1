"""One clock: Motion, ImuStream and DepthSequence resample on the same grid and honour t."""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.errors import ParameterError
from motionfusion.sensors.depth_camera import KINECT_V1_320x240
from motionfusion.sensors.depth_sequence import DepthSequence
from motionfusion.sensors.imu import ImuStream
from motionfusion.timebase import interpolation_weights, lerp, resample_grid


def test_linear_signals_are_reproduced_exactly_and_gaps_become_nan():
    t = np.sort(np.random.default_rng(1).uniform(0, 2, 60))
    t = np.concatenate([t[t < 0.8], t[t > 1.3]])          # a 0.5 s dropout
    a = np.stack([3 * t - 1, -t], axis=1)
    grid = resample_grid(t, 25.0)
    assert grid[0] == t[0] and grid[-1] <= t[-1] + 1e-12 and np.allclose(np.diff(grid), 0.04)
    i0, w, ok = interpolation_weights(t, grid, max_gap=0.2)
    out = lerp(a, i0, w, ok)
    np.testing.assert_allclose(out[ok], np.stack([3 * grid - 1, -grid], axis=1)[ok], atol=1e-12)
    inside = (grid > t[t < 0.8][-1]) & (grid < t[t > 1.3][0])
    assert np.all(np.isnan(out[inside])) and not np.any(np.isnan(out[~inside]))


def test_imu_stream_resample_honours_time_stamps():
    rng = np.random.default_rng(0)
    t = 10.0 + np.cumsum(rng.uniform(0.008, 0.012, 300))    # jittered 100 Hz clock starting at 10 s
    w_true = 0.7                                            # rad/s about z
    q = rot.from_axis_angle([0, 0, 1], w_true * (t - t[0]))[:, None]
    acc = np.stack([np.sin(t), np.cos(t), t], axis=1)[:, None]
    s = ImuStream(names=["x"], rate=100.0, q=q, acc=acc, t=t)
    r = s.resample(50.0)
    assert r.rate == 50.0 and r.t[0] == t[0] and np.allclose(np.diff(r.t), 0.02)
    # slerp of a constant-rate rotation is exact; linear interpolation of smooth acc within O(dt²)
    ang = rot.angle_between(r.q[:, 0], rot.from_axis_angle([0, 0, 1], w_true * (r.t - t[0])))
    assert np.max(np.abs(ang)) < 1e-9
    np.testing.assert_allclose(r.acc[:, 0, 0], np.sin(r.t), atol=2e-5)
    # ignoring t (uniform 100 Hz) would place samples wrongly by up to the accumulated jitter
    drift = abs((t[-1] - t[0]) - 299 / 100.0)
    assert drift > 0.01


def test_motion_resample_uses_the_same_grid(hdm05_bd):
    _, m = hdm05_bd
    m = m[:61]
    r = m.resample(30.0)
    grid = resample_grid(m.times, 30.0)
    assert r.n_frames == grid.size and r.t is None
    np.testing.assert_allclose(r.joint_positions()[::1], m.joint_positions()[::4][: r.n_frames], atol=1e-9)
    mt = type(m)(m.skeleton, m.channels, m.rate, t=5.0 + m.times)
    rt = mt.resample(30.0)
    assert rt.t[0] == 5.0 and np.allclose(rt.channels, r.channels, atol=1e-12)
    with pytest.raises(ParameterError):
        m.resample(0)
    with pytest.raises(ParameterError):
        type(m)(m.skeleton, m.channels[:3], m.rate, t=[0.0, 0.0, 1.0])


def test_depth_sequence_resample_picks_nearest_frames():
    z = np.stack([np.full(KINECT_V1_320x240.shape, 1.0 + i) for i in range(9)])
    seq = DepthSequence(z, KINECT_V1_320x240, rate=120.0)
    r = seq.resample(30.0)
    assert r.n_frames == 3 and [float(r.frame(i)[0, 0]) for i in range(3)] == [1.0, 5.0, 9.0]


@pytest.mark.parametrize("t, needle", [([0.0, 1.0, 2.0], "3 time stamps for 4 "),
                                       ([0.0, 1.0, 1.0, 2.0], "strictly increasing (%s 2)"),
                                       ([0.0, np.nan, 1.0, 2.0], "strictly increasing (%s 1)")])
def test_every_stream_checks_time_stamps_by_one_rule(hdm05_bd, t, needle):
    from motionfusion.motion import Motion

    sk, _ = hdm05_bd
    streams = {"frame": [lambda: Motion(sk, np.zeros((4, sk.n_channels)), rate=10.0, name="w", t=t),
                         lambda: DepthSequence(np.zeros((4, 240, 320)), KINECT_V1_320x240, t=t)],
               "sample": [lambda: ImuStream(["a"], rate=10.0, gyr=np.zeros((4, 1, 3)), t=t)]}
    for unit, makers in streams.items():
        for make in makers:
            with pytest.raises(ParameterError) as e:
                make()
            assert needle.replace("%s", unit) in str(e.value)
    ok = [0.0, 0.1, 0.3, 0.4]
    assert Motion(sk, np.zeros((4, sk.n_channels)), rate=10.0, t=ok).t.tolist() == ok
    assert DepthSequence(np.zeros((4, 240, 320)), KINECT_V1_320x240, t=ok).t.dtype == np.float64
