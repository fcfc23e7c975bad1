"""The depth tracker end to end: a rendered held-out clip, a frame without a person, real Kinect frames."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import HAVE_SHARED, SHARED
from motionfusion.datasets import bundled

SEMANTIC16 = ["lowerback", "upperback", "thorax", "head", "lhumerus", "rhumerus", "lradius", "rradius", "lwrist",
              "rwrist", "lfemur", "rfemur", "ltibia", "rtibia", "lfoot", "rfoot"]


@pytest.fixture(scope="module")
def world():
    from motionfusion.body import load
    from motionfusion.io.asf_amc import read_amc, read_asf
    from motionfusion.tracking.posedb import build_posedb

    body = load()
    motions = []
    for actor in ("bd", "bk", "dg", "tr"):  # mm is left out: its clip is the test sequence
        sk = read_asf(bundled("hdm05", "asf", f"HDM_{actor}.asf.gz"))
        for cls in ("rotateArmsBothBackward1Reps", "grabHighR", "squat1Reps", "elbowToKnee1RepsLelbowStart"):
            for p in sorted(bundled("hdm05", "amc").glob(f"HDM_{actor}_{cls}_*.amc.gz")):
                motions.append(read_amc(p, sk))
    db = build_posedb(motions, body, None, rate=30.0)
    return body, db


@pytest.fixture(scope="module")
def recording(world):
    from motionfusion.body.recording import render_recording
    from motionfusion.io.asf_amc import read_amc, read_asf

    body, _ = world
    sk = read_asf(bundled("hdm05", "asf", "HDM_mm.asf.gz"))
    p = sorted(bundled("hdm05", "amc").glob("HDM_mm_rotateArmsBothBackward1Reps_*.amc.gz"))[0]
    m = read_amc(p, sk)[:160]
    return render_recording(m, body, None, camera="kinect1-320", noise="structured-light", seed=3)


def test_tracks_a_held_out_clip(world, recording):
    from motionfusion.tracking.tracker import WINNERS, track

    body, db = world
    r = track(recording.sequence, body, None, db)
    assert not r.failed.any()
    sel = [body.bone_index(n) for n in SEMANTIC16]
    err = np.linalg.norm(r.joints[:, sel] - recording.joints[:, sel], axis=-1)
    # a few centimetres: Kinect noise at 3.2 m is ~1–2 cm and the model is the renderer's (decimated vs full)
    assert np.mean(err) < 0.08
    assert np.all(np.isfinite(r.energy)) and np.all(r.energy < 0.15)
    assert set(np.unique(r.winner)) <= {WINNERS.index("previous"), WINNERS.index("database")}
    # late fusion really picks the lower energy
    both = np.isfinite(r.energy_previous) & np.isfinite(r.energy_database)
    np.testing.assert_allclose(r.energy[both], np.minimum(r.energy_previous, r.energy_database)[both])
    # every part of a frontal body counts as visible (V_b > τ₃ = 10 %, thesis §6.2)
    assert np.all(np.nanmean(r.visibility, axis=0) > 0.10)


def test_frame_without_person_is_marked_failed_and_tracking_recovers(world, recording):
    from motionfusion.sensors.depth_sequence import DepthSequence
    from motionfusion.tracking.tracker import WINNERS, track

    body, db = world
    z = np.array(recording.sequence.depth[:12])
    z[5] = np.nan  # the person vanished (sensor dropout)
    seq = DepthSequence(z, recording.intrinsics, 30.0, recording.pose)
    r = track(seq, body, None, db)
    assert r.failed[5] and not r.failed[np.r_[0:5, 6:12]].any()
    assert np.all(np.isnan(r.channels[5])) and WINNERS[r.winner[5]] == "none"
    # frame 6 has no previous pose: it comes from the database lookup
    assert WINNERS[r.winner[6]] == "database"
    sel = [body.bone_index(n) for n in SEMANTIC16]
    assert np.mean(np.linalg.norm(r.joints[6:, sel] - recording.joints[6:12, sel], axis=-1)) < 0.10


def test_active_subset_leaves_other_channels_alone(world, recording):
    from motionfusion.tracking.extrema import frame_grid
    from motionfusion.tracking.optimize import BodyRig, FrameData, active_channels, optimize_pose

    body, db = world
    rig = BodyRig.build(body, None, n_model=200)
    z = recording.sequence.frame(0)
    g = frame_grid(z, recording.intrinsics, recording.pose, z < 3.8)
    cloud = g.points[g.valid]
    fd = FrameData.make(g, cloud[::5], np.ones(len(cloud[::5])), recording.intrinsics, recording.pose)
    ch0 = recording.motion.channels[0] + 0.05
    act = active_channels(rig.channel_names, bones=("lhumerus", "lradius"))
    r = optimize_pose(rig, ch0, fd, active=act)
    moved = np.flatnonzero(np.abs(r.channels - ch0) > 0)
    assert len(moved) and set(moved) <= set(act)


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data (Skeltrack Kinect frames) not present")
def test_real_kinect_upper_bodies(world):
    from motionfusion.body.model import PART_NAMES
    from motionfusion.sensors.depth_camera import KINECT_V1_640x480
    from motionfusion.sensors.depth_sequence import DepthSequence
    from motionfusion.tracking.extrema import LABELS
    from motionfusion.tracking.tracker import track

    body, db = world
    frames = []
    for f in sorted((SHARED / "depth_kinect_skeltrack").glob("*.u16")):
        z = np.fromfile(f, "<u2").reshape(480, 640).astype(float) / 1000.0
        z[z == 0] = np.nan
        frames.append(z)
    seq = DepthSequence(np.stack(frames), KINECT_V1_640x480, rate=30.0)  # no extrinsics, no floor in view
    r = track(seq, body, None, db)
    assert not r.failed.any()
    for i in range(len(frames)):
        labels = {LABELS[k] for k in r.extrema_labels[i] if k >= 0}
        assert {"head", "lhand", "rhand"} <= labels
    legs = [PART_NAMES.index("lleg"), PART_NAMES.index("rleg")]
    assert np.all(r.visibility[:, legs] < 0.10)  # reported as not visible (outside the image)
    assert np.all(r.visibility[:, PART_NAMES.index("body")] > 0.10)


def test_channel_parts_follow_the_skinning(world):
    from motionfusion.body.model import PART_NAMES
    from motionfusion.tracking.tracker import _channel_parts

    body, _ = world
    names = list(body.skeleton().channel_names)
    part = dict(zip(names, (PART_NAMES[p] for p in _channel_parts(body, names))))
    for bone, want in (("root", "body"), ("lowerback", "body"), ("thorax", "body"), ("head", "body"),
                       ("lhumerus", "larm"), ("lradius", "larm"), ("rhumerus", "rarm"), ("rradius", "rarm"),
                       ("lfemur", "lleg"), ("ltibia", "lleg"), ("rfemur", "rleg"), ("rfoot", "rleg")):
        got = {p for n, p in part.items() if n.split(".")[0] == bone}
        assert got == {want}, (bone, got)


@pytest.mark.parametrize("limbs", [0.0, 0.5])
def test_previous_hypothesis_extrapolates_the_trunk_not_the_limbs(world, recording, monkeypatch, limbs):
    """The start of the tracked hypothesis: trunk at constant velocity, limbs × ``extrapolate_limbs``."""
    import motionfusion.tracking.tracker as T
    from motionfusion.body.model import PART_NAMES

    body, db = world
    seq = recording.sequence
    tr = T.Tracker(body, None, db, seq.intrinsics, seq.pose,
                   options=T.TrackerOptions(mode="opt", extrapolate=0.5, extrapolate_limbs=limbs))
    starts = []
    real = T.optimize_pose
    monkeypatch.setattr(T, "optimize_pose", lambda rig, ch0, *a, **k: (starts.append(np.array(ch0)),
                                                                        real(rig, ch0, *a, **k))[1])
    tr.step(seq.frame(0))
    tr.step(seq.frame(4))
    p2, p1 = tr.prev2.copy(), tr.prev.copy()
    starts.clear()
    tr.step(seq.frame(8))
    start = starts[0]  # mode "opt": the only hypothesis is the previous one
    delta = T._wrap_delta(p1 - p2)
    part = T._channel_parts(body, tr.rig.channel_names)
    trunk = part == PART_NAMES.index("body")
    moving = np.abs(delta) > 1e-4
    assert np.any(moving & trunk) and np.any(moving & ~trunk)  # the test sees motion in both
    np.testing.assert_allclose(start[trunk], (p1 + 0.5 * delta)[trunk], atol=1e-12)
    np.testing.assert_allclose(start[~trunk], (p1 + limbs * delta)[~trunk], atol=1e-12)
