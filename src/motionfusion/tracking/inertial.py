"""Inertial side of the depth + IMU tracker (thesis §6.2 eq. 6.1, §6.4 eq. 6.6–6.8).

Sensors and roles
-----------------
Six IMUs as in the thesis (``thesis-ch6`` layout of :mod:`motionfusion.sensors.layouts`):
``root`` = trunk, ``larm``/``rarm`` = forearms, ``lleg``/``rleg`` = lower legs, ``head``.
:data:`ROLE_SENSORS` maps the thesis's roles to the layout's sensor names; real streams are
matched through :func:`~motionfusion.sensors.layouts.match_sensor_names` (aliases such as
``lower_arm_left``). Orientations ``q`` are sensor → earth (ENU for the filter output,
:func:`motionfusion.sensors.orientation.orient_stream`; world for virtual sensors).

Heading (eq. 6.1)
-----------------
With Δq(t) = q̄_S,root(t₀) ∘ q_S,root(t) (the measured root sensor's rotation since t₀, in its own
frame) the root's virtual sensor at t is q_χ,root(t) = q_χ,root(t₀) ∘ Δq(t), and the body's front

    f(t) = q_χ,root(t) ∘ q̄_χ,root(t₀) [f(t₀)]                                    (6.1)

where q_χ,root(t₀) is the virtual root sensor of the initial pose χ(t₀) and f(t₀) its front. The
earth frame of the IMU cancels, so no IMU-to-camera calibration is needed for the heading.
:func:`heading_from_root` returns f(t); :func:`heading_angle` its yaw atan2(f_y, f_x) in the
world, used to rotate depth queries into the body's frame ("normalize").

Inertial features and lookup (§6.4)
-----------------------------------
q̂_b = q̄_root ∘ q_b for b ∈ 𝓑 = (larm, rarm, lleg, rleg, head), and the feature is the stack of
d̂_b = q̂_b[d_b] (15 numbers), d_b the sensor's axis along its bone. The thesis's head sensor had
its Y axis along the bone; our layouts put every sensor's X along its bone (``CONVENTIONS.md``),
so the default axis is X for all five (``axes={"head": "y"}`` reproduces the thesis for a sensor
mounted like theirs). Features of database poses come from virtual sensors of the same layout on
the body skeleton (:func:`pose_sensor_orientations`), so any pose database's channels can be
indexed (:class:`InertialIndex`, a k-d tree — ``scipy.spatial.cKDTree``, the field's standard
one; the thesis and Tautges et al. 2011 use k-d trees too).

Reliability and selection (eq. 6.6–6.8)
---------------------------------------
ε(t) = Σ_{i=1..5} |ε_i(t) − ε̄_i| (6.6), ε_i the distances of the first five geodesic extrema
to the point-cloud centroid. The thesis does not say how extrema are matched to ε̄_i; here both
sides are sorted in decreasing order (the first extrema found are the farthest), so the measure
does not depend on labels. ε̄ comes from a short calibration window
(:func:`extrema_reference`: per-rank median over frames with five extrema). Units are metres, so
τ₁ = 1.15 m is a sum over five extrema.
Δ(t) = Σ_b δ(q̂_{χ_I^DB,b}, q̂_S,b) (6.7) with δ = arccos|⟨·,·⟩| (half the rotation angle, rad).
χ^DB = χ_I^DB if ε < τ₁ and Δ < τ₂, else χ_S^DB (6.8), τ₁ = 1.15, τ₂ = 4.0 (thesis values).

NaN: a NaN orientation gives NaN features (the k-d tree query then returns no match, index −1);
ε with fewer than five finite extrema is +inf (depth lookup not trusted); Δ with a NaN sensor is
+inf.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .. import rotations as rot
from ..errors import ParameterError, UnknownNameError
from ..sensors.layouts import layout as resolve_layout, match_sensor_names

__all__ = [
    "ROLES", "ROLE_SENSORS", "DEFAULT_TAU1", "DEFAULT_TAU2", "sensor_order", "bone_axes",
    "relative_orientations", "direction_features", "inertial_features", "pose_sensor_orientations",
    "InertialIndex", "heading_from_root", "heading_angle", "front_of_sensor", "extrema_distances",
    "extrema_reference", "extrema_reliability", "quat_distance", "orientation_discrepancy", "select_lookup",
]

#: the thesis's limb/head roles 𝓑 (order of the stacked features)
ROLES = ("larm", "rarm", "lleg", "rleg", "head")
#: role → sensor name of the ``thesis-ch6`` layout (``root`` first)
ROLE_SENSORS = {"root": "trunk", "larm": "forearm_l", "rarm": "forearm_r", "lleg": "shank_l",
                "rleg": "shank_r", "head": "head"}
DEFAULT_TAU1 = 1.15
DEFAULT_TAU2 = 4.0
_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def sensor_order(names) -> list[int]:
    """Indices into ``names`` of the sensors for (root, larm, rarm, lleg, rleg, head).

    Parameters
    ----------
    names : sequence of str
        A stream's or layout's sensor names (the ``thesis-ch6`` names or their aliases).

    Returns
    -------
    order : list of int
        Six indices, root first, then :data:`ROLES`.

    Raises
    ------
    UnknownNameError
        A role has no sensor in ``names``.

    Examples
    --------
    >>> sensor_order(["head", "trunk", "forearm_l", "forearm_r", "shank_l", "shank_r"])
    [1, 2, 3, 4, 5, 0]
    """
    names = list(names)
    wanted = [ROLE_SENSORS[r] for r in ("root",) + ROLES]
    return [names.index(n) for n in match_sensor_names(names, wanted)]


def bone_axes(*, axes=None) -> np.ndarray:
    """The sensor axes d_b (5, 3) along the bones of (larm, rarm, lleg, rleg, head).

    Parameters
    ----------
    axes : dict or ndarray, shape (5, 3), optional
        A dict maps a role to ``"x"``, ``"y"``, ``"z"`` or a 3-vector (unspecified roles use X);
        a (5, 3) array is returned normalized.

    Returns
    -------
    axes : ndarray, shape (5, 3)
        Unit axes in the sensor frames, order of :data:`ROLES`.

    Raises
    ------
    UnknownNameError
        An unknown role.
    ParameterError
        An axis that is not ``x``/``y``/``z`` or a non-zero 3-vector.

    Examples
    --------
    >>> bone_axes(axes={"head": "y"})[4].tolist()
    [0.0, 1.0, 0.0]
    """
    if isinstance(axes, np.ndarray) and axes.shape == (len(ROLES), 3):
        return axes / np.linalg.norm(axes, axis=1, keepdims=True)
    out = np.tile(_AXES["x"], (len(ROLES), 1))
    for r, a in (axes or {}).items():
        if r not in ROLES:
            raise UnknownNameError(f"no sensor role {r!r} (roles: {', '.join(ROLES)})")
        v = _AXES.get(a) if isinstance(a, str) else np.asarray(a, dtype=float)
        if v is None or v.shape != (3,) or not np.linalg.norm(v) > 0:
            raise ParameterError(f"axes[{r!r}]: expected 'x', 'y', 'z' or a non-zero 3-vector, got {a!r}")
        out[ROLES.index(r)] = v / np.linalg.norm(v)
    return out


def relative_orientations(q) -> np.ndarray:
    """q̂_b = q̄_root ∘ q_b for the five roles, (…, 5, 4), from (…, 6, 4) in role order (root first).

    Parameters
    ----------
    q : array_like, shape (..., 6, 4)
        Sensor → earth orientations (w, x, y, z), root first, then :data:`ROLES`.

    Returns
    -------
    q_rel : ndarray, shape (..., 5, 4)
        Each role's sensor orientation in the root sensor's frame.

    Raises
    ------
    ParameterError
        Not six sensors.

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> G = rot.from_axis_angle([0, 0, 1], 0.7)                 # any common earth frame …
    >>> q = rot.multiply(G, np.tile(rot.from_axis_angle([1, 0, 0], 0.3), (6, 1)))
    >>> np.round(relative_orientations(q), 6)[:, 0].tolist()     # … cancels: all identity
    [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-2:] != (6, 4):
        raise ParameterError(f"expected orientations (..., 6, 4) in the order root, {', '.join(ROLES)}; got {q.shape}")
    return rot.multiply(rot.conjugate(q[..., :1, :]), q[..., 1:, :])


