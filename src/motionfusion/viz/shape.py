"""Figures of the shape fit: the true body coloured by vertex error (like thesis Figure 5.7),
and the fitted body over the target clouds.

Meshes are drawn orthographically with the painter's algorithm (triangles sorted by depth,
matplotlib ``PolyCollection``), so no OpenGL is needed.
"""
from __future__ import annotations

import numpy as np

__all__ = ["error_figure", "fit_figure"]


def _agg_figure(figsize):
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _draw_mesh(ax, V, F, values, view, cmap, vmin, vmax):
    from matplotlib.collections import PolyCollection

    # view "front": seen from +x (image x = −y, up = z); "back": seen from −x (image x = y)
    if view == "front":
        u, d = -V[:, 1], V[:, 0]
    else:
        u, d = V[:, 1], -V[:, 0]
    w = V[:, 2]
    tri_d = d[F].mean(axis=1)
    order = np.argsort(tri_d)  # far first
    polys = np.stack([u[F], w[F]], axis=-1)[order]
    fv = values[F].mean(axis=1)[order]
    pc = PolyCollection(polys, array=fv, cmap=cmap, edgecolors="none", antialiaseds=False)
    pc.set_clim(vmin, vmax)
    ax.add_collection(pc)
    ax.set_xlim(u.min() - 0.05, u.max() + 0.05)
    ax.set_ylim(w.min() - 0.05, w.max() + 0.05)
    ax.set_aspect("equal")
    ax.set_axis_off()
    return pc


def error_figure(path, vertices, faces, errors_mm, *, title: str = "", stats: dict | None = None,
                 vmax: float | None = None, force: bool = False) -> None:
    """Front and back view of ``vertices`` coloured by ``errors_mm`` (P,), written as PNG.

    Parameters
    ----------
    path : str or Path
        Output PNG (atomic; an existing file needs ``force``).
    vertices : (P, 3) array
        The mesh in the standard pose (body frame: facing +x, z up).
    faces : (F, 3) int array
    errors_mm : (P,) array
    title : str
    stats : dict, optional
        Shown under the title (``mean_mm``, ``std_mm``, ``max_mm`` and the no-head figures).
    vmax : float, optional
        Top of the colour scale (default: the 99th percentile).
    force : bool
    """
    from ..io.atomic import atomic_path

    V = np.asarray(vertices, dtype=float)
    e = np.asarray(errors_mm, dtype=float)
    top = float(np.percentile(e, 99)) if vmax is None else float(vmax)
    fig = _agg_figure((6.4, 5.2))
    axes = fig.subplots(1, 2)
    pc = None
    for ax, view in zip(axes, ("front", "back")):
        pc = _draw_mesh(ax, V, np.asarray(faces), e, view, "jet", 0.0, max(top, 1e-6))
        ax.set_title(view, fontsize=9)
    cb = fig.colorbar(pc, ax=list(axes), fraction=0.04, pad=0.02)
    cb.set_label("vertex-to-vertex distance (mm)")
    sub = ""
    if stats:
        sub = (f"μ {stats.get('mean_mm', np.nan):.1f}  σ {stats.get('std_mm', np.nan):.1f}  "
               f"max {stats.get('max_mm', np.nan):.1f} mm")
        if "mean_mm_no_head" in stats:
            sub += (f"   (no head: μ {stats['mean_mm_no_head']:.1f}  σ {stats['std_mm_no_head']:.1f}  "
                    f"max {stats['max_mm_no_head']:.1f})")
    fig.suptitle((title + "\n" if title else "") + sub, fontsize=9)
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def fit_figure(path, clouds, posed, faces, *, title: str = "", force: bool = False) -> None:
    """One panel per view: the cloud (grey dots, side view from the camera) and the fitted mesh.

    ``clouds`` is a list of (N, 3) world points, ``posed`` a list of (P, 3) posed fitted vertices,
    ``faces`` the mesh triangles.
    """
    from ..io.atomic import atomic_path

    K = len(clouds)
    fig = _agg_figure((3.0 * K, 5.0))
    axes = np.atleast_1d(fig.subplots(1, K))
    for k, ax in enumerate(axes):
        V = np.asarray(posed[k], dtype=float)
        P = np.asarray(clouds[k], dtype=float)
        c = V.mean(axis=0)
        # side view (perpendicular to the body's left–right spread)
        spread = np.linalg.svd(P[:, :2] - P[:, :2].mean(0), full_matrices=False)[2][0]
        ax2 = np.r_[spread, 0.0]
        u = (V - c) @ ax2
        up = (P - c) @ ax2
        ax.scatter(up[::7], P[::7, 2], s=0.3, c="0.5")
        from matplotlib.collections import PolyCollection

        F = np.asarray(faces)
        polys = np.stack([u[F], V[F][:, :, 2]], axis=-1)
        ax.add_collection(PolyCollection(polys, facecolors=(0.2, 0.4, 0.9, 0.08), edgecolors="none"))
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"view {k}", fontsize=9)
    fig.suptitle(title, fontsize=9)
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
