"""The command line: each verb on real files, and user errors as one message with exit status 2."""
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from motionfusion.cli import main
from motionfusion.datasets import bundled

AMC = str(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))
ASF = str(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
C3D = str(bundled("hdm05", "HDM_dg_06-03_03_120.c3d"))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info_for_every_kind(capsys, tmp_path):
    code, out, _ = run(capsys, "info", AMC, "--format", "json")  # ASF found next to the clip
    assert code == 0
    d = json.loads(out)[0]
    assert d["frames"] == 161 and d["rate_hz"] == 120 and d["bones"] == 31 and d["duration_s"] == pytest.approx(1.342)
    code, out, _ = run(capsys, "info", C3D, "--format", "json")
    d = json.loads(out)[0]
    assert d["kind"] == "markers" and d["markers"] == 44 and d["frames"] == 202 and "LKNE" in d["labels"]
    code, out, _ = run(capsys, "info", ASF)
    assert code == 0 and "skeleton" in out and "56.444 mm per unit" in out
    h5 = tmp_path / "s.h5"
    assert run(capsys, "simulate-imu", AMC, "--sensors", "thesis-ch6", "-o", h5)[0] == 0
    code, out, _ = run(capsys, "info", h5, "--format", "json")
    d = json.loads(out)[0]
    assert d["sensors"].split() == ["trunk", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]
    assert d["samples"] == 161 and "acc" in d["fields"]


def test_convert_roundtrip_and_no_overwrite(capsys, tmp_path):
    bvh = tmp_path / "k.bvh"
    assert run(capsys, "convert", AMC, bvh, "--asf", ASF)[0] == 0
    amc = tmp_path / "k.amc"
    code, _, err = run(capsys, "convert", bvh, amc)
    assert code == 2 and "--target-asf" in err
    assert run(capsys, "convert", bvh, amc, "--target-asf", ASF)[0] == 0
    from motionfusion.io.formats import load_motion

    a, b = load_motion(AMC), load_motion(amc, asf=ASF)
    assert np.abs(a.joint_positions() - b.joint_positions()).max() < 1e-4
    before = bvh.read_bytes()
    code, _, err = run(capsys, "convert", AMC, bvh)
    assert code == 2 and "output exists" in err and "--force" in err
    assert bvh.read_bytes() == before
    assert run(capsys, "convert", AMC, bvh, "--force")[0] == 0


def test_simulate_imu_writes_h5_and_plot(capsys, tmp_path):
    out, png = tmp_path / "imu.h5", tmp_path / "imu.png"
    code, table, _ = run(capsys, "simulate-imu", AMC, "--asf", ASF, "--sensors", "thesis-ch4", "-o", out,
                         "--plot", png, "--smooth-hz", "10", "--noise", "1", "--format", "csv")
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = table.strip().splitlines()
    assert lines[0].startswith("sensor,bone") and len(lines) == 8
    with h5py.File(out) as f:
        assert f["imu/acc"].shape == (161, 7, 3) and "noise" in f["imu"].attrs["meta"]
        assert "motion" in f


@pytest.mark.parametrize("argv, needle", [
    (["info", "nope.amc"], "nope.amc: no such file"),
    (["info", __file__], "unknown file type '.py'"),
    (["simulate-imu", AMC, "--sensors", "thesis-ch9", "-o", "x.h5"], "unknown sensor layout 'thesis-ch9'"),
    (["convert", AMC, "out.xyz"], "unknown output format '.xyz'"),
])
def test_user_errors_exit_2_with_one_message(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_amc_without_skeleton_and_truncated_file(capsys, tmp_path):
    import gzip

    text = gzip.open(AMC, "rt", errors="replace").read().splitlines()
    p = tmp_path / "lonely.amc"
    p.write_text("\n".join(text[:100]) + "\n")
    code, _, err = run(capsys, "info", p)
    assert code == 2 and "--asf" in err
    code, _, err = run(capsys, "info", p, "--asf", ASF)
    assert code == 2 and "lonely.amc" in err and "truncated" in err


def test_console_script_has_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "motionfusion.cli", "info", str(tmp_path / "missing.bvh")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "missing.bvh" in r.stderr


def test_demo_runs_and_respects_foreign_folders(capsys, tmp_path):
    code, out, err = run(capsys, "demo", "--out", tmp_path / "d", "--format", "json")
    assert code == 0
    d = json.loads(out)
    checks = {c["check"]: c["value"] for c in d["checks on real data"]}
    assert 40 < checks["FK joint - C3D marker ltibia-LANK"] < 70
    assert (tmp_path / "d" / "kick_imu.png").is_file()
    rec = next(v for k, v in d.items() if k.startswith("reconstruction"))
    err = {r["sensors / features"]: r["joint error cm"] for r in rec}
    # held-out actor, noisy sensors: 6 IMUs well below the mean pose, the accelerometers below it too
    assert err["6 IMUs (DIP/TransPose/PIP layout)"] < 0.7 * err["mean pose (baseline)"]
    assert max(v for k, v in err.items() if k.startswith("4 acc")) < err["mean pose (baseline)"]
    assert (tmp_path / "d" / "reconstruction_6imu_kick.gif").stat().st_size > 10_000
    assert run(capsys, "demo", "--out", tmp_path / "d")[0] == 0  # re-running replaces its own files
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    code, _, err = run(capsys, "demo", "--out", tmp_path / "mine")
    assert code == 2 and "did not write" in err
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"


from conftest import SHARED, needs_shared  # noqa: E402


@needs_shared
def test_orient_and_evaluate_orientation(capsys, tmp_path):
    trial = SHARED / "imu_broad" / "02_undisturbed_slow_rotation_B.hdf5"
    code, out, _ = run(capsys, "info", trial, "--format", "json")
    assert code == 0 and json.loads(out)[0]["samples"] == 53240
    q = tmp_path / "q.h5"
    code, out, _ = run(capsys, "orient", trial, "--method", "ours", "-o", q, "--format", "json")
    assert code == 0 and json.loads(out)[0]["frame"] == "ENU"
    with h5py.File(q) as f:
        assert f["imu/q"].shape == (53240, 1, 4) and f["imu"].attrs["frame"] == "ENU"
    code, out, _ = run(capsys, "evaluate-orientation", trial, "--methods", "ours,vqf", "--out", tmp_path / "fig",
                       "--format", "json")
    rows = {r["method"]: r for r in json.loads(out)}
    assert code == 0 and rows["ours"]["total_rmse_deg"] < rows["madgwick_ref"]["total_rmse_deg"]
    assert (tmp_path / "fig" / "02_undisturbed_slow_rotation_B_orientation_error.png").is_file()
    code, _, err = run(capsys, "evaluate-orientation", trial, "--methods", "kalman9000")
    assert code == 2 and "kalman9000" in err


@needs_shared
def test_body_worn_imu_file_as_retrieval_query(capsys, tmp_path):
    from motionfusion.retrieval.database import build_database, read_clip_list

    db = tmp_path / "db.h5"
    build_database(read_clip_list(bundled("hdm05", "clips.csv"), "hdm05_class")[:6], db, "hdm05_class",
                   progress=False)
    q = tmp_path / "qmt.h5"
    assert run(capsys, "orient", SHARED / "imu_fullbody_qmt" / "full_body_example_data.mat", "-o", q)[0] == 0
    code, out, err = run(capsys, "retrieve", db, q, "--top", "2", "--format", "json", "--start", "10", "--end", "12")
    assert code == 0 and "forearm_left" in err and len(json.loads(out)) == 2
    code, _, err = run(capsys, "retrieve", db, q, "--start", "90", "--end", "120")
    assert code == 2 and "outside" in err


def test_simulate_imu_from_c3d_markers(capsys, tmp_path):
    out = tmp_path / "m.h5"
    code, _, err = run(capsys, "simulate-imu", C3D, "-o", out)
    assert code == 2 and "--markers hdm05-ch3" in err
    code, table, _ = run(capsys, "simulate-imu", C3D, "--markers", "hdm05-ch3", "-o", out, "--format", "json")
    assert code == 0
    rows = {r["sensor"]: r for r in json.loads(table)}
    assert set(rows) == {"hip", "forearm_l", "forearm_r", "shank_l", "shank_r"}
    assert 9.0 < rows["hip"]["mean_|acc|_m/s2"] < 13.0  # running: gravity plus the stride's accelerations
    bad = tmp_path / "g.json"
    bad.write_text(json.dumps({"wrist": ["LWRA", "LWRB", "LNOPE"]}))
    code, _, err = run(capsys, "simulate-imu", C3D, "--markers", bad, "-o", tmp_path / "x.h5")
    assert code == 2 and "LNOPE" in err
