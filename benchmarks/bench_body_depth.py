"""Skin + render of the body model into depth images — us against Embree (embreex), same run.

For a real HDM05 motion retargeted onto the mean body, every frame is skinned (numba LBS) and
rendered by our numba z-buffer; the peer casts one ray per pixel through Intel Embree
(``embreex``) on the same posed mesh and camera (its scene rebuilt per frame, as a moving body
needs, and — as a lower bound on its cost — built once). Depth agreement is reported.

Also the sensor models (``sensors.depth_noise``, structured light and ToF) on those ideal
frames: CPU ms per frame on one core, ours against the full-frame NumPy implementation they
replaced (kept as the twin in ``tests/sensors/test_depth_noise_twin.py``).

Also collected (from ``benchmarks/bench_body.py`` in a subprocess of this run): skinning time,
anny's forward pass on the same mesh and pose (where anny is installed) and the held-out PCA
vertex error for R = 5, 13, 30.

Run: ``python benchmarks/bench_body_depth.py``; the last line is one JSON object.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from motionfusion.body import load  # noqa: E402
from motionfusion.body.recording import _facing_camera, camera_intrinsics  # noqa: E402
from motionfusion.body.retarget import retarget  # noqa: E402
from motionfusion.datasets import bundled  # noqa: E402
from motionfusion.io.formats import load_motion  # noqa: E402
from motionfusion.sensors.raster import render_depth  # noqa: E402


def fps_of(fn, n_frames, rounds=3):
    best = np.inf
    for _ in range(rounds):
        t = time.perf_counter()
        for k in range(n_frames):
            fn(k)
        best = min(best, time.perf_counter() - t)
    return n_frames / best


def noise_figures(body, ch, pose_cam, n_frames=8, rounds=3):
    """CPU ms per frame (time.process_time, pinned to one core) of the sensor models on ideal
    body frames (decimated mesh, kick clip), ours against the full-frame NumPy implementation
    they replaced (the twin in tests/sensors/test_depth_noise_twin.py), same frames and seeds."""
    sys.path.insert(0, str(ROOT / "tests" / "sensors"))
    from test_depth_noise_twin import twin_structured_light, twin_tof

    from motionfusion.sensors.depth_noise import simulate_structured_light, simulate_tof

    F = body.mesh("decimated").faces
    ks = np.linspace(0, ch.shape[0] - 1, n_frames).astype(int)
    V = [body.pose(None, ch[k], mesh="decimated").vertices for k in ks]
    aff = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(aff)})
    out = {}
    try:
        for cam in ("kinect1", "kinect1-320"):
            intr = camera_intrinsics(cam)
            key = f"{intr.width}x{intr.height}"
            Z = [render_depth(v, F, intr, pose_cam, cull_backfaces=True)[0] for v in V]
            runs = {
                "structured_light": (lambda z, r: simulate_structured_light(z, intr, r),
                                     lambda z, r: twin_structured_light(z, intr, r)[0]),
                "tof": (lambda z, r: simulate_tof(z, intr, r), lambda z, r: twin_tof(z, intr, r)[0]),
            }
            for name, (ours, ref) in runs.items():
                for tag, fn in (("", ours), ("_numpy_reference", ref)):
                    fn(Z[0], np.random.default_rng(0))
                    best = np.inf
                    for _ in range(rounds):
                        t = time.process_time()
                        for i, z in enumerate(Z):
                            fn(z, np.random.default_rng(i))
                        best = min(best, (time.process_time() - t) / len(Z))
                    out[f"noise_ms_per_frame_{name}_{key}{tag}"] = round(best * 1e3, 2)
                out[f"noise_speedup_{name}_{key}"] = round(
                    out[f"noise_ms_per_frame_{name}_{key}_numpy_reference"]
                    / out[f"noise_ms_per_frame_{name}_{key}"], 1)
            out[f"noise_structured_light_bit_identical_{key}"] = all(
                np.array_equal(ours_z, ref_z, equal_nan=True) for ours_z, ref_z in (
                    (simulate_structured_light(z, intr, np.random.default_rng(i)),
                     twin_structured_light(z, intr, np.random.default_rng(i))[0])
                    for i, z in enumerate(Z)))
    finally:
        os.sched_setaffinity(0, aff)
    out["noise_note"] = ("CPU time on one core, ideal frames of the kick clip; ToF default = Gaussian "
                         "shot noise per sample pair (same statistics, different stream than the "
                         "Poisson reference)")
    return out


def main():
    body = load()
    m = load_motion(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))
    bm = retarget(m, body)
    ch = bm.channels
    N = ch.shape[0]
    res = {"motion": m.name, "frames": N}
    J = body.pose(None, ch[:1]).joint_positions
    pose_cam = _facing_camera(body, J)
    for mesh in ("decimated", "full"):
        F = body.mesh(mesh).faces
        res[f"{mesh}_vertices"] = body.mesh(mesh).n_vertices
        res[f"{mesh}_triangles"] = int(F.shape[0])
        for cam in ("kinect1-320", "kinect1-640"):
            intr = camera_intrinsics(cam)
            key = f"{intr.width}x{intr.height}"
            body.pose(None, ch[0], mesh=mesh)
            render_depth(body.pose(None, ch[0], mesh=mesh).vertices, F, intr, pose_cam, cull_backfaces=True)

            def frame(k, mesh=mesh, intr=intr, F=F):
                V = body.pose(None, ch[k], mesh=mesh).vertices
                render_depth(V, F, intr, pose_cam, cull_backfaces=True)

            res[f"render_fps_{key}_{mesh}"] = round(fps_of(frame, N), 1)
    res["render_fps_320x240"] = res["render_fps_320x240_decimated"]
    res["render_fps_640x480"] = res["render_fps_640x480_decimated"]

    # peer: Embree on the same posed decimated meshes, one primary ray per pixel centre
    intr = camera_intrinsics("kinect1-320")
    F = body.mesh("decimated").faces
    Vs = body.pose(None, ch, mesh="decimated").vertices
    try:
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        u, v = np.meshgrid(np.arange(intr.width) + 0.5, np.arange(intr.height) + 0.5)
        d_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1).reshape(-1, 3)
        R = pose_cam.R
        d_w = (d_cam @ R.T).astype(np.float32)
        o_w = np.broadcast_to(np.asarray(pose_cam.t, np.float32), d_w.shape).copy()

        def scene(V):
            sc = rtcs.EmbreeScene()
            TriangleMesh(sc, V[F].astype(np.float32))
            return sc

        def peer_frame(k):
            sc = scene(Vs[k])
            out = sc.run(o_w, d_w, output=1)
            return out

        peer_frame(0)
        res["peer"] = "embreex (Intel Embree, float32 rays), scene rebuilt per frame"
        res["peer_render_fps_320x240"] = round(fps_of(peer_frame, N), 1)
        sc0 = scene(Vs[0])
        res["peer_render_fps_320x240_static_scene"] = round(fps_of(lambda k: sc0.run(o_w, d_w, output=1), N), 1)
        # agreement on frame 0: depth = t along the ray (d_cam has z = 1)
        out = peer_frame(0)
        tfar = np.asarray(out["tfar"]).reshape(intr.height, intr.width)
        hit = np.asarray(out["geomID"]).reshape(intr.height, intr.width) >= 0
        ours, _ = render_depth(Vs[0], F, intr, pose_cam, cull_backfaces=True)
        both = hit & np.isfinite(ours)
        res["depth_agreement_fraction"] = round(float((np.abs(tfar[both] - ours[both]) < 1e-3).mean()), 5)
        res["silhouette_agreement_fraction"] = round(float((hit == np.isfinite(ours)).mean()), 5)
        res["speedup_vs_peer"] = round(res["render_fps_320x240"] / res["peer_render_fps_320x240"], 2)
    except ImportError as e:
        res["peer"] = f"embreex not importable ({e}); install the [peers] extra"
        res["peer_render_fps_320x240"] = None

    res.update(noise_figures(body, ch, pose_cam))

    # skinning / anny / PCA figures from bench_body.py (same run, subprocess)
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_body.py")], capture_output=True, text=True)
    try:
        body_res = json.loads(r.stdout.strip().splitlines()[-1])
        for k in ("skinning_ms", "anny_forward_ms", "anny_lbs_ms", "anny_note", "pca_heldout_vertex_error_mm"):
            res[k] = body_res.get(k)
    except (IndexError, json.JSONDecodeError):
        res["bench_body_error"] = r.stderr[-400:]
    print(f"{'measure':40s} value")
    for k, v in res.items():
        print(f"{k:40s} {v}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
