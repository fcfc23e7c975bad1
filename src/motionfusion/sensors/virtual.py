"""Virtual IMUs simulated from mocap (thesis §2.2.5).

A virtual sensor is rigidly attached to a bone (or defined by ≥3 markers). From its global
orientation q (sensor → F_GO) and position p over time we simulate

* specific force  a = q̄[m + g],  m = p̈,  g = (0, 0, +9.81) m/s² in the z-up world — at rest
  the sensor reads +9.81 m/s² along global up, as a real accelerometer does;
* angular velocity in the sensor frame  ω = 2·vec(q̄ ∘ q̇);
* magnetic field  μ = q̄[μ_earth].

Derivatives (documented scheme): second-order central differences in the interior
(p̈ ≈ (p[t+1] − 2p[t] + p[t−1]) / Δt², q̇ ≈ (q[t+1] − q[t−1]) / 2Δt after making the quaternion
signs continuous); at the two ends q̇ uses second-order one-sided differences and p̈ repeats
its neighbour (one-sided second differences amplify marker noise about fivefold). Optional smoothing
``smooth_hz``: a zero-phase 4th-order Butterworth low-pass (``scipy.signal.filtfilt``) applied to
positions and quaternion components before differencing; raw second differences of 120 Hz mocap
are dominated by marker noise above ~10 Hz, so retrieval uses e.g. ``smooth_hz=10``.

NaN: a frame with NaN pose gives NaN outputs there and in the derivative stencil around it
(no interpolation happens here; filtering requires NaN-free input and raises otherwise).
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from .. import rotations as rot
from ..motion import Motion
from .imu import ImuStream
from .layouts import SensorSpec, layout
from ..errors import ParameterError

GRAVITY = 9.81
#: Earth field in the world frame (µT): north along +y, pointing down — BROAD's Berlin value
#: (R(q)·mag ≈ [0, 16, −41] µT, ``../shared/data/README.md`` §4).
EARTH_FIELD = np.array([0.0, 16.0, -41.0])


def _second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    d = np.empty_like(x)
    n = x.shape[0]
    if n < 4:
        raise ParameterError(f"need at least 4 samples to differentiate twice, got {n}")
    d[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    d[0] = d[1]  # one-sided stencils amplify noise ~5x; the ends repeat their neighbour
    d[-1] = d[-2]
    return d


def _first_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(x, dt, axis=0, edge_order=2)


def _lowpass(x: np.ndarray, rate: float, cutoff: float) -> np.ndarray:
    if not 0 < cutoff < rate / 2:
        raise ParameterError(f"smooth_hz must lie in (0, {rate / 2}) for a {rate} Hz stream, got {cutoff}")
    if not np.all(np.isfinite(x)):
        raise ParameterError("smoothing needs NaN-free trajectories; fill or cut the gaps first")
    b, a = signal.butter(4, cutoff / (rate / 2))
    padlen = min(3 * max(len(a), len(b)), x.shape[0] - 1)
    return signal.filtfilt(b, a, x, axis=0, padlen=padlen)


def imu_from_trajectory(q, p, rate: float, names, *, smooth_hz: float | None = None,
                        gravity: float = GRAVITY, earth_field=EARTH_FIELD, bones=None, meta=None) -> ImuStream:
    """Simulate IMU readings from sensor orientations ``q (N,S,4)`` and positions ``p (N,S,3)``.

    See the module docstring for the equations and the finite-difference scheme.
    """
    q = rot.canonicalize_sequence(np.asarray(q, dtype=float))
    p = np.asarray(p, dtype=float)
    dt = 1.0 / rate
    if smooth_hz:
        p = _lowpass(p, rate, smooth_hz)
        q = rot.normalize(_lowpass(q, rate, smooth_hz))
    m = _second_derivative(p, dt)
    g = np.array([0.0, 0.0, gravity])
    qc = rot.conjugate(q)
    acc = rot.rotate(qc, m + g)
    qdot = _first_derivative(q, dt)
    gyr = 2.0 * rot.multiply(qc, qdot)[..., 1:]
    mag = rot.rotate(qc, np.broadcast_to(np.asarray(earth_field, dtype=float), p.shape))
    info = {"simulated": True, "smooth_hz": smooth_hz, "gravity": gravity,
            "earth_field_uT": list(map(float, earth_field)), "derivatives": "central 2nd order; acc ends repeat neighbour"}
    info.update(meta or {})
    return ImuStream(names=list(names), rate=rate, q=q, acc=acc, gyr=gyr, mag=mag, pos=p, frame="F_GO",
                     bones=bones, meta=info)


def sensor_trajectories(motion: Motion, sensors: list[SensorSpec]) -> tuple[np.ndarray, np.ndarray]:
    """Global orientation (N,S,4) and position (N,S,3) of each sensor over the motion."""
    Q, P = motion.forward_kinematics()
    b = np.array([s.bone for s in sensors])
    qb = Q[:, b]
    q = rot.multiply(qb, np.stack([s.rotation for s in sensors]))
    p = P[:, b] + rot.rotate(qb, np.stack([s.position for s in sensors]))
    return q, p


def simulate_imu(motion: Motion, sensors="thesis-ch3", *, smooth_hz: float | None = None,
                 gravity: float = GRAVITY, earth_field=EARTH_FIELD, noise=None, rng=None) -> ImuStream:
    """Virtual IMUs on a motion (thesis §2.2.5).

    Parameters
    ----------
    motion : Motion
    sensors : str, path or list of SensorSpec
        A layout preset (``thesis-ch3``, ``thesis-ch4``, ``thesis-ch6``, ``tautges2011``), a
        JSON layout file, or resolved specs (see :mod:`motionfusion.sensors.layouts`).
    smooth_hz : float, optional
        Low-pass cut-off applied before differencing (None: raw finite differences).
    noise : NoiseModel, optional
        Adds white noise, bias and bias drift (:mod:`motionfusion.sensors.noise`).
    rng : numpy.random.Generator, optional
        Random source for the noise (default: ``np.random.default_rng(0)``).
    """
    specs = sensors if isinstance(sensors, list) and sensors and isinstance(sensors[0], SensorSpec) \
        else layout(motion.skeleton, sensors)
    q, p = sensor_trajectories(motion, specs)
    stream = imu_from_trajectory(
        q, p, motion.rate, [s.name for s in specs], smooth_hz=smooth_hz, gravity=gravity,
        earth_field=earth_field, bones=[s.bone_name for s in specs],
        meta={"source": motion.meta.get("source", motion.name),
              "layout": sensors if isinstance(sensors, str) else "custom",
              "sensor_offsets_m": {s.name: s.position.tolist() for s in specs},
              "sensor_rotations": {s.name: s.rotation.tolist() for s in specs}},
    )
    if noise is not None:
        stream = noise.apply(stream, rng if rng is not None else np.random.default_rng(0))
    return stream


def marker_frame(markers, reference=None) -> tuple[np.ndarray, np.ndarray]:
    """A rigid sensor frame from ≥3 markers per frame: orientation (N,4) and origin (N,3).

    The frame is defined on ``reference`` (K,3) (default: the first frame where all markers
    are present): origin at the markers' centroid, X from marker 0 to marker 1, Z normal to the
    plane of markers 0, 1, 2, Y = Z × X. Every frame is then fitted by least squares (Kabsch)
    to all K markers, so more markers average out their noise. Frames with any NaN marker
    give NaN.
    """
    M = np.asarray(markers, dtype=float)
    if M.ndim != 3 or M.shape[1] < 3 or M.shape[2] != 3:
        raise ParameterError(f"marker_frame: expected markers of shape (frames, K≥3, 3), got {M.shape}")
    ok = np.all(np.isfinite(M), axis=(1, 2))
    if reference is None:
        if not ok.any():
            raise ParameterError("marker_frame: no frame has all markers present")
        reference = M[np.argmax(ok)]
    ref = np.asarray(reference, dtype=float)
    c0 = ref.mean(axis=0)
    X = ref[1] - ref[0]
    X /= np.linalg.norm(X)
    Z = np.cross(X, ref[2] - ref[0])
    if np.linalg.norm(Z) < 1e-9:
        raise ParameterError("marker_frame: the first three markers are collinear")
    Z /= np.linalg.norm(Z)
    R0 = np.stack([X, np.cross(Z, X), Z], axis=1)
    local = (ref - c0) @ R0  # marker coordinates in the sensor frame
    N = M.shape[0]
    q = np.full((N, 4), np.nan)
    p = np.full((N, 3), np.nan)
    if ok.any():
        Mo = M[ok]
        c = Mo.mean(axis=1)
        H = np.einsum("ki,nkj->nij", local, Mo - c[:, None])
        U, _, Vt = np.linalg.svd(H)
        d = np.sign(np.linalg.det(np.transpose(Vt, (0, 2, 1)) @ np.transpose(U, (0, 2, 1))))
        D = np.zeros((len(d), 3, 3))
        D[:, 0, 0] = 1
        D[:, 1, 1] = 1
        D[:, 2, 2] = d
        R = np.transpose(Vt, (0, 2, 1)) @ D @ np.transpose(U, (0, 2, 1))
        q[ok] = rot.from_matrix(R)
        p[ok] = c
    return q, p


def simulate_imu_from_markers(markers, rate: float, groups: dict, *, smooth_hz: float | None = None,
                              gravity: float = GRAVITY, earth_field=EARTH_FIELD, noise=None, rng=None,
                              meta=None) -> ImuStream:
    """Virtual IMUs from optical markers (thesis §3.4: sensors built from C3D markers).

    ``markers`` is a :class:`~motionfusion.io.c3d.MarkerData`; ``groups`` maps a sensor name to
    the labels of ≥3 markers on one segment, e.g. ``{"forearm_l": ["LELB", "LWRA", "LFRM"]}``.
    """
    qs, ps = [], []
    for name, labels in groups.items():
        idx = [markers.index(lab) for lab in labels]
        q, p = marker_frame(markers.positions[:, idx])
        qs.append(q)
        ps.append(p)
    stream = imu_from_trajectory(np.stack(qs, 1), np.stack(ps, 1), rate, list(groups), smooth_hz=smooth_hz,
                                 gravity=gravity, earth_field=earth_field,
                                 meta={"source": markers.meta.get("source"), "marker_groups": groups, **(meta or {})})
    if noise is not None:
        stream = noise.apply(stream, rng if rng is not None else np.random.default_rng(0))
    return stream
