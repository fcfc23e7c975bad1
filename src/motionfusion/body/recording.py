"""Synthetic depth recordings with exact ground truth (thesis ch. 5–6 test material).

A motion (HDM05/CMU, any skeleton) is resampled to the camera's frame rate, retargeted onto the
body model of a given shape φ (:mod:`motionfusion.body.retarget`), skinned, and rendered by the
numba z-buffer (:mod:`motionfusion.sensors.raster`) through a depth-camera model with an optional
sensor-noise model (:mod:`motionfusion.sensors.depth_noise`); virtual IMUs can be simulated on
the same body. A :class:`Recording` is a :class:`~motionfusion.sensors.depth_sequence.DepthSequence`
(what the sensor delivers) plus the ground truth.

What is rendered
----------------
* the **full** mesh of the body (13.5 k vertices) by default — trackers fit the decimated one, so
  the test material is not the tracker's own model (``mesh="decimated"`` renders that instead);
* or a subject's own body (``--body``): a rest-pose OBJ/PLY mesh with the full mesh's vertex
  order (skinned with the model's weights; its skeleton is that of the φ closest to it in the
  least-squares sense), or a shape file with ``/shape/phi`` (:func:`read_body`);
* with ``floor`` the floor plane z = 0 (so floor removal has something to remove).

Clock: frames are rendered at ``rate`` (default: the camera preset's rate, Kinect v1 30 Hz,
:data:`~motionfusion.sensors.depth_camera.PRESET_RATES`), the motion resampled to it
(:meth:`Motion.resample`: slerp). Depth frame n is at t = n / rate. Virtual IMUs are simulated on
the motion at its **own** rate (an IMU samples faster than a depth camera); sample k is at
t = k / imu.rate, both clocks start at 0. They are what a real recording holds
(:func:`~motionfusion.sensors.imu_realism.realistic_imu`): acc/gyr/mag with the sensor noise
model, and orientations q (sensor → ENU) re-estimated from them by our filter, not the exact ones.

Memory: :func:`render_to_file` renders frame by frame into pre-sized, frame-chunked HDF5
datasets and never holds more than one frame (plus the pose channels and joints of all frames:
≈ 1 kB per frame); :func:`render_recording` keeps everything in memory (short clips, tests).

File layout (project container; ``motion`` and ``imu`` groups as in :mod:`motionfusion.io.hdf5`,
``/depth`` as in :mod:`motionfusion.io.depth`)::

    /motion                the body-skeleton motion at the depth rate (truth channels)
    /imu                   virtual IMUs (optional), at the motion's own rate
    /depth                 attrs: camera, fx, fy, cx, cy, width, height, near, far, pose_q (w,x,y,z
                                  camera → world), pose_t [m], rate [Hz], meta (JSON), and for
                                  recordings noise, seed, floor
        depth    (N, H, W) uint16, units "mm", 0 = no measurement (as Kinect recordings)
        truth/             attrs: mesh (what was rendered: full | decimated | custom), body (source)
            shape        (R,)          φ of the body
            channels     (N, C)        pose parameters of the body skeleton [rad, m]
            joints       (N, B, 3)     joint positions [m]
            vertices     (N, P, 3)     float32, posed DECIMATED mesh [m] (the trackers' mesh)
            visibility   (N, 5)        fraction of each body part's decimated-mesh vertices that are
                                   visible (within 2 cm of the rendered surface, :func:`_part_visibility`)
            part_names   (5,)          names of the visibility columns
            depth_ideal  (N, H, W)     uint16 mm, noise-free depth

Drawing (previews, body views) lives in :mod:`motionfusion.viz.depth`; this module returns data.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..motion import Motion
from ..progress import track
from ..sensors.depth_camera import (CAMERA_ALIASES, CameraIntrinsics, CameraPose, depth_to_mm, look_at,
                                    points_to_pixels)
from ..sensors.depth_noise import NOISES, noise_model, simulate_depth_sensor
from ..sensors.depth_sequence import DepthSequence
from ..sensors.imu import ImuStream
from ..sensors.raster import render_depth
from .model import PART_NAMES, BodyModel, skin_vertices
from .retarget import retarget

__all__ = ["Recording", "CameraPlacement", "render_recording", "render_to_file", "write_recording",
           "read_recording", "camera_intrinsics", "noise_model", "parse_shape", "read_body", "fit_shape_to_mesh",
           "body_views", "floor_mesh", "NOISES", "CAMERAS"]

CAMERAS = CAMERA_ALIASES  # short camera names (kinect1, kinect1-320, sr4000)
_CHUNK = 32  # frames posed at once (the skinning kernel is batched; memory stays ~ chunk × mesh)


def camera_intrinsics(name) -> CameraIntrinsics:
    """A camera by short name (``kinect1``, ``kinect1-320``, ``sr4000``), full preset name or
    intrinsics JSON file (:func:`motionfusion.io.depth.read_intrinsics`)."""
    from ..io.depth import read_intrinsics

    return read_intrinsics(name)


@dataclass
class CameraPlacement:
    """Where the camera stands relative to the body (used when no explicit pose is given).

    ``azimuth_deg`` 0 puts the camera in front of the body (facing it, as at the first frame with
    a pose), 90 to its left side, −90 (or 270) to its right, 180 behind it; angles turn counter-
    clockwise seen from above. ``distance`` is horizontal, from the body's mean root position;
    ``height`` is the camera's height above the floor; it looks at ``target_height`` above the
    mean root position.
    """

    azimuth_deg: float = 0.0
    distance: float = 3.2
    height: float = 1.1
    target_height: float = 0.95

    def __post_init__(self):
        if not math.isfinite(self.azimuth_deg):
            raise ParameterError(f"--camera-azimuth: expected a finite angle in degrees, got {self.azimuth_deg}")
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise ParameterError(f"--camera-distance: expected a distance > 0 m, got {self.distance}")
        for k in ("height", "target_height"):
            if not math.isfinite(getattr(self, k)):
                raise ParameterError(f"camera {k}: expected a finite height in metres, got {getattr(self, k)}")


@dataclass
class Recording:
    """A rendered depth recording: the sensor's :class:`DepthSequence` plus ground truth.

    ``depth_ideal`` (N, H, W) metres and ``vertices`` (N, P, 3) may be lazily read array-likes
    (:func:`read_recording`); ``joints`` (N, B, 3), ``visibility`` (N, 5) and ``motion`` (the
    body-skeleton motion at the depth rate) are in memory.
    """

    sequence: DepthSequence
    depth_ideal: np.ndarray
    shape: np.ndarray
    motion: Motion
    joints: np.ndarray
    vertices: np.ndarray
    visibility: np.ndarray
    imu: ImuStream | None = None
    meta: dict = field(default_factory=dict)

    @property
    def depth(self):
        """The sensor's depth frames (N, H, W) in metres, NaN = none (``sequence.depth``)."""
        return self.sequence.depth

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.sequence.intrinsics

    @property
    def pose(self) -> CameraPose:
        return self.sequence.pose

    @property
    def rate(self) -> float:
        return self.sequence.rate

    def __len__(self) -> int:
        return len(self.sequence)


