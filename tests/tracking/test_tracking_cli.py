"""The tracker's verbs end to end on small inputs: render → posedb build → track → evaluate-tracking."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import HAVE_SHARED, SHARED
from motionfusion.cli import main
from motionfusion.datasets import bundled


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("trk")
    amc = bundled("hdm05", "amc")
    rows = ["file,actor,asf"]
    for actor in ("bd", "bk"):
        for cls in ("rotateArmsBothBackward1Reps", "grabHighR", "squat1Reps"):
            for p in sorted(amc.glob(f"HDM_{actor}_{cls}_*.amc.gz")):
                rows.append(f"{p},{actor},{bundled('hdm05', 'asf', f'HDM_{actor}.asf.gz')}")
    (d / "clips.csv").write_text("\n".join(rows) + "\n")
    clip = sorted(amc.glob("HDM_mm_rotateArmsBothBackward1Reps_*.amc.gz"))[0]
    assert main(["render", str(clip), "--asf", str(bundled("hdm05", "asf", "HDM_mm.asf.gz")), "--camera",
                 "kinect1-320", "--max-frames", "100", "-o", str(d / "seq.h5")]) == 0
    assert main(["posedb", "build", str(d / "clips.csv"), "-o", str(d / "db.h5")]) == 0
    assert main(["track", str(d / "seq.h5"), "--posedb", str(d / "db.h5"), "-o", str(d / "track.h5"),
                 "--preview", str(d / "p.gif"), "--preview-frames", "5"]) == 0
    return d


def test_evaluate_tracking_json(files, capsys):
    capsys.readouterr()
    assert main(["evaluate-tracking", str(files / "track.h5"), "--truth", str(files / "seq.h5"), "--format", "json",
                 "--plot", str(files / "eval")]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("joint_error_mm", "per_joint_mm", "surface_error_q97_mm", "frames", "failed_frames"):
        assert k in out
    assert out["frames"] == 25 and out["failed_frames"] == 0
    assert 0 < out["joint_error_mm"] < 100 and 0 < out["surface_error_q97_mm"] < 150
    assert len(out["per_joint_mm"]) == 20
    assert (files / "eval" / "errors_over_time.png").stat().st_size > 1000
    assert (files / "p.gif").stat().st_size > 1000


def test_track_refuses_a_database_of_another_body(files):
    assert main(["track", str(files / "seq.h5"), "--posedb", str(files / "db.h5"), "--shape", "2", "-o",
                 str(files / "t2.h5")]) == 2


def test_calibrate_tracker_writes_a_calibration(files, capsys):
    from motionfusion.sensors.calibration import Calibration

    capsys.readouterr()
    # the recording's /motion group is the truth on the tracker's clock and frame (the accuracy of the
    # estimate itself is tested on known offsets in tests/evaluation/test_tracking_eval.py; a wrist
    # circling at constant speed carries little timing information)
    assert main(["calibrate-tracker", str(files / "track.h5"), str(files / "seq.h5"), "--joint", "lwrist",
                 "--max-lag", "0.3", "--format", "json", "-o", str(files / "cal.json")]) == 0
    rows = {r["field"]: r["value"] for r in json.loads(capsys.readouterr().out)}
    c = Calibration.read(files / "cal.json")
    assert c.offset_s == pytest.approx(rows["offset_s"], abs=1e-4) and abs(c.offset_s) <= 0.3
    assert rows["rms_mm"] < 100 and c.meta["pairs"] >= 15


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data (Skeltrack Kinect frames) not present")
def test_extrema_on_real_kinect_frames_and_an_empty_frame(tmp_path, capsys):
    f = SHARED / "depth_kinect_skeltrack" / "depth-1028894671.u16"
    capsys.readouterr()
    assert main(["extrema", str(f), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    labels = {e["label"] for e in out[0]["extrema"]}
    assert {"head", "lhand", "rhand"} <= labels
    e = out[0]["extrema"][0]
    assert set(e) >= {"label", "u", "v", "xyz"} and len(e["xyz"]) == 3
    empty = tmp_path / "empty.u16"
    np.zeros((480, 640), "<u2").tofile(empty)
    assert main(["extrema", str(empty), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out[0]["extrema"] == [] and out[0]["person"] is False
