"""evaluate-motion metrics: invariances, known errors, jitter, markers."""
from __future__ import annotations

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.datasets import bundled
from motionfusion.evaluation.motion import jitter, marker_errors, motion_errors, yaw_procrustes
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.io.c3d import MarkerData
from motionfusion.motion import Motion


@pytest.fixture(scope="module")
def kick():
    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    return read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), sk)


def _turned(m: Motion, angle, shift):
    """The same motion seen in a world turned by ``angle`` about z and shifted."""
    sk = m.skeleton
    q, r = sk.local_transforms(m.channels)
    qz = rot.from_axis_angle([0, 0, 1.0], angle)
    q[:, 0] = rot.multiply(qz, q[:, 0])
    r[:, 0] = rot.rotate(qz, r[:, 0]) + shift
    return Motion(sk, sk.channels_from_local(q, r), m.rate)


def test_zero_for_itself_and_invariant_to_heading_and_position(kick):
    e = motion_errors(_turned(kick, 1.1, [2.0, -1.0, 0.0]), kick)
    assert e["joint_position_error_cm"] < 1e-6 and e["sip_error_deg"] < 1e-5 and e["angular_error_deg"] < 1e-5
    assert set(e) >= {"joint_position_error_cm", "sip_error_deg", "angular_error_deg", "jitter_km_s3", "frames"}


def test_known_elbow_error(kick):
    """Bending one elbow by 20° more: the angular error of the forearm (and its hand chain) is 20°,
    the joint error of the wrist is 20° of arc of the forearm length, the SIP bones are untouched."""
    sk = kick.skeleton
    ch = kick.channels.copy()
    c = sk.channel_names.index("lradius.rx")
    ch[:, c] += np.radians(20.0)
    e = motion_errors(Motion(sk, ch, kick.rate), kick)
    assert e["sip_error_deg"] < 1e-6
    moved = [sk.index(n) for n in ("lradius", "lwrist", "lhand", "lfingers", "lthumb")]
    n_rot = sum(1 for b in range(sk.n_bones) if any(sk.dof_kind[k] == 0 for k in sk.bone_dofs(b)))
    n_moved_rot = sum(1 for b in moved if any(sk.dof_kind[k] == 0 for k in sk.bone_dofs(b)))
    assert e["angular_error_deg"] == pytest.approx(20.0 * n_moved_rot / n_rot, rel=1e-6)
    L = np.linalg.norm(sk.tips[sk.index("lradius")])
    chord = 2 * L * np.sin(np.radians(10.0))
    assert e["joint_position_error_cm"] > 100 * chord / sk.n_bones  # at least the wrist moved by the chord


def test_jitter_of_a_constant_jerk_trajectory():
    rate = 100.0
    t = np.arange(50) / rate
    J = 7.0  # m/s³
    P = np.zeros((50, 2, 3))
    P[:, 0, 0] = J * t**3 / 6
    P[:, 1, 2] = -J * t**3 / 6
    assert jitter(P, rate) == pytest.approx(J / 1000.0, rel=1e-6)


def test_markers_aligned_per_frame(kick):
    """Markers = joints turned, shifted, and 2 cm up or down (mean zero, which no yaw + translation
    can absorb): the error is the 2 cm."""
    Q, P = kick.forward_kinematics()
    sk = kick.skeleton
    names = ("ltibia", "rtibia", "lradius", "rradius")
    pts = np.stack([P[:, sk.index(n)] for n in names], axis=1)
    qz = rot.from_axis_angle([0, 0, 1.0], 0.7)
    mk = rot.rotate(qz, pts) + [1.0, 2.0, 0.0]
    mk[..., 2] += np.array([0.02, -0.02, 0.02, -0.02])
    md = MarkerData(labels=list(names), positions=mk, rate=kick.rate)
    e = marker_errors(kick, md, {n: n for n in names})
    assert e["marker_error_cm"] == pytest.approx(2.0, abs=1e-6)
    # a time offset moves the comparison window: the overlap shrinks by that many frames
    e2 = marker_errors(kick, md, {n: n for n in names}, time_offset=0.1)
    assert e2["frames"] == pytest.approx(kick.n_frames - 12, abs=1)


def test_yaw_procrustes_recovers_the_angle():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3, 6, 3))
    ang = np.array([0.3, -1.2, 2.5])
    Y = np.stack([rot.rotate(rot.from_axis_angle([0, 0, 1.0], a), x) + [1, 2, 3] for a, x in zip(ang, X)])
    Xa, psi = yaw_procrustes(X, Y)
    np.testing.assert_allclose(psi, ang, atol=1e-9)
    np.testing.assert_allclose(Xa, Y, atol=1e-9)
