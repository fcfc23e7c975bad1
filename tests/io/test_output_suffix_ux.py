"""Outputs are refused before the work when their extension is not what is written (render -o clip.png
wrote an HDF5 file named .png that `info` could not identify)."""
from pathlib import Path

import pytest

from motionfusion.cli import main
from motionfusion.errors import ParameterError
from motionfusion.io.atomic import check_suffix

AMC = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05" / "HDM_dg_06-03_03_120.amc.gz"


def test_check_suffix():
    check_suffix("a/B.H5", (".h5", ".hdf5"), "x")      # case-insensitive
    check_suffix(None, (".h5",), "x")
    with pytest.raises(ParameterError, match=r"b\.png: the thing is written as \.h5 or \.hdf5.*'\.png'"):
        check_suffix("b.png", (".h5", ".hdf5"), "the thing")
    with pytest.raises(ParameterError, match="no extension"):
        check_suffix("b", (".png",), "the figure")


@pytest.mark.parametrize("argv", [["render", str(AMC), "-o", "{d}/r.png"],
                                  ["render", str(AMC), "-o", "{d}/r.h5", "--preview", "{d}/p.jpg"],
                                  ["body", "show", "-o", "{d}/b.jpg"],
                                  ["scan", "--body", "0", "-o", "{d}/s.png"],
                                  ["simulate-imu", str(AMC), "-o", "{d}/i.h5", "--plot", "{d}/i.pdf"]])
def test_verbs_refuse_a_wrong_extension_before_any_work(tmp_path, capsys, argv):
    argv = [x.format(d=tmp_path) for x in argv]
    assert main(argv) == 2
    assert "name the output so" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
