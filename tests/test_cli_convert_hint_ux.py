"""convert … OUT.amc --target-asf: the AMC holds no skeleton, and the log says which ASF reads it back
(`info OUT.amc` otherwise takes any lone ASF of the folder)."""
from pathlib import Path

from motionfusion.cli import main

DATA = Path(__file__).resolve().parent.parent / "src" / "motionfusion" / "data" / "hdm05"


def test_amc_from_bvh_names_its_skeleton(tmp_path, capsys):
    amc = next((DATA / "amc").glob("HDM_bd_*squat*.amc.gz"), None) or next((DATA / "amc").glob("HDM_bd_*.amc.gz"))
    asf = DATA / "asf" / "HDM_bd.asf.gz"
    bvh = tmp_path / "c.bvh"
    assert main(["convert", str(amc), str(bvh), "--asf", str(asf)]) == 0
    capsys.readouterr()
    out = tmp_path / "c.amc"
    assert main(["convert", str(bvh), str(out), "--target-asf", str(asf)]) == 0
    err = capsys.readouterr().err
    assert f"--asf {asf}" in err and not (tmp_path / "c.asf").exists()
    assert main(["info", str(out), "--asf", str(asf)]) == 0
