"""Depth + IMU fusion tracker (thesis ch. 6, Table 6.1 / Figure 6.8) on synthetic D1–D6 sequences.

Material (nothing flatters the tracker):

* **Test actor** ``mm`` of HDM05 (and CMU subject 13 for the jumping jacks of D3), retargeted on
  a body of shape φ_test (+1σ, −1σ, +0.5σ on the first three components), rendered with the
  **full** mesh (13,492 vertices) by a Kinect-v1-like 320×240 camera with the structured-light
  noise model, floor plane in the scene (removed by the known floor plane). The trackers fit the
  **decimated** mesh.
* **IMUs**: the ``thesis-ch6`` layout simulated at 120 Hz on the body, Xsens-like sensor noise,
  orientations **re-estimated by our filter** from the noisy acc/gyr/mag
  (:func:`motionfusion.sensors.imu_realism.realistic_imu`); 3 s of standing still in the first
  frame's pose precede each clip (the filter converges, and the calibration of
  :mod:`motionfusion.tracking.imu_calibration` is estimated on the last 1.5 s of it with the
  first frame's true pose as the standing pose, the magnetic North turned by 40° against the
  world so the earth frame must really be calibrated).
* **Pose database**: every HDM05 clip of the other four actors (bd, bk, dg, tr), 10 Hz, on the
  same φ_test (the thesis recomputes its DB per actor); CMU 13 and actor mm are never in it.
* **ε̄** (eq. 6.6) from the first 10 frames of D1 of the same subject.

Sequences (proxies for Table 6.1 where HDM05 lacks the motion):
D1 arm rotations, bending, grabbing (rotateArmsBothBackward, depositFloorR, grabHighR);
D2 kicking, fast arms, jumping (kickLFront, throwBasketball, hopBothLegs);
D3 jumping jacks (CMU 13_29) and squats (squat1Reps);
D4 arms touching the body (elbowToKnee, two takes);
D5 sneaking forward (two takes) with the camera at the side (``--camera-azimuth 90``);
D6 jogging in a circle and side twists (CMU 13_29), the camera 3.8 m away along the minor axis of
the path (the circle stays in view), so the person faces every direction, back included.

Variants (Figure 6.8): ``baak`` depth only (generic mean body, depth heading, dDB, every
parameter optimized), ``dDB``, ``iDB``, ``hDB`` (thesis fusion), ``hDB+orient`` (selection and
the IMU orientation term), ``dDB+orient`` (orientation term without the selection). With the
thesis's τ₁ = 1.15, τ₂ = 4.0 and additionally ``hDB-tuned`` / ``hDB+orient-tuned``: τ₁, τ₂ chosen
**leave-one-sequence-out** — for each sequence, the grid point that minimizes, over the *other*
five sequences' frames, the error of the hypothesis eq. 6.8 selects (placed χ_I^DB vs χ_S^DB of
the hDB run) — then tracked (``tau_loso`` in the JSON). The orientation weight λ_o and α are
fixed (0.002 m², 0.5), not tuned on these sequences.
Joint error: mean Euclidean distance over the thesis's 16 joints (lower/middle/upper back, head,
shoulders, elbows, wrists, hips, knees, ankles), after subtracting each joint's mean offset in the
local frame of the true joint's bone (thesis §6.6 / §5.3), in mm.

Run: ``python benchmarks/bench_fusion.py [--frames 90] [--variants ...]``; the last line is JSON.
Pinned to one core (os.sched_setaffinity).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from motionfusion import rotations as rot  # noqa: E402
from motionfusion.body import load, retarget  # noqa: E402
from motionfusion.body.recording import camera_intrinsics  # noqa: E402
from motionfusion.io.asf_amc import read_asf, read_amc  # noqa: E402
from motionfusion.motion import Motion  # noqa: E402
from motionfusion.sensors.depth_camera import look_at  # noqa: E402
from motionfusion.sensors.imu_realism import orientation_error_deg, realistic_imu  # noqa: E402
from motionfusion.tracking.extrema import frame_grid, geodesic_extrema  # noqa: E402
from motionfusion.tracking.fusion import FusionOptions, FusionTracker  # noqa: E402
from motionfusion.tracking.posedb import build_posedb  # noqa: E402
from motionfusion.tracking.tracker import Tracker, TrackerOptions  # noqa: E402
from motionfusion.tracking.imu_calibration import (apply_imu_calibration, estimate_imu_calibration,  # noqa: E402
                                                   imu_at_times)
from motionfusion.tracking.inertial import extrema_reference, sensor_order  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
HDM = DATA / "mocap_hdm05_cut"
CMU = DATA / "mocap_cmu_exercises"
TEST_ACTOR = "mm"
DB_ACTORS = ("bd", "bk", "dg", "tr")
PHI_SIGMA = (1.0, -1.0, 0.5)
EARTH_YAW = np.radians(40.0)
STILL_S = 3.0
JOINTS = ("lowerback", "upperback", "thorax", "head", "lhumerus", "rhumerus", "lradius", "rradius", "lwrist", "rwrist",
          "lfemur", "rfemur", "ltibia", "rtibia", "lfoot", "rfoot")

# name → (clips [(source, class or file[, take or frame range])], camera azimuth in degrees from the first
# frame's front (None: along the minor axis of the root path, so that a circle stays in view)[, distance m])
SEQUENCES = {
    "D1": ([("hdm", "rotateArmsBothBackward1Reps"), ("hdm", "depositFloorR"), ("hdm", "grabHighR")], 0.0),
    "D2": ([("hdm", "kickLFront1Reps"), ("hdm", "throwBasketball"), ("hdm", "hopBothLegs1hops")], 0.0),
    "D3": ([("cmu", "13_29.amc", (1, 468)), ("hdm", "squat1Reps")], 0.0),
    "D4": ([("hdm", "elbowToKnee1RepsLelbowStart"), ("hdm", "elbowToKnee1RepsLelbowStart", 1)], 0.0),
    "D5": ([("hdm", "sneak2StepsLStart"), ("hdm", "sneak2StepsLStart", 1)], 90.0),
    "D6": ([("hdm", "jogLeftCircle4StepsRstart"), ("cmu", "13_29.amc", (469, 1212))], None, 3.8),
}
#: variant → FusionOptions fields (None: the depth tracker alone, generic mean body)
VARIANTS = {
    "baak": None,
    "dDB": dict(lookup="depth"),
    "iDB": dict(lookup="inertial"),
    "hDB": dict(lookup="hybrid"),
    "hDB+orient": dict(lookup="hybrid", orientation=True),
    "dDB+orient": dict(lookup="depth", orientation=True),
}
TRACKER = TrackerOptions(floor="fit")


def hdm_clip(cls, actor, take=0):
    files = sorted((HDM / "amc" / cls).glob(f"HDM_{actor}_*.amc"))
    return read_amc(files[take], read_asf(HDM / "asf" / f"HDM_{actor}.asf"), rate=120.0)


def source_motion(spec, frames_each):
    if spec[0] == "hdm":
        m = hdm_clip(spec[1], TEST_ACTOR, spec[2] if len(spec) > 2 else 0)
    else:
        m = read_amc(CMU / spec[1], read_asf(CMU / "13.asf"), rate=120.0)
        a, b = spec[2]
        m = m[a - 1:b]
    n = min(m.n_frames, frames_each * 4)
    return m[:n]


def build_database(body, phi, rate=10.0):
    """The depth tracker's pose database on the body φ: every HDM05 clip of the DB actors at ``rate``."""
    motions = []
    for cls_dir in sorted((HDM / "amc").iterdir()):
        for actor in DB_ACTORS:
            for f in sorted(cls_dir.glob(f"HDM_{actor}_*.amc")):
                motions.append(read_amc(f, read_asf(HDM / "asf" / f"HDM_{actor}.asf"), rate=120.0))
    return build_posedb(motions, body, phi, rate=rate)


