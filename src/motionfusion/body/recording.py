"""Synthetic depth recordings with exact ground truth (thesis ch. 5–6 test material).

A motion (HDM05/CMU, any skeleton) is retargeted onto the body model of a given shape φ
(:mod:`motionfusion.body.retarget`), skinned, and rendered by the numba z-buffer
(:mod:`motionfusion.sensors.raster`) through a depth-camera model with an optional sensor-noise
model (:mod:`motionfusion.sensors.depth_noise`); virtual IMUs can be simulated on the same body.

File layout (project container, ``format_version`` 1; ``motion`` and ``imu`` groups as in
:mod:`motionfusion.io.hdf5`)::

    /depth                 attrs: camera (preset name), fx, fy, cx, cy, width, height, near, far,
                                  pose_q (w,x,y,z camera → world), pose_t [m], noise, seed, rate
        depth    (N, H, W) uint16, units "mm", 0 = no measurement (as Kinect recordings)
        truth/
            shape        (R,)          φ of the body
            channels     (N, C)        pose parameters of the body skeleton [rad, m]
            joints       (N, B, 3)     joint positions [m]
            vertices     (N, P, 3)     float32, posed decimated mesh [m]
            visibility   (N, 5)        fraction of each body part's vertices that are visible
            part_names   (5,)          names of the visibility columns
            depth_ideal  (N, H, W)     uint16 mm, noise-free depth
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from .. import rotations as rot
from ..motion import Motion
from ..sensors.depth_camera import CameraIntrinsics, CameraPose, depth_from_mm, depth_to_mm, look_at, preset
from ..sensors.depth_noise import StructuredLightModel, TofModel, simulate_depth_sensor
from ..sensors.imu import ImuStream
from ..sensors.raster import label_visibility, render_depth
from .model import PART_NAMES, BodyModel
from .retarget import retarget
from ..errors import ParameterError

CAMERAS = {"kinect1": "kinect_v1_640x480", "kinect1-640": "kinect_v1_640x480", "kinect1-320": "kinect_v1_320x240",
           "sr4000": "sr4000", "tof": "sr4000"}
NOISES = ("none", "structured-light", "tof")


def camera_intrinsics(name: str) -> CameraIntrinsics:
    """A camera preset by a short name (``kinect1``, ``kinect1-320``, ``sr4000``) or its full name."""
    return preset(CAMERAS.get(name.lower(), name))


def noise_model(name: str):
    if name in (None, "none"):
        return None
    if name == "structured-light":
        return StructuredLightModel()
    if name == "tof":
        return TofModel()
    raise ParameterError(f"unknown depth noise {name!r}; expected one of {', '.join(NOISES)}")


@dataclass
class Recording:
    depth: np.ndarray  # (N,H,W) float metres, NaN = no measurement
    depth_ideal: np.ndarray
    intrinsics: CameraIntrinsics
    pose: CameraPose
    rate: float
    shape: np.ndarray
    motion: Motion  # on the body skeleton
    joints: np.ndarray
    vertices: np.ndarray
    visibility: np.ndarray
    imu: ImuStream | None = None
    meta: dict = field(default_factory=dict)


def floor_mesh(center, half: float = 8.0):
    """Two triangles of the floor plane z = 0 around ``center`` (counter-clockwise seen from above)."""
    cx, cy = float(center[0]), float(center[1])
    V = np.array([[cx - half, cy - half, 0.0], [cx + half, cy - half, 0.0], [cx + half, cy + half, 0.0],
                  [cx - half, cy + half, 0.0]])
    return V, np.array([[0, 1, 2], [0, 2, 3]])


def render_recording(motion: Motion, body: BodyModel, phi=None, camera: str = "kinect1", noise: str = "structured-light",
                     camera_pose: CameraPose | None = None, imu: str | None = None, seed: int = 0,
                     progress: bool = True, mesh: str = "decimated", floor: bool = True) -> Recording:
    """Render ``motion`` on the body of shape ``phi`` into a depth sequence with ground truth.

    With ``floor`` the scene also holds the floor plane z = 0 (the body stands on it), so
    foreground/background segmentation with a floor plane has something to remove.
    """
    if motion.n_frames == 0:
        raise ParameterError(f"render: the motion {motion.name!r} has no frames")
    intr = camera_intrinsics(camera)
    model = noise_model(noise)
    phi = body._phi(phi)
    bm = retarget(motion, body, phi)
    posed = body.pose(phi, bm.channels, mesh=mesh)
    V = posed.vertices
    J = posed.joint_positions
    if camera_pose is None:
        camera_pose = _facing_camera(body, J)
    faces = body.mesh(mesh).faces
    parts = body.mesh(mesh).parts
    nf = faces.shape[0]
    if floor:
        Vf, Ff = floor_mesh(np.nanmean(J[:, 0], axis=0))
        all_faces = np.concatenate([faces, Ff + V.shape[1]])
    N = V.shape[0]
    H, W = intr.height, intr.width
    ideal = np.empty((N, H, W))
    noisy = np.empty((N, H, W))
    vis = np.empty((N, len(PART_NAMES)))
    rng = np.random.default_rng(seed)
    for n in tqdm(range(N), desc="rendering depth", unit="frame", disable=not progress, leave=False):
        if floor:
            d, tri = render_depth(np.concatenate([V[n], Vf]), all_faces, intr, camera_pose, cull_backfaces=True)
            tri = np.where(tri >= nf, -1, tri)
        else:
            d, tri = render_depth(V[n], faces, intr, camera_pose, cull_backfaces=True)
        ideal[n] = d
        # a frame without a pose (NaN) has no visibility, not zero visibility
        vis[n] = label_visibility(tri, faces, parts, len(PART_NAMES)) if np.isfinite(V[n]).any() else np.nan
        noisy[n] = simulate_depth_sensor(d, intr, model, rng)
    stream = None
    if imu:
        from ..sensors.virtual import simulate_imu

        stream = simulate_imu(bm, imu)
    return Recording(noisy, ideal, intr, camera_pose, motion.rate, phi, bm, J, V.astype(np.float32), vis, stream,
                     {"camera": camera, "noise": noise, "seed": seed, "source": motion.meta.get("source", motion.name),
                      "mesh": mesh, "floor": floor})


def _facing_camera(body: BodyModel, J: np.ndarray, distance: float = 3.2, height: float = 1.1) -> CameraPose:
    lf, rf = body.bone_index("lfemur"), body.bone_index("rfemur")
    ok = np.nonzero(np.all(np.isfinite(J[:, [0, lf, rf]]), axis=(1, 2)))[0]
    if ok.size == 0:
        raise ParameterError("render: every frame of the motion is NaN; cannot place the camera")
    f0 = ok[0]  # the first frame with a pose (NaN frames stay NaN)
    left = J[f0, lf] - J[f0, rf]
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    fwd = fwd / (np.linalg.norm(fwd) or 1.0)
    root = np.nanmean(J[:, 0], axis=0)
    target = np.array([root[0], root[1], 0.95])
    eye = target + distance * fwd
    eye[2] = height
    return look_at(eye, target)


def write_recording(path, rec: Recording, force: bool = False, sources=()) -> None:
    from ..io import hdf5

    with hdf5.create(path, force=force, sources=list(sources) or [rec.meta.get("source", "")]) as f:
        hdf5.write_motion_group(f, rec.motion)
        if rec.imu is not None:
            hdf5.write_imu_group(f, rec.imu)
        g = f.create_group("depth")
        i = rec.intrinsics
        for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far"):
            g.attrs[k] = float(getattr(i, k))
        g.attrs["camera"] = i.name
        g.attrs["pose_q"] = np.asarray(rec.pose.q, dtype=float)
        g.attrs["pose_t"] = np.asarray(rec.pose.t, dtype=float)
        g.attrs["rate"] = rec.rate
        g.attrs["noise"] = str(rec.meta.get("noise"))
        g.attrs["seed"] = int(rec.meta.get("seed", 0))
        g.attrs["floor"] = bool(rec.meta.get("floor", False))
        N, H, W = rec.depth.shape
        ch = (1, H, W)
        g.create_dataset("depth", data=depth_to_mm(rec.depth), chunks=ch, compression="gzip",
                         compression_opts=4).attrs["units"] = "mm"
        t = g.create_group("truth")
        t.create_dataset("shape", data=rec.shape)
        t.create_dataset("channels", data=rec.motion.channels).attrs["units"] = "rad, m (see /motion/channel_units)"
        t.create_dataset("joints", data=rec.joints).attrs["units"] = "m"
        t.create_dataset("vertices", data=rec.vertices, compression="gzip", compression_opts=4).attrs["units"] = "m"
        t.create_dataset("visibility", data=rec.visibility).attrs["units"] = "fraction of part vertices"
        t.create_dataset("part_names", data=np.array(PART_NAMES, dtype=object), dtype=hdf5._STR)
        t.create_dataset("depth_ideal", data=depth_to_mm(rec.depth_ideal), chunks=ch, compression="gzip",
                         compression_opts=4).attrs["units"] = "mm"


def read_depth(path):
    """Depth frames (N,H,W) in metres (NaN = none), the intrinsics and the camera pose of a recording."""
    from ..errors import FormatError
    from ..io import hdf5

    with hdf5.open_checked(path, "depth") as f:
        g = f["depth"]
        u = g["depth"].attrs.get("units", "")
        if (u.decode() if isinstance(u, bytes) else str(u)) != "mm":
            raise FormatError(path, f"/depth/depth has units {u!r}; expected 'mm'")
        a = g.attrs
        missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far", "pose_q", "pose_t")
                   if k not in a]
        if missing:
            raise FormatError(path, f"/depth lacks the attributes {', '.join(missing)}")
        intr = CameraIntrinsics(a["fx"], a["fy"], a["cx"], a["cy"], int(a["width"]), int(a["height"]), a["near"],
                                a["far"], str(a.get("camera", "")))
        pose = CameraPose(np.asarray(a["pose_q"]), np.asarray(a["pose_t"]))
        return depth_from_mm(g["depth"][()]), intr, pose


def save_preview(path, depth: np.ndarray, n: int = 4, force: bool = False, title: str = "") -> None:
    """A strip of ``n`` colour-coded depth frames (near red, far blue, no measurement black).

    Drawn on a matplotlib ``Figure`` with an Agg canvas: no pyplot, the caller's backend is
    left alone.
    """
    from ..io.atomic import atomic_path
    from ..viz.depth import depth_to_rgb

    _check_new(path, force)
    depth = np.asarray(depth, dtype=float)
    if depth.ndim != 3 or depth.shape[0] == 0:
        raise ParameterError(f"save_preview: expected a non-empty (N, H, W) depth sequence, got {depth.shape}")
    idx = np.linspace(0, depth.shape[0] - 1, min(n, depth.shape[0])).astype(int)
    finite = depth[np.isfinite(depth)]
    lo, hi = (np.percentile(finite, 1), np.percentile(finite, 99)) if finite.size else (0.5, 4.5)
    fig = _agg_figure((3.2 * len(idx), 2.9))
    axes = np.atleast_1d(fig.subplots(1, len(idx)))
    for ax, k in zip(axes, idx):
        ax.imshow(depth_to_rgb(depth[k], lo, hi))
        ax.set_title(f"frame {k}", fontsize=8)
        ax.set_axis_off()
    fig.suptitle(title or f"depth {lo:.2f} m (red) … {hi:.2f} m (blue)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")


def _check_new(path, force):
    """Fail before any drawing if ``path`` exists and ``force`` is not set (or cannot be written)."""
    from ..io.atomic import check_new

    check_new([path], force=force)


def _agg_figure(figsize):
    """A matplotlib Figure on its own Agg canvas (no pyplot state, no backend switch)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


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
    phi = np.zeros(body.n_shape)
    phi[:len(vals)] = np.asarray(vals) * body.shape_std[:len(vals)]
    return phi


