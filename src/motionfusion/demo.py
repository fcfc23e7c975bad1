"""The demo job behind ``make demo`` / ``motionfusion demo``: real HDM05 data shipped in the package.

1. Reads all 55 bundled HDM05 clips (ASF/AMC) and runs forward kinematics.
2. Checks the kinematic conventions against the C3D markers of the same take (the knee, ankle
   and elbow markers must sit a few centimetres from the joints).
3. Simulates the thesis's chapter-3 virtual IMUs on one clip, writes them to HDF5 and a PNG.
4. Converts a clip AMC → BVH → AMC and reports the joint-position difference.
5. Builds a retrieval database of four actors' clips and queries it with the fifth actor's
   clips (thesis ch. 3): the top matches of one query, and α, β, max F per feature.
6. Learns motion templates (thesis ch. 4) from the same four actors and classifies the fifth
   actor's clips.
7. Renders a few frames of a clip on the body model through a simulated Kinect (thesis ch. 5–6).
8. Reconstructs four of the fifth actor's clips online from noisy virtual body-worn sensors
   (4 accelerometers as Tautges 2011, or the 6 IMUs of DIP/TransPose/PIP) with a knowledge base
   of the other four actors (thesis §3.5), and writes a video of one against its truth.
"""
from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .datasets import bundled, bundled_clips
from .io import asf_amc, bvh, c3d, hdf5
from .sensors.virtual import simulate_imu
from .viz.imu import plot_imu

#: joint (bone whose tip is the joint) ↔ skin marker, for the C3D check
C3D_PAIRS = [("lfemur", "LKNE"), ("rfemur", "RKNE"), ("ltibia", "LANK"), ("rtibia", "RANK"),
             ("lhumerus", "LELB"), ("rhumerus", "RELB")]


def c3d_joint_marker_distances(motion, markers) -> dict:
    """Mean distance (mm) between FK joints (bone tips) and their skin markers, per pair."""
    tips = motion.tip_positions()
    n = min(motion.n_frames, markers.n_frames)
    out = {}
    for bone, mk in C3D_PAIRS:
        d = np.linalg.norm(tips[:n, motion.skeleton.index(bone)] - markers.get(mk)[:n], axis=1)
        out[f"{bone}-{mk}"] = float(np.nanmean(d) * 1000)
    return out


MARKER = ".motionfusion-demo"


