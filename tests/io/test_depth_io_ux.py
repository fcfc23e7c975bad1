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
