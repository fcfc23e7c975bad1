"""New-user review of kb build / reconstruct / evaluate-motion (issue #13): each user mistake is exit 2
with one line naming the file or option, nothing is overwritten, the results say what a user needs.

Reuses the small knowledge base and IMU stream of ``test_reconstruction_cli`` (bundled HDM05 excerpt).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from motionfusion.cli import main

from conftest import SHARED, needs_shared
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
    assert "reading clips" in cap.err and "knowledge base:" in cap.err  # both stages show progress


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


# ------------------------------------------------------------------------------------ reconstruct
def _stream_variant(files, tmp_path, name, change):
    """The fixture's IMU stream with one change (a function of the stream returning fields to replace)."""
    from dataclasses import replace

    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    s = load_imu(d / "imu.h5")
    out = tmp_path / name
    save_imu(out, replace(s, **change(s)))
    return out


def _reconstruct(files, imu, out, *extra):
    d, _, _ = files
    return main(["reconstruct", str(imu), "--db", str(d / "kb.h5"), "-o", str(out), *extra])


@pytest.mark.parametrize("text, words", [
    ('{"wrist_l": "LW",}', ["map.json:1", "not JSON", "--sensor-map"]),
    ('["LW", "RW"]', ["map.json", "JSON object"]),
    ('{"wrist_left": "LW", "wrist_r": "RW", "ankle_l": "LA", "ankle_r": "RA"}', ["'wrist_left'", "tautges2011",
                                                                                 "wrist_l"]),
    ('{"wrist_l": "LA", "wrist_r": "RW", "ankle_l": "LA", "ankle_r": "RA"}', ["renamed.h5", "'LA'", "two places"]),
    (None, ["--sensor-map", "no such file"]),
])
def test_bad_sensor_map_is_one_line(files, capsys, tmp_path, text, words):
    imu = _stream_variant(files, tmp_path, "renamed.h5", lambda s: {"names": ["LW", "RW", "LA", "RA"]})
    if text is not None:
        (tmp_path / "map.json").write_text(text)
    assert _reconstruct(files, imu, tmp_path / "rec.bvh", "--sensor-map", str(tmp_path / "map.json")) == 2
    _one_line_error(capsys, *words)


def test_sensor_map_renames_and_the_table_says_who_is_who(files, capsys, tmp_path):
    imu = _stream_variant(files, tmp_path, "renamed.h5", lambda s: {"names": ["LW", "RW", "LA", "RA"]})
    # without a map: the file is named, and the way out
    assert _reconstruct(files, imu, tmp_path / "rec.bvh") == 2
    _one_line_error(capsys, "renamed.h5", "'wrist_l'", "--sensor-map")
    (tmp_path / "map.json").write_text(json.dumps({"wrist_l": "LW", "wrist_r": "RW", "ankle_l": "LA", "ankle_r": "RA"}))
    assert _reconstruct(files, imu, tmp_path / "rec.bvh", "--sensor-map", str(tmp_path / "map.json"),
                        "--format", "json") == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert row["sensors"] == "wrist_l=LW,wrist_r=RW,ankle_l=LA,ankle_r=RA"
    assert row["input_rate_hz"] == 120 and row["rate_hz"] == 30  # the fixture's KB runs at 30 Hz
    assert row["frames"] == int(round(row["input_samples"] * 30 / 120)) or \
        abs(row["frames"] - row["input_samples"] / 4) <= 1
    assert row["duration_s"] == pytest.approx(row["frames"] / 30, abs=1e-3) and row["units"].startswith("SI")
    assert row["kb_frames"] > 100 and row["held_samples"] == 0


def test_stream_lacking_a_layout_sensor(files, capsys, tmp_path):
    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    save_imu(tmp_path / "three.h5", load_imu(d / "imu.h5").select(["wrist_l", "ankle_l", "ankle_r"]))
    assert _reconstruct(files, tmp_path / "three.h5", tmp_path / "rec.bvh") == 2
    _one_line_error(capsys, "three.h5", "'wrist_r'", "--sensor-map")


