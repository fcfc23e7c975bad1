"""Depth inputs (PNG, raw uint16, .npy, HDF5), point clouds (PLY, OBJ) and intrinsics files."""
import json
import pickle
import struct
from pathlib import Path

import h5py
import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.depth import (H5DepthFrames, read_depth, read_depth_h5, read_intrinsics, read_png_depth,
                                   read_views, write_depth_h5, write_depth_pngs)
from motionfusion.io.pointcloud import read_point_cloud, write_ply
from motionfusion.sensors.depth_camera import KINECT_V1_320x240, depth_to_points
from motionfusion.sensors.depth_sequence import DepthSequence
from motionfusion.sensors.point_cloud import PointCloud

ROOT = Path(__file__).resolve().parents[2]
SKELTRACK = ROOT.parent / "shared" / "data" / "depth_kinect_skeltrack"


def _mm_frames(n=3, h=240, w=320, seed=0):
    """Kinect-like millimetre frames: a body blob at 1.5–2.5 m, holes (0), a far wall."""
    rng = np.random.default_rng(seed)
    mm = rng.integers(500, 4500, size=(n, h, w)).astype(np.uint16)
    mm[rng.random(mm.shape) < 0.2] = 0
    mm[:, :, :5] = 65535  # the largest value the format holds
    return mm


def _write_pngs(folder, mm):
    from PIL import Image

    folder.mkdir()
    for i, f in enumerate(mm):
        Image.fromarray(f).save(folder / f"frame{i}.png")  # frame10 sorts after frame9 (natural order)


def test_png_folder_to_h5_and_back_is_identical(tmp_path):
    mm = _mm_frames(n=11)
    _write_pngs(tmp_path / "in", mm)
    seq = read_depth(tmp_path / "in")
    assert len(seq) == 11 and seq.intrinsics.name == "kinect_v1_320x240" and seq.rate == 30.0
    np.testing.assert_array_equal(np.isnan(seq.frame(10)), mm[10] == 0)
    np.testing.assert_allclose(seq.frame(10)[mm[10] > 0], mm[10][mm[10] > 0] / 1000.0)
    write_depth_h5(tmp_path / "d.h5", seq)
    with h5py.File(tmp_path / "d.h5") as f:
        np.testing.assert_array_equal(f["depth/depth"][()], mm)  # stored as the same millimetres
    back = read_depth_h5(tmp_path / "d.h5")
    paths = write_depth_pngs(tmp_path / "out", back)
    assert [read_png_depth(p).tobytes() for p in paths] == [f.tobytes() for f in mm]
    with pytest.raises(FileExistsError):
        write_depth_pngs(tmp_path / "out", back)


def test_glob_and_tum_scale_and_time_stamps(tmp_path):
    from PIL import Image

    mm = _mm_frames(n=3)
    (tmp_path / "tum").mkdir()
    stamps = [1305031102.160407, 1305031102.194330, 1305031102.226738]
    for s, f in zip(stamps, mm):
        Image.fromarray(f).save(tmp_path / "tum" / f"{s:.6f}.png")
    (tmp_path / "tum" / "notes.txt").write_text("not a frame")
    seq = read_depth(str(tmp_path / "tum" / "*.png"), depth_scale=5000.0)
    ok = mm[1] > 0
    np.testing.assert_allclose(seq.frame(1)[ok], mm[1][ok] / 5000.0)
    np.testing.assert_allclose(seq.t, np.array(stamps) - stamps[0], atol=1e-6)
    assert seq.rate == pytest.approx(1 / np.median(np.diff(stamps)))
    with pytest.raises(FormatError, match="matches no file"):
        read_depth(str(tmp_path / "tum" / "*.pgm"))


