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
are dominated by marker noise above ~10 Hz. At both ends the signal is continued by the quadratic
fitted (least squares) to its first / last half cut-off period of samples, for as many samples as
the filter needs to settle (:func:`_settle_samples`), and the continuation is cut off again after
filtering. A body at rest, at constant velocity or at constant acceleration thus reads the same
at the first and last sample as in the middle (filtfilt's own padding — an odd reflection of 15
samples, started from a constant-signal state — read 0.9 m/s² too much at the first sample of a
1.3 m/s walk, 1.7 m/s² at the last, and flips a constant acceleration at the ends). On real clips
the ends stay about as far from what the uncut clip reads there as before (scripted check):
median / 95th percentile of that error at a cut clip's first sample 0.89 / 5.6 → 0.77 / 3.9 m/s²
on HDM05 (where the half period was chosen), 2.2 / 8.6 → 2.5 / 8.0 on CMU and 1.9 / 12.1 →
2.1 / 12.1 on Bandai Namco (30 Hz), both held out; at the last sample 1.0 / 6.2 → 0.7 / 3.9,
2.4 / 8.8 → 2.1 / 7.4 and 1.7 / 12.7 → 1.7 / 13.0.

**The low-pass default is 10 Hz everywhere** —
:data:`DEFAULT_SMOOTH_HZ`, used by :func:`simulate_imu`, :func:`simulate_imu_from_markers`, the
retrieval database, the templates and the CLI (``--smooth-hz 10``; ``smooth_hz=None`` or 0 /
``--smooth-hz 0`` turns it off). On real markers the raw second differences double the hip's
mean |acc|.

NaN: a frame with NaN pose gives NaN outputs there and in the derivative stencil around it.
The low-pass filters every NaN-free run of a sensor on its own (a gap in one sensor does not
touch the others); runs too short to filter stay unfiltered.

Sensors from optical markers (:func:`simulate_imu_from_markers`): each sensor is a rigid cluster
of ≥ 3 markers. The cluster's reference shape is its median shape over the frames where all its
markers are seen (robust to a marker mislabelled in some frames); every frame is fitted (Kabsch) to the markers visible in it — any ≥ 3 do, so a
missing marker is filled by the rigid body of the others; gaps where fewer than 3 are seen are
filled by cubic splines when they last at most ``max_gap_s`` (default 0.2 s) and stay NaN
otherwise. The fit residual of every frame is kept; a cluster whose markers move against each
other (RMS residual above 10 mm in more than 5 % of its frames — a mislabelled or loose marker)
raises a :class:`RigidityWarning` naming the worst marker. A sensor may sit off the cluster
centroid and be turned against the cluster frame (``offset`` in metres in the cluster frame,
``rotation`` sensor → cluster); :func:`estimate_sensor_placement` estimates both from a
recording with real IMUs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from .. import rotations as rot
from ..motion import Motion
from .imu import ImuStream
from .layouts import SensorSpec, layout
from ..errors import ParameterError

GRAVITY = 9.81
#: Hz: the one default low-pass of virtual sensors (raw second differences are noise above it)
DEFAULT_SMOOTH_HZ = 10.0
#: s: marker-cluster gaps (fewer than 3 markers seen) up to this long are filled by splines
MAX_GAP_S = 0.2
#: rigidity check: a frame whose RMS fit residual exceeds RIGID_TOL_M is "not rigid"; warn when
#: more than RIGID_FRACTION of the frames are
RIGID_TOL_M = 0.010
RIGID_FRACTION = 0.05
#: … or when a marker pair's distance differs from the reference shape's by more than
#: max(RIGID_TOL_M, RIGID_STRETCH × that distance) — a 3-marker cluster spreads one wrong
#: marker's error over all three, so the residual alone misses it
RIGID_STRETCH = 0.2
#: s: marker samples this close to a dropout are discarded (partly occluded markers are
#: reconstructed off their true place just before they vanish and after they reappear)
EDGE_TRIM_S = 0.015


class RigidityWarning(UserWarning):
    """A marker cluster is not rigid: its markers move against each other."""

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


def _settle_samples(a) -> int:
    """Samples the filter with denominator ``a`` needs for its slowest pole to decay to 1e-13."""
    r = float(np.max(np.abs(np.roots(a))))
    return int(np.ceil(np.log(1e-13) / np.log(r)))


def _quadratic_continuation(y: np.ndarray, k: int, pad: int) -> np.ndarray:
    """``y`` (n, c) with ``pad`` samples before and after it from the quadratics fitted (least
    squares) to its first and last ``k`` samples (3 ≤ k ≤ n)."""
    t = np.arange(k, dtype=float)
    fit = np.linalg.pinv(np.stack([np.ones(k), t, t * t], axis=1))  # (3, k): coefficients at sample 0
    j = np.arange(1, pad + 1, dtype=float)
    out_of = np.stack([np.ones(pad), -j, j * j], axis=1)            # j samples beyond the end
    head = (out_of @ (fit @ y[:k]))[::-1]
    tail = out_of @ (fit @ y[::-1][:k])
    return np.concatenate([head, y, tail])


