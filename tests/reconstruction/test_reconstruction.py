"""Online reconstruction end to end on the bundled HDM05 excerpts (held-out actor, noise on)."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from motionfusion.datasets import bundled
from motionfusion.errors import ParameterError, UnknownNameError
from motionfusion.evaluation.motion import motion_errors
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.reconstruction.knowledge import KnowledgeBase, simulate_layout
from motionfusion.reconstruction.online import (ReconstructionParams, Reconstructor, match_stream_sensors,
                                                mean_pose_motion, reconstruct)
from motionfusion.sensors.noise import NoiseModel

RATE = 60.0


def _clips(actors):
    rows = list(csv.DictReader(open(bundled("hdm05", "clips.csv"))))
    out = []
    for r in rows:
        if r["actor"] in actors:
            sk = read_asf(bundled("hdm05", *r["asf"].split("/")))
            out.append((r, read_amc(bundled("hdm05", *r["file"].split("/")), sk)))
    return out


@pytest.fixture(scope="module")
def kb():
    clips = _clips({"dg", "mm"})
    return KnowledgeBase.from_motions([m for _, m in clips], layouts=("tautges2011", "dip6"), rate=RATE,
                                      clips=[{"file": r["file"], "label": r["hdm05_class"], "actor": r["actor"]}
                                             for r, _ in clips])


@pytest.fixture(scope="module")
def held_out():
    return dict((r["hdm05_class"], m) for r, m in _clips({"bd"}))


def test_held_out_actor_beats_the_mean_pose(kb, held_out):
    """Held-out actor, noisy sensors, filter orientations (after a 3 s rest, as recordings start): v_a and v_ĝ with
    the graph beat the mean pose."""
    errs = {"a": [], "ghat": [], "mean": []}
    for cls in ("kickLFront1Reps", "squat1Reps", "rotateArmsBothBackward1Reps"):
        m = held_out[cls]
        s, _ = simulate_layout(m, "tautges2011", rate=RATE, noise=NoiseModel(), rng=np.random.default_rng(1),
                               estimate="ours", lead_in=3.0)
        truth = m.resample(RATE)
        for feat in ("a", "ghat"):
            res = reconstruct(s, kb, layout="tautges2011", feature=feat, skeleton=m.skeleton)
            assert res.motion.n_frames == s.n_samples and np.all(np.isfinite(res.motion.channels))
            errs[feat].append(motion_errors(res.motion, truth)["joint_position_error_cm"])
        errs["mean"].append(motion_errors(mean_pose_motion(kb, truth.n_frames, skeleton=m.skeleton),
                                          truth)["joint_position_error_cm"])
    assert np.mean(errs["a"]) < 0.9 * np.mean(errs["mean"])
    assert np.mean(errs["ghat"]) < 0.9 * np.mean(errs["mean"])


def test_a_database_clip_is_found_again(kb):
    """A clip of the knowledge base, exact sensors: the graph follows it (long paths), the pose is its own."""
    # a clip of the reference actor: its poses on the reference skeleton are the ones its features came from
    i = next(j for j in range(1, len(kb.clips)) if kb.clips[j]["actor"] == kb.clips[0]["actor"])
    a, b = kb.starts[i], kb.stops[i]
    sk = kb.skeleton
    m = kb.poses[a:b]
    stream, _ = simulate_layout(m, "tautges2011", rate=RATE)
    # nn: the clip's own frames; gn on the best neighbour with the pose and smoothness priors: the
    # optimum is the clip again (the acceleration control prior is left out: it follows the 10 Hz
    # low-passed accelerations, not the raw poses' second differences)
    for synth, kw in (("nn", {}), ("gn", {"sigma_ctrl": None, "n_synth": 1})):
        res = reconstruct(stream, kb, layout="tautges2011", feature="a",
                          params=ReconstructionParams(synthesis=synth, k=16, **kw))
        e = motion_errors(res.motion, m)
        assert e["joint_position_error_cm"] < 1.0, (synth, e)
        assert np.median(res.path_length[5:]) >= 5
    nn = reconstruct(stream, kb, layout="tautges2011", feature="a", params=ReconstructionParams(synthesis="nn", k=16))
    assert np.mean((nn.neighbours >= a) & (nn.neighbours < b)) > 0.9
    assert sk is res.motion.skeleton


def test_six_imus_and_brute_equals_kdtree(kb, held_out):
    m = held_out["grabHighR"]
    s, _ = simulate_layout(m, "dip6", rate=RATE, noise=NoiseModel(), rng=np.random.default_rng(2), estimate="ours")
    out = {}
    for index in ("kdtree", "brute"):
        p = ReconstructionParams(index=index, synthesis="average")
        out[index] = reconstruct(s, kb, layout="dip6", feature="orientation", skeleton=m.skeleton, params=p)
    np.testing.assert_allclose(out["kdtree"].motion.channels, out["brute"].motion.channels, atol=1e-6)
    e = motion_errors(out["brute"].motion, m.resample(RATE))
    e0 = motion_errors(mean_pose_motion(kb, s.n_samples, skeleton=m.skeleton), m.resample(RATE))
    assert e["joint_position_error_cm"] < e0["joint_position_error_cm"]


def test_save_load_subset_and_errors(kb, tmp_path):
    kb.save(tmp_path / "kb.h5")
    kb2 = KnowledgeBase.load(tmp_path / "kb.h5")
    assert kb2.n_frames == kb.n_frames and kb2.sensors == kb.sensors
    np.testing.assert_allclose(kb2.features["dip6"]["orientation"], kb.features["dip6"]["orientation"])
    keep = np.array([c["actor"] != "dg" for c in kb2.clips])
    sub = kb2.subset(keep)
    assert sub.n_frames == int(sum(b - a for a, b, k in zip(kb.starts, kb.stops, keep) if k))
    with pytest.raises(ParameterError):
        Reconstructor(kb, "tautges2011", "orientation")  # 4 accelerometers have no root sensor
    with pytest.raises(UnknownNameError):
        Reconstructor(kb, "thesis-ch3", "a")


def test_sensor_matching():
    assert match_stream_sensors(["pelvis", "lower_arm_left", "lower_arm_right", "lower_leg_left", "lower_leg_right",
                                 "head"], ["pelvis", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]) \
        == ["pelvis", "lower_arm_left", "lower_arm_right", "lower_leg_left", "lower_leg_right", "head"]
    assert match_stream_sensors(["a", "b"], ["wrist_l"], sensor_map={"wrist_l": "b"}) == ["b"]
    with pytest.raises(UnknownNameError):
        match_stream_sensors(["leftThigh"], ["wrist_l"])


def test_lead_in_rest_lets_the_filter_settle_and_is_cut(held_out):
    """``simulate_layout(lead_in=…)``: the stream starts at the motion's first frame, and a filter that ran
    through the rest knows the inclination from the start (cold, it starts in the middle of the movement)."""
    from motionfusion import rotations as rot

    m = held_out["kickLFront1Reps"]
    exact, _ = simulate_layout(m, "dip6", rate=RATE)
    exact_l, _ = simulate_layout(m, "dip6", rate=RATE, lead_in=2.0)
    assert exact_l.n_samples == exact.n_samples
    # the same sensor orientations frame by frame (the rest is cut, nothing is shifted); the first
    # samples differ a little because the 10 Hz low-pass now has a history (a shift by one frame
    # would differ by degrees everywhere)
    d = np.degrees(rot.angle_between(exact.q, exact_l.q)).max(axis=1)
    assert d[10:].max() < 0.05 and d[:10].max() < 1.0
    up = np.array([0.0, 0.0, 1.0])

    def incl_err(s):  # first 0.5 s, mean over sensors (degrees)
        a = rot.rotate(rot.conjugate(s.q[:30]), up)
        b = rot.rotate(rot.conjugate(exact.q[:30]), up)
        return np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1, 1))).mean()

    kw = dict(rate=RATE, noise=NoiseModel(), rng=np.random.default_rng(3), estimate="ours")
    warm = incl_err(simulate_layout(m, "dip6", lead_in=3.0, **kw)[0])
    cold = incl_err(simulate_layout(m, "dip6", **kw)[0])
    # at rest the gravity direction is observed directly: the noise model's accelerometer noise
    # (≈0.02 m/s² per sample) and bias (≈0.05 m/s²) allow a few tenths of a degree
    assert warm < 2.0 and cold > 2 * warm, (warm, cold)
    with pytest.raises(ParameterError):
        simulate_layout(m, "dip6", rate=RATE, lead_in=-1.0)