def joint_error_mm(body, phi_est, ch_est, truth_joints, truth_q):
    """Thesis §6.6: 16 joints, per-joint mean offset in the true bone's local frame removed."""
    sk = body.skeleton(phi_est)
    _, p = sk.forward_kinematics(ch_est)
    idx = [body.bone_index(n) for n in JOINTS]
    d = p[:, idx] - truth_joints[:, idx]  # failed frames (NaN) are left out
    local = rot.rotate(rot.conjugate(truth_q[:, idx]), d)
    ok = np.all(np.isfinite(local), axis=(1, 2))
    off = np.mean(local[ok], axis=0)
    d = d - rot.rotate(truth_q[:, idx], off)
    return np.linalg.norm(d, axis=-1).mean(axis=1) * 1000.0


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def join_clips(body, parts, blend: int = 30) -> np.ndarray:
    """Concatenate clips on the body skeleton: each clip turned and moved so its first frame
    continues the previous clip's last heading and position, with a linear blend of ``blend``
    frames between them (angle differences wrapped)."""
    names = body.channel_names
    rz, tx, ty = (names.index(c) for c in ("root.rz", "root.tx", "root.ty"))
    ch = parts[0].copy()
    for c in parts[1:]:
        c = c.copy()
        dyaw = _wrap(ch[-1, rz] - c[0, rz])
        R = np.array([[np.cos(dyaw), -np.sin(dyaw)], [np.sin(dyaw), np.cos(dyaw)]])
        xy = c[:, [tx, ty]] - c[0, [tx, ty]]
        c[:, [tx, ty]] = xy @ R.T + ch[-1, [tx, ty]]
        c[:, rz] += dyaw
        d = c[0] - ch[-1]
        rot_cols = np.array([not n.split(".")[1].startswith("t") for n in names])
        d[rot_cols] = _wrap(d[rot_cols])
        w = np.linspace(0, 1, blend + 2)[1:-1, None]
        ch = np.concatenate([ch, ch[-1] + w * d, ch[-1] + d + (c - c[0])])
    return ch