@pytest.mark.skipif(not SKELTRACK.is_dir(), reason="../shared/data/depth_kinect_skeltrack is absent")
def test_real_kinect_raw_to_h5_to_png_to_h5_identical(tmp_path):
    files = sorted(SKELTRACK.glob("*.u16"))
    raw = np.stack([np.fromfile(f, dtype="<u2").reshape(480, 640) for f in files])
    seq = read_depth(SKELTRACK, size="640x480")
    assert len(seq) == len(files) and seq.intrinsics.name == "kinect_v1_640x480"
    vf = seq.valid_fraction()
    assert vf == pytest.approx((raw > 0).mean())
    lo, hi = seq.depth_range()
    assert 0.5 < lo < hi < 2.5  # upper bodies at about 0.9–2 m (data README)
    write_depth_h5(tmp_path / "a.h5", seq)
    write_depth_pngs(tmp_path / "png", read_depth(tmp_path / "a.h5"))
    write_depth_h5(tmp_path / "b.h5", read_depth(tmp_path / "png"))
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        np.testing.assert_array_equal(a["depth/depth"][()], raw)
        np.testing.assert_array_equal(b["depth/depth"][()], raw)
    with pytest.raises(FormatError, match="whole number"):
        read_depth(files[0], size="600x480")


def test_raw_multi_frame_file_and_size_inference(tmp_path):
    mm = _mm_frames(n=3)
    p = tmp_path / "clip.raw"
    mm.astype("<u2").tofile(p)
    with pytest.raises(FormatError, match="--size"):
        read_depth(p)  # 3 frames of 320x240 is no single preset frame
    seq = read_depth(p, size=(320, 240))
    assert len(seq) == 3
    np.testing.assert_array_equal(np.nan_to_num(seq.depth[1:3] * 1000, nan=0).round().astype(np.uint16), mm[1:3])
    mm[:1].astype("<u2").tofile(tmp_path / "one.u16")
    assert read_depth(tmp_path / "one.u16").shape == (240, 320)  # one preset-sized frame


def test_npy_float_metres_and_integer_millimetres(tmp_path):
    z = np.full((2, 240, 320), 2.25)
    z[0, 0, 0] = np.nan
    z[0, 0, 1] = 0.0  # no measurement
    np.save(tmp_path / "m.npy", z)
    seq = read_depth(tmp_path / "m.npy")
    assert np.isnan(seq.frame(0)[0, :2]).all() and seq.frame(1)[5, 5] == 2.25
    mm = _mm_frames(n=1)[0]
    np.save(tmp_path / "mm.npy", mm)
    one = read_depth(tmp_path / "mm.npy", lazy=False)
    assert isinstance(one.depth, np.ndarray) and one.depth.shape == (1, 240, 320)
    np.testing.assert_allclose(one.depth[0][mm > 0], mm[mm > 0] / 1000.0)
    z[1, 3, 3] = np.inf
    np.save(tmp_path / "bad.npy", z)
    with pytest.raises(FormatError, match="infinite"):
        read_depth(tmp_path / "bad.npy").frame(1)


def test_lazy_h5_frames_hold_no_file_handle_and_pickle(tmp_path):
    z = np.where(np.random.default_rng(1).random((3, 240, 320)) < 0.1, np.nan, 1.8)
    p = tmp_path / "s.h5"
    write_depth_h5(p, DepthSequence(z, KINECT_V1_320x240, rate=15.0, t=[0.0, 0.1, 0.25]))
    seq = read_depth(p)
    assert isinstance(seq.depth, H5DepthFrames)
    f2 = pickle.loads(pickle.dumps(seq.depth))
    np.testing.assert_array_equal(np.isnan(f2[2]), np.isnan(z[2]))
    with h5py.File(p, "a"):  # would fail if a reader kept the file open
        pass
    assert seq.rate == 15.0 and seq.t.tolist() == [0.0, 0.1, 0.25] and seq.pose is None
    assert seq[1:3].depth.shape == (2, 240, 320)


