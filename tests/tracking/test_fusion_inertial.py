"""Inertial side of the fusion tracker: heading (eq. 6.1), inertial features and lookup, ε, Δ, selection."""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.body import load
from motionfusion.errors import ParameterError
from motionfusion.motion import Motion
from motionfusion.sensors.imu_realism import realistic_imu
from motionfusion.sensors.virtual import sensor_trajectories
from motionfusion.sensors.layouts import layout
from motionfusion.tracking.inertial import (InertialIndex, bone_axes, extrema_reference, extrema_reliability,
                                            heading_angle, heading_from_root, inertial_features,
                                            orientation_discrepancy, pose_sensor_orientations, quat_distance,
                                            relative_orientations, select_lookup, sensor_order)


@pytest.fixture(scope="module")
def body():
    return load()


@pytest.fixture(scope="module")
def poses(body):
    return np.random.default_rng(3).normal(0.0, 0.35, (200, body.n_channels))


def test_virtual_sensors_match_simulate_imu(body, poses):
    """The database's virtual sensors are the same as the ones the IMU simulation puts on the body."""
    sk = body.skeleton(None)
    specs = layout(sk, "thesis-ch6")
    q_sim, _ = sensor_trajectories(Motion(sk, poses[:20], 30.0), specs)
    order = sensor_order([s.name for s in specs])
    q = pose_sensor_orientations(body, None, poses[:20])
    assert np.allclose(rot.angle_between(q, q_sim[:, order]), 0.0, atol=1e-9)


def test_features_do_not_depend_on_the_earth_frame(body, poses):
    q = pose_sensor_orientations(body, None, poses[:50])
    G = rot.from_rotvec(np.array([0.3, -1.1, 2.0]))  # any rotation of the common earth frame
    f1 = inertial_features(q)
    f2 = inertial_features(rot.multiply(np.broadcast_to(G, q.shape), q))
    assert np.allclose(f1, f2, atol=1e-12)
    assert np.allclose(np.linalg.norm(f1.reshape(-1, 5, 3), axis=-1), 1.0)  # unit bone directions


def test_features_are_the_bone_directions_in_the_trunk_sensor_frame(body):
    """d̂_b = q̂_b[e_x]: at rest the forearm's x axis points along the forearm bone."""
    ch = np.zeros(body.n_channels)
    q = pose_sensor_orientations(body, None, ch)[0]
    d = inertial_features(q).reshape(5, 3)
    h, tails = body.joints(), body.bone_tails()
    b = body.bone_index("lradius")
    bone = (tails[b] - h[b]) / np.linalg.norm(tails[b] - h[b])
    assert np.allclose(rot.rotate(q[0], d[0]), bone, atol=1e-9)  # back to world: the bone direction


def test_head_axis_choice(body):
    ax = bone_axes(axes={"head": "y", "larm": [0, 0, 2.0]})
    assert np.allclose(ax[4], [0, 1, 0]) and np.allclose(ax[0], [0, 0, 1]) and np.allclose(ax[1], [1, 0, 0])
    with pytest.raises(ParameterError):
        bone_axes(axes={"head": "w"})


def test_inertial_index_finds_database_poses_and_near_neighbours(body, poses):
    idx = InertialIndex.from_poses(body, None, poses)
    q = pose_sensor_orientations(body, None, poses)
    d, i = idx.query(inertial_features(q))
    assert np.array_equal(i[:, 0], np.arange(len(poses)))
    assert np.allclose(d, 0.0, atol=1e-9)
    # a pose perturbed by 2° of sensor noise still finds its source among random poses
    rng = np.random.default_rng(0)
    noise = rot.from_rotvec(rng.normal(0, np.radians(2.0) / np.sqrt(3), q.shape[:-1] + (3,)))
    _, j = idx.query(inertial_features(rot.multiply(q, noise)))
    assert np.mean(j[:, 0] == np.arange(len(poses))) > 0.95
    # a NaN query gets no match
    qn = q[:1].copy()
    qn[0, 2] = np.nan
    dn, jn = idx.query(inertial_features(qn))
    assert jn[0, 0] == -1 and np.isinf(dn[0, 0])


def test_heading_follows_a_turn_whatever_the_earth_frame_and_mounting():
    G = rot.from_rotvec([0.0, 0.0, 2.2])  # IMU earth frame vs world (unknown to the tracker)
    m = rot.from_rotvec([0.2, -0.1, 0.4])  # the trunk sensor sits tilted on the back
    turns = np.linspace(0, 2 * np.pi, 13)
    q_body = rot.from_axis_angle(np.tile([0, 0, 1.0], (13, 1)), turns)
    q_meas = rot.multiply(rot.multiply(np.broadcast_to(rot.conjugate(G), (13, 4)), q_body), np.broadcast_to(m, (13, 4)))
    qv0 = m  # virtual root sensor of the initial pose (the body at rest)
    f = heading_from_root(q_meas, q_meas[0], qv0, [1.0, 0.0, 0.0])
    err = np.angle(np.exp(1j * (heading_angle(f) - turns)))
    assert np.allclose(err, 0.0, atol=1e-9)


