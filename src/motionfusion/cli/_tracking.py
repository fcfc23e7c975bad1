"""CLI verbs — the personalized depth tracker (thesis §5.3): posedb build, track, extrema,
evaluate-tracking, calibrate-tracker."""
from __future__ import annotations

import json
from pathlib import Path

from ._common import UserError, action, count_arg, kv_rows, log, print_table, verb_group

EXAMPLES = {
    "posedb": "motionfusion posedb build ../shared/data/mocap_hdm05_cut/labels.csv --exclude-actor tr --shape SHAPE.h5 -o posedb.h5",
    "track": "motionfusion track seq.h5 --shape SHAPE.h5 --posedb posedb.h5 -o track.h5 --preview track.gif",
    "extrema": "motionfusion extrema ../shared/data/depth_kinect_skeltrack/depth-1028894671.u16 --format json",
    "evaluate-tracking": "motionfusion evaluate-tracking track.h5 --truth seq.h5 --format json --plot eval/",
    "calibrate-tracker": "motionfusion calibrate-tracker track.h5 mocap.amc --joint lwrist -o calibration.json",
}


def _check_outputs(a, *paths):
    from ..io.atomic import check_new

    check_new([p or None for p in paths], force=getattr(a, "force", False))


def _phi(a, body):
    from ..shape.io import load_shape_arg

    return load_shape_arg(a.shape, body)


def _read_seq(a, path=None):
    from ..io.depth import read_depth

    seq = read_depth(path or a.sequence, camera=a.camera, size=a.size, rate=a.rate)
    if getattr(a, "max_frames", None) is not None:
        seq = seq[: a.max_frames]
    return seq


def cmd_posedb_build(a) -> int:
    import numpy as np

    from ..body import load
    from ..io.formats import load_clip
    from ..retrieval.database import read_clip_list
    from ..tracking.posedb import build_posedb, write_posedb

    _check_outputs(a, a.output)
    rows = read_clip_list(a.clips, "file")
    if a.exclude_actor:
        ex = set(a.exclude_actor.split(","))
        rows = [r for r in rows if r.get("actor", "") not in ex]
        if not rows:
            raise UserError(f"{a.clips}: no clips left after --exclude-actor {a.exclude_actor}")
    motions = []
    for r in rows:
        m = load_clip(r)
        m.meta.setdefault("source", r["file"])
        motions.append(m)
    body = load()
    phi = _phi(a, body)
    db = build_posedb(motions, body, phi, rate=a.rate, max_poses=a.max_poses, progress=True)
    write_posedb(a.output, db, force=a.force, sources=[a.clips] + ([a.shape] if a.shape else []))
    log(f"wrote {a.output}")
    print_table(kv_rows({"poses": db.n_poses, "clips": len(db.clip_names), "rate_hz": db.rate,
                         "shape": a.shape or "mean body", "phi_norm_m": round(float(np.linalg.norm(phi)), 4),
                         "centre_offset_m": [round(float(x), 4) for x in db.centre_offset]}), a.format)
    return 0


