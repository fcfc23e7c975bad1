"""Preview videos of a skeleton in motion (reconstruction results, optionally against the truth).

* :func:`save_motion_video` — a 3-D stick figure of a :class:`~motionfusion.motion.Motion` (bones
  from :meth:`~motionfusion.motion.Motion.forward_kinematics`, z-up world, metres) as a GIF or MP4,
  optionally with a second motion (the truth) in another colour, a legend, a ground grid and the
  frame counter and time in the title; ``.png`` writes a strip of frames instead;
* :func:`check_video_path` — the checks of such an output (extension, existing file, MP4 encoder)
  that a verb runs before its work.

Frames are drawn by matplotlib's 3-D axes on an Agg canvas (one figure whose artists are updated
frame by frame, no screen needed) and encoded by :func:`motionfusion.viz.tracking.write_video`
(Pillow for GIF, imageio-ffmpeg for MP4). matplotlib is already the project's figure library;
an OpenGL or VTK viewer would be a new, heavier dependency for a stick figure.

View: the axes keep one size over the clip (the largest horizontal reach of the drawn bodies
about their root, and the clip's height range), and their centre follows the bodies' root
(pelvis) horizontally, so a walking body stays in view while the world-fixed 0.5 m ground grid
(at the clip's lowest point) moves beneath it.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import ParameterError

__all__ = ["save_motion_video", "check_video_path", "VIDEO_SUFFIXES"]

#: outputs :func:`save_motion_video` writes
VIDEO_SUFFIXES = (".gif", ".mp4", ".png")
#: colours of the motion and the truth (matplotlib's tab:blue and tab:orange)
COLORS = ("#1f77b4", "#ff7f0e")
_GRID_M = 0.5  # ground grid spacing [m]
_DEFAULT_RATE = 25.0  # video rate [Hz] when none is given: a GIF frame delay of whole centiseconds (4 cs)
_ALIGN = ("start", "frame", "none")


def check_video_path(path, *, force: bool = False) -> Path:
    """Check a preview output before any work: extension, existing file, MP4 encoder.

    Parameters
    ----------
    path : str or os.PathLike
        ``.gif``, ``.mp4`` (needs ``imageio`` + ``imageio-ffmpeg``, extra ``[viewer]``) or ``.png``.
    force : bool
        An existing file may be replaced.

    Returns
    -------
    Path

    Raises
    ------
    ParameterError
        For another extension, or ``.mp4`` without the encoder.
    OutputExistsError
        If the file exists and ``force`` is False (and the other errors of
        :func:`motionfusion.io.atomic.check_new`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> check_video_path(d / "clip.gif").name
    'clip.gif'
    >>> try:
    ...     check_video_path(d / "clip.avi")
    ... except ValueError as e:
    ...     print(str(e).split(": ", 1)[1])
    the preview is written as .gif or .mp4 or .png; name the output so (got '.avi')
    """
    from ..io.atomic import check_new, check_suffix

    path = Path(path)
    check_suffix(path, VIDEO_SUFFIXES, "the preview")
    check_new([path], force=force)
    if path.suffix.lower() == ".mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError) as e:
            raise ParameterError(f"{path}: an .mp4 preview needs imageio and imageio-ffmpeg (the [viewer] extra: "
                                 f"pip install imageio imageio-ffmpeg) ({e}); or write a .gif") from None
    return path


def save_motion_video(path, motion, *, truth=None, force: bool = False, max_frames: int | None = None,
                      rate: float | None = None, align: str = "start", labels=None, progress=False) -> Path:
    """Write a stick-figure animation of ``motion`` (and ``truth``) as GIF or MP4, or a PNG strip.

    Parameters
    ----------
    path : str or os.PathLike
        ``.gif`` (Pillow), ``.mp4`` (imageio-ffmpeg) or ``.png``. Checked before any work
        (:func:`check_video_path`); written atomically.
    motion : Motion
        The motion drawn (blue).
    truth : Motion, optional
        A second motion drawn in orange, e.g. the truth of a reconstruction. It is resampled to
        ``motion.rate`` and both are cut to the shorter (as :func:`motionfusion.evaluation.motion_errors`
        compares them); the skeletons may differ.
    force : bool
        Replace an existing file.
    max_frames : int, optional
        At most this many video frames (default: no limit). A longer clip is decimated and the
        video rate lowered so the video still lasts as long as the motion.
    rate : float, optional
        Video rate in Hz (default ``min(motion.rate, 25)``); frames are picked at this rate in
        the motion's time. In a GIF the frame delay is whole centiseconds, so the rate is rounded
        to 100 / k Hz (50, 33.3, 25, 20 … Hz).
    align : {"start", "frame", "none"}
        How ``truth`` is placed: ``"start"`` turns it about the vertical and shifts it
        horizontally once so that its first frame fits the motion's (least squares over the joints
        they share; a reconstruction knows neither the lab's origin nor its heading), so drift
        shows; ``"frame"`` fits every frame (the poses compared, like the root-aligned errors);
        ``"none"`` draws both as they are. Heights are never changed.
    labels : (str, str), optional
        Legend entries of the motion and the truth (default: the motion's name or "motion", and "truth").
    progress : bool or callable
        Progress over the rendered frames (:func:`motionfusion.progress.track`).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ParameterError
        For a wrong extension, ``.mp4`` without the encoder, a bad ``max_frames``/``rate``/``align``,
        or a motion without frames.
    OutputExistsError
        If ``path`` exists and ``force`` is False.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from PIL import Image
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_amc, read_asf
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
    >>> out = save_motion_video(pathlib.Path(tempfile.mkdtemp()) / "hop.gif", m, max_frames=10)
    >>> Image.open(out).n_frames
    10
    """
    from ..progress import track
    from .tracking import write_video

    path = check_video_path(path, force=force)
    if align not in _ALIGN:
        raise ParameterError(f"align: expected one of {', '.join(_ALIGN)}, got {align!r}")
    if max_frames is not None and (int(max_frames) != max_frames or max_frames < 1):
        raise ParameterError(f"max_frames: expected a positive whole number, got {max_frames!r}")
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate: expected a positive number of Hz, got {rate!r}")
    if motion.n_frames < 1:
        raise ParameterError(f"motion {motion.name!r}: no frames to draw")
    if truth is not None:
        truth = truth if abs(truth.rate - motion.rate) < 1e-9 else truth.resample(motion.rate)
        n = min(motion.n_frames, truth.n_frames)
        if n < 1:
            raise ParameterError(f"truth {truth.name!r}: no frames to draw")
        motion, truth = motion[:n], truth[:n]
    labels = tuple(labels) if labels is not None else (motion.name or "motion", "truth")
    bodies = [_segments(motion)]
    if truth is not None:
        bodies.append(_align(_segments(truth), truth, motion, bodies[0], align))
    if path.suffix.lower() == ".png":
        if truth is None:
            from .imu import plot_skeleton_frames

            plot_skeleton_frames(motion, path, force=force)
            return path
        idx = np.linspace(0, motion.n_frames - 1, 5).round().astype(int)
        video_rate = None
    else:
        idx, video_rate = _frame_times(motion, rate, max_frames, gif=path.suffix.lower() == ".gif")
    roots = [_root(motion)] + ([_root(truth)] if truth is not None else [])
    scene = _Scene(bodies, roots, motion, labels[: len(bodies)])
    frames = (scene.render(int(i)) for i in track(idx, progress=progress, total=len(idx), desc="preview",
                                                   unit="frame"))
    if video_rate is None:  # the PNG strip of the two motions
        from PIL import Image

        from ..io.atomic import atomic_path

        strip = np.concatenate(list(frames), axis=1)
        with atomic_path(path, force=force) as tmp:
            Image.fromarray(strip).save(tmp, format="PNG")
        return path
    return write_video(path, frames, video_rate, force=force)


def _frame_times(motion, rate, max_frames, *, gif: bool):
    """Frame indices to draw and the video rate that plays them in the motion's time."""
    T = motion.n_frames / motion.rate  # the clip's duration (Motion.duration)
    target = min(motion.rate, _DEFAULT_RATE) if rate is None else float(rate)
    n = max(1, int(round(T * target)))
    if max_frames is not None and n > max_frames:
        n = int(max_frames)
    if gif:  # GIF delays are whole centiseconds: pick the delay first, then the frame count
        delay = max(2, int(round(100.0 / (n / T))))
        n = max(1, int(round(T * 100.0 / delay)))
        while max_frames is not None and n > max_frames:
            delay += 1
            n = max(1, int(round(T * 100.0 / delay)))
        video_rate = 100.0 / delay * (1 - 1e-9)  # write_video truncates 1000 / rate to whole ms
    else:
        video_rate = n / T
    t = motion.times
    want = t[0] + np.arange(n) * (T / n)
    idx = np.clip(np.searchsorted(t, want), 0, motion.n_frames - 1)
    prev = np.maximum(idx - 1, 0)
    idx = np.where(np.abs(t[prev] - want) <= np.abs(t[idx] - want), prev, idx)
    return idx, video_rate


def _segments(motion) -> np.ndarray:
    """Segments (N, 2B - 1, 2, 3): each bone's joint to its tip, then each parent's joint to its child's.

    Both are needed: an ASF bone runs from its joint to its tip (where its children start), a BVH
    joint with several children (a chest with neck and shoulders) has no single tip, only links
    to its children. Where they coincide the lines overlap. Entry ``k < B`` starts at joint ``k``.
    """
    q, p = motion.forward_kinematics()
    par = motion.skeleton.parents
    bones = np.stack([p, motion.skeleton.tip_positions(q, p)], axis=2)
    links = np.stack([p[:, par[1:]], p[:, 1:]], axis=2)
    return np.concatenate([bones, links], axis=1)


def _root(motion) -> int:
    from ..bodyparts import bone_for

    try:
        return bone_for(motion.skeleton, "pelvis")
    except KeyError:
        return 0


def _shared_joints(a, b):
    """Joint index pairs of two motions: every bone on one rig, else the shared body parts."""
    if a.skeleton.names == b.skeleton.names:
        i = np.arange(a.skeleton.n_bones)
        return i, i
    from ..bodyparts import bone_for
    from ..evaluation.motion import COMMON_PARTS

    ia, ib = [], []
    for part in COMMON_PARTS:
        try:
            x, y = bone_for(a.skeleton, part), bone_for(b.skeleton, part)
        except KeyError:
            continue
        ia.append(x)
        ib.append(y)
    if len(ia) < 2:
        raise ParameterError(f"motions {a.name!r} and {b.name!r}: too few body parts in common to align them "
                             "(use align='none')")
    return np.array(ia), np.array(ib)


def _align(seg, truth, motion, seg_motion, how: str) -> np.ndarray:
    """Truth segments turned about z and shifted horizontally onto the motion (at the first frame or every frame).

    The yaw and the shift are the least-squares fit of the shared joints
    (:func:`motionfusion.evaluation.motion.yaw_procrustes`); heights are not changed.
    """
    if how == "none":
        return seg
    from ..evaluation.motion import yaw_procrustes

    ib, ia = _shared_joints(truth, motion)
    X, Y = seg[:, ib, 0], seg_motion[:, ia, 0]
    if how == "start":  # the first frame where both are finite
        ok = np.all(np.isfinite(X), axis=(1, 2)) & np.all(np.isfinite(Y), axis=(1, 2))
        k = int(np.argmax(ok)) if ok.any() else 0
        X, Y = X[k:k + 1], Y[k:k + 1]
    _, psi = yaw_procrustes(X, Y)
    psi = np.where(np.isfinite(psi), psi, 0.0)
    good = np.isfinite(X).all(-1) & np.isfinite(Y).all(-1)
    cx = np.array([X[t, good[t]].mean(0) if good[t].any() else np.zeros(3) for t in range(len(X))])
    cy = np.array([Y[t, good[t]].mean(0) if good[t].any() else np.zeros(3) for t in range(len(Y))])
    cy[:, 2] = cx[:, 2]  # heights are kept: both stand on their floors (only heading and place are unknown)
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros((len(psi), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return np.einsum("tij,tbkj->tbki", R, seg - cx[:, None, None]) + cy[:, None, None]


class _Scene:
    """One matplotlib 3-D figure whose artists are updated per frame.

    The matplotlib axes themselves are hidden (their ticks would cost half the drawing time and
    change with the following view); the world-fixed ground grid gives the scale.
    """

    def __init__(self, bodies, roots, motion, labels, size_px: int = 480):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        self.bodies, self.motion = bodies, motion
        with warnings.catch_warnings():  # frames without a finite root are filled below
            warnings.simplefilter("ignore", RuntimeWarning)
            centre = np.nanmean(np.stack([b[:, r, 0, :2] for b, r in zip(bodies, roots)]), axis=0)  # (N, 2)
        self.centre = _fill_forward(centre)
        pts = np.concatenate([b.reshape(b.shape[0], -1, 3) for b in bodies], axis=1)  # (N, P, 3)
        fin = np.isfinite(pts).all(-1)
        off = np.abs(pts[..., :2] - self.centre[:, None])[fin]
        self.half = float(max(off.max(initial=0.0) + 0.2, 0.75))  # half the axes' width [m]
        zlo, zhi = (float(pts[fin][:, 2].min()), float(pts[fin][:, 2].max())) if fin.any() else (0.0, 2.0)
        self.floor, self.ztop = zlo, max(zhi + 0.1, zlo + 0.5)
        dpi = 100
        self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot(projection="3d", computed_zorder=False)
        ax.view_init(elev=15, azim=-60)
        ax.set_box_aspect((2 * self.half, 2 * self.half, self.ztop - self.floor), zoom=1.25)
        ax.set_zlim(self.floor, self.ztop)
        ax.set_axis_off()
        self.grid = Line3DCollection([], colors="0.7", linewidths=0.7, zorder=0)
        ax.add_collection3d(self.grid, autolim=False)
        self.lines = []
        for k in range(len(bodies)):
            lc = Line3DCollection([], colors=COLORS[k], linewidths=2.4, capstyle="round", zorder=2 + k)
            ax.add_collection3d(lc, autolim=False)
            self.lines.append(lc)
        if len(bodies) > 1:
            ax.legend([Line2D([], [], color=COLORS[k], lw=2.4) for k in range(len(bodies))], labels,
                      loc="upper left", fontsize=7, frameon=False)
        self.fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92)
        self.title = self.fig.text(0.5, 0.99, "", ha="center", va="top", fontsize=8)

    def render(self, i: int) -> np.ndarray:
        """Frame ``i`` as an (H, W, 3) uint8 image."""
        cx, cy = self.centre[i]
        h = self.half
        ax = self.ax
        ax.set_xlim(cx - h, cx + h)
        ax.set_ylim(cy - h, cy + h)
        xs = np.arange(np.ceil((cx - h) / _GRID_M), np.floor((cx + h) / _GRID_M) + 1) * _GRID_M
        ys = np.arange(np.ceil((cy - h) / _GRID_M), np.floor((cy + h) / _GRID_M) + 1) * _GRID_M
        z = self.floor
        self.grid.set_segments([[(x, cy - h, z), (x, cy + h, z)] for x in xs] +
                               [[(cx - h, y, z), (cx + h, y, z)] for y in ys])
        for b, lc in zip(self.bodies, self.lines):
            seg = b[i]
            lc.set_segments(seg[np.isfinite(seg).all(axis=(1, 2))])
        m = self.motion
        name = (m.name if len(m.name) <= 60 else m.name[:57] + "...") + "\n" if m.name else ""
        self.title.set_text(f"{name}frame {i + 1}/{m.n_frames}   t = {m.times[i] - m.times[0]:.2f} s"
                            f"   (grid {_GRID_M:g} m)")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def _fill_forward(c: np.ndarray) -> np.ndarray:
    """NaN rows replaced by the previous finite row (the first finite one before it; 0 if none)."""
    c = c.copy()
    ok = np.isfinite(c).all(1)
    if not ok.any():
        return np.zeros_like(c)
    last = c[int(np.argmax(ok))]
    for t in range(len(c)):
        if ok[t]:
            last = c[t]
        else:
            c[t] = last
    return c
