"""Benchmark: IMU orientation estimation on BROAD (ours vs VQF, Fusion, Madgwick), cross-validated.

Runs, in one process on the same arrays, on the BROAD trials of ``../shared/data/imu_broad``
(five of BROAD's 39 trials):

* ``ours``          — motionfusion's Kalman filter (thesis §2.2) with its defaults and BROAD's
                      sensor profile (``io.broad.BROAD_SENSOR_PARAMS``: magnetometer latency);
* ``ours_nodelay``  — the same without the latency (plain defaults);
* ``vqf``           — VQF (Laidig & Seel 2023), causal, default parameters;
* ``vqf_offline``   — VQF's acausal offline variant (for reference, not a causal peer);
* ``fusion``        — x-io Fusion AHRS (imufusion) with its gyroscope-bias module, defaults;
* ``madgwick``      — Madgwick 2010 (package ``ahrs``), β = 0.12 (BROAD's TAGP);

and BROAD's published Madgwick/Mahony TAGP results (``reference_results/*.json``).

Tuning protocol (the figure that says how we do on trials we did not tune on)
-----------------------------------------------------------------------------
Our few tuned parameters (:data:`GRID`: 4 parameters, 2–3 values each, 36 points) are chosen by
leave-one-trial-out cross-validation: for each trial, the grid point with the lowest mean total
RMSE on the *other* trials is run on it. ``cv_mean_total_rmse_deg`` is the mean of these
held-out errors; the per-fold choices are printed and in the JSON (``cv_folds``). VQF gets the
same protocol over its two time constants (:data:`VQF_GRID`, ``vqf_cv``); its untuned default
run is ``vqf`` (its CV figure equals its plain figure). The defaults of the package are the grid
point chosen on all trials (``all_trials_choice``; ``defaults_match_protocol`` says whether they
still agree). Every other parameter is physical, from a data sheet or VQF's published defaults.

Also measured (no tuning on them): every 3rd and 6th sample of each trial (95 / 48 Hz, the
reference downsampled alike: ``downsampled``), synthetic magnets on the real recordings (a 12 µT offset
fixed to the sensor from 30 % into the movement, and a dipole at a fixed place 25 cm from the
movement centre, its field rotated into the sensor with the optical reference) — a stand-in for
BROAD's attached/stationary magnet trials that are not in ``shared/`` — and one absurd
(1e30 m/s²) accelerometer sample.

The last line is one JSON object: ``total_rmse_deg`` / ``heading_rmse_deg`` /
``inclination_rmse_deg`` (estimator → trial → deg), ``mean_total_rmse_deg``,
``cv_mean_total_rmse_deg``, ``cv_total_rmse_deg`` (estimator → trial, held-out), ``cv_folds``,
``samples_per_s`` (estimator → samples/s: CPU time of the calling thread, pinned to one core,
best of 3, end-to-end call — robust to other load on a shared machine), synthetic and
robustness figures, reference values and ratios.

Usage: ``python benchmarks/bench_orientation.py [--skip-madgwick] [--data DIR]``
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

import numpy as np  # noqa: E402

from motionfusion import rotations as rot  # noqa: E402
from motionfusion.evaluation.orientation import load_reference_results, orientation_rmse  # noqa: E402
from motionfusion.io.broad import BROAD_SENSOR_PARAMS, list_broad_trials, read_broad  # noqa: E402
from motionfusion.sensors.orientation import (  # noqa: E402
    DEFAULT_PARAMS, ImplausibleSampleWarning, estimate_orientation,
)

DATA = REPO.parent / "shared" / "data" / "imu_broad"

#: The tuned parameters of ``ours`` and their candidate values (everything else is fixed).
GRID = {
    "acc_tau": (1.5, 2.0, 3.0),        # s      gravity low-pass time constant
    "acc_noise": (0.035, 0.05, 0.07),  # rad·√s inclination measurement noise
    "hard_iron_tau": (0.0, 10.0),      # s      online hard-iron fit: off / forgetting time
    "mag_delay": (0.0, 0.035),         # s      the sensor's magnetometer latency (a sensor property)
}
#: VQF's time constants, tuned with the same protocol (its defaults: tauAcc 3, tauMag 9).
VQF_GRID = {"tauAcc": (2.0, 3.0, 4.5), "tauMag": (5.0, 9.0, 15.0)}


def _grid_points(grid):
    keys = list(grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]


def _loto(err):
    """Leave-one-trial-out over an error matrix (grid points × trials).

    Returns ``(test_errors, chosen_index_per_fold, all_trials_index)``.
    """
    n_t = err.shape[1]
    test, chosen = [], []
    for j in range(n_t):
        train = [i for i in range(n_t) if i != j]
        c = int(np.argmin(err[:, train].mean(axis=1)))
        chosen.append(c)
        test.append(float(err[c, j]))
    return test, chosen, int(np.argmin(err.mean(axis=1)))


def _ffill(a):
    ok = np.isfinite(a).all(axis=1)
    idx = np.where(ok, np.arange(len(a)), 0)
    np.maximum.accumulate(idx, out=idx)
    out = a[idx]
    out[: int(np.argmax(ok))] = a[int(np.argmax(ok))]
    return out


def synthetic_magnet(trial, kind, seed=0):
    """The trial's magnetometer with a synthetic magnet (see the module docstring)."""
    m = trial.stream.mag[:, 0].copy()
    n, rate = len(m), trial.rate
    mov = np.flatnonzero(trial.movement)
    t_on = mov[0] + int(0.3 * (mov[-1] - mov[0]))
    rng = np.random.default_rng(seed)
    if kind == "attached":
        o = rng.standard_normal(3)
        o *= 12.0 / np.linalg.norm(o)
        ramp = np.clip((np.arange(n) - t_on) / (2 * rate), 0, 1)[:, None]
        return m + ramp * o
    q, p = _ffill(trial.opt_quat), _ffill(trial.opt_pos)
    c = np.median(p[trial.movement], axis=0)
    d = rng.standard_normal(3)
    d[2] = 0.0
    p0 = c + 0.25 * d / np.linalg.norm(d)
    mom = rng.standard_normal(3)
    mom /= np.linalg.norm(mom)
    rv = p - p0
    dist = np.linalg.norm(rv, axis=1, keepdims=True)
    u = rv / dist
    b_world = 0.02 * (3 * (u @ mom)[:, None] * u - mom) / dist ** 3   # µT; 40 µT at 10 cm
    return m + rot.rotate(rot.conjugate(q), b_world)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skip-madgwick", action="store_true", help="skip the slow pure-Python ahrs Madgwick")
    ap.add_argument("--data", default=str(DATA), help="folder with BROAD *.hdf5 trials")
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    except (AttributeError, OSError):
        pass

    files = list_broad_trials(args.data)
    if len(files) < 2:
        sys.exit(f"need at least two BROAD trials in {args.data}")
    trials = [read_broad(p) for p in files]
    names = [tr.name for tr in trials]
    refs = load_reference_results(Path(args.data) / "reference_results")

    def run(tr, method, p, mag=None):
        s = tr.stream
        return estimate_orientation(s.acc[:, 0], s.gyr[:, 0], s.mag[:, 0] if mag is None else mag,
                                    rate=s.rate, method=method, **p)

    def score(tr, q):
        return orientation_rmse(q, tr.opt_quat, tr.movement)

    # compile the numba kernel (cached on disk afterwards) before timing anything
    run(trials[0], "ours", {})

    runs = {
        "ours": ("ours", dict(BROAD_SENSOR_PARAMS), 3),
        "ours_nodelay": ("ours", {}, 3),
        "vqf": ("vqf", {}, 3),
        "vqf_offline": ("vqf_offline", {}, 1),
        "fusion": ("fusion", {}, 1),
    }
    if not args.skip_madgwick:
        runs["madgwick"] = ("madgwick", {"beta": 0.12}, 1)
    res = {k: {} for k in runs}
    tim = {k: [0, 0.0] for k in runs}
    for tr in trials:
        for key, (method, p, reps) in runs.items():
            best = np.inf
            for _ in range(reps):
                t0 = time.thread_time()
                q = run(tr, method, p)
                best = min(best, time.thread_time() - t0)
            res[key][tr.name] = score(tr, q)
            tim[key][0] += len(q)
            tim[key][1] += best
        print(f"  done {tr.name}", file=sys.stderr)

    # ---------------- leave-one-trial-out cross-validation
    print("  cross-validation grids ...", file=sys.stderr)
    cv = {}
    for key, method, grid in (("ours", "ours", GRID), ("vqf_cv", "vqf", VQF_GRID)):
        pts = _grid_points(grid)
        err = np.array([[score(tr, run(tr, method, p))["total_rmse_deg"] for tr in trials] for p in pts])
        test, chosen, all_i = _loto(err)
        cv[key] = {"test": dict(zip(names, test)), "mean": float(np.mean(test)),
                   "folds": [{"held_out": n, "chosen": pts[c], "test_total_rmse_deg": e,
                              "train_mean_total_rmse_deg": float(np.delete(err[c], j).mean())}
                             for j, (n, c, e) in enumerate(zip(names, chosen, test))],
                   "all_trials_choice": pts[all_i], "all_trials_mean": float(err[all_i].mean()),
                   "grid_points": len(pts)}
    cv["vqf"] = {"test": {n: res["vqf"][n]["total_rmse_deg"] for n in names},
                 "mean": float(np.mean([res["vqf"][n]["total_rmse_deg"] for n in names]))}
    ours_default = {**DEFAULT_PARAMS, **BROAD_SENSOR_PARAMS}
    choice = cv["ours"]["all_trials_choice"]
    defaults_match = all(abs(ours_default[k] - v) < 1e-12 for k, v in choice.items())

    # ---------------- synthetic magnets and one absurd sample (no tuning on these)
    print("  synthetic magnets ...", file=sys.stderr)
    synth = {"ours": {}, "vqf": {}}
    for tr in trials:
        if "magnet" in tr.name:
            continue  # already disturbed
        for kind in ("attached", "stationary"):
            mag = synthetic_magnet(tr, kind)
            synth["ours"][f"{tr.name[:2]}_{kind}"] = score(tr, run(tr, "ours", dict(BROAD_SENSOR_PARAMS), mag))["total_rmse_deg"]
            synth["vqf"][f"{tr.name[:2]}_{kind}"] = score(tr, run(tr, "vqf", {}, mag))["total_rmse_deg"]
    synth_mean = {k: float(np.mean(list(v.values()))) if v else float("nan") for k, v in synth.items()}

    import vqf as _vqflib

    tr = trials[0]
    s = tr.stream
    acc_bad = s.acc[:, 0].copy()
    acc_bad[len(acc_bad) // 2, 2] = 1e30
    spike = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ImplausibleSampleWarning)
        for m, p in (("ours", dict(BROAD_SENSOR_PARAMS)), ("vqf", {})):
            q = estimate_orientation(acc_bad, s.gyr[:, 0], s.mag[:, 0], rate=s.rate, method=m, **p)
            spike[m] = score(tr, q)["total_rmse_deg"]
    raw = _vqflib.VQF(1.0 / s.rate).updateBatch(np.ascontiguousarray(s.gyr[:, 0]), acc_bad,
                                                np.ascontiguousarray(s.mag[:, 0]))["quat9D"]
    spike["vqf_library_unscreened"] = score(tr, raw)["total_rmse_deg"]

    # ---------------- lower sampling rates (no tuning: the defaults tuned at 285.7 Hz)
    # every k-th sample of IMU, optical reference and movement mask; users record at 30-200 Hz
    print("  downsampled ...", file=sys.stderr)
    down = {"ours": {}, "vqf": {}}
    for key, p in (("ours", dict(BROAD_SENSOR_PARAMS)), ("vqf", {})):
        for k in (3, 6):
            e = {}
            for tr in trials:
                s = tr.stream
                q = estimate_orientation(s.acc[::k, 0], s.gyr[::k, 0], s.mag[::k, 0], rate=s.rate / k,
                                         method=key, **p)
                e[tr.name] = orientation_rmse(q, tr.opt_quat[::k], tr.movement[::k])["total_rmse_deg"]
            down[key][f"every_{k}"] = {"rate_hz": trials[0].stream.rate / k, "total_rmse_deg": e,
                                       "mean_total_rmse_deg": float(np.mean(list(e.values())))}

    # ---------------- table
    ref_keys = [r for r in ("madgwick", "mahony") if r in refs]
    cols = list(runs) + ["ours_cv", "vqf_cv"] + [f"{r}_ref" for r in ref_keys]

    def val(c, n, metric="total_rmse_deg"):
        if c in runs:
            return res[c][n][metric]
        if c in ("ours_cv", "vqf_cv"):
            return cv[c.replace("_cv", "") if c == "ours_cv" else c]["test"][n] if metric == "total_rmse_deg" else float("nan")
        return refs[c[:-4]].get(n, {}).get(metric, float("nan"))

    print("total RMSE [deg], below it heading/inclination; BROAD metrics over the movement samples")
    print("ours_cv / vqf_cv: each trial run with the parameters chosen on the other trials")
    print(f"{'trial':30s}" + "".join(f"{c:>13s}" for c in cols))
    for n in names:
        print(f"{n[:30]:30s}" + "".join(f"{val(c, n):13.3f}" for c in cols))
        print(f"{'':30s}" + "".join(f"{val(c, n, 'heading_rmse_deg'):7.2f}/{val(c, n, 'inclination_rmse_deg'):<5.2f}"
                                    for c in cols))
    means = {c: float(np.mean([val(c, n) for n in names])) for c in cols}
    print(f"{'mean over these trials':30s}" + "".join(f"{means[c]:13.3f}" for c in cols))
    sps = {k: tim[k][0] / tim[k][1] for k in runs}
    print(f"{'samples/s (one core)':30s}" + "".join(f"{sps[c]:13.3g}" if c in sps else f"{'-':>13s}" for c in cols))
    print("\nleave-one-trial-out folds (ours):")
    for f in cv["ours"]["folds"]:
        print(f"  held out {f['held_out'][:30]:30s} test {f['test_total_rmse_deg']:.3f}  "
              f"(train {f['train_mean_total_rmse_deg']:.3f})  chosen {f['chosen']}")
    print("leave-one-trial-out folds (VQF, tauAcc/tauMag):")
    for f in cv["vqf_cv"]["folds"]:
        print(f"  held out {f['held_out'][:30]:30s} test {f['test_total_rmse_deg']:.3f}  chosen {f['chosen']}")
    print(f"CV mean total RMSE: ours {cv['ours']['mean']:.3f}, VQF default {cv['vqf']['mean']:.3f}, "
          f"VQF tuned the same way {cv['vqf_cv']['mean']:.3f}")
    print(f"all-trials choice (ours): {choice} -> mean {cv['ours']['all_trials_mean']:.3f}; "
          f"package defaults {'match' if defaults_match else 'DO NOT match'} it")
    print(f"synthetic magnets: ours {synth_mean['ours']:.3f}, VQF {synth_mean['vqf']:.3f}  "
          + ", ".join(f"{k} {synth['ours'][k]:.2f}/{synth['vqf'][k]:.2f}" for k in synth["ours"]))
    print(f"one 1e30 m/s² acc sample in {tr.name}: ours {spike['ours']:.3f}, VQF (screened input) "
          f"{spike['vqf']:.3f}, VQF library on the raw input {spike['vqf_library_unscreened']:.1f}")

    print("every k-th sample (no retuning): mean total RMSE  "
          + "; ".join(f"{m} x{k}: {down[m][f'every_{k}']['mean_total_rmse_deg']:.3f}"
                      for m in down for k in (3, 6)))

    below_madgwick = ({n: res["ours"][n]["total_rmse_deg"] < refs["madgwick"][n]["total_rmse_deg"] for n in names}
                      if "madgwick" in refs else {})
    below_madgwick_cv = ({n: cv["ours"]["test"][n] < refs["madgwick"][n]["total_rmse_deg"] for n in names}
                         if "madgwick" in refs else {})
    out = {
        "total_rmse_deg": {k: {n: res[k][n]["total_rmse_deg"] for n in names} for k in runs},
        "heading_rmse_deg": {k: {n: res[k][n]["heading_rmse_deg"] for n in names} for k in runs},
        "inclination_rmse_deg": {k: {n: res[k][n]["inclination_rmse_deg"] for n in names} for k in runs},
        "mean_total_rmse_deg": {k: means[k] for k in runs},
        "cv_mean_total_rmse_deg": {"ours": cv["ours"]["mean"], "vqf": cv["vqf"]["mean"],
                                   "vqf_tuned": cv["vqf_cv"]["mean"]},
        "cv_total_rmse_deg": {"ours": cv["ours"]["test"], "vqf": cv["vqf"]["test"], "vqf_tuned": cv["vqf_cv"]["test"]},
        "cv_folds": {"ours": cv["ours"]["folds"], "vqf_tuned": cv["vqf_cv"]["folds"]},
        "cv_grid": {"ours": GRID, "vqf_tuned": VQF_GRID},
        "all_trials_choice": {"ours": choice, "vqf_tuned": cv["vqf_cv"]["all_trials_choice"]},
        "all_trials_mean_total_rmse_deg": {"ours": cv["ours"]["all_trials_mean"],
                                           "vqf_tuned": cv["vqf_cv"]["all_trials_mean"]},
        "defaults_match_protocol": defaults_match,
        "samples_per_s": sps,
        "synthetic_magnet_total_rmse_deg": synth,
        "synthetic_magnet_mean_total_rmse_deg": synth_mean,
        "acc_spike_1e30_total_rmse_deg": spike,
        "downsampled": down,
        "reference_tagp_total_rmse_deg": {r: {n: refs[r][n]["total_rmse_deg"] for n in names} for r in ref_keys},
        "reference_mean_total_rmse_deg": {r: means[f"{r}_ref"] for r in ref_keys},
        "ratios": {
            "ours_over_vqf_mean_error": means["ours"] / means["vqf"],
            "ours_over_vqf_cv_mean_error": cv["ours"]["mean"] / cv["vqf"]["mean"],
            "ours_over_vqf_tuned_cv_mean_error": cv["ours"]["mean"] / cv["vqf_cv"]["mean"],
            "ours_over_vqf_offline_mean_error": means["ours"] / means["vqf_offline"],
            "ours_over_madgwick_ref_mean_error": (means["ours"] / means["madgwick_ref"]
                                                  if "madgwick_ref" in means else None),
            "ours_over_vqf_samples_per_s": sps["ours"] / sps["vqf"],
            "ours_over_fusion_samples_per_s": sps["ours"] / sps["fusion"],
        },
        "ours_below_madgwick_ref": below_madgwick,
        "ours_cv_below_madgwick_ref": below_madgwick_cv,
        "ours_params": ours_default,
        "trials": names,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
