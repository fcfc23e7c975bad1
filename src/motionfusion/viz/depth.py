"""Colour-coded depth previews (thesis Fig. 2.7 b): near red, far blue, no measurement black.

:func:`depth_to_rgb` maps a depth image (metres, NaN = no measurement) to an ``(H, W, 3)``
uint8 image with a reversed colour map (default ``jet_r``: the near end of the range is red,
the far end blue); :func:`save_depth_png` writes it as a PNG through matplotlib's Agg backend
(no pyplot, no global state), optionally with a colour bar in metres. Writes go through
:func:`motionfusion.io.atomic.atomic_path` (a temporary file next to the target, renamed into
place; ``CONVENTIONS.md``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..errors import ParameterError

__all__ = ["depth_to_rgb", "save_depth_png"]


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
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists (pass overwrite=True to replace it)")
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
