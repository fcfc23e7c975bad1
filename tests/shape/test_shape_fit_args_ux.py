"""shape fit: malformed --facing / --camera-center / --unit are one message (--facing abc was a ValueError, exit 1;
--camera-center 1,2 and --unit -1 were taken)."""
import numpy as np
import pytest

from motionfusion.cli import main


@pytest.fixture(scope="module")
def clouds(tmp_path_factory):
    d = tmp_path_factory.mktemp("cl")
    pts = np.random.default_rng(0).random((50, 3))
    for n in ("a.obj", "b.obj"):
        (d / n).write_text("".join(f"v {x} {y} {z}\n" for x, y, z in pts))
    return d


@pytest.mark.parametrize("opt, say", [(["--facing", "abc"], "--facing: expected comma-separated angles"),
                                      (["--facing", "0"], "--facing: expected 2 angles"),
                                      (["--facing", "0,nan"], "--facing: values must be finite"),
                                      (["--camera-center", "1,2"], "--camera-center: expected 3 coordinates"),
                                      (["--unit", "-1"], "--unit: expected metres per cloud-file unit > 0")])
def test_bad_view_options(clouds, tmp_path, capsys, opt, say):
    out = tmp_path / "s.h5"
    assert main(["shape", "fit", str(clouds / "a.obj"), str(clouds / "b.obj"), "-o", str(out)] + opt) == 2
    err = capsys.readouterr().err
    assert say in err and "Traceback" not in err and not out.exists()


def test_facing_count_is_checked_for_a_scan(tmp_path, capsys):
    scan = tmp_path / "scan.h5"
    assert main(["scan", "--body", "0", "--camera", "kinect1-320", "--noise", "none", "-o", str(scan)]) == 0
    capsys.readouterr()
    assert main(["shape", "fit", str(scan), "-o", str(tmp_path / "s.h5"), "--facing", "0,90,180"]) == 2
    assert "--facing: expected 2 angles" in capsys.readouterr().err
