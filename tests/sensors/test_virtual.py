"""Virtual IMUs (thesis §2.2.5): physics checks with tolerances from the difference scheme."""
import json

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.datasets import bundled
from motionfusion.errors import FormatError
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.io.c3d import read_c3d
from motionfusion.motion import Motion
from motionfusion.sensors.layouts import PRESETS, layout
from motionfusion.sensors.noise import ChannelNoise, NoiseModel
from motionfusion.sensors.virtual import GRAVITY, marker_frame, simulate_imu, simulate_imu_from_markers

RATE = 120.0
DT = 1 / RATE


def static(m, n=30, frame=40):
    return Motion(m.skeleton, np.repeat(m.channels[frame:frame + 1], n, axis=0), m.rate)


@pytest.mark.parametrize("preset", list(PRESETS))
def test_resting_segments_read_plus_g_up(hdm05_bd, preset):
    _, m = hdm05_bd
    s = simulate_imu(static(m), preset)
    up_in_sensor = rot.rotate(rot.conjugate(s.q), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(s.acc, GRAVITY * up_in_sensor, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(s.acc, axis=-1), GRAVITY, atol=1e-9)
    np.testing.assert_allclose(s.gyr, 0.0, atol=1e-9)


def test_sensor_axes_follow_the_layout_rules(hdm05_bd):
    sk, _ = hdm05_bd
    rest = Motion(sk, sk.zero_pose(8), 120)
    s = simulate_imu(rest, "thesis-ch3")
    acc = dict(zip(s.names, s.acc[0]))
    # hip: X up → +g on X; shanks: X down along the bone → −g on X; forearms (T-pose): Z up → +g on Z
    assert acc["hip"][0] == pytest.approx(GRAVITY, abs=1e-9)
    assert acc["shank_l"][0] < -0.9 * GRAVITY and acc["shank_r"][0] < -0.9 * GRAVITY
    assert acc["forearm_l"][2] > 0.999 * GRAVITY and acc["forearm_r"][2] > 0.999 * GRAVITY


def _root_motion(sk, n, trans=None, yaw=None):
    ch = np.zeros((n, sk.n_channels))
    c = {name: i for i, name in enumerate(sk.channel_names)}
    if trans is not None:
        ch[:, c["root.tx"]] = trans  # ASF x (lateral) → world y ... reader-converted metres
    if yaw is not None:
        ch[:, c["root.ry"]] = yaw  # ASF y is up: a turn about world z
    return Motion(sk, ch, RATE)


def test_acceleration_is_second_derivative_of_position(hdm05_bd):
    sk, _ = hdm05_bd
    n = 240
    t = np.arange(n) * DT
    A, f = 0.3, 1.0
    # the finite-difference scheme itself: raw differences (the default 10 Hz low-pass is off)
    s = simulate_imu(_root_motion(sk, n, trans=A * np.sin(2 * np.pi * f * t)), "thesis-ch3", smooth_hz=None)
    m_world = rot.rotate(s.q, s.acc) - [0, 0, GRAVITY]
    P = s.pos
    analytic = -(2 * np.pi * f) ** 2 * (P - P.mean(axis=0, keepdims=True))
    # central second difference of a sinusoid: relative error (2π f Δt)² / 12
    tol = (2 * np.pi * f * DT) ** 2 / 12 * A * (2 * np.pi * f) ** 2 + 1e-9
    np.testing.assert_allclose(m_world[1:-1], analytic[1:-1], atol=tol * 1.01)


def test_gyroscope_of_a_constant_rotation(hdm05_bd):
    sk, _ = hdm05_bd
    n = 120
    w = 3.0  # rad/s about world up
    s = simulate_imu(_root_motion(sk, n, yaw=w * np.arange(n) * DT), "thesis-ch4", smooth_hz=0)
    g_world = rot.rotate(s.q, s.gyr)
    # central difference of q: |ω| (1 - (ωΔt)²/24) exactly for a uniform rotation
    expect = w * (np.sin(w * DT / 2) / (w * DT / 2))
    np.testing.assert_allclose(g_world[1:-1], np.broadcast_to([0, 0, expect], g_world[1:-1].shape), atol=1e-9)
    assert abs(expect - w) / w < (w * DT) ** 2 / 24 * 1.01


def test_integrating_gyro_reproduces_orientation(hdm05_bd):
    root = bundled("hdm05")
    m = read_amc(root / "HDM_dg_06-03_03_120.amc.gz", read_asf(root / "asf" / "HDM_dg.asf.gz"))  # running
    s = simulate_imu(m, "thesis-ch6")
    for j in range(s.n_sensors):
        q, w = s.q[:, j], s.gyr[:, j]
        qi = [q[0]]
        for k in range(len(q) - 1):
            qi.append(rot.normalize(rot.multiply(qi[-1], rot.from_rotvec(0.5 * (w[k] + w[k + 1]) * DT))))
        err = np.degrees(rot.angle_between(np.array(qi), q)).max()
        # 2nd-order scheme: ~ N·(|ω|Δt)³/12 rad = 200·(8/120)³/12 ≈ 0.3° for |ω| ≤ 8 rad/s
        assert err < 1.0, (s.names[j], err)


def test_magnetometer_and_smoothing(hdm05_bd):
    _, m = hdm05_bd
    s = simulate_imu(m, "thesis-ch3", earth_field=[0, 20, -40])
    np.testing.assert_allclose(rot.rotate(s.q, s.mag), np.broadcast_to([0, 20, -40], s.mag.shape), atol=1e-9)
    raw = simulate_imu(m, "thesis-ch3")
    sm = simulate_imu(m, "thesis-ch3", smooth_hz=6.0)
    hf = lambda a: np.abs(np.diff(a, 2, axis=0)).mean()  # noqa: E731
    assert hf(sm.acc) < 0.5 * hf(raw.acc)  # the low-pass removes high-frequency content
    with pytest.raises(ValueError, match="smooth_hz"):
        simulate_imu(m, "thesis-ch3", smooth_hz=80.0)


def test_noise_model_statistics():
    from motionfusion.sensors.imu import ImuStream

    n, rate = 200_000, 100.0
    z = ImuStream(names=["a", "b"], rate=rate, acc=np.zeros((n, 2, 3)), gyr=np.zeros((n, 2, 3)))
    white = NoiseModel(ChannelNoise(0.01), ChannelNoise(0.002), ChannelNoise()).apply(z, np.random.default_rng(3))
    assert white.acc.std() == pytest.approx(0.01 * np.sqrt(rate / 2), rel=0.01)
    assert white.gyr.std() == pytest.approx(0.002 * np.sqrt(rate / 2), rel=0.01)
    walk = NoiseModel(ChannelNoise(bias_walk=0.1), ChannelNoise(), ChannelNoise()).apply(
        ImuStream(names=[f"s{i}" for i in range(400)], rate=rate, acc=np.zeros((1000, 400, 3))),
        np.random.default_rng(4))
    # random walk: Var(b(t)) = bias_walk² · t
    assert walk.acc[-1].var() == pytest.approx(0.1**2 * 10.0, rel=0.1)


def test_marker_frame_recovers_a_rigid_motion():
    rng = np.random.default_rng(0)
    local = rng.normal(size=(4, 3)) * 0.05
    q = rot.normalize(rng.normal(size=(50, 4)))
    t = rng.normal(size=(50, 3))
    M = rot.rotate(q[:, None], local[None]) + t[:, None]
    M[10, 2] = np.nan  # three markers left: the frame is still fitted, to the same pose
    M[20, :2] = np.nan  # two left: no frame
    qf, pf = marker_frame(M)
    rel = rot.multiply(rot.conjugate(q), qf)  # constant offset between true and fitted frame
    ok = np.arange(50) != 20
    np.testing.assert_allclose(rot.angle_between(rel[ok], rel[0]), 0, atol=1e-7)
    off = rot.rotate(rot.conjugate(q), pf - t)  # the frame origin is fixed on the body
    np.testing.assert_allclose(off[ok], np.broadcast_to(off[0], off[ok].shape), atol=1e-9)
    assert np.isnan(qf[20]).all() and np.isnan(pf[20]).all()


def test_marker_sensors_agree_with_skeleton_sensors():
    root = bundled("hdm05")
    m = read_amc(root / "HDM_dg_06-03_03_120.amc.gz", read_asf(root / "asf" / "HDM_dg.asf.gz"))
    mk = read_c3d(root / "HDM_dg_06-03_03_120.c3d")
    sk_s = simulate_imu(m, "thesis-ch3")
    mk_s = simulate_imu_from_markers(mk, mk.rate, {"forearm_l": ["LELB", "LWRA", "LWRB", "LFRM"],
                                                   "shank_l": ["LKNE", "LANK", "LSHN", "LHEE"]})
    for i, n in enumerate(mk_s.names):
        a = np.linalg.norm(sk_s.select(n).gyr[:, 0], axis=1)
        b = np.linalg.norm(mk_s.gyr[:, i], axis=1)
        # same segment seen by two systems: rates of turn agree in shape (skin motion aside)
        assert np.corrcoef(a, b)[0, 1] > 0.9, n


def test_layout_aliases_and_custom_files(tmp_path, hdm05_bd):
    sk, m = hdm05_bd
    bvh_names = {"lradius": "LeftForeArm", "rradius": "RightForeArm", "ltibia": "LeftLeg", "rtibia": "RightLeg",
                 "root": "Hips", "lfemur": "LeftUpLeg", "rfemur": "RightUpLeg"}
    sk2 = sk.transformed()
    sk2.names = [bvh_names.get(n, n) for n in sk.names]
    specs = layout(sk2, "thesis-ch3")
    assert [s.bone_name for s in specs] == ["Hips", "LeftForeArm", "RightForeArm", "LeftLeg", "RightLeg"]
    f = tmp_path / "layout.json"
    f.write_text(json.dumps({"sensors": [{"name": "shin", "bone": "ltibia", "along": 0.25},
                                         {"name": "back", "bone": "thorax", "x": "up"}]}))
    s = simulate_imu(static(m), str(f))
    assert s.names == ["shin", "back"] and s.bones == ["ltibia", "thorax"]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(FormatError, match="bad.json"):
        layout(sk, str(bad))
    with pytest.raises(ValueError, match="unknown sensor layout"):
        layout(sk, "thesis-ch9")
    with pytest.raises(KeyError, match="no bone for 'tail'"):
        layout(sk, [{"bone": "tail"}])


def test_chunked_kinematics_are_bit_identical(hdm05_bd):
    from motionfusion.motion import Motion
    from motionfusion.sensors.layouts import layout
    from motionfusion.sensors.virtual import sensor_trajectories

    sk, m = hdm05_bd
    specs = layout(sk, "thesis-ch3")
    fresh = lambda: Motion(sk, m.channels, m.rate)  # noqa: E731  (no cached kinematics)
    q0, p0 = sensor_trajectories(fresh(), specs, chunk=10**9)
    seen = []
    q1, p1 = sensor_trajectories(fresh(), specs, chunk=7, progress=lambda d, n, s: seen.append(d))
    assert np.array_equal(q0, q1) and np.array_equal(p0, p1)
    assert len(seen) == -(-m.n_frames // 7)


def test_windowed_simulation_equals_the_whole_signal(hdm05_bd):
    """Windows with overlap (imu_from_trajectory's streaming of long inputs) against one pass:
    bit-identical raw differences, within 1e-9 with the 10 Hz low-pass."""
    from motionfusion.motion import Motion
    from motionfusion.sensors.layouts import layout
    from motionfusion.sensors.virtual import chunk_overlap, imu_from_trajectory, sensor_trajectories

    sk, m = hdm05_bd
    ch = np.concatenate([m.channels, m.channels[::-1]] * 5)  # 1610 frames, continuous
    q, p = sensor_trajectories(Motion(sk, ch, m.rate), layout(sk, "thesis-ch3"))
    names = list("abcde")
    assert chunk_overlap(m.rate, 10.0) < 600
    for sm, exact in ((None, True), (10.0, False)):
        whole = imu_from_trajectory(q, p, m.rate, names, smooth_hz=sm, chunk=10**9)
        seen = []
        win = imu_from_trajectory(q, p, m.rate, names, smooth_hz=sm, chunk=100 if sm is None else 250,
                                  progress=lambda d, n, s: seen.append(d))
        assert len(seen) > 2  # really windowed
        for f in ("q", "acc", "gyr", "mag", "pos"):
            A, B = getattr(whole, f), getattr(win, f)
            if exact:
                assert np.array_equal(A, B), f
            else:
                assert np.max(np.abs(A - B)) < 1e-9, (f, np.max(np.abs(A - B)))
