"""Inertial mid-level features for cross-modal comparison (thesis §3.1, eq. 3.1–3.9).

All three work on an :class:`~motionfusion.sensors.imu.ImuStream` of any layout, virtual or
real — one code path. Each returns a ``(samples, d)`` float array, sensors stacked in stream
order:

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


def v_a(stream: ImuStream, c_a: float = C_A) -> np.ndarray:
    """Stacked local accelerations divided by ``c_a`` (eq. 3.1)."""
    if stream.acc is None:
        raise ParameterError("feature v_a needs accelerations (stream.acc is missing)")
    return (stream.acc / c_a).reshape(stream.n_samples, -1)


def v_ahat(stream: ImuStream) -> np.ndarray:
    """Pitch and roll from the accelerometer direction â_s = a_s/‖a_s‖ (eq. 3.2–3.5)."""
    if stream.acc is None:
        raise ParameterError("feature v_ahat needs accelerations (stream.acc is missing)")
    n = np.linalg.norm(stream.acc, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(n > 0, stream.acc / n, np.nan)
    return _pitch_roll(u)


def v_ghat(stream: ImuStream) -> np.ndarray:
    """Pitch and roll relative to gravity from the orientation, ĝ_s = q̄_s[(0,0,1)] (eq. 3.6–3.9)."""
    if stream.q is None:
        raise ParameterError("feature v_ghat needs sensor orientations (stream.q is missing; estimate them with "
                         "motionfusion.sensors.orientation)")
    u = rot.rotate(rot.conjugate(stream.q), np.array([0.0, 0.0, 1.0]))
    return _pitch_roll(u)


def compute(stream: ImuStream, feature: str) -> np.ndarray:
    """Feature ``"a"``, ``"ahat"`` or ``"ghat"`` of a stream."""
    if feature == "a":
        return v_a(stream)
    if feature == "ahat":
        return v_ahat(stream)
    if feature == "ghat":
        return v_ghat(stream)
    raise ParameterError(f"unknown feature {feature!r}; expected one of {', '.join(FEATURES)}")
