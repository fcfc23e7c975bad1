"""simulate-imu on BIDS files: an IMU recording is named as such (it was told 'a C3D file holds markers')."""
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