def test_heading_from_filtered_noisy_imus(body):
    """A person turning on the spot (two full turns in 8 s): the heading from the re-estimated trunk
    IMU (noise + our filter) stays within a few degrees of the truth."""
    sk = body.skeleton(None)
    n = 8 * 120
    ch = np.zeros((n + 240, body.n_channels))
    yaw = np.concatenate([np.zeros(240), np.linspace(0, 4 * np.pi, n)])  # 2 s standing still first
    ch[:, body.channel_names.index("root.rz")] = yaw
    imu = realistic_imu(Motion(sk, ch, 120.0), sensors="thesis-ch6", earth_yaw=0.7, rng=np.random.default_rng(1))
    q = imu.q[:, sensor_order(imu.names)]
    qv0 = pose_sensor_orientations(body, None, ch[239])[0, 0]
    f = heading_from_root(q[:, 0], q[239, 0], qv0, [1.0, 0.0, 0.0])
    err = np.degrees(np.abs(np.angle(np.exp(1j * (heading_angle(f) - yaw)))))[240:]
    assert np.median(err) < 3.0 and err.max() < 10.0  # Xsens-class heading accuracy: a few degrees


def test_eps_and_reference():
    ref = extrema_reference([[1.2, 1.1, 1.0, 0.9, 0.8], [0.8, 1.0, 1.2, 0.9, 1.1, 0.3], [np.nan, 1, 1, 1, 1]])
    assert np.allclose(ref, [1.2, 1.1, 1.0, 0.9, 0.8])
    assert extrema_reliability([0.8, 0.9, 1.0, 1.1, 1.2], ref) == pytest.approx(0.0)
    assert extrema_reliability([1.3, 1.1, 1.0, 0.9, 0.8], ref) == pytest.approx(0.1)
    assert np.isinf(extrema_reliability([1.2, 1.1, 1.0, 0.9], ref))
    with pytest.raises(ParameterError):
        extrema_reference([[1.0, 1.0]])


def test_delta_is_the_sum_of_half_angles():
    a = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    b = a.copy()
    b[2] = rot.from_axis_angle([0, 1, 0], 0.8)
    b[4] = -rot.from_axis_angle([1, 0, 0], 0.4)  # sign of a quaternion does not matter
    assert orientation_discrepancy(a, b) == pytest.approx(0.4 + 0.2)
    assert quat_distance(a[0], b[2]) == pytest.approx(0.4)
    b[1] = np.nan
    assert np.isinf(orientation_discrepancy(a, b))


def test_selection_eq_6_8():
    sel = select_lookup([1.0, 1.15, 1.0, np.inf], [3.9, 1.0, 4.0, 0.0])
    assert sel.tolist() == [True, False, False, False]
    assert select_lookup(2.0, 1.0, tau1=2.5).item()


def test_relative_orientations_shape_check():
    with pytest.raises(ParameterError):
        relative_orientations(np.ones((5, 4)))


def test_imu_heading_is_robust_where_the_depth_estimate_fails(body):
    """A person turning on the spot by 360° in front of the camera: the torso-based depth heading
    (:func:`motionfusion.tracking.extrema.estimate_heading`, as the depth tracker uses it, with the
    previous frame's front) loses the front when the body is sideways or turned away; eq. 6.1
    from the filtered trunk IMU does not."""
    from motionfusion.sensors.depth_camera import look_at, preset
    from motionfusion.sensors.raster import render_depth
    from motionfusion.tracking.extrema import estimate_heading, frame_grid

    intr = preset("kinect_v1_320x240")
    cam = look_at([3.0, 0.0, 1.1], [0.0, 0.0, 0.95])
    sk = body.skeleton(None)
    n = 6 * 120
    yaw = np.concatenate([np.zeros(240), np.linspace(0, 2 * np.pi, n)])
    ch = np.zeros((yaw.size, body.n_channels))
    ch[:, body.channel_names.index("root.rz")] = yaw
    imu = realistic_imu(Motion(sk, ch, 120.0), sensors="thesis-ch6", rng=np.random.default_rng(3))
    q = imu.q[:, sensor_order(imu.names)]
    qv0 = pose_sensor_orientations(body, None, ch[239])[0, 0]
    frames = np.arange(240, yaw.size, 24)  # 5 Hz
    f_imu = heading_from_root(q[frames, 0], q[239, 0], qv0, [1.0, 0.0, 0.0])
    err_imu = np.degrees(np.abs(np.angle(np.exp(1j * (heading_angle(f_imu) - yaw[frames])))))
    prev, err_depth = None, []
    for k in frames:
        z, _ = render_depth(body.pose(None, ch[k]).vertices, body.decimated.faces, intr, cam, cull_backfaces=True)
        f = estimate_heading(frame_grid(z, intr, cam), cam.t, previous=prev)
        prev = f
        err_depth.append(np.degrees(abs(np.angle(np.exp(1j * (heading_angle(f) - yaw[k]))))))
    assert err_imu.max() < 10.0
    assert max(err_depth) > 60.0  # the depth estimate flips or locks to the camera side somewhere