def _lowpass(x: np.ndarray, rate: float, cutoff: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass along time; every NaN-free run of every sensor (axis 1,
    when ``x`` is (N, S, c)) is filtered on its own, runs under 4 samples are left as they are.
    The ends are continued by quadratics (module docstring), so polynomials up to degree 2 pass
    unchanged up to the first and last sample."""
    if not 0 < cutoff < rate / 2:
        raise ParameterError(f"smooth_hz must lie in (0, {rate / 2:.6g}) for a {rate:.6g} Hz stream, got {cutoff:g} "
                             "(--smooth-hz 0 turns the low-pass off)")
    b, a = signal.butter(4, cutoff / (rate / 2))
    pad = _settle_samples(a)
    fit_len = max(3, int(round(rate / (2 * cutoff))))  # half a cut-off period

    def filt(y):
        n = y.shape[0]
        ext = _quadratic_continuation(y.reshape(n, -1), min(n, fit_len), pad)
        return signal.filtfilt(b, a, ext, axis=0, padtype=None)[pad:pad + n].reshape(y.shape)

    if np.all(np.isfinite(x)):
        return filt(x)
    out = np.array(x, dtype=float, copy=True)
    cols = [slice(None)] if x.ndim < 3 else [np.s_[:, j] for j in range(x.shape[1])]
    for c in cols:
        y = out[c]
        ok = np.all(np.isfinite(y.reshape(y.shape[0], -1)), axis=1)
        for r0, r1 in _runs(ok):
            if r1 - r0 >= 4:
                y[r0:r1] = filt(y[r0:r1])
        out[c] = y
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of the True runs of a boolean vector."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def imu_from_trajectory(q, p, rate: float, names, *, smooth_hz: float | None = None,
                        gravity: float = GRAVITY, earth_field=EARTH_FIELD, bones=None, meta=None,
                        progress=False, chunk: int | None = None) -> ImuStream:
    """Simulate IMU readings from sensor orientations ``q (N,S,4)`` and positions ``p (N,S,3)``.

    See the module docstring for the equations and the finite-difference scheme. Inputs longer
    than ``chunk`` samples (default :data:`TIME_CHUNK`) are processed in windows of ``chunk``
    samples plus an overlap on both sides (:func:`chunk_overlap`: long enough for the finite
    differences and for the low-pass's impulse response to decay below 1e-13), so the working
    memory is that of one window plus the outputs. Without smoothing the result is the same bit
    for bit; with it, within 1e-9 of the whole-signal filter (tested).
    """
    q = rot.canonicalize_sequence(np.asarray(q, dtype=float))  # sign continuity over the whole signal
    p = np.asarray(p, dtype=float)
    N = q.shape[0]
    chunk = TIME_CHUNK if chunk is None else max(1, int(chunk))
    ov = chunk_overlap(rate, smooth_hz)
    if N <= chunk + 2 * ov:
        out = _imu_arrays(q, p, rate, smooth_hz, gravity, earth_field)
    else:
        from ..progress import track

        out = {k: np.empty(p.shape[:-1] + (4 if k == "q" else 3,)) for k in ("q", "acc", "gyr", "mag", "pos")}
        for a in track(range(0, N, chunk), progress=progress, desc="sensors", unit="window"):
            b = min(N, a + chunk)
            w0, w1 = max(0, a - ov), min(N, b + ov)
            r = _imu_arrays(q[w0:w1], p[w0:w1], rate, smooth_hz, gravity, earth_field)
            for k, v in r.items():
                out[k][a:b] = v[a - w0:b - w0]
    info = {"simulated": True, "smooth_hz": smooth_hz, "gravity": gravity,
            "earth_field_uT": list(map(float, earth_field)), "derivatives": "central 2nd order; acc ends repeat neighbour"}
    info.update(meta or {})
    return ImuStream(names=list(names), rate=rate, frame="F_GO", bones=bones, meta=info, **out)


#: samples per window of :func:`imu_from_trajectory` (an hour at 120 Hz: 7 windows)
TIME_CHUNK = 1 << 16


def chunk_overlap(rate: float, smooth_hz: float | None) -> int:
    """Samples of context on each side of a window: 4 for the differences, plus — with the
    low-pass — twice the samples the filter's slowest pole needs to decay to 1e-13 (forward and
    backward pass) and its edge padding."""
    if not smooth_hz:
        return 4
    if not 0 < smooth_hz < rate / 2:
        return 4  # _lowpass raises the error
    b, a = signal.butter(4, smooth_hz / (rate / 2))
    return 4 + 3 * max(len(a), len(b)) + 2 * _settle_samples(a)


def _imu_arrays(q, p, rate, smooth_hz, gravity, earth_field) -> dict:
    """The IMU arrays of sign-continuous ``q`` and ``p`` (one window or the whole signal)."""
    dt = 1.0 / rate
    if smooth_hz:
        p = _lowpass(p, rate, smooth_hz)
        q = rot.normalize(_lowpass(q, rate, smooth_hz))
    m = _second_derivative(p, dt)
    g = np.array([0.0, 0.0, gravity])
    qc = rot.conjugate(q)
    acc = rot.rotate(qc, m + g)
    del m
    qdot = _first_derivative(q, dt)
    gyr = 2.0 * rot.multiply(qc, qdot)[..., 1:]
    del qdot
    mag = rot.rotate(qc, np.broadcast_to(np.asarray(earth_field, dtype=float), p.shape))
    return {"q": q, "acc": acc, "gyr": gyr, "mag": mag, "pos": p}


#: frames per forward-kinematics chunk: the full (N, B, 7) bone trajectories of an hour at 120 Hz
#: take 0.75 GB, the sensors' (N, S, 7) a fraction of it
FK_CHUNK = 20000


def sensor_trajectories(motion: Motion, sensors: list[SensorSpec], *, chunk: int | None = None,
                        progress=False) -> tuple[np.ndarray, np.ndarray]:
    """Global orientation (N,S,4) and position (N,S,3) of each sensor over the motion.

    Forward kinematics runs in chunks of ``chunk`` frames (every frame on its own, so the result
    is the same bit for bit) and only the sensors' bones are kept, unless the motion already has
    its kinematics cached.
    """
    from ..progress import track

    b = np.array([s.bone for s in sensors])
    rq = np.stack([s.rotation for s in sensors])
    rp = np.stack([s.position for s in sensors])

    def place(Q, P):
        qb = Q[:, b]
        return rot.multiply(qb, rq), P[:, b] + rot.rotate(qb, rp)

    N = motion.n_frames
    chunk = FK_CHUNK if chunk is None else int(chunk)
    if getattr(motion, "_fk", None) is not None or N <= chunk:
        return place(*motion.forward_kinematics())
    q = np.empty((N, len(sensors), 4))
    p = np.empty((N, len(sensors), 3))
    starts = range(0, N, int(chunk))
    for a in track(starts, progress=progress, desc="kinematics", unit="chunk"):
        e = min(N, a + int(chunk))
        q[a:e], p[a:e] = place(*motion.skeleton.forward_kinematics(motion.channels[a:e]))
    return q, p


def simulate_imu(motion: Motion, sensors="thesis-ch3", *, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
                 gravity: float = GRAVITY, earth_field=EARTH_FIELD, noise=None, rng=None, progress=False) -> ImuStream:
    """Virtual IMUs on a motion (thesis §2.2.5).

    Parameters
    ----------
    motion : Motion
    sensors : str, path or list of SensorSpec
        A layout preset (``thesis-ch3``, ``thesis-ch4``, ``thesis-ch6``, ``tautges2011``), a
        JSON layout file, or resolved specs (see :mod:`motionfusion.sensors.layouts`).
    smooth_hz : float, optional
        Low-pass cut-off applied before differencing (default :data:`DEFAULT_SMOOTH_HZ` = 10 Hz;
        None or 0: raw finite differences).
    noise : NoiseModel, optional
        Adds white noise, bias and bias drift (:mod:`motionfusion.sensors.noise`).
    rng : numpy.random.Generator, optional
        Random source for the noise (default: ``np.random.default_rng(0)``).
    progress : bool or callable
        Progress of the forward kinematics (chunks of :data:`FK_CHUNK` frames) and, for long
        motions, of the sensors.
    """
    specs = sensors if isinstance(sensors, list) and sensors and isinstance(sensors[0], SensorSpec) \
        else layout(motion.skeleton, sensors)
    q, p = sensor_trajectories(motion, specs, progress=progress)
    stream = imu_from_trajectory(
        q, p, motion.rate, [s.name for s in specs], smooth_hz=smooth_hz, gravity=gravity,
        earth_field=earth_field, bones=[s.bone_name for s in specs], progress=progress,
        meta={"source": motion.meta.get("source", motion.name),
              "layout": sensors if isinstance(sensors, str) else "custom",
              "sensor_offsets_m": {s.name: s.position.tolist() for s in specs},
              "sensor_rotations": {s.name: s.rotation.tolist() for s in specs}},
    )
    if noise is not None:
        stream = noise.apply(stream, rng if rng is not None else np.random.default_rng(0))
    return stream


# ---------------------------------------------------------------------- sensors from markers
@dataclass
class ClusterFit:
    """A marker cluster's rigid fit per frame (:func:`fit_cluster`).

    ``q`` (N, 4) cluster → world and ``p`` (N, 3) the cluster origin (the centroid of the
    reference shape), NaN where the frame has fewer than 3 markers and the gap is too long to
    fill; ``residual`` (N,) the RMS distance of the visible markers from the fitted shape (m),
    ``marker_residual`` (N, K) per marker; ``stretch`` (N,) the largest change of a marker-pair
    distance relative to the reference, in units of max(tol, RIGID_STRETCH × distance) (> 1: not
    rigid); ``visible`` (N,) markers seen; ``filled`` (N,) frames filled by splines;
    ``reference`` (K, 3) the shape in the cluster frame.
    """

    labels: list
    q: np.ndarray
    p: np.ndarray
    residual: np.ndarray
    marker_residual: np.ndarray
    stretch: np.ndarray
    visible: np.ndarray
    filled: np.ndarray
    reference: np.ndarray

    def rigidity(self, *, tol: float = RIGID_TOL_M) -> dict:
        """Summary of the fit residual: median and 95th percentile (mm), the fraction of frames
        that are not rigid (RMS residual above ``tol`` or ``stretch`` > 1) and the marker with the
        largest median residual in those frames."""
        fin = np.isfinite(self.residual)
        r = self.residual[fin]
        bad = (r > tol) | (self.stretch[fin] > 1)
        # the worst marker: largest median residual over the non-rigid frames (all frames if none)
        rows = self.marker_residual[np.flatnonzero(fin)[bad]] if bad.any() else self.marker_residual
        seen = np.isfinite(rows).any(axis=0)
        mr = np.zeros(len(self.labels))
        if seen.any():
            mr[seen] = np.nanmedian(rows[:, seen], axis=0)
        worst = int(np.argmax(mr))
        return {"median_mm": float(np.median(r) * 1e3) if r.size else float("nan"),
                "p95_mm": float(np.percentile(r, 95) * 1e3) if r.size else float("nan"),
                "fraction_above_tol": float(np.mean(bad)) if r.size else 0.0, "tol_mm": tol * 1e3,
                "max_stretch": float(np.max(self.stretch[fin])) if r.size else 0.0,
                "worst_marker": self.labels[worst], "worst_marker_median_mm": float(mr[worst] * 1e3)}


def _kabsch(local: np.ndarray, M: np.ndarray, w: np.ndarray):
    """Rotations R (N,3,3) and origins p (N,3) with M[n,k] ≈ R[n] local[k] + p[n], weights w (N,K)."""
    sw = w.sum(axis=1)[:, None]
    lbar = (w @ local) / sw
    Mz = np.where(w[..., None] > 0, M, 0.0)
    mbar = np.einsum("nk,nkj->nj", w, Mz) / sw
    H = np.einsum("nk,nki,nkj->nij", w, local[None] - lbar[:, None], Mz - mbar[:, None])
    U, _, Vt = np.linalg.svd(H)
    V, Ut = np.transpose(Vt, (0, 2, 1)), np.transpose(U, (0, 2, 1))
    d = np.sign(np.linalg.det(V @ Ut))
    D = np.zeros((len(d), 3, 3))
    D[:, 0, 0] = 1
    D[:, 1, 1] = 1
    D[:, 2, 2] = np.where(d == 0, 1.0, d)
    R = V @ D @ Ut
    p = mbar - np.einsum("nij,nj->ni", R, lbar)
    return R, p


def _axes(ref: np.ndarray) -> np.ndarray:
    """The cluster frame of a shape: X from marker 0 to 1, Z normal to the plane of 0, 1, 2."""
    X = ref[1] - ref[0]
    X = X / np.linalg.norm(X)
    Z = np.cross(X, ref[2] - ref[0])
    if np.linalg.norm(Z) < 1e-9:
        raise ParameterError("marker cluster: the first three markers are collinear")
    Z /= np.linalg.norm(Z)
    return np.stack([X, np.cross(Z, X), Z], axis=1)


def fit_cluster(markers, *, rate: float | None = None, labels=None, reference=None, max_gap_s: float = MAX_GAP_S,
                edge_trim_s: float = EDGE_TRIM_S, min_markers: int = 3, tol: float = RIGID_TOL_M) -> ClusterFit:
    """Fit a rigid marker cluster to every frame (see the module docstring).

    Parameters
    ----------
    markers : np.ndarray [shape=(N, K, 3)]
        Marker positions (m), NaN = not seen; K ≥ 3.
    rate : float, optional
        Frame rate (Hz); needed to fill gaps of up to ``max_gap_s`` (without it no gap is filled).
    labels : list of str, optional
        Marker names for the messages.
    reference : np.ndarray [shape=(K, 3)], optional
        The cluster's shape in any frame (default: the median shape over the frames where every
        marker is seen, after aligning them).
    max_gap_s : float
        Longest gap (fewer than ``min_markers`` markers seen) filled by cubic splines.
    edge_trim_s : float
        Marker samples this close to one of the marker's dropouts are discarded first (needs ``rate``).
    tol : float
        Rigidity tolerance (m) of ``stretch``.

    Returns
    -------
    ClusterFit

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> shape = rng.normal(size=(4, 3)) * 0.05
    >>> M = np.repeat(shape[None], 100, axis=0) + np.linspace(0, 1, 100)[:, None, None]
    >>> M[40:50, 1] = np.nan            # one marker missing: the other three carry the frame
    >>> M[60:64] = np.nan               # all missing for 4 frames: with the 2 trimmed samples on
    >>> f = fit_cluster(M, rate=100.0)       # each side (edge_trim_s), 8 frames are spline-filled
    >>> bool(np.isfinite(f.p).all()), int(f.filled.sum()), float(np.nanmax(f.residual)) < 1e-9
    (True, 8, True)
    """
    M = np.asarray(markers, dtype=float)
    if M.ndim != 3 or M.shape[1] < 3 or M.shape[2] != 3:
        raise ParameterError(f"marker cluster: expected markers of shape (frames, K≥3, 3), got {M.shape}")
    N, K, _ = M.shape
    labels = list(labels) if labels is not None else [f"marker {k}" for k in range(K)]
    vis = np.all(np.isfinite(M), axis=2)
    trim = int(round(edge_trim_s * rate)) if rate is not None and edge_trim_s > 0 else 0
    if trim and not vis.all():
        from scipy.ndimage import binary_dilation

        near = binary_dilation(~vis, structure=np.ones((2 * trim + 1, 1), bool)) & vis
        M = np.where(near[..., None], np.nan, M)
        vis &= ~near
    if reference is None:
        full = np.flatnonzero(vis.all(axis=1))
        if full.size == 0:
            raise ParameterError(f"marker cluster {'+'.join(labels)}: no frame in which all its markers are seen "
                                 "(drop the missing marker from the group)")
        ref = M[full[0]]
        for _ in range(3):  # median shape: align every complete frame to the current shape; the
            R, p = _kabsch(ref, M[full], np.ones((full.size, K)))  # median ignores mislabelled frames
            ref = np.median(np.einsum("nji,nkj->nki", R, M[full] - p[:, None]), axis=0)
    else:
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (K, 3):
            raise ParameterError(f"marker cluster: reference must be ({K}, 3), got {ref.shape}")
    local = (ref - ref.mean(axis=0)) @ _axes(ref)  # the shape in the cluster frame, origin at its centroid
    nvis = vis.sum(axis=1)
    ok = nvis >= max(3, int(min_markers))
    q = np.full((N, 4), np.nan)
    p = np.full((N, 3), np.nan)
    res_k = np.full((N, K), np.nan)
    if ok.any():
        R, pp = _kabsch(local, M[ok], vis[ok].astype(float))
        q[ok] = rot.from_matrix(R)
        p[ok] = pp
        fitted = np.einsum("nij,kj->nki", R, local) + pp[:, None]
        d = np.linalg.norm(fitted - M[ok], axis=2)
        res_k[ok] = np.where(vis[ok], d, np.nan)
    res = np.full(N, np.nan)
    if ok.any():
        res[ok] = np.sqrt(np.nanmean(res_k[ok] ** 2, axis=1))
    stretch = np.zeros(N)
    for i in range(K):
        for j in range(i + 1, K):
            d0 = np.linalg.norm(local[i] - local[j])
            with np.errstate(invalid="ignore"):
                dev = np.abs(np.linalg.norm(M[:, i] - M[:, j], axis=1) - d0) / max(tol, RIGID_STRETCH * d0)
            stretch = np.fmax(stretch, np.where(np.isfinite(dev), dev, 0.0))
    filled = np.zeros(N, dtype=bool)
    if rate is not None and max_gap_s > 0 and ok.sum() >= 4 and not ok.all():
        filled = _fill_gaps(q, p, ok, int(np.floor(max_gap_s * rate + 1e-9)), M, vis, local)
    return ClusterFit(labels, q, p, res, res_k, stretch, vis.sum(axis=1), filled, local)


def _fill_gaps(q, p, ok, max_len, M, vis, local):
    """Fill interior runs of ``~ok`` up to ``max_len`` frames (in place): the pose by cubic splines
    through the fitted frames, then, where two markers are still seen, turned and shifted so that
    those two sit where they were seen (only the twist about their axis is interpolated)."""
    from scipy.interpolate import CubicSpline

    t = np.flatnonzero(ok)
    qc = rot.canonicalize_sequence(q[ok])
    sp_p, sp_q = CubicSpline(t, p[ok], axis=0), CubicSpline(t, qc, axis=0)
    filled = np.zeros(len(ok), dtype=bool)
    for a, b in _runs(~ok):
        if a == 0 or b == len(ok) or b - a > max_len:
            continue  # gaps at the ends are not extrapolated; long gaps stay NaN
        u = np.arange(a, b)
        p[a:b] = sp_p(u)
        q[a:b] = rot.normalize(sp_q(u))
        filled[a:b] = True
        for n in u[vis[u].sum(axis=1) == 2]:
            i, j = np.flatnonzero(vis[n])
            li, lj = rot.rotate(q[n], local[i]) + p[n], rot.rotate(q[n], local[j]) + p[n]
            dq = rot.from_two_vectors(lj - li, M[n, j] - M[n, i])
            q[n] = rot.normalize(rot.multiply(dq, q[n]))
            p[n] = 0.5 * (M[n, i] + M[n, j]) - rot.rotate(q[n], 0.5 * (local[i] + local[j]))
    return filled


def marker_frame(markers, reference=None) -> tuple[np.ndarray, np.ndarray]:
    """A rigid sensor frame from ≥3 markers per frame: orientation (N,4) and origin (N,3).

    The frame is that of :func:`fit_cluster` (origin at the centroid of the reference shape,
    X from marker 0 to marker 1, Z normal to the plane of markers 0, 1, 2, Y = Z × X); every
    frame is fitted by least squares (Kabsch) to the markers seen in it — any 3 or more, so more
    markers average out their noise. Frames with fewer than 3 markers give NaN (no gap filling
    here; :func:`fit_cluster` fills short gaps).
    """
    f = fit_cluster(markers, rate=None, reference=reference)
    return f.q, f.p


def _placement(spec):
    """(labels, offset (3,) m, rotation (4,) sensor → cluster) of a marker-group entry: a list of
    labels or ``{"markers": [...], "offset": [x, y, z], "rotation": [w, x, y, z] | [rx, ry, rz]}``."""
    if isinstance(spec, dict):
        if "markers" not in spec:
            raise ParameterError(f"marker group {spec!r}: needs a 'markers' list")
        labels = list(spec["markers"])
        off = np.asarray(spec.get("offset", [0.0, 0.0, 0.0]), dtype=float)
        r = np.asarray(spec.get("rotation", [1.0, 0.0, 0.0, 0.0]), dtype=float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ParameterError(f"marker group {labels}: 'offset' must be 3 numbers (metres, cluster frame)")
        if r.shape == (3,):
            r = rot.from_rotvec(r)  # axis-angle: axis × angle in radians
        elif r.shape == (4,) and np.isfinite(r).all() and np.linalg.norm(r) > 0:
            r = rot.normalize(r)
        else:
            raise ParameterError(f"marker group {labels}: 'rotation' must be a quaternion [w, x, y, z] or an "
                                 "axis-angle vector [rx, ry, rz] (radians)")
        return labels, off, r
    return list(spec), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])


def simulate_imu_from_markers(markers, rate: float, groups: dict, *, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
                              gravity: float = GRAVITY, earth_field=EARTH_FIELD, noise=None, rng=None,
                              meta=None, max_gap_s: float = MAX_GAP_S, rigid_tol: float = RIGID_TOL_M,
                              rigid_fraction: float = RIGID_FRACTION, edge_trim_s: float = EDGE_TRIM_S) -> ImuStream:
    """Virtual IMUs from optical markers (thesis §3.4: sensors built from C3D markers).

    ``markers`` is a :class:`~motionfusion.io.c3d.MarkerData`; ``groups`` maps a sensor name to
    the labels of ≥3 markers on one segment, e.g. ``{"forearm_l": ["LELB", "LWRA", "LFRM"]}``, or
    to ``{"markers": [...], "offset": [x, y, z], "rotation": [w, x, y, z]}`` placing the sensor
    in the cluster frame (:func:`estimate_sensor_placement` estimates both). Each cluster is
    fitted by :func:`fit_cluster` (gaps ≤ ``max_gap_s`` filled; frames of a longer gap give NaN
    for that sensor only) and low-passed on its own; a non-rigid cluster (RMS residual >
    ``rigid_tol`` in more than ``rigid_fraction`` of its frames) raises a :class:`RigidityWarning`.
    ``meta["marker_fit"]`` holds each cluster's residual summary (:meth:`ClusterFit.rigidity`).

    Parameters
    ----------
    markers : MarkerData
        Positions (N, M, 3) in metres, z up, NaN = not seen.
    rate : float
        Hz.
    groups : dict
        sensor name → marker labels, or → ``{"markers", "offset", "rotation"}``.
    smooth_hz, max_gap_s, rigid_tol, rigid_fraction, edge_trim_s
        See the module docstring (defaults 10 Hz, 0.2 s, 10 mm, 5 %, 0.015 s).

    Returns
    -------
    ImuStream
        One sensor per group, frame F_GO; NaN where a group's gap was too long to fill.

    Examples
    --------
    >>> from motionfusion.io.c3d import MarkerData
    >>> t = np.arange(200)[:, None, None] / 100.0
    >>> shape = np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    >>> M = shape[None] + np.concatenate([0.2 * np.sin(2 * np.pi * t), 0 * t, 1 + 0 * t], axis=2)
    >>> M[50:60, 0] = np.nan                       # one marker missing: three carry the frame
    >>> s = simulate_imu_from_markers(MarkerData(["a", "b", "c", "d"], M, 100.0), 100.0, {"box": ["a", "b", "c", "d"]})
    >>> bool(np.isfinite(s.acc).all()), round(float(np.abs(s.acc[20:-20, 0, 0]).max()), 1)  # 0.2 m·(2π/s)²
    (True, 7.9)
    """
    import warnings

    qs, ps, fits, places = [], [], {}, {}
    for name, spec in groups.items():
        labels, off, rq = _placement(spec)
        idx = [markers.index(lab) for lab in labels]
        f = fit_cluster(markers.positions[:, idx], rate=rate, labels=labels, max_gap_s=max_gap_s,
                        edge_trim_s=edge_trim_s, tol=rigid_tol)
        rg = f.rigidity(tol=rigid_tol)
        fits[name] = rg | {"filled_frames": int(f.filled.sum()), "missing_frames": int(np.isnan(f.p[:, 0]).sum())}
        if rg["fraction_above_tol"] > rigid_fraction:
            warnings.warn(f"marker cluster {name} ({'+'.join(labels)}) is not rigid in {rg['fraction_above_tol']:.0%} "
                          f"of the frames (RMS fit residual above {rigid_tol * 1e3:.0f} mm or a marker pair "
                          f"stretched by more than max({rigid_tol * 1e3:.0f} mm, {RIGID_STRETCH:.0%}); largest "
                          f"stretch {rg['max_stretch']:.1f}×); marker {rg['worst_marker']} moves most "
                          f"(median residual {rg['worst_marker_median_mm']:.1f} mm there) — mislabelled or loose?", RigidityWarning,
                          stacklevel=2)
        qs.append(rot.multiply(f.q, rq))
        ps.append(f.p + rot.rotate(f.q, off))
        places[name] = {"offset_m": off.tolist(), "rotation": rq.tolist()}
    stream = imu_from_trajectory(np.stack(qs, 1), np.stack(ps, 1), rate, list(groups), smooth_hz=smooth_hz,
                                 gravity=gravity, earth_field=earth_field,
                                 meta={"source": markers.meta.get("source"),
                                       "marker_groups": {k: _placement(v)[0] for k, v in groups.items()},
                                       "sensor_placement": places, "marker_fit": fits, "max_gap_s": max_gap_s,
                                       **(meta or {})})
    if noise is not None:
        stream = noise.apply(stream, rng if rng is not None else np.random.default_rng(0))
    return stream


@dataclass
class Placement:
    """A sensor's place on its marker cluster (:func:`estimate_sensor_placement`).

    ``offset`` (3,) m in the cluster frame, ``rotation`` (4,) sensor → cluster; ``rms_before``
    and ``rms_after`` the residual (m/s²) of the accelerometer model with the sensor at the
    centroid (best rotation only) and at ``offset``; ``frames`` used.
    """

    offset: np.ndarray
    rotation: np.ndarray
    rms_before: float
    rms_after: float
    frames: int

    def as_group(self, labels) -> dict:
        """The marker-group entry for a layout JSON."""
        return {"markers": list(labels), "offset": [round(float(v), 5) for v in self.offset],
                "rotation": [round(float(v), 6) for v in self.rotation]}


def _wahba(a: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Rotation R minimizing Σ‖R a_t − f_t‖² (a, f: (T, 3))."""
    U, _, Vt = np.linalg.svd(f.T @ a)
    d = np.sign(np.linalg.det(U @ Vt))
    return U @ np.diag([1.0, 1.0, d or 1.0]) @ Vt


