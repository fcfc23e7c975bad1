"""Fusion tracker (thesis ch. 6): orientation term, its optimizer, options and the per-frame loop."""
import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.body import load, retarget
from motionfusion.errors import ParameterError
from motionfusion.sensors.depth_camera import look_at, preset
from motionfusion.sensors.depth_sequence import DepthSequence
from motionfusion.sensors.raster import render_depth
from motionfusion.tracking.extrema import frame_grid
from motionfusion.tracking.fusion import (FusionOptions, FusionTracker, SensorRig, fusion_options, optimize_pose_imu,
                                          orientation_term, track_fused)
from motionfusion.tracking.inertial import pose_sensor_orientations
from motionfusion.tracking.optimize import BodyRig, FrameData, OptimOptions
from motionfusion.tracking.posedb import build_posedb

INTR = preset("kinect_v1_320x240")
#: the 16 joints of the thesis's error measure (§6.6)
THESIS_JOINTS = ("lowerback", "upperback", "thorax", "head", "lhumerus", "rhumerus", "lradius", "rradius", "lwrist",
                 "rwrist", "lfemur", "rfemur", "ltibia", "rtibia", "lfoot", "rfoot")
CAM = look_at([3.0, 0.0, 1.1], [0.0, 0.0, 0.95])


@pytest.fixture(scope="module")
def body():
    return load()


@pytest.fixture(scope="module")
def rig(body):
    return BodyRig.build(body, None, n_model=300)


def test_orientation_term_jacobian_matches_finite_differences(body, rig):
    rng = np.random.default_rng(0)
    sr = SensorRig.build(body)
    ch = rng.normal(0, 0.3, body.n_channels)
    target = rot.from_rotvec(rng.normal(0, 1.0, (6, 3)))
    w = rng.uniform(0.5, 2.0, 6)
    cols = np.arange(len(rig.dof_bone))
    Q, P, A, O, R, t = rig.transforms(ch)
    r, J = orientation_term(sr, Q, A, rig.dof_bone, rig.dof_kind, rig.desc, cols, target, w)
    h = 1e-6
    Jn = np.empty_like(J)
    for k, c in enumerate(rig.dof_channel[cols]):
        d = np.zeros(body.n_channels)
        d[c] = h
        args = (A, rig.dof_bone, rig.dof_kind, rig.desc, cols, target, w)
        rp = orientation_term(sr, rig.transforms(ch + d)[0], *args)[0]
        rm = orientation_term(sr, rig.transforms(ch - d)[0], *args)[0]
        Jn[:, k] = (rp - rm) / (2 * h)
    assert np.max(np.abs(J - Jn)) < 1e-6
    # the residual is zero at the target and sensors with NaN targets are switched off
    tq = sr.orientations(Q)
    tq[3] = np.nan
    r0, J0 = orientation_term(sr, Q, A, rig.dof_bone, rig.dof_kind, rig.desc, cols, tq, w)
    assert np.allclose(r0, 0.0) and np.allclose(J0.reshape(6, 6, -1)[3], 0.0)


def _frame(body, ch, rng):
    V = body.pose(None, ch).vertices
    z, _ = render_depth(V, body.decimated.faces, INTR, CAM, cull_backfaces=True)
    grid = frame_grid(z, INTR, CAM)
    pts = grid.points[grid.valid]
    data = pts[rng.choice(len(pts), 200, replace=False)]
    return z, FrameData.make(grid, data, np.ones(len(data)), INTR, CAM)


def test_the_orientation_term_drives_a_limb_depth_cannot_see(body, rig):
    """True pose: left forearm bent behind the back (hidden from the camera). Start: forearm
    straight. Depth alone cannot move it; the IMU term brings the forearm sensor onto the truth."""
    names = body.channel_names
    true = np.zeros(body.n_channels)
    true[names.index("lhumerus.ry")] = 1.2
    true[names.index("lradius.rz")] = -1.5
    start = true.copy()
    start[names.index("lradius.rz")] = 0.0
    rng = np.random.default_rng(1)
    _, fd = _frame(body, true, rng)
    sr = SensorRig.build(body)
    q_true = pose_sensor_orientations(body, None, true)[0]
    act = np.array([i for i, n in enumerate(names) if n.split(".")[0] in ("root", "lhumerus", "lradius", "thorax")])
    o = OptimOptions(iterations=10)
    w = np.full(6, 0.002)
    r = optimize_pose_imu(rig, start, fd, sensors=sr, q_target=q_true, weights=w, active=act, options=o)
    r0 = optimize_pose_imu(rig, start, fd, sensors=sr, q_target=q_true, weights=np.zeros(6), active=act, options=o)

    def forearm_err(ch):
        q = sr.orientations(rig.transforms(ch)[0])
        return np.degrees(rot.angle_between(q[1], q_true[1]))

    assert forearm_err(start) > 60.0
    assert forearm_err(r.channels) < 5.0  # the IMU's own accuracy is a few degrees: the term is not the limit
    assert forearm_err(r0.channels) > 30.0  # depth alone leaves the hidden forearm where it was
    assert r.energy < 0.05  # and the depth fit stays good