def cmd_track(a) -> int:
    import numpy as np

    from ..body import load
    from ..tracking.io import write_track
    from ..tracking.posedb import read_posedb
    from ..tracking.tracker import WINNERS, TrackerOptions, track

    _check_outputs(a, a.output, a.preview, a.rrd)
    body = load()
    phi = _phi(a, body)
    db = read_posedb(a.posedb)
    if db.phi.shape != phi.shape or not np.allclose(db.phi, phi, atol=1e-6):
        msg = f"{a.posedb} was built for another body shape than --shape {a.shape or '(mean body)'}"
        if not a.allow_shape_mismatch:
            raise UserError(msg + "; rebuild it with `posedb build --shape`, or pass --allow-shape-mismatch")
        log("warning: " + msg)
    seq = _read_seq(a)
    if a.imu is not None:  # depth + IMU fusion (thesis ch. 6): cli/_fusion.py
        from ._fusion import run_track_fused
        return run_track_fused(a, seq, body, phi, db)
    res = track(seq, body, phi, db, options=TrackerOptions(mode=a.mode), progress=True)
    write_track(a.output, res, body=body, force=a.force, sources=[a.sequence, a.posedb])
    log(f"wrote {a.output}")
    if a.preview:
        from ..viz.tracking import save_track_preview

        save_track_preview(a.preview, seq, res, body, force=a.force, max_frames=a.preview_frames)
        log(f"wrote {a.preview}")
    if a.rrd:
        from ..viz.tracking import save_rerun

        save_rerun(a.rrd, seq, res, body, force=a.force)
        log(f"wrote {a.rrd}")
    ok = ~res.failed
    vis = np.nanmean(res.visibility[ok], axis=0) if ok.any() else np.full(5, np.nan)
    from ..body.model import PART_NAMES

    row = {"frames": res.n_frames, "failed": int(res.failed.sum()), "lost": int(res.lost.sum()),
           "fps": round(float(res.n_frames / max(res.seconds.sum(), 1e-9)), 1),
           "energy_mm": round(float(np.nanmean(res.energy) * 1000), 2) if ok.any() else float("nan"),
           **{f"won_{w}": int(np.sum(res.winner == i)) for i, w in enumerate(WINNERS) if w != "none"},
           **{f"visible_{p}": round(float(v), 3) for p, v in zip(PART_NAMES, vis)}}
    print_table([row], a.format)
    return 0


def cmd_extrema(a) -> int:
    from ..tracking.extrema import ExtremaOptions, geodesic_extrema
    from ..tracking.tracker import Foreground, default_camera_pose

    seq = _read_seq(a, a.depth)
    pose = seq.pose if seq.pose is not None else default_camera_pose()
    seg = Foreground(seq.intrinsics, pose)  # the tracker's segmentation: floor removed where one is seen
    out = []
    for i in range(seq.n_frames):
        z = seq.frame(i)
        ex = geodesic_extrema(z, seq.intrinsics, pose, seg(z), options=ExtremaOptions())
        rec = {"frame": i, "extrema": ex.to_json(), "person": bool(len(ex.points))}
        if not len(ex.points):
            log(f"frame {i}: no person in the depth frame (no foreground blob)")
        out.append(rec)
    if a.format == "json":
        print(json.dumps(out, indent=1))
    else:
        rows = [{"frame": r["frame"], "label": e["label"] or "-", "u": e["u"], "v": e["v"],
                 "x": e["xyz"][0], "y": e["xyz"][1], "z": e["xyz"][2], "geodesic_m": e["geodesic_m"],
                 "border": e["border"]} for r in out for e in r["extrema"]]
        rows += [{"frame": r["frame"], "label": "(no person)"} for r in out if not r["person"]]
        print_table(rows, a.format)
    return 0


def _truth_of(a, res):
    """(joints (N, B, 3), rotations (N, B, 4), bone names, depth sequence or None) of --truth."""
    import numpy as np

    from ..io import hdf5

    p = Path(a.truth)
    is_rec = False
    if p.suffix.lower() in (".h5", ".hdf5"):
        with hdf5.open_hdf5(p) as f:
            is_rec = "depth" in f and "truth" in f["depth"]
    if is_rec:
        from ..body.recording import read_recording

        rec = read_recording(p)
        if rec.motion is None:
            raise UserError(f"{p}: the recording has no /motion group (truth bone rotations)")
        q, _ = rec.motion.forward_kinematics()
        return rec.joints, q, list(rec.motion.skeleton.names), rec.sequence
    from ..io.formats import load_motion

    m = load_motion(p, asf=a.asf)
    if abs(m.rate - res.rate) > 1e-6:
        m = m.resample(res.rate)
    q, J = m.forward_kinematics()
    if a.calibration:
        from ..sensors.calibration import Calibration

        c = Calibration.read(a.calibration)
        k = int(round(c.offset_s * res.rate))  # tracker frame i ↔ mocap frame i + k
        idx = np.arange(res.n_frames) + k
        okk = (idx >= 0) & (idx < len(J))
        Jn = np.full((res.n_frames,) + J.shape[1:], np.nan)
        Qn = np.tile(np.array([1.0, 0, 0, 0]), (res.n_frames, J.shape[1], 1))
        Jn[okk], Qn[okk] = J[idx[okk]], q[idx[okk]]
        J, q = Jn, Qn
    return J, q, list(m.skeleton.names), None