def floor_mesh(center, *, half: float = 8.0):
    """Two triangles of the floor plane z = 0 around ``center`` (counter-clockwise seen from above)."""
    cx, cy = float(center[0]), float(center[1])
    V = np.array([[cx - half, cy - half, 0.0], [cx + half, cy - half, 0.0], [cx + half, cy + half, 0.0],
                  [cx - half, cy + half, 0.0]])
    return V, np.array([[0, 1, 2], [0, 2, 3]])


# ------------------------------------------------------------------------------------ bodies
def fit_shape_to_mesh(body: BodyModel, vertices) -> np.ndarray:
    """φ whose full mesh M₀ + Φφ is closest (least squares over all vertices) to a rest-pose mesh
    with the full mesh's vertex order, (P, 3) metres."""
    V = np.asarray(vertices, dtype=float)
    m = body.full
    if V.shape != m.mean.shape:
        raise ParameterError(f"body mesh: expected {m.n_vertices} vertices in the full mesh's order, got {V.shape[0]}")
    A = m.basis.reshape(-1, body.n_shape)
    phi, *_ = np.linalg.lstsq(A, (V - m.mean).reshape(-1), rcond=None)
    return phi


def read_body(spec, body: BodyModel):
    """A subject's body for rendering: ``(phi, rest_vertices or None, description)``.

    ``spec`` is an OBJ/PLY rest-pose mesh with the full mesh's vertex order (metres, the model's
    rest pose and facing; φ is fitted to it for the skeleton, the mesh itself is skinned) or an
    HDF5 shape file whose ``/shape/phi`` holds φ (written by the shape fit).
    """
    from ..io._text import fmt_suffix

    p = Path(spec)
    ext = fmt_suffix(p)
    if ext in (".obj", ".ply"):
        from ..io.pointcloud import read_mesh_vertices

        V = read_mesh_vertices(p)
        if V.shape[0] != body.full.n_vertices:
            raise FormatError(p, f"{V.shape[0]} vertices; --body needs a mesh with the full body mesh's "
                                 f"{body.full.n_vertices} vertices in its order (e.g. one written from a shape fit)")
        if not np.all(np.isfinite(V)):
            raise FormatError(p, "mesh vertices must be finite")
        phi = fit_shape_to_mesh(body, V)
        res = float(np.sqrt(np.mean(np.sum((V - body.shape(phi, mesh="full")) ** 2, axis=1))))
        return phi, V, f"{p.name} (mesh; φ fit RMS {res * 1000:.1f} mm)"
    if ext in (".h5", ".hdf5"):
        from ..io.hdf5 import open_hdf5

        with open_hdf5(p, "a shape file with /shape/phi") as f:
            if "shape/phi" not in f:
                raise FormatError(p, f"no /shape/phi dataset (has: {', '.join(f.keys()) or 'nothing'})")
            phi = np.asarray(f["shape/phi"][()], dtype=float).reshape(-1)
        if phi.size > body.n_shape:
            raise FormatError(p, f"/shape/phi has {phi.size} components, the body model {body.n_shape}")
        if not np.all(np.isfinite(phi)):
            raise FormatError(p, "/shape/phi holds non-finite values")
        out = np.zeros(body.n_shape)
        out[:phi.size] = phi
        return out, None, f"{p.name} (φ)"
    raise FormatError(p, f"--body: expected an .obj/.ply rest-pose mesh or an .h5 shape file, got {ext or 'no extension'!r}")