def test_reads_files_of_the_previous_recording_layout(tmp_path):
    """format_version 1: rate as 'fps', recording attributes noise/seed/floor, pose attributes."""
    p = tmp_path / "old.h5"
    mm = _mm_frames(n=2)
    with h5py.File(p, "w") as f:
        f.attrs["format_version"] = 1
        g = f.create_group("depth")
        for k, v in dict(fx=290.0, fy=290.0, cx=160.0, cy=120.0, width=320, height=240, near=0.5, far=4.5).items():
            g.attrs[k] = float(v)
        g.attrs.update(camera="kinect_v1_320x240", pose_q=[1.0, 0, 0, 0], pose_t=[0.0, -3, 1], fps=30.0,
                       noise="structured-light", seed=3, floor=True)
        g.create_dataset("depth", data=mm).attrs["units"] = "mm"
    seq = read_depth(p)
    assert seq.rate == 30.0 and seq.meta["noise"] == "structured-light" and seq.meta["seed"] == 3
    np.testing.assert_allclose(seq.pose.t, [0, -3, 1])
    P = seq.points(0)
    np.testing.assert_allclose(P, depth_to_points(seq.frame(0), seq.intrinsics, seq.pose, flat=True))


def test_intrinsics_json(tmp_path):
    p = tmp_path / "cam.json"
    p.write_text(json.dumps({"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480,
                             "convention": "opencv", "rate": 30}))
    c = read_intrinsics(p)
    assert (c.cx, c.cy, c.name) == (320.0, 240.0, "cam")
    p.write_text(json.dumps({"fx": 525.0, "fy": 525.0, "cx": 320, "width": 640, "height": 480}))
    with pytest.raises(FormatError, match="'cy'"):
        read_intrinsics(p)
    p.write_text(json.dumps({"fx": "525", "fy": 525.0, "cx": 320, "cy": 240, "width": 640, "height": 480}))
    with pytest.raises(FormatError, match="'fx'"):
        read_intrinsics(p)
    with pytest.raises(KeyError, match="unknown camera preset"):
        read_intrinsics("kinect9")


def _ply_binary(path, P, before_faces=False):
    """A binary little-endian PLY with double x y z, a uchar property, and a face list element."""
    head = ["ply", "format binary_little_endian 1.0", "comment written by a test"]
    faces = [(0, 1, 2), (1, 2, 3)]
    face_el = ["element face 2", "property list uchar int vertex_indices"]
    vert_el = [f"element vertex {len(P)}", "property double x", "property double y", "property double z",
               "property uchar quality"]
    head += (face_el + vert_el) if before_faces else (vert_el + face_el)
    head += ["end_header"]
    fb = b"".join(struct.pack("<B3i", 3, *f) for f in faces)
    vb = b"".join(struct.pack("<3dB", *p, 7) for p in P)
    path.write_bytes(("\n".join(head) + "\n").encode() + (fb + vb if before_faces else vb + fb))


