"""Regression tests from a new user's session on the depth readers (bad inputs → FormatError)."""
import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.depth import read_depth


def test_float_npy_in_millimetres_is_refused(tmp_path):
    # a float array of mm (a common mistake) used to read as depth of 889..1390 *metres*
    a = np.full((240, 320), 1200.0, dtype=np.float32)
    a[0, 0] = 0.0
    np.save(tmp_path / "mm.npy", a)
    with pytest.raises(FormatError, match=r"mm\.npy.*metres.*1200"):
        read_depth(tmp_path / "mm.npy", camera="kinect1-320").depth_range()
    np.save(tmp_path / "m.npy", a / 1000.0)  # the same in metres reads
    lo, hi = read_depth(tmp_path / "m.npy", camera="kinect1-320").depth_range()
    assert hi == pytest.approx(1.2)


def test_png_folder_with_frames_of_another_sequence_is_refused(tmp_path):
    # writing 1 frame over a folder of 3 (with --force) left 2 stale frames: read back as 3 frames
    from motionfusion.errors import ParameterError
    from motionfusion.io.depth import write_depth_pngs
    from motionfusion.sensors.depth_sequence import DepthSequence

    z = np.full((3, 240, 320), 1.5)
    seq = DepthSequence(z, read_depth_intrinsics())
    write_depth_pngs(tmp_path / "f", seq)
    write_depth_pngs(tmp_path / "f", seq, force=True)          # the same frames again: fine
    with pytest.raises(ParameterError, match=r"holds 2 other depth frame file\(s\) \(depth_000001\.png"):
        write_depth_pngs(tmp_path / "f", seq[:1], force=True)
    assert len(read_depth(tmp_path / "f", camera="kinect1-320")) == 3   # nothing was touched


def read_depth_intrinsics():
    from motionfusion.io.depth import read_intrinsics

    return read_intrinsics("kinect1-320")


def test_folder_without_depth_images_says_what_it_holds(tmp_path):
    (tmp_path / "a.txt").write_text("x")
    (tmp_path / "b.bvh").write_text("x")
    with pytest.raises(FormatError, match=r"holds \.bvh, \.txt files: name one file, not the folder"):
        read_depth(tmp_path)
    (tmp_path / "e").mkdir()
    with pytest.raises(FormatError, match="it is empty"):
        read_depth(tmp_path / "e")