#: Largest |σ| that ``--shape`` accepts: the PCA is built from real bodies, far beyond them the
#: linear model extrapolates into shapes that are no body (a 12 m tall one at +99σ).
MAX_SHAPE_SIGMA = 5.0


def parse_shape(text: str | None, body: BodyModel) -> np.ndarray:
    """``--shape``: comma-separated values in standard deviations of the first PCA components
    (``"2,-1"`` = +2σ on component 1, −1σ on component 2), or a ``.npy`` file with raw φ."""
    if not text:
        return np.zeros(body.n_shape)
    if text.endswith(".npy"):
        phi = body._phi(np.load(text))
        if not np.all(np.isfinite(phi)):
            raise ParameterError(f"--shape: {text} holds non-finite values")
        return phi
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"--shape: expected comma-separated numbers (σ units) or a .npy file, got {text!r}") from None
    if not all(np.isfinite(vals)):
        raise ParameterError(f"--shape: values must be finite, got {text!r}")
    if len(vals) > body.n_shape:
        raise ParameterError(f"--shape: {len(vals)} values, the model has {body.n_shape} components")
    if max(map(abs, vals), default=0.0) > MAX_SHAPE_SIGMA:
        raise ParameterError(f"--shape: values are standard deviations of the model's bodies; |σ| > "
                             f"{MAX_SHAPE_SIGMA:g} is no human body (got {text!r}; +99σ is a 12 m giant)")
    phi = np.zeros(body.n_shape)
    phi[:len(vals)] = np.asarray(vals) * body.shape_std[:len(vals)]
    return phi


def body_views(body: BodyModel, phi=None, *, width: int = 320) -> list[tuple[str, np.ndarray]]:
    """Front and side depth images (metres) of the body in its standard pose: [(name, (H, W))]."""
    V = body.shape(phi)
    faces = body.mesh("decimated").faces
    c = V.mean(axis=0)
    intr = CameraIntrinsics.from_fov(width, int(width * 1.5), 30.0, name="show")
    out = []
    for d, name in (([1.0, 0, 0], "front"), ([0, 1.0, 0], "side")):
        z, _ = render_depth(V, faces, intr, look_at(c + np.asarray(d) * 4.5, c))
        out.append((name, z))
    return out


