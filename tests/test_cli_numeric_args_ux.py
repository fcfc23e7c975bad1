"""--seed -1 was a NumPy traceback (exit 1); --max-frames -5 / 0 silently rendered (almost) the whole clip."""
from pathlib import Path

import pytest

from motionfusion.cli import main

AMC = Path(__file__).resolve().parent.parent / "src" / "motionfusion" / "data" / "hdm05" / "HDM_dg_06-03_03_120.amc.gz"


def _code(argv):
    try:
        return main(argv)
    except SystemExit as e:   # argparse reports a bad option value by exiting
        return e.code


@pytest.mark.parametrize("argv, say", [
    (["render", str(AMC), "--seed", "-1"], "--seed: expected a whole number ≥ 0"),
    (["render", str(AMC), "--max-frames", "-5"], "--max-frames: expected a whole number ≥ 1"),
    (["render", str(AMC), "--max-frames", "0"], "--max-frames: expected a whole number ≥ 1"),
    (["simulate-imu", str(AMC), "--seed", "-3"], "--seed: expected a whole number ≥ 0"),
    (["scan", "--body", "0", "--seed", "x"], "--seed: expected a whole number ≥ 0, got 'x'"),
])
def test_bad_counts_and_seeds_exit_2(tmp_path, capsys, argv, say):
    out = tmp_path / "o.h5"
    assert _code(argv + ["-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert say in err and "Traceback" not in err and not out.exists()
