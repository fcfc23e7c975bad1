"""Virtual accelerometers at the first and last samples of a clip read what they read in the middle.

The 10 Hz low-pass (``filtfilt``) used to pad the ends by an odd reflection of 15 samples and to
start from a constant-signal state: a body at constant velocity read ~0.9 m/s² too much at the
first sample and ~1.7 m/s² at the last, a constant acceleration was halved-and-more at the ends.
Positions are exact polynomials here, so the expected readings are exact; the tolerance is the
filter's settling tolerance (1e-13 of the signal) amplified by 1/Δt², well under 1e-6 m/s².
"""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.motion import Motion
from motionfusion.sensors.virtual import simulate_imu

G = np.array([0.0, 0.0, 9.81])
TOL = 1e-6  # m/s²


def _root_translation_motion(m, v, a, rate, n):
    """Frame 40 of a real clip (a non-trivial pose) carried along p(t) = p0 + v t + a t² / 2 (world)."""
    sk = m.skeleton
    ch = np.repeat(m.channels[40:41], n, axis=0)
    t = np.arange(n) / rate
    # the ASF root translation channels act along fixed world axes (y-up file): measure them
    cols = [sk.channel_names.index(f"root.t{c}") for c in "xyz"]
    p0 = sk.forward_kinematics(ch[:1])[1][0, 0]
    M = np.array([sk.forward_kinematics(ch[:1] + np.eye(sk.n_channels)[c])[1][0, 0] - p0 for c in cols])
    disp_world = v[None] * t[:, None] + 0.5 * a[None] * t[:, None] ** 2
    ch[:, cols] += np.linalg.solve(M.T, disp_world.T).T
    return Motion(sk, ch, rate)


def _expected(stream, a_world):
    return rot.rotate(rot.conjugate(stream.q), np.asarray(a_world) + G)


@pytest.mark.parametrize("smooth_hz", [10.0, None])
@pytest.mark.parametrize("rate", [120.0, 60.0])
@pytest.mark.parametrize("case, v, a", [
    ("rest", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ("walk", [1.3, -0.4, 0.0], [0.0, 0.0, 0.0]),
    ("constant acceleration", [0.5, 0.2, -0.1], [2.0, -1.5, 3.0]),
])
def test_first_and_last_samples_read_the_true_specific_force(hdm05_bd, smooth_hz, rate, case, v, a):
    _, m = hdm05_bd
    n = int(2 * rate)
    mo = _root_translation_motion(m, np.array(v), np.array(a), rate, n)
    # the FK root really follows the polynomial
    P = mo.joint_positions()[:, 0]
    np.testing.assert_allclose((P[2:] - 2 * P[1:-1] + P[:-2]) * rate**2, np.broadcast_to(a, (n - 2, 3)), atol=1e-7)
    s = simulate_imu(mo, "thesis-ch3", smooth_hz=smooth_hz)
    err = np.linalg.norm(s.acc - _expected(s, a), axis=-1)        # (N, S)
    assert err[0].max() < TOL and err[-1].max() < TOL, (err[0].max(), err[-1].max())
    assert err.max() < TOL
    # the pose does not turn: no rotation rate anywhere, ends included
    assert np.abs(s.gyr).max() < 1e-6


def test_windowed_long_constant_acceleration_is_exact_everywhere(hdm05_bd):
    """The time windows of long inputs are continued the same way: their seams stay exact."""
    from motionfusion.sensors import virtual

    _, m = hdm05_bd
    mo = _root_translation_motion(m, np.array([0.2, 0.0, 0.0]), np.array([0.3, 0.1, -0.2]), 120.0, 1500)
    q, p = virtual.sensor_trajectories(mo, virtual.layout(mo.skeleton, "thesis-ch3"))
    s = virtual.imu_from_trajectory(q, p, 120.0, [f"s{i}" for i in range(q.shape[1])], smooth_hz=10.0, chunk=400)
    err = np.linalg.norm(s.acc - _expected(s, [0.3, 0.1, -0.2]), axis=-1)
    assert err.max() < TOL, err.max()
