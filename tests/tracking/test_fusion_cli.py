"""``track --imu``: the fusion path of the track verb (IMU from the recording, filter, calibration)."""
import argparse

import h5py
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.cli import main
from motionfusion.cli._common import UserError
from motionfusion.cli._fusion import run_track_fused
from motionfusion.datasets import bundled, bundled_clips
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.io.depth import read_depth
from motionfusion.tracking.fusion import add_fusion_args
from motionfusion.tracking.io import read_track
from motionfusion.tracking.posedb import build_posedb


def _parser():
    ap = argparse.ArgumentParser()
    ap.add_argument("sequence")
    ap.add_argument("--posedb")
    ap.add_argument("-o", "--output")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--preview", default=None)
    ap.add_argument("--rrd", default=None)
    ap.add_argument("--preview-frames", type=int, default=50)
    ap.add_argument("--format", default="json")
    add_fusion_args(ap)
    return ap


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("fusion_cli")
    seq = d / "seq.h5"
    amc = bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    assert main(["render", str(amc), "--asf", str(asf), "--camera", "kinect1-320", "--imu", "thesis-ch6",
                 "--max-frames", "48", "-o", str(seq)]) == 0
    body = load()
    clips = [read_amc(r["path"], read_asf(r["asf_path"])) for r in bundled_clips()
             if r["hdm05_class"] == "kickLFront1Reps" and r["actor"] != "bd"]
    return d, seq, body, build_posedb(clips, body, None, rate=15.0)


def test_track_with_the_recordings_imus(recording, capsys):
    d, seq, body, db = recording
    a = _parser().parse_args([str(seq), "--posedb", "db.h5", "-o", str(d / "track.h5"), "--imu", "--imu-still",
                              "0.25", "--fusion", "both", "--preview", str(d / "track.gif")])
    assert run_track_fused(a, read_depth(str(seq)), body, None, db) == 0
    res = read_track(d / "track.h5")
    assert res.mode == "fusion-hybrid+orientation"
    assert len(res.meta["fusion"]["lookup"]) == res.n_frames == 12
    cal = res.meta["imu_calibration"]
    # the render's IMU earth frame is the world (North = +y); the estimate carries the error of the
    # pose tracked in frame 0 and of a filter that has run for 0.25 s only
    assert abs(cal["meta"]["yaw_deg"]) < 15.0
    with h5py.File(seq) as f:
        truth = f["depth/truth/joints"][()]
    idx = [body.bone_index(n) for n in ("thorax", "head", "lradius", "rradius", "ltibia", "rtibia")]
    err = np.linalg.norm(res.joints[:, idx] - truth[:, idx], axis=-1)
    assert np.nanmean(err) < 0.08
    from PIL import Image

    with Image.open(d / "track.gif") as im:  # depth | model, 12 frames
        assert im.n_frames == 12 and im.size == (640, 240)
    out = capsys.readouterr().out
    assert '"lookup_inertial"' in out or "lookup_inertial" in out


def test_a_recording_without_imus_is_a_user_error(recording, tmp_path):
    d, seq, body, db = recording
    plain = tmp_path / "plain.h5"
    amc = bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")
    asf = bundled("hdm05", "asf", "HDM_bd.asf.gz")
    assert main(["render", str(amc), "--asf", str(asf), "--camera", "kinect1-320", "--max-frames", "8",
                 "-o", str(plain)]) == 0
    a = _parser().parse_args([str(plain), "--posedb", "db.h5", "-o", str(tmp_path / "t.h5"), "--imu"])
    with pytest.raises(UserError, match="no IMU data"):
        run_track_fused(a, read_depth(str(plain)), body, None, db)


def test_the_track_verb_hands_over_to_the_fusion(recording, tmp_path, capsys):
    from motionfusion.tracking.posedb import write_posedb

    d, seq, body, db = recording
    write_posedb(tmp_path / "db.h5", db)
    out = tmp_path / "t.h5"
    assert main(["track", str(seq), "--posedb", str(tmp_path / "db.h5"), "--imu", "--imu-still", "0.25",
                 "--fusion", "select", "-o", str(out), "--format", "csv"]) == 0
    assert read_track(out).mode == "fusion-hybrid"
    assert "lookup_inertial" in capsys.readouterr().out