# ------------------------------------------------------------------------------------ camera
def _facing_camera(body: BodyModel, J: np.ndarray, distance: float = 3.2, height: float = 1.1,
                   azimuth_deg: float = 0.0, target_height: float = 0.95) -> CameraPose:
    """Camera pose for a :class:`CameraPlacement` given the joint positions (N, B, 3) of the motion."""
    lf, rf = body.bone_index("lfemur"), body.bone_index("rfemur")
    ok = np.nonzero(np.all(np.isfinite(J[:, [0, lf, rf]]), axis=(1, 2)))[0]
    if ok.size == 0:
        raise ParameterError("render: every frame of the motion is NaN; cannot place the camera")
    f0 = ok[0]  # the first frame with a pose (NaN frames stay NaN)
    left = J[f0, lf] - J[f0, rf]
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    fwd[2] = 0.0
    fwd = fwd / (np.linalg.norm(fwd) or 1.0)
    a = math.radians(azimuth_deg)
    c, s = math.cos(a), math.sin(a)
    d = np.array([c * fwd[0] - s * fwd[1], s * fwd[0] + c * fwd[1], 0.0])
    root = np.nanmean(J[:, 0], axis=0)
    target = np.array([root[0], root[1], target_height])
    eye = target + distance * d
    eye[2] = height
    return look_at(eye, target)


# ------------------------------------------------------------------------------------ rendering
@dataclass
class _Setup:
    intr: CameraIntrinsics
    pose: CameraPose
    rate: float
    phi: np.ndarray
    bm: Motion
    joints: np.ndarray
    rest: np.ndarray
    rest_dec: np.ndarray
    faces: np.ndarray
    parts: np.ndarray
    noise: object
    floor: tuple | None
    imu: ImuStream | None
    meta: dict


def _setup(motion, body, phi, camera, noise, camera_pose, placement, imu, seed, mesh, floor, rate, body_vertices,
           body_source) -> _Setup:
    from ..io.depth import camera_rate

    if motion.n_frames == 0:
        raise ParameterError(f"render: the motion {motion.name!r} has no frames")
    intr = camera_intrinsics(camera)
    model = noise_model(noise)
    if mesh not in ("full", "decimated"):
        raise ParameterError(f"mesh must be 'full' or 'decimated', got {mesh!r}")
    if rate is None:
        rate = camera_rate(camera) or motion.rate
    if not (np.isfinite(rate) and rate > 0):
        raise ParameterError(f"--rate: expected a frame rate > 0 Hz, got {rate!r}")
    rate = float(rate)
    phi = body._phi(phi)
    # a BVH's "Frame Time: 0.0333333" is 30.00003 Hz: that is the camera's 30 Hz, not a reason to
    # resample (which blurred every frame by slerp and dropped the last one)
    m = motion if math.isclose(rate, motion.rate, rel_tol=1e-5) else motion.resample(rate)
    bm = retarget(m, body, phi)
    _, J = body.skeleton(phi).forward_kinematics(bm.channels)
    if camera_pose is None:
        pl = placement or CameraPlacement()
        camera_pose = _facing_camera(body, J, pl.distance, pl.height, pl.azimuth_deg, pl.target_height)
    if body_vertices is not None:
        rest = np.asarray(body_vertices, dtype=float)
        if rest.shape != body.full.mean.shape:
            raise ParameterError(f"body_vertices: expected the full mesh's {body.full.n_vertices} vertices, "
                                 f"got {rest.shape}")
        rest_dec = body.barycentric_map @ rest
        mesh_used = "custom"
    else:
        rest, rest_dec, mesh_used = body.shape(phi, mesh=mesh), body.shape(phi, mesh="decimated"), mesh
    mesh_obj = body.full if body_vertices is not None else body.mesh(mesh)
    fl = floor_mesh(np.nanmean(J[:, 0], axis=0)) if floor else None
    stream = None
    if imu:
        # as a real recording: raw acc/gyr/mag with the sensor noise model, q re-estimated from them
        # by our orientation filter (sensor → ENU; the world's +y is magnetic North)
        from ..sensors.imu_realism import realistic_imu

        stream = realistic_imu(bm if m is motion else retarget(motion, body, phi), sensors=imu,
                               rng=np.random.default_rng([int(seed), 6]))
    meta = {"camera": str(camera), "noise": noise, "seed": int(seed), "source": motion.meta.get("source", motion.name),
            "mesh": mesh_used, "floor": bool(floor), "body": body_source or "model (φ)",
            "motion_rate": float(motion.rate)}
    return _Setup(intr, camera_pose, rate, phi, bm, J, rest, rest_dec, mesh_obj.faces, mesh_obj.parts, model, fl,
                  stream, meta)