def _nan_rows(rows, sensor=None):
    def change(s):
        a = s.acc.copy()
        a[rows, slice(None) if sensor is None else sensor] = np.nan
        return {"acc": a}
    return change


def test_nan_at_the_start_is_held_back_and_gaps_are_counted(files, capsys, tmp_path):
    d, _, _ = files
    n = 0
    for name, change in (("start.h5", _nan_rows(slice(0, 12))), ("gap.h5", _nan_rows(slice(40, 80)))):
        imu = _stream_variant(files, tmp_path, name, change)
        assert _reconstruct(files, imu, tmp_path / f"{name}.bvh", "--format", "json") == 0
        cap = capsys.readouterr()
        row = json.loads(cap.out)[0]
        assert row["frames"] == pytest.approx(row["input_samples"] / 4, abs=1)  # no sample dropped
        if name == "start.h5":
            assert "held back to the start" in cap.err and row["held_samples"] == 0
        else:  # 40 samples at 120 Hz = 10 at 30 Hz (± the resampling's edge)
            assert "repeats the previous pose" in cap.err and 9 <= row["held_samples"] <= 12
        n += 1
    assert n == 2


def test_a_dead_sensor_is_named(files, capsys, tmp_path):
    imu = _stream_variant(files, tmp_path, "dead.h5", _nan_rows(slice(None), sensor=1))
    assert _reconstruct(files, imu, tmp_path / "rec.bvh") == 2
    _one_line_error(capsys, "dead.h5", "'wrist_r'", "all NaN")


@pytest.mark.parametrize("extra, words", [
    (["--orient", "foo"], ["--orient", "'foo'", "vqf"]),
    (["--k", "0"], ["--k"]),
    (["--features", "orientation"], ["--features orientation", "tautges2011", "dip6"]),
])
def test_bad_reconstruct_options(files, capsys, tmp_path, extra, words):
    d, _, _ = files
    try:
        rc = _reconstruct(files, d / "imu.h5", tmp_path / "rec.bvh", *extra)
    except SystemExit as e:  # argparse's own check of a count option (a process exits with it)
        rc = e.code
    assert rc == 2
    _one_line_error(capsys, *words)
    assert not (tmp_path / "rec.bvh").exists()


def test_outputs_checked_before_the_work(files, capsys, tmp_path):
    d, _, _ = files
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.txt") == 2
    _one_line_error(capsys, "rec.txt", ".bvh")
    # AMC output writes its ASF beside it: an existing ASF is not overwritten either
    (tmp_path / "rec.asf").write_text("mine")
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.amc") == 2
    _one_line_error(capsys, "rec.asf", "exists")
    assert (tmp_path / "rec.asf").read_text() == "mine" and not (tmp_path / "rec.amc").exists()


# -------------------------------------------------------------------------------- evaluate-motion
@pytest.fixture(scope="module")
def rec(files):
    d, _, _ = files
    out = d / "ux_rec.h5"
    if not out.exists():
        assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "-o", str(out)]) == 0
    return out


