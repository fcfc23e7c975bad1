"""Features of Helten 2013 eq. (4.2)–(4.5) and the feature sets (4.6)–(4.9)."""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.datasets import bundled
from motionfusion.features.motion_features import (FEATURE_SETS, compute_features, enclosed_angle,
                                                   enclosed_angle_opposite, feature_names, inclination,
                                                   longitudinal_rate, parse_feature_set, required_sensors)
from motionfusion.sensors.imu import ImuStream
from motionfusion.sensors.virtual import simulate_imu

EX, EY, EZ = np.eye(3)


def _q_pointing(v):
    """A rotation that maps the sensor X axis onto direction v."""
    return rot.from_two_vectors(EX, np.asarray(v, float) / np.linalg.norm(v))


def test_inclination_values():
    # eq. 4.2: +1 limb up, −1 down, 0 horizontal, linear in the elevation angle
    assert inclination(_q_pointing(EZ)) == pytest.approx(1.0)
    assert inclination(_q_pointing(-EZ)) == pytest.approx(-1.0)
    assert inclination(_q_pointing(EY)) == pytest.approx(0.0, abs=1e-12)
    for deg in (10.0, 30.0, 45.0, 80.0):
        e = np.radians(deg)
        v = np.array([np.cos(e), 0.0, np.sin(e)])
        assert inclination(_q_pointing(v)) == pytest.approx(deg / 90.0, abs=1e-9)
    # a rotation about the limb's own axis changes nothing
    q = rot.multiply(_q_pointing([1.0, 1.0, 1.0]), rot.from_axis_angle(EX, 1.1))
    assert inclination(q) == pytest.approx(inclination(_q_pointing([1.0, 1.0, 1.0])))


def test_enclosed_angles_and_rate():
    a, b = _q_pointing(-EZ), _q_pointing(-EZ)
    assert enclosed_angle(a, b) == pytest.approx(1.0)  # straight knee
    assert enclosed_angle_opposite(a, b) == pytest.approx(-1.0)  # parallel thighs (eq. 4.4 flips one axis)
    c = _q_pointing(EX)
    assert enclosed_angle(a, c) == pytest.approx(0.0, abs=1e-12)  # knee bent 90°
    assert enclosed_angle_opposite(a, c) == pytest.approx(0.0, abs=1e-12)
    assert enclosed_angle(a, _q_pointing(EZ)) == pytest.approx(-1.0)
    # eq. 4.5: 2/(3π)·|ω_x|; 0.75 turns/s = 1.5π rad/s ↦ 1; y, z components ignored; sign ignored
    g = np.array([[1.5 * np.pi, 3.0, -2.0], [-1.5 * np.pi, 0.0, 0.0], [0.0, 5.0, 5.0]])
    np.testing.assert_allclose(longitudinal_rate(g), [1.0, 1.0, 0.0])


def test_feature_sets_and_parsing():
    assert [len(parse_feature_set(k)) for k in ("I5A3W", "A3W", "I5W", "I5A3")] == [9, 4, 6, 8]
    assert feature_names("I5W") == ["F1", "F2", "F3", "F4", "F5", "F9"]
    assert set(FEATURE_SETS["A3W"]) | set(FEATURE_SETS["I5W"]) == set(FEATURE_SETS["I5A3W"])
    fs = parse_feature_set("phi(hip) + theta(thigh_l, shank_l)+omega(hip)+F2")
    assert [f.kind for f in fs] == ["phi", "theta", "omega", "phi"] and fs[1].sensors == ("thigh_l", "shank_l")
    assert required_sensors("I5A3W") == ["trunk", "shank_l", "shank_r", "forearm_l", "forearm_r", "thigh_l", "thigh_r"]
    with pytest.raises(ValueError, match="bad feature term"):
        parse_feature_set("phi(a)+velocity(b)")
    with pytest.raises(ValueError, match="takes 2 sensor"):
        parse_feature_set("theta(a)")
    with pytest.raises(ValueError, match="twice"):
        parse_feature_set("F1+F1")


def _clip_stream(name="HDM_bd_squat1Reps_001_120.amc.gz"):
    from motionfusion.io.asf_amc import read_amc, read_asf

    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    return read_amc(bundled("hdm05", "amc", name), sk)


def test_real_clip_standing_pose_and_heading_invariance():
    m = _clip_stream()
    s = simulate_imu(m, "thesis-ch4", smooth_hz=10)
    F = compute_features(s, features="I5A3W")
    assert F.shape == (m.n_frames, 9) and np.all(np.isfinite(F))
    assert np.all(F[:, :8] >= -1 - 1e-12) and np.all(F[:, :8] <= 1 + 1e-12)
    # the features equal the same angles computed from the joint positions of forward kinematics
    # (the sensors' X axes run along the bones, CONVENTIONS.md)
    q, p = m.forward_kinematics()
    tips = m.skeleton.tip_positions(q, p)

    def bone_dir(name):
        i = m.skeleton.index(name)
        d = tips[:, i] - p[:, i]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    ang = lambda c: 1 - (2 / np.pi) * np.arccos(np.clip(c, -1, 1))  # noqa: E731
    sh_l, th_l, th_r = bone_dir("ltibia"), bone_dir("lfemur"), bone_dir("rfemur")
    np.testing.assert_allclose(F[:, 1], ang(sh_l[:, 2]), atol=2e-3)  # F2 = φ(shank_l); 10 Hz low-pass on q
    np.testing.assert_allclose(F[:, 5], ang(np.sum(th_l * sh_l, 1)), atol=5e-3)  # F6 = θ(thigh_l, shank_l)
    np.testing.assert_allclose(F[:, 7], ang(-np.sum(th_l * th_r, 1)), atol=5e-3)  # F8 = ψ(thigh_l, thigh_r)
    assert F[:, 0].min() > 0.5 and F[:, 1].max() < 0.0  # trunk stays up, shank below horizontal
    assert np.ptp(F[:, 5]) > 0.4  # a squat bends and straightens the knee
    # features are invariant under the facing direction (a rotation of the world about z)
    qz = rot.from_axis_angle(EZ, 1.234)
    s2 = ImuStream(names=s.names, rate=s.rate, q=rot.multiply(qz, s.q), gyr=s.gyr)
    np.testing.assert_allclose(compute_features(s2, features="I5A3W"), F, atol=1e-9)


def test_nan_propagates_only_where_used_and_missing_fields():
    m = _clip_stream()
    s = simulate_imu(m, "thesis-ch4")
    q = s.q.copy()
    q[5, s.names.index("forearm_l")] = np.nan
    s2 = ImuStream(names=s.names, rate=s.rate, q=q, gyr=s.gyr)
    F = compute_features(s2, features="I5A3W")
    nan_cols = np.flatnonzero(np.isnan(F[5]))
    assert nan_cols.tolist() == [3]  # only F4 = φ(forearm_l)
    assert np.isfinite(F[4]).all() and np.isfinite(F[6]).all()
    with pytest.raises(KeyError, match="needs sensor 'hip'"):
        compute_features(s, features="phi(hip)")
    with pytest.raises(ValueError, match="stream.gyr is missing"):
        compute_features(ImuStream(names=s.names, rate=s.rate, q=s.q), features="F9")
