"""Virtual IMUs as a real tracker sees them: simulated raw signals + sensor noise + our filter.

:func:`motionfusion.sensors.virtual.simulate_imu` gives exact orientations ``q`` (sensor → world)
and the raw signals a real unit would measure. A fusion tracker fed the exact ``q`` would be
flattered: real units deliver the output of an orientation filter, with its inclination and
heading errors, its convergence at the start and its behaviour under fast motion.
:func:`realistic_imu` therefore

1. simulates acc / gyr / mag on the motion (optionally low-passed before differencing:
   ``smooth_hz``, default 15 Hz, because second differences of 120 Hz mocap are dominated by
   marker noise above ~10 Hz — see :mod:`motionfusion.sensors.virtual`),
2. adds the sensor-noise model (:class:`motionfusion.sensors.noise.NoiseModel`, Xsens-MTx-like
   white noise, turn-on bias and bias random walk by default),
3. re-estimates every sensor's orientation from the noisy raw signals with
   :func:`motionfusion.sensors.orientation.orient_stream` (default: our Kalman filter),

and returns the stream with the filter's ``q`` (``frame="ENU"``). The simulated earth field points
North along world +y (:data:`motionfusion.sensors.virtual.EARTH_FIELD`), so a converged filter's
ENU frame coincides with the world frame up to its heading error; ``earth_yaw`` rotates the field
(and hence the IMU's earth frame) about z by a known angle, to test the IMU ↔ camera calibration.

The exact orientations are kept in ``stream.meta["q_true_field"]`` = ``"see simulate_imu"`` only as
a note; call :func:`orientation_error_deg` with the exact stream to measure the filter's error.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError
from .imu import ImuStream
from .noise import NoiseModel
from .orientation import orient_stream
from .virtual import EARTH_FIELD, simulate_imu

__all__ = ["realistic_imu", "orientation_error_deg"]


def realistic_imu(motion, *, sensors="thesis-ch6", noise: NoiseModel | None = None, rng=None, method: str = "ours",
                  smooth_hz: float | None = 15.0, earth_yaw: float = 0.0, use_mag: bool = True,
                  return_exact: bool = False):
    """Virtual IMUs with sensor noise whose orientations come from the orientation filter.

    Parameters
    ----------
    motion : Motion
        Any skeleton with the layout's bones (e.g. a motion retargeted to the body model).
    sensors : str or list of SensorSpec
        Layout (default ``thesis-ch6``: trunk, forearms, lower legs, head).
    noise : NoiseModel, optional
        Default ``NoiseModel()`` (Xsens-MTx-like); pass ``NoiseModel.none()`` for noise-free raw
        signals (the filter's errors remain).
    rng : numpy.random.Generator, optional
        Noise source (default ``default_rng(0)``).
    method : str
        Orientation estimator of :func:`~motionfusion.sensors.orientation.estimate_orientation`.
    smooth_hz : float or None
        Low-pass cut-off before differencing (None: raw finite differences).
    earth_yaw : float
        Rotation (rad) of the magnetic North about world z (North = world +y turned by
        ``earth_yaw``), so the filter's earth frame relates to the world by
        q_world_ENU = q(earth_yaw, e_z).
    use_mag : bool
        False: 6-D filter (heading from the gyroscope only).
    return_exact : bool
        Also return the exact stream (noise-free, exact ``q`` sensor → world).

    Returns
    -------
    ImuStream, or (ImuStream, ImuStream) with ``return_exact``
        Noisy acc/gyr/mag, ``q`` from the filter (sensor → ENU), same rate as ``motion``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.io.asf_amc import read_asf_amc
    >>> from motionfusion.datasets import bundled_clips
    >>> clip = bundled_clips()[0]
    >>> m = read_asf_amc(clip["asf_path"], clip["path"])[:240]
    >>> est, exact = realistic_imu(m, sensors="thesis-ch6", return_exact=True)
    >>> est.frame, est.q.shape == exact.q.shape
    ('ENU', True)
    >>> err = orientation_error_deg(est, exact)
    >>> bool(0.0 < np.nanmedian(err) < 20.0)          # realistic, not exact, not broken
    True
    """
    field = rot.rotate(rot.from_axis_angle([0.0, 0.0, 1.0], float(earth_yaw)), EARTH_FIELD)
    exact = simulate_imu(motion, sensors, smooth_hz=smooth_hz, earth_field=field)
    model = NoiseModel() if noise is None else noise
    noisy = model.apply(exact, rng if rng is not None else np.random.default_rng(0))
    est = orient_stream(noisy, method=method, use_mag=use_mag)
    meta = dict(est.meta)
    meta.update({"realism": "simulate_imu + NoiseModel + orient_stream", "earth_yaw_rad": float(earth_yaw),
                 "orientation_method": method})
    est = replace(est, meta=meta)
    exact_world = replace(exact, meta=dict(exact.meta))
    return (est, exact_world) if return_exact else est


def orientation_error_deg(estimated: ImuStream, exact: ImuStream, *, earth_yaw: float = 0.0) -> np.ndarray:
    """Angle (deg) between filter and exact orientations, (samples, sensors).

    ``earth_yaw`` undoes a known rotation of the estimated stream's earth frame (see
    :func:`realistic_imu`) before comparing.
    """
    if estimated.q is None or exact.q is None:
        raise ParameterError("orientation_error_deg: both streams need q")
    G = rot.from_axis_angle([0.0, 0.0, 1.0], float(earth_yaw))  # world ← ENU
    q = rot.multiply(G, estimated.q)
    return np.degrees(rot.angle_between(q, exact.q))
