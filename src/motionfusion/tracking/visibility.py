"""Visibility model of the depth + IMU tracker (thesis §6.2, eq. 6.2) and the active pose parameters.

The body model's vertices carry one of five part labels (:data:`motionfusion.body.PART_NAMES`:
``larm``, ``rarm``, ``lleg``, ``rleg``, ``body``). Rendering the posed model from the depth
camera with the z-buffer of :mod:`motionfusion.sensors.raster` gives the triangle seen at every
pixel; the vertices of seen triangles are the visible set 𝒱_χ, and per part

.. math::  V_b = |\\mathcal{M}^b_\\chi \\cap \\mathcal{V}_\\chi| \\,/\\, |\\mathcal{M}^b_\\chi|   \\qquad (6.2)

The visible parts are 𝓑_vis = {b : V_b > τ₃} (thesis: τ₃ up to 10 %; default 0.10 here), and
the *active pose parameters* χ_act = ⋃_{b ∈ 𝓑_vis} χ_b (§6.3) are the channels of the bones
that move part b. A bone belongs to the part that most of its dominant-skinned vertices carry
(``lhumerus … lfingers`` → ``larm``, ``lfemur … ltoes`` → ``lleg``; root, spine, neck, head,
clavicles and hip joints → ``body``); a bone that dominates no vertex inherits its parent's part.
So χ_body holds the root's translation and rotation: the global pose is active whenever the torso
is seen.

NaN: a pose with NaN channels renders nothing, so every part has visibility 0 (use the caller's
knowledge that the pose is missing); a part with no vertices has visibility NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import PART_NAMES, BodyModel
from ..errors import ParameterError, UnknownNameError
from ..sensors.raster import label_visibility, render_depth, visible_vertices

__all__ = ["DEFAULT_TAU3", "Visibility", "bone_parts", "part_channels", "part_active_channels", "visible_parts",
           "triangle_part_visibility", "render_visibility"]

#: τ₃ of §6.2: a part is visible when more than this fraction of its vertices is seen.
DEFAULT_TAU3 = 0.10


@dataclass
class Visibility:
    """Result of :func:`render_visibility` for one pose.

    Parameters
    ----------
    fraction : ndarray, shape (5,)
        V_b per part (order of :data:`PART_NAMES`), in [0, 1].
    vertices : ndarray of bool, shape (P,)
        The visible set 𝒱_χ.
    depth : ndarray, shape (H, W)
        The virtual depth image 𝓘_χ in metres (NaN = background).
    tri_index : ndarray of int, shape (H, W)
        Triangle id seen at every pixel (−1 = background).

    Examples
    --------
    >>> v = Visibility(np.array([0.5, 0.05, 0.3, 0.3, 0.9]), np.zeros(3, bool), np.zeros((2, 2)),
    ...                -np.ones((2, 2), int))
    >>> v.parts(), v.parts(tau3=0.4)
    (('larm', 'lleg', 'rleg', 'body'), ('larm', 'body'))
    """

    fraction: np.ndarray
    vertices: np.ndarray
    depth: np.ndarray
    tri_index: np.ndarray

    def parts(self, *, tau3: float = DEFAULT_TAU3) -> tuple[str, ...]:
        """𝓑_vis: names of the parts with V_b > τ₃."""
        return visible_parts(self.fraction, tau3=tau3)


def bone_parts(body: BodyModel, *, mesh: str = "decimated") -> np.ndarray:
    """Part index (into :data:`PART_NAMES`) of every bone of the body skeleton, (B,) int.

    Parameters
    ----------
    body : BodyModel
    mesh : {"decimated", "full"}
        Mesh whose skinning weights and part labels decide.

    Returns
    -------
    parts : ndarray of int, shape (B,)
        Majority part label of the vertices whose largest skinning weight is the bone's; a bone
        that dominates no vertex takes its parent's part (the root defaults to ``body``).

    Examples
    --------
    >>> from motionfusion.body import load, PART_NAMES
    >>> body = load()
    >>> bp = bone_parts(body)
    >>> [PART_NAMES[bp[body.bone_index(n)]] for n in ("root", "lradius", "rtibia", "head")]
    ['body', 'larm', 'rleg', 'body']
    """
    m = body.mesh(mesh)
    dom = m.skin_index[np.arange(m.n_vertices), np.argmax(m.skin_weight, axis=1)]
    B = body.n_bones
    counts = np.zeros((B, len(PART_NAMES)), dtype=np.int64)
    np.add.at(counts, (dom, m.parts.astype(np.int64)), 1)
    out = np.full(B, PART_NAMES.index("body"), dtype=np.int64)
    for b in range(B):  # parents first
        if counts[b].sum() > 0:
            out[b] = int(np.argmax(counts[b]))
        elif body.parents[b] >= 0:
            out[b] = out[body.parents[b]]
    return out


def part_channels(body: BodyModel, *, mesh: str = "decimated") -> dict[str, np.ndarray]:
    """χ_b: the channel indices of each part's bones, ``{part: (k,) int}`` (§6.3).

    Parameters
    ----------
    body : BodyModel
    mesh : {"decimated", "full"}
        Mesh whose skinning decides the bones' parts (:func:`bone_parts`).

    Returns
    -------
    channels : dict of str to ndarray of int
        Per part name, the sorted indices into ``body.channel_names``; together they cover every
        channel once.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> pc = part_channels(body)
    >>> sorted(pc) == sorted(("larm", "rarm", "lleg", "rleg", "body"))
    True
    >>> sum(len(v) for v in pc.values()) == body.n_channels
    True
    """
    bp = bone_parts(body, mesh=mesh)
    sk = body.skeleton()
    owner = np.full(body.n_channels, -1, dtype=np.int64)
    owner[sk.dof_channel] = bp[sk.dof_bone]
    return {p: np.nonzero(owner == i)[0] for i, p in enumerate(PART_NAMES)}


def visible_parts(fraction, *, tau3: float = DEFAULT_TAU3) -> tuple[str, ...]:
    """𝓑_vis = {b : V_b > τ₃} from the per-part visibility (5,) (NaN counts as not visible).

    Parameters
    ----------
    fraction : array_like, shape (5,)
        V_b per part, order of :data:`PART_NAMES`.
    tau3 : float, keyword-only
        τ₃ in [0, 1) (default :data:`DEFAULT_TAU3`).

    Returns
    -------
    parts : tuple of str
        Names of the visible parts, in :data:`PART_NAMES` order.

    Raises
    ------
    ParameterError
        Not five values, or τ₃ outside [0, 1).

    Examples
    --------
    >>> visible_parts([0.5, 0.02, 0.3, 0.4, 0.6])
    ('larm', 'lleg', 'rleg', 'body')
    """
    f = np.asarray(fraction, dtype=float).reshape(-1)
    if f.size != len(PART_NAMES):
        raise ParameterError(f"visibility: expected {len(PART_NAMES)} parts ({', '.join(PART_NAMES)}), got {f.size}")
    if not 0 <= tau3 < 1:
        raise ParameterError(f"tau3: expected a fraction in [0, 1), got {tau3}")
    return tuple(p for p, v in zip(PART_NAMES, f) if np.isfinite(v) and v > tau3)


def part_active_channels(body: BodyModel, parts, *, mesh: str = "decimated") -> np.ndarray:
    """χ_act = ⋃_{b ∈ parts} χ_b as sorted channel indices (§6.3).

    Parameters
    ----------
    body : BodyModel
    parts : iterable of str
        Visible part names (e.g. from :func:`visible_parts`).
    mesh : {"decimated", "full"}
        Mesh whose skinning decides the bones' parts.

    Returns
    -------
    channels : ndarray of int, shape (k,)
        Sorted indices into ``body.channel_names`` (empty for no parts).

    Raises
    ------
    UnknownNameError
        An unknown part name.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> act = part_active_channels(body, ("body", "larm"))
    >>> "root.tx" in [body.channel_names[i] for i in act], "rradius.rx" in [body.channel_names[i] for i in act]
    (True, False)
    """
    pc = part_channels(body, mesh=mesh)
    idx = []
    for p in parts:
        if p not in pc:
            raise UnknownNameError(f"no body part {p!r} (parts: {', '.join(PART_NAMES)})")
        idx.append(pc[p])
    return np.unique(np.concatenate(idx)) if idx else np.zeros(0, dtype=np.int64)


def triangle_part_visibility(tri_index, body: BodyModel, *, mesh: str = "decimated") -> np.ndarray:
    """V_b (eq. 6.2) per part from a triangle-id image of the body mesh, (5,) float.

    Parameters
    ----------
    tri_index : array_like of int, shape (H, W)
        Indexes ``body.mesh(mesh).faces`` (−1 or ids ≥ the face count, e.g. a floor drawn after
        the body, count as background).
    body : BodyModel
    mesh : {"decimated", "full"}
        The mesh the ids refer to.

    Returns
    -------
    fraction : ndarray, shape (5,)
        V_b per part (NaN for a part without vertices).

    Examples
    --------
    >>> from motionfusion.body import load
    >>> body = load()
    >>> m = body.decimated
    >>> larm = np.flatnonzero(np.all(m.parts[m.faces] == 0, axis=1))    # triangles of the left arm
    >>> V = triangle_part_visibility(larm[None, :], body)               # an "image" seeing all of them
    >>> round(float(V[0]), 6), V[1:].tolist()
    (1.0, [0.0, 0.0, 0.0, 0.0])
    """
    m = body.mesh(mesh)
    ti = np.asarray(tri_index)
    ti = np.where(ti >= m.n_faces, -1, ti)
    return label_visibility(ti, m.faces, m.parts, n_labels=len(PART_NAMES))


def render_visibility(body: BodyModel, phi, channels, intrinsics, camera_pose, *, mesh: str = "decimated",
                      vertices=None) -> Visibility:
    """Render the posed model from the depth camera and evaluate the visibility model (§6.2).

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,), or None
        Shape of the tracked person.
    channels : array_like, shape (C,)
        Pose χ (the thesis uses the database pose χ^DB here).
    intrinsics : CameraIntrinsics
    camera_pose : CameraPose
        Camera → world.
    mesh : {"decimated", "full"}, keyword-only
    vertices : array_like, shape (P, 3), optional, keyword-only
        The posed vertices if the caller already skinned them.

    Returns
    -------
    visibility : Visibility

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at, preset
    >>> body = load()
    >>> cam = look_at([3.0, 0.0, 1.0], [0.0, 0.0, 0.95])          # in front of the body (it faces +x)
    >>> vis = render_visibility(body, None, np.zeros(body.n_channels), preset("kinect_v1_320x240"), cam)
    >>> vis.parts()
    ('larm', 'rarm', 'lleg', 'rleg', 'body')
    >>> side = render_visibility(body, None, np.zeros(body.n_channels), preset("kinect_v1_320x240"),
    ...                          look_at([0.0, -3.0, 1.0], [0.0, 0.0, 0.95]))   # from the right
    >>> bool(side.fraction[1] > side.fraction[0])                           # right arm more visible
    True
    """
    m = body.mesh(mesh)
    if vertices is None:
        vertices = body.pose(phi, np.asarray(channels, dtype=float).reshape(-1), mesh=mesh).vertices
    depth, tri = render_depth(vertices, m.faces, intrinsics, camera_pose, cull_backfaces=True)
    vv = visible_vertices(tri, m.faces, m.n_vertices)
    frac = label_visibility(tri, m.faces, m.parts, n_labels=len(PART_NAMES))
    return Visibility(frac, vv, depth, tri)