def direction_features(q_rel, *, axes=None) -> np.ndarray:
    """Stacked d̂_b = q̂_b[d_b], (…, 15), from relative orientations (…, 5, 4).

    Parameters
    ----------
    q_rel : array_like, shape (..., 5, 4)
        Relative orientations q̂_b (:func:`relative_orientations`).
    axes : dict or ndarray, shape (5, 3), optional
        The sensor axes along the bones (:func:`bone_axes`; default X for all).

    Returns
    -------
    features : ndarray, shape (..., 15)
        The unit directions of the five bones in the root sensor's frame, stacked.

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> q_rel = np.tile(rot.from_axis_angle([0, 0, 1], np.pi / 2), (5, 1))   # every bone turned 90° about z
    >>> np.round(direction_features(q_rel), 6)[:3].tolist()
    [0.0, 1.0, 0.0]
    """
    q_rel = np.asarray(q_rel, dtype=float)
    d = rot.rotate(q_rel, np.broadcast_to(bone_axes(axes=axes), q_rel.shape[:-1] + (3,)))
    return d.reshape(q_rel.shape[:-2] + (3 * len(ROLES),))


def inertial_features(q, *, axes=None) -> np.ndarray:
    """Inertial query features (…, 15) from sensor orientations (…, 6, 4) (root first, role order).

    :func:`direction_features` of :func:`relative_orientations`.

    Parameters
    ----------
    q : array_like, shape (..., 6, 4)
        Sensor orientations, root first, then :data:`ROLES`.
    axes : dict or ndarray, shape (5, 3), optional
        The sensor axes along the bones (default X).

    Returns
    -------
    features : ndarray, shape (..., 15)
        NaN where an orientation is NaN.

    Examples
    --------
    >>> import numpy as np
    >>> q = np.tile([1.0, 0.0, 0.0, 0.0], (6, 1))       # every sensor aligned with the root sensor
    >>> inertial_features(q).reshape(5, 3)[:, 0].tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0]
    """
    return direction_features(relative_orientations(q), axes=axes)


