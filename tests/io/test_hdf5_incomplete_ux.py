"""A container whose group lacks a dataset is a FormatError naming the file (was h5py's KeyError, exit 1)."""
import h5py
import numpy as np
import pytest

from motionfusion.errors import FormatError, UnknownNameError
from motionfusion.io import hdf5
from motionfusion.io.formats import describe, load_motion


def _partial(path, group, data):
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = hdf5.FORMAT_VERSION
        g = f.create_group(group)
        g.attrs["rate"] = 100.0
        for k, v in data.items():
            g[k] = v
    return path


def test_incomplete_groups_are_format_errors(tmp_path):
    imu = _partial(tmp_path / "imu.h5", "imu", {"acc": np.zeros((3, 1, 3))})          # no sensor names
    with pytest.raises(FormatError, match=r"imu\.h5: incomplete container.*names"):
        describe(imu)
    mot = _partial(tmp_path / "m.h5", "motion", {"channels": np.zeros((3, 4))})       # no skeleton
    with pytest.raises(FormatError, match=r"m\.h5: incomplete container.*skeleton"):
        load_motion(mot)


def test_our_own_key_errors_still_pass_through(tmp_path):
    p = _partial(tmp_path / "x.h5", "imu", {})
    with pytest.raises(UnknownNameError):
        with hdf5.open_checked(p):
            raise UnknownNameError("no sensor named 'x'")
    with pytest.raises(KeyError, match="plain"):
        with hdf5.open_checked(p):
            raise KeyError("plain")                                       # a bug stays a bug (exit 1)
