"""Accuracy of a fitted body shape against the truth (thesis §5.2.4, Table 5.1, Figure 5.7).

Protocol. The fitted shape φ* is compared with the true body in the standard pose: the pose
of the fitted mesh is first compensated with φ* fixed — χ* minimizes the distance between
M_{φ*,χ} and the truth (the thesis runs its own fit against M_{φ^GT,χ₀}; here the truth is the
body's own full mesh with the same vertex order, so the known vertex correspondences are used:
point-to-point Levenberg–Marquardt over the fitted DOFs of :data:`~motionfusion.shape.fit.FIT_DOFS`).
Then the vertex-to-vertex distances between M_{φ*,χ*} and the truth (full mesh, mm) give the
mean, σ and max over all vertices, with the head removed (the head and upper neck vertices:
Table 5.1 removes heads "because of their bad representation in the shape model"), and per
body part (``larm``, ``rarm``, ``lleg``, ``rleg``, ``body`` without the head, ``head``).

The truth here is the body itself rather than φ^GT fitted to a laser scan, so the errors
*include* the PCA truncation; :func:`pca_floor` gives that floor (φ and χ fitted to the true
mesh directly, then the same protocol).
"""
from __future__ import annotations

import numpy as np

from ..body.model import PART_NAMES
from ..errors import ParameterError

__all__ = ["evaluate_shape", "pca_floor", "vertex_errors", "error_stats"]


def error_stats(e_mm) -> dict:
    """``{"mean_mm", "std_mm", "max_mm"}`` of per-vertex errors (mm).

    Parameters
    ----------
    e_mm : array_like, shape (P,)
        Per-vertex errors in millimetres.

    Returns
    -------
    stats : dict
        ``mean_mm``, ``std_mm`` (population σ) and ``max_mm``; NaN for no vertices.

    Examples
    --------
    >>> error_stats([1.0, 2.0, 3.0]) == {"mean_mm": 2.0, "std_mm": float(np.std([1, 2, 3])), "max_mm": 3.0}
    True
    >>> error_stats([])["max_mm"]
    nan
    """
    e = np.asarray(e_mm, dtype=float)
    if e.size == 0:
        return {"mean_mm": float("nan"), "std_mm": float("nan"), "max_mm": float("nan")}
    return {"mean_mm": float(e.mean()), "std_mm": float(e.std()), "max_mm": float(e.max())}


def vertex_errors(body, phi, truth_vertices, *, compensate: bool = True, iterations: int = 30):
    """Per-vertex distance (mm, (P,)) of M_{φ,χ*} to the truth (full mesh) and the channels χ*.

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,) or None
        The fitted shape (raw PCA coefficients; None: the mean body).
    truth_vertices : array_like, shape (P, 3)
        The true body's full mesh in the model's vertex order, metres.
    compensate : bool, keyword-only
        First fit the pose χ* with φ fixed (the thesis's protocol); False compares rest meshes.
    iterations : int, keyword-only
        Levenberg–Marquardt iterations of the compensation.

    Returns
    -------
    errors : ndarray, shape (P,)
        Vertex-to-vertex distances in millimetres.
    channels : ndarray, shape (C,)
        χ*, the compensating pose (zeros without ``compensate``).

    Raises
    ------
    ParameterError
        ``truth_vertices`` is not the full mesh's ``(P, 3)``.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> phi = np.zeros(body.n_shape); phi[0] = body.shape_std[0]            # one σ of the first component
    >>> e, ch = vertex_errors(body, None, body.shape(phi, mesh="full"), compensate=False)
    >>> e.shape == (body.full.n_vertices,), round(float(e.mean())), bool(ch.any())   # mean 73 mm
    (True, 73, False)
    >>> round(float(vertex_errors(body, phi, body.shape(phi, mesh="full"), compensate=False)[0].max()), 6)
    0.0
    """
    from ..shape.fit import fit_to_vertices

    T = np.asarray(truth_vertices, dtype=float)
    if T.shape != (body.full.n_vertices, 3):
        raise ParameterError(f"truth must be the full mesh's {body.full.n_vertices} vertices (same order), "
                             f"got {T.shape}")
    phi = body._phi(phi)
    if compensate:
        _, ch, _ = fit_to_vertices(body, T, phi0=phi, fit_phi=False, mesh="full", iterations=iterations,
                                   stride=3)
        V = body.pose(phi, ch[0], mesh="full").vertices
    else:
        ch = np.zeros((1, body.n_channels))
        V = body.shape(phi, mesh="full")
    return np.linalg.norm(V - T, axis=1) * 1000.0, ch[0]


