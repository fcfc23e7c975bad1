"""Tie real IMUs to the depth camera's world: earth frame, sensor mounting and clock (thesis §6.2).

Frames
------
The orientation filter (:func:`motionfusion.sensors.orientation.orient_stream`) gives
q_S,b (sensor b → ENU). The tracker needs the orientation the *virtual* sensor of the same layout
would have in the world, q_χ,b = q_bone ∘ m_virtual. A real sensor is strapped on with its own
mounting m_real, and ENU differs from the world (z up, x/y wherever the camera was set up) by a
rotation G = q_world_ENU. Both z axes are up (gravity), so G is a rotation about z (a yaw ψ).
With the mounting correction c_b = m̄_real,b ∘ m_virtual,b:

    q_χ,b = G ∘ q_S,b ∘ c_b.

Estimation (:func:`estimate_imu_calibration`) from a few seconds of standing still facing the
camera, with the standing pose χ₀ known (from the depth tracker on those frames, or the default
standing pose facing the camera, :func:`facing_pose`):

1. per sensor, the mean measured orientation q̄_S,b over the window (quaternion average:
   principal eigenvector of Σ q qᵀ, Markley et al. 2007) and its spread (rad, a stillness check);
2. r_b = q_χ₀,b ∘ q̄_S,b⁻¹ would be G if the mountings were exact; G's yaw is the circular mean of
   the twist of r_b about z (swing–twist), over all sensors (one common ENU: the magnetometer
   gives every sensor the same North) or per sensor (``common_earth=False``, for 6-D filters
   whose headings are independent);
3. c_b = q̄_S,b ∘ Ḡ ∘ q_χ₀,b absorbs what remains (strap rotated about the limb, tilted
   sensor), so that the standing pose is reproduced exactly.

The result is one :class:`~motionfusion.sensors.calibration.Calibration` (a = ``"world"``,
b = ``"ENU"``, q_a_b = G, ``offset_s`` the clock offset) with the mounting corrections in
``meta["mounting"]`` ({sensor: [w, x, y, z]}) — one JSON file for the CLI.

Clocks
------
``Calibration`` convention: time_world = time_IMU + ``offset_s``. :func:`imu_at_times` samples
the IMU orientations at the depth frames' times (slerp between the two neighbouring samples, NaN
outside the IMU recording), so IMU rate and depth rate may differ and the IMU log may have its
own irregular stamps ``t``. :func:`estimate_clock_offset` finds ``offset_s`` by cross-correlating
the angular speed of one segment seen by both systems (the IMU's |ω| from consecutive
orientations, and the tracked pose's segment rotation): angular speed does not depend on either
frame, so the clock can be found before the rotation is known. Resolution: the common grid
(default 200 Hz) refined by a parabola through the correlation peak.
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError
from ..timebase import correlation_lag
from ..sensors.calibration import Calibration
from .inertial import ROLES, pose_sensor_orientations, sensor_order

__all__ = ["mean_orientation", "facing_pose", "estimate_imu_calibration", "apply_imu_calibration", "imu_at_times",
           "angular_speed", "estimate_clock_offset"]


def mean_orientation(q) -> tuple[np.ndarray, float]:
    """Average of unit quaternions (K, 4) (sign-invariant) and the RMS angle (rad) around it.

    Parameters
    ----------
    q : array_like, shape (K, 4)
        Unit quaternions (w, x, y, z); NaN rows are left out.

    Returns
    -------
    mean : ndarray, shape (4,)
        The principal eigenvector of Σ q qᵀ (Markley et al. 2007), w ≥ 0.
    spread : float
        RMS rotation angle of the inputs around it, radians.

    Raises
    ------
    ParameterError
        No finite quaternion.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> qs = rot.from_axis_angle([0, 0, 1], np.array([0.1, 0.2, 0.3]))
    >>> m, spread = mean_orientation(np.concatenate([qs, -qs]))      # signs do not matter
    >>> round(float(rot.angle_between(m, rot.from_axis_angle([0, 0, 1], 0.2))), 6)
    0.0
    """
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    q = q[np.all(np.isfinite(q), axis=1)]
    if q.shape[0] == 0:
        raise ParameterError("mean_orientation: no finite quaternion")
    w, v = np.linalg.eigh(q.T @ q)
    m = rot.positive_w(v[:, -1])
    ang = rot.angle_between(np.broadcast_to(m, q.shape), q)
    return m, float(np.sqrt(np.mean(ang ** 2)))


def _yaw(q) -> np.ndarray:
    """Twist angle about world z of rotations (…, 4) (swing–twist decomposition)."""
    q = np.asarray(q, dtype=float)
    return 2.0 * np.arctan2(q[..., 3], q[..., 0])


def facing_pose(body, camera_pose, *, root_xy=None, phi=None) -> np.ndarray:
    """The standard pose turned (about z) to face the camera, with the root at ``root_xy``, (C,).

    The body faces +x at zero channels; the root rotation ``root.rz`` turns it towards the camera
    centre's horizontal direction. This is the default standing pose of the calibration (arms in
    the body model's A-pose: pass the tracked pose instead when the arms hang differently).

    Parameters
    ----------
    body : BodyModel
    camera_pose : CameraPose
        Camera → world; only its centre ``t`` is used.
    root_xy : array_like, shape (2,), optional, keyword-only
        Where the person stands (metres; default the origin).
    phi : array_like, shape (R,), optional, keyword-only
        Unused (the channels do not depend on the shape); kept for a uniform signature.

    Returns
    -------
    channels : ndarray, shape (C,)
        Zero except ``root.rz``, ``root.tx``, ``root.ty``.

    Examples
    --------
    >>> from motionfusion.body import load
    >>> from motionfusion.sensors.depth_camera import look_at
    >>> body = load()
    >>> ch = facing_pose(body, look_at([0.0, 3.0, 1.0], [0.0, 0.0, 1.0]))     # camera on the +y side
    >>> round(float(np.degrees(ch[body.channel_names.index("root.rz")])), 6), int(np.count_nonzero(ch))
    (90.0, 1)
    """
    ch = np.zeros(body.n_channels)
    names = body.channel_names
    xy = np.zeros(2) if root_xy is None else np.asarray(root_xy, dtype=float)
    c = np.asarray(camera_pose.t, dtype=float)
    ch[names.index("root.rz")] = np.arctan2(c[1] - xy[1], c[0] - xy[0])
    ch[names.index("root.tx")] = xy[0]
    ch[names.index("root.ty")] = xy[1]
    return ch


def estimate_imu_calibration(q_window, names, body, pose, *, phi=None, sensors="thesis-ch6",
                             common_earth: bool = True, offset_s: float = 0.0, max_spread_deg: float = 5.0
                             ) -> Calibration:
    """Earth-frame yaw G and per-sensor mounting corrections from standing still (see module notes).

    Parameters
    ----------
    q_window : array_like, shape (K, S, 4)
        Filter orientations (sensor → ENU) of the S sensors over the still window.
    names : list of str
        Sensor names of the stream (matched to the layout's roles, aliases allowed).
    body : BodyModel
    pose : array_like, shape (C,)
        The standing pose χ₀ during the window (e.g. :func:`facing_pose` or the tracked pose).
    phi : array_like, shape (R,), optional, keyword-only
        Shape of the person.
    sensors : str, keyword-only
        Layout of the virtual sensors (``thesis-ch6``).
    common_earth : bool, keyword-only
        One G for all sensors (9-D filters) or one per sensor (6-D), stored as ``meta["yaw_per_sensor"]``.
    offset_s : float, keyword-only
        Clock offset to store (time_world = time_IMU + offset_s), e.g. from :func:`estimate_clock_offset`.
    max_spread_deg : float, keyword-only
        Raise if a sensor moved more than this (RMS) in the window: it was not standing still.

    Returns
    -------
    calibration : Calibration
        a = ``"world"``, b = ``"ENU"``, q_a_b = G; ``meta`` holds ``mounting`` {sensor: q},
        ``yaw_deg``, ``spread_deg`` and ``method``.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> from motionfusion.body import load
    >>> from motionfusion.tracking.inertial import pose_sensor_orientations
    >>> body = load()
    >>> pose = np.zeros(body.n_channels)
    >>> q_world = pose_sensor_orientations(body, None, pose)[0]            # (6, 4), role order
    >>> G = rot.from_axis_angle([0, 0, 1], 0.7)                            # world ← ENU
    >>> q_enu = rot.multiply(rot.conjugate(G), q_world)                    # what the filter reports
    >>> names = ["trunk", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]
    >>> cal = estimate_imu_calibration(np.tile(q_enu, (30, 1, 1)), names, body, pose)
    >>> round(float(np.degrees(rot.angle_between(cal.q_a_b, G))), 3)
    0.0
    """
    q = np.asarray(q_window, dtype=float)
    if q.ndim != 3 or q.shape[2] != 4 or q.shape[1] != len(names):
        raise ParameterError(f"q_window: expected (samples, {len(names)}, 4), got {q.shape}")
    order = sensor_order(names)
    roles = ("root",) + ROLES
    qv = pose_sensor_orientations(body, phi, np.asarray(pose, dtype=float).reshape(1, -1), sensors=sensors)[0]
    means, spreads = [], []
    for j in order:
        m, s = mean_orientation(q[:, j])
        means.append(m)
        spreads.append(s)
    means = np.stack(means)
    spreads = np.degrees(spreads)
    if np.max(spreads) > max_spread_deg:
        bad = names[order[int(np.argmax(spreads))]]
        raise ParameterError(f"estimate_imu_calibration: sensor {bad!r} moved {np.max(spreads):.1f}° (RMS) in the "
                             f"window; stand still (or raise max_spread_deg)")
    r = rot.multiply(qv, rot.conjugate(means))
    yaws = _yaw(r)
    if common_earth:
        psi = float(np.arctan2(np.mean(np.sin(yaws)), np.mean(np.cos(yaws))))
        G = np.broadcast_to(rot.from_axis_angle([0.0, 0.0, 1.0], psi), (len(order), 4))
    else:
        psi = float(yaws[0])
        G = rot.from_axis_angle(np.tile([0.0, 0.0, 1.0], (len(order), 1)), yaws)
    c = rot.multiply(rot.multiply(rot.conjugate(means), rot.conjugate(G)), qv)
    meta = {"method": "standing still, yaw by circular mean of twist, per-sensor mounting (imu_calibration)",
            "mounting": {names[j]: [float(x) for x in rot.positive_w(c[i])] for i, j in enumerate(order)},
            "roles": {names[j]: roles[i] for i, j in enumerate(order)},
            "yaw_deg": float(np.degrees(psi)), "spread_deg": {names[j]: float(spreads[i]) for i, j in enumerate(order)},
            "window_samples": int(q.shape[0])}
    if not common_earth:
        meta["yaw_per_sensor"] = {names[j]: float(yaws[i]) for i, j in enumerate(order)}
    return Calibration("world", "ENU", G[0], np.zeros(3), float(offset_s), meta)


def apply_imu_calibration(q_enu, names, calibration: Calibration) -> np.ndarray:
    """World orientations of the virtual-sensor equivalent, G ∘ q_S,b ∘ c_b, (N, S, 4) in stream order.

    Sensors without a mounting entry get c = identity; ``meta["yaw_per_sensor"]`` (if present)
    overrides the common G per sensor.

    Parameters
    ----------
    q_enu : array_like, shape (N, S, 4)
        Filter orientations, sensor → ENU.
    names : sequence of str
        The S sensor names (keys of ``meta["mounting"]``).
    calibration : Calibration
        From :func:`estimate_imu_calibration`.

    Returns
    -------
    q_world : ndarray, shape (N, S, 4)
        Orientations of the equivalent virtual sensors, sensor → world.

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> from motionfusion.sensors.calibration import Calibration
    >>> G = rot.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> cal = Calibration("world", "ENU", G, np.zeros(3), 0.0, {"mounting": {}})
    >>> out = apply_imu_calibration(np.tile([1.0, 0, 0, 0], (2, 1, 1)), ["trunk"], cal)
    >>> out.shape, bool(np.allclose(out[:, 0], G))
    ((2, 1, 4), True)
    """
    q = np.asarray(q_enu, dtype=float)
    mount = calibration.meta.get("mounting", {})
    yaws = calibration.meta.get("yaw_per_sensor")
    out = np.empty_like(q)
    for j, n in enumerate(names):
        G = rot.from_axis_angle([0.0, 0.0, 1.0], yaws[n]) if yaws and n in yaws else calibration.q_a_b
        c = np.asarray(mount.get(n, [1.0, 0.0, 0.0, 0.0]), dtype=float)
        out[..., j, :] = rot.multiply(rot.multiply(G, q[..., j, :]), c)
    return out


def imu_at_times(q, t_imu, t_target, *, offset_s: float = 0.0) -> np.ndarray:
    """IMU orientations (N, S, 4) sampled at target times (M,) on the world clock → (M, S, 4).

    An IMU sample at its own time t is at world time t + ``offset_s``. Orientations are slerped
    between the two neighbouring samples; targets outside the IMU's time span, or next to a NaN
    sample, are NaN.

    Parameters
    ----------
    q : array_like, shape (N, S, 4)
        IMU orientations.
    t_imu : array_like, shape (N,)
        Their time stamps on the IMU clock, seconds, strictly increasing.
    t_target : array_like, shape (M,)
        Wanted times on the world clock.
    offset_s : float, keyword-only
        time_world = time_IMU + offset_s.

    Returns
    -------
    q_target : ndarray, shape (M, S, 4)

    Raises
    ------
    ParameterError
        Time stamps not matching ``q`` or not strictly increasing.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> t = np.arange(5) / 100.0
    >>> q = rot.from_axis_angle(np.tile([0, 0, 1.0], (5, 1)), t * 10)[:, None, :]    # 10 rad/s
    >>> out = imu_at_times(q, t, [0.015, 0.5], offset_s=0.0)
    >>> round(float(rot.angle(out[0, 0])), 6), bool(np.isnan(out[1, 0, 0]))
    (0.15, True)
    """
    q = rot.canonicalize_sequence(np.asarray(q, dtype=float))
    t_imu = np.asarray(t_imu, dtype=float).reshape(-1) + float(offset_s)
    tt = np.asarray(t_target, dtype=float).reshape(-1)
    if q.shape[0] != t_imu.size:
        raise ParameterError(f"imu_at_times: {q.shape[0]} orientations but {t_imu.size} time stamps")
    if t_imu.size < 2 or np.any(np.diff(t_imu) <= 0):
        raise ParameterError("imu_at_times: IMU time stamps must be strictly increasing (≥ 2 samples)")
    k = np.clip(np.searchsorted(t_imu, tt, side="right") - 1, 0, t_imu.size - 2)
    a = (tt - t_imu[k]) / (t_imu[k + 1] - t_imu[k])
    inside = (tt >= t_imu[0]) & (tt <= t_imu[-1])
    out = rot.slerp(q[k], q[k + 1], np.broadcast_to(a[:, None], (tt.size, q.shape[1])))
    out[~inside] = np.nan
    return out


def angular_speed(q, t) -> tuple[np.ndarray, np.ndarray]:
    """|ω| (rad/s) from consecutive orientations (N, 4): midpoint times (N−1,) and speeds (N−1,).

    Uses the angle of q̄_k ∘ q_{k+1}, the same in every frame (body or world rotation).

    Parameters
    ----------
    q : array_like, shape (N, 4)
        Orientations of one segment.
    t : array_like, shape (N,)
        Their times in seconds.

    Returns
    -------
    t_mid : ndarray, shape (N-1,)
        Midpoints between consecutive samples.
    speed : ndarray, shape (N-1,)
        Angular speed in rad/s.

    Examples
    --------
    >>> from motionfusion import rotations as rot
    >>> t = np.arange(4) / 100.0
    >>> tm, w = angular_speed(rot.from_axis_angle(np.tile([1.0, 0, 0], (4, 1)), 2.0 * t), t)   # 2 rad/s
    >>> np.round(tm, 3).tolist(), np.round(w, 6).tolist()
    ([0.005, 0.015, 0.025], [2.0, 2.0, 2.0])
    """
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float).reshape(-1)
    ang = rot.angle_between(q[:-1], q[1:])
    return 0.5 * (t[1:] + t[:-1]), ang / np.diff(t)


def estimate_clock_offset(q_imu, t_imu, q_ref, t_ref, *, max_lag: float = 1.0, grid_rate: float = 200.0,
                          smooth_s: float = 0.05) -> float:
    """Clock offset (s) with time_ref = time_IMU + offset, from one segment seen by both systems.

    Parameters
    ----------
    q_imu : array_like, shape (N, 4)
        One sensor's orientations (any earth frame).
    t_imu : array_like, shape (N,)
        Their times on the IMU clock, seconds.
    q_ref : array_like, shape (M, 4)
        The same segment's orientation in the reference system (e.g. the tracked pose's trunk
        bone, or the ground truth).
    t_ref : array_like, shape (M,)
        Their times on the reference clock.
    max_lag : float, keyword-only
        Search range ±max_lag seconds.
    grid_rate : float, keyword-only
        Common resampling rate (Hz) of the two angular-speed signals.
    smooth_s : float, keyword-only
        Width (s) of a moving average applied to both signals before correlating.

    Returns
    -------
    offset_s : float
        ``offset_s`` for :class:`~motionfusion.sensors.calibration.Calibration`.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion import rotations as rot
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(0, 10, 0.01)
    >>> ang = np.cumsum(rng.normal(0, 0.05, (t.size, 3)), axis=0)          # a random rotation path
    >>> from scipy.ndimage import gaussian_filter1d
    >>> q = rot.from_rotvec(gaussian_filter1d(ang, 5, axis=0))
    >>> t_ref = np.arange(0.5, 9.0, 1 / 30)                                  # 30 Hz depth clock
    >>> q_ref = imu_at_times(q[:, None], t, t_ref + 0.23)[:, 0]             # ref lags by 0.23 s
    >>> round(estimate_clock_offset(q, t, q_ref, t_ref), 2)
    -0.23
    """
    ti, wi = angular_speed(q_imu, t_imu)
    tr, wr = angular_speed(q_ref, t_ref)
    if np.isfinite(wi).sum() < 4 or np.isfinite(wr).sum() < 4:
        raise ParameterError("estimate_clock_offset: too few finite orientations")
    return correlation_lag(tr, wr, ti, wi, max_lag=max_lag, rate=grid_rate, smooth_s=smooth_s)[0]
