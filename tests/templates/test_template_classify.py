"""Classification (eq. 4.11–4.12), template segmentation, HDF5 storage and the CLI jobs,
on the bundled HDM05 clips (one take per class and actor) with virtual sensors (thesis-ch4)."""
import csv
from functools import lru_cache

import numpy as np
import pytest

from motionfusion.datasets import bundled_clips
from motionfusion.errors import FormatError
from motionfusion.io.atomic import OutputExistsError
from motionfusion.templates.classify import classify, distances
from motionfusion.templates.evaluation import leave_one_group_out, load_clips
from motionfusion.templates.io import load_templates, save_templates
from motionfusion.jobs.templates import classify_file, learn_templates_from_csv
from motionfusion.templates.jobs import learn_templates
from motionfusion.templates.search import segment_optimal


@lru_cache(maxsize=None)
def clips():
    return tuple(load_clips(bundled_clips(), "hdm05_class"))


@lru_cache(maxsize=None)
def tset_without_tr():
    tr = [c for c in clips() if c.group != "tr"]
    return learn_templates([(c.label, c.F, c.file) for c in tr])


def test_leave_one_actor_out_accuracy_on_bundled_clips():
    """11 classes × 5 actors, 4 training examples per class: measured 96.4 % (quantile mask),
    98.2 % (weighted), 94.5 % (no mask) at the time of writing; the bounds leave 3–4 clips of margin."""
    r = leave_one_group_out(list(clips()), feature_sets=("I5A3W",))["I5A3W"]["by_mask"]
    assert r["quantile"]["accuracy"] >= 0.90
    assert r["weighted"]["accuracy"] >= 0.90
    assert r["none"]["accuracy"] >= 0.85
    # the runner-up is another class and never closer than the winner
    R = r["quantile"]
    assert all(ru != p and rc >= c for p, c, ru, rc in zip(R["y_pred"], R["cost"], R["runner_up"], R["runner_up_cost"]))
    # dropping the inclinations loses much (thesis Fig. 4.10 (a): A3W is the weakest set)
    a3w = leave_one_group_out(list(clips()), feature_sets=("A3W",), masks=("quantile",))["A3W"]["by_mask"]
    assert a3w["quantile"]["accuracy"] <= r["quantile"]["accuracy"] - 0.02  # measured 92.7 % vs 96.4 %


def test_template_distance_and_runner_up():
    tset = tset_without_tr()
    t = tset.templates[3]
    d = distances(t.average, tset)
    assert d[3] == pytest.approx(0.0, abs=1e-12)  # Δ_C(X_C) = 0
    res = classify(t.average, tset)
    assert res.label == t.label and res.runner_up != t.label and res.runner_up_cost > 0 and res.margin > 0
    # a sequence far too long for the thesis steps has no admissible path: Δ = ∞ for that class
    long = np.repeat(tset.templates[0].average, 4, axis=0)
    assert not np.isfinite(distances(long, tset)[[i for i, x in enumerate(tset.templates) if x.length < long.shape[0] / 3.2]]).any()