def pose_sensor_orientations(body, phi, channels, *, sensors="thesis-ch6") -> np.ndarray:
    """Virtual sensor orientations q_χ (N, 6, 4) of poses (N, C) of ``body.skeleton(phi)``.

    The sensors are the ``sensors`` layout (default ``thesis-ch6``) resolved on the body skeleton
    and returned in role order (root, larm, rarm, lleg, rleg, head); orientation = bone world
    rotation ∘ mounting (sensor → bone), as in :func:`motionfusion.sensors.virtual.sensor_trajectories`.

    Parameters
    ----------
    body : BodyModel
    phi : array_like, shape (R,), or None
        Body shape (None: the mean body).
    channels : array_like, shape (N, C) or (C,)
        Poses of ``body.skeleton(phi)``.
    sensors : str or list, keyword-only
        A layout name or a list of resolved sensor specs.

    Returns
    -------
    q : ndarray, shape (N, 6, 4)
        Sensor → world orientations, root first, then :data:`ROLES`.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.body import load
    >>> body = load()
    >>> q = pose_sensor_orientations(body, None, np.zeros((1, body.n_channels)))
    >>> q.shape
    (1, 6, 4)
    """
    sk = body.skeleton(phi)
    specs = resolve_layout(sk, sensors) if not isinstance(sensors, list) else sensors
    order = sensor_order([s.name for s in specs])
    specs = [specs[i] for i in order]
    ch = np.atleast_2d(np.asarray(channels, dtype=float))
    Q, _ = sk.forward_kinematics(ch)
    bones = np.array([s.bone for s in specs])
    return rot.multiply(Q[:, bones], np.stack([s.rotation for s in specs]))


