"""Colour-coded depth previews (thesis Fig. 2.7 b): near red, far blue, no measurement black.

:func:`depth_to_rgb` maps a depth image (metres, NaN = no measurement) to an ``(H, W, 3)``
uint8 image with a reversed colour map (default ``jet_r``: the near end of the range is red,
the far end blue); :func:`save_depth_png` writes it as a PNG through matplotlib's Agg backend
(no pyplot, no global state), optionally with a colour bar in metres. Writes go through
:func:`motionfusion.io.atomic.atomic_path` (a temporary file next to the target, renamed into
place; ``CONVENTIONS.md``). :func:`save_depth_strip` draws a few frames of a sequence (a
``motionfusion render --preview``), :func:`save_body_views` the front/side views of a body
(``motionfusion body show``; the depth images come from
:func:`motionfusion.body.recording.body_views`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path, check_new
from ..errors import ParameterError

__all__ = ["depth_to_rgb", "save_depth_png", "save_depth_strip", "save_body_views"]


def _range(z, vmin, vmax):
    for name, v in (("vmin", vmin), ("vmax", vmax)):
        if v is not None and not math.isfinite(float(v)):
            raise ParameterError(f"{name} must be a finite depth in metres, got {v}")
    finite = z[np.isfinite(z)]
    lo = float(np.min(finite)) if vmin is None and finite.size else (0.0 if vmin is None else float(vmin))
    hi = float(np.max(finite)) if vmax is None and finite.size else (1.0 if vmax is None else float(vmax))
    if not hi > lo:
        hi = lo + 1e-6
    return lo, hi


def depth_to_rgb(depth, vmin: float | None = None, vmax: float | None = None, *,
                 cmap: str = "jet_r", nan_color=(0, 0, 0)) -> np.ndarray:
    """Colour-code a depth image: ``vmin`` (near) → red, ``vmax`` (far) → blue.

    Parameters
    ----------
    depth : (H, W) float
        Depth in metres; NaN (and ±inf) = no measurement.
    vmin, vmax : float, optional
        Depth range of the colour map (default: min/max of the finite values). Depths outside
        are clipped to the end colours.
    cmap : str
        Any matplotlib colour map name; the default ``jet_r`` is red at the near end.
    nan_color : 3 ints
        RGB (0–255) for pixels without measurement (black by default, white = (255,)*3).

    Returns
    -------
    (H, W, 3) uint8
    """
    from matplotlib import colormaps

    z = np.asarray(depth, dtype=float)
    if z.ndim != 2:
        raise ParameterError(f"depth must be (H, W), got {z.shape}")
    lo, hi = _range(z, vmin, vmax)
    t = np.clip((z - lo) / (hi - lo), 0.0, 1.0)
    rgba = colormaps[cmap](np.nan_to_num(t, nan=0.0))
    rgb = np.round(rgba[..., :3] * 255).astype(np.uint8)
    rgb[~np.isfinite(z)] = np.asarray(nan_color, dtype=np.uint8)
    return rgb


def save_depth_png(path, depth, vmin: float | None = None, vmax: float | None = None, *,
                   cmap: str = "jet_r", nan_color=(0, 0, 0), colorbar: bool = False,
                   title: str | None = None, dpi: int = 100, overwrite: bool = False) -> Path:
    """Write a colour-coded depth preview as PNG and return its path.

    Without ``colorbar``/``title`` the PNG has exactly the depth image's pixels; with them a
    matplotlib figure (Agg canvas) with a colour bar labelled in metres is written.

    Raises
    ------
    FileExistsError
        If ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    check_new([path], force=overwrite)  # an OutputExistsError (a FileExistsError) before any drawing
    z = np.asarray(depth, dtype=float)
    lo, hi = _range(z, vmin, vmax)
    rgb = depth_to_rgb(z, lo, hi, cmap=cmap, nan_color=nan_color)
    if rgb.size == 0:
        raise ParameterError(f"{path}: cannot write an empty ({z.shape}) depth image")
    with atomic_path(path, force=overwrite) as tmp:
        if not colorbar and title is None:
            from matplotlib.image import imsave

            imsave(tmp, rgb, format="png")
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import Normalize
            from matplotlib.figure import Figure

            h, w = z.shape
            fig = Figure(figsize=(w / dpi * 1.25 + 0.6, h / dpi + 0.5), dpi=dpi)
            FigureCanvasAgg(fig)
            ax = fig.add_subplot(1, 1, 1)
            ax.imshow(rgb, interpolation="nearest")
            ax.set_axis_off()
            if title is not None:
                ax.set_title(title)
            if colorbar:
                sm = ScalarMappable(norm=Normalize(lo, hi), cmap=cmap)
                fig.colorbar(sm, ax=ax, label="depth [m]")
            fig.savefig(tmp, format="png", dpi=dpi)
    return path


def _agg_figure(figsize):
    """A matplotlib Figure on its own Agg canvas (no pyplot state, no backend switch)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def save_depth_strip(path, depth, n: int = 4, *, force: bool = False, title: str = "") -> Path:
    """A strip of ``n`` evenly spaced colour-coded frames (near red, far blue, no measurement black).

    Parameters
    ----------
    path : str or Path
        PNG to write (not overwritten without ``force``).
    depth : DepthSequence, (N, H, W) array or lazy array-like
        Metres, NaN = none; only the ``n`` drawn frames are read.
    n : int
    title : str

    Returns
    -------
    Path
    """
    from ..io.atomic import check_new

    check_new([path], force=force)
    frames = getattr(depth, "depth", depth)  # a DepthSequence's frames
    N = int(np.shape(frames)[0]) if hasattr(frames, "shape") else len(frames)
    if N == 0 or len(getattr(frames, "shape", (0, 0, 0))) != 3:
        raise ParameterError(f"save_depth_strip: expected a non-empty (N, H, W) depth sequence, got "
                             f"{getattr(frames, 'shape', None)}")
    idx = np.linspace(0, N - 1, min(int(n), N)).astype(int)
    imgs = [np.asarray(frames[int(k)], dtype=float) for k in idx]
    finite = np.concatenate([z[np.isfinite(z)] for z in imgs])
    lo, hi = (np.percentile(finite, 1), np.percentile(finite, 99)) if finite.size else (0.5, 4.5)
    fig = _agg_figure((3.2 * len(idx), 2.9))
    axes = np.atleast_1d(fig.subplots(1, len(idx)))
    for ax, k, z in zip(axes, idx, imgs):
        ax.imshow(depth_to_rgb(z, lo, hi))
        ax.set_title(f"frame {k}", fontsize=8)
        ax.set_axis_off()
    fig.suptitle(title or f"depth {lo:.2f} m (red) … {hi:.2f} m (blue)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return Path(path)


def save_body_views(path, views, *, force: bool = False, title: str = "") -> Path:
    """Side-by-side colour-coded depth views ``[(name, (H, W) metres), …]`` as a PNG."""
    from ..io.atomic import check_new

    check_new([path], force=force)
    if not views:
        raise ParameterError("save_body_views: no views")
    fig = _agg_figure((3.0 * len(views), 4.8))
    axes = np.atleast_1d(fig.subplots(1, len(views)))
    for ax, (name, z) in zip(axes, views):
        z = np.asarray(z, dtype=float)
        fin = z[np.isfinite(z)]
        ax.imshow(depth_to_rgb(z, fin.min() if fin.size else 0, fin.max() if fin.size else 1))
        ax.set_title(name, fontsize=9)
        ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return Path(path)
