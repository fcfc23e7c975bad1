"""New-user review of kb build / reconstruct / evaluate-motion (issue #13): each user mistake is exit 2
with one line naming the file or option, nothing is overwritten, the results say what a user needs.

Reuses the small knowledge base and IMU stream of ``test_reconstruction_cli`` (bundled HDM05 excerpt).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from motionfusion.cli import main

from test_reconstruction_cli import files  # noqa: F401  (module fixture: kb.h5, imu.h5, truth)


def _one_line_error(capsys, *words):
    """The run printed exactly one error line (no traceback) containing every word."""
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------------- kb build
@pytest.mark.parametrize("opts, words", [
    (["--layouts", ""], ["--layouts", "none"]),
    (["--layouts", "tautges2011,dip7"], ["--layouts", "dip7", "dip6"]),
    (["--kb-rate", "0"], ["--kb-rate", "> 0"]),
    (["--kb-rate", "nan"], ["--kb-rate"]),
    (["--smooth-hz", "-1"], ["--smooth-hz"]),
])
def test_kb_build_bad_options_name_the_option(files, capsys, opts, words):
    d, amc, asf = files
    out = d / "kb_bad.h5"
    assert main(["kb", "build", str(d / "clips.csv"), *opts, "-o", str(out)]) == 2
    line = _one_line_error(capsys, *words)
    assert line.startswith("motionfusion kb build:")  # the full verb, not "kb"
    assert not out.exists()


def test_kb_build_refuses_a_non_hdf5_output_name(files, capsys):
    d, amc, asf = files
    assert main(["kb", "build", str(d / "clips.csv"), "-o", str(d / "kb.csv")]) == 2
    _one_line_error(capsys, "kb.csv", ".h5")
    assert not (d / "kb.csv").exists()


def test_kb_build_from_one_short_clip_warns(files, capsys, tmp_path):
    """A 12-frame clip (0.1 s) builds, but the user is told the knowledge base can only repeat it."""
    from motionfusion.io.formats import load_motion, save_motion

    d, amc, asf = files
    m = load_motion(amc, asf=asf)
    save_motion(tmp_path / "short.h5", m[:12])
    assert main(["kb", "build", str(tmp_path / "short.h5"), "--layouts", "tautges2011", "--format", "json",
                 "-o", str(tmp_path / "kb.h5")]) == 0
    cap = capsys.readouterr()
    row = json.loads(cap.out)[0]
    assert row["frames"] == 6 and row["clips"] == 1 and row["rate_hz"] == 60  # 12 frames at 120 Hz → 6 at 60
    assert "only 0.10 s of motion" in cap.err and "shorter than the feature window" in cap.err