def _frames(s: _Setup, body: BodyModel, seed: int, progress):
    """Yield (n, noisy, ideal, visibility (5,), decimated vertices (Pd, 3)) frame by frame."""
    full = body.full if s.rest.shape[0] == body.full.n_vertices else body.decimated
    dec = body.decimated
    nf = s.faces.shape[0]
    if s.floor is not None:
        Vf, Ff = s.floor
        all_faces = np.concatenate([s.faces, Ff + s.rest.shape[0]])
    rng = np.random.default_rng(seed)
    ch = s.bm.channels
    N = ch.shape[0]
    it = iter(track(range(N), progress=progress, desc="rendering depth", unit="frame"))
    for a in range(0, N, _CHUNK):
        R, t, _, _ = body.bone_transforms(s.phi, ch[a:a + _CHUNK])
        V = skin_vertices(s.rest, full.skin_index, full.skin_weight, R, t)
        Vd = skin_vertices(s.rest_dec, dec.skin_index, dec.skin_weight, R, t)
        for k in range(V.shape[0]):
            n = next(it)
            if s.floor is not None:
                d, tri = render_depth(np.concatenate([V[k], Vf]), all_faces, s.intr, s.pose, cull_backfaces=True)
                tri = np.where(tri >= nf, -1, tri)
            else:
                d, tri = render_depth(V[k], s.faces, s.intr, s.pose, cull_backfaces=True)
            # a frame without a pose (NaN) has no visibility, not zero visibility
            vis = _part_visibility(Vd[k], d, s.intr, s.pose, dec) if np.isfinite(Vd[k]).any() \
                else np.full(len(PART_NAMES), np.nan)
            yield n, simulate_depth_sensor(d, s.intr, s.noise, rng), d, vis, Vd[k]
    for _ in it:  # close the progress bar
        pass


#: a decimated-mesh vertex is visible when it is at most this far behind the rendered surface [m]
VISIBILITY_TOLERANCE = 0.02


def _part_visibility(Vd, depth, intr, pose, mesh) -> np.ndarray:
    """Fraction of each part's decimated-mesh vertices that the camera sees (5,).

    A vertex is visible when its normal faces the camera, it projects into the image and it lies
    at most :data:`VISIBILITY_TOLERANCE` behind the rendered (noise-free) depth of its pixel. The
    decimated vertices lie on the full surface, so this is the same test whichever mesh was
    rendered and at any resolution (a triangle-id test misses full-mesh triangles smaller than a
    pixel).
    """
    from .model import vertex_normals

    parts = mesh.parts
    u, v, z = points_to_pixels(Vd, intr, pose)
    nrm = vertex_normals(Vd, mesh.faces, incidence=mesh.incidence)
    with np.errstate(invalid="ignore"):
        facing = np.sum(nrm * (pose.t - Vd), axis=1) > 0
        ok = facing & np.isfinite(u) & np.isfinite(v) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    seen = np.zeros(Vd.shape[0], bool)
    j, i = np.floor(u[ok]).astype(int), np.floor(v[ok]).astype(int)
    zr = depth[i, j]
    with np.errstate(invalid="ignore"):
        seen[np.flatnonzero(ok)] = ~(z[ok] > zr + VISIBILITY_TOLERANCE)  # NaN pixel (no surface): visible
    counts = np.bincount(parts, minlength=len(PART_NAMES)).astype(float)
    return np.bincount(parts, weights=seen, minlength=len(PART_NAMES)) / np.maximum(counts, 1)


