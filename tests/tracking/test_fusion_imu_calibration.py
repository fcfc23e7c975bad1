"""IMU ↔ world calibration (earth-frame yaw, mounting) and clock offset for the fusion tracker."""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.body import load
from motionfusion.errors import ParameterError
from motionfusion.motion import Motion
from motionfusion.sensors.calibration import Calibration
from motionfusion.sensors.imu_realism import realistic_imu
from motionfusion.sensors.depth_camera import look_at
from motionfusion.tracking.imu_calibration import (apply_imu_calibration, estimate_clock_offset,
                                                   estimate_imu_calibration, facing_pose, imu_at_times,
                                                   mean_orientation)
from motionfusion.tracking.inertial import pose_sensor_orientations, sensor_order

NAMES = ["head", "trunk", "forearm_l", "forearm_r", "shank_l", "shank_r"]  # stream order ≠ role order


@pytest.fixture(scope="module")
def body():
    return load()


def _stream_q(q_roles):
    """Role-ordered (…, 6, 4) → the NAMES stream order."""
    order = sensor_order(NAMES)
    out = np.empty_like(q_roles)
    out[..., order, :] = q_roles
    return out


def _measured(body, pose, G, c_true):
    qv = pose_sensor_orientations(body, None, pose)  # (N, 6, 4) virtual, world
    return _stream_q(rot.multiply(rot.multiply(rot.conjugate(G), qv), rot.conjugate(c_true)))  # q_S = Ḡ q_v c̄


def test_recovers_the_earth_yaw_exactly_with_nominal_mountings(body):
    G = rot.from_axis_angle([0, 0, 1], 1.9)  # world ← ENU
    c = np.tile([1.0, 0, 0, 0], (6, 1))
    stand = np.zeros(body.n_channels)
    cal = estimate_imu_calibration(np.repeat(_measured(body, stand, G, c), 20, axis=0), NAMES, body, stand)
    assert rot.angle_between(cal.q_a_b, G) < 1e-9
    pose2 = np.random.default_rng(1).normal(0, 0.4, (5, body.n_channels))
    q = apply_imu_calibration(_measured(body, pose2, G, c), NAMES, cal)
    assert np.max(rot.angle_between(q, _stream_q(pose_sensor_orientations(body, None, pose2)))) < 1e-9


def test_mountings_are_absorbed_and_generalize_within_the_yaw_ambiguity(body):
    """With real mountings off the layout's, a mounting yaw at standing cannot be told from an
    earth-frame yaw: G is their common (circular mean) part, c_b absorbs the rest. The standing pose
    is reproduced exactly and any other pose within 2·|yaw error| (conjugation bound)."""
    rng = np.random.default_rng(4)
    G = rot.from_axis_angle([0, 0, 1], 1.9)
    c_true = rot.from_rotvec(rng.normal(0, 0.3, (6, 3)))
    stand = np.zeros(body.n_channels)
    cal = estimate_imu_calibration(np.repeat(_measured(body, stand, G, c_true), 20, axis=0), NAMES, body, stand)
    yaw_err = float(rot.angle_between(cal.q_a_b, G))
    assert yaw_err < 0.3  # the mean of six random 0.3-rad mountings' yaws
    q0 = apply_imu_calibration(_measured(body, stand, G, c_true), NAMES, cal)
    assert np.max(rot.angle_between(q0, _stream_q(pose_sensor_orientations(body, None, stand)))) < 1e-9
    pose2 = rng.normal(0, 0.4, (5, body.n_channels))
    q = apply_imu_calibration(_measured(body, pose2, G, c_true), NAMES, cal)
    err = rot.angle_between(q, _stream_q(pose_sensor_orientations(body, None, pose2)))
    assert np.max(err) <= 2 * yaw_err + 1e-9
    cal2 = Calibration.from_json(cal.to_json())  # the JSON round trip keeps the mountings
    assert np.allclose(apply_imu_calibration(_measured(body, pose2, G, c_true), NAMES, cal2), q)