def show_body(path, body: BodyModel, phi=None, force: bool = False, width: int = 320) -> None:
    """Front and side depth renderings of the body in its standard pose (colour-coded)."""
    from ..io.atomic import atomic_path
    from ..sensors.depth_camera import CameraIntrinsics as CI
    from ..viz.depth import depth_to_rgb

    _check_new(path, force)
    V = body.shape(phi)
    faces = body.mesh("decimated").faces
    c = V.mean(axis=0)
    h = np.ptp(V[:, 2])
    intr = CI.from_fov(width, int(width * 1.5), 30.0, name="show")
    fig = _agg_figure((6, 4.8))
    axes = fig.subplots(1, 2)
    for ax, (d, ttl) in zip(axes, (([1.0, 0, 0], "front"), ([0, 1.0, 0], "side"))):
        eye = c + np.asarray(d) * 4.5
        pose = look_at(eye, c)
        z, _ = render_depth(V, faces, intr, pose)
        fin = z[np.isfinite(z)]
        ax.imshow(depth_to_rgb(z, fin.min() if fin.size else 0, fin.max() if fin.size else 1))
        ax.set_title(ttl, fontsize=9)
        ax.set_axis_off()
    fig.suptitle(f"body model, height {h:.2f} m, φ = {np.round(np.asarray(body._phi(phi))[:4], 3).tolist()}…",
                 fontsize=9)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
