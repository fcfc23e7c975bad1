"""Pictures of the depth + IMU fusion tracker (thesis ch. 6): the IMUs and which lookup won.

:func:`save_fusion_preview` draws the depth tracker's side-by-side preview
(:func:`motionfusion.viz.tracking.preview_frame`) and adds, per frame, the six IMUs — a segment
along each sensor's measured x axis (its bone direction) from the sensor's place on the tracked
body, yellow where the part is seen by the camera (V_b > τ₃), red where it is hidden — and the
lookup that won (depth χ_I^DB or inertial χ_S^DB) with ε and Δ. :func:`save_fusion_rerun` logs
cloud, skeleton, sensors (arrows) and the lookup as scalars to a rerun recording.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import rotations as rot

__all__ = ["sensor_segments", "save_fusion_preview", "save_fusion_rerun"]

_LEN = 0.18  # m, drawn length of a sensor's axis


def sensor_segments(body, phi, channels, q_imu, length: float = _LEN):
    """Start (N, 6, 3) and end (N, 6, 3) world points of each IMU's x axis drawn from its place on
    the tracked body (layout ``thesis-ch6`` positions); NaN where the pose or the IMU is missing."""
    from ..sensors.layouts import layout
    from ..tracking.inertial import sensor_order

    sk = body.skeleton(phi)
    specs = layout(sk, "thesis-ch6")
    specs = [specs[i] for i in sensor_order([s.name for s in specs])]
    ch = np.atleast_2d(np.asarray(channels, float))
    Q, P = sk.forward_kinematics(np.nan_to_num(ch))
    b = np.array([s.bone for s in specs])
    start = P[:, b] + rot.rotate(Q[:, b], np.stack([s.position for s in specs]))
    start[~np.all(np.isfinite(ch), axis=1)] = np.nan
    end = start + length * rot.rotate(np.asarray(q_imu, float), np.array([1.0, 0.0, 0.0]))
    return start, end


def save_fusion_preview(path, seq, track, body, q_imu, *, force: bool = False, max_frames: int = 150,
                        tau3: float = 0.10) -> Path:
    """GIF/MP4 preview of a fused track (``track.meta["fusion"]``) with the IMUs ``q_imu`` (N, 6, 4)."""
    from PIL import ImageDraw

    from ..sensors.depth_camera import points_to_pixels
    from .tracking import _preview_plan, _write_preview

    path, idx, pose = _preview_plan(path, seq, track, force, max_frames)
    fus = track.meta.get("fusion", {})
    N = track.n_frames
    a, e = sensor_segments(body, track.phi, track.channels, q_imu)
    part = np.array([4, 0, 1, 2, 3, 4])  # visibility column of each sensor (root, larm, rarm, lleg, rleg, head)

    def draw(img, i):
        d = ImageDraw.Draw(img)
        W = seq.intrinsics.width
        ua, va, _ = points_to_pixels(a[i], seq.intrinsics, pose)
        ue, ve, _ = points_to_pixels(e[i], seq.intrinsics, pose)
        for s in range(6):
            if not np.all(np.isfinite([ua[s], va[s], ue[s], ve[s]])):
                continue
            seen = np.isfinite(track.visibility[i, part[s]]) and track.visibility[i, part[s]] > tau3
            col = (255, 220, 0) if seen else (255, 60, 60)
            d.line([W + ua[s], va[s], W + ue[s], ve[s]], fill=col, width=3)
            d.ellipse([W + ua[s] - 3, va[s] - 3, W + ua[s] + 3, va[s] + 3], fill=col)
        lk = fus.get("lookup", [""] * N)[i] or "-"
        eps, dl = fus.get("eps", [None] * N)[i], fus.get("delta", [None] * N)[i]
        txt = f"lookup: {lk}" + (f"  eps={eps:.2f}" if eps is not None else "")
        txt += f"  D={dl:.2f}" if dl is not None else ""
        d.text((W + 4, seq.intrinsics.height - 14), txt, fill=(255, 220, 0) if lk == "inertial" else (120, 200, 255))

    return _write_preview(path, seq, track, body, idx, pose, force=force, draw=draw)


def save_fusion_rerun(path, seq, track, body, q_imu, *, force: bool = False) -> Path:
    """A rerun recording of cloud, skeleton, the IMUs (arrows) and the winning lookup; needs ``rerun-sdk``."""
    from .tracking import _import_rerun, _write_rerun

    rr = _import_rerun()
    a, e = sensor_segments(body, track.phi, track.channels, q_imu)
    lk = track.meta.get("fusion", {}).get("lookup", [""] * track.n_frames)

    def log_frame(rec, i):
        if not track.failed[i]:
            ok = np.all(np.isfinite(e[i] - a[i]), axis=1)
            rec.log("world/imu", rr.Arrows3D(origins=a[i][ok], vectors=(e[i] - a[i])[ok]))
        rec.log("fusion/inertial_lookup", rr.Scalars(1.0 if lk[i] == "inertial" else 0.0))

    return _write_rerun(path, seq, track, body, "motionfusion-track-fusion", force=force, log_frame=log_frame)
