"""classify --truth: a CSV of several sequences is cut to the stream's, and truth labels that are no
template class are refused (the accuracy was a silent 0 %)."""
import csv

import pytest

from motionfusion.datasets import bundled_clips
from motionfusion.errors import FormatError, ParameterError
from motionfusion.jobs.templates import classify_file
from motionfusion.templates.jobs import read_truth_csv
from motionfusion.cli import main


def _csv(path, rows, fields=("sequence", "start_s", "end_s", "label")):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fields))
        w.writeheader()
        w.writerows(rows)
    return path


def test_truth_of_several_sequences_is_cut_to_the_stream(tmp_path):
    p = _csv(tmp_path / "seg.csv", [dict(sequence="13_29", start_s=0, end_s=3.9, label="JumpJack"),
                                    dict(sequence="13_30", start_s=0, end_s=2.0, label="Squat"),
                                    dict(sequence="13_29", start_s=3.9, end_s=10.1, label="Twist")])
    assert read_truth_csv(p, sequence="13_29") == [(0.0, 3.9, "JumpJack"), (3.9, 10.1, "Twist")]
    with pytest.raises(FormatError, match=r"seg\.csv: holds the moves of 2 sequences"):
        read_truth_csv(p)
    with pytest.raises(FormatError, match="none named '13_31'"):
        read_truth_csv(p, sequence="13_31")
    one = _csv(tmp_path / "one.csv", [dict(sequence="x", start_s=0, end_s=1, label="a")])
    assert read_truth_csv(one) == [(0.0, 1.0, "a")]        # one sequence: taken as it is


@pytest.fixture(scope="module")
def templates(tmp_path_factory):
    d = tmp_path_factory.mktemp("tt")
    rows = [r for r in bundled_clips() if r["hdm05_class"] in ("squat1Reps", "hopBothLegs1hops") and r["actor"] != "tr"]
    clips = _csv(d / "clips.csv", [{"file": r["path"], "asf": r["asf_path"], "c": r["hdm05_class"]} for r in rows],
                 ("file", "asf", "c"))
    assert main(["templates", "learn", str(clips), "--label-column", "c", "-o", str(d / "t.h5")]) == 0
    return d / "t.h5"


def test_truth_labels_that_are_no_template_class_are_refused(templates, tmp_path):
    clip = next(r for r in bundled_clips() if r["actor"] == "tr" and r["hdm05_class"] == "squat1Reps")
    bad = _csv(tmp_path / "bad.csv", [dict(start_s=0, end_s=1, label="Squat")], ("start_s", "end_s", "label"))
    with pytest.raises(FormatError, match=r"bad\.csv: none of its labels \(Squat\) is a class"):
        classify_file(clip["path"], templates, truth_csv=bad)
    ok = _csv(tmp_path / "ok.csv", [dict(start_s=0, end_s=1, label="squat1Reps")], ("start_s", "end_s", "label"))
    _, acc = classify_file(clip["path"], templates, truth_csv=ok)
    assert acc == 1.0


@pytest.mark.parametrize("kw, name", [({"tolerance_s": -1.0}, "--tolerance"), ({"tau": -1.0}, "--tau"),
                                      ({"flight_below": float("nan")}, "--flight-below")])
def test_negative_tolerance_and_thresholds_are_refused(templates, kw, name):
    # --tolerance -1 gave a silent 0 % accuracy; --tau -1 a segmentation of nothing
    clip = next(r for r in bundled_clips() if r["actor"] == "tr" and r["hdm05_class"] == "squat1Reps")
    with pytest.raises(ParameterError, match=name):
        classify_file(clip["path"], templates, segment="contact", **kw)
