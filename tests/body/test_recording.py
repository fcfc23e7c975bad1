"""Synthetic depth recordings: ground truth agrees with the rendered depth."""
import h5py
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.body.recording import parse_shape, read_depth, render_recording, write_recording
from motionfusion.cli import main
from motionfusion.datasets import bundled
from motionfusion.io.formats import load_motion
from motionfusion.sensors.depth_camera import depth_to_points

AMC = bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")


@pytest.fixture(scope="module")
def rec():
    m = load_motion(AMC)[:12]
    return render_recording(m, load(), camera="kinect1-320", noise="none", imu="thesis-ch6", progress=False)


def test_ideal_depth_points_lie_on_the_posed_mesh(rec):
    from scipy.spatial import cKDTree

    for n in (0, 11):
        P = depth_to_points(rec.depth_ideal[n], rec.intrinsics, rec.pose, flat=True)
        body = P[P[:, 2] > 0.02]  # above the floor plane
        d, _ = cKDTree(rec.vertices[n]).query(body)
        # a pixel's point lies on a triangle; vertices of the decimated mesh are ~1–3 cm apart
        assert np.median(d) < 0.015 and d.max() < 0.05
        floor = P[np.abs(P[:, 2]) < 1e-6]
        assert floor.shape[0] > 100  # the floor plane z = 0 is in the scene


def test_visibility_and_imu_ground_truth(rec):
    assert rec.visibility.shape == (12, 5)
    assert np.all((rec.visibility > 0.15) & (rec.visibility < 0.7))  # a front view sees roughly half
    assert rec.imu.names == ["trunk", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]
    # joints are the body skeleton's forward kinematics
    np.testing.assert_allclose(rec.motion.joint_positions(), rec.joints, atol=1e-9)


def test_file_roundtrip_and_units(rec, tmp_path):
    p = tmp_path / "r.h5"
    write_recording(p, rec)
    d, intr, pose = read_depth(p)
    ok = np.isfinite(rec.depth)
    assert np.array_equal(ok, np.isfinite(d))
    assert np.abs(d[ok] - rec.depth[ok]).max() <= 0.0005 + 1e-12  # uint16 millimetres
    with h5py.File(p) as f:
        assert f["depth/depth"].dtype == np.uint16 and f["depth/depth"].attrs["units"] == "mm"
        assert f["depth/truth/vertices"].shape == (12, rec.vertices.shape[1], 3)
        assert {"motion", "imu", "depth"} <= set(f)


def test_noise_models_change_the_depth_plausibly():
    m = load_motion(AMC)[:2]
    b = load()
    sl = render_recording(m, b, camera="kinect1-320", noise="structured-light", progress=False)
    both = np.isfinite(sl.depth) & np.isfinite(sl.depth_ideal)
    err = np.abs(sl.depth[both] - sl.depth_ideal[both])
    # Kinect v1 at ~3 m: σ ≈ 1.43e-3·z² ≈ 1.3 cm; quantization step ≈ z²/(8·f·b) ≈ 2.6 cm at 320 px
    assert 0.002 < np.median(err) < 0.04
    assert (~np.isfinite(sl.depth) & np.isfinite(sl.depth_ideal)).sum() > 0  # dropouts at edges


def test_nan_frame_stays_missing():
    """A frame without a pose renders only the floor and keeps NaN ground truth."""
    from motionfusion.motion import Motion

    m = load_motion(AMC)[:3]
    ch = m.channels.copy()
    ch[1] = np.nan
    m = Motion(m.skeleton, ch, m.rate)
    r = render_recording(m, load(), camera="kinect1-320", noise="none", progress=False)
    assert np.isnan(r.motion.channels[1]).all() and np.isfinite(r.motion.channels[[0, 2]]).all()
    assert np.isnan(r.visibility[1]).all() and np.isfinite(r.visibility[[0, 2]]).all()
    for n, has_body in ((0, True), (1, False), (2, True)):
        P = depth_to_points(r.depth_ideal[n], r.intrinsics, r.pose, flat=True)
        assert (P[:, 2] > 0.02).any() == has_body  # anything above the floor plane is the body
    with pytest.raises(ValueError, match="no frames"):
        render_recording(m[:0], load(), camera="kinect1-320", noise="none", progress=False)


def test_shape_argument():
    b = load()
    phi = parse_shape("1,-2", b)
    assert phi[0] == pytest.approx(b.shape_std[0]) and phi[1] == pytest.approx(-2 * b.shape_std[1])
    with pytest.raises(ValueError, match="comma-separated"):
        parse_shape("tall", b)
    with pytest.raises(ValueError, match="finite"):
        parse_shape("1,nan", b)


def test_render_and_body_show_cli(tmp_path, capsys):
    out, png = tmp_path / "s.h5", tmp_path / "s.png"
    assert main(["render", str(AMC), "--camera", "kinect1-320", "--max-frames", "3", "-o", str(out),
                 "--preview", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG" and out.is_file()
    code = main(["render", str(AMC), "--max-frames", "3", "-o", str(out)])
    assert code == 2 and "output exists" in capsys.readouterr().err
    assert main(["body", "show", "--shape", "2", "-o", str(tmp_path / "b.png")]) == 0
    assert main(["render", str(AMC), "--camera", "kinect9", "-o", str(tmp_path / "x.h5")]) == 2
    assert "unknown camera preset" in capsys.readouterr().err
