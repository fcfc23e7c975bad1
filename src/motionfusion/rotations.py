"""Unit quaternions, scalar first — the one place rotation conventions live.

Convention (thesis §2.1.2, and ``CONVENTIONS.md``)
--------------------------------------------------
* A quaternion is a ``(..., 4)`` float array ``(w, x, y, z)``, unit norm.
* ``rotate(q, v)`` is the thesis's q[v]: the active rotation of vector ``v``.
  If ``q`` is named ``q_a_b`` it maps coordinates in frame *b* to frame *a*.
* ``multiply(q1, q2)`` is q₁∘q₂ and applies q₂ first:
  ``rotate(multiply(q1, q2), v) == rotate(q1, rotate(q2, v))``.
* ``conjugate(q)`` is q̄, the inverse of a unit quaternion.
* Axis–angle vectors (rotation vectors) are ``axis * angle`` in radians.
* Matrices are ``(..., 3, 3)`` with ``R @ v == rotate(q, v)``.
* scipy's :class:`~scipy.spatial.transform.Rotation` stores (x, y, z, w);
  :func:`to_scipy` / :func:`from_scipy` are the only crossings.

Shapes are written ``(..., 4)`` for any leading axes, ``(N, ..., 4)`` where axis 0 is
time (N samples).

All functions broadcast over leading axes and never modify their inputs.
NaN propagates: a NaN quaternion gives NaN results, it is never replaced.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "identity", "normalize", "multiply", "conjugate", "inverse", "rotate",
    "from_axis_angle", "to_axis_angle", "from_rotvec", "to_rotvec",
    "from_matrix", "to_matrix", "from_euler", "to_euler", "to_scipy", "from_scipy",
    "slerp", "angle_between", "angle", "positive_w", "exp", "log",
    "from_two_vectors", "canonicalize_sequence",
]


def identity(shape=()) -> np.ndarray:
    """Identity quaternions of the given leading shape.

    Parameters
    ----------
    shape : int or tuple of int, optional
        Leading shape; ``()`` (default) gives one quaternion.

    Returns
    -------
    q : ndarray, shape (*shape, 4)
        ``(1, 0, 0, 0)`` everywhere.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.identity().tolist()
    [1.0, 0.0, 0.0, 0.0]
    >>> R.identity((2, 3)).shape
    (2, 3, 4)
    """
    q = np.zeros(tuple(np.atleast_1d(shape)) + (4,) if shape != () else (4,))
    q[..., 0] = 1.0
    return q


def normalize(q) -> np.ndarray:
    """Scale quaternions to unit norm.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions of any norm.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions; a zero quaternion becomes NaN.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.normalize([2.0, 0.0, 0.0, 0.0]).tolist()
    [1.0, 0.0, 0.0, 0.0]
    >>> import numpy as np
    >>> bool(np.isnan(R.normalize([0.0, 0.0, 0.0, 0.0])).all())
    True
    """
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = q / n
    return np.where(n > 0, out, np.nan)


def multiply(q1, q2) -> np.ndarray:
    """Hamilton product q₁∘q₂, which applies q₂ first.

    Parameters
    ----------
    q1, q2 : array_like, shape (..., 4)
        Quaternions; leading axes broadcast.

    Returns
    -------
    q : ndarray, shape (..., 4)
        ``q1 ∘ q2``: ``rotate(q, v) == rotate(q1, rotate(q2, v))``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> qz = R.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> np.round(R.multiply(qz, qz), 6).tolist()  # two quarter turns about z
    [0.0, 0.0, 0.0, 1.0]
    """
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """Conjugate q̄ = (w, −x, −y, −z), the inverse of a unit quaternion.

    ``inverse`` is the same function.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions.

    Returns
    -------
    q_bar : ndarray, shape (..., 4)
        A new array; the input is not modified.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.conjugate([0.5, 0.5, 0.5, 0.5]).tolist()
    [0.5, -0.5, -0.5, -0.5]
    """
    q = np.array(q, dtype=float, copy=True)
    q[..., 1:] *= -1.0
    return q


inverse = conjugate


def rotate(q, v) -> np.ndarray:
    """Rotate vectors by unit quaternions: the thesis's q[v].

    Uses v' = v + 2w(u×v) + 2u×(u×v) with u the vector part (no matrix built).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions; ``q_a_b`` maps frame-b coordinates to frame a.
    v : array_like, shape (..., 3)
        Vectors; leading axes broadcast against ``q``'s.

    Returns
    -------
    v_rot : ndarray, shape (..., 3)
        The rotated vectors.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> q = R.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> np.round(R.rotate(q, [1.0, 0.0, 0.0]), 6).tolist()
    [0.0, 1.0, 0.0]
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def from_axis_angle(axis, angle) -> np.ndarray:
    """Quaternion q(φ, a) of a rotation by an angle about an axis.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Rotation axes, normalized here (a zero axis gives NaN).
    angle : array_like, shape (...)
        Angles in radians, right-hand rule.

    Returns
    -------
    q : ndarray, shape (..., 4)
        ``(cos φ/2, sin φ/2 · a)``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> np.round(R.from_axis_angle([0, 0, 2], np.pi), 6).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = axis / n
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * a], axis=-1)


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """Axis and angle of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (q and −q give the same result).

    Returns
    -------
    axis : ndarray, shape (..., 3)
        Unit axes; ``(1, 0, 0)`` for the identity.
    angle : ndarray, shape (...)
        Angles in [0, π] radians.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> axis, ang = R.to_axis_angle(R.from_axis_angle([0, 1, 0], 0.5))
    >>> np.round(axis, 6).tolist(), round(float(ang), 6)
    ([0.0, 1.0, 0.0], 0.5)
    """
    q = positive_w(q)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = q[..., 1:] / s[..., None]
    small = ~(s > 1e-12)
    axis = np.where(small[..., None] & ~np.isnan(s)[..., None], [1.0, 0.0, 0.0], axis)
    return axis, angle


def from_rotvec(rv) -> np.ndarray:
    """Quaternions from rotation vectors ``axis * angle``; exact near zero.

    ``exp`` is the same function.

    Parameters
    ----------
    rv : array_like, shape (..., 3)
        Rotation vectors in radians.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions with w ≥ 0 for angles up to π.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> np.round(R.from_rotvec([np.pi, 0.0, 0.0]), 6).tolist()
    [0.0, 1.0, 0.0, 0.0]
    >>> R.from_rotvec([0.0, 0.0, 0.0]).tolist()
    [1.0, 0.0, 0.0, 0.0]
    """
    rv = np.asarray(rv, dtype=float)
    theta = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * theta
    # sin(θ/2)/θ with its Taylor series near 0
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(theta > 1e-8, np.sin(half) / theta, 0.5 - theta**2 / 48.0)
    return np.concatenate([np.cos(half), k * rv], axis=-1)


exp = from_rotvec


def to_rotvec(q) -> np.ndarray:
    """Rotation vectors (axis · angle, angle in [0, π]) of unit quaternions.

    ``log`` is the same function.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (q and −q give the same result).

    Returns
    -------
    rv : ndarray, shape (..., 3)
        Rotation vectors in radians.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> np.round(R.to_rotvec(R.from_rotvec([0.1, -0.2, 0.3])), 6).tolist()
    [0.1, -0.2, 0.3]
    """
    q = positive_w(q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / s, 2.0 / np.where(q[..., :1] == 0, 1.0, q[..., :1]))
    return k * q[..., 1:]


log = to_rotvec


def to_matrix(q) -> np.ndarray:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
        Matrices with ``R @ v == rotate(q, v)``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> m = R.to_matrix(R.from_axis_angle([0, 0, 1], np.pi / 2))
    >>> np.round(m @ [1.0, 0.0, 0.0], 6).tolist()
    [0.0, 1.0, 0.0]
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def to_scipy(q) -> Rotation:
    """scipy :class:`~scipy.spatial.transform.Rotation` from (w, x, y, z) quaternions.

    Parameters
    ----------
    q : array_like, shape (4,) or (..., 4)
        Quaternions; leading axes are flattened to one.

    Returns
    -------
    r : scipy.spatial.transform.Rotation
        A single rotation for ``(4,)``, else a stack of ``prod(...)``.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.to_scipy([0.0, 1.0, 0.0, 0.0]).as_quat().tolist()  # scipy's (x, y, z, w)
    [1.0, 0.0, 0.0, 0.0]
    """
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]] if q.ndim > 1 else q[[1, 2, 3, 0]])


def from_scipy(r: Rotation) -> np.ndarray:
    """(w, x, y, z) quaternions from a scipy ``Rotation``.

    Parameters
    ----------
    r : scipy.spatial.transform.Rotation
        One rotation or a stack of N.

    Returns
    -------
    q : ndarray, shape (4,) or (N, 4)
        Scalar-first quaternions.

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> from motionfusion import rotations as R
    >>> R.from_scipy(Rotation.from_quat([1.0, 0.0, 0.0, 0.0])).tolist()
    [0.0, 1.0, 0.0, 0.0]
    """
    xyzw = r.as_quat()
    return xyzw[..., [3, 0, 1, 2]]


def from_matrix(R) -> np.ndarray:
    """Quaternions with w ≥ 0 from rotation matrices.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions, w ≥ 0.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> R.from_matrix(np.eye(3)).tolist()
    [1.0, 0.0, 0.0, 0.0]
    >>> R.from_matrix(np.tile(np.eye(3), (2, 1, 1))).shape
    (2, 4)
    """
    R = np.asarray(R, dtype=float)
    lead = R.shape[:-2]
    q = from_scipy(Rotation.from_matrix(R.reshape(-1, 3, 3)))
    return positive_w(q.reshape(lead + (4,)))


def from_euler(seq: str, angles) -> np.ndarray:
    """Quaternions from Euler angles, with scipy's ``seq`` semantics.

    Uppercase ``seq`` is intrinsic: ``from_euler('ZYX', (a, b, c))`` is
    Rz(a)∘Ry(b)∘Rx(c) — the vector is rotated about X first.

    Parameters
    ----------
    seq : str
        Axis sequence such as ``'ZYX'`` (intrinsic) or ``'xyz'`` (extrinsic).
    angles : array_like, shape (..., len(seq))
        Angles in radians.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> q = R.from_euler("ZYX", [np.pi / 2, 0.0, 0.0])
    >>> np.round(q, 6).tolist() == np.round(R.from_axis_angle([0, 0, 1], np.pi / 2), 6).tolist()
    True
    """
    angles = np.asarray(angles, dtype=float)
    lead = angles.shape[:-1]
    q = from_scipy(Rotation.from_euler(seq, angles.reshape(-1, len(seq))))
    return q.reshape(lead + (4,))


def to_euler(seq: str, q) -> np.ndarray:
    """Euler angles of quaternions, the inverse of :func:`from_euler`.

    At gimbal lock scipy's warning is silenced; the result is still a valid decomposition.

    Parameters
    ----------
    seq : str
        Axis sequence as in :func:`from_euler`.
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    angles : ndarray, shape (..., len(seq))
        Angles in radians.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> np.round(R.to_euler("ZYX", R.from_euler("ZYX", [0.3, 0.2, 0.1])), 6).tolist()
    [0.3, 0.2, 0.1]
    """
    q = np.asarray(q, dtype=float)
    lead = q.shape[:-1]
    r = to_scipy(q.reshape(-1, 4))
    import warnings

    with warnings.catch_warnings():  # gimbal lock warning: the result is still a valid decomposition
        warnings.simplefilter("ignore", UserWarning)
        a = r.as_euler(seq)
    return a.reshape(lead + (len(seq),))


def positive_w(q) -> np.ndarray:
    """The representative with w ≥ 0 of each ±q pair.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions.

    Returns
    -------
    q : ndarray, shape (..., 4)
        ``-q`` where w < 0, else ``q``.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.positive_w([-1.0, 0.0, 0.0, 0.0]).tolist()
    [1.0, 0.0, 0.0, 0.0]
    """
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0, -q, q)


def canonicalize_sequence(q) -> np.ndarray:
    """Flip signs along axis 0 so consecutive quaternions have a non-negative dot product.

    Needed before interpolating, averaging or differentiating a quaternion time series.
    A NaN sample keeps the sign chain unchanged across it.

    Parameters
    ----------
    q : array_like, shape (N, ..., 4)
        A quaternion time series (N samples first).

    Returns
    -------
    q : ndarray, shape (N, ..., 4)
        The same rotations, sign-continuous in time; sample 0 is kept as is.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> R.canonicalize_sequence([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]]).tolist()
    [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
    """
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return q.copy()
    d = np.sum(q[1:] * q[:-1], axis=-1)
    s = np.where(d < 0, -1.0, 1.0)
    s = np.concatenate([np.ones((1,) + s.shape[1:]), np.cumprod(s, axis=0)], axis=0)
    return q * s[..., None]


def slerp(q0, q1, t) -> np.ndarray:
    """Spherical linear interpolation along the shortest path.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions at ``t = 0`` and ``t = 1``.
    t : array_like, shape (...)
        Interpolation parameters; broadcast against the leading axes of ``q0``/``q1``.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> q = R.slerp(R.identity(), R.from_axis_angle([0, 0, 1], 1.0), 0.25)
    >>> round(float(R.angle(q)), 6)
    0.25
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    t = np.asarray(t, dtype=float)
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    tt = t[..., None]  # t broadcasts against the leading axes of q0/q1
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(s > 1e-9, np.sin((1 - tt) * theta) / s, 1 - tt)
        b = np.where(s > 1e-9, np.sin(tt * theta) / s, tt)
    return normalize(a * q0 + b * q1)


def angle(q) -> np.ndarray:
    """Rotation angle of each quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (q and −q give the same angle).

    Returns
    -------
    angle : ndarray, shape (...)
        Angles in [0, π] radians.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> round(float(R.angle(R.from_axis_angle([1, 0, 0], -2.0))), 6)
    2.0
    """
    q = np.asarray(q, dtype=float)
    w = np.abs(q[..., 0])
    s = np.linalg.norm(q[..., 1:], axis=-1)
    return 2.0 * np.arctan2(s, w)


def angle_between(q1, q2) -> np.ndarray:
    """Angular distance between orientations: the angle of q̄₁∘q₂.

    Parameters
    ----------
    q1, q2 : array_like, shape (..., 4)
        Unit quaternions; leading axes broadcast.

    Returns
    -------
    angle : ndarray, shape (...)
        Angles in [0, π] radians.

    Examples
    --------
    >>> from motionfusion import rotations as R
    >>> q1 = R.from_axis_angle([0, 0, 1], 0.2)
    >>> q2 = R.from_axis_angle([0, 0, 1], 0.5)
    >>> round(float(R.angle_between(q1, q2)), 6)
    0.3
    """
    return angle(multiply(conjugate(q1), q2))


def from_two_vectors(u, v) -> np.ndarray:
    """Shortest-arc quaternion rotating direction ``u`` onto direction ``v``.

    Antiparallel directions get a half turn about an axis orthogonal to ``u``.

    Parameters
    ----------
    u, v : array_like, shape (..., 3)
        Directions (any non-zero length).

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions with ``rotate(q, u / |u|) == v / |v|``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> q = R.from_two_vectors([1.0, 0.0, 0.0], [0.0, 0.0, 2.0])
    >>> np.round(R.rotate(q, [1.0, 0.0, 0.0]), 6).tolist()
    [0.0, 0.0, 1.0]
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    c = np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    q = np.concatenate([1.0 + c, axis], axis=-1)
    # antiparallel: rotate π about any axis orthogonal to u
    anti = (c[..., 0] < -1 + 1e-12)
    if np.any(anti):
        ortho = np.cross(u, [1.0, 0.0, 0.0])
        bad = np.linalg.norm(ortho, axis=-1) < 1e-6
        ortho = np.where(bad[..., None], np.cross(u, [0.0, 1.0, 0.0]), ortho)
        q = np.where(anti[..., None], np.concatenate([np.zeros_like(c), ortho], axis=-1), q)
    return normalize(q)