@dataclass
class InertialIndex:
    """k-d tree over the inertial features of a pose database (§6.4, inertial-based lookup).

    Build with :meth:`from_poses`. Poses with a NaN feature are not indexed.

    Parameters
    ----------
    features : array_like, shape (N, 15)
        The stacked bone directions of the database poses.
    q_rel : array_like, shape (N, 5, 4)
        Their relative orientations q̂ (for Δ, eq. 6.7).
    channels : ndarray, shape (N, C), optional
        The poses.
    axes : ndarray, shape (5, 3)
        The sensor axes the features were computed with.
    leafsize : int
        Leaf size of the k-d tree.

    Raises
    ------
    ParameterError
        No pose has finite features.

    Examples
    --------
    >>> f = np.eye(15)[:3]                                  # three "poses"
    >>> idx = InertialIndex(f, np.tile([1.0, 0, 0, 0], (3, 5, 1)))
    >>> d, i = idx.query([f[2], np.full(15, np.nan)])
    >>> len(idx), i[:, 0].tolist(), d[:, 0].tolist()        # a NaN query finds nothing
    (3, [2, -1], [0.0, inf])
    """

    features: np.ndarray
    q_rel: np.ndarray
    channels: np.ndarray | None = None
    axes: np.ndarray = field(default_factory=lambda: bone_axes())
    leafsize: int = 16

    def __post_init__(self):
        self.features = np.ascontiguousarray(self.features, dtype=float)
        ok = np.all(np.isfinite(self.features), axis=1)
        if not ok.any():
            raise ParameterError("InertialIndex: no database pose has finite features")
        self._rows = np.nonzero(ok)[0]
        self._tree = cKDTree(self.features[ok], leafsize=self.leafsize)

    @classmethod
    def from_poses(cls, body, phi, channels, *, sensors="thesis-ch6", axes=None, keep_channels: bool = True,
                   batch: int = 20000) -> "InertialIndex":
        """Index database poses ``channels`` (N, C) of ``body.skeleton(phi)`` by their virtual sensors.

        Parameters
        ----------
        body : BodyModel
        phi : array_like, shape (R,), or None
        channels : array_like, shape (N, C)
            The database poses.
        sensors : str or list, keyword-only
            Sensor layout (default ``thesis-ch6``).
        axes : dict or ndarray, shape (5, 3), optional, keyword-only
            Sensor axes along the bones.
        keep_channels : bool, keyword-only
            Keep the poses in the index.
        batch : int, keyword-only
            Poses per forward-kinematics batch.

        Returns
        -------
        index : InertialIndex

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.body import load
        >>> body = load()
        >>> rng = np.random.default_rng(0)
        >>> db = rng.normal(0.0, 0.3, (50, body.n_channels))
        >>> idx = InertialIndex.from_poses(body, None, db)
        >>> q = pose_sensor_orientations(body, None, db[17])
        >>> int(idx.query(inertial_features(q))[1][0, 0])    # a database pose finds itself
        17
        """
        ch = np.atleast_2d(np.asarray(channels, dtype=float))
        ax = bone_axes(axes=axes)
        feats, qrels = [], []
        for s in range(0, ch.shape[0], batch):
            qr = relative_orientations(pose_sensor_orientations(body, phi, ch[s:s + batch], sensors=sensors))
            qrels.append(qr)
            feats.append(rot.rotate(qr, np.broadcast_to(ax, qr.shape[:-1] + (3,))).reshape(qr.shape[0], -1))
        return cls(np.concatenate(feats), np.concatenate(qrels), ch if keep_channels else None, ax)

    def __len__(self) -> int:
        return self.features.shape[0]

    def query(self, features, *, k: int = 1):
        """Nearest database poses: distances (M, k) and indices (M, k) (−1 / inf for NaN queries).

        Parameters
        ----------
        features : array_like, shape (M, 15) or (15,)
            Query features.
        k : int
            Neighbours per query.

        Returns
        -------
        distances : ndarray, shape (M, k)
            Euclidean feature distances (inf where there is no match).
        indices : ndarray of int, shape (M, k)
            Database rows (−1 where there is no match).
        """
        f = np.atleast_2d(np.asarray(features, dtype=float))
        if f.shape[1] != self.features.shape[1]:
            raise ParameterError(f"InertialIndex.query: expected {self.features.shape[1]} features, got {f.shape[1]}")
        k = int(k)
        d = np.full((f.shape[0], k), np.inf)
        i = np.full((f.shape[0], k), -1, dtype=np.int64)
        ok = np.all(np.isfinite(f), axis=1)
        if ok.any():
            dd, ii = self._tree.query(f[ok], k=k)
            dd = dd.reshape(-1, k)
            ii = ii.reshape(-1, k)
            d[ok] = dd
            i[ok] = np.where(ii < len(self._rows), self._rows[np.minimum(ii, len(self._rows) - 1)], -1)
        return d, i