def render(body, phi, channels, cam, intr, seed):
    """Depth (N, H, W) of the full mesh + floor with structured-light noise; true joints and bone rotations."""
    from motionfusion.body.recording import floor_mesh, noise_model
    from motionfusion.sensors.depth_noise import simulate_depth_sensor
    from motionfusion.sensors.raster import render_depth

    posed = body.pose(phi, channels, mesh="full")
    faces = body.full.faces
    Vf, Ff = floor_mesh(np.nanmean(posed.joint_positions[:, 0], axis=0))
    allf = np.concatenate([faces, Ff + posed.vertices.shape[1]])
    rng = np.random.default_rng(seed)
    model = noise_model("structured-light")
    depth = np.empty((channels.shape[0],) + intr.shape)
    for n in range(channels.shape[0]):
        d, _ = render_depth(np.concatenate([posed.vertices[n], Vf]), allf, intr, cam, cull_backfaces=True)
        depth[n] = simulate_depth_sensor(d, intr, model, rng)
    return depth, posed.joint_positions, posed.bone_rotations


def make_sequence(name, body, phi, frames_each, seed):
    specs, azimuth = SEQUENCES[name][:2]
    distance = SEQUENCES[name][2] if len(SEQUENCES[name]) > 2 else 3.2
    ch = join_clips(body, [retarget(source_motion(s, frames_each), body, phi).channels for s in specs])
    sk = body.skeleton(phi)
    # standing still before the motion: the first pose held for STILL_S seconds
    n_still = int(STILL_S * 120)
    still = Motion(sk, np.concatenate([np.repeat(ch[:1], n_still, axis=0), ch]), 120.0, name=name)
    imu, exact = realistic_imu(still, sensors="thesis-ch6", earth_yaw=EARTH_YAW, rng=np.random.default_rng(seed),
                               return_exact=True)
    err = orientation_error_deg(imu, exact, earth_yaw=EARTH_YAW)[n_still:]
    # depth at 30 Hz: every 4th body frame
    ch30 = ch[::4]
    J = body.pose(phi, ch[0]).joint_positions
    lf, rf = body.bone_index("lfemur"), body.bone_index("rfemur")
    fwd = np.cross(J[lf] - J[rf], [0.0, 0.0, 1.0])
    fwd /= np.linalg.norm(fwd)
    roots = body.pose(phi, ch[::8]).joint_positions[:, 0]
    centre = np.nanmean(roots, axis=0)
    if azimuth is None:  # look along the minor principal axis of the walked path, at its middle
        centre[:2] = 0.5 * (np.nanmin(roots[:, :2], axis=0) + np.nanmax(roots[:, :2], axis=0))
        xy = roots[:, :2] - centre[:2]
        w, V = np.linalg.eigh(xy.T @ xy)
        fwd = np.array([V[0, 0], V[1, 0], 0.0])
    else:
        fwd = rot.rotate(rot.from_axis_angle([0.0, 0.0, 1.0], np.radians(azimuth)), fwd)
    target = np.array([centre[0], centre[1], 0.95])
    eye = target + distance * fwd
    eye[2] = 1.1
    cam = look_at(eye, target)
    intr = camera_intrinsics("kinect1-320")
    depth, joints, bone_q = render(body, phi, ch30, cam, intr, seed)
    # IMU orientations at the depth frames (IMU clock: the clip starts at STILL_S)
    t_imu = np.arange(imu.n_samples) / imu.rate
    t_depth = STILL_S + np.arange(ch30.shape[0]) / 30.0
    names = imu.names
    win = slice(int((STILL_S - 1.5) * 120), n_still)
    cal = estimate_imu_calibration(imu.q[win], names, body, ch[0], phi=phi, max_spread_deg=10.0)
    q_world = apply_imu_calibration(imu.q, names, cal)
    order = sensor_order(names)
    q_frames = imu_at_times(q_world[:, order], t_imu, t_depth)
    yaw_err = abs(_wrap(np.radians(cal.meta["yaw_deg"]) - EARTH_YAW))
    return dict(depth=depth, intr=intr, cam=cam, q=q_frames, q_cal=q_world[n_still - 1, order], cal_pose=ch[0],
                joints=joints, q_truth=bone_q, imu_err_deg=float(np.nanmean(err)),
                cal_yaw_err_deg=float(np.degrees(yaw_err)))


