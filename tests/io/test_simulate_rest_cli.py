"""``simulate-imu --rest-before``: the stream and the stored motion start with the same rest."""
from __future__ import annotations

import numpy as np

from motionfusion.cli import main
from motionfusion.datasets import bundled
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.io.formats import load_imu, load_motion


def test_rest_before_prepends_rest_to_stream_and_motion(tmp_path, capsys):
    amc = bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    m = read_amc(amc, read_asf(asf))
    out = tmp_path / "imu.h5"
    assert main(["simulate-imu", str(amc), "--asf", str(asf), "--sensors", "tautges2011", "--rest-before", "0.5",
                 "--smooth-hz", "0", "-o", str(out)]) == 0
    s = load_imu(str(out))
    stored = load_motion(str(out))
    n = int(round(0.5 * m.rate))
    assert s.n_samples == m.n_frames + n and stored.n_frames == m.n_frames + n
    assert np.array_equal(stored.channels[n:], m.channels) and np.all(stored.channels[:n] == m.channels[0])
    # at rest the accelerometers read gravity only, |a| = 9.81 m/s², and the gyroscopes nothing (noise and
    # the low-pass off: the zero-phase filter would let the movement ring back into the rest); the
    # movement starts right after (this clip is cut from a take, the squat is under way)
    acc = np.linalg.norm(s.acc, axis=-1)
    assert np.allclose(acc[:n], 9.81, atol=1e-6) and np.abs(s.gyr[:n]).max() < 1e-6
    assert np.abs(acc[n + 1:n + 10] - 9.81).max() > 0.5


def test_rest_before_must_be_non_negative(tmp_path, capsys):
    amc = bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    for bad in ("-1", "1e9", "nan"):
        assert main(["simulate-imu", str(amc), "--asf", str(asf), "--rest-before", bad, "-o",
                     str(tmp_path / "x.h5")]) == 2
        assert "--rest-before" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_dip6_layout_makes_test_input(tmp_path, capsys):
    """The 6-IMU layout of the reconstruction is a sensor preset too (simulate-imu --sensors dip6)."""
    amc = bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    assert main(["simulate-imu", str(amc), "--asf", str(asf), "--sensors", "dip6", "--rest-before", "1",
                 "-o", str(tmp_path / "d.h5")]) == 0
    assert load_imu(str(tmp_path / "d.h5")).names == ["pelvis", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]