def estimate_sensor_placement(markers, imu_acc, rate: float, *, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
                              gravity: float = GRAVITY, max_gap_s: float = MAX_GAP_S, iterations: int = 50,
                              tol: float = 1e-7, frames=None) -> Placement:
    """Lever arm and mounting rotation of a real IMU on a marker cluster, from its accelerometer.

    A sensor at ``r`` (cluster frame) on a cluster with orientation R_c and origin p_c reads

    .. math:: a_\\mathrm{imu} = R_m^T R_c^T (\\ddot p_c + \\ddot R_c r + g),

    (:math:`\\ddot R_c r = \\alpha \\times r' + \\omega \\times (\\omega \\times r')`, r' = R_c r),
    linear in ``r`` for a fixed mounting rotation R_m (sensor → cluster). Alternating least
    squares: R_m by Wahba's problem (SVD) given r, then r by linear least squares given R_m,
    until r changes less than ``tol``. Derivatives as in the simulation (second differences after
    the ``smooth_hz`` low-pass, default 10 Hz as the simulation, which is applied to the IMU too).

    Bias: the lever-arm regressor R̈_c is a second difference of marker-derived orientations,
    and its noise pulls ``r`` towards 0 (errors in variables): on a 6 cm cluster with 1 mm marker
    noise, a 10 Hz fit finds ~60 % of a 10 cm lever arm, a 6 Hz fit ~95 %. On the Kiel trial
    (held-out half) 10 Hz predicted better than 6 Hz for most sensors, so it stays the default;
    lower ``smooth_hz`` for small or noisy clusters. ``frames`` lets you fit on one part of a
    recording and check on another.

    Parameters
    ----------
    markers : np.ndarray [shape=(N, K, 3)]
        The cluster's marker positions (m), z up, on the IMU's time grid.
    imu_acc : np.ndarray [shape=(N, 3)]
        The real accelerometer (m/s²), same frames.
    rate : float
        Hz.
    frames : index array or slice, optional
        Use only these frames for the fit (default: all with data).

    Returns
    -------
    Placement

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(400) / 100
    >>> shape = rng.normal(size=(4, 3)) * 0.05
    >>> qc = rot.from_rotvec(np.stack([np.sin(2 * t), 0.5 * np.cos(3 * t), 0.3 * t], 1))
    >>> pc = np.stack([np.sin(t), 0.2 * t, 1 + 0.1 * np.sin(5 * t)], 1)
    >>> M = rot.rotate(qc[:, None], shape[None] - shape.mean(0)) + pc[:, None]
    >>> f = fit_cluster(M, rate=100.0)
    >>> r_true, q_m = np.array([0.02, -0.08, 0.05]), rot.from_rotvec([0.3, -0.2, 1.0])
    >>> s = imu_from_trajectory(rot.multiply(f.q, q_m)[:, None], (f.p + rot.rotate(f.q, r_true))[:, None],
    ...                         100.0, ["x"], smooth_hz=None)
    >>> est = estimate_sensor_placement(M, s.acc[:, 0], 100.0, smooth_hz=None)
    >>> np.round(est.offset, 3).tolist(), bool(est.rms_after < 1e-6 < est.rms_before)
    ([0.02, -0.08, 0.05], True)
    """
    f = fit_cluster(markers, rate=rate, max_gap_s=max_gap_s)
    a = np.asarray(imu_acc, dtype=float)
    if a.shape != (f.p.shape[0], 3):
        raise ParameterError(f"imu_acc must be ({f.p.shape[0]}, 3) like the markers' frames, got {a.shape}")
    q, p = rot.canonicalize_sequence(f.q), f.p
    if smooth_hz:
        p = _lowpass(p, rate, smooth_hz)
        q = rot.normalize(_lowpass(q, rate, smooth_hz))
        a = _lowpass(a, rate, smooth_hz)
    dt = 1.0 / rate
    R = rot.to_matrix(q)
    pdd = _second_derivative(p, dt)
    Rdd = _second_derivative(R, dt)
    g = np.array([0.0, 0.0, gravity])
    Rt = np.transpose(R, (0, 2, 1))
    f0 = np.einsum("nij,nj->ni", Rt, pdd + g)  # specific force at the origin, cluster frame
    A = Rt @ Rdd  # lever-arm term: f = f0 + A r
    ok = np.all(np.isfinite(f0), 1) & np.all(np.isfinite(A), (1, 2)) & np.all(np.isfinite(a), 1)
    ok[:2] = ok[-2:] = False  # the repeated end samples of the second difference
    if frames is not None:  # e.g. a training half, to check the placement on the other half
        sel = np.zeros_like(ok)
        sel[frames] = True
        ok &= sel
    if ok.sum() < 10:
        raise ParameterError(f"estimate_sensor_placement: only {int(ok.sum())} frames with markers and IMU data")
    f0, A, a = f0[ok], A[ok], a[ok]
    r = np.zeros(3)
    Rm = _wahba(a, f0)
    rms0 = float(np.sqrt(np.mean(np.sum((a @ Rm.T - f0) ** 2, 1))))
    for _ in range(int(iterations)):
        Rm = _wahba(a, f0 + A @ r)
        b = a @ Rm.T - f0
        r_new = np.linalg.lstsq(A.reshape(-1, 3), b.reshape(-1), rcond=None)[0]
        done = np.linalg.norm(r_new - r) < tol
        r = r_new
        if done:
            break
    Rm = _wahba(a, f0 + A @ r)
    rms1 = float(np.sqrt(np.mean(np.sum((a @ Rm.T - f0 - A @ r) ** 2, 1))))
    return Placement(r, rot.from_matrix(Rm), rms0, rms1, int(ok.sum()))