def test_truth_of_another_length_warns_and_durations_are_reported(files, rec, capsys, tmp_path):
    from motionfusion.io.formats import load_motion, save_motion

    d, amc, asf = files
    truth = load_motion(amc, asf=asf)
    half = truth[: truth.n_frames // 2]
    save_motion(tmp_path / "half.h5", half)
    assert main(["evaluate-motion", str(rec), "--truth", str(amc), "--asf", str(asf), "--format", "json"]) == 0
    cap = capsys.readouterr()
    e = json.loads(cap.out)
    assert e["truth_s"] == pytest.approx(truth.n_frames / truth.rate, abs=1e-3)
    assert abs(e["motion_s"] - e["truth_s"]) < 0.05 and "lasts" not in cap.err  # the same clip: no warning
    assert main(["evaluate-motion", str(rec), "--truth", str(tmp_path / "half.h5"), "--format", "json"]) == 0
    cap = capsys.readouterr()
    e2 = json.loads(cap.out)
    assert "only the first" in cap.err and "half.h5" in cap.err
    assert e2["truth_s"] == pytest.approx(half.n_frames / half.rate, abs=1e-3) and e2["frames"] < e["frames"]


@pytest.mark.parametrize("opts, words", [
    (["--marker-map", "m.json"], ["--marker-map", "marker truth"]),
    (["--time-offset", "0.5"], ["--time-offset", "marker truth"]),
    (["--units", "POS=mm"], ["--units"]),
    (["--rate", "0"], ["--rate", "> 0"]),
])
def test_marker_only_options_on_motion_truth_are_refused(files, rec, capsys, opts, words):
    d, amc, asf = files
    assert main(["evaluate-motion", str(rec), "--truth", str(amc), "--asf", str(asf), *opts]) == 2
    _one_line_error(capsys, *words)


@pytest.mark.parametrize("text, words", [
    ('{"shank_l:tip": "LANK",', ["map.json:1", "not JSON"]),
    ('["LANK"]', ["map.json", "JSON object"]),
    ('{}', ["map.json", "non-empty"]),
    ('{"shank_l:tip": 5}', ["map.json", "'shank_l:tip'", "marker label"]),
    (None, ["--marker-map", "no such file"]),
])
def test_bad_marker_map_is_one_line_before_reading_markers(files, rec, capsys, tmp_path, text, words):
    if text is not None:
        (tmp_path / "map.json").write_text(text)
    # the marker file does not even exist: the map is checked first (before minutes of reading a long C3D)
    assert main(["evaluate-motion", str(rec), "--truth", str(tmp_path / "lab.c3d"),
                 "--marker-map", str(tmp_path / "map.json")]) == 2
    _one_line_error(capsys, *words)


# ------------------------------------------------------------------------------- real mountings
def test_mounting_estimate_turns_strapped_on_sensors_back(files, capsys, tmp_path):
    """Sensors strapped on turned by 90° about their X axis (readings rotated, orientations dropped
    as in a raw recording) on a clip of the knowledge base itself: there the true mounting makes
    the samples coincide with the knowledge base's, so --mounting estimate must find 90° to the
    twist search's 5° step (+ the gravity-direction fit); a stream that is not simulated gets a
    note pointing at the option."""
    import csv
    import re
    from dataclasses import replace

    from motionfusion import rotations as rot
    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    row = next(csv.DictReader(open(d / "clips.csv")))
    assert main(["simulate-imu", row["file"], "--asf", row["asf"], "--sensors", "tautges2011",
                 "-o", str(tmp_path / "own.h5")]) == 0
    s = load_imu(tmp_path / "own.h5")
    turn = rot.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    save_imu(tmp_path / "strapped.h5", replace(s, acc=rot.rotate(turn, s.acc), gyr=rot.rotate(turn, s.gyr), q=None,
                                               mag=None, meta={k: v for k, v in s.meta.items() if k != "simulated"}))
    capsys.readouterr()
    imu = tmp_path / "strapped.h5"
    assert _reconstruct(files, imu, tmp_path / "as_is.bvh") == 0
    assert "--mounting estimate" in capsys.readouterr().err
    assert _reconstruct(files, imu, tmp_path / "aligned.bvh", "--mounting", "estimate", "--format", "json") == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)[0]["mounting"] == "estimate"
    angles = np.array([float(x) for x in re.findall(r"(?:wrist|ankle)_[lr] ([0-9.]+)", cap.err)])
    # the gravity step turns the clip's mean specific-force direction onto the knowledge base's
    # mean over *all* its clips: their angle is the error that step leaves; the twist search
    # adds at most half its 5° step (and the 0.1° rounding of the log)
    from motionfusion.features.inertial import C_A
    from motionfusion.reconstruction.knowledge import KnowledgeBase

    kb = KnowledgeBase.load(d / "kb.h5")
    g_kb = (kb.features["tautges2011"]["a"].reshape(kb.n_frames, 4, 3) * C_A).mean(0)
    g_clip = s.acc.mean(0)
    cos = np.sum(g_kb * g_clip, axis=1) / np.linalg.norm(g_kb, axis=1) / np.linalg.norm(g_clip, axis=1)
    bound = np.degrees(np.arccos(np.clip(cos, -1, 1))) + 2.5 + 0.1
    assert len(angles) == 4 and np.all(np.abs(angles - 90) <= bound), (angles, bound)


