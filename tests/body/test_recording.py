"""Synthetic depth recordings: ground truth agrees with the rendered depth; streaming = in memory."""
import h5py
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.body.model import PART_NAMES
from motionfusion.body.recording import (CameraPlacement, parse_shape, read_body, read_recording, render_recording,
                                         render_to_file, write_recording)
from motionfusion.cli import main
from motionfusion.datasets import bundled
from motionfusion.io.depth import read_depth
from motionfusion.io.formats import load_motion
from motionfusion.sensors.depth_camera import depth_to_points

AMC = bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")


@pytest.fixture(scope="module")
def body():
    return load()


@pytest.fixture(scope="module")
def rec(body):
    m = load_motion(AMC)[:45]  # 44 / 120 s → 12 frames at the Kinect's 30 Hz
    return render_recording(m, body, camera="kinect1-320", noise="none", imu="thesis-ch6")


def test_renders_at_the_camera_rate_with_the_full_mesh(rec, body):
    assert rec.rate == 30.0 and len(rec) == 12 and rec.meta["mesh"] == "full"
    assert rec.vertices.shape == (12, body.decimated.n_vertices, 3)  # truth: the trackers' mesh
    # the IMUs keep the motion's own rate and cover the same time span
    assert rec.imu.rate == 120.0 and rec.imu.n_samples == 45
    assert rec.motion.rate == 30.0 and rec.motion.n_frames == 12


def test_ideal_depth_points_lie_on_the_posed_mesh(rec, body):
    from scipy.spatial import cKDTree

    for n in (0, 11):
        P = depth_to_points(rec.depth_ideal[n], rec.intrinsics, rec.pose, flat=True)
        pts = P[P[:, 2] > 0.02]  # above the floor plane
        d, _ = cKDTree(rec.vertices[n]).query(pts)
        # a pixel's point lies on a full-mesh triangle; decimated vertices are ~1–3 cm apart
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
    seq = read_depth(p)
    d = seq.to_array()
    ok = np.isfinite(rec.depth)
    assert np.array_equal(ok, np.isfinite(d))
    assert np.abs(d[ok] - rec.depth[ok]).max() <= 0.0005 + 1e-12  # uint16 millimetres
    assert seq.rate == 30.0 and np.allclose(seq.pose.t, rec.pose.t)
    with h5py.File(p) as f:
        assert f["depth/depth"].dtype == np.uint16 and f["depth/depth"].attrs["units"] == "mm"
        assert f["depth/truth/vertices"].shape == (12, rec.vertices.shape[1], 3)
        assert {"motion", "imu", "depth"} <= set(f)
    back = read_recording(p)
    np.testing.assert_allclose(back.joints, rec.joints)
    np.testing.assert_allclose(back.vertices[3], rec.vertices[3])
    assert back.imu.rate == 120.0 and back.motion.rate == 30.0


def test_streaming_render_equals_in_memory_render(body, tmp_path):
    m = load_motion(AMC)[:20]
    kw = dict(camera="kinect1-320", noise="structured-light", seed=4, rate=60.0)
    mem = render_recording(m, body, **kw)
    disk = render_to_file(tmp_path / "s.h5", m, body, **kw)
    assert len(disk) == len(mem) == 10  # 19 / 120 s at 60 Hz
    with h5py.File(tmp_path / "s.h5") as f:
        from motionfusion.sensors.depth_camera import depth_to_mm

        np.testing.assert_array_equal(f["depth/depth"][()], depth_to_mm(mem.depth))
        np.testing.assert_array_equal(f["depth/truth/depth_ideal"][()], depth_to_mm(mem.depth_ideal))
        np.testing.assert_array_equal(f["depth/truth/visibility"][()], mem.visibility)
    assert disk.meta["valid_fraction"] == pytest.approx(np.isfinite(mem.depth).mean(), abs=1e-3)


def test_camera_azimuth_sees_the_side(body):
    m = load_motion(AMC)[:5]
    front = render_recording(m, body, camera="kinect1-320", noise="none", rate=120.0, floor=False)
    left = render_recording(m, body, camera="kinect1-320", noise="none", rate=120.0, floor=False,
                            placement=CameraPlacement(azimuth_deg=90.0, distance=2.5, height=1.5))
    right = render_recording(m, body, camera="kinect1-320", noise="none", rate=120.0, floor=False,
                             placement=CameraPlacement(azimuth_deg=-90.0, distance=2.5, height=1.5))
    # camera to the body's left (+90°): its left leg hides the right one, and the other way round
    # (the arms are crossed in front of the belly in this clip, so both stay in view)
    L, R = PART_NAMES.index("lleg"), PART_NAMES.index("rleg")
    assert left.visibility[:, L].mean() > 2 * left.visibility[:, R].mean()
    assert right.visibility[:, R].mean() > 2 * right.visibility[:, L].mean()
    assert 0.5 < front.visibility[:, L].mean() / front.visibility[:, R].mean() < 2.0
    root = np.nanmean(left.joints[:, 0], axis=0)
    np.testing.assert_allclose(np.hypot(*(left.pose.t - root)[:2]), 2.5, atol=1e-9)
    assert left.pose.t[2] == pytest.approx(1.5)