def cmd_evaluate_tracking(a) -> int:
    import dataclasses

    import numpy as np

    from ..body import load
    from ..evaluation.tracking import evaluate_tracking
    from ..tracking.io import read_track

    res = read_track(a.track)
    J, q, names, depth = _truth_of(a, res)
    if a.depth:
        depth = _read_seq(a, a.depth)
    if a.calibration:
        from ..sensors.calibration import Calibration

        c = Calibration.read(a.calibration)
        res = dataclasses.replace(res, joints=c.apply_points(res.joints))
    if len(J) < res.n_frames:
        raise UserError(f"{a.truth}: {len(J)} truth frames for {res.n_frames} tracked frames")
    body = load()
    out = evaluate_tracking(res, J, q, names, body=body, depth=depth,
                            normalize=None if a.normalize == "auto" else a.normalize == "on", progress=True)
    if a.plot:
        from ..viz.tracking import plot_tracking_errors

        files = plot_tracking_errors(a.plot, out, force=a.force, title=Path(a.track).name)
        log("wrote " + ", ".join(str(f) for f in files))
    if a.format == "json":
        print(json.dumps(out))
    else:
        summary = {k: out[k] for k in ("joint_error_mm", "surface_error_q97_mm", "frames", "failed_frames",
                                       "lost_frames", "normalized")}
        rows = kv_rows(summary) + [{"field": f"joint {k}", "value": v} for k, v in out["per_joint_mm"].items()]
        print_table(rows, a.format)
    return 0


def cmd_calibrate_tracker(a) -> int:
    import numpy as np

    from ..evaluation.calibration import calibrate_trajectories
    from ..evaluation.tracking import semantic_joints
    from ..io.atomic import atomic_path
    from ..io.formats import load_motion
    from ..tracking.io import read_track

    _check_outputs(a, a.output)
    res = read_track(a.track)
    m = load_motion(a.mocap, asf=a.asf)
    q, J = m.forward_kinematics()
    nk, Pk, _ = semantic_joints(res.bone_names, res.joints)
    nm, Pm, _ = semantic_joints(list(m.skeleton.names), J)
    if a.joint not in nk or a.joint not in nm:
        raise UserError(f"--joint {a.joint}: not in both skeletons; have {', '.join(n for n in nk if n in nm)}")
    tb = Pk[:, nk.index(a.joint)]
    ta = Pm[:, nm.index(a.joint)]
    c = calibrate_trajectories(ta, m.rate, tb, res.rate, a="mocap", b="tracker", max_lag_s=a.max_lag)
    if a.output:
        with atomic_path(a.output, force=a.force) as tmp:
            Path(tmp).write_text(c.to_json())
        log(f"wrote {a.output}")
    print_table(kv_rows({"offset_s": round(c.offset_s, 4), "q_mocap_tracker": np.round(c.q_a_b, 6).tolist(),
                         "t_mocap_tracker_m": np.round(c.t_a_b, 4).tolist(), "rms_mm": round(c.meta["rms_m"] * 1000, 2),
                         "pairs": c.meta["pairs"]}), a.format)
    return 0


