"""Tracker evaluation (§5.3.2): local offset normalization, surface error, calibration by speed + Kabsch."""
from __future__ import annotations

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.evaluation.calibration import calibrate_trajectories, rigid_fit, temporal_offset
from motionfusion.evaluation.tracking import joint_errors, semantic_joints, surface_errors


def _random_q(rng, shape):
    return rot.normalize(rng.normal(size=shape + (4,)))


def test_local_offset_normalization_removes_a_bone_fixed_offset():
    rng = np.random.default_rng(0)
    N, J = 200, 6
    truth = rng.normal(size=(N, J, 3))
    q = _random_q(rng, (N, J))
    off = rng.normal(size=(J, 3)) * 0.05  # each tracked joint sits 5 cm off, fixed in the bone's frame
    noise = rng.normal(size=(N, J, 3)) * 0.01
    tracked = truth + rot.rotate(q, np.broadcast_to(off, (N, J, 3))) + noise
    raw = joint_errors(tracked, truth, normalize=False)
    norm = joint_errors(tracked, truth, q)
    assert raw.mean() > 0.05
    # what is left is the noise: E|n| of a 3-D Gaussian with σ = 1 cm is σ·√(8/π) ≈ 1.6 cm
    assert norm.mean() == pytest.approx(0.01 * np.sqrt(8 / np.pi), rel=0.1)
    # NaN frames are NaN, not zero
    tracked[3] = np.nan
    assert np.isnan(joint_errors(tracked, truth, q)[3]).all()


def test_semantic_joints_by_asf_and_rig_names():
    names = ["Hips", "LeftUpLeg", "lfemur_not", "LeftArm", "head"]
    P = np.arange(15, dtype=float).reshape(1, 5, 3)
    got, Pj, _ = semantic_joints(names, P)
    assert "head" in got and "lshoulder" in got and "lhip" in got
    np.testing.assert_array_equal(Pj[0, got.index("lshoulder")], P[0, 3])


def test_surface_error_of_a_plane_is_the_point_height():
    # a square of two triangles at z = 0; points at heights 0 … 9 mm above it, inside the square
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    rng = np.random.default_rng(1)
    pts = np.c_[rng.uniform(0.1, 0.9, (100, 2)), np.linspace(0, 0.009, 100)]
    q = surface_errors([pts, np.zeros((0, 3))], np.stack([V, V]), F, quantile=0.97, k=4)
    assert q[0] == pytest.approx(np.quantile(pts[:, 2], 0.97), abs=1e-12)
    assert np.isnan(q[1])


def test_calibration_recovers_offset_and_rigid_transform():
    rng = np.random.default_rng(2)
    T = 600
    walk = np.cumsum(rng.normal(size=(T + 100, 3)), axis=0) * 0.01
    walk = np.stack([np.convolve(w, np.ones(9) / 9, "valid") for w in walk.T], 1)
    # mocap (a) at 120 Hz; the tracker (b) sees the same point at 30 Hz, in its own frame, 0.25 s late
    t_a = np.arange(len(walk)) / 120.0
    a = walk
    q_true = rot.from_axis_angle([0.2, 1.0, 0.3], 0.7)
    t_true = np.array([0.5, -1.0, 2.0])
    t_b = np.arange(0, t_a[-1] - 0.3, 1 / 30.0)
    pb_a = np.stack([np.interp(t_b + 0.25, t_a, a[:, k]) for k in range(3)], 1)  # b's sample at its time τ is a's at τ+0.25
    b = rot.rotate(rot.conjugate(q_true), pb_a - t_true) + rng.normal(size=pb_a.shape) * 0.002
    assert temporal_offset(a, 120.0, b, 30.0) == pytest.approx(0.25, abs=1 / 120.0)
    c = calibrate_trajectories(a, 120.0, b, 30.0)
    assert c.offset_s == pytest.approx(0.25, abs=1 / 120.0)
    assert 2 * np.arccos(min(1.0, abs(float(np.dot(c.q_a_b, q_true))))) < np.radians(1.0)
    np.testing.assert_allclose(rot.rotate(c.q_a_b, [1.0, 0, 0]), rot.rotate(q_true, [1.0, 0, 0]), atol=0.02)
    np.testing.assert_allclose(c.t_a_b, t_true, atol=0.03)
    assert c.meta["rms_m"] < 0.01


def test_rigid_fit_rejects_collinear_points():
    from motionfusion.errors import ParameterError

    p = np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError):
        rigid_fit(p, p)