def track(seq, body, phi_track, db, variant, eps_ref, **override):
    """(channels (N, C), per-frame fusion info or None, seconds) of one variant on one sequence."""
    kw = VARIANTS[variant]
    kw = None if kw is None else {**kw, **override}
    infos = []
    t0 = time.perf_counter()
    if kw is None:
        tr = Tracker(body, phi_track, db, seq["intr"], seq["cam"], options=TRACKER)
        res = [tr.step(z) for z in seq["depth"]]
    else:
        opts = FusionOptions(tracker=TRACKER, **kw)
        tr = FusionTracker(body, phi_track, db, seq["intr"], seq["cam"], options=opts, eps_ref=eps_ref,
                           calibration_pose=seq["cal_pose"], q_calibration=seq["q_cal"])
        res = []
        for n in range(seq["depth"].shape[0]):
            r, info = tr.step(seq["depth"][n], seq["q"][n])
            res.append(r)
            infos.append(info)
    dt = time.perf_counter() - t0
    ch = np.stack([r.channels for r in res])
    return ch, infos or None, dt


def hypothesis_errors(body, phi, infos, seq):
    """Per frame: raw 16-joint error (mm) of the placed depth and inertial hypotheses, ε and Δ."""
    idx = [body.bone_index(n) for n in JOINTS]
    sk = body.skeleton(phi)
    out = []
    for key in ("chi_depth", "chi_inertial"):
        ch = np.stack([getattr(i, key) if getattr(i, key) is not None else np.full(body.n_channels, np.nan)
                       for i in infos])
        _, p = sk.forward_kinematics(np.nan_to_num(ch))
        e = np.linalg.norm(p[:, idx] - seq["joints"][:, idx], axis=-1).mean(axis=1) * 1000.0
        out.append(np.where(np.all(np.isfinite(ch), axis=1), e, np.inf))
    return out[0], out[1], np.array([i.eps for i in infos]), np.array([i.delta for i in infos])


