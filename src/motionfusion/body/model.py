"""Parametric body model M_φ = M₀ + Φφ posed by linear blend skinning (thesis §5.2.1–5.2.3).

The model
---------
* **Shape** (eq. 5.1–5.4): a mean mesh M₀ ∈ R^{3P} and the R most significant unit eigenvectors
  Φ = [Φ₁ … Φ_R] of the autocorrelation matrix of many registered bodies. A shape vector
  φ ∈ R^R gives the personalised mesh ``M_φ = M₀ + Φ·φ`` in the *standard pose* χ₀. φ_i is the
  coordinate along the unit eigenvector Φ_i of the stacked 3P vector (metres);
  :attr:`BodyModel.shape_std` holds its standard deviation over the training bodies.
  R = 13 by default (as in the thesis), up to the number of stored components.
* **Skeleton that follows every shape** (§5.2.2): each bone head and tail is a fixed linear
  combination of mesh vertices (a sparse joint regressor). The regressor also reads *hidden*
  rows of M₀ and Φ — the MakeHuman joint-cube helper vertices that anny uses to place its
  joints — so joints are exactly linear in the stacked vertex vector: ``h(φ) = J·M₀ + (J·Φ)·φ``.
* **Pose** (eq. 5.9): the project's :class:`~motionfusion.skeleton.Skeleton` drives the mesh by
  linear blend skinning. The body's skeleton (:meth:`BodyModel.skeleton`) has the 31 bones of the
  HDM05/CMU ASF skeleton under their ASF names, bone frames aligned with the world in the
  standard pose (like ``read_asf`` skeletons), joints at the bone heads, and three revolving
  DOFs per bone (channels ``b.rx b.ry b.rz``, product order Rz·Ry·Rx as in the ASF reader) plus
  the root's translation ``root.tx/ty/tz`` (metres, relative to the rest position of the root
  joint). All-zero channels give the standard pose, i.e. the shaped mesh M_φ itself.
  Each bone b gets the rigid transform x ↦ R_b·(x − h_b) + p_b with R_b its world rotation and
  p_b its posed joint position; a vertex is Σ_b w_pb · (R_b·(x − h_b) + p_b).
* **Normals** (eq. 5.10): area-weighted vertex normals of the shaped mesh in the standard pose,
  rotated by the blended rotation Σ_b w_pb R_b and renormalised.
* **Derivatives** (eq. 5.9–5.15): :meth:`BodyModel.jacobian_shape` and
  :meth:`BodyModel.jacobian_pose` return ∂vertices/∂φ, ∂vertices/∂χ and the same for the
  normals. The shape derivative is exact for this model: it contains the thesis's term
  Θ_χ(p)[Φ_{χ₀}(p, i)] (eq. 5.11) *plus* the motion of the joints with the shape, because
  here the skeleton follows φ. The pose derivative is eq. 5.14 with each joint's world axis
  ``a`` and the joint position as the pivot: ``a × (x − o)`` for revolving, ``a`` for
  prismatic DOFs, summed over the vertex's bones below that joint with their weights.
* **Two meshes**: ``"full"`` (the anny/MakeHuman body, 13,492 vertices) and ``"decimated"``
  (about 6,500 vertices, like the thesis's 6,449). The decimated mesh is tied to the full one by
  a barycentric map B (each decimated vertex is a point on a full-mesh triangle), and carries
  M₀, Φ and the skinning weights over linearly: M₀' = B·M₀, Φ' = B·Φ, W' = B·W.
* **Body parts** (§6.2): every vertex is labelled ``larm``, ``rarm``, ``lleg``, ``rleg`` or
  ``body`` from its dominant skinning bone (clavicles and hip joints count as ``body``).

Coordinates: metres, z up, the body faces +x with its left side towards +y in the standard
pose (the facing of ``read_asf`` skeletons at zero channels); the mean body stands on z = 0.
The standard pose is anny's A-pose (arms about 45° below horizontal), not the ASF T-pose; see
:mod:`motionfusion.body.retarget` for putting HDM05/CMU motions on the body.

The data ship as ``motionfusion/data/body/body_model.npz`` and load with NumPy alone; they are
rebuilt by :func:`motionfusion.body.build.build` (needs anny and torch). NaN in φ or χ propagates
to every output it touches.

Skinning (:func:`skin_vertices`, :func:`skin_normals`) runs in the numba kernels of
:mod:`motionfusion.body._skinning_kernels`; their plain-Python twins are in
``tests/body/test_body_model.py``.

Shapes: N frames, V vertices (the thesis's P), F triangles, B bones, C channels (pose
parameters χ), R shape components (φ), K skinning weights per vertex.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .. import rotations as rot
from ..datasets import bundled
from ..skeleton import ROT, TRANS, Skeleton
from ..errors import ParameterError, UnknownNameError
from ._skinning_kernels import lbs_kernel, lbs_normals_kernel

__all__ = [
    "FORMAT_VERSION", "DEFAULT_PATH", "PART_NAMES", "BodyMesh", "BodyModel", "PosedBody",
    "load", "skin_vertices", "skin_normals", "vertex_normals",
]

FORMAT_VERSION = 1
DEFAULT_PATH = bundled("body", "body_model.npz")
PART_NAMES = ("larm", "rarm", "lleg", "rleg", "body")


def skin_vertices(rest, skin_index, skin_weight, R, t) -> np.ndarray:
    """Linear blend skinning Σ_k w_pk (R_{b_pk} x_p + t_{b_pk}) of N frames.

    Parameters
    ----------
    rest : array_like, shape (V, 3)
        Vertices in the standard pose.
    skin_index : array_like of int, shape (V, K)
        Bone of each weight.
    skin_weight : array_like, shape (V, K)
        Skinning weights (rows sum to 1; zero weights are skipped).
    R : array_like, shape (N, B, 3, 3)
        Bone rotations of each frame.
    t : array_like, shape (N, B, 3)
        Bone translations of each frame (x ↦ R x + t).

    Returns
    -------
    vertices : ndarray, shape (N, V, 3)

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body.model import skin_vertices
    >>> rest = np.array([[1.0, 0.0, 0.0]])
    >>> R = np.stack([np.eye(3), np.eye(3)])[None]          # two bones, one frame
    >>> t = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]])  # bone 1 lifted by 2 m
    >>> skin_vertices(rest, [[0, 1]], [[0.5, 0.5]], R, t).tolist()
    [[[1.0, 0.0, 1.0]]]
    """
    return lbs_kernel(np.ascontiguousarray(rest, dtype=float), np.ascontiguousarray(skin_index, dtype=np.int32),
                      np.ascontiguousarray(skin_weight, dtype=float), np.ascontiguousarray(R, dtype=float),
                      np.ascontiguousarray(t, dtype=float))


def skin_normals(rest_normals, skin_index, skin_weight, R) -> np.ndarray:
    """Normals under linear blend skinning (eq. 5.10): normalize(Σ_k w_pk R_{b_pk} n_p).

    Parameters
    ----------
    rest_normals : array_like, shape (V, 3)
        Unit normals in the standard pose.
    skin_index, skin_weight : array_like, shape (V, K)
        As in :func:`skin_vertices`.
    R : array_like, shape (N, B, 3, 3)
        Bone rotations of each frame.

    Returns
    -------
    normals : ndarray, shape (N, V, 3)
        Unit normals.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> from motionfusion.body.model import skin_normals
    >>> R = rot.to_matrix(rot.from_axis_angle([0, 0, 1], [0.0, np.pi / 2]))[None]  # (1, 2, 3, 3)
    >>> np.round(skin_normals([[1.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]], R), 6).tolist()
    [[[0.707107, 0.707107, 0.0]]]
    """
    return lbs_normals_kernel(np.ascontiguousarray(rest_normals, dtype=float),
                              np.ascontiguousarray(skin_index, dtype=np.int32),
                              np.ascontiguousarray(skin_weight, dtype=float), np.ascontiguousarray(R, dtype=float))


def _incidence(faces, n_vertices) -> sp.csr_matrix:
    """(P, F) 0/1 matrix: vertex p belongs to face f."""
    F = faces.shape[0]
    rows = faces.reshape(-1)
    cols = np.repeat(np.arange(F), 3)
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n_vertices, F))


def vertex_normals(vertices, faces, *, incidence=None) -> np.ndarray:
    """Area-weighted unit vertex normals of a triangle mesh.

    Counter-clockwise faces give outward normals. A vertex in no face gets NaN.

    Parameters
    ----------
    vertices : array_like, shape (V, 3) or (N, V, 3)
        One mesh or N frames of it.
    faces : array_like of int, shape (F, 3)
        Triangles.
    incidence : scipy.sparse matrix, shape (V, F), optional
        Vertex–face incidence (:attr:`BodyMesh.incidence`), built here if not given.

    Returns
    -------
    normals : ndarray, shape (V, 3) or (N, V, 3)

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body.model import vertex_normals
    >>> V = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0], [5.0, 5, 5]])
    >>> vertex_normals(V, np.array([[0, 1, 2]])).tolist()[:3]
    [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
    """
    V = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces)
    if V.ndim == 3:
        return np.stack([vertex_normals(v, faces, incidence=incidence) for v in V])
    A = _incidence(faces, V.shape[0]) if incidence is None else incidence
    fn = np.cross(V[faces[:, 1]] - V[faces[:, 0]], V[faces[:, 2]] - V[faces[:, 0]])
    m = A @ fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return m / np.linalg.norm(m, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------- data
@dataclass
class BodyMesh:
    """One resolution of the body: mean, shape basis, triangles, skinning weights, part labels.

    Parameters
    ----------
    name : str
        ``"full"`` or ``"decimated"``.
    mean : ndarray, shape (V, 3)
        M₀ on this mesh's vertices (no hidden rows).
    basis : ndarray, shape (V, 3, R)
        Φ on this mesh's vertices.
    faces : ndarray of int, shape (F, 3)
        Counter-clockwise triangles.
    skin_index, skin_weight : ndarray, shape (V, K)
        Sparse LBS weights (rows sum to 1).
    parts : ndarray of int8, shape (V,)
        Indices into :data:`PART_NAMES`.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> m = load().decimated
    >>> m.n_vertices, m.n_faces, m.skin_index.shape[0] == m.n_vertices
    (6598, 13184, True)
    """

    name: str
    mean: np.ndarray
    basis: np.ndarray
    faces: np.ndarray
    skin_index: np.ndarray
    skin_weight: np.ndarray
    parts: np.ndarray
    _incidence: sp.csr_matrix | None = field(default=None, repr=False)

    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return self.mean.shape[0]

    @property
    def n_faces(self) -> int:
        """Number of triangles F."""
        return self.faces.shape[0]

    @property
    def incidence(self) -> sp.csr_matrix:
        """The (V, F) vertex–face incidence matrix (built on first use)."""
        if self._incidence is None:
            self._incidence = _incidence(self.faces, self.n_vertices)
        return self._incidence

    def dense_weights(self, n_bones: int) -> np.ndarray:
        """The dense skinning weight matrix.

        Parameters
        ----------
        n_bones : int
            Number of bones B.

        Returns
        -------
        W : ndarray, shape (V, B)
            Rows sum to 1.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> W = body.decimated.dense_weights(body.n_bones)
        >>> W.shape, bool(np.allclose(W.sum(axis=1), 1.0))
        ((6598, 31), True)
        """
        W = np.zeros((self.n_vertices, n_bones))
        np.add.at(W, (np.repeat(np.arange(self.n_vertices), self.skin_index.shape[1]), self.skin_index.ravel()),
                  self.skin_weight.ravel())
        return W

    def part_vertices(self, part: str) -> np.ndarray:
        """Indices of the vertices of one body part.

        Parameters
        ----------
        part : str
            One of :data:`PART_NAMES`.

        Returns
        -------
        index : ndarray of int, shape (V_part,)

        Examples
        --------
        >>> from motionfusion.body import load
        >>> m = load().decimated
        >>> sum(m.part_vertices(p).size for p in ("larm", "rarm", "lleg", "rleg", "body")) == m.n_vertices
        True
        """
        return np.nonzero(self.parts == PART_NAMES.index(part))[0]


@dataclass
class PosedBody:
    """Result of :meth:`BodyModel.pose` and :meth:`BodyModel.pose_world`.

    The leading N axis is there only when N poses were asked for.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3) or (N, V, 3)
        Posed vertices (m).
    normals : ndarray, shape (V, 3) or (N, V, 3), or None
        Posed unit normals, if asked for.
    bone_rotations : ndarray, shape (B, 4) or (N, B, 4)
        World rotations of the bones.
    joint_positions : ndarray, shape (B, 3) or (N, B, 3)
        Posed joint (bone head) positions (m).
    """

    vertices: np.ndarray
    normals: np.ndarray | None
    bone_rotations: np.ndarray
    joint_positions: np.ndarray


def _json_meta(raw) -> dict:
    return json.loads(str(np.asarray(raw).item()))


class BodyModel:
    """The statistical body model; see the module documentation.

    Create with :meth:`load` (or :func:`load`). ``mesh`` arguments are ``"decimated"`` (default,
    the tracking mesh) or ``"full"``. Every method takes ``phi`` = φ of length :attr:`n_shape`
    (None = the mean shape).

    Parameters
    ----------
    arrays : dict of ndarray
        The contents of a body model ``.npz``.
    n_shape : int, optional
        Number R of shape components used (default 13, at most :attr:`n_shape_max`).
    source : str, optional
        Where the arrays came from, for messages.

    Raises
    ------
    ParameterError
        For another ``format_version`` or an ``n_shape`` out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> body = load()
    >>> body.n_bones, body.n_channels, body.n_shape
    (31, 96, 13)
    >>> V = body.shape()                                   # the mean body, standard pose
    >>> V.shape, round(float(V[:, 2].min()), 3), round(float(V[:, 2].max()), 2)
    ((6598, 3), 0.0, 1.7)
    """

    def __init__(self, arrays: dict, *, n_shape: int = 13, source: str = ""):
        version = int(np.asarray(arrays["format_version"]).item())
        if version != FORMAT_VERSION:
            raise ParameterError(f"{source or 'body model'}: format_version {version}, this motionfusion reads "
                             f"{FORMAT_VERSION}; rebuild with `motionfusion body build`")
        self.meta = _json_meta(arrays["meta_json"])
        self.source = source
        mean_all = np.asarray(arrays["mean"], dtype=float)
        basis_all = np.asarray(arrays["basis"], dtype=float)
        self.n_shape_max = basis_all.shape[2]
        if not 1 <= int(n_shape) <= self.n_shape_max:
            raise ParameterError(f"n_shape must be in [1, {self.n_shape_max}], got {n_shape}")
        self.n_shape = int(n_shape)
        basis_all = basis_all[:, :, : self.n_shape]
        self.shape_std = np.asarray(arrays["shape_std"], dtype=float)[: self.n_shape]
        P = int(np.asarray(arrays["n_visible"]).item())
        self.n_hidden = mean_all.shape[0] - P
        self.bone_names = [str(s) for s in arrays["bone_names"]]
        self.rig_bone_names = [str(s) for s in arrays["rig_bone_names"]]
        self.parents = np.asarray(arrays["bone_parents"], dtype=np.int64)
        B = len(self.bone_names)
        # joint regressor over all rows (visible + hidden), heads then tails
        ptr = np.asarray(arrays["joint_ptr"], dtype=np.int64)
        J = sp.csr_matrix((np.asarray(arrays["joint_w"], dtype=float), np.asarray(arrays["joint_idx"], dtype=np.int64),
                           ptr), shape=(2 * B, mean_all.shape[0]))
        self.joint_regressor = J
        self._h0 = J @ mean_all  # (2B, 3)
        self._hphi = np.einsum("jk,kir->jir", J.toarray(), basis_all) if J.nnz else np.zeros((2 * B, 3, self.n_shape))
        full = BodyMesh(
            "full", mean_all[:P], np.ascontiguousarray(basis_all[:P]), np.asarray(arrays["faces"], dtype=np.int64),
            np.asarray(arrays["skin_index"], dtype=np.int32), np.asarray(arrays["skin_weight"], dtype=float),
            np.asarray(arrays["parts"], dtype=np.int8))
        tri = np.asarray(arrays["dec_tri"], dtype=np.int64)
        bary = np.asarray(arrays["dec_bary"], dtype=float)
        Pd = tri.shape[0]
        Bmap = sp.csr_matrix((bary.ravel(), (np.repeat(np.arange(Pd), 3), tri.ravel())), shape=(Pd, P))
        self.barycentric_map = Bmap
        Wd = Bmap @ full.dense_weights(B)
        Wd[np.abs(Wd) < 1e-12] = 0.0
        K = int((Wd > 0).sum(1).max())
        order = np.argsort(-Wd, axis=1, kind="stable")[:, :K]
        wd = np.take_along_axis(Wd, order, axis=1)
        dec = BodyMesh(
            "decimated", Bmap @ full.mean, (Bmap @ full.basis.reshape(P, -1)).reshape(Pd, 3, self.n_shape),
            np.asarray(arrays["dec_faces"], dtype=np.int64), np.where(wd > 0, order, 0).astype(np.int32), wd,
            np.asarray(arrays["dec_parts"], dtype=np.int8))
        self.meshes = {"full": full, "decimated": dec}
        self._build_skeleton_template()
        self._cache: dict = {}

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path=None, *, n_shape: int = 13) -> "BodyModel":
        """Read a body model ``.npz`` (default: the bundled one) with NumPy only.

        Parameters
        ----------
        path : str or os.PathLike, optional
            The file (default :data:`DEFAULT_PATH`).
        n_shape : int, optional
            Number R of shape components used.

        Returns
        -------
        body : BodyModel

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        ParameterError
            See :class:`BodyModel`.

        Examples
        --------
        >>> from motionfusion.body.model import BodyModel
        >>> BodyModel.load(n_shape=5).n_shape
        5
        """
        path = Path(DEFAULT_PATH if path is None else path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no body model here; build one with `motionfusion body build`")
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        return cls(arrays, n_shape=n_shape, source=str(path))

    # ------------------------------------------------------------------ facts
    @property
    def n_bones(self) -> int:
        """Number of bones B."""
        return len(self.bone_names)

    @property
    def full(self) -> BodyMesh:
        """The full mesh (13,492 vertices)."""
        return self.meshes["full"]

    @property
    def decimated(self) -> BodyMesh:
        """The decimated tracking mesh (about 6,600 vertices)."""
        return self.meshes["decimated"]

    def mesh(self, which: str = "decimated") -> BodyMesh:
        """The mesh of one resolution.

        Parameters
        ----------
        which : {"decimated", "full"}, optional

        Returns
        -------
        mesh : BodyMesh

        Raises
        ------
        ParameterError
            For any other name.
        """
        try:
            return self.meshes[which]
        except KeyError:
            raise ParameterError(f"mesh must be 'decimated' or 'full', got {which!r}") from None

    def bone_index(self, name: str) -> int:
        """Index of a bone by its ASF name (``lfemur``) or anny rig name (``LeftUpLeg``).

        Parameters
        ----------
        name : str
            Bone name.

        Returns
        -------
        index : int

        Raises
        ------
        UnknownNameError
            If there is no such bone.

        Examples
        --------
        >>> from motionfusion.body import load
        >>> body = load()
        >>> body.bone_index("lfemur"), body.bone_index("LeftUpLeg")
        (2, 2)
        """
        if name in self.bone_names:
            return self.bone_names.index(name)
        if name in self.rig_bone_names:
            return self.rig_bone_names.index(name)
        raise UnknownNameError(f"no bone {name!r} (bones: {', '.join(self.bone_names)})")

    # ------------------------------------------------------------------ shape
    def _phi(self, phi) -> np.ndarray:
        if phi is None:
            return np.zeros(self.n_shape)
        phi = np.asarray(phi, dtype=float).reshape(-1)
        if phi.size != self.n_shape:
            raise ParameterError(f"phi must have {self.n_shape} entries (n_shape), got {phi.size}")
        return phi

    def shape(self, phi=None, *, mesh: str = "decimated") -> np.ndarray:
        """Vertices of the personalised mesh in the standard pose, M_φ = M₀ + Φφ (eq. 5.4).

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).
        mesh : {"decimated", "full"}, optional

        Returns
        -------
        vertices : ndarray, shape (V, 3)

        Raises
        ------
        ParameterError
            If ``phi`` does not have R entries.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> phi = np.zeros(body.n_shape); phi[0] = body.shape_std[0]   # one standard deviation
        >>> body.shape(phi, mesh="full").shape
        (13492, 3)
        """
        m = self.mesh(mesh)
        return m.mean + m.basis @ self._phi(phi)

    def joints(self, phi=None) -> np.ndarray:
        """Bone heads (joint positions) in the standard pose: J·M_φ (§5.2.2).

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).

        Returns
        -------
        joints : ndarray, shape (B, 3)

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> np.round(load().joints()[0], 3).tolist()   # the root, above the origin
        [0.0, 0.0, 0.902]
        """
        B = self.n_bones
        return self._h0[:B] + self._hphi[:B] @ self._phi(phi)

    def bone_tails(self, phi=None) -> np.ndarray:
        """Bone tails (anny's bone end points) in the standard pose.

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).

        Returns
        -------
        tails : ndarray, shape (B, 3)
        """
        B = self.n_bones
        return self._h0[B:] + self._hphi[B:] @ self._phi(phi)

    def rest_normals(self, phi=None, *, mesh: str = "decimated") -> np.ndarray:
        """Unit vertex normals N_{φ,χ₀} of the shaped mesh in the standard pose.

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).
        mesh : {"decimated", "full"}, optional

        Returns
        -------
        normals : ndarray, shape (V, 3)
        """
        m = self.mesh(mesh)
        return vertex_normals(self.shape(phi, mesh=mesh), m.faces, incidence=m.incidence)

    def _shaped(self, phi, mesh):
        """(phi, rest vertices, rest normals) cached for the last few shapes."""
        phi = self._phi(phi)
        key = (mesh, phi.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) > 8:
                self._cache.clear()
            V = self.shape(phi, mesh=mesh)
            hit = (V, None)
            self._cache[key] = hit
        return phi, hit

    def _rest_normals_cached(self, phi, mesh):
        phi, (V, N) = self._shaped(phi, mesh)
        if N is None:
            m = self.mesh(mesh)
            N = vertex_normals(V, m.faces, incidence=m.incidence)
            self._cache[(mesh, phi.tobytes())] = (V, N)
        return N

    # ------------------------------------------------------------------ skeleton
    def _build_skeleton_template(self):
        B = self.n_bones
        dof_bone, dof_kind, dof_axis, dof_channel, dof_label, chans = [], [], [], [], [], []
        E = np.eye(3)
        for b, bn in enumerate(self.bone_names):
            first = len(chans)
            names = (["tx", "ty", "tz"] if b == 0 else []) + ["rx", "ry", "rz"]
            chans += [f"{bn}.{d}" for d in names]
            trans = [(i, d) for i, d in enumerate(names) if d[0] == "t"]
            rots = [(i, d) for i, d in enumerate(names) if d[0] == "r"][::-1]  # Rz·Ry·Rx
            for i, d in trans + rots:
                dof_bone.append(b)
                dof_kind.append(TRANS if d[0] == "t" else ROT)
                dof_axis.append(E["xyz".index(d[1])])
                dof_channel.append(first + i)
                dof_label.append(d)
        self._sk_template = dict(
            dof_bone=np.array(dof_bone), dof_kind=np.array(dof_kind), dof_axis=np.array(dof_axis),
            dof_channel=np.array(dof_channel), dof_label=dof_label, channel_names=chans)
        desc = np.zeros((B, B))
        for c in range(B):
            b = c
            while b >= 0:
                desc[b, c] = 1.0
                b = self.parents[b]
        self._desc = desc  # desc[b, c] = 1 if c is b or below b

    @property
    def channel_names(self) -> list[str]:
        """Names of the C pose channels, ``root.tx`` … ``b.rz``."""
        return list(self._sk_template["channel_names"])

    @property
    def n_channels(self) -> int:
        """Number of pose channels C."""
        return len(self._sk_template["channel_names"])

    def skeleton(self, phi=None) -> Skeleton:
        """The kinematic chain of the body with shape φ (joints J·M_φ, frames world-aligned at rest).

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).

        Returns
        -------
        skeleton : Skeleton
            B bones under their ASF names, C channels (:attr:`channel_names`); cached per φ.

        Examples
        --------
        >>> from motionfusion.body import load
        >>> sk = load().skeleton()
        >>> sk.names[:3], sk.channel_names[:4]
        (['root', 'lhipjoint', 'lfemur'], ['root.tx', 'root.ty', 'root.tz', 'root.rx'])
        """
        phi = self._phi(phi)
        key = ("skeleton", phi.tobytes())
        sk = self._cache.get(key)
        if sk is None:
            h = self.joints(phi)
            tails = self.bone_tails(phi)
            off = h - np.where(self.parents[:, None] >= 0, h[np.maximum(self.parents, 0)], 0.0)
            t = self._sk_template
            sk = Skeleton(
                names=list(self.bone_names), parents=self.parents.copy(), offsets=off,
                rest_rotations=rot.identity(self.n_bones), tips=tails - h, dof_bone=t["dof_bone"],
                dof_kind=t["dof_kind"], dof_axis=t["dof_axis"], dof_channel=t["dof_channel"],
                dof_label=t["dof_label"], channel_names=t["channel_names"],
                meta={"format": "motionfusion-body", "source": self.source, "rig_names": list(self.rig_bone_names)})
            self._cache[key] = sk
        return sk

    # ------------------------------------------------------------------ posing
    def bone_transforms(self, phi, channels):
        """Skinning transforms of the bones for N poses.

        Parameters
        ----------
        phi : array_like, shape (R,) or None
            Shape vector φ (None: the mean shape).
        channels : array_like, shape (C,) or (N, C)
            Pose channels.

        Returns
        -------
        R : ndarray, shape (N, B, 3, 3)
            Rotations of x ↦ R x + t, the skinning transform of each bone.
        t : ndarray, shape (N, B, 3)
            Translations.
        q : ndarray, shape (N, B, 4)
            World rotations of the bones.
        p : ndarray, shape (N, B, 3)
            Joint positions.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> R, t, q, p = body.bone_transforms(None, np.zeros(body.n_channels))
        >>> R.shape, t.shape, q.shape, p.shape
        ((1, 31, 3, 3), (1, 31, 3), (1, 31, 4), (1, 31, 3))
        """
        phi = self._phi(phi)
        sk = self.skeleton(phi)
        q, p = sk.forward_kinematics(np.atleast_2d(np.asarray(channels, dtype=float)))
        return self._transforms_from(phi, q, p)

    def _transforms_from(self, phi, q, p):
        R = rot.to_matrix(q)
        h = self.joints(phi)
        t = p - np.einsum("nbij,bj->nbi", R, h)
        return R, t, q, p

    def pose(self, phi=None, channels=None, *, mesh: str = "decimated", normals: bool = False) -> PosedBody:
        """Skin the shaped mesh with pose parameters χ = ``channels`` of :meth:`skeleton` (eq. 5.9).

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).
        channels : array_like, shape (C,) or (N, C), optional
            Pose channels (None: the standard pose).
        mesh : {"decimated", "full"}, optional
        normals : bool, optional
            Also skin the normals (default False).

        Returns
        -------
        posed : PosedBody
            With a leading N axis only when ``channels`` is 2-D.

        Raises
        ------
        ParameterError
            If ``channels`` does not have C columns or ``phi`` R entries.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> ch = np.zeros(body.n_channels)
        >>> ch[body.channel_names.index("root.tz")] = 0.1        # lift the body by 10 cm
        >>> posed = body.pose(None, ch)
        >>> posed.vertices.shape, round(float(posed.vertices[:, 2].min()), 3)
        ((6598, 3), 0.1)
        >>> body.pose(None, np.stack([ch, ch]), normals=True).normals.shape
        (2, 6598, 3)
        """
        ch = np.zeros(self.n_channels) if channels is None else np.asarray(channels, dtype=float)
        if ch.shape[-1] != self.n_channels:
            raise ParameterError(f"pose: expected {self.n_channels} channels, got {ch.shape[-1]}")
        R, t, q, p = self.bone_transforms(phi, ch)
        return self._skin(phi, mesh, R, t, q, p, normals, single=ch.ndim == 1)

    def pose_world(self, phi, bone_rotations, root_position, *, mesh: str = "decimated",
                   normals: bool = False) -> PosedBody:
        """Skin with given world bone rotations and root joint positions.

        A bone rotation is the bone's world orientation relative to the standard pose (the body's
        bone frames are world-aligned there); joint positions follow from the skeleton of φ:
        p_c = p_parent + R_parent (h_c − h_parent).

        Parameters
        ----------
        phi : array_like, shape (R,) or None
            Shape vector φ (None: the mean shape).
        bone_rotations : array_like, shape (B, 4) or (N, B, 4)
            World rotations of the bones.
        root_position : array_like, shape (3,) or (N, 3)
            Root joint positions (m).
        mesh : {"decimated", "full"}, optional
        normals : bool, optional
            Also skin the normals (default False).

        Returns
        -------
        posed : PosedBody
            With a leading N axis only when ``bone_rotations`` is 3-D.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> ch = np.zeros(body.n_channels); ch[body.channel_names.index("lfemur.ry")] = 0.5
        >>> a = body.pose(None, ch)
        >>> b = body.pose_world(None, a.bone_rotations, a.joint_positions[0])
        >>> bool(np.allclose(a.vertices, b.vertices))
        True
        """
        phi = self._phi(phi)
        q = np.asarray(bone_rotations, dtype=float)
        single = q.ndim == 2
        q = q[None] if single else q
        r0 = np.asarray(root_position, dtype=float).reshape(-1, 3)
        h = self.joints(phi)
        N, B = q.shape[0], self.n_bones
        Rm = rot.to_matrix(q)
        p = np.empty((N, B, 3))
        p[:, 0] = r0
        for b in range(1, B):
            a = self.parents[b]
            p[:, b] = p[:, a] + np.einsum("nij,j->ni", Rm[:, a], h[b] - h[a])
        t = p - np.einsum("nbij,bj->nbi", Rm, h)
        return self._skin(phi, mesh, Rm, t, q, p, normals, single=single)

    def channels_from_world(self, phi, bone_rotations, root_position) -> np.ndarray:
        """Channels of :meth:`skeleton` reproducing world bone rotations and a root position.

        A frame with any NaN rotation or root coordinate gives a row of NaN channels.

        Parameters
        ----------
        phi : array_like, shape (R,) or None
            Shape vector φ (None: the mean shape).
        bone_rotations : array_like, shape (B, 4) or (N, B, 4)
            World rotations of the bones.
        root_position : array_like, shape (3,) or (N, 3)
            Root joint positions (m).

        Returns
        -------
        channels : ndarray, shape (N, C)

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> ch = np.zeros(body.n_channels); ch[body.channel_names.index("lfemur.ry")] = 0.5
        >>> a = body.pose(None, ch)
        >>> back = body.channels_from_world(None, a.bone_rotations, a.joint_positions[0])
        >>> back.shape, bool(np.allclose(back[0], ch))
        ((1, 96), True)
        """
        phi = self._phi(phi)
        q = np.asarray(bone_rotations, dtype=float).reshape(-1, self.n_bones, 4)
        N = q.shape[0]
        ql = q.copy()
        ql[:, 1:] = rot.multiply(rot.conjugate(q[:, self.parents[1:]]), q[:, 1:])
        sk = self.skeleton(phi)
        r = np.broadcast_to(sk.offsets, (N, self.n_bones, 3)).copy()
        r[:, 0] = np.asarray(root_position, dtype=float).reshape(-1, 3)
        ok = np.all(np.isfinite(ql), axis=(1, 2)) & np.all(np.isfinite(r[:, 0]), axis=1)
        if ok.all():
            return sk.channels_from_local(ql, r)
        out = np.full((N, self.n_channels), np.nan)
        if ok.any():
            out[ok] = sk.channels_from_local(ql[ok], r[ok])
        return out

    def _skin(self, phi, mesh, R, t, q, p, normals, single):
        m = self.mesh(mesh)
        phi, (V, _) = self._shaped(phi, mesh)
        out = skin_vertices(V, m.skin_index, m.skin_weight, R, t)
        nrm = None
        if normals:
            nrm = skin_normals(self._rest_normals_cached(phi, mesh), m.skin_index, m.skin_weight, R)
        if single:
            return PosedBody(out[0], None if nrm is None else nrm[0], q[0], p[0])
        return PosedBody(out, nrm, q, p)

    # ------------------------------------------------------------------ derivatives
    def _frame(self, phi, channels, mesh):
        """The point of a linearization (None channels: the standard pose): the mesh, φ, its rest
        vertices (V,3), R (B,3,3), t, q, p, per DOF the world axis (D,3) and pivot (D,3), the skeleton."""
        ch = np.zeros(self.n_channels) if channels is None else np.asarray(channels, dtype=float).reshape(-1)
        m = self.mesh(mesh)
        phi, (V, _) = self._shaped(phi, mesh)
        R, t, q, p = self.bone_transforms(phi, ch)
        R, t, q, p = R[0], t[0], q[0], p[0]
        sk = self.skeleton(phi)
        D = sk.n_dofs
        axes = np.empty((D, 3))
        piv = np.empty((D, 3))
        for b in range(self.n_bones):
            qc = rot.identity() if self.parents[b] < 0 else q[self.parents[b]]
            qc = rot.multiply(qc, sk.rest_rotations[b])
            for k in sk.bone_dofs(b):
                axes[k] = rot.rotate(qc, sk.dof_axis[k])
                piv[k] = p[b]
                if sk.dof_kind[k] == ROT:
                    qc = rot.multiply(qc, rot.from_axis_angle(sk.dof_axis[k], ch[sk.dof_channel[k]]))
        return m, phi, V, R, t, q, p, axes, piv, sk

    def jacobian_pose(self, phi=None, channels=None, *, mesh: str = "decimated", normals: bool = True):
        """Derivatives of the posed vertices (and normals) by the pose channels at one pose (eq. 5.13–5.15).

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).
        channels : array_like, shape (C,), optional
            Pose channels (None: the standard pose).
        mesh : {"decimated", "full"}, optional
        normals : bool, optional
            Also the derivative of the normals (default True).

        Returns
        -------
        dV : ndarray, shape (V, 3, C)
            ∂vertices/∂χ; column c belongs to ``channel_names[c]``.
        dN : ndarray, shape (V, 3, C), or None
            ∂normals/∂χ (None without ``normals``).

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> dV, _ = body.jacobian_pose(None, None, normals=False)
        >>> c = body.channel_names.index("root.tx")
        >>> dV.shape, bool(np.allclose(dV[:, :, c], [1.0, 0.0, 0.0]))   # translating x moves every vertex along x
        ((6598, 3, 96), True)
        """
        m, phi, V, R, t, q, p, axes, piv, sk = self._frame(phi, channels, mesh)
        W = m.dense_weights(self.n_bones)  # (P,B)
        Dk = self._desc[sk.dof_bone]  # (D,B) bones moved by each DOF
        U = np.einsum("bij,pj->pbi", R, V) + t[None]  # (P,B,3) vertex under each bone
        s = W @ Dk.T  # (P,D)
        Y = np.stack([(W * U[:, :, i]) @ Dk.T for i in range(3)], axis=-1)  # (P,D,3)
        isrot = (sk.dof_kind == ROT)[None, :, None]
        dV = np.where(isrot, np.cross(axes[None], Y - s[:, :, None] * piv[None]), s[:, :, None] * axes[None])
        out_v = np.zeros((m.n_vertices, 3, self.n_channels))
        out_v[:, :, sk.dof_channel] = np.transpose(dV, (0, 2, 1))
        if not normals:
            return out_v, None
        n0 = self._rest_normals_cached(phi, mesh)
        Un = np.einsum("bij,pj->pbi", R, n0)  # (P,B,3)
        u = np.einsum("pb,pbi->pi", W, Un)
        Yn = np.stack([(W * Un[:, :, i]) @ Dk.T for i in range(3)], axis=-1)
        du = np.where(isrot, np.cross(axes[None], Yn), 0.0)  # (P,D,3)
        out_n = np.zeros_like(out_v)
        out_n[:, :, sk.dof_channel] = _normalized_derivative(u, np.transpose(du, (0, 2, 1)))[1]
        return out_v, out_n

    def jacobian_shape(self, phi=None, channels=None, *, mesh: str = "decimated", normals: bool = True):
        """Derivatives of the posed vertices (and normals) by the shape vector at one pose.

        Exact for this model: Σ_b w_pb R_b Φ(p) (eq. 5.11) plus the term from the joints moving
        with φ.

        Parameters
        ----------
        phi : array_like, shape (R,), optional
            Shape vector φ (None: the mean shape).
        channels : array_like, shape (C,), optional
            Pose channels (None: the standard pose).
        mesh : {"decimated", "full"}, optional
        normals : bool, optional
            Also the derivative of the normals (default True).

        Returns
        -------
        dV : ndarray, shape (V, 3, R)
            ∂vertices/∂φ.
        dN : ndarray, shape (V, 3, R), or None
            ∂normals/∂φ (None without ``normals``).

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> dV, _ = body.jacobian_shape(None, None, normals=False)  # at the standard pose: Φ
        >>> dV.shape, bool(np.allclose(dV, body.decimated.basis))
        ((6598, 3, 13), True)
        """
        m, phi, V, R, t, q, p, axes, piv, sk = self._frame(phi, channels, mesh)
        B = self.n_bones
        W = m.dense_weights(B)
        dh = self._hphi[:B]  # (B,3,R)
        dp = np.empty_like(dh)
        dp[0] = dh[0]
        for b in range(1, B):
            a = self.parents[b]
            dp[b] = dp[a] + R[a] @ (dh[b] - dh[a])
        G = dp - np.einsum("bij,bjr->bir", R, dh)  # (B,3,R)
        M = np.einsum("pb,bij->pij", W, R)  # blended rotation per vertex
        dV = np.einsum("pij,pjr->pir", M, m.basis) + np.einsum("pb,bir->pir", W, G)
        if not normals:
            return dV, None
        f = m.faces
        e1 = V[f[:, 1]] - V[f[:, 0]]
        e2 = V[f[:, 2]] - V[f[:, 0]]
        de1 = m.basis[f[:, 1]] - m.basis[f[:, 0]]  # (F,3,R)
        de2 = m.basis[f[:, 2]] - m.basis[f[:, 0]]
        mv = m.incidence @ np.cross(e1, e2)
        dfn = np.cross(de1, e2[:, :, None], axisa=1, axisb=1, axisc=1) + np.cross(e1[:, :, None], de2, axisa=1,
                                                                                   axisb=1, axisc=1)
        dm = (m.incidence @ dfn.reshape(f.shape[0], -1)).reshape(m.n_vertices, 3, -1)
        n0, dn0 = _normalized_derivative(mv, dm)
        _, dN = _normalized_derivative(np.einsum("pij,pj->pi", M, n0), np.einsum("pij,pjr->pir", M, dn0))
        return dV, dN


def _normalized_derivative(u, du):
    """u/|u| (P, 3) and its derivative (P, 3, K), given the derivative du (P, 3, K) of u (P, 3)."""
    un = np.linalg.norm(u, axis=1)
    n = u / un[:, None]
    return n, (du - n[:, :, None] * np.einsum("pir,pi->pr", du, n)[:, None, :]) / un[:, None, None]


def load(path=None, *, n_shape: int = 13) -> BodyModel:
    """Load the body model; the same as :meth:`BodyModel.load`.

    Parameters
    ----------
    path : str or os.PathLike, optional
        The ``.npz`` file (default: the bundled model).
    n_shape : int, optional
        Number R of shape components used (default 13).

    Returns
    -------
    body : BodyModel

    Examples
    --------
    >>> from motionfusion.body import load
    >>> load().decimated.n_vertices
    6598
    """
    return BodyModel.load(path, n_shape=n_shape)