def prepare_out_dir(out_dir, force: bool = False) -> Path:
    """Create the demo's folder; refuse a non-empty folder the demo did not make (unless ``force``)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists() and not force:
        raise FileExistsError(f"{out}: folder exists with files the demo did not write; "
                              "choose another --out or pass --force")
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("files in this folder are written by `motionfusion demo` and replaced on each run\n")
    return out


def run_demo(out_dir, force: bool = False, log=print) -> dict[str, list[dict]]:
    """Run the demo; returns its result tables (title → rows)."""
    out = prepare_out_dir(out_dir, force)
    clips = bundled_clips()
    skels = {}
    per_class = defaultdict(lambda: {"clips": 0, "frames": 0, "seconds": 0.0})
    t0 = time.perf_counter()
    frames = 0
    motions = {}
    for r in tqdm(clips, desc="reading + FK of bundled HDM05 clips", unit="clip", file=None, leave=False):
        sk = skels.get(r["asf_path"]) or skels.setdefault(r["asf_path"], asf_amc.read_asf(r["asf_path"]))
        m = asf_amc.read_amc(r["path"], sk, rate=float(r["fps"]))
        m.forward_kinematics()
        motions[r["file"]] = m
        c = per_class[r["hdm05_class"]]
        c["clips"] += 1
        c["frames"] += m.n_frames
        c["seconds"] += m.duration
        frames += m.n_frames
    dt = time.perf_counter() - t0
    log(f"read and posed {len(clips)} clips, {frames} frames in {dt:.2f} s ({frames / dt:,.0f} frames/s incl. parsing)")

    # 2. conventions vs C3D markers
    root = bundled("hdm05")
    mk = c3d.read_c3d(root / "HDM_dg_06-03_03_120.c3d")
    take = asf_amc.read_amc(root / "HDM_dg_06-03_03_120.amc.gz", asf_amc.read_asf(root / "asf" / "HDM_dg.asf.gz"))
    dist = c3d_joint_marker_distances(take, mk)
    log("FK joint ↔ C3D marker mean distance [mm]: " + ", ".join(f"{k} {v:.0f}" for k, v in dist.items()))

    # 3. virtual IMUs
    key = next(k for k in motions if "kickLFront" in k)
    m = motions[key]
    stream = simulate_imu(m, "thesis-ch3", smooth_hz=10.0)
    h5 = out / "kick_imu.h5"
    png = out / "kick_imu.png"
    hdf5.write_h5(h5, motion=m, imu=stream, force=True, sources=[key])
    plot_imu(stream, png, title=f"{m.name}: virtual IMUs, thesis ch. 3 layout", force=True)
    log(f"wrote {h5} and {png}")

    # 4. AMC → BVH → AMC
    bvh_path = out / "kick.bvh"
    bvh.write_bvh(bvh_path, m, force=True)
    back = bvh.read_bvh(bvh_path).retarget(m.skeleton)
    rt = float(np.abs(back.joint_positions() - m.joint_positions()).max() * 1000)
    log(f"AMC → BVH → AMC: max joint difference {rt:.2e} mm ({bvh_path})")

    # 5. cross-actor retrieval on the bundled clips
    from .retrieval.database import Database, build_database
    from .jobs.retrieval import write_report
    from .retrieval.experiments import evaluate_queries
    from .retrieval.search import match_rows, retrieve

    db_rows = [r for r in clips if r["actor"] != "tr"]
    q_rows = [r for r in clips if r["actor"] == "tr"]
    db_path = out / "hdm05_db.h5"
    build_database(db_rows, db_path, "hdm05_class", force=True, progress=False)
    with Database(db_path) as db:
        res, skipped, deltas = evaluate_queries(db, q_rows, "hdm05_class", progress=False)
        summary = write_report(out / "retrieval", res, skipped, db, deltas, q_rows, "hdm05_class", force=True)
        q = next(r for r in q_rows if r["hdm05_class"].startswith("rotateArms"))
        from .retrieval.experiments import load_query_motion, query_features

        X = query_features(db, load_query_motion(q))["ghat"]
        top = match_rows(db, retrieve(db, X, "ghat", top=5)[0])
    log(f"retrieval: database {db_path} (actors bd, bk, dg, mm), queries by actor tr; figures in {out / 'retrieval'}")
    retrieval_rows = [{"feature": f, "alpha": round(v["alpha"], 3), "beta": round(v["beta"], 3),
                       "max_f": round(v["max_f"], 3)} for f, v in summary["features"].items()]
    top_rows = [{"rank": r["rank"], "clip": Path(r["clip"]).name.replace(".amc.gz", ""), "label": r["label"],
                 "cost": r["cost"]} for r in top]

    # 6. motion templates, leave actor tr out
    from .templates.classify import classify
    from .templates.data import load_clip_motion, motion_stream
    from .templates.jobs import learn_templates
    from .features.motion_features import compute_features

    def feats(r):
        return compute_features(motion_stream(load_clip_motion(r), layout="thesis-ch4"), features="I5A3W")

    examples = [(r["hdm05_class"], feats(r), r["file"]) for r in db_rows]
    tset = learn_templates(examples, features="I5A3W", layout="thesis-ch4", rate=100.0, smooth_hz=10.0,
                           label_column="hdm05_class")
    correct = 0
    tpl_rows = []
    for r in q_rows:
        res = classify(feats(r), tset, mask="quantile")
        correct += res.label == r["hdm05_class"]
        tpl_rows.append({"clip": Path(r["file"]).name.replace(".amc.gz", ""), "label": res.label,
                         "cost": round(res.cost, 4), "runner_up": res.runner_up,
                         "runner_up_cost": round(res.runner_up_cost, 4)})
    log(f"motion templates: {correct}/{len(q_rows)} of actor tr's clips classified correctly")

    # 7. depth rendering on the body model
    from .body import load as load_body
    from .body.recording import render_recording
    from .viz.depth import save_depth_strip

    body = load_body()
    rec = render_recording(m[::20], body, camera="kinect1-320", noise="structured-light", progress=False)
    save_depth_strip(out / "kick_depth.png", rec.depth, force=True,
                 title=f"{m.name} on the mean body, simulated Kinect v1 (near red, far blue)")
    log(f"wrote {out / 'kick_depth.png'}")

    # 8. full-body reconstruction from a few body-worn sensors (thesis §3.5), leave actor tr out
    rec_rows, gif = _reconstruction_demo(out, clips, motions, log)

    classes = [{"class": k, "clips": v["clips"], "frames": v["frames"], "seconds": round(v["seconds"], 2)}
               for k, v in sorted(per_class.items())]
    checks = [{"check": f"FK joint - C3D marker {k}", "value": round(v, 1), "unit": "mm",
               "expected": "40-80 (marker on skin)"} for k, v in dist.items()]
    checks.append({"check": "virtual hip IMU mean |acc|", "value": round(float(np.mean(np.linalg.norm(
        stream.acc[:, 0], axis=-1))), 2), "unit": "m/s²", "expected": "about 9.81"})
    checks.append({"check": "AMC -> BVH -> AMC max joint difference", "value": f"{rt:.1e}", "unit": "mm",
                   "expected": "< 0.1"})
    checks.append({"check": "forward kinematics + parsing", "value": round(frames / dt), "unit": "frames/s",
                   "expected": ""})
    return {"HDM05 clips shipped with the package": classes, "checks on real data": checks,
            f"top 5 matches (v_ghat) for query {Path(q['file']).name.replace('.amc.gz', '')}": top_rows,
            "cross-actor retrieval, 11 queries by tr against bd/bk/dg/mm (thesis ch. 3)": retrieval_rows,
            f"motion templates learned from bd/bk/dg/mm, clips of tr ({correct}/{len(q_rows)} correct, thesis ch. 4)":
                tpl_rows,
            f"reconstruction of tr's clips from body-worn sensors, knowledge base bd/bk/dg/mm (§3.5; video {gif.name})":
                rec_rows}


#: the reconstruction demo's clips of the held-out actor and its variants (layout, feature, label)
_REC_CLASSES = ("kickLFront1Reps", "squat1Reps", "jogLeftCircle4StepsRstart", "throwBasketball")
_REC_VARIANTS = (("tautges2011", "a", "4 accelerometers, v_a (Tautges 2011)"),
                 ("tautges2011", "ghat", "4 accelerometers, v_ghat"),
                 ("dip6", "orientation", "6 IMUs (DIP/TransPose/PIP layout)"))


def _reconstruction_demo(out, clips, motions, log):
    """Noisy virtual sensors (after a 3 s rest, orientations by our filter) of four of tr's clips,
    reconstructed online from a knowledge base of the other actors; errors and one video."""
    from .evaluation.motion import motion_errors
    from .reconstruction.knowledge import KnowledgeBase, simulate_layout
    from .reconstruction.online import ReconstructionParams, mean_pose_motion, reconstruct
    from .sensors.noise import NoiseModel
    from .viz.motion import save_motion_video

    kb_rows = [r for r in clips if r["actor"] != "tr"]
    kb = KnowledgeBase.from_motions([motions[r["file"]] for r in kb_rows], layouts=("tautges2011", "dip6"),
                                    rate=60.0, clips=[{"file": r["file"], "label": r["hdm05_class"],
                                                       "actor": r["actor"]} for r in kb_rows])
    tests = [r for r in clips if r["actor"] == "tr" and r["hdm05_class"] in _REC_CLASSES]
    errs = {v[2]: [] for v in _REC_VARIANTS}
    errs["mean pose (baseline)"] = []
    gif = out / "reconstruction_6imu_kick.gif"
    for i, r in enumerate(tests):
        m = motions[r["file"]]
        truth = m.resample(kb.rate)
        errs["mean pose (baseline)"].append(motion_errors(mean_pose_motion(kb, truth.n_frames, skeleton=m.skeleton),
                                                          truth))
        for lay, feat, label in _REC_VARIANTS:
            s, _ = simulate_layout(m, lay, rate=kb.rate, noise=NoiseModel(), rng=np.random.default_rng(i),
                                   estimate="ours", lead_in=3.0)
            res = reconstruct(s, kb, layout=lay, feature=feat, skeleton=m.skeleton,
                              params=ReconstructionParams.for_feature(feat, index="brute"))
            errs[label].append(motion_errors(res.motion, truth))
            if lay == "dip6" and r["hdm05_class"].startswith("kick"):
                save_motion_video(gif, res.motion, truth=truth, force=True, align="frame",
                                  labels=("reconstruction, 6 IMUs", "truth (held-out actor tr)"))
    rows = [{"sensors / features": k, "joint error cm": round(float(np.mean([e["joint_position_error_cm"] for e in v])), 1),
             "SIP error °": round(float(np.mean([e["sip_error_deg"] for e in v])), 1)} for k, v in errs.items()]
    log(f"reconstruction: {len(tests)} clips of tr from noisy virtual sensors; wrote {gif}")
    return rows, gif
