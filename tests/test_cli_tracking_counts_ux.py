"""`track --max-frames 0` / `-3` tracked nothing or all-but-three frames instead of refusing (exit 2).

Every frame/pose count of the tracker verbs takes the one argparse type ``cli._common.count_arg``.
"""
import argparse

import pytest

from motionfusion.cli import main
from motionfusion.cli._common import count_arg


def _run(argv):
    try:
        return main(argv)
    except SystemExit as e:   # argparse reports a bad option value by exiting
        return e.code


TRACK = ["track", "seq.h5", "--posedb", "db.h5"]


@pytest.mark.parametrize("argv, opt", [
    (TRACK + ["--max-frames", "0"], "--max-frames"),
    (TRACK + ["--max-frames", "-3"], "--max-frames"),
    (TRACK + ["--max-frames", "2.5"], "--max-frames"),
    (TRACK + ["--preview-frames", "0"], "--preview-frames"),
    (TRACK + ["--preview-frames", "-1"], "--preview-frames"),
    (["extrema", "frames.u16", "--max-frames", "0"], "--max-frames"),
    (["extrema", "frames.u16", "--max-frames", "-1"], "--max-frames"),
    (["posedb", "build", "clips.csv", "--max-poses", "0"], "--max-poses"),
    (["render", "clip.amc", "--max-frames", "0"], "--max-frames"),
])
def test_counts_below_one_exit_2_naming_the_option(tmp_path, capsys, argv, opt):
    out = tmp_path / "o.h5"
    assert _run(argv + ["-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{opt}: expected a whole number ≥ 1" in err and "Traceback" not in err and not out.exists()


def test_count_arg_accepts_positive_whole_numbers_only():
    assert count_arg("1") == 1 and count_arg(" 42 ") == 42
    for bad in ("0", "-7", "3.0", "", "many"):
        with pytest.raises(argparse.ArgumentTypeError, match="whole number ≥ 1"):
            count_arg(bad)
