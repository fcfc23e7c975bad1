"""Reading external BVH files — us against bvhio in the same run, on the same files.

Input: every Bandai Namco dataset-1 BVH in ``../shared/data/mocap_bandai_namco_1/data`` (174
files, 6 channels on every joint, y-up, cm) and the three small BVH families of
``tests/io/data`` (Mixamo-, CMU/PyMO-, bvh-python-style). ``--quick``: 10 Bandai files.

* ``ours_read_frames_per_s`` / ``peer_read_frames_per_s``: parsing the files (ours: text → SI
  channels + skeleton; bvhio: ``readAsHierarchy``).
* ``ours_fk_frames_per_s`` / ``peer_fk_frames_per_s``: world positions of all joints of all frames
  (ours: one numba FK call, compile excluded; bvhio: ``loadPose`` + ``PositionWorld`` per frame).
* ``max_diff_m``: largest joint-position difference to bvhio over every frame of every file (bvhio
  computes in float32, so ≈ 1e-6 m is its floor); ``max_diff_f64_m``: the same against bvhio's
  reading recomputed in float64 (``tests/io/test_bvh.py::_bvhio_semantics_fk``).

One core (``os.sched_setaffinity``); the machine is shared, so timings vary between runs.
Run: ``python benchmarks/bench_bvh_io.py [--quick]``; the last line is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "io"))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    import numpy as np
    import bvhio

    from motionfusion.io.bvh import read_bvh
    from test_bvh import _bvhio_semantics_fk

    bandai = sorted((ROOT.parent / "shared" / "data" / "mocap_bandai_namco_1" / "data").glob("*.bvh"))
    if a.quick:
        bandai = bandai[::max(1, len(bandai) // 10)][:10]
    families = {"bandai": bandai, **{p.stem: [p] for p in sorted((ROOT / "tests" / "io" / "data").glob("*.bvh"))}}
    read_bvh(families["mixamo_style"][0]).joint_positions()  # numba compile outside the timing
    rows, t = [], {"ours_read": 0.0, "peer_read": 0.0, "ours_fk": 0.0, "peer_fk": 0.0}
    n_total = 0
    for fam, files in families.items():
        worst = worst64 = 0.0
        n_fr = 0
        for p in files:
            t0 = time.perf_counter()
            m = read_bvh(p, unit=0.01, up="z")
            t1 = time.perf_counter()
            P = m.skeleton.forward_kinematics(m.channels)[1]
            t2 = time.perf_counter()
            root = bvhio.readAsHierarchy(str(p))
            joints = root.layout()
            t3 = time.perf_counter()
            theirs = np.empty((m.n_frames, len(joints), 3))
            for f in range(m.n_frames):
                root.loadPose(f)
                theirs[f] = [list(j.PositionWorld) for j, _, _ in joints]
            t4 = time.perf_counter()
            t["ours_read"] += t1 - t0
            t["ours_fk"] += t2 - t1
            t["peer_read"] += t3 - t2
            t["peer_fk"] += t4 - t3
            idx = [m.skeleton.index(j.Name) for j, _, _ in joints]
            worst = max(worst, float(np.abs(P[:, idx] - theirs * 0.01).max()))
            P64, names = _bvhio_semantics_fk(p, np.arange(m.n_frames))
            worst64 = max(worst64, float(np.abs(P[:, [m.skeleton.index(n) for n in names]] - P64 * 0.01).max()))
            n_fr += m.n_frames
        n_total += n_fr
        rows.append({"family": fam, "files": len(files), "frames": n_fr, "max_diff_m": worst, "max_diff_f64_m": worst64})
    print(f"{'family':<16}{'files':>6}{'frames':>8}{'vs bvhio (m)':>14}{'vs f64 (m)':>12}")
    for r in rows:
        print(f"{r['family']:<16}{r['files']:>6}{r['frames']:>8}{r['max_diff_m']:>14.2e}{r['max_diff_f64_m']:>12.1e}")
    out = {k + "_frames_per_s": round(n_total / v, 1) for k, v in t.items() if v > 0}
    out["read_speedup_vs_peer"] = round(t["peer_read"] / t["ours_read"], 2)
    out["fk_speedup_vs_peer"] = round(t["peer_fk"] / t["ours_fk"], 1)
    print(f"read: ours {out['ours_read_frames_per_s']:.0f} frames/s, bvhio {out['peer_read_frames_per_s']:.0f}; "
          f"FK: ours {out['ours_fk_frames_per_s']:.0f} frames/s, bvhio {out['peer_fk_frames_per_s']:.0f} (one core)")
    out["families"] = rows
    out["max_diff_m"] = max(r["max_diff_m"] for r in rows)
    out["max_diff_f64_m"] = max(r["max_diff_f64_m"] for r in rows)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