def test_fusion_options_and_validation(body):
    assert fusion_options(mode="select") == FusionOptions(lookup="hybrid", orientation=False)
    assert fusion_options(mode="energy").lookup == "depth" and fusion_options(mode="energy").orientation
    with pytest.raises(ParameterError):
        fusion_options(mode="late")
    db = build_posedb(_clips(actors=("bk",)), body, None, rate=10.0, render_offset=False)
    with pytest.raises(ParameterError):
        FusionTracker(body, None, db, INTR, CAM, options=FusionOptions(lookup="magic"))


def _clips(cls="kickLFront1Reps", actors=("bk", "dg", "mm", "tr")):
    """The bundled clips of one class by the other actors (the test actor bd is held out)."""
    from motionfusion.datasets import bundled_clips
    from motionfusion.io.asf_amc import read_amc, read_asf

    return [read_amc(r["path"], read_asf(r["asf_path"])) for r in bundled_clips()
            if r["hdm05_class"] == cls and r["actor"] in actors]


def _kick_sequence(body, hdm05_bd, n):
    """Database of the other actors' kicks, ``n`` frames (every 4th) of bd's kick on the body seen
    from 3 m in front, and the exact IMU orientations."""
    db = build_posedb(_clips(), body, None, rate=15.0)
    bm = retarget(hdm05_bd[1], body)
    ch = bm.channels[60:60 + n * 4:4]
    yaw, root = ch[0, body.channel_names.index("root.rz")], ch[0, :3]
    cam = look_at([root[0] + 3.0 * np.cos(yaw), root[1] + 3.0 * np.sin(yaw), 1.1], [root[0], root[1], 0.95])
    depth = np.stack([render_depth(body.pose(None, c).vertices, body.decimated.faces, INTR, cam,
                                   cull_backfaces=True)[0] for c in ch])
    seq = DepthSequence(depth, INTR, rate=30.0, pose=cam)
    return db, bm, ch, seq, pose_sensor_orientations(body, None, ch)


def test_track_fused_follows_a_held_out_motion(body, hdm05_bd):
    """8 frames of actor bd's kick, database from the other actors' kicks (bd held out), exact IMUs;
    the fused tracker stays within a few centimetres of the truth and reports which lookup won."""
    from motionfusion.tracking.tracker import TrackerOptions

    db, bm, ch, seq, q = _kick_sequence(body, hdm05_bd, 8)
    opts = fusion_options(mode="both", tracker=TrackerOptions(floor=None))
    res = track_fused(seq, body, None, db, q, options=opts, calibration_pose=bm.channels[60], q_calibration=q[0])
    J = body.pose(None, ch).joint_positions
    idx = [body.bone_index(n) for n in THESIS_JOINTS]
    err = np.linalg.norm(res.joints[:, idx] - J[:, idx], axis=-1).mean(axis=1)
    assert not res.failed.any()
    assert np.mean(err) < 0.06  # 6 cm: a kick held out from a 4-actor database of kicks
    assert len(res.meta["fusion"]["lookup"]) == 8
    assert set(res.meta["fusion"]["lookup"]) <= {"depth", "inertial"}
    assert res.mode == "fusion-hybrid+orientation"


def test_fusion_tracker_starts_where_the_depth_tracker_does(body, hdm05_bd, monkeypatch):
    """The fused tracker's tracked hypothesis starts by the depth tracker's rule (trunk
    extrapolated, limbs as they were: ``tracker.start_pose``), with the depth tracker's options."""
    import motionfusion.tracking.fusion as Fu
    from motionfusion.tracking.tracker import TrackerOptions

    calls = []
    real = Fu.start_pose
    monkeypatch.setattr(Fu, "start_pose", lambda *a, **k: (calls.append(k), real(*a, **k))[1])
    db, bm, ch, seq, q = _kick_sequence(body, hdm05_bd, 3)
    opts = fusion_options(mode="both", tracker=TrackerOptions(floor=None, extrapolate=0.5, extrapolate_limbs=0.25))
    track_fused(seq, body, None, db, q, options=opts, calibration_pose=bm.channels[60], q_calibration=q[0])
    assert calls and all(c == {"trunk": 0.5, "limbs": 0.25} for c in calls)
