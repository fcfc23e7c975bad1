"""Inertial mid-level features for cross-modal comparison (thesis §3.1, eq. 3.1–3.9).

All three work on an :class:`~motionfusion.sensors.imu.ImuStream` of any layout, virtual or
real — one code path. Each returns a ``(N, d)`` float array (N samples, S sensors), sensors
stacked in stream order:

* ``v_a``  (eq. 3.1)      local accelerations a_s / C_a, C_a = 20 m/s²       d = 3·S
* ``v_â``  (eq. 3.2–3.5)  pitch and roll from the accelerometer direction    d = 2·S
* ``v_ĝ``  (eq. 3.6–3.9)  pitch and roll from the sensor orientation          d = 2·S

Pitch and roll are ``1 − (2/π)·arccos⟨u, e_x⟩`` and ``1 − (2/π)·arccos⟨u, e_y⟩`` of the unit
up-direction ``u`` in the sensor frame (â_s for v_â, ĝ_s = q̄_s[(0,0,1)] for v_ĝ), so they lie
in [−1, 1]. NaN samples (missing acc or q) stay NaN.
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..sensors.imu import ImuStream
from ..errors import ParameterError

C_A = 20.0  # m/s², the thesis's normalization constant (§3.1.1)

FEATURES = ("a", "ahat", "ghat")


def _pitch_roll(u: np.ndarray) -> np.ndarray:
    """(N,S,3) unit vectors → (N, 2S) stacked (θ_1, φ_1, θ_2, φ_2, …)."""
    c = np.clip(u[..., :2], -1.0, 1.0)
    pr = 1.0 - (2.0 / np.pi) * np.arccos(c)
    return pr.reshape(u.shape[0], -1)


def v_a(stream: ImuStream, *, c_a: float = C_A) -> np.ndarray:
    """Stacked local accelerations divided by ``c_a`` (eq. 3.1).

    Parameters
    ----------
    stream : ImuStream
        S sensors with ``acc``, shape (N, S, 3), in m/s².
    c_a : float, optional
        Normalization constant (default :data:`C_A` = 20 m/s²).

    Returns
    -------
    v : ndarray, shape (N, 3 S)
        ``(a_1x, a_1y, a_1z, a_2x, …) / c_a``.

    Raises
    ------
    ParameterError
        If the stream has no accelerations.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.inertial import v_a
    >>> s = ImuStream(["a", "b"], rate=100.0, acc=np.tile([0.0, 0.0, 9.81], (3, 2, 1)))
    >>> v = v_a(s)
    >>> v.shape, np.round(v[0], 4).tolist()
    ((3, 6), [0.0, 0.0, 0.4905, 0.0, 0.0, 0.4905])
    """
    if stream.acc is None:
        raise ParameterError("feature v_a needs accelerations (stream.acc is missing)")
    return (stream.acc / c_a).reshape(stream.n_samples, -1)


def v_ahat(stream: ImuStream) -> np.ndarray:
    """Pitch and roll from the accelerometer direction â_s = a_s/‖a_s‖ (eq. 3.2–3.5).

    Parameters
    ----------
    stream : ImuStream
        S sensors with ``acc``, shape (N, S, 3).

    Returns
    -------
    v : ndarray, shape (N, 2 S)
        ``(θ_1, φ_1, θ_2, φ_2, …)`` in [−1, 1]; NaN where the acceleration is zero or NaN.

    Raises
    ------
    ParameterError
        If the stream has no accelerations.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.inertial import v_ahat
    >>> s = ImuStream(["a"], rate=100.0, acc=np.array([[[9.81, 0.0, 0.0]], [[0.0, 0.0, 9.81]]]))
    >>> np.round(v_ahat(s), 6).tolist()  # x axis up: pitch +1; level: 0, 0
    [[1.0, 0.0], [0.0, 0.0]]
    """
    if stream.acc is None:
        raise ParameterError("feature v_ahat needs accelerations (stream.acc is missing)")
    n = np.linalg.norm(stream.acc, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(n > 0, stream.acc / n, np.nan)
    return _pitch_roll(u)


def v_ghat(stream: ImuStream) -> np.ndarray:
    """Pitch and roll relative to gravity from the orientation, ĝ_s = q̄_s[(0,0,1)] (eq. 3.6–3.9).

    Parameters
    ----------
    stream : ImuStream
        S sensors with ``q``, shape (N, S, 4), sensor → global.

    Returns
    -------
    v : ndarray, shape (N, 2 S)
        ``(θ_1, φ_1, θ_2, φ_2, …)`` in [−1, 1]; NaN where ``q`` is NaN.

    Raises
    ------
    ParameterError
        If the stream has no orientations.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as R
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.inertial import v_ghat
    >>> q = R.from_axis_angle([0, 1, 0], -np.pi / 2)  # sensor x axis turned to point up
    >>> np.round(v_ghat(ImuStream(["a"], rate=100.0, q=q[None, None])), 6).tolist()
    [[1.0, 0.0]]
    """
    if stream.q is None:
        raise ParameterError("feature v_ghat needs sensor orientations (stream.q is missing; estimate them with "
                         "motionfusion.sensors.orientation)")
    u = rot.rotate(rot.conjugate(stream.q), np.array([0.0, 0.0, 1.0]))
    return _pitch_roll(u)


def compute(stream: ImuStream, feature: str) -> np.ndarray:
    """Feature ``"a"``, ``"ahat"`` or ``"ghat"`` of a stream.

    Parameters
    ----------
    stream : ImuStream
        S sensors, N samples.
    feature : {"a", "ahat", "ghat"}
        :func:`v_a`, :func:`v_ahat` or :func:`v_ghat`.

    Returns
    -------
    v : ndarray, shape (N, d)
        d = 3 S for ``"a"``, 2 S otherwise.

    Raises
    ------
    ParameterError
        For an unknown feature or a stream missing the field it needs.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.features.inertial import compute
    >>> s = ImuStream(["a", "b"], rate=50.0, acc=np.tile([0.0, 0.0, 9.81], (4, 2, 1)))
    >>> compute(s, "ahat").shape
    (4, 4)
    """
    if feature == "a":
        return v_a(stream)
    if feature == "ahat":
        return v_ahat(stream)
    if feature == "ghat":
        return v_ghat(stream)
    raise ParameterError(f"unknown feature {feature!r}; expected one of {', '.join(FEATURES)}")
