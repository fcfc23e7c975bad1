"""Virtual IMUs from real markers against the real IMUs of the Kiel trial (../shared/data §7).

For each of 13 body-worn sensors (16 in the file; the pocket and ankle sensors have no marker
cluster), the sensor is simulated from its marker cluster (``simulate_imu_from_markers``, 10 Hz
low-pass, gaps filled, edge samples trimmed) and its |a| is compared with the real
accelerometer's |a| (same 10 Hz low-pass) by Pearson's r — |a| does not depend on the unknown
mounting rotation. Three variants on the same frames:

* ``raw``: no low-pass (the old simulate-imu default);
* ``centroid``: the sensor at the cluster centroid (the layout without placement);
* ``placed``: sensor offset and rotation from :func:`estimate_sensor_placement`, fitted on the
  FIRST half of the excerpt and r measured on the SECOND half only (held out; the excerpt is
  1.5 s, so each half is 0.75 s — about one stride).

The two systems were not started together: the IMU lag (whole frames) is chosen once, by the
mean r over all sensors of the centroid variant, and is the same for every variant. The peer is
the real IMU itself; there is no other implementation to compare with.

Run: ``.venv/bin/python benchmarks/bench_virtual_markers.py`` (a few seconds).
"""
from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

from motionfusion.io.bids import read_bids_motion
from motionfusion.io.c3d import MarkerData
from motionfusion.sensors.virtual import RigidityWarning, _lowpass, estimate_sensor_placement, \
    simulate_imu_from_markers

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "bids_motion_kiel_sample"
STEM = "sub-pp003_task-obstacleHigh_tracksys-"
#: IMU name → marker cluster (Kiel marker set; lfHd is never seen in the excerpt)
GROUPS = {"head": ["rfHd", "lbHd", "rbHd"], "sternum": ["mSter1", "mSter2", "mSter3"],
          "leftUpperArm": ["lSho", "lUa", "lElbl"], "rightUpperArm": ["rSho", "rUa", "rElbl"],
          "leftForeArm": ["lFrm", "lWrr", "lWru"], "rightForeArm": ["rFrm", "rWrr", "rWru"],
          "pelvis": ["lAsis", "rAsis", "lPsis", "rPsis"],
          "leftThigh": ["lTh1", "lTh2", "lTh3", "lTh4"], "rightThigh": ["rTh1", "rTh2", "rTh3", "rTh4"],
          "leftShank": ["lSk1", "lSk2", "lSk3", "lSk4"], "rightShank": ["rSk1", "rSk2", "rSk3", "rSk4"],
          "leftFoot": ["lToe", "lHeel", "lAnk"], "rightFoot": ["rToe", "rHeel", "rAnk"]}
EDGE = 5  # frames dropped at both ends of every comparison (filter and difference end effects)


def load():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the file's unit metadata is wrong (g, mm): the reader warns
        mk = read_bids_motion(DATA / f"{STEM}omc_motion.tsv").markers
        imu = read_bids_motion(DATA / f"{STEM}imu_motion.tsv").imu
    return mk, imu


def aligned(mk: MarkerData, imu_acc: np.ndarray, lag: int):
    """Markers and IMU acc on common frames: IMU sample n + lag ↔ marker frame n."""
    n = min(mk.n_frames, imu_acc.shape[0] - lag) if lag >= 0 else min(mk.n_frames + lag, imu_acc.shape[0])
    m0, i0 = (0, lag) if lag >= 0 else (-lag, 0)
    return MarkerData(mk.labels, mk.positions[m0:m0 + n], mk.rate, meta=mk.meta), imu_acc[i0:i0 + n]


def corr(a, b, sl=slice(None)):
    a, b = a[sl], b[sl]
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def simulate(mk, groups, smooth_hz=10.0):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", RigidityWarning)
        s = simulate_imu_from_markers(mk, mk.rate, groups, smooth_hz=smooth_hz)
    return s, [str(x.message) for x in w if issubclass(x.category, RigidityWarning)]


