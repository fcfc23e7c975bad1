"""Benchmark: motion-template classification (Helten 2013, ch. 4) against 1-NN DTW and MiniRocket.

    python benchmarks/bench_classification.py [--plot DIR] [--quick]

Runs in a venv with ``aeon`` (the peers), importing motionfusion from this repository's ``src``.
No trampoline recording is available, so the chapter's protocol runs on real labelled mocap with
virtual IMUs in the thesis-ch4 layout (trunk, forearms, thighs, shanks; 100 Hz, 10 Hz low-pass):

1. HDM05 cut clips (``shared/data/mocap_hdm05_cut``: 11 classes × 5 actors × 2 takes = 110 clips),
   leave-one-actor-out (5 folds, 8 training clips per class): motion templates for the four
   feature sets (eq. 4.6–4.9) × three masks (none, quantile eq. 4.10, weighted ×5 on F9), the
   nearest-warped-example variant, and on the *same features and folds* aeon's
   ``KNeighborsTimeSeriesClassifier(distance="dtw", n_neighbors=1)`` (unequal lengths, full
   window) and ``MiniRocketClassifier`` (clips linearly resampled to the median training length,
   random_state 0).
2. Routines: each held-out actor's 22 clips in random order as one stream (per-clip virtual
   sensors joined); segmented by templates (optimal non-overlapping occurrences) and labelled;
   a move is correct when both boundaries are within 0.15 s (thesis §4.6.2) and the label is
   right (also reported at 0.3 / 0.5 s and as label-of-largest-overlap). The peers label the
   same segments.
3. Jumps through contact phases (§4.3): flights from the trunk |a| (0.1 s moving average) against
   flights from the mocap feet, on HDM05 hops, CMU 13_39 ("jump") and CMU jumping jacks
   (13_29/30/31 segments), for a sweep of τ; false jumps on the non-jumping HDM05 classes
   (jogging, which has real flights, reported apart); the detected jumps of hop clips labelled
   by the templates of the fold (CMU: templates of all 110 clips).
4. Speed: a 10-minute 100 Hz stream (routines joined) segmented and classified from the raw
   stream (features included), by templates and by contact phases; numba warmed up first.

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
if SRC.is_dir() and str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

try:
    from aeon.classification.convolution_based import MiniRocketClassifier
    from aeon.classification.distance_based import KNeighborsTimeSeriesClassifier
except ImportError as e:  # the peers are required: the benchmark compares against them
    print(f"bench_classification: aeon is not installed ({e}).\n"
          "  The peers (1-NN DTW, MiniRocket) come from aeon; run in a venv with it, e.g.\n"
          "  python3.11 -m venv /tmp/aeonvenv && /tmp/aeonvenv/bin/pip install aeon numpy scipy numba h5py "
          "matplotlib tqdm ezc3d\n  /tmp/aeonvenv/bin/python benchmarks/bench_classification.py", file=sys.stderr)
    sys.exit(2)

from motionfusion.datasets import shared_data_dir  # noqa: E402
from motionfusion.features.motion_features import FEATURE_SETS  # noqa: E402
from motionfusion.features.segmentation import evaluate_boundaries, flights_from_motion, segment_jumps  # noqa: E402
from motionfusion.templates.classify import decide, example_distances  # noqa: E402
from motionfusion.templates.data import concatenate_streams, load_clip_motion, motion_stream  # noqa: E402
from motionfusion.templates.evaluation import (Clip, columns, confusion, leave_one_group_out,  # noqa: E402
                                               routine_experiment)
from motionfusion.templates.jobs import classify_stream, evaluate_segments, learn_templates  # noqa: E402
from motionfusion.features.motion_features import compute_features  # noqa: E402

RATE = 100.0
TOL = 0.15


def resample_len(F, n):
    t = np.linspace(0, F.shape[0] - 1, n)
    return np.stack([np.interp(t, np.arange(F.shape[0]), F[:, j]) for j in range(F.shape[1])])


class Peers:
    """1-NN DTW and MiniRocket trained on one fold (aeon, channels first)."""

    def __init__(self, train_F, train_y):
        self.knn = KNeighborsTimeSeriesClassifier(distance="dtw", n_neighbors=1)
        self.knn.fit([np.ascontiguousarray(F.T) for F in train_F], np.array(train_y))
        self.L = int(np.median([F.shape[0] for F in train_F]))
        self.mr = MiniRocketClassifier(random_state=0)
        self.mr.fit(np.stack([resample_len(F, self.L) for F in train_F]), np.array(train_y))

    def predict(self, Fs):
        if not Fs:
            return [], []
        k = self.knn.predict([np.ascontiguousarray(F.T) for F in Fs])
        m = self.mr.predict(np.stack([resample_len(F, self.L) for F in Fs]))
        return list(k), list(m)


def load_hdm05(root: Path):
    rows = list(csv.DictReader(open(root / "labels.csv", newline="")))
    clips, streams = [], []
    for r in rows:
        r["path"] = str(root / r["file"])
        r["asf_path"] = str(root / r["asf"])
        m = load_clip_motion(r)
        s = motion_stream(m)
        F = compute_features(s, features="I5A3W")
        clips.append(Clip(r["hdm05_class"], r["actor"], F, r["file"], s.acc[:, 0].copy(),
                          extra={"flights": flights_from_motion(m)}))
        streams.append(s)
    return clips, streams


def cmu_jumps(root: Path):
    out = []
    for name, rng, kind in [("13_39", None, "cmu_jump"), ("13_29", (1, 468), "cmu_jumpjack"),
                            ("13_30", (1, 216), "cmu_jumpjack"), ("13_31", (2725, 3017), "cmu_jumpjack")]:
        r = {"path": str(root / f"{name}.amc"), "asf_path": str(root / "13.asf"), "fps": "120"}
        if rng:
            r["start_frame_1based"], r["end_frame_1based"] = map(str, rng)
        m = load_clip_motion(r)
        out.append((kind, name, motion_stream(m), flights_from_motion(m)))
    return out


def table(rows, cols):
    w = {c: max(len(c), *(len(f"{r[c]}") for r in rows)) for c in cols}
    print("  ".join(c.ljust(w[c]) for c in cols))
    print("  ".join("-" * w[c] for c in cols))
    for r in rows:
        print("  ".join(f"{r[c]}".ljust(w[c]) for c in cols))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plot", type=Path, help="write figures (Fig. 4.8–4.11 style) into this folder")
    ap.add_argument("--quick", action="store_true", help="only the I5A3W feature set")
    a = ap.parse_args(argv)
    data = shared_data_dir()
    if data is None or not (data / "mocap_hdm05_cut").is_dir():
        print("bench_classification: shared/data/mocap_hdm05_cut not found (set MOTIONFUSION_DATA)", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    clips, streams = load_hdm05(data / "mocap_hdm05_cut")
    t_load = time.perf_counter() - t0
    classes = sorted({c.label for c in clips})
    actors = sorted({c.group for c in clips})
    print(f"HDM05: {len(clips)} clips, {len(classes)} classes, actors {actors}; virtual sensors + features "
          f"{t_load:.1f} s", file=sys.stderr)

    # -------------------------------------------------------------- 1. leave-one-actor-out
    fsets = ("I5A3W",) if a.quick else tuple(FEATURE_SETS)
    t0 = time.perf_counter()
    logo = leave_one_group_out(clips, feature_sets=fsets, keep_templates=True)
    t_templates = time.perf_counter() - t0
    acc_rows, acc = [], {}
    peer_time = 0.0
    confusions = {}
    for fs in fsets:
        cols = columns("I5A3W", fs)
        res = logo[fs]["by_mask"]
        yt, yk, ym, ynn = [], [], [], []
        for g in actors:
            tr = [c for c in clips if c.group != g]
            te = [c for c in clips if c.group == g]
            tp = time.perf_counter()
            peers = Peers([c.F[:, cols] for c in tr], [c.label for c in tr])
            k, m = peers.predict([c.F[:, cols] for c in te])
            peer_time += time.perf_counter() - tp
            tset = logo[fs]["templates"][g]
            for c in te:
                lab, *_ = decide(example_distances(c.F[:, cols], tset), tset.labels)
                ynn.append(lab)
            yt += [c.label for c in te]
            yk += k
            ym += m
        acc[fs] = {f"templates_{mk}": res[mk]["accuracy"] for mk in res}
        acc[fs]["templates_nearest_example"] = float(np.mean(np.array(ynn) == np.array(yt)))
        acc[fs]["knn_dtw"] = float(np.mean(np.array(yk) == np.array(yt)))
        acc[fs]["minirocket"] = float(np.mean(np.array(ym) == np.array(yt)))
        confusions[fs] = confusion(res["quantile"]["y_true"], res["quantile"]["y_pred"], classes)
        acc_rows.append({"feature_set": fs, **{k: f"{v:.3f}" for k, v in acc[fs].items()}})
    print("\n== leave-one-actor-out accuracy (110 HDM05 clips, 5 folds; same features and folds for all)")
    table(acc_rows, list(acc_rows[0]))
    print(f"(templates: learning + classifying all sets/masks {t_templates:.1f} s; peers {peer_time:.1f} s)")
    miss = [(t, p, f) for t, p, f in zip(logo["I5A3W"]["by_mask"]["quantile"]["y_true"],
                                          logo["I5A3W"]["by_mask"]["quantile"]["y_pred"],
                                          logo["I5A3W"]["by_mask"]["quantile"]["group"]) if t != p]
    print("I5A3W / quantile errors:", "; ".join(f"{g}: {t} → {p}" for t, p, g in miss) or "none")

    # -------------------------------------------------------------- 2. routines
    cols = columns("I5A3W", "I5A3W")
    tsets = logo["I5A3W"]["templates"]
    rr = routine_experiment(clips, tsets, cols, rate=RATE, tol_s=TOL, seed=0)
    peer_ok = {"knn_dtw": 0, "minirocket": 0}
    peer_ol = {"knn_dtw": 0.0, "minirocket": 0.0}
    for g, per in rr["per_group"].items():
        tr = [c for c in clips if c.group != g]
        peers = Peers([c.F for c in tr], [c.label for c in tr])
        F = per["F"]
        seg_F = []
        for s, e, lab in per["pred"]:
            seg_F.append(F[int(round(s * RATE)):max(int(round(e * RATE)), int(round(s * RATE)) + 2)])
        k, m = peers.predict(seg_F)
        for name, labs in (("knn_dtw", k), ("minirocket", m)):
            pred = [(s, e, lab) for (s, e, _), lab in zip(per["pred"], labs)]
            ev = evaluate_segments(pred, per["truth"], tol_s=TOL)
            peer_ok[name] += ev["correct"]
            peer_ol[name] += ev["overlap_label"] * ev["moves"]
    routine_acc = {"templates": rr["accuracy"], **{k: v / rr["moves"] for k, v in peer_ok.items()}}
    routine_ol = {"templates": rr["overlap_label"], **{k: v / rr["moves"] for k, v in peer_ol.items()}}
    print(f"\n== routines: 5 held-out actors × 22 clips in random order ({rr['moves']} moves)")
    rows = []
    for g, per in rr["per_group"].items():
        ev = per["eval"]
        rows.append({"actor": g, "duration_s": f"{per['duration_s']:.1f}", "computed": ev["computed"],
                     "boundaries_ok": ev["segmented"], "correct": ev["correct"],
                     "acc@0.15s": f"{ev['accuracy']:.2f}", "acc@0.3s": f"{per['accuracy_at'][0.3]:.2f}",
                     "acc@0.5s": f"{per['accuracy_at'][0.5]:.2f}", "overlap_label": f"{ev['overlap_label']:.2f}"})
    table(rows, list(rows[0]))
    print(f"total: templates {rr['accuracy']:.3f} at 0.15 s ({rr['accuracy_at'][0.3]:.3f} at 0.3 s, "
          f"{rr['accuracy_at'][0.5]:.3f} at 0.5 s, label of largest overlap {rr['overlap_label']:.3f}); "
          f"same segments labelled by 1-NN DTW {routine_acc['knn_dtw']:.3f} (largest overlap "
          f"{routine_ol['knn_dtw']:.3f}), MiniRocket {routine_acc['minirocket']:.3f} ({routine_ol['minirocket']:.3f})")

    # -------------------------------------------------------------- 3. jumps through contact phases
    jump_items = [("hdm05_hop" if c.label == "hopBothLegs1hops" else
                   ("hdm05_jog" if c.label.startswith("jog") else "hdm05_other"), c.file, s, c.extra["flights"], c)
                  for c, s in zip(clips, streams)]
    cmu = cmu_jumps(data / "mocap_cmu_exercises") if (data / "mocap_cmu_exercises").is_dir() else []
    jump_items += [(k, n, s, f, None) for k, n, s, f in cmu]
    sweep = []
    for fb in (None, 3.0):
        for tau in (10.0, 12.0, 15.0, 18.0, 21.0, 24.0, 27.0, 30.0, 35.0):
            tot = {}
            for kind, _, s, gt, _ in jump_items:
                j = segment_jumps(s, tau=tau, flight_below=fb)
                pred = [(x.flight_start / s.rate, x.flight_stop / s.rate) for x in j]
                grp = "jumps" if kind in ("hdm05_hop", "cmu_jump", "cmu_jumpjack") else kind
                T = tot.setdefault(grp, [0, 0, 0])
                if grp == "jumps":
                    ev = evaluate_boundaries(pred, gt, tol_s=TOL)
                    T[0] += ev["truth"]
                    T[1] += ev["computed"]
                    T[2] += ev["correct"]
                else:
                    T[1] += len(pred)
            J = tot["jumps"]
            sweep.append({"tau": tau, "flight_below": fb, "flights_truth": J[0], "detected": J[1], "correct": J[2],
                          "recall": J[2] / max(J[0], 1), "precision": J[2] / max(J[1], 1),
                          "false_jumps_non_jumping": tot.get("hdm05_other", [0, 0])[1],
                          "jumps_in_jog_clips": tot.get("hdm05_jog", [0, 0])[1]})
    for r in sweep:
        r["f1"] = 2 * r["correct"] / max(r["flights_truth"] + r["detected"], 1)
    best = max(sweep, key=lambda r: (r["f1"], -r["false_jumps_non_jumping"]))
    print("\n== contact-phase segmentation of floor jumps (flights vs mocap feet, tolerance 0.15 s)")
    table([{k: (f"{v:.2f}" if isinstance(v, float) and k not in ("tau",) else v) for k, v in r.items()} for r in sweep],
          list(sweep[0]))
    print(f"best: τ = {best['tau']} m/s², flight_below = {best['flight_below']} (F1 {best['f1']:.2f}); "
          f"the trampoline τ = 35 m/s² finds {next(r['correct'] for r in sweep if r['tau'] == 35.0)} flights")
    all_tset = learn_templates([(c.label, c.F, c.file) for c in clips])
    hop_rows = []
    for kind, name, s, gt, c in jump_items:
        if kind not in ("hdm05_hop", "cmu_jump"):
            continue
        tset = tsets[c.group] if c is not None else all_tset
        res = classify_stream(s, tset, segment="contact", tau=best["tau"], flight_below=best["flight_below"])
        hop_rows.append({"clip": Path(name).name, "jumps": len(res), "labels": ",".join(r.label[:10] for r in res),
                         "ok": len(res) == 1 and res[0].label == "hopBothLegs1hops"})
    n_ok = sum(r["ok"] for r in hop_rows)
    print(f"hop clips through contact segmentation + templates (held-out actor; CMU with all-HDM05 templates): "
          f"{n_ok}/{len(hop_rows)} give exactly one jump labelled hop")
    for r in hop_rows:
        if not r["ok"]:
            print(f"   {r['clip']}: {r['jumps']} jump(s) {r['labels']}")

    # -------------------------------------------------------------- 4. speed on a 10-minute stream
    g = actors[0]
    base = concatenate_streams([s for c, s in zip(clips, streams) if c.group == g])
    reps = int(np.ceil(600.0 * RATE / base.n_samples))
    long = concatenate_streams([base] * reps)[: int(600 * RATE)]
    tset = tsets[g]
    classify_stream(base[:3000], tset, segment="templates")  # warm-up (numba compile / cache load)
    classify_stream(base[:3000], tset, segment="contact", tau=best["tau"], flight_below=best["flight_below"])
    times = {}
    for mode in ("templates", "contact"):
        best_t = np.inf
        for _ in range(2):
            t1 = time.perf_counter()
            res = classify_stream(long, tset, segment=mode, tau=best["tau"], flight_below=best["flight_below"])
            best_t = min(best_t, time.perf_counter() - t1)
        times[mode] = (best_t, len(res))
    t1 = time.perf_counter()
    compute_features(long, features="I5A3W")
    t_feat = time.perf_counter() - t1
    print(f"\n== speed: {long.duration / 60:.0f}-minute {long.rate:.0f} Hz stream, 7 sensors, 11 templates "
          f"(single thread, after warm-up)")
    for mode, (t, n) in times.items():
        print(f"segment={mode:9s}  {t:.3f} s  ({n} segments; {t / 10:.4f} s per stream minute)")
    print(f"(features alone {t_feat:.3f} s)")

    # -------------------------------------------------------------- figures
    if a.plot:
        from motionfusion.viz.templates import plot_confusions, plot_template, plot_templates_overview, plot_timeline

        a.plot.mkdir(parents=True, exist_ok=True)
        plot_confusions({fs: confusions[fs] for fs in fsets}, classes, a.plot / "confusion_feature_sets.png")
        ts0 = tsets[actors[0]]
        plot_template(ts0.templates[classes.index("kickLFront1Reps")], ts0, a.plot / "template_kick.png")
        plot_templates_overview(ts0, a.plot / "templates_masked.png")
        per = rr["per_group"][actors[0]]
        plot_timeline([{"start_s": s, "end_s": e, "label": lab} for s, e, lab in per["pred"]], per["truth"],
                      per["duration_s"], a.plot / "routine_timeline.png", classes=classes,
                      title=f"routine of actor {actors[0]} (templates learned without {actors[0]})")
        print(f"figures in {a.plot}", file=sys.stderr)

    ta = acc["I5A3W"]
    out = {
        "accuracy": {"templates": ta["templates_quantile"], "templates_weighted": ta["templates_weighted"],
                     "templates_nomask": ta["templates_none"],
                     "templates_nearest_example": ta["templates_nearest_example"],
                     "knn_dtw": ta["knn_dtw"], "minirocket": ta["minirocket"]},
        "accuracy_by_feature_set": acc,
        "templates_minus_knn_dtw": ta["templates_quantile"] - ta["knn_dtw"],
        "templates_minus_minirocket": ta["templates_quantile"] - ta["minirocket"],
        "routine_accuracy": rr["accuracy"],
        "routine_accuracy_at": {str(k): v for k, v in rr["accuracy_at"].items()},
        "routine_overlap_label": rr["overlap_label"],
        "routine_accuracy_same_segments": routine_acc,
        "routine_overlap_label_same_segments": routine_ol,
        "contact_best": {k: best[k] for k in ("tau", "flight_below", "recall", "precision", "f1",
                                              "false_jumps_non_jumping", "jumps_in_jog_clips")},
        "contact_tau35_recall": next(r["recall"] for r in sweep if r["tau"] == 35.0 and r["flight_below"] is None),
        "hop_clips_one_jump_labelled_hop": f"{n_ok}/{len(hop_rows)}",
        "seconds_per_stream_minute": times["templates"][0] / 10.0,
        "seconds_per_stream_minute_contact": times["contact"][0] / 10.0,
        "seconds_10min_stream": {k: v[0] for k, v in times.items()},
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
