"""Full-body reconstruction from a few body-worn sensors (thesis §3.5; Tautges et al. 2011; DIP/TransPose/PIP).

Protocol
--------
* **HDM05, leave-one-actor-out (5 folds).** The knowledge base of each fold holds the four
  other actors' clips (all 11 classes, both takes, 60 Hz). The held-out actor's first takes (11
  clips) are the test input: virtual sensors simulated on that actor's own skeleton, low-passed
  at 10 Hz, the noise model on (``NoiseModel()``: white noise, turn-on bias, bias walk), and the
  orientations *re-estimated by our filter* (``orient_stream(..., "ours")`` on the noisy
  acc/gyr/mag) — the exact virtual orientations are never used on the test side. Each test
  recording starts with ``--lead-in`` (3 s) of rest in the clip's first pose, as IMU recordings
  start with the subject standing still (Xsens' N-pose, DIP's calibration): sensors and filter
  run through it, and it is cut before the reconstruction (``simulate_layout(lead_in=…)``). The
  ``*_cold`` rows start the filter at the clip's first frame instead (the HDM05 cuts begin in
  mid-movement, so a cold filter is 17° off in relative orientation and 7° in inclination). Output on the
  held-out actor's skeleton (the peers use the true body shape too). Evaluation subsample: the
  first ``--max-frames`` frames (default 150 = 2.5 s) of each test clip.
* Variants, all in the same code: 4 accelerometers at wrists and ankles (``tautges2011``) with
  v_a (Tautges), v_â, v_ĝ; 6 IMUs (``dip6``: forearms, lower legs, head, pelvis) with the
  root-relative orientation feature; each with the lazy neighbourhood graph and without
  (per-frame nearest neighbours); baselines: the mean pose, the single nearest neighbour.
  The ``*_vqf`` rows use VQF's orientations (same noisy samples) and the ``*_exactq`` rows the
  exact virtual ones instead of our filter's — references showing how much the orientation
  estimates cost, not the protocol.
* **Bandai walks, leave-styles-out (3 folds of 5 styles)** for the main 4- and 6-sensor variants.
* **Kiel (real accelerometers).** Knowledge base: all Bandai walks (30 fps BVH). Input: the
  Kiel forearm and ankle accelerometers (Tautges's wrists and ankles; g → m/s² detected by the
  BIDS reader), v_a variant. The IMU and marker clocks are aligned by cross-correlating the
  ankle accelerometer's magnitude with the ankle markers' acceleration magnitude; the errors of
  knee, ankle, elbow and wrist against their markers are reported after a per-frame rotation
  about the vertical and translation. No peer exists for this figure.

Tuning: the prior weights (``ReconstructionParams`` defaults) were chosen on fold ``bd`` (take-1
clips, 3 s lead-in; n_synth, σ_reg, σ_vel, σ_acc, σ_ctrl, K, window looked at for v_a, v_ĝ and
the 6-IMU variant) and are used unchanged for every other fold, variant and data set; the
``w/o bd`` column (``joint_position_error_cm_untuned``) is the mean over the four folds nothing
was chosen on — that is the figure to quote. ``oracle_kb_frame`` is a bound, not a method: per
test frame the knowledge-base frame nearest to the *true* pose, i.e. the best any retrieval of
whole frames could do with this knowledge base. Timings run on one core (``sched_setaffinity``)
of a machine shared with other jobs.

``python benchmarks/bench_reconstruction.py [--max-frames 150] [--quick]`` — JSON on the last line.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

from motionfusion.evaluation.motion import marker_errors, motion_errors  # noqa: E402
from motionfusion.io.formats import load_clip, load_motion  # noqa: E402
from motionfusion.reconstruction.knowledge import KnowledgeBase, simulate_layout  # noqa: E402
from motionfusion.reconstruction.online import ReconstructionParams, Reconstructor, mean_pose_motion, reconstruct  # noqa: E402
from motionfusion.retrieval.database import read_clip_list  # noqa: E402
from motionfusion.sensors.noise import NoiseModel  # noqa: E402

VARIANTS = {  # name → (layout, feature, params)
    "4acc_a_nn_nograph": ("tautges2011", "a", dict(graph=False, synthesis="nn")),
    "4acc_a_nograph": ("tautges2011", "a", dict(graph=False)),
    "4acc_a_graph": ("tautges2011", "a", dict(graph=True)),
    "4acc_ahat_graph": ("tautges2011", "ahat", dict(graph=True)),
    "4acc_ghat_nograph": ("tautges2011", "ghat", dict(graph=False)),
    "4acc_ghat_graph": ("tautges2011", "ghat", dict(graph=True)),
    "6imu_orientation_nograph": ("dip6", "orientation", dict(graph=False, synthesis="average")),
    "6imu_orientation_graph": ("dip6", "orientation", dict(graph=True, synthesis="average")),
    "6imu_orientation_graph_gn": ("dip6", "orientation", dict(graph=True)),
    "6imu_orientation_nograph_gn": ("dip6", "orientation", dict(graph=False)),
    # references, not the protocol: VQF's orientations (Laidig & Seel 2023) and the exact virtual ones
    "4acc_ghat_graph_vqf": ("tautges2011", "ghat", dict(graph=True)),
    "6imu_orientation_graph_gn_vqf": ("dip6", "orientation", dict(graph=True)),
    "4acc_ghat_graph_exactq": ("tautges2011", "ghat", dict(graph=True)),
    "6imu_orientation_graph_gn_exactq": ("dip6", "orientation", dict(graph=True)),
    # references: the filter started cold at the clip's first frame (no rest before the motion)
    "4acc_ghat_graph_cold": ("tautges2011", "ghat", dict(graph=True)),
    "6imu_orientation_graph_gn_cold": ("dip6", "orientation", dict(graph=True)),
}
#: variants that read other orientation streams than our filter's: variant → stream suffix
OTHER_Q = {"4acc_ghat_graph_exactq": "_exactq", "6imu_orientation_graph_gn_exactq": "_exactq",
           "4acc_ghat_graph_vqf": "_vqf", "6imu_orientation_graph_gn_vqf": "_vqf",
           "4acc_ghat_graph_cold": "_cold", "6imu_orientation_graph_gn_cold": "_cold"}
QUICK = ("4acc_a_graph", "4acc_ghat_graph", "6imu_orientation_graph_gn")
METRICS = ("joint_position_error_cm", "sip_error_deg", "angular_error_deg", "jitter_km_s3", "jitter_truth_km_s3")


def _test_inputs(m, rate, max_frames, seed, lead_in):
    """Noisy virtual sensors of a test clip, orientations from our filter after ``lead_in`` s of
    rest (``_cold``: from the first frame); truth at the KB rate."""
    out = {}
    for lay in ("tautges2011", "dip6"):
        for est, suffix, lead in (("ours", "", lead_in), (None, "_exactq", lead_in), ("vqf", "_vqf", lead_in),
                                  ("ours", "_cold", 0.0)):
            s, _ = simulate_layout(m, lay, rate=rate, noise=NoiseModel(), rng=np.random.default_rng(seed),
                                   estimate=est, lead_in=lead)
            out[lay + suffix] = s[:max_frames]
    truth = m.resample(rate)[:max_frames]
    return out, truth


def _aggregate(rows):
    f = np.array([r["frames"] for r in rows], float)
    return {k: float(np.sum(f * np.array([r[k] for r in rows])) / f.sum()) for k in METRICS} | {"frames": int(f.sum())}


def oracle_frame_motion(prepared, rate, truth):
    """A bound, not a method: per truth frame the knowledge-base frame closest to it in root-aligned
    joint positions (the evaluation's alignment), i.e. the best any frame-retrieval can return."""
    from motionfusion.evaluation.motion import root_aligned
    from motionfusion.motion import Motion

    kbm = Motion(prepared.skeleton, prepared.channels, rate)
    Pk = root_aligned(kbm)[0].reshape(kbm.n_frames, -1)
    Pt = root_aligned(truth)[0].reshape(truth.n_frames, -1)
    d2 = np.einsum("ij,ij->i", Pt, Pt)[:, None] - 2 * Pt @ Pk.T + np.einsum("ij,ij->i", Pk, Pk)[None]
    return Motion(prepared.skeleton, prepared.channels[np.argmin(d2, axis=1)], rate, name="oracle frames")


def run_loao(kb, groups, tests_by_group, variants, max_frames, label, tuned_on=None):
    """Leave-one-group-out over ``groups``: kb clips of the group are removed, its test clips reconstructed.

    With ``tuned_on`` (the group the defaults were chosen on) every variant also gets
    ``joint_position_error_cm_untuned``: the mean over the other groups' folds only."""
    per_var = {v: [] for v in variants}
    groups_of = {v: [] for v in list(variants) + ["mean_pose", "oracle_kb_frame"]}
    per_var["oracle_kb_frame"] = []
    per_var["mean_pose"] = []
    secs = {v: [] for v in variants}
    cpu = {v: 0.0 for v in variants}  # CPU seconds of the whole reconstruct call (one core: the figure for the aim)
    for g in groups:
        keep = np.array([c["group"] != g for c in kb.clips])
        sub = kb.subset(keep)
        tests = tests_by_group[g]
        if not tests:
            continue
        sk = tests[0][0].skeleton
        prepared = sub.prepare(sk)
        recs = {}
        for v in variants:
            lay, feat, kw = VARIANTS[v]
            params = ReconstructionParams.for_feature(feat, index="brute", **kw)
            recs[v] = Reconstructor(sub, lay, feat, params=params, prepared=prepared)
        for i, (m, streams, truth) in enumerate(tests):
            if m.skeleton is not sk:
                prepared = sub.prepare(m.skeleton)
                sk = m.skeleton
                recs = {v: Reconstructor(sub, VARIANTS[v][0], VARIANTS[v][1],
                                         params=ReconstructionParams.for_feature(VARIANTS[v][1], index="brute",
                                                                                 **VARIANTS[v][2]),
                                         prepared=prepared) for v in variants}
            mp = mean_pose_motion(sub, truth.n_frames, prepared=prepared)
            per_var["mean_pose"].append(motion_errors(mp, truth))
            groups_of["mean_pose"].append(g)
            per_var["oracle_kb_frame"].append(motion_errors(oracle_frame_motion(prepared, sub.rate, truth), truth))
            groups_of["oracle_kb_frame"].append(g)
            for v in variants:
                lay, feat, _ = VARIANTS[v]
                key = lay + OTHER_Q.get(v, "")
                c0 = time.process_time()
                res = reconstruct(streams[key], sub, layout=lay, feature=feat, reconstructor=recs[v])
                cpu[v] += time.process_time() - c0
                per_var[v].append(motion_errors(res.motion, truth))
                groups_of[v].append(g)
                secs[v].append(res.seconds)
        print(f"  {label} fold {g}: done ({len(tests)} clips)", file=sys.stderr, flush=True)
    out = {}
    for v, rows in per_var.items():
        if not rows:
            continue
        out[v] = _aggregate(rows)
        if tuned_on is not None:
            rest = [r for r, g in zip(rows, groups_of[v]) if g != tuned_on]
            if rest:
                out[v]["joint_position_error_cm_untuned"] = _aggregate(rest)["joint_position_error_cm"]
        if v in secs and secs[v]:
            s = np.concatenate(secs[v])
            out[v]["fps"] = float(len(s) / s.sum())
            out[v]["fps_cpu"] = float(len(s) / max(cpu[v], 1e-9))
            out[v]["latency_ms"] = float(1e3 * s.mean())
            out[v]["latency_p95_ms"] = float(1e3 * np.percentile(s, 95))
    return out


def hdm05(args, variants):
    rows = read_clip_list(SHARED / "mocap_hdm05_cut" / "labels.csv", "hdm05_class")
    motions = [load_clip(r) for r in rows]
    t0 = time.perf_counter()
    kb = KnowledgeBase.from_motions(motions, clips=[{"file": r["file"], "label": r["hdm05_class"],
                                                    "actor": r["actor"], "group": r["actor"]} for r in rows])
    for c, r in zip(kb.clips, rows):
        c["group"] = r["actor"]
    t_kb = time.perf_counter() - t0
    actors = sorted({r["actor"] for r in rows})
    tests = {a: [] for a in actors}
    first = {}
    for r in rows:  # the first take of every (actor, class): take numbers differ between actors
        k = (r["actor"], r["hdm05_class"])
        first[k] = min(first.get(k, 10**9), int(r["take"]))
    for i, (r, m) in enumerate(zip(rows, motions)):
        if int(r["take"]) != first[(r["actor"], r["hdm05_class"])]:
            continue
        streams, truth = _test_inputs(m, kb.rate, args.max_frames, seed=i, lead_in=args.lead_in)
        tests[r["actor"]].append((m, streams, truth))
    return run_loao(kb, actors, tests, variants, args.max_frames, "HDM05", tuned_on="bd"), kb.n_frames, t_kb, kb


def bandai_walks():
    files = sorted(glob.glob(str(SHARED / "mocap_bandai_namco_1" / "data" / "dataset-1_walk_*.bvh")))
    return files, [load_motion(f) for f in files]


def bandai(args, variants, files, motions):
    styles = sorted({Path(f).stem.split("_")[2] for f in files})
    folds = [styles[i::3] for i in range(3)]
    info = []
    for f in files:
        st = Path(f).stem.split("_")[2]
        info.append({"file": Path(f).name, "label": st, "actor": "", "group": next(i for i, fo in enumerate(folds)
                                                                                       if st in fo)})
    kb = KnowledgeBase.from_motions(motions, clips=info, rate=30.0)
    for c, i in zip(kb.clips, info):
        c["group"] = i["group"]
    tests = {g: [] for g in range(3)}
    for j, (i, m) in enumerate(zip(info, motions)):
        if not Path(i["file"]).stem.endswith("_001"):
            continue
        streams, truth = _test_inputs(m, kb.rate, args.max_frames, seed=100 + j, lead_in=args.lead_in)
        tests[i["group"]].append((m, streams, truth))
    return run_loao(kb, list(range(3)), tests, variants, args.max_frames, "Bandai"), folds


def kiel(files, motions):
    from motionfusion.io.bids import read_bids_imu, read_bids_markers

    base = SHARED / "bids_motion_kiel_sample" / "sub-pp003_task-obstacleHigh_tracksys-"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        imu = read_bids_imu(str(base) + "imu_motion.tsv")
        mk = read_bids_markers(str(base) + "omc_motion.tsv")
    # the knowledge base on the Bandai rig scaled to the subject (head markers' height over the
    # ankle markers'; the rig's BVH position channels scale with it)
    from motionfusion.bodyparts import bone_for
    from motionfusion.motion import Motion
    from motionfusion.skeleton import TRANS

    sk0 = motions[0].skeleton
    ref = sk0.meta.get("reference_pose")
    _, p0 = sk0.forward_kinematics(np.asarray(ref)[None] if ref is not None else sk0.zero_pose())
    h_kb = p0[0, bone_for(sk0, "head"), 2] - p0[0, bone_for(sk0, "foot_l"), 2]
    head = np.nanmean([np.nanmedian(mk.get(x)[:, 2]) for x in ("rfHd", "lbHd", "rbHd")])
    scale = float((head - np.nanmedian(mk.get("lAnk")[:, 2])) / h_kb)
    sk = sk0.transformed(scale=scale)
    if ref is not None:
        sk.meta["reference_pose"] = np.asarray(ref) * np.where(np.isin(np.arange(sk.n_channels),
                                                                        sk.dof_channel[sk.dof_kind == TRANS]), scale, 1)
    tr = np.zeros(sk.n_channels, bool)
    tr[sk.dof_channel[sk.dof_kind == TRANS]] = True
    scaled = [Motion(sk, np.where(tr, m.channels * scale, m.channels), m.rate, name=m.name) for m in motions]
    kb = KnowledgeBase.from_motions(scaled, layouts=("tautges2011",), rate=30.0,
                                    clips=[{"file": Path(f).name, "label": "walk", "actor": ""} for f in files])
    # the four sensors (Tautges: wrists and ankles → Kiel's forearms and ankles), their mounting
    from motionfusion.reconstruction.alignment import align_to_knowledge_base, time_offset
    from motionfusion.reconstruction.online import match_stream_sensors
    from motionfusion.sensors.virtual import GRAVITY

    names = match_stream_sensors(imu.names, kb.sensors["tautges2011"])
    s4 = imu.select(names)
    s4, _ = align_to_knowledge_base(s4, kb, "tautges2011")
    # clocks: the left ankle accelerometer's |a| against the left ankle marker's |p̈ + g|
    from scipy.signal import butter, filtfilt

    sm = mk.get("lAnk")
    ok = np.all(np.isfinite(sm), axis=1)
    t_m = np.arange(mk.n_frames) / mk.rate
    sm_f = np.column_stack([np.interp(t_m, t_m[ok], sm[ok, c]) for c in range(3)])
    b, a = butter(2, 8.0 / (mk.rate / 2))
    sm_f = filtfilt(b, a, sm_f, axis=0)
    acc_m = np.gradient(np.gradient(sm_f, 1 / mk.rate, axis=0), 1 / mk.rate, axis=0) + [0, 0, GRAVITY]
    acc_i = filtfilt(b, a, imu.acc[:, imu.names.index("leftAnkle")], axis=0)
    lag, corr = time_offset(np.arange(imu.n_samples) / imu.rate, np.linalg.norm(acc_i, axis=1), t_m,
                            np.linalg.norm(acc_m, axis=1), max_lag=0.5)
    res = reconstruct(s4, kb, layout="tautges2011", feature="a", params=ReconstructionParams(index="brute"))
    jm = {"shank_l": ["lSk1", "lSk2"], "shank_r": ["rSk1", "rSk2"], "shank_l:tip": "lAnk", "shank_r:tip": "rAnk",
          "forearm_l": "lElbl", "forearm_r": "rElbl", "forearm_l:tip": ["lWrr", "lWru"],
          "forearm_r:tip": ["rWrr", "rWru"]}
    # knee: the shank's proximal joint against the mean of the two upper shank markers (lSk1/lSk2 sit
    # below the knee on the shank; the Kiel set has no knee marker), elbow: lateral epicondyle
    errs = marker_errors(res.motion, mk, jm, time_offset=lag)
    mp = mean_pose_motion(kb, res.motion.n_frames)
    errs_mean = marker_errors(mp, mk, jm, time_offset=lag)
    # reference: accelerometers computed from Kiel's own marker clusters (exact kinematics on the
    # marker clock, mounting estimated the same way) — separates the real sensors from the
    # knowledge base's coverage of this motion
    from motionfusion.sensors.virtual import simulate_imu_from_markers

    groups = {names[0]: ["lElbl", "lFrm", "lWrr", "lWru"], names[1]: ["rElbl", "rFrm", "rWrr", "rWru"],
              names[2]: ["lSk1", "lSk2", "lSk3", "lSk4", "lAnk"], names[3]: ["rSk1", "rSk2", "rSk3", "rSk4", "rAnk"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        v4 = simulate_imu_from_markers(mk, mk.rate, groups).select(names)
    v4, _ = align_to_knowledge_base(v4, kb, "tautges2011")
    res_v = reconstruct(v4, kb, layout="tautges2011", feature="a", params=ReconstructionParams(index="brute"))
    errs_v = marker_errors(res_v.motion, mk, jm)
    return {"marker_error_cm": errs["marker_error_cm"], "per_joint_cm": errs["per_joint_cm"],
            "mean_pose_marker_error_cm": errs_mean["marker_error_cm"], "frames": errs["frames"],
            "virtual_from_markers_marker_error_cm": errs_v["marker_error_cm"],
            "time_offset_s": float(lag), "time_offset_corr": float(corr), "fps": res.fps,
            "kb_frames": kb.n_frames, "skeleton_scale": scale, "sensors": names}


def index_timing(kb, n_queries=300, k=64):
    """ms per K-nearest-neighbour query: scipy cKDTree vs pykdtree vs brute force, same data and queries."""
    from motionfusion.reconstruction.features import stack_window

    out = {}
    rng = np.random.default_rng(0)
    for lay, feat in (("tautges2011", "a"), ("tautges2011", "ghat"), ("dip6", "orientation")):
        X = stack_window(kb.features[lay][feat].astype(np.float64), (0, 3, 6), starts=kb.starts)
        Q = X[rng.integers(0, len(X), n_queries)] + rng.normal(0, 0.01, (n_queries, X.shape[1]))
        row = {"dims": int(X.shape[1]), "frames": int(len(X))}
        for name in ("kdtree", "pykdtree", "brute"):
            rec = Reconstructor(kb, lay, feat, params=ReconstructionParams(index=name, k=k))
            rec.reset()
            t0 = time.perf_counter()
            for q in Q:
                rec._lookup(q)
                rec.reset()
            row[name + "_ms"] = 1e3 * (time.perf_counter() - t0) / n_queries
        out[f"{lay}/{feat}"] = row
    return out


def figures(out_dir, kb, h, lead_in, max_frames):
    """A bar chart of the HDM05 variants and a video of one held-out reconstruction against its truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motionfusion.viz.motion import save_motion_video

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [v for v in h if "joint_position_error_cm_untuned" in h[v]]
    vals = [h[v]["joint_position_error_cm_untuned"] for v in names]
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(names) + 1.2))
    ax.barh(range(len(names)), vals, color=["0.6" if v in ("mean_pose", "oracle_kb_frame") else "C0" for v in names])
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.axvline(5.0, color="C3", lw=1, ls="--", label="aim with 6 IMUs (5 cm)")
    ax.set_xlabel("joint position error, cm (HDM05, four held-out actors the defaults were not chosen on)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out_dir / "reconstruction_errors.png", dpi=110)
    plt.close(fig)
    # one held-out take (actor bk, a kick) with 6 IMUs, against its truth
    rows = read_clip_list(SHARED / "mocap_hdm05_cut" / "labels.csv", "hdm05_class")
    i = next(j for j, r in enumerate(rows) if r["actor"] == "bk" and r["hdm05_class"] == "kickLFront1Reps")
    m = load_clip(rows[i])
    sub = kb.subset(np.array([c["group"] != "bk" for c in kb.clips]))
    s, _ = simulate_layout(m, "dip6", rate=kb.rate, noise=NoiseModel(), rng=np.random.default_rng(i), estimate="ours",
                           lead_in=lead_in)
    res = reconstruct(s[:max_frames], sub, layout="dip6", feature="orientation", skeleton=m.skeleton,
                      params=ReconstructionParams.for_feature("orientation", index="brute"))
    save_motion_video(out_dir / "6imu_bk_kick.gif", res.motion, truth=m.resample(kb.rate)[:max_frames], force=True, align="frame",
                      labels=("reconstruction (6 IMUs)", "truth"))
    return [str(out_dir / "reconstruction_errors.png"), str(out_dir / "6imu_bk_kick.gif")]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-frames", type=int, default=150, help="frames per test clip at the KB rate")
    ap.add_argument("--quick", action="store_true", help="only the three main variants")
    ap.add_argument("--lead-in", type=float, default=3.0,
                    help="seconds of rest in the first pose before each test motion, through which the sensors "
                         "and the orientation filter run (cut before reconstruction; default 3)")
    ap.add_argument("--no-bandai", action="store_true")
    ap.add_argument("--figures", metavar="DIR", help="also write a bar chart of the variants and a GIF of one "
                                                      "held-out reconstruction against its truth here")
    a = ap.parse_args()
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    variants = list(QUICK if a.quick else VARIANTS)
    t0 = time.perf_counter()
    h, kb_frames, t_kb, kb_h = hdm05(a, variants)
    print(f"\nHDM05 leave-one-actor-out (5 folds; KB {kb_frames} frames at 60 Hz, built in {t_kb:.1f} s; "
          f"test: first take of each class of the held-out actor, first {a.max_frames} frames, noise on, filter orientations)")
    print(f"{'variant':33s} {'JPE cm':>7s} {'w/o bd':>7s} {'SIP °':>7s} {'ang °':>7s} {'jitter':>7s} {'fps':>7s} "
          f"{'fpsCPU':>7s} {'lat ms':>7s}")
    for v, r in h.items():
        print(f"{v:33s} {r['joint_position_error_cm']:7.2f} {r.get('joint_position_error_cm_untuned', float('nan')):7.2f} "
              f"{r['sip_error_deg']:7.2f} {r['angular_error_deg']:7.2f} "
              f"{r['jitter_km_s3']:7.3f} {r.get('fps', float('nan')):7.1f} {r.get('fps_cpu', float('nan')):7.1f} "
              f"{r.get('latency_ms', float('nan')):7.2f}")
    print("(fps, lat ms: wall clock per sample, as a user sees it on this shared machine; fpsCPU: CPU time of the "
          "whole reconstruction on one core)")
    print(f"(JPE w/o bd: mean over the four folds the defaults were not tuned on; truth jitter "
          f"{np.mean([r['jitter_truth_km_s3'] for r in h.values()]):.3f} km/s³)")
    out = {"hdm05_loao": h}
    if a.figures:
        out["figures"] = figures(a.figures, kb_h, h, a.lead_in, a.max_frames)
        print("figures: " + ", ".join(out["figures"]))
    kb_full = KnowledgeBase.from_motions([load_clip(r) for r in read_clip_list(SHARED / "mocap_hdm05_cut" /
                                                                                "labels.csv", "hdm05_class")])
    it = index_timing(kb_full)
    print("\nK=64 lookup, ms per query (HDM05 knowledge base, all actors):")
    for kf, r in it.items():
        print(f"  {kf:24s} d={r['dims']:3d}  cKDTree {r['kdtree_ms']:.3f}  pykdtree {r['pykdtree_ms']:.3f}  "
              f"brute {r['brute_ms']:.3f}")
    out["lookup_ms"] = it
    files, motions = ([], [])
    have_bandai = (SHARED / "mocap_bandai_namco_1").is_dir() and not a.no_bandai
    if have_bandai:
        files, motions = bandai_walks()
        bv = [v for v in ("4acc_a_graph", "4acc_ghat_graph", "6imu_orientation_graph_gn", "4acc_ghat_graph_vqf",
                          "6imu_orientation_graph_gn_vqf", "4acc_ghat_graph_exactq",
                          "6imu_orientation_graph_gn_exactq") if v in variants]
        b, folds = bandai(a, bv, files, motions)
        print(f"\nBandai walks, leave-styles-out (3 folds: {folds}); test: take 001 of each held-out style")
        for v, r in b.items():
            print(f"{v:33s} {r['joint_position_error_cm']:7.2f} {r['sip_error_deg']:7.2f} "
                  f"{r['angular_error_deg']:7.2f} {r['jitter_km_s3']:7.3f}")
        out["bandai_loso"] = b
    if have_bandai and (SHARED / "bids_motion_kiel_sample").is_dir():
        k = kiel(files, motions)
        print(f"\nKiel (real accelerometers, forearms+ankles, v_a; KB: Bandai walks): marker error "
              f"{k['marker_error_cm']:.1f} cm (mean pose {k['mean_pose_marker_error_cm']:.1f} cm; accelerometers "
              f"simulated from its own markers {k['virtual_from_markers_marker_error_cm']:.1f} cm) over "
              f"{k['frames']} frames; clock offset {k['time_offset_s']:+.3f} s (corr {k['time_offset_corr']:.2f})")
        print("  per joint (cm): " + ", ".join(f"{j} {e:.1f}" for j, e in k["per_joint_cm"].items()))
        out["kiel"] = k
    summary = {
        "joint_position_error_cm": {v: r["joint_position_error_cm"] for v, r in h.items()},
        "joint_position_error_cm_untuned_folds": {v: r.get("joint_position_error_cm_untuned") for v, r in h.items()},
        "sip_error_deg": {v: r["sip_error_deg"] for v, r in h.items()},
        "angular_error_deg": {v: r["angular_error_deg"] for v, r in h.items()},
        "jitter_km_s3": {v: r["jitter_km_s3"] for v, r in h.items()},
        "fps": {v: r["fps"] for v, r in h.items() if "fps" in r},
        "fps_cpu": {v: r["fps_cpu"] for v, r in h.items() if "fps_cpu" in r},
        "latency_ms": {v: r["latency_ms"] for v, r in h.items() if "latency_ms" in r},
        "ghat_over_a_jpe_ratio": (h["4acc_ghat_graph"]["joint_position_error_cm"]
                                  / h["4acc_a_graph"]["joint_position_error_cm"])
        if "4acc_ghat_graph" in h and "4acc_a_graph" in h else None,
        "peers_dip_imu_jpe_cm": {"PIP": 5.0, "TransPose": 5.9, "DIP": 7.3},
        "max_frames_per_clip": a.max_frames, "runtime_s": time.perf_counter() - t0,
    }
    out["summary"] = summary
    print(json.dumps(out))


if __name__ == "__main__":
    main()
