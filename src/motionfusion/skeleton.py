"""Kinematic chains (thesis §2.1.2, eq. 2.1–2.7).

A skeleton is a tree of bones ``b = 0 … B-1`` with bone 0 the root, stored parents first.
Each bone ``b`` hangs from its parent by a joint transformation (eq. 2.1)

    T_b(χ) = (q_b, r_b) · T_{b,1}(χ_1) · T_{b,2}(χ_2) · …                     (†)

where ``(q_b, r_b)`` are the constant *joint properties* (``rest_rotations``, ``offsets``) and
each factor is one degree of freedom (DOF), applied in *product order*:

* a revolving joint  T^rev(χ) = (q(χ, a), 0)   — eq. 2.4
* a prismatic joint  T^pri(χ) = (1, χ·a)      — eq. 2.5

with ``a`` the DOF's axis in the bone's frame. Joints with several axes are consecutive
revolving joints, as in the thesis. The concatenation rule is eq. 2.2,
``(q1, r1)·(q2, r2) = (q1∘q2, q1[r2] + r1)``, so the global transformation of bone ``b`` is the
product of (†) along the path from the root (eq. 2.7); the root's parent is the world frame.

Per bone we also keep a ``tip``: the bone's end point in its own frame (ASF ``direction ×
length``, BVH ``End Site``). Children of an ASF bone start at its tip; for BVH each child has
its own offset.

Channels
--------
The pose parameters χ (eq. 2.6) are the *channels* of a :class:`~motionfusion.motion.Motion`:
one float per DOF, radians for revolving and metres for prismatic joints. DOF ``k`` reads
channel ``dof_channel[k]`` — readers use this to keep a file's channel order.

Forward kinematics of all bones for all frames runs in one numba kernel
(:func:`forward_kinematics`; the kernel is in the private ``_skeleton_kernels`` module and takes
the chain's arrays as a NamedTuple); the plain-Python twin lives in ``tests/test_skeleton.py``.

Shapes: N frames, B bones, C channels, D DOFs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import rotations as rot
from ._skeleton_kernels import ChainArrays, fk_kernel
from .errors import ParameterError, UnknownNameError

ROT, TRANS = 0, 1


@dataclass
class Skeleton:
    """A kinematic chain K = (B, J, b₀) with its joint properties.

    Parameters
    ----------
    names : list of str
        Bone names, parents before children, root first.
    parents : (B,) int
        Parent index of each bone, ``-1`` for the root.
    offsets : (B, 3) float
        r_b, the joint position in the parent's frame (metres).
    rest_rotations : (B, 4) float
        q_b, constant rotational offset of each joint (w, x, y, z).
    tips : (B, 3) float
        End point of each bone in its own frame (metres); zeros where undefined.
    dof_bone, dof_kind, dof_axis, dof_channel, dof_label
        One entry per DOF, grouped by bone in bone order, within a bone in product order:
        owning bone, ``ROT`` (0) or ``TRANS`` (1), unit axis in the bone frame, channel index,
        and a label such as ``"rx"`` / ``"ty"`` naming the cardinal axis the DOF was read as.
    channel_names : list of str
        Name of each channel, e.g. ``"lfemur.rx"``.
    meta : dict
        Provenance, e.g. ``{"source": "HDM_bd.asf", "format": "asf", ...}``.

    Raises
    ------
    ParameterError
        For duplicate names, bones not ordered parents first, DOFs not grouped by bone, or a
        DOF reading a channel outside ``channel_names``.

    Examples
    --------
    A root that slides along x and a child bone 1 m above it that turns about z:

    >>> import numpy as np
    >>> from motionfusion.skeleton import ROT, TRANS, Skeleton
    >>> sk = Skeleton(names=["root", "arm"], parents=[-1, 0], offsets=[[0, 0, 0], [0, 0, 1.0]],
    ...               rest_rotations=[[1.0, 0, 0, 0]] * 2, tips=[[0, 0, 0], [1.0, 0, 0]],
    ...               dof_bone=[0, 1], dof_kind=[TRANS, ROT], dof_axis=[[1.0, 0, 0], [0, 0, 1.0]],
    ...               dof_channel=[0, 1], dof_label=["tx", "rz"], channel_names=["root.tx", "arm.rz"])
    >>> q, p = sk.forward_kinematics([[0.5, np.pi / 2]])
    >>> np.round(sk.tip_positions(q, p)[0, 1], 6).tolist()
    [0.5, 1.0, 1.0]
    """

    names: list
    parents: np.ndarray
    offsets: np.ndarray
    rest_rotations: np.ndarray
    tips: np.ndarray
    dof_bone: np.ndarray
    dof_kind: np.ndarray
    dof_axis: np.ndarray
    dof_channel: np.ndarray
    dof_label: list
    channel_names: list
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.names = [str(n) for n in self.names]
        B = len(self.names)
        self.parents = np.asarray(self.parents, dtype=np.int64).reshape(B)
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(B, 3)
        self.rest_rotations = rot.normalize(np.asarray(self.rest_rotations, dtype=float).reshape(B, 4))
        self.tips = np.asarray(self.tips, dtype=float).reshape(B, 3)
        self.dof_bone = np.asarray(self.dof_bone, dtype=np.int64).reshape(-1)
        D = self.dof_bone.size
        self.dof_kind = np.asarray(self.dof_kind, dtype=np.int64).reshape(D)
        ax = np.asarray(self.dof_axis, dtype=float).reshape(D, 3)
        self.dof_axis = ax / np.linalg.norm(ax, axis=1, keepdims=True) if D else ax
        self.dof_channel = np.asarray(self.dof_channel, dtype=np.int64).reshape(D)
        self.dof_label = [str(x) for x in self.dof_label]
        self.channel_names = [str(c) for c in self.channel_names]
        if len(set(self.names)) != B:
            raise ParameterError("Skeleton: bone names must be unique")
        if B == 0 or self.parents[0] != -1 or np.any(self.parents[1:] < 0) or np.any(
            self.parents[1:] >= np.arange(1, B)
        ):
            raise ParameterError("Skeleton: bones must be ordered parents first, with the root (parent -1) at index 0")
        if D and np.any(np.diff(self.dof_bone) < 0):
            raise ParameterError("Skeleton: DOFs must be grouped by bone in bone order")
        if D and (self.dof_channel.min() < 0 or self.dof_channel.max() >= len(self.channel_names)):
            raise ParameterError("Skeleton: a DOF reads a channel index outside channel_names")
        self.dof_ptr = np.searchsorted(self.dof_bone, np.arange(B + 1)).astype(np.int64)

    # ------------------------------------------------------------------ basic facts
    @property
    def n_bones(self) -> int:
        """Number of bones B."""
        return len(self.names)

    @property
    def n_channels(self) -> int:
        """Number of channels C."""
        return len(self.channel_names)

    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom D."""
        return int(self.dof_bone.size)

    def index(self, name: str) -> int:
        """Index of the bone called ``name``.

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
            (a ``KeyError``) naming the bones, if there is none of that name.

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> sk.index("lfemur"), sk.names[0]
        (4, 'root')
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(f"no bone {name!r} in skeleton (bones: {', '.join(self.names)})") from None

    def children(self, b: int) -> list[int]:
        """Indices of the bones whose parent is bone ``b``.

        Parameters
        ----------
        b : int
            Bone index.

        Returns
        -------
        children : list of int

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> [sk.names[c] for c in sk.children(0)]
        ['lhipjoint', 'rhipjoint', 'lowerback']
        """
        return [int(i) for i in np.nonzero(self.parents == b)[0]]

    def bone_dofs(self, b: int) -> range:
        """The DOF indices of bone ``b``, in product order.

        Parameters
        ----------
        b : int
            Bone index.

        Returns
        -------
        dofs : range
        """
        return range(int(self.dof_ptr[b]), int(self.dof_ptr[b + 1]))

    def zero_pose(self, n_frames: int = 1) -> np.ndarray:
        """Channels of the rest pose (all DOFs zero).

        Parameters
        ----------
        n_frames : int, optional
            Number of frames N (default 1).

        Returns
        -------
        channels : ndarray, shape (N, C)
        """
        return np.zeros((n_frames, self.n_channels))

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, channels) -> tuple[np.ndarray, np.ndarray]:
        """Global orientation and position of every bone frame for every frame (eq. 2.7).

        Parameters
        ----------
        channels : array_like, shape (N, C) or (C,)
            Pose parameters χ per frame (NaN propagates to the affected bones).

        Returns
        -------
        q : ndarray, shape (N, B, 4)
            Bone frame → world, (w, x, y, z).
        p : ndarray, shape (N, B, 3)
            Position of each bone's joint (the bone frame's origin), metres.

        Raises
        ------
        ParameterError
            If ``channels`` does not have C columns.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> q, p = sk.forward_kinematics(sk.zero_pose(2))
        >>> q.shape, p.shape, np.round(p[0, sk.index("lfemur")], 3).tolist()
        ((2, 31, 4), (2, 31, 3), [0.033, 0.073, -0.101])
        """
        ch = np.ascontiguousarray(np.atleast_2d(np.asarray(channels, dtype=float)))
        if ch.shape[1] != self.n_channels:
            raise ParameterError(f"forward_kinematics: expected {self.n_channels} channels per frame, got {ch.shape[1]}")
        return fk_kernel(ch, ChainArrays(self.parents, self.offsets, self.rest_rotations, self.dof_ptr,
                                         self.dof_kind, self.dof_axis, self.dof_channel))

    def tip_positions(self, q, p) -> np.ndarray:
        """World positions of the bone tips from the output of :meth:`forward_kinematics`.

        Parameters
        ----------
        q : array_like, shape (N, B, 4)
            Bone orientations.
        p : array_like, shape (N, B, 3)
            Joint positions.

        Returns
        -------
        tips : ndarray, shape (N, B, 3)

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> tips = sk.tip_positions(*sk.forward_kinematics(sk.zero_pose()))
        >>> np.round(tips[0, sk.index("lfemur")], 3).tolist()   # the knee
        [0.033, 0.215, -0.49]
        """
        return p + rot.rotate(q, self.tips)

    def local_transforms(self, channels) -> tuple[np.ndarray, np.ndarray]:
        """Joint transformations T_b(χ) = (q, r) in the parent's frame.

        Parameters
        ----------
        channels : array_like, shape (N, C) or (C,)
            Pose parameters.

        Returns
        -------
        q : ndarray, shape (N, B, 4)
            Joint rotations.
        r : ndarray, shape (N, B, 3)
            Joint translations (m).
        """
        ch = np.atleast_2d(np.asarray(channels, dtype=float))
        N = ch.shape[0]
        q = np.broadcast_to(self.rest_rotations, (N, self.n_bones, 4)).copy()
        r = np.broadcast_to(self.offsets, (N, self.n_bones, 3)).copy()
        for k in range(self.n_dofs):
            b = self.dof_bone[k]
            x = ch[:, self.dof_channel[k]]
            a = self.dof_axis[k]
            if self.dof_kind[k] == ROT:
                q[:, b] = rot.multiply(q[:, b], rot.from_axis_angle(a, x))
            else:
                r[:, b] = r[:, b] + rot.rotate(q[:, b], x[:, None] * a)
        return q, r

    def channels_from_local(self, q_local, r_local=None) -> np.ndarray:
        """Pose parameters that reproduce given joint rotations (and root translation).

        Inverse of :meth:`local_transforms` for the usual joint types: revolving DOFs of one
        bone about mutually orthogonal axes (any subset of three, any order), and prismatic
        DOFs that precede the revolving ones in product order (a root translation).

        A rotation that the bone's DOFs cannot express (e.g. a twist of a 1-DOF knee) is
        projected: 1 DOF by swing–twist (the twist about the axis), 2 DOFs by an Euler
        decomposition that drops the missing axis.

        Parameters
        ----------
        q_local : array_like, shape (N, B, 4)
            Joint rotations in the parent frames.
        r_local : array_like, shape (N, B, 3), optional
            Joint translations; needed for bones with prismatic DOFs.

        Returns
        -------
        channels : ndarray, shape (N, C)
            NaN rows for frames with a NaN input.

        Raises
        ------
        ParameterError
            If a bone has prismatic DOFs and ``r_local`` is None.
        NotImplementedError
            For DOF layouts outside the ones above.

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> ch = sk.zero_pose(); c = sk.channel_names.index("lfemur.rx"); ch[0, c] = 0.3
        >>> q, r = sk.local_transforms(ch)
        >>> round(float(sk.channels_from_local(q, r)[0, c]), 6)
        0.3
        """
        q_local = np.asarray(q_local, dtype=float)
        N = q_local.shape[0]
        ok = np.all(np.isfinite(q_local.reshape(N, -1)), axis=1)
        if r_local is not None:
            ok &= np.all(np.isfinite(np.asarray(r_local, dtype=float).reshape(N, -1)), axis=1)
        if not ok.all():  # frames without a pose stay NaN
            out = np.full((N, self.n_channels), np.nan)
            if ok.any():
                out[ok] = self.channels_from_local(q_local[ok], None if r_local is None else np.asarray(r_local)[ok])
            return out
        out = np.zeros((N, self.n_channels))
        for b in range(self.n_bones):
            self._bone_channels(b, q_local[:, b], None if r_local is None else np.asarray(r_local)[:, b], out)
        return out

    def _bone_channels(self, b: int, q_b, r_b, out) -> None:
        """Channels of bone ``b``'s DOFs (written into ``out`` (N, C)) for its local rotation
        ``q_b`` (N, 4) and translation ``r_b`` (N, 3) or None; see :meth:`channels_from_local`."""
        ks = list(self.bone_dofs(b))
        if not ks:
            return
        rk = [k for k in ks if self.dof_kind[k] == ROT]
        tk = [k for k in ks if self.dof_kind[k] == TRANS]
        if tk and rk and max(ks.index(k) for k in tk) > min(ks.index(k) for k in rk):
            raise NotImplementedError(f"bone {self.names[b]}: prismatic DOF after a revolving one")
        if tk:
            if r_b is None:
                raise ParameterError(f"bone {self.names[b]} has prismatic DOFs: r_local is required")
            # translations act in the frame rotated by q_b only
            d = rot.rotate(rot.conjugate(self.rest_rotations[b]), np.asarray(r_b) - self.offsets[b])
            A = self.dof_axis[tk]
            sol = np.linalg.lstsq(A.T, d.T, rcond=None)[0]  # (len(tk), N)
            for i, k in enumerate(tk):
                out[:, self.dof_channel[k]] = sol[i]
        if rk:
            m = rot.multiply(rot.conjugate(self.rest_rotations[b]), q_b)
            angles = _decompose(m, self.dof_axis[rk], [self.dof_label[k] for k in rk], self.names[b])
            for i, k in enumerate(rk):
                out[:, self.dof_channel[k]] = angles[:, i]

    def _bone_rotation(self, b: int, channels) -> np.ndarray:
        """Local rotation (N, 4) of bone ``b`` alone for channels (N, C): q_b · Π revolving DOFs."""
        ch = np.atleast_2d(channels)
        q = np.broadcast_to(self.rest_rotations[b], (ch.shape[0], 4)).copy()
        for k in self.bone_dofs(b):
            if self.dof_kind[k] == ROT:
                q = rot.multiply(q, rot.from_axis_angle(self.dof_axis[k], ch[:, self.dof_channel[k]]))
        return q

    # ------------------------------------------------------------------ editing
    def transformed(self, q=None, scale: float = 1.0) -> "Skeleton":
        """The same chain expressed in a rotated (``q``, world_new ← world_old) and scaled frame.

        Every joint T is replaced by R·T·R⁻¹ with lengths scaled: axes and offsets are rotated,
        rest rotations conjugated. Forward kinematics of the result equals ``q[p]·scale`` of the
        original for the same angles and for translations already given in the new unit.

        Parameters
        ----------
        q : array_like, shape (4,), optional
            Rotation world_new ← world_old (default identity).
        scale : float, optional
            Length factor.

        Returns
        -------
        skeleton : Skeleton

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion import rotations as rot
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> big = sk.transformed(rot.from_axis_angle([0, 0, 1], np.pi / 2), scale=2.0)
        >>> i = sk.index("lfemur")
        >>> np.round(big.forward_kinematics(big.zero_pose())[1][0, i], 3).tolist()
        [-0.146, 0.066, -0.202]
        """
        q = rot.identity() if q is None else rot.normalize(q)
        qc = rot.conjugate(q)
        return Skeleton(
            names=list(self.names),
            parents=self.parents.copy(),
            offsets=rot.rotate(q, self.offsets) * scale,
            rest_rotations=rot.multiply(rot.multiply(q, self.rest_rotations), qc),
            tips=rot.rotate(q, self.tips) * scale,
            dof_bone=self.dof_bone.copy(),
            dof_kind=self.dof_kind.copy(),
            dof_axis=rot.rotate(q, self.dof_axis) if self.n_dofs else self.dof_axis.copy(),
            dof_channel=self.dof_channel.copy(),
            dof_label=list(self.dof_label),
            channel_names=list(self.channel_names),
            meta=dict(self.meta),
        )

    def bone_length(self, b) -> float:
        """Length of a bone's tip vector in metres.

        Parameters
        ----------
        b : int or str
            Bone index or name.

        Returns
        -------
        length : float

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> round(read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz")).bone_length("lfemur"), 3)
        0.414
        """
        return float(np.linalg.norm(self.tips[self.index(b) if isinstance(b, str) else b]))


def _decompose(m, axes, labels, bone_name) -> np.ndarray:
    """Angles θ_i with Π q(θ_i, a_i) ≈ m for orthogonal axes ``a_i`` (product order)."""
    n_ax = len(axes)
    if n_ax == 1:
        a = axes[0]
        ang = 2.0 * np.arctan2(m[:, 1:] @ a, m[:, 0])  # (-2π, 2π]: q and -q are one rotation
        return ((ang + np.pi) % (2 * np.pi) - np.pi)[:, None]
    G = axes @ axes.T
    if not np.allclose(G, np.eye(n_ax), atol=1e-9):
        raise NotImplementedError(f"bone {bone_name}: revolving axes are not mutually orthogonal")
    letters = [lab[-1].upper() if lab and lab[-1].lower() in "xyz" else None for lab in labels]
    if None in letters or len(set(letters)) != n_ax:
        letters = list("XYZ"[:n_ax])
    # basis Bm with Bm @ e_letter = axis of that letter; complete a right-handed frame
    cols = {}
    for L, a in zip(letters, axes):
        cols[L] = a
    missing = [L for L in "XYZ" if L not in cols]
    if missing:
        L = missing[0]
        nxt = {"X": ("Y", "Z"), "Y": ("Z", "X"), "Z": ("X", "Y")}[L]
        cols[L] = np.cross(cols[nxt[0]], cols[nxt[1]])
    Bm = np.stack([cols["X"], cols["Y"], cols["Z"]], axis=1)
    if np.linalg.det(Bm) < 0:
        raise NotImplementedError(f"bone {bone_name}: axes form a left-handed set")
    qB = rot.from_matrix(Bm)
    mm = rot.multiply(rot.multiply(rot.conjugate(qB), m), qB)
    if missing:
        # the missing axis goes in the middle: Tait–Bryan angles put the middle angle in
        # [-π/2, π/2], so the solution with the missing angle = 0 is the one returned
        ang = rot.to_euler(letters[0] + missing[0] + letters[1], mm)
        return ang[:, [0, 2]]
    return rot.to_euler("".join(letters), mm)


def forward_kinematics(skeleton: Skeleton, channels):
    """Function form of :meth:`Skeleton.forward_kinematics`.

    Parameters
    ----------
    skeleton : Skeleton
        The chain.
    channels : array_like, shape (N, C)
        Pose parameters.

    Returns
    -------
    q : ndarray, shape (N, B, 4)
    p : ndarray, shape (N, B, 3)
    """
    return skeleton.forward_kinematics(channels)