def render_recording(motion: Motion, body: BodyModel, phi=None, *, camera="kinect1", noise: str = "structured-light",
                     camera_pose: CameraPose | None = None, placement: CameraPlacement | None = None,
                     imu: str | None = None, seed: int = 0, progress=False, mesh: str = "full",
                     floor: bool = True, rate: float | None = None, body_vertices=None,
                     body_source: str = "") -> Recording:
    """Render ``motion`` on the body of shape ``phi`` into an in-memory recording with ground truth.

    Parameters
    ----------
    motion : Motion
        Any skeleton; resampled to ``rate`` and retargeted onto the body.
    body : BodyModel
    phi : (R,) array, optional
        Body shape (None: the mean body).
    camera : str, Path or CameraIntrinsics
        Preset name (``kinect1``, ``kinect1-320``, ``sr4000``) or intrinsics JSON.
    noise : {"none", "structured-light", "tof"}
    camera_pose : CameraPose, optional
        Camera → world; default from ``placement`` (in front of the body, 3.2 m, 1.1 m high).
    imu : str, optional
        Virtual IMU layout to simulate (at the motion's own rate).
    mesh : {"full", "decimated"}
        Mesh rendered (truth vertices are always the decimated mesh's).
    floor : bool
        Render the floor plane z = 0 too.
    rate : float, optional
        Depth frame rate in Hz (default: the camera's, 30 Hz for the Kinect v1).
    body_vertices : (P, 3) array, optional
        A subject's own rest-pose full mesh (see :func:`read_body`), rendered instead of M_φ.
    progress : bool or callable

    Returns
    -------
    Recording
        Everything in memory: use :func:`render_to_file` for long clips.
    """
    s = _setup(motion, body, phi, camera, noise, camera_pose, placement, imu, seed, mesh, floor, rate, body_vertices,
               body_source)
    N = s.bm.n_frames
    H, W = s.intr.shape
    noisy, ideal = np.empty((N, H, W)), np.empty((N, H, W))
    vis = np.empty((N, len(PART_NAMES)))
    Vd = np.empty((N, s.rest_dec.shape[0], 3), dtype=np.float32)
    for n, z, d, v, vd in _frames(s, body, seed, progress):
        noisy[n], ideal[n], vis[n], Vd[n] = z, d, v, vd
    seq = DepthSequence(noisy, s.intr, rate=s.rate, pose=s.pose, meta=dict(s.meta))
    return Recording(seq, ideal, s.phi, s.bm, s.joints, Vd, vis, s.imu, s.meta)


# ------------------------------------------------------------------------------------ files
class _Writer:
    """Pre-sized, frame-chunked datasets of a recording file, filled frame by frame."""

    def __init__(self, f, intr, pose, rate, N, phi, motion, joints, n_dec, imu, meta):
        from ..io import hdf5
        from ..io.depth import create_depth_group, create_mm_dataset

        hdf5.write_motion_group(f, motion)
        if imu is not None:
            hdf5.write_imu_group(f, imu)
        g = create_depth_group(f, intr, n_frames=N, rate=rate, pose=pose, meta=meta)
        g.attrs["noise"] = str(meta.get("noise"))
        g.attrs["seed"] = int(meta.get("seed", 0))
        g.attrs["floor"] = bool(meta.get("floor", False))
        t = g.create_group("truth")
        t.attrs["mesh"] = str(meta.get("mesh", ""))
        t.attrs["body"] = str(meta.get("body", ""))
        t.create_dataset("shape", data=phi)
        t.create_dataset("channels", data=motion.channels).attrs["units"] = "rad, m (see /motion/channel_units)"
        t.create_dataset("joints", data=joints).attrs["units"] = "m"
        t.create_dataset("part_names", data=np.array(PART_NAMES, dtype=object), dtype=hdf5.STRING_DTYPE)
        self.depth = g["depth"]
        self.vertices = t.create_dataset("vertices", shape=(N, n_dec, 3), dtype=np.float32, chunks=(1, n_dec, 3),
                                         compression="gzip", compression_opts=4)
        self.vertices.attrs["units"] = "m"
        self.visibility = t.create_dataset("visibility", shape=(N, len(PART_NAMES)), dtype=float)
        self.visibility.attrs["units"] = "fraction of part vertices"
        self.ideal = create_mm_dataset(t, "depth_ideal", N, intr.shape)
        self.n_valid = 0

    def write(self, n, noisy, ideal, vis, vd):
        mm = depth_to_mm(noisy)
        self.n_valid += int(np.count_nonzero(mm))
        self.depth[n] = mm
        self.ideal[n] = depth_to_mm(ideal)
        self.visibility[n] = vis
        self.vertices[n] = vd