def test_per_sensor_earth_frames_for_6d_filters(body):
    stand = np.zeros(body.n_channels)
    qv = pose_sensor_orientations(body, None, stand)
    yaws = np.linspace(-2, 2, 6)
    Gs = rot.from_axis_angle(np.tile([0, 0, 1.0], (6, 1)), yaws)
    q = _stream_q(rot.multiply(rot.conjugate(Gs), qv[0])[None])
    cal = estimate_imu_calibration(np.repeat(q, 5, axis=0), NAMES, body, stand, common_earth=False)
    assert np.max(rot.angle_between(apply_imu_calibration(q, NAMES, cal), _stream_q(qv))) < 1e-9


def test_moving_during_the_window_is_rejected(body):
    stand = np.zeros(body.n_channels)
    q = _stream_q(pose_sensor_orientations(body, None, stand))
    wob = np.repeat(q, 10, axis=0)
    wob[5:, 2] = rot.multiply(rot.from_axis_angle([1, 0, 0], 0.5), wob[5:, 2])
    with pytest.raises(ParameterError, match="moved"):
        estimate_imu_calibration(wob, NAMES, body, stand)


def test_standing_still_with_the_filter_and_a_turned_north(body):
    """Realistic: noisy raw signals, our filter, magnetic North 40° off the world's y axis; the person
    stands facing the camera. The yaw comes out within a few degrees."""
    cam = look_at([2.5, 1.5, 1.1], [0.0, 0.0, 0.95])
    stand = facing_pose(body, cam)
    sk = body.skeleton(None)
    m = Motion(sk, np.repeat(stand[None], 4 * 120, axis=0), 120.0)
    imu = realistic_imu(m, sensors="thesis-ch6", earth_yaw=np.radians(40.0), rng=np.random.default_rng(2))
    cal = estimate_imu_calibration(imu.q[-240:], imu.names, body, stand)
    assert abs(cal.meta["yaw_deg"] - 40.0) < 3.0
    qv = pose_sensor_orientations(body, None, stand)[0]
    q = apply_imu_calibration(imu.q[-1], imu.names, cal)[sensor_order(imu.names)]
    assert np.degrees(np.max(rot.angle_between(q, qv))) < 0.5  # the standing pose is reproduced


def test_mean_orientation_and_spread():
    rng = np.random.default_rng(0)
    q0 = rot.from_rotvec([0.3, 0.2, -1.0])
    qs = rot.multiply(q0, rot.from_rotvec(rng.normal(0, 0.01, (500, 3))))
    m, spread = mean_orientation(qs)
    assert rot.angle_between(m, q0) < 0.002
    assert spread == pytest.approx(0.01 * np.sqrt(3), rel=0.1)


def test_imu_at_times_interpolates_and_applies_the_offset():
    t = np.arange(0, 1, 0.01)
    q = rot.from_axis_angle(np.tile([0, 0, 1.0], (t.size, 1)), 2.0 * t)[:, None]
    out = imu_at_times(q, t, [0.2, 0.505, 1.2], offset_s=0.1)  # IMU time = world time − 0.1
    assert rot.angle(out[0, 0]) == pytest.approx(0.2, abs=1e-9)
    assert rot.angle(out[1, 0]) == pytest.approx(0.81, abs=1e-9)
    assert np.isnan(out[2, 0]).all()
    with pytest.raises(ParameterError):
        imu_at_times(q, t[::-1], [0.5])


def test_clock_offset_between_filtered_imu_and_30hz_depth(body, hdm05_bd):
    """The trunk IMU (120 Hz, noisy, filtered) vs the true trunk rotation at 30 Hz on another clock."""
    from motionfusion.body import retarget

    _, m = hdm05_bd
    bm = retarget(m, body)
    imu = realistic_imu(bm, sensors="thesis-ch6", rng=np.random.default_rng(5))
    j = imu.names.index("trunk")
    t_imu = np.arange(imu.n_samples) / imu.rate
    true_offset = 0.137  # depth time = IMU time + 0.137 s
    t_depth = np.arange(0.3, t_imu[-1] - 0.3, 1 / 30.0) + true_offset
    q_ref = imu_at_times(pose_sensor_orientations(body, None, bm.channels)[:, :1], t_imu, t_depth,
                         offset_s=true_offset)[:, 0]
    est = estimate_clock_offset(imu.q[:, j], t_imu, q_ref, t_depth, max_lag=0.5)
    assert est == pytest.approx(true_offset, abs=0.01)