# ------------------------------------------------------------------------------------------- heading
def front_of_sensor(q_sensor, front) -> np.ndarray:
    """The body's front direction in the sensor frame: q̄_sensor[front], (…, 3).

    Parameters
    ----------
    q_sensor : array_like, shape (..., 4)
        Sensor → world orientation.
    front : array_like, shape (3,) or (..., 3)
        The front direction in the world.

    Returns
    -------
    front : ndarray, shape (..., 3)
        The same direction in the sensor frame.

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> q = rot.from_axis_angle([0, 0, 1], np.pi / 2)              # sensor x points to world +y
    >>> np.round(front_of_sensor(q, [0.0, 1.0, 0.0]), 6).tolist()
    [1.0, 0.0, 0.0]
    """
    return rot.rotate(rot.conjugate(np.asarray(q_sensor, dtype=float)), np.asarray(front, dtype=float))


def heading_from_root(q_root, q_root_t0, q_virtual_t0, f_t0) -> np.ndarray:
    """The body's front f(t) from the root IMU (eq. 6.1), (N, 3).

    Parameters
    ----------
    q_root : array_like, shape (N, 4)
        Measured root sensor orientations q_S,root(t) (sensor → its earth frame).
    q_root_t0 : array_like, shape (4,)
        q_S,root(t₀), the measurement at the initial frame.
    q_virtual_t0 : array_like, shape (4,)
        q_χ,root(t₀): the virtual root sensor of the initial pose χ(t₀) (sensor → world).
    f_t0 : array_like, shape (3,)
        The front direction at t₀ in the world (e.g. from the depth tracker's initial pose).

    Returns
    -------
    front : ndarray, shape (N, 3)
        f(t) in the world; NaN where q_root is NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> G = rot.from_axis_angle([0, 0, 1], 1.0)             # unknown IMU earth frame vs world
    >>> turn = rot.from_axis_angle([0, 0, 1], np.pi / 2)     # the person turns left by 90°
    >>> q0 = rot.identity()                                  # root sensor in the world at t0
    >>> meas = rot.multiply(G, np.stack([q0, rot.multiply(turn, q0)]))
    >>> f = heading_from_root(meas, meas[0], q0, [1.0, 0.0, 0.0])
    >>> np.round(f, 6).tolist()                              # the front turns from +x to +y
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    q = np.asarray(q_root, dtype=float).reshape(-1, 4)
    dq = rot.multiply(rot.conjugate(np.asarray(q_root_t0, dtype=float)), q)  # Δq(t)
    qv0 = np.asarray(q_virtual_t0, dtype=float)
    qv = rot.multiply(qv0, dq)  # q_χ,root(t)
    f0 = np.broadcast_to(np.asarray(f_t0, dtype=float), q.shape[:-1] + (3,))
    return rot.rotate(rot.multiply(qv, rot.conjugate(qv0)), f0)


def heading_angle(front) -> np.ndarray:
    """Yaw of the front direction about world z: atan2(f_y, f_x) in (−π, π], (…,).

    Parameters
    ----------
    front : array_like, shape (..., 3)
        Directions in the world.

    Returns
    -------
    yaw : ndarray, shape (...)
        Radians.

    Examples
    --------
    >>> np.degrees(heading_angle([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0]])).tolist()
    [0.0, 90.0, 180.0]
    """
    f = np.asarray(front, dtype=float)
    return np.arctan2(f[..., 1], f[..., 0])


# --------------------------------------------------------------------------------- reliability ε, Δ
def extrema_distances(extrema, centroid) -> np.ndarray:
    """ε_i: distances (…, K) of geodesic extrema (…, K, 3) to the point-cloud centroid (…, 3).

    Parameters
    ----------
    extrema : array_like, shape (..., K, 3)
        Extremum positions in metres (NaN for empty slots).
    centroid : array_like, shape (..., 3)
        The point cloud's centroid.

    Returns
    -------
    distances : ndarray, shape (..., K)
        Metres; NaN for NaN extrema.

    Examples
    --------
    >>> extrema_distances([[0.0, 0, 1.0], [0.6, 0.8, 0.0]], [0.0, 0.0, 0.0]).tolist()
    [1.0, 1.0]
    """
    e = np.asarray(extrema, dtype=float)
    c = np.asarray(centroid, dtype=float)
    return np.linalg.norm(e - c[..., None, :], axis=-1)


def _top5(dist) -> np.ndarray:
    d = np.asarray(dist, dtype=float)
    d = np.where(np.isfinite(d), d, -np.inf)
    d = -np.sort(-d, axis=-1)[..., :5]
    if d.shape[-1] < 5:
        d = np.concatenate([d, np.full(d.shape[:-1] + (5 - d.shape[-1],), -np.inf)], axis=-1)
    return np.where(np.isfinite(d), d, np.nan)


def extrema_reference(distances) -> np.ndarray:
    """ε̄ (5,) of one subject from a calibration window of extrema distances (N, K) or N rows of any length.

    Per frame the distances are sorted in decreasing order; ε̄_i is the median of rank i over
    the frames that have five finite extrema.

    Parameters
    ----------
    distances : ndarray, shape (N, K), or sequence of sequences
        Extrema distances per frame (:func:`extrema_distances`); rows may differ in length.

    Returns
    -------
    reference : ndarray, shape (5,)
        ε̄ in metres, decreasing.

    Raises
    ------
    ParameterError
        No frame has five finite extrema.

    Examples
    --------
    >>> import numpy as np
    >>> ref = extrema_reference([[0.9, 0.8, 0.7, 0.7, 0.6], [0.6, 0.7, 0.9, 0.8, 0.7]])
    >>> ref.round(2).tolist()
    [0.9, 0.8, 0.7, 0.7, 0.6]
    """
    d = np.stack([_top5(np.asarray(row, dtype=float).reshape(-1)) for row in distances]) \
        if not isinstance(distances, np.ndarray) else _top5(np.atleast_2d(distances))
    ok = np.all(np.isfinite(d), axis=1)
    if not ok.any():
        raise ParameterError("extrema_reference: no frame of the calibration window has five extrema")
    return np.median(d[ok], axis=0)


def extrema_reliability(distances, reference) -> np.ndarray:
    """ε(t) = Σ_{i=1..5} |ε_i(t) − ε̄_i| (eq. 6.6), (…,); +inf with fewer than five extrema.

    Parameters
    ----------
    distances : array_like, shape (..., K)
        Extrema distances per frame (sorted inside, so their order does not matter).
    reference : array_like, shape (5,)
        ε̄ (:func:`extrema_reference`).

    Returns
    -------
    eps : ndarray, shape (...)
        Metres; +inf with fewer than five finite extrema.

    Examples
    --------
    >>> float(extrema_reliability([0.8, 0.9, 0.6, 0.7, 0.6], [0.9, 0.8, 0.7, 0.7, 0.6]))
    0.0
    >>> float(extrema_reliability([0.9, 0.8, 0.7, 0.3], [0.9, 0.8, 0.7, 0.7, 0.6]))
    inf
    """
    d = _top5(distances)
    e = np.sum(np.abs(d - np.asarray(reference, dtype=float)), axis=-1)
    return np.where(np.isfinite(e), e, np.inf)


def quat_distance(q1, q2) -> np.ndarray:
    """δ(q₁, q₂) = arccos |⟨q₁, q₂⟩| (rad, half the rotation angle between them), (…,).

    Parameters
    ----------
    q1, q2 : array_like, shape (..., 4)
        Unit quaternions (q and −q are the same rotation: distance 0).

    Returns
    -------
    delta : ndarray, shape (...)
        Radians in [0, π/2].

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> round(float(quat_distance(rot.identity(), rot.from_axis_angle([1, 0, 0], 0.5))), 6)   # half of 0.5 rad
    0.25
    >>> float(quat_distance([1.0, 0, 0, 0], [-1.0, 0, 0, 0]))
    0.0
    """
    d = np.abs(np.sum(np.asarray(q1, dtype=float) * np.asarray(q2, dtype=float), axis=-1))
    return np.arccos(np.clip(d, 0.0, 1.0))


def orientation_discrepancy(q_rel_db, q_rel_measured) -> np.ndarray:
    """Δ(t) = Σ_b δ(q̂_{χ_I^DB,b}, q̂_S,b) over the five roles (eq. 6.7), (…,); +inf where NaN.

    Parameters
    ----------
    q_rel_db : array_like, shape (..., 5, 4)
        Relative orientations of the database pose χ_I^DB.
    q_rel_measured : array_like, shape (..., 5, 4)
        The measured relative orientations q̂_S.

    Returns
    -------
    delta : ndarray, shape (...)
        Radians (sum of five half-angles); +inf where any is NaN.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    >>> float(orientation_discrepancy(a, a))
    0.0
    """
    s = np.sum(quat_distance(q_rel_db, q_rel_measured), axis=-1)
    return np.where(np.isfinite(s), s, np.inf)


def select_lookup(eps, delta, *, tau1: float = DEFAULT_TAU1, tau2: float = DEFAULT_TAU2) -> np.ndarray:
    """Eq. 6.8: True where the depth-based lookup χ_I^DB is used (ε < τ₁ and Δ < τ₂), else inertial.

    Parameters
    ----------
    eps : array_like, shape (N,)
        ε (eq. 6.6) in metres.
    delta : array_like, shape (N,)
        Δ (eq. 6.7) in radians.
    tau1 : float, keyword-only
        τ₁ in metres (thesis 1.15).
    tau2 : float, keyword-only
        τ₂ in radians (thesis 4.0).

    Returns
    -------
    depth_lookup : ndarray of bool, shape (N,)

    Examples
    --------
    >>> select_lookup([0.5, 2.0, 0.5], [1.0, 1.0, 5.0]).tolist()
    [True, False, False]
    """
    return (np.asarray(eps, dtype=float) < tau1) & (np.asarray(delta, dtype=float) < tau2)
