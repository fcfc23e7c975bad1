"""templates learn / classify through the command line, on the bundled HDM05 clips."""
import csv
import json

import pytest

from motionfusion.cli import main
from motionfusion.datasets import bundled, bundled_clips
from motionfusion.io.formats import load_motion
from motionfusion.io.hdf5 import write_h5
from motionfusion.templates.data import concatenate_streams, motion_stream

CLASSES = ("jogLeftCircle4StepsRstart", "squat1Reps", "rotateArmsBothBackward1Reps")


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    d = tmp_path_factory.mktemp("tpl")
    rows = [r for r in bundled_clips() if r["hdm05_class"] in CLASSES and r["actor"] != "tr"]
    clips = d / "clips.csv"
    with open(clips, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["file", "asf", "hdm05_class"])
        w.writeheader()
        for r in rows:
            w.writerow({"file": r["path"], "asf": r["asf_path"], "hdm05_class": r["hdm05_class"]})
    out = d / "t.h5"
    assert main(["templates", "learn", str(clips), "--label-column", "hdm05_class", "-o", str(out)]) == 0
    return d, out


def test_classify_a_held_out_clip(learned, capsys):
    _, tpl = learned
    capsys.readouterr()
    clip = next(r for r in bundled_clips() if r["actor"] == "tr" and r["hdm05_class"] == "squat1Reps")
    assert main(["classify", clip["path"], "--templates", str(tpl), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 1 and rows[0]["label"] == "squat1Reps"
    assert rows[0]["cost"] < rows[0]["runner_up_cost"]


def test_classify_whole_long_stream_by_best_occurrence(learned, capsys):
    """Eight squats in a row are > 3× the template's length: full DTW is ∞ for every template,
    so the stream is labelled by each template's best occurrence (it was '' with cost inf)."""
    from motionfusion.templates.data import concatenate_streams

    d, tpl = learned
    r = next(x for x in bundled_clips() if x["actor"] == "tr" and x["hdm05_class"] == "squat1Reps")
    s = motion_stream(load_motion(r["path"], asf=r["asf_path"]), layout="thesis-ch4")
    long = d / "eight_squats.h5"
    write_h5(long, imu=concatenate_streams([s] * 8))
    capsys.readouterr()
    assert main(["classify", str(long), "--templates", str(tpl), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 1 and rows[0]["label"] == "squat1Reps"
    assert rows[0]["cost"] < rows[0]["runner_up_cost"] < float("inf")
    assert rows[0]["note"].startswith("best occurrence") and rows[0]["end_s"] == pytest.approx(8 * s.duration, abs=0.02)


def test_segment_a_routine_with_truth(learned, capsys):
    d, tpl = learned
    streams, truth, t = [], [], 0.0
    for c in CLASSES:
        r = next(x for x in bundled_clips() if x["actor"] == "tr" and x["hdm05_class"] == c)
        s = motion_stream(load_motion(r["path"], asf=r["asf_path"]), layout="thesis-ch4")
        streams.append(s)
        truth.append((t, t + s.duration, c))
        t += s.duration
    routine = d / "routine.h5"
    write_h5(routine, imu=concatenate_streams(streams))
    tcsv = d / "truth.csv"
    tcsv.write_text("start_s,end_s,label\n" + "".join(f"{a:.3f},{b:.3f},{lab}\n" for a, b, lab in truth))
    capsys.readouterr()
    png = d / "timeline.png"
    assert main(["classify", str(routine), "--templates", str(tpl), "--segment", "templates", "--truth", str(tcsv),
                 "--tolerance", "0.5", "--plot", str(png), "--format", "json"]) == 0
    out, err = capsys.readouterr()
    rows = json.loads(out)
    # each segment is named after the true move it overlaps most, and most moves are found
    # (template segmentation leaves a move unlabelled when no template fits well enough)
    for r in rows:
        ov = [max(0.0, min(r["end_s"], b) - max(r["start_s"], a)) for a, b, _ in truth]
        assert truth[max(range(len(truth)), key=ov.__getitem__)][2] == r["label"]
    assert len({r["label"] for r in rows}) >= 2
    assert "accuracy" in err and png.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(SystemExit) as e:  # argparse: usage error, status 2
        main(["classify", str(routine), "--templates", str(tpl), "--segment", "sideways"])
    assert e.value.code == 2


def test_nan_features_are_an_error(learned):
    import numpy as np

    from motionfusion.templates.io import load_templates
    from motionfusion.templates.jobs import classify_stream

    _, tpl = learned
    r = next(x for x in bundled_clips() if x["actor"] == "tr" and x["hdm05_class"] == "squat1Reps")
    s = motion_stream(load_motion(r["path"], asf=r["asf_path"]), layout="thesis-ch4")
    s.q[:20] = np.nan  # e.g. a real log before its first usable sample
    with pytest.raises(ValueError, match=r"20 of \d+ samples have no valid features.*first at 0.00 s"):
        classify_stream(s, load_templates(tpl))
