"""Depth rendering: motionfusion's numba z-buffer vs a ray-casting peer, same mesh and camera.

Mesh: a "body" of 10 ellipsoids (torso, head, upper/lower arms and legs) with ≈6,500 vertices
and ≈13,000 triangles — there is no body model in the package yet — seen by a Kinect v1 at
320×240 and 640×480 from 2.5 m. No skinning: the same vertex array every frame.

Peer (first available): Intel Embree through ``embreex`` called directly (C++, float32 rays,
one ray per pixel centre), else trimesh's pure-Python ``ray_triangle`` caster (needs
``rtree``), else a vectorised numpy Möller–Trumbore caster on a sample of the rays (not a
third-party peer; labelled as such). Embree is timed twice: with the acceleration structure
built once (static mesh, its best case) and rebuilt every frame (what a deforming, skinned body
needs). trimesh's own ``RayMeshIntersector`` wrappers are timed too when installed, for
reference.

Reported: frames per second (best of 5 rounds, wall clock; the CPU/wall ratio of that round
says whether the process had a full core, or — above 1 — used several), the speed-up, and the
agreement of the depth images
(``depth_agreement_fraction``: of the pixels that either renderer hits, the share that both
hit with depths within 1 mm). The last line is one JSON object.

Run: ``python benchmarks/bench_render.py`` (``--quick`` for a short run).
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

try:
    import motionfusion  # noqa: F401
except ImportError:  # standalone: use the repository's src/
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from motionfusion.sensors.depth_camera import KINECT_V1_320x240, KINECT_V1_640x480, look_at, pixel_rays  # noqa: E402
from motionfusion.sensors.raster import label_visibility, render_depth  # noqa: E402


def ellipsoid(center, radii, n_lat=27, n_lon=26):
    """UV ellipsoid, closed, counter-clockwise seen from outside."""
    th = np.linspace(0, np.pi, n_lat)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    ring = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    V = np.vstack([[0, 0, 1], ring, [0, 0, -1]]) * radii + center
    n, L = n_lon, n_lat - 2
    F = [[0, 1 + j, 1 + (j + 1) % n] for j in range(n)]
    for i in range(L - 1):
        for j in range(n):
            a, b = 1 + i * n + j, 1 + i * n + (j + 1) % n
            c, d = a + n, b + n
            F += [[a, c, d], [a, d, b]]
    last = 1 + L * n
    F += [[last, 1 + (L - 1) * n + (j + 1) % n, 1 + (L - 1) * n + j] for j in range(n)]
    return V, np.array(F)


PARTS = [  # (centre, radii) in metres, world z up, person facing −y
    ((0.0, 0.0, 1.30), (0.17, 0.12, 0.30)), ((0.0, 0.0, 1.75), (0.10, 0.11, 0.13)),
    ((-0.30, 0.0, 1.42), (0.14, 0.05, 0.05)), ((0.30, 0.0, 1.42), (0.14, 0.05, 0.05)),
    ((-0.56, 0.0, 1.42), (0.13, 0.045, 0.045)), ((0.56, 0.0, 1.42), (0.13, 0.045, 0.045)),
    ((-0.10, 0.0, 0.78), (0.08, 0.08, 0.24)), ((0.10, 0.0, 0.78), (0.08, 0.08, 0.24)),
    ((-0.10, 0.0, 0.28), (0.06, 0.06, 0.24)), ((0.10, 0.0, 0.28), (0.06, 0.06, 0.24)),
]


def body_mesh():
    Vs, Fs, Ls, off = [], [], [], 0
    for k, (c, r) in enumerate(PARTS):
        V, F = ellipsoid(np.array(c), np.array(r))
        Vs.append(V)
        Fs.append(F + off)
        Ls.append(np.full(len(V), k))
        off += len(V)
    return np.vstack(Vs), np.vstack(Fs), np.concatenate(Ls)


def time_fps(fn, min_time, rounds=5, min_frames=3):
    """Best-of-``rounds`` frames per second (wall clock), each round ≥ min_time/rounds and
    ≥ min_frames frames, and the CPU-time/wall-time ratio of that round. Taking the best
    round keeps the figure meaningful on a machine shared with other work."""
    fn()  # warm-up (numba compile, Embree scene build)
    best, best_cpu = 0.0, float("nan")
    for _ in range(rounds):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time / rounds and n >= min_frames:
                break
        if n / dt > best:
            best, best_cpu = n / dt, (time.process_time() - c0) / dt
    return best, best_cpu


def world_rays(cam, pose):
    d = pixel_rays(cam).reshape(-1, 3) @ pose.R.T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(pose.t, d.shape).copy()
    return o, d


def depth_from_hits(cam, pose, loc, iray, itri):
    z = np.full(cam.height * cam.width, np.nan)
    ti = np.full(cam.height * cam.width, -1)
    z[iray] = (np.asarray(loc) - pose.t) @ pose.R[:, 2]
    ti[iray] = itri
    z = z.reshape(cam.shape)
    with np.errstate(invalid="ignore"):
        z[(z < cam.near) | (z > cam.far)] = np.nan
    return z, ti.reshape(cam.shape)


def numpy_moller_trumbore(V, F, o, d, chunk=64):
    """Nearest hit of each ray, brute force over all triangles (numpy, no acceleration)."""
    P0 = V[F[:, 0]]
    E1 = V[F[:, 1]] - P0
    E2 = V[F[:, 2]] - P0
    best = np.full(len(d), np.inf)
    tri = np.full(len(d), -1)
    for s in range(0, len(d), chunk):
        dd = d[s:s + chunk, None, :]
        oo = o[s:s + chunk, None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            pv = np.cross(dd, E2)
            det = np.sum(E1 * pv, -1)
            tv = oo - P0
            u = np.sum(tv * pv, -1) / det
            qv = np.cross(tv, E1)
            v = np.sum(dd * qv, -1) / det
            t = np.sum(E2 * qv, -1) / det
        ok = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        t = np.where(ok, t, np.inf)
        k = np.argmin(t, axis=1)
        best[s:s + chunk] = t[np.arange(len(k)), k]
        tri[s:s + chunk] = np.where(np.isfinite(best[s:s + chunk]), k, -1)
    return best, tri


def main(argv=None):
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    min_time = 0.5 if quick else 2.0
    V, F, labels = body_mesh()
    pose = look_at([0.3, -2.5, 1.2], [0.0, 0.0, 1.0])
    res = {"mesh_vertices": int(len(V)), "mesh_triangles": int(len(F)),
           "cpu_count": os.cpu_count()}
    print(f"mesh: {len(V)} vertices, {len(F)} triangles; camera 2.5 m away; "
          f"{os.cpu_count()} CPUs visible")

    ours = {}
    for cam in (KINECT_V1_320x240, KINECT_V1_640x480):
        tag = f"{cam.width}x{cam.height}"
        fps, cpu = time_fps(lambda: render_depth(V, F, cam, pose), min_time)
        fps_c, _ = time_fps(lambda: render_depth(V, F, cam, pose, cull_backfaces=True), min_time)
        z, ti = render_depth(V, F, cam, pose)
        ours[tag] = (z, ti)
        res[f"render_fps_{tag}"] = round(fps, 1)
        res[f"render_fps_{tag}_culled"] = round(fps_c, 1)
        res[f"render_cpu_per_wall_{tag}"] = round(cpu, 2)
        res[f"coverage_{tag}"] = round(float(np.isfinite(z).mean()), 4)
    z320, ti320 = ours["320x240"]
    t0 = time.perf_counter()
    for _ in range(200):
        label_visibility(ti320, F, labels, n_labels=len(PARTS))
    res["visibility_ms_320x240"] = round((time.perf_counter() - t0) / 200 * 1e3, 3)

    # ------------------------------------------------------------------ peer
    peer = None
    peer_z = None
    try:  # raw Embree through embreex: the strongest peer (no trimesh overhead)
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        tris32 = V[F].astype(np.float32)

        def embree_scene():
            sc = rtcs.EmbreeScene()
            TriangleMesh(sc, tris32)
            return sc

        for cam in (KINECT_V1_320x240, KINECT_V1_640x480):
            tag = f"{cam.width}x{cam.height}"
            o, d = world_rays(cam, pose)
            o32, d32 = o.astype(np.float32), d.astype(np.float32)
            sc = embree_scene()

            def cast(sc=sc, o32=o32, d32=d32):
                return sc.run(o32, d32, output=1)

            fps, cpu = time_fps(cast, min_time)
            fps_rb, _ = time_fps(lambda o32=o32, d32=d32: embree_scene().run(o32, d32, output=1),
                                 min_time)
            res[f"peer_render_fps_{tag}"] = round(fps, 1)
            res[f"peer_render_fps_{tag}_rebuild_per_frame"] = round(fps_rb, 1)
            res[f"peer_cpu_per_wall_{tag}"] = round(cpu, 2)
            if tag == "320x240":
                hit = cast()
                ok = hit["primID"] >= 0
                zz = np.full(len(d), np.nan)
                zz[ok] = hit["tfar"][ok].astype(float) * (d[ok] @ pose.R[:, 2])
                peer_z = zz.reshape(cam.shape)
                with np.errstate(invalid="ignore"):
                    peer_z[(peer_z < cam.near) | (peer_z > cam.far)] = np.nan
                peer_ti = np.where(np.isfinite(peer_z), hit["primID"].reshape(cam.shape), -1)
        peer = "embreex (Intel Embree 4, C++, float32 rays)"
    except ImportError:
        pass
    try:  # trimesh's wrappers, for reference
        import trimesh

        mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
        cam = KINECT_V1_320x240
        o, d = world_rays(cam, pose)
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector as EmbreeRMI
            import embreex  # noqa: F401

            rmi = EmbreeRMI(mesh)
            fps, _ = time_fps(lambda: rmi.intersects_location(o, d, multiple_hits=False),
                              min_time)
            res["trimesh_embree_fps_320x240"] = round(fps, 1)
        except ImportError:
            pass
        try:
            from trimesh.ray.ray_triangle import RayMeshIntersector as PyRMI

            rmi = PyRMI(mesh)
            t0 = time.perf_counter()
            hits = rmi.intersects_location(o, d, multiple_hits=False)
            res["trimesh_ray_triangle_fps_320x240"] = round(1 / (time.perf_counter() - t0), 3)
            if peer_z is None:
                peer_z, peer_ti = depth_from_hits(cam, pose, *hits)
                res["peer_render_fps_320x240"] = res["trimesh_ray_triangle_fps_320x240"]
                peer = "trimesh ray_triangle (pure Python)"
        except Exception as exc:  # rtree missing, typically
            print(f"trimesh ray_triangle unavailable: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
    except ImportError:
        pass
    if peer_z is None:  # no third-party peer installed
        cam = KINECT_V1_320x240
        o, d = world_rays(cam, pose)
        sample = np.random.default_rng(0).choice(len(d), 4000, replace=False)
        t0 = time.perf_counter()
        tb, tri = numpy_moller_trumbore(V, F, o[sample], d[sample])
        dt = (time.perf_counter() - t0) * len(d) / len(sample)
        res["peer_render_fps_320x240"] = round(1 / dt, 4)
        peer = "numpy Moller-Trumbore brute force (reference, not a third-party peer; sampled rays)"
        zz = np.full(len(d), np.nan)
        zz[sample] = np.where(np.isfinite(tb), tb * (d[sample] @ pose.R[:, 2]), np.nan)
        peer_z = zz.reshape(cam.shape)
        with np.errstate(invalid="ignore"):
            peer_z[(peer_z < cam.near) | (peer_z > cam.far)] = np.nan
        mask_eval = np.zeros(len(d), bool)
        mask_eval[sample] = True
        mask_eval = mask_eval.reshape(cam.shape)
        peer_ti = np.full(cam.shape, -2)
    else:
        mask_eval = np.ones(KINECT_V1_320x240.shape, bool)
    res["peer"] = peer

    # ------------------------------------------------------------------ agreement
    a, b = z320[mask_eval], peer_z[mask_eval]
    either = np.isfinite(a) | np.isfinite(b)
    both = np.isfinite(a) & np.isfinite(b)
    with np.errstate(invalid="ignore"):
        agree = both & (np.abs(a - b) <= 1e-3)
    res["depth_agreement_fraction"] = round(float(agree.sum() / either.sum()), 5)
    res["depth_differs_1mm_fraction"] = round(float(1 - agree.sum() / either.sum()), 5)
    res["depth_max_abs_diff_m_where_both_hit"] = float(np.max(np.abs(a[both] - b[both])))
    if peer_ti.min() > -2:
        res["tri_index_agreement_fraction"] = round(
            float(np.mean(ti320[mask_eval][either] == peer_ti[mask_eval][either])), 5)
    res["speedup_vs_peer"] = round(res["render_fps_320x240"] / res["peer_render_fps_320x240"], 2)
    if "peer_render_fps_320x240_rebuild_per_frame" in res:
        res["speedup_vs_peer_rebuild_per_frame"] = round(
            res["render_fps_320x240"] / res["peer_render_fps_320x240_rebuild_per_frame"], 2)

    # ------------------------------------------------------------------ table
    print(f"peer: {peer}")
    print(f"{'renderer':46s} {'320x240 fps':>12s} {'640x480 fps':>12s}")
    print(f"{'motionfusion z-buffer (numba, 1 thread)':46s} "
          f"{res['render_fps_320x240']:12.1f} {res['render_fps_640x480']:12.1f}")
    print(f"{'  … with back-face culling':46s} {res['render_fps_320x240_culled']:12.1f} "
          f"{res['render_fps_640x480_culled']:12.1f}")
    p640 = res.get("peer_render_fps_640x480", float("nan"))
    print(f"{'peer (static scene)':46s} {res['peer_render_fps_320x240']:12.3f} {p640:12.3f}")
    if "peer_render_fps_320x240_rebuild_per_frame" in res:
        print(f"{'peer, acceleration structure rebuilt per frame':46s} "
              f"{res['peer_render_fps_320x240_rebuild_per_frame']:12.1f} "
              f"{res['peer_render_fps_640x480_rebuild_per_frame']:12.1f}")
    if "trimesh_embree_fps_320x240" in res:
        print(f"{'trimesh RayMeshIntersector (embreex) wrapper':46s} "
              f"{res['trimesh_embree_fps_320x240']:12.1f} {'':>12s}")
    if "trimesh_ray_triangle_fps_320x240" in res:
        print(f"{'trimesh ray_triangle (pure Python)':46s} "
              f"{res['trimesh_ray_triangle_fps_320x240']:12.3f} {'':>12s}")
    if "peer_cpu_per_wall_320x240" in res:
        print(f"peer CPU time / wall time: {res['peer_cpu_per_wall_320x240']} "
              f"(>1 means it used more than one core)")
    print(f"speed-up vs peer at 320x240: {res['speedup_vs_peer']}×")
    print(f"depth agreement (≤1 mm, of pixels either hits): {res['depth_agreement_fraction']:.4%}; "
          f"max |Δz| where both hit: {res['depth_max_abs_diff_m_where_both_hit']:.2e} m")
    print(f"body-part visibility (eq. 6.2) from the id image: {res['visibility_ms_320x240']} ms")
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
