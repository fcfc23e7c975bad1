"""Peak memory of ``render``: streaming to the file (ours) vs holding the recording in memory (the peer).

Input: the bundled HDM05 kick clip looped to ``--seconds`` (default 60 s) at 120 Hz, rendered on
the mean body (full mesh) by a Kinect v1 at 640×480 and the default 30 Hz, noise model "none"
(the sensor model's temporaries are per frame and do not change the comparison; it only makes
the run 9× longer). Each variant runs in its own process; its peak RSS is that process's
``ru_maxrss``.

* ours: :func:`motionfusion.body.recording.render_to_file` (frame by frame into pre-sized,
  frame-chunked HDF5 datasets) on the whole clip;
* peer: :func:`motionfusion.body.recording.render_recording` (all frames in memory, then
  :func:`write_recording`), the way ``render`` worked before, on two shorter prefixes; its
  per-frame cost is the slope between them, and its figure for the whole clip the extrapolation
  (running it would need tens of GB at 120 Hz). It is already leaner than the old code, which
  also kept every posed mesh in float64: that measured 10.4 MB per frame (the same 60→240-frame
  slope, 640×480, at 120 Hz), this path ≈4.8 MB (two float64 depth images).

Run: ``python benchmarks/bench_render_memory.py [--seconds 60]``; the last line is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

CHILD = r"""
import resource, sys, time
import numpy as np
from motionfusion.body import load
from motionfusion.body.recording import render_recording, render_to_file, write_recording
from motionfusion.datasets import bundled
from motionfusion.io.formats import load_motion
from motionfusion.motion import Motion
mode, seconds, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
m = load_motion(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))
n = int(round(seconds * m.rate)) + 1
reps = -(-n // m.n_frames)
ch = np.concatenate([m.channels] * reps)[:n]
m = Motion(m.skeleton, ch, m.rate, name="kick looped")
body = load()
t = time.perf_counter()
if mode == "stream":
    rec = render_to_file(out, m, body, camera="kinect1", noise="none", force=True)
    frames = len(rec)
else:
    rec = render_recording(m, body, camera="kinect1", noise="none")
    write_recording(out, rec, force=True)
    frames = len(rec)
print(frames, time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def run(mode, seconds, out):
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=str(ROOT / "src"))
    r = subprocess.run([sys.executable, "-c", CHILD, mode, str(seconds), out], capture_output=True, text=True,
                       env=env, check=True)
    frames, wall, kb = r.stdout.split()[-3:]
    return int(frames), float(wall), int(kb) / 1024.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        fs, ws, ms = run("stream", a.seconds, os.path.join(d, "s.h5"))
        f1, _, m1 = run("memory", 2.0, os.path.join(d, "m1.h5"))
        f2, _, m2 = run("memory", 6.0, os.path.join(d, "m2.h5"))
        size_mb = os.path.getsize(os.path.join(d, "s.h5")) / 2**20
    per_frame = (m2 - m1) / (f2 - f1)
    peer_full = m1 + per_frame * (fs - f1)
    peer_120 = m1 + per_frame * (a.seconds * 120 - f1)
    res = {"seconds": a.seconds, "frames_30hz": fs, "stream_peak_rss_mb": round(ms, 1), "stream_wall_s": round(ws, 1),
           "file_mb": round(size_mb, 1), "peer_mb_per_frame": round(per_frame, 2),
           "peer_peak_rss_mb_extrapolated_30hz": round(peer_full, 0),
           "peer_peak_rss_mb_extrapolated_120hz": round(peer_120, 0), "peer_measured": {f1: round(m1, 1), f2: round(m2, 1)},
           "ratio_30hz": round(peer_full / ms, 1)}
    print(f"render of {a.seconds:g} s, Kinect v1 640x480, full mesh")
    print(f"{'variant':40s} {'frames':>7s} {'peak RSS MB':>12s}")
    print(f"{'ours: render_to_file (30 Hz)':40s} {fs:7d} {ms:12.0f}")
    print(f"{'peer: in memory (measured)':40s} {f1:7d} {m1:12.0f}")
    print(f"{'peer: in memory (measured)':40s} {f2:7d} {m2:12.0f}")
    print(f"{'peer: in memory, extrapolated 30 Hz':40s} {fs:7d} {peer_full:12.0f}")
    print(f"{'peer: in memory, extrapolated 120 Hz':40s} {int(a.seconds * 120):7d} {peer_120:12.0f}")
    print(f"peer {per_frame:.2f} MB per frame; file {size_mb:.0f} MB; ours took {ws:.0f} s wall")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