# ---------------------------------------------------------------------------- BIDS inputs, rates
def test_bids_motion_file_without_its_channels_file(files, capsys, tmp_path):
    (tmp_path / "sub-01_task-walk_tracksys-imu_motion.tsv").write_text("1.0\t0.0\t0.0\n")
    assert _reconstruct(files, tmp_path / "sub-01_task-walk_tracksys-imu_motion.tsv", tmp_path / "rec.bvh") == 2
    _one_line_error(capsys, "sub-01_task-walk_tracksys-imu_channels.tsv", "does not exist")


def test_units_for_channels_reconstruct_does_not_read(files, capsys, tmp_path):
    d, _, _ = files
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.bvh", "--units", "POS=mm") == 2
    _one_line_error(capsys, "--units", "POS")


def test_a_stream_slower_than_the_knowledge_base_warns(files, capsys, tmp_path):
    """The fixture's knowledge base runs at 30 Hz; a 20 Hz stream is upsampled (said), a 120 Hz one is not."""
    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    save_imu(tmp_path / "slow.h5", load_imu(d / "imu.h5").resample(20.0))
    assert _reconstruct(files, tmp_path / "slow.h5", tmp_path / "slow.bvh", "--format", "json") == 0
    cap = capsys.readouterr()
    row = json.loads(cap.out)[0]
    assert "upsampled" in cap.err and "--kb-rate 20" in cap.err
    assert row["input_rate_hz"] == 20 and row["rate_hz"] == 30
    assert _reconstruct(files, d / "imu.h5", tmp_path / "fast.bvh") == 0
    assert "upsampled" not in capsys.readouterr().err


@needs_shared
def test_knowledge_base_from_two_rigs_says_which_skeleton(files, capsys, tmp_path):
    """A Bandai BVH first, an HDM05 AMC second: the poses go onto the BVH rig, the user is told, and
    the retargeting's warning is a logged line after the progress bar (not a raw Python warning)."""
    d, amc, asf = files
    bvh = SHARED / "mocap_bandai_namco_1" / "data" / "dataset-1_bow_active_001.bvh"
    from motionfusion.io.formats import load_motion, save_motion

    save_motion(tmp_path / "hdm.h5", load_motion(amc, asf=asf))
    assert main(["kb", "build", str(bvh), str(tmp_path / "hdm.h5"), "--layouts", "tautges2011",
                 "-o", str(tmp_path / "kb.h5")]) == 0
    err = capsys.readouterr().err
    assert "stored on the skeleton of dataset-1_bow_active_001.bvh; 1 clip(s) on other rigs" in err
    assert "UserWarning" not in err and "warning: retarget by parts" in err


def test_kb_rate_other_than_60_says_what_the_window_spans(files, capsys, tmp_path):
    from motionfusion.io.formats import load_motion, save_motion

    d, amc, asf = files
    save_motion(tmp_path / "clip.h5", load_motion(amc, asf=asf))
    assert main(["kb", "build", str(tmp_path / "clip.h5"), "--layouts", "tautges2011", "--kb-rate", "120",
                 "-o", str(tmp_path / "kb120.h5")]) == 0
    assert "spans 0, 25, 50 ms at --kb-rate 120" in capsys.readouterr().err
    assert main(["kb", "build", str(tmp_path / "clip.h5"), "--layouts", "tautges2011",
                 "-o", str(tmp_path / "kb60.h5")]) == 0
    assert "chosen at 60 Hz" not in capsys.readouterr().err


