import h5py
import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.atomic import OutputExistsError
from motionfusion.io.hdf5 import read_imu_h5, read_motion_h5, write_h5
from motionfusion.sensors.virtual import simulate_imu


def test_motion_and_imu_roundtrip(tmp_path, hdm05_bd):
    sk, m = hdm05_bd
    m = m.with_labels("kick")
    s = simulate_imu(m, "thesis-ch4")
    p = tmp_path / "x.h5"
    write_h5(p, motion=m, imu=s, sources=["a.amc"])
    m2 = read_motion_h5(p)
    np.testing.assert_array_equal(m2.channels, m.channels)
    np.testing.assert_allclose(m2.joint_positions(), m.joint_positions(), atol=1e-12)
    assert m2.skeleton.names == sk.names and list(m2.labels) == list(m.labels) and m2.rate == 120
    assert m2.skeleton.meta["asf"]["unit_m"] == sk.meta["asf"]["unit_m"]  # enough to write AMC again
    s2 = read_imu_h5(p)
    assert s2.names == s.names and s2.bones == s.bones and s2.rate == s.rate
    for f in ("q", "acc", "gyr", "mag", "pos"):
        np.testing.assert_array_equal(getattr(s2, f), getattr(s, f))
    with h5py.File(p) as f:
        assert f.attrs["format_version"] == 2 and f["motion"].attrs["rate"] == 120
        assert f["imu/acc"].attrs["units"] == "m/s^2" and f["motion/skeleton/offsets"].attrs["units"] == "m"


def test_version_1_files_with_fps_attribute_still_read(tmp_path, hdm05_bd):
    _, m = hdm05_bd
    p = tmp_path / "old.h5"
    write_h5(p, motion=m[:5])
    with h5py.File(p, "r+") as f:  # what version 1 wrote
        f.attrs["format_version"] = 1
        f["motion"].attrs["fps"] = f["motion"].attrs["rate"]
        del f["motion"].attrs["rate"]
    assert read_motion_h5(p).rate == 120


def test_no_overwrite_and_atomicity(tmp_path, hdm05_bd):
    _, m = hdm05_bd
    p = tmp_path / "x.h5"
    write_h5(p, motion=m)
    before = p.read_bytes()
    with pytest.raises(OutputExistsError):
        write_h5(p, motion=m[:10])
    assert p.read_bytes() == before

    class Boom(Exception):
        pass

    from motionfusion.io import hdf5

    with pytest.raises(Boom):
        with hdf5.create(p, force=True) as f:
            f.create_dataset("x", data=np.zeros(3))
            raise Boom
    assert p.read_bytes() == before  # a crash leaves the old file intact
    assert [q.name for q in tmp_path.iterdir()] == ["x.h5"]  # and no temporary file behind


def test_wrong_units_and_versions_are_errors(tmp_path, hdm05_bd):
    _, m = hdm05_bd
    p = tmp_path / "x.h5"
    write_h5(p, imu=simulate_imu(m[:20], "thesis-ch3"))
    with h5py.File(p, "a") as f:
        f["imu/acc"].attrs["units"] = "g"
    with pytest.raises(FormatError, match="imu/acc has units 'g'; expected 'm/s\\^2'"):
        read_imu_h5(p)
    with h5py.File(p, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(FormatError, match="newer"):
        read_imu_h5(p)
    with pytest.raises(FormatError, match="no '/motion' group"):
        with h5py.File(p, "a") as f:
            f.attrs["format_version"] = 1
        read_motion_h5(p)
    plain = tmp_path / "plain.h5"
    h5py.File(plain, "w").close()
    with pytest.raises(FormatError, match="format_version"):
        read_imu_h5(plain)


def test_outputs_get_umask_permissions(tmp_path, hdm05_bd):
    import os

    _, m = hdm05_bd
    old = os.umask(0o022)
    try:
        p = tmp_path / "perm.h5"
        write_h5(p, motion=m[:5])
    finally:
        os.umask(old)
    assert (p.stat().st_mode & 0o777) == 0o644


def test_imu_time_stamps_roundtrip_and_validation(tmp_path):
    from motionfusion.sensors.imu import ImuStream

    t = np.array([0.0, 0.01, 0.02, 0.05, 0.06])  # a 30 ms dropout
    s = ImuStream(names=["a"], rate=100.0, acc=np.zeros((5, 1, 3)), t=t)
    np.testing.assert_array_equal(s.times, t)
    np.testing.assert_array_equal(s[1:3].t, t[1:3])
    p = tmp_path / "t.h5"
    write_h5(p, imu=s)
    np.testing.assert_array_equal(read_imu_h5(p).t, t)
    with pytest.raises(ValueError, match=r"strictly increasing \(sample 2\)"):
        ImuStream(names=["a"], rate=100.0, acc=np.zeros((3, 1, 3)), t=[0.0, 0.01, 0.01])
    with pytest.raises(ValueError, match="3 time stamps for 5 samples"):
        ImuStream(names=["a"], rate=100.0, acc=np.zeros((5, 1, 3)), t=[0.0, 0.01, 0.02])


def test_motion_time_stamps_round_trip(tmp_path, hdm05_bd):
    _, m = hdm05_bd
    m = type(m)(m.skeleton, m.channels[:4], m.rate, t=[0.0, 0.01, 0.03, 0.04])
    write_h5(tmp_path / "t.h5", motion=m)
    np.testing.assert_array_equal(read_motion_h5(tmp_path / "t.h5").t, m.t)
