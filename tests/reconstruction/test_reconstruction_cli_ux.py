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


# ------------------------------------------------------------------------- damaged knowledge bases
def _damage(src, dst, how):
    import shutil

    import h5py

    shutil.copy(src, dst)
    if how == "empty":
        dst.write_bytes(b"")
    elif how == "truncated":
        dst.write_bytes(src.read_bytes()[: src.stat().st_size // 3])
    elif how == "corrupt":  # zeros over the compressed feature chunks: h5py's decompression fails on read
        with h5py.File(dst, "r") as f:
            ds = f["knowledge_base/features/tautges2011/a"]
            off = ds.id.get_chunk_info(0).byte_offset
        with open(dst, "r+b") as fh:
            fh.seek(off)
            fh.write(b"\0" * 64)
    elif how == "short features":
        with h5py.File(dst, "r+") as f:
            g = f["knowledge_base/features/tautges2011"]
            a = g["a"][()]
            del g["a"]
            g["a"] = a[:10]
    elif how == "bad json":
        with h5py.File(dst, "r+") as f:
            f["knowledge_base/features/tautges2011"].attrs["sensors"] = "wrist_l, wrist_r"


@pytest.mark.parametrize("how, words", [
    ("empty", ["not an HDF5 file"]), ("truncated", ["not an HDF5 file"]),
    ("corrupt", ["cannot be read", "kb build"]), ("short features", ["features/tautges2011/a", "shape"]),
    ("bad json", ["not JSON"]),
])
def test_damaged_knowledge_base_is_exit_2(files, capsys, tmp_path, how, words):
    d, amc, asf = files
    bad = tmp_path / "kb_damaged.h5"
    _damage(d / "kb.h5", bad, how)
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(bad), "-o", str(tmp_path / "rec.bvh")]) == 2
    _one_line_error(capsys, "kb_damaged.h5", *words)
    assert not (tmp_path / "rec.bvh").exists()