def test_ctrl_c_during_a_long_stream_keeps_the_old_output(files, tmp_path):
    """A stream 30× the fixture's: progress is shown while it runs; SIGINT then exits 130, the
    existing output (overwritten with --force) stays as it was and no temporary file is left."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from dataclasses import replace

    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    s = load_imu(d / "imu.h5")
    kw = {f: np.concatenate([getattr(s, f)] * 30) for f in ("acc", "gyr", "mag", "q", "pos")
          if getattr(s, f) is not None}
    save_imu(tmp_path / "long.h5", replace(s, t=None, **kw))
    out = tmp_path / "rec.bvh"
    out.write_text("mine")
    p = subprocess.Popen([sys.executable, "-m", "motionfusion.cli", "reconstruct", str(tmp_path / "long.h5"),
                          "--db", str(d / "kb.h5"), "-o", str(out), "--force"],
                         stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    seen = b""
    t0 = time.time()
    while b"reconstruct:" not in seen and time.time() - t0 < 60:  # the progress bar has started
        chunk = p.stderr.read1(4096)
        if not chunk:
            break
        seen += chunk
    assert b"reconstruct:" in seen, seen
    p.send_signal(signal.SIGINT)
    rest = p.communicate(timeout=60)[1]
    assert p.returncode == 130, (seen + rest).decode()
    assert b"no output was replaced" in rest and b"Traceback" not in rest
    assert out.read_text() == "mine"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["long.h5", "rec.bvh"]


def test_single_results_print_as_field_value_listings(files, rec, capsys):
    d, amc, asf = files
    assert main(["evaluate-motion", str(rec), "--truth", str(amc), "--asf", str(asf)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["field", "value"]
    fields = {ln.split()[0]: ln.split()[1] for ln in lines[2:]}
    assert {"joint_position_error_cm", "frames", "motion_s", "truth_s", "rate_hz"} <= set(fields)
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "-o", str(d / "ux_table.bvh"),
                 "--force"]) == 0
    lines = capsys.readouterr().out.splitlines()
    fields = {ln.split()[0]: ln.split()[1] for ln in lines[2:]}
    assert fields["sensors"].startswith("wrist_l=wrist_l") and fields["mounting"] == "layout"


@needs_shared
def test_kiel_recording_reports_units_and_matching_and_unknown_markers(files, capsys, tmp_path):
    """The real BIDS recording: accelerometers declared m/s² but in g, no wrist sensors (forearms
    stand in), duplicated gyro/mag groups; the table says so, and a marker map naming a marker
    the lab did not use is one line naming it."""
    kiel = SHARED / "bids_motion_kiel_sample" / "sub-pp003_task-obstacleHigh_tracksys-"
    d, _, _ = files
    assert main(["reconstruct", str(kiel) + "imu_motion.tsv", "--db", str(d / "kb.h5"), "--mounting", "estimate",
                 "--format", "json", "-o", str(tmp_path / "kiel.h5")]) == 0
    cap = capsys.readouterr()
    row = json.loads(cap.out)[0]
    assert row["units"] == "ACC=g" and row["input_rate_hz"] == pytest.approx(199.875, abs=1e-3)
    assert row["sensors"] == "wrist_l=leftForeArm,wrist_r=rightForeArm,ankle_l=leftAnkle,ankle_r=rightAnkle"
    assert row["duration_s"] == pytest.approx(1.5, abs=0.05) and "estimated sensor mountings" in cap.err
    (tmp_path / "map.json").write_text(json.dumps({"shank_l:tip": "lAnk", "shank_r:tip": "rKnee"}))
    assert main(["evaluate-motion", str(tmp_path / "kiel.h5"), "--truth", str(kiel) + "omc_motion.tsv",
                 "--marker-map", str(tmp_path / "map.json")]) == 2
    _one_line_error(capsys, "'rKnee'", "omc_motion.tsv")


@pytest.mark.parametrize("inputs, opts, words", [
    (["{tmp}/takes/*.bvh"], [], ["takes/*.bvh", "no file matches"]),
    (["{amc}"], ["--actor-column", "actor"], ["--actor-column", "clip list"]),
])
def test_kb_build_inputs(files, capsys, tmp_path, inputs, opts, words):
    d, amc, asf = files
    items = [x.format(tmp=tmp_path, amc=amc) for x in inputs]
    assert main(["kb", "build", *items, *opts, "-o", str(tmp_path / "kb.h5")]) == 2
    _one_line_error(capsys, *words)


@pytest.mark.parametrize("opts, words", [
    (["--asf", "{asf}"], ["--asf", "--skeleton"]),
    (["--skeleton", "{tmp}/none.bvh"], ["--skeleton", "none.bvh", "no such file"]),
])
def test_output_skeleton_options(files, capsys, tmp_path, opts, words):
    d, amc, asf = files
    opts = [o.format(asf=asf, tmp=tmp_path) for o in opts]
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.bvh", *opts) == 2
    _one_line_error(capsys, *words)


def test_six_imus_on_a_four_sensor_layout_say_what_is_unused(files, capsys, tmp_path):
    """A thesis-ch6 stream (trunk, forearms, shanks, head) on the 4-sensor Tautges layout: forearms and
    shanks stand in for wrists and ankles (the table says so) and the unused sensors are named."""
    d, amc, asf = files
    assert main(["simulate-imu", str(amc), "--asf", str(asf), "--sensors", "thesis-ch6", "-o",
                 str(tmp_path / "six.h5")]) == 0
    capsys.readouterr()
    assert _reconstruct(files, tmp_path / "six.h5", tmp_path / "rec.bvh", "--format", "json") == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)[0]["sensors"] == "wrist_l=forearm_l,wrist_r=forearm_r,ankle_l=shank_l,ankle_r=shank_r"
    assert "uses 4 of the file's 6 sensors; not used: trunk, head" in cap.err


@pytest.mark.parametrize("key, words", [("shin_l:tip", ["'shin_l'", "body part", "shank_l"]),
                                        ("shank_l:middle", ["'shank_l:middle'", "NAME:tip"])])
def test_marker_map_keys_checked_against_the_motion(files, rec, capsys, tmp_path, key, words):
    (tmp_path / "map.json").write_text(json.dumps({key: "LANK"}))
    assert main(["evaluate-motion", str(rec), "--truth", str(tmp_path / "lab.c3d"),
                 "--marker-map", str(tmp_path / "map.json")]) == 2
    line = _one_line_error(capsys, "--marker-map", *words)
    assert "--bone-map" not in line  # evaluate-motion has no such option


def test_force_never_replaces_an_input(files, capsys, tmp_path):
    import shutil

    from motionfusion.io.formats import load_motion, save_motion

    d, amc, asf = files
    shutil.copy(d / "imu.h5", tmp_path / "imu.h5")
    before = (tmp_path / "imu.h5").read_bytes()
    assert _reconstruct(files, tmp_path / "imu.h5", tmp_path / "imu.h5", "--force") == 2
    _one_line_error(capsys, "imu.h5", "also an input")
    assert (tmp_path / "imu.h5").read_bytes() == before
    # a clip named in a clip list is an input too
    save_motion(tmp_path / "clip.h5", load_motion(amc, asf=asf))
    (tmp_path / "clips.csv").write_text("file\nclip.h5\n")
    before = (tmp_path / "clip.h5").read_bytes()
    assert main(["kb", "build", str(tmp_path / "clips.csv"), "-o", str(tmp_path / "clip.h5"), "--force"]) == 2
    _one_line_error(capsys, "clip.h5", "also an input")
    assert (tmp_path / "clip.h5").read_bytes() == before


@pytest.mark.parametrize("extra, words", [
    (["--sensors", "tautges"], ["--sensors tautges", "not a layout of", "tautges2011"]),
    (["--sensors", "thesis-ch3"], ["'thesis-ch3'", "kb build --layouts thesis-ch3"]),
    (["--orient", "vqf"], ["--orient", "--features a uses none"]),
    (["--orient", "vqf", "--features", "ghat"], ["--orient", "has its own"]),  # the fixture stream has q
])
def test_options_that_would_be_ignored_or_mistyped(files, capsys, tmp_path, extra, words):
    d, _, _ = files
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.bvh", *extra) == 2
    _one_line_error(capsys, *words)


def test_an_empty_stream(files, capsys, tmp_path):
    from motionfusion.io.formats import load_imu, save_imu

    d, _, _ = files
    save_imu(tmp_path / "empty.h5", load_imu(d / "imu.h5")[:0])
    assert _reconstruct(files, tmp_path / "empty.h5", tmp_path / "rec.bvh") == 2
    _one_line_error(capsys, "empty.h5", "no samples")


def test_accelerations_in_g_read_as_m_s2_warn(files, capsys, tmp_path):
    """A file whose accelerations are in g but declared (or forced) m/s²: its average |a| is ~1, not ~9.8."""
    imu = _stream_variant(files, tmp_path, "in_g.h5", lambda s: {"acc": s.acc / 9.81})
    assert _reconstruct(files, imu, tmp_path / "rec.bvh") == 0
    err = capsys.readouterr().err
    assert "median |acc|" in err and "are the units right" in err
    d, _, _ = files
    assert _reconstruct(files, d / "imu.h5", tmp_path / "ok.bvh") == 0
    assert "median |acc|" not in capsys.readouterr().err


@pytest.mark.parametrize("content, words", [(None, ["clips.csv", "no such clip list"]),
                                            (b"", ["clips.csv:1", "empty"]),
                                            (b"\xff\xfe\x00\x01", ["clips.csv", "not a text file"])])
def test_bad_clip_list_files(files, capsys, tmp_path, content, words):
    if content is not None:
        (tmp_path / "clips.csv").write_bytes(content)
    assert main(["kb", "build", str(tmp_path / "clips.csv"), "-o", str(tmp_path / "kb.h5")]) == 2
    _one_line_error(capsys, *words)


def test_bvh_unit_describes_the_truth_not_the_motion(files, capsys, tmp_path):
    """The same truth written in cm and in mm gives the same errors when --bvh-unit says so (the
    option used to rescale the reconstructed BVH as well)."""
    from motionfusion.io import bvh
    from motionfusion.io.formats import load_motion

    d, amc, asf = files
    assert _reconstruct(files, d / "imu.h5", tmp_path / "rec.bvh") == 0
    truth = load_motion(amc, asf=asf)
    bvh.write_bvh(tmp_path / "cm.bvh", truth, unit=0.01)
    bvh.write_bvh(tmp_path / "mm.bvh", truth, unit=0.001)
    capsys.readouterr()
    out = []
    for name, unit in (("cm.bvh", "0.01"), ("mm.bvh", "0.001")):
        assert main(["evaluate-motion", str(tmp_path / "rec.bvh"), "--truth", str(tmp_path / name),
                     "--bvh-unit", unit, "--format", "json"]) == 0
        out.append(json.loads(capsys.readouterr().out))
    assert out[0]["joint_position_error_cm"] == pytest.approx(out[1]["joint_position_error_cm"], abs=1e-6)
    assert 0 < out[0]["joint_position_error_cm"] < 40


def test_kb_build_uses_a_file_named_twice_once(files, capsys, tmp_path):
    from motionfusion.io.formats import load_motion, save_motion

    d, amc, asf = files
    save_motion(tmp_path / "walk_a.h5", load_motion(amc, asf=asf))
    assert main(["kb", "build", str(tmp_path / "*.h5"), str(tmp_path / "walk_a.h5"), "--layouts", "tautges2011",
                 "--format", "json", "-o", str(tmp_path / "kb.out.h5")]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)[0]["clips"] == 1 and "named more than once" in cap.err