def main() -> int:
    if not DATA.is_dir():
        print(f"no data at {DATA}", file=sys.stderr)
        return 1
    mk, imu = load()
    real_all = _lowpass(imu.acc, imu.rate, 10.0)
    names = [n for n in GROUPS if n in imu.names]

    def mean_r(lag):
        m2, a2 = aligned(mk, real_all, lag)
        s, _ = simulate(m2, {n: GROUPS[n] for n in names})
        sl = slice(EDGE, -EDGE)
        return np.nanmean([corr(np.linalg.norm(s.acc[:, k], axis=1),
                                np.linalg.norm(a2[:, imu.names.index(n)], axis=1), sl) for k, n in enumerate(names)])

    lag = max(range(-10, 11), key=mean_r)
    m2, real = aligned(mk, real_all, lag)
    raw_imu = aligned(mk, imu.acc, lag)[1]
    N = m2.n_frames
    half = N // 2
    test = slice(half + EDGE, N - EDGE)
    s_raw, _ = simulate(m2, {n: GROUPS[n] for n in names}, smooth_hz=None)
    s_c, warns = simulate(m2, {n: GROUPS[n] for n in names})
    placed = {}
    for n in names:
        idx = [m2.index(x) for x in GROUPS[n]]
        pl = estimate_sensor_placement(m2.positions[:, idx], raw_imu[:, imu.names.index(n)], m2.rate,
                                       frames=np.arange(EDGE, half))
        placed[n] = pl.as_group(GROUPS[n])
        placed[n]["_rms"] = (pl.rms_before, pl.rms_after)
    s_p, _ = simulate(m2, {n: {k: v for k, v in placed[n].items() if k != "_rms"} for n in names})
    rows = []
    for k, n in enumerate(names):
        b = np.linalg.norm(real[:, imu.names.index(n)], axis=1)
        br = np.linalg.norm(raw_imu[:, imu.names.index(n)], axis=1)
        r = {"sensor": n, "markers": "+".join(GROUPS[n]),
             "r_raw": corr(np.linalg.norm(s_raw.acc[:, k], axis=1), br, test),
             "r_centroid": corr(np.linalg.norm(s_c.acc[:, k], axis=1), b, test),
             "r_placed": corr(np.linalg.norm(s_p.acc[:, k], axis=1), b, test),
             "r_centroid_all": corr(np.linalg.norm(s_c.acc[:, k], axis=1), b, slice(EDGE, -EDGE)),
             "mean_acc_raw": float(np.nanmean(np.linalg.norm(s_raw.acc[:, k], axis=1))),
             "mean_acc_10hz": float(np.nanmean(np.linalg.norm(s_c.acc[:, k], axis=1))),
             "mean_acc_real": float(np.nanmean(b)),
             "lever_arm_cm": float(np.linalg.norm(placed[n]["offset"]) * 100),
             "fit_rms_before": placed[n]["_rms"][0], "fit_rms_after": placed[n]["_rms"][1]}
        rows.append(r)
    print(f"Kiel trial, {N} frames at {m2.rate:.2f} Hz, IMU lag {lag} frames; r of |a| on the held-out "
          f"second half ({test.stop - test.start} frames); placement fitted on the first half")
    print(f"{'sensor':14s} {'r raw':>6s} {'r 10Hz':>7s} {'r placed':>8s} {'r all':>6s} {'lever cm':>8s} "
          f"{'fit rms m/s²':>13s} {'mean|a| raw/10Hz/real':>22s}")
    for r in rows:
        print(f"{r['sensor']:14s} {r['r_raw']:6.3f} {r['r_centroid']:7.3f} {r['r_placed']:8.3f} "
              f"{r['r_centroid_all']:6.3f} {r['lever_arm_cm']:8.1f} {r['fit_rms_before']:6.2f}→{r['fit_rms_after']:5.2f} "
              f"{r['mean_acc_raw']:7.2f}/{r['mean_acc_10hz']:5.2f}/{r['mean_acc_real']:5.2f}")
    for w in warns:
        print("warning:", w)
    print(json.dumps({"lag_frames": lag, "frames": N, "test_frames": test.stop - test.start, "rows": rows,
                      "rigidity_warnings": warns}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
