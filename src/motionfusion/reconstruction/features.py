"""Per-frame control features for reconstruction, shared by the knowledge base and the online query.

One code path turns an :class:`~motionfusion.sensors.imu.ImuStream` (virtual or real, already at
the knowledge base's rate) into the vectors that are indexed in the k-d tree:

* ``a``, ``ahat``, ``ghat`` — the chapter-3 features (:mod:`motionfusion.features.inertial`):
  local accelerations (Tautges et al. 2011 use these), pitch/roll of the accelerometer direction,
  pitch/roll of the up direction from the orientation filter (the thesis's §3.6 outlook);
* ``orientation`` — the 6-IMU input of DIP / TransPose / PIP: every sensor's X and Z axes in the
  heading frame of the root (pelvis) sensor, and the root sensor's up direction. Root-relative
  heading makes the feature independent of the unknown yaw between an IMU's earth frame (ENU)
  and the mocap world (both z-up), so filter outputs and mocap orientations compare directly.

A short window stacks the frame with earlier frames (``window`` offsets in frames, e.g.
``(0, 2, 4)``); before the first frame the first frame is repeated, so the online query and the
database use the same rule.

Examples
--------
>>> import numpy as np
>>> from motionfusion.sensors.imu import ImuStream
>>> s = ImuStream(names=["a", "b"], rate=60.0, acc=np.tile([0.0, 0.0, 9.81], (5, 2, 1)))
>>> frame_features(s, "a").shape, stack_window(frame_features(s, "a"), (0, 2)).shape
((5, 6), (5, 12))
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError
from ..features.inertial import compute as chapter3_feature
from ..sensors.imu import ImuStream

__all__ = ["FEATURES", "frame_features", "stack_window", "heading_angle", "yaw_quat", "ROOT_SENSOR_NAMES"]

FEATURES = ("a", "ahat", "ghat", "orientation")
#: names under which a layout's root (pelvis) sensor appears
ROOT_SENSOR_NAMES = ("pelvis", "hip", "root", "sacrum", "lower_back")


def yaw_quat(psi) -> np.ndarray:
    """Rotation about +z by ``psi``.

    Parameters
    ----------
    psi : float or array_like, shape (…)
        Angles in radians.

    Returns
    -------
    q : ndarray, shape (…, 4)
        Unit quaternions (w, x, y, z).

    Examples
    --------
    >>> yaw_quat(np.pi).round(6).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    psi = np.asarray(psi, dtype=float)
    out = np.zeros(psi.shape + (4,))
    out[..., 0] = np.cos(psi / 2)
    out[..., 3] = np.sin(psi / 2)
    return out


def heading_angle(q, forward_local) -> np.ndarray:
    """Heading about +z of the horizontal projection of ``q[forward_local]``.

    Parameters
    ----------
    q : array_like, shape (…, 4)
        Orientations (w, x, y, z), local → world (z up).
    forward_local : array_like, shape (3,)
        The forward direction in the local frame.

    Returns
    -------
    psi : ndarray, shape (…)
        Radians, 0 = +x, π/2 = +y.

    Examples
    --------
    >>> round(float(heading_angle(yaw_quat(0.3), [1.0, 0.0, 0.0])), 6)
    0.3
    """
    f = rot.rotate(q, np.asarray(forward_local, dtype=float))
    return np.arctan2(f[..., 1], f[..., 0])


def root_sensor_index(names) -> int:
    """Index of the root (pelvis) sensor of a layout (first sensor if none is named so)."""
    for i, n in enumerate(names):
        if n.lower() in ROOT_SENSOR_NAMES:
            return i
    return 0


def orientation_feature(q, root: int, root_forward) -> np.ndarray:
    """(N, 3 + 6(S−1)) root-heading-frame sensor axes (see the module docstring)."""
    N, S = q.shape[:2]
    psi = heading_angle(q[:, root], root_forward)
    qh = yaw_quat(-psi)[:, None]
    ex = rot.rotate(rot.multiply(qh, q), np.array([1.0, 0.0, 0.0]))
    ez = rot.rotate(rot.multiply(qh, q), np.array([0.0, 0.0, 1.0]))
    up_root = rot.rotate(rot.conjugate(q[:, root]), np.array([0.0, 0.0, 1.0]))
    others = [s for s in range(S) if s != root]
    parts = [up_root] + [np.concatenate([ex[:, s], ez[:, s]], axis=1) for s in others]
    return np.concatenate(parts, axis=1)


def frame_features(stream: ImuStream, feature: str, *, root_forward=(0.0, 0.0, -1.0)) -> np.ndarray:
    """Per-frame features (N, d) of a stream.

    Parameters
    ----------
    stream : ImuStream
    feature : {"a", "ahat", "ghat", "orientation"}
    root_forward : (3,) float
        For ``orientation``: the root sensor's forward direction in its own frame (−Z for the
        layouts' pelvis sensors, whose Z points backwards).

    Returns
    -------
    (N, d) float64; NaN where the stream has NaN.
    """
    if feature in ("a", "ahat", "ghat"):
        return np.asarray(chapter3_feature(stream, feature), dtype=float)
    if feature == "orientation":
        if stream.q is None:
            raise ParameterError("feature 'orientation' needs sensor orientations (estimate them with orient_stream)")
        if stream.n_sensors < 2:
            raise ParameterError("feature 'orientation' needs at least two sensors (a root and another)")
        return orientation_feature(stream.q, root_sensor_index(stream.names), root_forward)
    raise ParameterError(f"unknown feature {feature!r}; expected one of {', '.join(FEATURES)}")


def stack_window(f: np.ndarray, window, *, starts=None) -> np.ndarray:
    """Stack ``f[t − w]`` for every offset ``w`` of ``window`` (frames), clamped at segment starts.

    Parameters
    ----------
    f : array_like, shape (N, d)
        Per-frame features.
    window : sequence of int
        Offsets in frames (0 = the frame itself).
    starts : array_like of int, shape (M,), optional
        First frame of every segment (clip) of ``f``; before a segment's first frame its first
        frame is repeated. Default: one segment.

    Returns
    -------
    X : ndarray, shape (N, d · len(window))

    Examples
    --------
    >>> f = np.arange(5.0)[:, None]
    >>> stack_window(f, (0, 2), starts=[0, 3])[:, 1].tolist()
    [0.0, 0.0, 0.0, 3.0, 3.0]
    """
    f = np.asarray(f)
    N = f.shape[0]
    idx = np.arange(N)
    seg_start = np.zeros(N, dtype=np.int64)
    if starts is not None:
        st = np.asarray(sorted(set(int(s) for s in starts)))
        seg_start = st[np.searchsorted(st, idx, side="right") - 1]
    cols = [f[np.maximum(idx - int(w), seg_start)] for w in window]
    return np.concatenate(cols, axis=1)
