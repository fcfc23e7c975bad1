"""Figures, previews and viewer recordings of the depth tracker (thesis §5.3, Figure 5.11 style).

* :func:`plot_tracking_errors` — joint and surface error over time (Figure 5.11 top), per-joint bars;
* :func:`save_track_preview` — a video (GIF by Pillow, or MP4 when ``imageio-ffmpeg`` is installed)
  of the depth frame with the labelled extrema next to the tracked mesh (rendered from the same
  camera) with its skeleton, side by side; frames are composed with NumPy + Pillow, no matplotlib;
* :func:`save_rerun` — a rerun recording (``.rrd``; optional extra ``[viewer]`` = rerun-sdk): the
  point cloud, the tracked mesh, the skeleton and the energy over time.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError

__all__ = ["plot_tracking_errors", "save_track_preview", "save_rerun", "preview_frame"]

#: skeleton drawn in previews: (parent bone, child bone) pairs of the body skeleton joints
_COLORS = {"head": (255, 60, 60), "lhand": (60, 200, 60), "rhand": (60, 120, 255), "lfoot": (230, 200, 40),
           "rfoot": (200, 60, 220)}


def _check_new(path, force):
    from ..io.atomic import check_new

    check_new([path], force=force)


def plot_tracking_errors(folder, result: dict, *, force: bool = False, title: str = "") -> list[Path]:
    """Write ``errors_over_time.png`` and ``per_joint.png`` into ``folder`` from :func:`evaluate_tracking`'s dict."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..io.atomic import atomic_path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = [folder / "errors_over_time.png", folder / "per_joint.png"]
    for f in files:
        _check_new(f, force)
    rate = float(result.get("rate", 30.0))
    je = np.array([np.nan if v is None else v for v in result["joint_error_per_frame_mm"]], float)
    se = np.array([np.nan if v is None else v for v in result["surface_error_per_frame_mm"]], float)
    t = np.arange(len(je)) / rate
    fig = Figure(figsize=(8, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots(2, 1, sharex=True)
    ax[0].plot(t, je, color="tab:orange", lw=1)
    ax[0].set_ylabel("joint error [mm]")
    ax[0].set_title(title or f"mean joint error {result['joint_error_mm']} mm, "
                             f"surface error (97 %) {result['surface_error_q97_mm']} mm", fontsize=9)
    ax[1].plot(t, se, color="goldenrod", lw=1)
    ax[1].set_ylabel("surface error q97 [mm]")
    ax[1].set_xlabel("time [s]")
    win = result.get("winner", [])
    for k, w in enumerate(win):
        if w == "database":
            ax[0].axvspan(t[k] - 0.5 / rate, t[k] + 0.5 / rate, color="tab:blue", alpha=0.08, lw=0)
        elif w == "none":
            ax[0].axvspan(t[k] - 0.5 / rate, t[k] + 0.5 / rate, color="red", alpha=0.2, lw=0)
    fig.tight_layout()
    with atomic_path(files[0], force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    pj = result["per_joint_mm"]
    fig = Figure(figsize=(8, 3.2))
    FigureCanvasAgg(fig)
    a = fig.subplots()
    a.bar(range(len(pj)), list(pj.values()), color="tab:orange")
    a.set_xticks(range(len(pj)))
    a.set_xticklabels(list(pj), rotation=60, fontsize=7)
    a.set_ylabel("mean error [mm]")
    fig.tight_layout()
    with atomic_path(files[1], force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return files


def preview_frame(depth, track, i: int, body, intrinsics, pose, vertices=None) -> np.ndarray:
    """One preview image (H, 2W, 3) uint8: depth + extrema | tracked mesh + skeleton."""
    from PIL import Image, ImageDraw

    from ..sensors.depth_camera import points_to_pixels
    from ..sensors.raster import render_depth
    from ..tracking.extrema import LABELS
    from .depth import depth_to_rgb

    z = np.asarray(depth, float)
    fin = z[np.isfinite(z)]
    lo, hi = (np.percentile(fin, 1), np.percentile(fin, 99)) if fin.size else (0.5, 4.5)
    left = depth_to_rgb(z, lo, hi)
    right = np.zeros_like(left)
    if not track.failed[i] and vertices is not None:
        zm, _ = render_depth(vertices, body.decimated.faces, intrinsics, pose, cull_backfaces=True)
        right = depth_to_rgb(zm, lo, hi)
    img = Image.fromarray(np.concatenate([left, right], axis=1))
    d = ImageDraw.Draw(img)
    W = left.shape[1]
    for k in range(track.extrema_labels.shape[1]):
        li = int(track.extrema_labels[i, k])
        if li == -2 or not np.all(np.isfinite(track.extrema_uv[i, k])):
            continue
        u, v = track.extrema_uv[i, k]
        col = _COLORS.get(LABELS[li], (255, 255, 255)) if li >= 0 else (160, 160, 160)
        d.ellipse([u - 4, v - 4, u + 4, v + 4], outline=col, width=2)
        if li >= 0:
            d.text((u + 5, v - 5), LABELS[li], fill=col)
    if not track.failed[i]:
        u, v, _ = points_to_pixels(track.joints[i], intrinsics, pose)
        uv = np.stack([u, v], axis=1)
        par = body.parents
        for b in range(1, len(par)):
            a = par[b]
            if np.all(np.isfinite(uv[[a, b]])):
                d.line([W + uv[a, 0], uv[a, 1], W + uv[b, 0], uv[b, 1]], fill=(255, 255, 255), width=2)
    d.text((4, 4), f"frame {i}", fill=(255, 255, 255))
    d.text((W + 4, 4), "failed" if track.failed[i] else
           f"{['none', 'previous', 'database'][int(track.winner[i])]}  E={track.energy[i] * 1000:.0f} mm",
           fill=(255, 255, 255))
    return np.asarray(img)


def _preview_plan(path, seq, track, force: bool, max_frames: int):
    """A preview's checked output path, the frames it shows (at most ``max_frames``) and the camera pose."""
    from ..tracking.tracker import default_camera_pose

    path = Path(path)
    _check_new(path, force)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise ParameterError(f"--preview: expected a .gif or .mp4 file name, got {path.name}")
    N = track.n_frames
    idx = np.arange(N) if N <= max_frames else np.linspace(0, N - 1, max_frames).astype(int)
    return path, [int(i) for i in idx], seq.pose if seq.pose is not None else default_camera_pose()


def _write_preview(path, seq, track, body, idx, pose, *, force: bool, draw=None) -> Path:
    """:func:`preview_frame` of the frames ``idx`` as a video; ``draw(image, i)`` (a PIL image of
    frame ``i``) may add to each frame."""
    from PIL import Image

    ch = np.where(np.isfinite(track.channels), track.channels, 0.0)
    frames = []
    for i in idx:
        V = body.pose(track.phi, ch[i]).vertices if not track.failed[i] else None
        f = preview_frame(seq.frame(i), track, i, body, seq.intrinsics, pose, V)
        if draw is not None:
            img = Image.fromarray(f)
            draw(img, i)
            f = np.asarray(img)
        frames.append(f)
    return write_video(path, frames, float(track.rate) * len(idx) / max(track.n_frames, 1), force=force)


def save_track_preview(path, seq, track, body, *, force: bool = False, max_frames: int = 150) -> Path:
    """Side-by-side video of the tracked sequence: ``.gif`` (Pillow) or ``.mp4`` (imageio-ffmpeg)."""
    path, idx, pose = _preview_plan(path, seq, track, force, max_frames)
    return _write_preview(path, seq, track, body, idx, pose, force=force)


def write_video(path, frames, rate: float, *, force: bool = False) -> Path:
    """Write RGB frames (H, W, 3) uint8 as a GIF, or an MP4 (needs imageio-ffmpeg), at ``rate`` Hz.

    Parameters
    ----------
    path : path-like
        ``.gif`` or ``.mp4``; written atomically, not over an existing file without ``force``.
    frames : list of (H, W, 3) uint8 arrays
    rate : float
        Frames per second of the video.

    Returns
    -------
    Path
    """
    from PIL import Image

    from ..io.atomic import atomic_path

    path = Path(path)
    with atomic_path(path, force=force) as tmp:
        if path.suffix.lower() == ".mp4":
            try:
                import imageio.v2 as iio
            except ImportError as e:
                raise ParameterError(f"--preview .mp4 needs imageio and imageio-ffmpeg ({e}); use .gif") from None
            # the atomic temp name has no .mp4 suffix: name the container for ffmpeg
            with iio.get_writer(tmp, format=".mp4", fps=rate, codec="libx264", quality=7,
                                output_params=["-f", "mp4"]) as w:
                for f in frames:
                    w.append_data(f[: f.shape[0] // 2 * 2, : f.shape[1] // 2 * 2])
        else:
            ims = [Image.fromarray(f).convert("P", palette=Image.ADAPTIVE) for f in frames]
            ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:], duration=int(1000 / rate), loop=0)
    return path


def _import_rerun():
    try:
        import rerun as rr
    except ImportError as e:
        raise ParameterError(f"--rrd needs the optional extra [viewer] (pip install rerun-sdk): {e}") from None
    return rr


def _write_rerun(path, seq, track, body, name: str, *, force: bool, log_frame) -> Path:
    """A rerun recording ``name`` of every frame's cloud and (where tracked) skeleton;
    ``log_frame(rec, i)`` logs the rest of frame ``i``."""
    rr = _import_rerun()
    from ..io.atomic import atomic_path
    from ..sensors.depth_camera import depth_to_points
    from ..tracking.tracker import default_camera_pose

    path = Path(path)
    _check_new(path, force)
    pose = seq.pose if seq.pose is not None else default_camera_pose()
    par = body.parents
    with atomic_path(path, force=force) as tmp:
        rec = rr.RecordingStream(name)
        rec.save(str(tmp))
        for i in range(track.n_frames):
            rec.set_time("time", duration=i / track.rate)
            pts = depth_to_points(seq.frame(i), seq.intrinsics, pose, flat=True)
            rec.log("world/cloud", rr.Points3D(pts[:: max(1, len(pts) // 20000)], radii=0.004))
            if not track.failed[i]:
                J = track.joints[i]
                rec.log("world/skeleton", rr.LineStrips3D([[J[par[b]], J[b]] for b in range(1, len(par))]))
            log_frame(rec, i)
        rec.flush()
    return path


def save_rerun(path, seq, track, body, *, force: bool = False) -> Path:
    """A rerun recording (``.rrd``) of cloud, tracked mesh, skeleton and energy; needs ``rerun-sdk``."""
    rr = _import_rerun()
    faces = body.decimated.faces
    ch = np.where(np.isfinite(track.channels), track.channels, 0.0)

    def log_frame(rec, i):
        if not track.failed[i]:
            V = body.pose(track.phi, ch[i]).vertices
            rec.log("world/mesh", rr.Mesh3D(vertex_positions=V, triangle_indices=faces))
            rec.log("errors/energy_mm", rr.Scalars(track.energy[i] * 1000))
        else:
            rec.log("world/mesh", rr.Clear(recursive=False))

    return _write_rerun(path, seq, track, body, "motionfusion-track", force=force, log_frame=log_frame)