def render_to_file(path, motion: Motion, body: BodyModel, phi=None, *, force: bool = False, sources=(),
                   camera="kinect1", noise: str = "structured-light", camera_pose: CameraPose | None = None,
                   placement: CameraPlacement | None = None, imu: str | None = None, seed: int = 0,
                   progress=False, mesh: str = "full", floor: bool = True, rate: float | None = None,
                   body_vertices=None, body_source: str = "") -> Recording:
    """Render like :func:`render_recording` but stream every frame into the file at ``path``.

    Only one frame is in memory at a time (see the module docstring); the file appears when
    complete (atomic write). Returns the recording read back lazily (:func:`read_recording`) with
    ``meta["valid_fraction"]`` of the sensor's depth.
    """
    from ..io import hdf5

    s = _setup(motion, body, phi, camera, noise, camera_pose, placement, imu, seed, mesh, floor, rate, body_vertices,
               body_source)
    N = s.bm.n_frames
    with hdf5.create(path, force=force, sources=list(sources) or [s.meta.get("source", "")]) as f:
        w = _Writer(f, s.intr, s.pose, s.rate, N, s.phi, s.bm, s.joints, s.rest_dec.shape[0], s.imu, s.meta)
        for fr in _frames(s, body, seed, progress):
            w.write(*fr)
        f["depth"].attrs["valid_fraction"] = w.n_valid / float(N * s.intr.width * s.intr.height)
    rec = read_recording(path)
    rec.meta["valid_fraction"] = w.n_valid / float(N * s.intr.width * s.intr.height)
    return rec


def write_recording(path, rec: Recording, *, force: bool = False, sources=(), progress=False) -> None:
    """Write an in-memory (or lazily read) recording, frame by frame, atomically."""
    from ..io import hdf5

    N = len(rec)
    with hdf5.create(path, force=force, sources=list(sources) or [rec.meta.get("source", "")]) as f:
        meta = dict(rec.sequence.meta)
        meta.update(rec.meta)
        w = _Writer(f, rec.intrinsics, rec.pose, rec.rate, N, rec.shape, rec.motion, rec.joints,
                    np.shape(rec.vertices)[1], rec.imu, meta)
        for n in track(range(N), progress=progress, desc="writing recording", unit="frame"):
            w.write(n, rec.sequence.frame(n), np.asarray(rec.depth_ideal[n], dtype=float), rec.visibility[n],
                    rec.vertices[n])


class _H5Array:
    """A dataset read on access (the file is reopened per access, like :class:`H5DepthFrames`)."""

    def __init__(self, path, name):
        import h5py

        self.path, self.name = str(path), name
        with h5py.File(self.path, "r") as f:
            self.shape, self.dtype = f[name].shape, f[name].dtype
        self.ndim = len(self.shape)

    def __len__(self):
        return self.shape[0]

    def __getitem__(self, key):
        import h5py

        with h5py.File(self.path, "r") as f:
            return f[self.name][key]

    def __array__(self, dtype=None, copy=None):
        a = self[()]
        return a if dtype is None else a.astype(dtype)


def read_recording(path, *, lazy: bool = True) -> Recording:
    """A recording file (``motionfusion render``) as a :class:`Recording`.

    With ``lazy`` the depth frames, ideal depth and truth vertices are read on access (the file is
    reopened per access); the motion, joints, visibility and IMUs are read now.
    """
    from ..io import hdf5
    from ..io.depth import H5DepthFrames, _to_metres, read_depth_group

    with hdf5.open_checked(path, "depth") as f:
        g = f["depth"]
        if "truth" not in g:
            raise FormatError(path, "/depth has no 'truth' group: a depth sequence, not a rendered recording "
                                    "(read it with motionfusion.io.depth.read_depth)")
        seq = read_depth_group(g, path, lazy=lazy)
        t = g["truth"]
        missing = [k for k in ("shape", "joints", "vertices", "visibility", "depth_ideal") if k not in t]
        if missing:
            raise FormatError(path, f"/depth/truth lacks {', '.join(missing)}")
        motion = hdf5.read_motion_group(f["motion"]) if "motion" in f else None
        imu = hdf5.read_imu_group(f["imu"], path) if "imu" in f else None
        shape, joints, vis = t["shape"][()], t["joints"][()], t["visibility"][()]
        if lazy:
            ideal, verts = H5DepthFrames(path, "/depth/truth/depth_ideal"), _H5Array(path, "/depth/truth/vertices")
        else:
            ideal, verts = _to_metres(t["depth_ideal"][()], 1000.0), t["vertices"][()]
        meta = dict(seq.meta)
        meta.update({k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in t.attrs.items()})
    return Recording(seq, ideal, shape, motion, joints, verts, vis, imu, meta)
