import numpy as np
import pytest

from motionfusion.motion import Motion, concatenate


def test_slicing_labels_and_concatenation(hdm05_bd):
    sk, m = hdm05_bd
    a = m[:50].with_labels("kick")
    b = m[50:120]
    c = concatenate([a, b])
    assert c.n_frames == 120
    assert list(c.labels[:50]) == ["kick"] * 50 and list(c.labels[50:]) == [""] * 70
    np.testing.assert_array_equal(c.joint_positions(), m[:120].joint_positions())
    with pytest.raises(ValueError, match="resample"):
        concatenate([a, m[:10].resample(60)])


def test_resample_up_then_every_second_frame_is_exact(hdm05_bd):
    _, m = hdm05_bd
    up = m.resample(240.0)
    assert up.n_frames == 2 * m.n_frames - 1
    np.testing.assert_allclose(up.joint_positions()[::2], m.joint_positions(), atol=1e-9)


def test_resample_down_interpolates_smoothly(hdm05_bd):
    _, m = hdm05_bd
    d = m.resample(50.0)
    assert d.rate == 50.0 and d.n_frames == int((m.n_frames - 1) / 120 * 50) + 1
    # frame k of the 50 Hz motion sits at t = k/50; compare with linear interpolation of the
    # 120 Hz joint positions: they differ only by the curvature within 1/120 s (< 5 mm here)
    t = np.arange(d.n_frames) / 50.0
    P = m.joint_positions()
    ref = np.stack([np.stack([np.interp(t, m.times, P[:, j, k]) for k in range(3)], -1) for j in range(P.shape[1])], 1)
    err = np.linalg.norm(d.joint_positions() - ref, axis=-1)
    assert err.max() < 5e-3, err.max()


def test_retarget_to_same_skeleton_is_identity(hdm05_bd):
    sk, m = hdm05_bd
    r = m.retarget(sk)
    np.testing.assert_allclose(r.joint_positions(), m.joint_positions(), atol=1e-10)


def test_bad_motion_arguments(hdm05_bd):
    sk, m = hdm05_bd
    with pytest.raises(ValueError, match="channels"):
        Motion(sk, np.zeros((3, 5)), 120)
    with pytest.raises(ValueError, match="frame rate"):
        Motion(sk, m.channels, 0)
    with pytest.raises(ValueError, match="labels"):
        Motion(sk, m.channels, 120, labels=["a"])
