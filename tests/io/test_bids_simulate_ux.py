"""simulate-imu on BIDS files: an IMU recording is named as such (it was told 'a C3D file holds markers')."""
from pathlib import Path

import pytest

from motionfusion.cli import main


def _bids(d, kind):
    typ, unit = ("ACC", "m/s^2") if kind == "imu" else ("POS", "m")
    (d / f"x_tracksys-{kind}_channels.tsv").write_text(
        "name\ttype\tunits\ttracked_point\tcomponent\n" + "".join(f"h_{typ}_{c}\t{typ}\t{unit}\th\t{c}\n" for c in "xyz"))
    (d / f"x_tracksys-{kind}_motion.tsv").write_text("0\t0\t9.81\n0\t0\t9.81\n0\t0\t9.81\n0\t0\t9.81\n")
    (d / f"x_tracksys-{kind}_motion.json").write_text('{"SamplingFrequency": 100}')
    return d / f"x_tracksys-{kind}_motion.tsv"


def test_bids_imu_and_marker_recordings_are_named(tmp_path, capsys):
    assert main(["simulate-imu", str(_bids(tmp_path, "imu")), "-o", str(tmp_path / "a.h5")]) == 2
    err = capsys.readouterr().err
    assert "a BIDS recording of IMUs" in err and "C3D" not in err
    assert main(["simulate-imu", str(_bids(tmp_path, "omc")), "-o", str(tmp_path / "b.h5")]) == 2
    err = capsys.readouterr().err
    assert "a BIDS motion recording of markers" in err and "--markers" in err


KIEL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "bids_motion_kiel_sample"


@pytest.mark.skipif(not KIEL.is_dir(), reason="../shared/data/bids_motion_kiel_sample is absent")
def test_unit_warning_is_one_line_without_source(tmp_path, capsys):
    # the Kiel markers are declared in m but are in mm: the reader warns, the CLI shows one line
    p = next(KIEL.glob("*omc_motion.tsv"))
    main(["simulate-imu", str(p), "--markers", "plug-in-gait", "-o", str(tmp_path / "c.h5")])
    err = capsys.readouterr().err
    warn = [ln for ln in err.splitlines() if "warning:" in ln]
    assert warn and "evidently in 'mm'" in warn[0] and "bids.py" not in err and "Traceback" not in err