def test_ply_binary_ascii_and_obj_clouds(tmp_path):
    P = np.random.default_rng(2).normal(size=(50, 3))
    for before in (False, True):
        _ply_binary(tmp_path / "b.ply", P, before_faces=before)
        np.testing.assert_array_equal(read_point_cloud(tmp_path / "b.ply").points, P)
    (tmp_path / "a.ply").write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                    "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                                    "end_header\n0 0 1 0 0 -1\n0.5 0 1 0 0 -1\n")
    pc = read_point_cloud(tmp_path / "a.ply")
    assert len(pc) == 2 and pc.normals[1].tolist() == [0, 0, -1]
    (tmp_path / "v.obj").write_text("# depth view\nv 0.1 0.2 1.5\nv 0.0 0.0 2.0 0.5 0.5 0.5\nf 1 2 1\n")
    pc = read_point_cloud(tmp_path / "v.obj", unit=1000.0)
    assert pc.points.tolist() == [[100.0, 200.0, 1500.0], [0.0, 0.0, 2000.0]]
    write_ply(tmp_path / "w.ply", PointCloud(P, frame="world"))
    np.testing.assert_allclose(read_point_cloud(tmp_path / "w.ply").points, P, atol=1e-6)  # float32
    (tmp_path / "trunc.ply").write_bytes((tmp_path / "b.ply").read_bytes()[:-60])
    with pytest.raises(FormatError, match="ends inside"):
        read_point_cloud(tmp_path / "trunc.ply")
    (tmp_path / "nz.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                     "end_header\n0 0\n")
    with pytest.raises(FormatError, match="lacks the properties z"):
        read_point_cloud(tmp_path / "nz.ply")


def test_views_from_depth_and_from_clouds(tmp_path):
    z = np.full((2, 240, 320), np.nan)
    z[:, 100:120, 150:160] = 2.0
    write_depth_h5(tmp_path / "d.h5", DepthSequence(z, KINECT_V1_320x240))
    views = read_views(tmp_path / "d.h5")
    assert [len(v) for v in views] == [200, 200] and views[0].frame == "camera"
    np.testing.assert_allclose(views[1].points[:, 2], 2.0)
    (tmp_path / "clouds").mkdir()
    for i in range(3):
        write_ply(tmp_path / "clouds" / f"view{i}.ply", PointCloud(views[0].points[: 10 + i]))
    assert [len(v) for v in read_views(tmp_path / "clouds")] == [10, 11, 12]


def test_info_and_convert_cli(tmp_path, capsys):
    from motionfusion.cli import main

    mm = _mm_frames(n=4)
    _write_pngs(tmp_path / "in", mm)
    assert main(["convert", str(tmp_path / "in"), str(tmp_path / "s.h5"), "--camera", "kinect1-320",
                 "--rate", "15"]) == 0
    assert read_depth(tmp_path / "s.h5").rate == 15.0
    assert main(["convert", str(tmp_path / "s.h5"), str(tmp_path / "out") + "/"]) == 0
    back = read_depth(tmp_path / "out")
    assert [read_png_depth(p).tobytes() for p in sorted((tmp_path / "out").glob("*.png"))] == [f.tobytes() for f in mm]
    assert len(back) == 4
    capsys.readouterr()
    assert main(["info", str(tmp_path / "s.h5"), "--format", "json"]) == 0
    info = json.loads(capsys.readouterr().out)[0]
    assert info["depth_frames"] == 4 and info["depth_resolution"] == "320x240"
    assert info["depth_valid_fraction"] == pytest.approx((mm > 0).mean(), abs=1e-4)
    assert info["depth_max_m"] == 65.535
    write_ply(tmp_path / "c.ply", PointCloud(np.array([[0, 0, 1.0], [1, 2, 3.0]])))
    assert main(["info", str(tmp_path / "c.ply"), "--format", "json"]) == 0
    info = json.loads(capsys.readouterr().out)[0]
    assert info["points"] == 2 and info["bbox_max_m"] == [1.0, 2.0, 3.0]
    assert main(["info", str(tmp_path / "in" / "frame2.png"), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["frames"] == 1
    assert main(["convert", str(tmp_path / "in"), str(tmp_path / "s.h5")]) == 2  # exists
    assert "exists" in capsys.readouterr().err
    (tmp_path / "odd.u16").write_bytes(b"\0" * 1000)
    assert main(["info", str(tmp_path / "odd.u16")]) == 2
    assert "--size" in capsys.readouterr().err


@pytest.mark.skipif(not SKELTRACK.is_dir(), reason="../shared/data/depth_kinect_skeltrack is absent")
def test_cli_raw_to_h5_to_png_to_h5(tmp_path):
    from motionfusion.cli import main

    assert main(["convert", str(SKELTRACK / "*.u16"), str(tmp_path / "a.h5"), "--size", "640x480"]) == 0
    assert main(["convert", str(tmp_path / "a.h5"), str(tmp_path / "png")]) == 0
    assert main(["convert", str(tmp_path / "png"), str(tmp_path / "b.h5")]) == 0
    with h5py.File(tmp_path / "a.h5") as a, h5py.File(tmp_path / "b.h5") as b:
        raw = np.stack([np.fromfile(f, dtype="<u2").reshape(480, 640) for f in sorted(SKELTRACK.glob("*.u16"))])
        np.testing.assert_array_equal(a["depth/depth"][()], raw)
        np.testing.assert_array_equal(b["depth/depth"][()], raw)