TAU1_GRID = np.array([0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.15, 1.3, 1.5, 2.0, np.inf])
TAU2_GRID = np.array([0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 4.0, np.inf])


def tune_taus(stats):
    """(τ₁, τ₂) minimizing the mean error of the hypothesis eq. 6.8 selects, over the given frames."""
    eD = np.concatenate([s[0] for s in stats])
    eI = np.concatenate([s[1] for s in stats])
    eps = np.concatenate([s[2] for s in stats])
    dl = np.concatenate([s[3] for s in stats])
    best = (np.inf, 1.15, 4.0)
    for t1 in TAU1_GRID:
        for t2 in TAU2_GRID:
            sel = (eps < t1) & (dl < t2)
            e = np.where(sel, eD, eI)
            m = float(np.mean(np.minimum(e, 1000.0)))
            if m < best[0] - 1e-9:
                best = (m, float(t1), float(t2))
    return best[1], best[2]


def subject_eps_ref(seq, body, phi, db):
    """ε̄ of the subject: geodesic extrema distances of the first 10 frames of a frontal sequence."""
    tr = Tracker(body, phi, db, seq["intr"], seq["cam"], options=TRACKER)
    geo = []
    for z in seq["depth"][:10]:
        g = frame_grid(z, seq["intr"], seq["cam"], tr.foreground(z), options=TRACKER.extrema)
        ex = geodesic_extrema(z, seq["intr"], seq["cam"], grid=g, label=False, options=TRACKER.extrema)
        geo.append(np.pad(ex.geodesic[:5], (0, 5 - min(5, len(ex.geodesic))), constant_values=np.nan))
    return extrema_reference(geo)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60, help="depth frames (30 Hz) per clip of a sequence")
    ap.add_argument("--sequences", nargs="*", default=list(SEQUENCES))
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-tune", dest="tune", action="store_false",
                    help="skip the leave-one-sequence-out tuning of τ₁, τ₂ (hDB-tuned, hDB+orient-tuned)")
    a = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    if not HDM.is_dir():
        print(json.dumps({"skipped": f"no data at {HDM}"}))
        return 0
    body = load()
    phi = np.zeros(body.n_shape)
    phi[:len(PHI_SIGMA)] = np.asarray(PHI_SIGMA) * body.shape_std[:len(PHI_SIGMA)]
    t = time.perf_counter()
    db = build_database(body, phi)
    db_generic = build_database(body, None)
    print(f"pose database: {db.n_poses} poses ({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    seqs = {}
    for name in a.sequences:
        t = time.perf_counter()
        seqs[name] = make_sequence(name, body, phi, a.frames, a.seed)
        print(f"{name}: {seqs[name]['depth'].shape[0]} frames, IMU filter error {seqs[name]['imu_err_deg']:.1f}°, "
              f"calibration yaw error {seqs[name]['cal_yaw_err_deg']:.2f}° ({time.perf_counter() - t:.1f} s)",
              file=sys.stderr)
    ref_seq = seqs.get("D1") or next(iter(seqs.values()))
    eps_ref = subject_eps_ref(ref_seq, body, phi, db)
    tuned = [v + "-tuned" for v in ("hDB", "hDB+orient") if v in a.variants and "hDB" in a.variants and a.tune]
    results = {v: {} for v in list(a.variants) + tuned}
    hdb_stats = {}
    failed = {v: {} for v in results}  # frames without a pose (no person found): left out of the mean
    frames_total = 0
    time_total = {v: 0.0 for v in results}
    extra = {v: {} for v in results}
    for name, s in seqs.items():
        for v in a.variants:
            generic = v == "baak"
            ch, infos, dt = track(s, body, None if generic else phi, db_generic if generic else db, v, eps_ref)
            err = joint_error_mm(body, None if generic else phi, ch, s["joints"], s["q_truth"])
            results[v][name] = round(float(np.nanmean(err)), 1)
            failed[v][name] = int(np.sum(~np.isfinite(err)))
            time_total[v] += dt
            if infos:
                extra[v][name] = {"inertial_share": round(float(np.mean([i.lookup == "inertial" for i in infos])), 3)}
            if v == "hDB":
                hdb_stats[name] = hypothesis_errors(body, phi, infos, s)
            print(f"  {name} {v}: {results[v][name]:.1f} mm, {len(ch) / dt:.1f} fps", file=sys.stderr)
        frames_total += s["depth"].shape[0]
    # τ₁, τ₂ tuned leave-one-sequence-out (on the other sequences' hypothesis errors), then tracked
    taus = {}
    for name, s in seqs.items():
        if not tuned:
            break
        others = [hdb_stats[n] for n in seqs if n != name]
        t1, t2 = tune_taus(others) if others else (1.15, 4.0)
        taus[name] = [t1, t2]
        for v in tuned:
            ch, infos, dt = track(s, body, phi, db, v[:-6], eps_ref, tau1=t1, tau2=t2)
            err = joint_error_mm(body, phi, ch, s["joints"], s["q_truth"])
            results[v][name] = round(float(np.nanmean(err)), 1)
            failed[v][name] = int(np.sum(~np.isfinite(err)))
            time_total[v] += dt
            extra[v][name] = {"inertial_share": round(float(np.mean([i.lookup == "inertial" for i in infos])), 3),
                              "tau1": t1, "tau2": t2}
            print(f"  {name} {v} (τ₁={t1}, τ₂={t2}): {results[v][name]:.1f} mm", file=sys.stderr)
    # table
    names = list(seqs)
    print(f"{'variant':<17}" + "".join(f"{n:>8}" for n in names) + f"{'mean':>8}{'D5/D6':>8}{'fps':>7}")
    out = {"joint_error_mm": results, "joint_error_mm_mean": {}, "joint_error_mm_hard": {}, "fps": {},
           "frames": frames_total,
           "imu_orientation_error_deg": {n: round(s["imu_err_deg"], 2) for n, s in seqs.items()},
           "calibration_yaw_error_deg": {n: round(s["cal_yaw_err_deg"], 3) for n, s in seqs.items()},
           "lookup_stats": extra, "database_poses": db.n_poses, "test_actor": TEST_ACTOR, "db_actors": list(DB_ACTORS)}
    out["tau_loso"] = taus
    out["failed_frames"] = failed
    for v in results:
        e = [results[v][n] for n in names]
        hard = [results[v][n] for n in ("D5", "D6") if n in results[v]]
        out["joint_error_mm_mean"][v] = round(float(np.mean(e)), 1)
        out["joint_error_mm_hard"][v] = round(float(np.mean(hard)), 1) if hard else None
        out["fps"][v] = round(frames_total / time_total[v], 1)
        print(f"{v:<17}" + "".join(f"{x:>8.1f}" for x in e) + f"{out['joint_error_mm_mean'][v]:>8.1f}"
              f"{(out['joint_error_mm_hard'][v] or float('nan')):>8.1f}{out['fps'][v]:>7.1f}")
    if "hDB" in results and "dDB" in results and "iDB" in results:
        out["hDB_better_than_dDB_and_iDB"] = {n: bool(results["hDB"][n] < min(results["dDB"][n], results["iDB"][n]))
                                              for n in names}
    if "baak" in results and "hDB" in results and out["joint_error_mm_hard"].get("baak"):
        out["hard_ratio_hDB_vs_baak"] = round(out["joint_error_mm_hard"]["hDB"] / out["joint_error_mm_hard"]["baak"], 3)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