def evaluate_shape(body, phi, truth_vertices, *, compensate: bool = True, iterations: int = 30) -> dict:
    """Table 5.1 figures of a fitted φ against the true rest mesh.

    Parameters
    ----------
    body, phi, truth_vertices
        As in :func:`vertex_errors`; ``truth_vertices`` is the true body's full rest mesh.
    compensate, iterations : keyword-only
        As in :func:`vertex_errors` (pose compensation first, as in the thesis).

    Returns
    -------
    figures : dict
        ``mean_mm``, ``std_mm``, ``max_mm`` (all vertices), ``mean_mm_no_head``, ``std_mm_no_head``,
        ``max_mm_no_head``, ``per_part`` {part: {mean_mm, std_mm, max_mm}}, ``errors_mm``
        ndarray, shape (P,), and ``channels`` ndarray, shape (C,), the compensating pose.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> r = evaluate_shape(body, None, body.shape(None, mesh="full"))
    >>> round(r["mean_mm"], 6)
    0.0
    """
    from ..shape.fit import head_mask

    e, ch = vertex_errors(body, phi, truth_vertices, compensate=compensate, iterations=iterations)
    head = head_mask(body, mesh="full")
    out = error_stats(e)
    nh = error_stats(e[~head])
    out.update({k.replace("_mm", "_mm_no_head"): v for k, v in nh.items()})
    parts = body.full.parts
    per = {}
    for i, name in enumerate(PART_NAMES):
        sel = (parts == i) & ~head
        per[name] = error_stats(e[sel])
    per["head"] = error_stats(e[head])
    out["per_part"] = per
    out["errors_mm"] = e
    out["channels"] = ch
    return out


def pca_floor(body, truth_vertices, *, iterations: int = 40):
    """φ that the model reaches at best: φ and χ fitted to the true full mesh (vertex correspondences).

    Starts from the least-squares projection of the rest mesh onto the basis.

    Parameters
    ----------
    body : BodyModel
    truth_vertices : array_like, shape (P, 3)
        The true body's full mesh (model vertex order), metres.
    iterations : int, keyword-only
        Levenberg–Marquardt iterations of the joint φ, χ fit.

    Returns
    -------
    phi : ndarray, shape (R,)
        The best shape the model reaches; :func:`evaluate_shape` of it is the floor of the
        PCA truncation.

    Examples
    --------
    A body the model can represent is recovered:

    >>> from motionfusion.body import load
    >>> body = load()
    >>> phi = np.zeros(body.n_shape); phi[1] = body.shape_std[1]
    >>> best = pca_floor(body, body.shape(phi, mesh="full"), iterations=5)
    >>> bool(np.allclose(best, phi, atol=1e-3 * body.shape_std[1]))
    True
    """
    from ..shape.fit import fit_to_vertices

    T = np.asarray(truth_vertices, dtype=float)
    m = body.full
    A = m.basis.reshape(-1, body.n_shape)
    phi0, *_ = np.linalg.lstsq(A, (T - m.mean).reshape(-1), rcond=None)
    phi, _, _ = fit_to_vertices(body, T, phi0=phi0, fit_phi=True, mesh="full", iterations=iterations, stride=3)
    return phi
