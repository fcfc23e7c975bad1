"""kb build → reconstruct → evaluate-motion through the command line (bundled HDM05 excerpts)."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from motionfusion.cli import main
from motionfusion.datasets import bundled

from conftest import SHARED, needs_shared


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    rows = [r for r in csv.DictReader(open(bundled("hdm05", "clips.csv"))) if r["actor"] in ("dg", "mm")]
    base = bundled("hdm05", "clips.csv").parent
    with open(d / "clips.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["file", "asf", "actor", "label"])
        w.writeheader()
        for r in rows:
            w.writerow({"file": str(base / r["file"]), "asf": str(base / r["asf"]), "actor": r["actor"],
                        "label": r["hdm05_class"]})
    assert main(["kb", "build", str(d / "clips.csv"), "--actor-column", "actor", "--layouts", "tautges2011",
                 "--kb-rate", "30", "-o", str(d / "kb.h5")]) == 0
    amc = bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    assert main(["simulate-imu", str(amc), "--asf", str(asf), "--sensors", "tautges2011", "--smooth-hz", "10",
                 "--noise", "1", "-o", str(d / "imu.h5")]) == 0
    return d, amc, asf


def test_reconstruct_and_evaluate(files, capsys):
    d, amc, asf = files
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "--features", "ghat",
                 "--skeleton", str(amc), "--asf", str(asf), "-o", str(d / "rec.bvh"), "--format", "json"]) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["lookahead_frames"] == 0 and row["frames"] > 10 and row["fps"] > 0
    assert main(["evaluate-motion", str(d / "rec.bvh"), "--truth", str(amc), "--asf", str(asf),
                 "--format", "json"]) == 0
    e = json.loads(capsys.readouterr().out)
    for k in ("joint_position_error_cm", "sip_error_deg", "angular_error_deg", "jitter_km_s3", "frames"):
        assert k in e and e[k] is not None and np.isfinite(e[k])
    assert 0 < e["joint_position_error_cm"] < 40  # a held-out actor: a body-sized error bound, not a copy


def test_user_errors_exit_2(files, capsys):
    d, amc, asf = files
    # the 6-IMU layout is not in this knowledge base
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "--sensors", "dip6",
                 "-o", str(d / "x.bvh")]) == 2
    # markers without a map
    assert main(["evaluate-motion", str(amc), "--asf", str(asf), "--truth", str(d / "m.c3d")]) == 2
    # an existing output is not overwritten
    (d / "exists.bvh").write_text("x")
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "-o", str(d / "exists.bvh")]) == 2
    assert "exists" in capsys.readouterr().err


@needs_shared
def test_real_bids_recording_against_its_markers(files, capsys, tmp_path):
    """The Kiel sample end to end: BIDS accelerometers (g, duplicated groups) → reconstruction →
    errors against the BIDS markers through a joint map (a smoke test of the real-data path)."""
    kiel = SHARED / "bids_motion_kiel_sample" / "sub-pp003_task-obstacleHigh_tracksys-"
    d, amc, asf = files
    assert main(["reconstruct", str(kiel) + "imu_motion.tsv", "--db", str(d / "kb.h5"), "--features", "a",
                 "-o", str(tmp_path / "kiel.h5")]) == 0
    err = capsys.readouterr().err
    assert "evidently in 'g'" in err and "repeat other groups" in err
    (tmp_path / "map.json").write_text(json.dumps({"shank_l:tip": "lAnk", "shank_r:tip": "rAnk",
                                                   "forearm_l": "lElbl", "forearm_r": "rElbl"}))
    assert main(["evaluate-motion", str(tmp_path / "kiel.h5"), "--truth", str(kiel) + "omc_motion.tsv",
                 "--marker-map", str(tmp_path / "map.json"), "--format", "json"]) == 0
    e = json.loads(capsys.readouterr().out)
    assert e["joints"] == 4 and e["frames"] > 20 and 0 < e["marker_error_cm"] < 50