def _depth_opts(sp):
    sp.add_argument("--camera", default=None, help="camera preset (kinect1, kinect1-320, sr4000) or intrinsics JSON")
    sp.add_argument("--size", default=None, help="frame size WxH of raw .u16 files (default: from the camera)")
    sp.add_argument("--rate", type=float, default=None, help="frame rate in Hz (default: the file's, else 30)")


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    bsub = verb_group(sub, "posedb", "Pose database of the depth tracker (thesis §5.3).", EXAMPLES["posedb"])
    sp = action(bsub, "build", "Retarget mocap clips onto the subject's body; end-effector features; k-d trees.",
                cmd_posedb_build, EXAMPLES["posedb"],
                description="Build the pose database: every clip of CLIPS.csv (columns: file relative to the CSV, "
                            "optional asf, actor, rate) resampled to --rate, retargeted onto the body of --shape, "
                            "thinned to --max-poses.")
    sp.add_argument("clips", help="CSV list of mocap clips (HDM05 labels.csv style)")
    sp.add_argument("--shape", default=None, help="SHAPE.h5 (shape fit), σ values or .npy φ; default: the mean body")
    sp.add_argument("--rate", type=float, default=30.0, help="sample poses at this rate (Hz, default 30)")
    sp.add_argument("--max-poses", type=count_arg, default=50_000, help="keep at most this many poses (default 50000)")
    sp.add_argument("--exclude-actor", default=None, help="comma-separated actors to leave out (evaluation)")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")

    sp = verb("track", "Track the full-body pose in every frame of a depth sequence (personalized hybrid tracker).",
              cmd_track)
    sp.add_argument("sequence", help="a `render` recording (.h5), a folder of 16-bit PNGs, raw .u16 frames or .npy")
    sp.add_argument("--shape", default=None, help="SHAPE.h5 of the subject (default: the mean body)")
    sp.add_argument("--posedb", required=True, help="POSEDB.h5 from `posedb build` for the same shape")
    _depth_opts(sp)
    sp.add_argument("--mode", choices=("fusion", "db", "opt"), default="fusion",
                    help="fusion (default), database pose only, or optimization from the previous frame only")
    sp.add_argument("--max-frames", type=count_arg, default=None, help="only the first N frames")
    sp.add_argument("--allow-shape-mismatch", action="store_true")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--preview", default=None, help="video of cloud + tracked mesh + skeleton (.gif, or .mp4 with imageio-ffmpeg)")
    sp.add_argument("--preview-frames", type=count_arg, default=150, help="at most this many frames in the preview")
    sp.add_argument("--rrd", default=None, help="rerun recording (.rrd; needs the [viewer] extra: rerun-sdk)")
    from ..tracking.fusion import add_fusion_args
    add_fusion_args(sp)  # --imu [IMU_FILE], --imu-offset, --imu-calibration, --imu-still, --fusion
    sp.add_argument("--force", action="store_true")

    sp = verb("extrema", "Labelled geodesic extrema (head, hands, feet) of every depth frame.", cmd_extrema)
    sp.add_argument("depth", help="depth frames: .u16 (see --size), PNG folder, .npy or .h5")
    _depth_opts(sp)
    sp.add_argument("--max-frames", type=count_arg, default=None, help="only the first N frames")

    sp = verb("evaluate-tracking", "Joint error (mm, 20 semantic joints) and surface error (97 % quantile) of a track.",
              cmd_evaluate_tracking)
    sp.add_argument("track", help="TRACK.h5 from `track`")
    sp.add_argument("--truth", required=True, help="the rendered recording (.h5) or a mocap file (AMC/BVH/.h5)")
    sp.add_argument("--asf", default=None, help="ASF skeleton of an AMC truth")
    sp.add_argument("--depth", default=None, help="depth frames for the surface error (default: the recording's)")
    _depth_opts(sp)
    sp.add_argument("--calibration", default=None, help="calibration JSON tracker → mocap (from calibrate-tracker)")
    sp.add_argument("--normalize", choices=("auto", "on", "off"), default="auto",
                    help="local offset normalization (auto: on when the truth has another skeleton)")
    sp.add_argument("--plot", default=None, help="folder for the error figures")
    sp.add_argument("--force", action="store_true")

    sp = verb("calibrate-tracker", "Clock offset (speed cross-correlation) and rigid transform (Kabsch) tracker → mocap.",
              cmd_calibrate_tracker)
    sp.add_argument("track", help="TRACK.h5")
    sp.add_argument("mocap", help="mocap file with the same motion (AMC/BVH/.h5)")
    sp.add_argument("--asf", default=None)
    sp.add_argument("--joint", default="lwrist", help="semantic joint whose trajectories are compared")
    sp.add_argument("--max-lag", type=float, default=5.0, help="largest clock offset searched (s)")
    sp.add_argument("-o", "--output", default=None, help="calibration JSON")
    sp.add_argument("--force", action="store_true")