def test_planted_template_occurrences_are_found():
    """A template (stretched by 1.2) planted between real clips of other classes, separated from
    them by half a second of a lying pose: its start is found within 0.15 s for every class, its
    end for most — measured 11/11 starts within one frame and 7/11 ends (without the end trimming
    of ``segment_optimal``: 3/11); a template end can be stretched over frames the thesis steps
    skip without paying for them, see ``templates.search.trim_segment``."""
    tset = tset_without_tr()
    te = [c for c in clips() if c.group == "tr"]
    lie = next(c for c in te if c.label == "lieDownFloor").F
    pad = np.repeat(lie[lie.shape[0] // 2][None], 50, axis=0)
    starts = ends = 0
    for i, t in enumerate(tset.templates):
        K = t.length
        n = int(round(1.2 * K))
        X = np.stack([np.interp(np.linspace(0, K - 1, n), np.arange(K), t.average[:, j])
                      for j in range(t.average.shape[1])], 1)
        bg = [c for c in te if c.label not in (t.label, "lieDownFloor")]
        A, B = bg[i % len(bg)], bg[(i + 3) % len(bg)]
        F = np.concatenate([A.F, pad, X, pad, B.F])
        s0 = A.F.shape[0] + pad.shape[0]
        s1 = s0 + n
        hits = [(a, b) for lab, a, b in segment_optimal(F, tset, decimate=2) if lab == t.label and a < s1 and b > s0]
        assert len(hits) == 1, (t.label, hits)
        starts += abs(hits[0][0] - s0) <= 15
        ends += abs(hits[0][1] - s1) <= 15
    assert starts == len(tset.templates)
    assert ends >= 6


def test_hdf5_round_trip_and_errors(tmp_path):
    tset = tset_without_tr()
    p = tmp_path / "t.h5"
    save_templates(p, tset)
    with pytest.raises(OutputExistsError):
        save_templates(p, tset)
    back = load_templates(p)
    assert back.labels == tset.labels and back.layout == "thesis-ch4" and back.rate == 100.0
    assert back.features == "I5A3W" and back.weight_features == ["F9"] and back.steps == tset.steps
    for a, b in zip(back.templates, tset.templates):
        np.testing.assert_array_equal(a.average, b.average)
        np.testing.assert_array_equal(a.variance, b.variance)
        np.testing.assert_allclose(a.warped, b.warped, atol=1e-6)
        np.testing.assert_array_equal(a.self_costs, b.self_costs)
    q = clips()[-1].F
    np.testing.assert_allclose(distances(q, back, mask="weighted"), distances(q, tset, mask="weighted"), rtol=1e-12)
    from motionfusion.io import hdf5

    with hdf5.create(tmp_path / "other.h5") as f:
        f.create_group("motion")
    with pytest.raises(FormatError, match="no '/templates' group"):
        load_templates(tmp_path / "other.h5")


def _small_csv(tmp_path, classes=("squat1Reps", "hopBothLegs1hops", "grabHighR"), exclude=("tr",)):
    rows = [r for r in bundled_clips() if r["hdm05_class"] in classes and r["actor"] not in exclude]
    p = tmp_path / "clips.csv"
    with open(p, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["file", "asf", "hdm05_class", "actor"])
        w.writeheader()
        for r in rows:
            w.writerow({"file": r["path"], "asf": r["asf_path"], "hdm05_class": r["hdm05_class"], "actor": r["actor"]})
    return p


def test_learn_and_classify_jobs(tmp_path):
    csv_path = _small_csv(tmp_path)
    out = tmp_path / "templates.h5"
    rows = learn_templates_from_csv(csv_path, "hdm05_class", sensors="thesis-ch4", features="I5A3W", out=out, plot_dir=tmp_path / "fig")
    assert [r["label"] for r in rows] == ["grabHighR", "hopBothLegs1hops", "squat1Reps"]
    assert all(r["examples"] == 4 and r["frames"] > 30 for r in rows)
    assert (tmp_path / "fig" / "templates_masked.png").stat().st_size > 5000
    with pytest.raises(OutputExistsError):
        learn_templates_from_csv(csv_path, "hdm05_class", out=out)
    # figures of an earlier run are user files too: refused before any work, without force
    fig0 = tmp_path / "fig" / "template_00_grabHighR.png"
    before = fig0.read_bytes()
    with pytest.raises(OutputExistsError, match=r"fig[/\\]template"):
        learn_templates_from_csv(csv_path, "hdm05_class", out=tmp_path / "t2.h5", plot_dir=tmp_path / "fig")
    assert fig0.read_bytes() == before and not (tmp_path / "t2.h5").exists()
    for name in ("templates_masked.png", "features_example.png"):
        (tmp_path / "fig" / name).unlink()
    with pytest.raises(OutputExistsError, match="template_00_grabHighR.png"):  # per-class figures
        learn_templates_from_csv(csv_path, "hdm05_class", out=tmp_path / "t2.h5", plot_dir=tmp_path / "fig")
    # a held-out clip (actor tr): a mocap file with simulated sensors, and the same as an IMU file
    clip = next(r for r in bundled_clips() if r["actor"] == "tr" and r["hdm05_class"] == "squat1Reps")
    truth = tmp_path / "truth.csv"
    truth.write_text("start_s,end_s,label\n0.0,1.0,squat1Reps\n")
    res, acc = classify_file(clip["path"], out, asf=clip["asf_path"], segment="none", truth_csv=truth,
                             plot=tmp_path / "tl.png")
    assert len(res) == 1 and res[0]["label"] == "squat1Reps" and acc == 1.0
    assert set(res[0]) == {"start_s", "end_s", "label", "cost", "runner_up", "runner_up_cost"}
    assert res[0]["runner_up_cost"] > res[0]["cost"] and (tmp_path / "tl.png").is_file()
    from motionfusion.io import hdf5
    from motionfusion.io.formats import load_motion
    from motionfusion.sensors.virtual import simulate_imu

    imu = tmp_path / "imu.h5"
    hdf5.write_h5(imu, imu=simulate_imu(load_motion(clip["path"], asf=clip["asf_path"]), "thesis-ch4", smooth_hz=10))
    res2, _ = classify_file(imu, out)
    assert res2[0]["label"] == "squat1Reps"
    assert res2[0]["cost"] == pytest.approx(res[0]["cost"], rel=1e-6)  # same stream → same Δ
    # user errors name the file
    bad = tmp_path / "bad.csv"
    bad.write_text("start,end,label\n")
    with pytest.raises(FormatError, match="start_s,end_s,label"):
        classify_file(imu, out, truth_csv=bad)
    hdf5.write_h5(tmp_path / "imu3.h5", imu=simulate_imu(load_motion(clip["path"], asf=clip["asf_path"]), "thesis-ch3"))
    with pytest.raises(FormatError, match="lacks sensor"):
        classify_file(tmp_path / "imu3.h5", out)


def test_contact_segmentation_of_jumps(shared):
    """Contact phases of the trunk sensor (§4.3) on floor jumps: HDM05 hop clips are cut at the
    push-off and the landing, so a clip holds one flight between two contact phases; the CMU
    13_39 jump (another subject and lab) is segmented and labelled by the HDM05 templates."""
    from motionfusion.templates.data import load_clip_motion, motion_stream
    from motionfusion.templates.jobs import classify_stream

    tset = tset_without_tr()
    hop = next(r for r in bundled_clips() if r["actor"] == "bd" and r["hdm05_class"] == "hopBothLegs1hops")
    s = motion_stream(load_clip_motion(hop))
    # the clip is cut at the push-off and the landing, both above the trampoline τ at the clip's ends
    # (the virtual sensors' ends no longer flatten them, sensors.virtual): at most the one hop
    assert len(classify_stream(s, tset, segment="contact", tau=35.0)) <= 1
    res = classify_stream(s, tset, segment="contact", tau=15.0, flight_below=3.0)
    assert len(res) == 1 and 0.3 < (res[0].stop - res[0].start) / s.rate < 0.8
    d = shared / "mocap_cmu_exercises"
    cmu = motion_stream(load_clip_motion({"path": str(d / "13_39.amc"), "asf_path": str(d / "13.asf"), "fps": "120"}))
    res = classify_stream(cmu, tset, segment="contact", tau=15.0, flight_below=3.0)
    assert len(res) == 1 and res[0].label == "hopBothLegs1hops" and res[0].runner_up_cost > res[0].cost


def test_template_segmentation_of_a_three_clip_stream():
    """Three held-out clips joined as one IMU stream: found in order with their labels, the two
    joins between kick/squat/throw within 0.15 s where measured exact to 3 frames. Short spurious
    hop matches occur (at the stream start and inside the throw's wind-up) and are ignored here."""
    from motionfusion.templates.data import concatenate_streams, load_clip_motion, motion_stream
    from motionfusion.templates.jobs import classify_stream

    tset = tset_without_tr()
    rows = [next(r for r in bundled_clips() if r["actor"] == "tr" and r["hdm05_class"] == c)
            for c in ("kickLFront1Reps", "squat1Reps", "throwBasketball")]
    parts = [motion_stream(load_clip_motion(r)) for r in rows]
    res = classify_stream(concatenate_streams(parts), tset, segment="templates")
    long = [r for r in res if (r.stop - r.start) > 100]  # segments longer than 1 s
    assert [r.label for r in long] == ["kickLFront1Reps", "squat1Reps", "throwBasketball"]
    j1 = parts[0].n_samples
    j2 = j1 + parts[1].n_samples
    assert abs(long[0].stop - j1) <= 15 and abs(long[1].start - j1) <= 15 and abs(long[1].stop - j2) <= 15
    assert all(r.runner_up != r.label and r.runner_up_cost >= r.cost for r in res)


def test_segment_optimal_needs_a_finite_unlabelled_cost():
    """Without training self costs λ would be ∞ and the DP return one arbitrary segment: refuse."""
    import dataclasses

    from motionfusion.errors import ParameterError

    tset = tset_without_tr()
    bare = dataclasses.replace(tset, templates=[dataclasses.replace(t, self_costs=None) for t in tset.templates])
    F = next(c for c in clips() if c.group == "tr").F
    with pytest.raises(ParameterError, match="unlabelled_cost"):
        segment_optimal(F, bare)
    assert segment_optimal(F, bare, unlabelled_cost=1.0)  # an explicit λ works