def test_subject_body_from_mesh_and_shape_file(body, tmp_path):
    phi = parse_shape("2,-1", body)
    V = body.shape(phi, mesh="full")
    obj = tmp_path / "subject.obj"
    obj.write_text("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in V))
    phi2, rest, _ = read_body(obj, body)
    np.testing.assert_allclose(phi2, phi, atol=1e-5)
    m = load_motion(AMC)[:5]
    a = render_recording(m, body, phi, camera="kinect1-320", noise="none", rate=120.0)
    b = render_recording(m, body, phi2, camera="kinect1-320", noise="none", rate=120.0, body_vertices=rest)
    both = np.isfinite(a.depth_ideal) & np.isfinite(b.depth_ideal)
    assert both.sum() > 0.99 * np.isfinite(a.depth_ideal).sum()
    assert np.abs(a.depth_ideal[both] - b.depth_ideal[both]).max() < 1e-4  # 6-digit OBJ coordinates
    with h5py.File(tmp_path / "shape.h5", "w") as f:
        f.create_dataset("shape/phi", data=phi)
    phi3, rest3, _ = read_body(tmp_path / "shape.h5", body)
    assert rest3 is None and np.allclose(phi3, phi)
    (tmp_path / "small.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    from motionfusion.errors import FormatError

    with pytest.raises(FormatError, match="full body mesh"):
        read_body(tmp_path / "small.obj", body)


def test_noise_models_change_the_depth_plausibly(body):
    m = load_motion(AMC)[:2]
    sl = render_recording(m, body, camera="kinect1-320", noise="structured-light", rate=120.0)
    both = np.isfinite(sl.depth) & np.isfinite(sl.depth_ideal)
    err = np.abs(sl.depth[both] - sl.depth_ideal[both])
    # Kinect v1 at ~3 m: σ ≈ 1.43e-3·z² ≈ 1.3 cm; quantization step ≈ z²/(8·f·b) ≈ 2.6 cm at 320 px
    assert 0.002 < np.median(err) < 0.04
    assert (~np.isfinite(sl.depth) & np.isfinite(sl.depth_ideal)).sum() > 0  # dropouts at edges


def test_nan_frame_stays_missing(body):
    """A frame without a pose renders only the floor and keeps NaN ground truth."""
    from motionfusion.motion import Motion

    m = load_motion(AMC)[:3]
    ch = m.channels.copy()
    ch[1] = np.nan
    m = Motion(m.skeleton, ch, m.rate)
    r = render_recording(m, body, camera="kinect1-320", noise="none", rate=m.rate)
    assert np.isnan(r.motion.channels[1]).all() and np.isfinite(r.motion.channels[[0, 2]]).all()
    assert np.isnan(r.visibility[1]).all() and np.isfinite(r.visibility[[0, 2]]).all()
    for n, has_body in ((0, True), (1, False), (2, True)):
        P = depth_to_points(r.depth_ideal[n], r.intrinsics, r.pose, flat=True)
        assert (P[:, 2] > 0.02).any() == has_body  # anything above the floor plane is the body
    with pytest.raises(ValueError, match="no frames"):
        render_recording(m[:0], body, camera="kinect1-320", noise="none")


def test_shape_argument(body):
    phi = parse_shape("1,-2", body)
    assert phi[0] == pytest.approx(body.shape_std[0]) and phi[1] == pytest.approx(-2 * body.shape_std[1])
    with pytest.raises(ValueError, match="comma-separated"):
        parse_shape("tall", body)
    with pytest.raises(ValueError, match="finite"):
        parse_shape("1,nan", body)


def test_render_and_body_show_cli(tmp_path, capsys):
    out, png = tmp_path / "s.h5", tmp_path / "s.png"
    assert main(["render", str(AMC), "--camera", "kinect1-320", "--max-frames", "9", "-o", str(out),
                 "--preview", str(png), "--camera-azimuth", "45", "--format", "json"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG" and out.is_file()
    assert '"rate_hz": 30.0' in capsys.readouterr().out
    assert len(read_depth(out)) == 3
    code = main(["render", str(AMC), "--max-frames", "3", "-o", str(out)])
    assert code == 2 and "output exists" in capsys.readouterr().err
    assert main(["body", "show", "--shape", "2", "-o", str(tmp_path / "b.png")]) == 0
    assert main(["render", str(AMC), "--camera", "kinect9", "-o", str(tmp_path / "x.h5")]) == 2
    assert "unknown camera preset" in capsys.readouterr().err
    assert main(["render", str(AMC), "--camera-distance", "0", "-o", str(tmp_path / "y.h5")]) == 2
