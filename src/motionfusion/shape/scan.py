"""Calibration scans as test material: K depth views of one body with exact truth (thesis §5.2.4).

The user stands about 2.7 m in front of one depth camera (1.0 m high, looking at the body's
middle) in the calibration pose — the body model's standard A-pose — and turns around once:
view k shows the body turned by 360°·k/K (K = 2: front and back). The scene holds the floor
(z = 0, the body stands on it) and a wall 1.5 m behind the user, so segmentation has floor and
background to remove. Every view is rendered from the **full** mesh (13,492 vertices; the fit
uses the decimated one) by the z-buffer renderer and passed through a sensor model
(:mod:`motionfusion.sensors.depth_noise`: structured light = Kinect v1 disparity noise,
quantization, projector shadows, edge and grazing dropouts; ToF = shot noise and flying
pixels).

Pose jitter (``jitter_deg`` = J): a user matches the calibration pose only roughly. Per view,
each rotation axis of the shoulders is drawn from U(−J, J), elbows U(−J/2, J/2), hips
U(−2J/3, 2J/3), knees and feet U(−J/3, J/3), spine and neck U(−J/5, J/5); the turn is
360°·k/K + U(−J, J) and the user steps by up to 10 cm. The body is then put on the floor
(lowest vertex at z = 0).

Bodies: a shape φ of the model, or any rest-pose mesh with the full mesh's vertex order (a
sampled anny body, :mod:`motionfusion.body.sample`). Such a mesh has no joint-cube helper
vertices, so its skeleton (joints J·M) is taken from its least-squares projection onto all
stored PCA components (30; 0.6 mm mean held-out error): the posed body is *its own* rest mesh
skinned with the model's weights about those joints.

File (SCAN.h5, group ``/scan``)::

    /scan   attrs: camera, fx, fy, cx, cy, width, height, near, far, pose_q (w,x,y,z camera → world),
                   pose_t [m], noise, seed, jitter_deg, facing_deg (K,), body (what was scanned)
        depth          (K, H, W) uint16 mm, 0 = none
        background     (H, W) uint16 mm: the empty scene through the same sensor model
        truth/ rest_vertices (P, 3) full mesh [m]; phi (R,) [m] (when the body is a model shape);
               poses (K, C) [rad, m]; channel_names (C,); joints (B, 3) [m]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FormatError, ParameterError
from ..sensors.depth_camera import (
    CAMERA_ALIASES, CameraIntrinsics, CameraPose, depth_from_mm, depth_to_mm, look_at, preset,
)
from ..sensors.depth_noise import NOISES, noise_model, simulate_depth_sensor
from ..sensors.raster import render_depth

__all__ = ["Scan", "CAMERAS", "NOISES", "camera_preset", "sensor_model", "scan_body", "calibration_poses",
           "skeleton_shape", "write_scan", "read_scan", "read_body_set"]

CAMERAS = CAMERA_ALIASES  # short camera names (kinect1, kinect1-320, sr4000)
sensor_model = noise_model  # the sensor model of ``--noise`` (``none`` → None)


def camera_preset(name: str) -> CameraIntrinsics:
    """``kinect1`` (640×480), ``kinect1-320``, ``sr4000`` or a full preset name."""
    return preset(name)


@dataclass
class Scan:
    """K depth views (K, H, W) [m, NaN = none] of one body, the camera, and the truth."""

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    pose: CameraPose
    facing: np.ndarray
    truth: dict
    background: np.ndarray | None = None
    meta: dict = field(default_factory=dict)


def skeleton_shape(body_all, rest_vertices) -> np.ndarray:
    """φ (all stored components) whose joints stand in for those of a full rest mesh (least squares)."""
    m = body_all.full
    X = np.asarray(rest_vertices, dtype=float) - m.mean
    A = m.basis.reshape(-1, m.basis.shape[2])
    phi, *_ = np.linalg.lstsq(A, X.reshape(-1), rcond=None)
    return phi


def calibration_poses(body, phi, K: int, rng, jitter_deg: float) -> np.ndarray:
    """(K, C) channels: the standard pose turned by 360°·k/K, with the jitter of the module doc."""
    J = math.radians(float(jitter_deg))
    names = body.channel_names
    out = np.zeros((K, body.n_channels))

    def put(ch, bone, amp):
        for ax in ("rx", "ry", "rz"):
            ch[names.index(f"{bone}.{ax}")] = rng.uniform(-amp, amp) if amp > 0 else 0.0

    for k in range(K):
        ch = out[k]
        for s in "lr":
            put(ch, f"{s}humerus", J)
            put(ch, f"{s}radius", J / 2)
            put(ch, f"{s}femur", 2 * J / 3)
            put(ch, f"{s}tibia", J / 3)
            put(ch, f"{s}foot", J / 3)
        for b in ("lowerback", "thorax", "lowerneck"):
            put(ch, b, J / 5)
        ch[names.index("root.rz")] = 2 * math.pi * k / K + (rng.uniform(-J, J) if J > 0 else 0.0)
        if J > 0:
            ch[names.index("root.tx")] = rng.uniform(-0.1, 0.1)
            ch[names.index("root.ty")] = rng.uniform(-0.1, 0.1)
    return out


def _scene(center, cam_xy, wall_distance):
    """Floor z = 0 and a wall behind the body (seen from the camera), 4 + 4 triangles."""
    cx, cy = center
    d = np.array([cx - cam_xy[0], cy - cam_xy[1]])
    d /= np.linalg.norm(d)
    s = np.array([-d[1], d[0]])
    h = 8.0
    c = np.array([cx, cy])
    f = [np.r_[c + a * h * d + b * h * s, 0.0] for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    wc = c + wall_distance * d
    w = [np.r_[wc + b * 4.0 * s, zz] for b, zz in ((-1, 0.0), (1, 0.0), (1, 3.0), (-1, 3.0))]
    V = np.array(f + w)
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return V, F


def scan_body(body, *, phi=None, rest_vertices=None, views: int = 2, camera: str = "kinect1",
              noise: str = "structured-light", jitter_deg: float = 15.0, seed: int = 0, distance: float = 2.7,
              wall: bool = True, label: str = "") -> Scan:
    """Render the K calibration views of one body (see the module documentation).

    Parameters
    ----------
    body : BodyModel
    phi : (R,) array, optional
        Shape of the body (with ``rest_vertices`` None).
    rest_vertices : (P, 3) array, optional
        The body's own full rest mesh (model vertex order).
    views : int
        K (2 = front/back, 4 = every 90°).
    camera, noise : str
        Camera preset and sensor model (``none``, ``structured-light``, ``tof``).
    jitter_deg : float
        Pose jitter J in degrees (0 = the exact calibration pose).
    seed : int
        Seeds the jitter and the sensor noise.
    distance : float
        Camera to body (m).
    wall : bool
        Put a wall 1.5 m behind the body.
    label : str
        What the body is (stored).

    Returns
    -------
    Scan
    """
    from ..body.model import BodyModel, skin_vertices

    if views < 1:
        raise ParameterError(f"views must be >= 1, got {views}")
    if jitter_deg < 0 or not math.isfinite(jitter_deg):
        raise ParameterError(f"jitter must be a finite angle >= 0 degrees, got {jitter_deg}")
    intr = camera_preset(camera)
    model = sensor_model(noise)
    rng = np.random.default_rng(seed)
    full = body.full
    if rest_vertices is None:
        phi_true = body._phi(phi)
        rest = body.shape(phi_true, mesh="full")
        skel_body, skel_phi = body, phi_true
    else:
        rest = np.asarray(rest_vertices, dtype=float)
        if rest.shape != (full.n_vertices, 3):
            raise ParameterError(f"body mesh must have the full mesh's {full.n_vertices} vertices, got {rest.shape}")
        phi_true = None
        skel_body = BodyModel.load(body.source or None, n_shape=body.n_shape_max)
        skel_phi = skeleton_shape(skel_body, rest)
    poses = calibration_poses(skel_body, skel_phi, views, rng, jitter_deg)
    iz = skel_body.channel_names.index("root.tz")
    Vs = []
    for k in range(views):
        R, t, _, _ = skel_body.bone_transforms(skel_phi, poses[k])
        V = skin_vertices(rest, full.skin_index, full.skin_weight, R, t)[0]
        poses[k, iz] -= V[:, 2].min()
        V[:, 2] -= V[:, 2].min()
        Vs.append(V)
    root = skel_body.joints(skel_phi)[0]
    cam_eye = np.array([root[0] + distance, root[1], 1.0])
    pose = look_at(cam_eye, [root[0], root[1], 0.9])
    Vw, Fw = _scene(root[:2], cam_eye[:2], 1.5)
    if not wall:  # the floor alone
        Vw, Fw = Vw[:4], Fw[:2]
    depth = np.empty((views,) + intr.shape)
    for k in range(views):
        Vall = np.concatenate([Vs[k], Vw])
        Fall = np.concatenate([full.faces, Fw + Vs[k].shape[0]])
        d, _ = render_depth(Vall, Fall, intr, pose)
        depth[k] = simulate_depth_sensor(d, intr, model, rng)
    dbg, _ = render_depth(Vw, Fw, intr, pose)
    background = simulate_depth_sensor(dbg, intr, model, rng)
    facing = np.array([360.0 * k / views for k in range(views)]) % 360.0
    facing = np.where(facing > 180, facing - 360, facing)
    truth = {"rest_vertices": rest, "poses": poses, "channel_names": skel_body.channel_names,
             "joints": skel_body.joints(skel_phi)}
    if phi_true is not None:
        truth["phi"] = phi_true
    return Scan(depth, intr, pose, facing, truth, background,
                {"camera": camera, "noise": noise or "none", "seed": int(seed), "jitter_deg": float(jitter_deg),
                 "body": label, "distance_m": float(distance)})


def write_scan(path, scan: Scan, *, force: bool = False, sources=()) -> None:
    """Write a :class:`Scan` to SCAN.h5 (layout in the module documentation)."""
    import json

    from ..io import hdf5

    with hdf5.create(path, force=force, sources=list(sources)) as f:
        g = f.create_group("scan")
        i = scan.intrinsics
        for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far"):
            g.attrs[k] = getattr(i, k)
        g.attrs["camera_name"] = i.name
        g.attrs["pose_q"] = np.asarray(scan.pose.q, dtype=float)
        g.attrs["pose_t"] = np.asarray(scan.pose.t, dtype=float)
        g.attrs["facing_deg"] = np.asarray(scan.facing, dtype=float)
        for k, v in scan.meta.items():
            g.attrs[k] = v if isinstance(v, (int, float, str)) else json.dumps(v)
        d = g.create_dataset("depth", data=depth_to_mm(scan.depth), compression="gzip")
        d.attrs["units"] = "mm"
        if scan.background is not None:
            d = g.create_dataset("background", data=depth_to_mm(scan.background), compression="gzip")
            d.attrs["units"] = "mm"
        t = g.create_group("truth")
        for k, v in scan.truth.items():
            if k == "channel_names":
                t.create_dataset(k, data=np.array(v, dtype=object), dtype=hdf5.STRING_DTYPE)
            else:
                t.create_dataset(k, data=np.asarray(v, dtype=float))
        t["rest_vertices"].attrs["units"] = "m"


def read_scan(path) -> Scan:
    """Read a SCAN.h5 written by :func:`write_scan`."""
    from ..io import hdf5

    with hdf5.open_checked(path, "scan") as f:
        g = f["scan"]
        try:
            intr = CameraIntrinsics(float(g.attrs["fx"]), float(g.attrs["fy"]), float(g.attrs["cx"]),
                                    float(g.attrs["cy"]), int(g.attrs["width"]), int(g.attrs["height"]),
                                    float(g.attrs["near"]), float(g.attrs["far"]), str(g.attrs.get("camera_name", "")))
            pose = CameraPose(np.asarray(g.attrs["pose_q"], float), np.asarray(g.attrs["pose_t"], float))
            depth = depth_from_mm(g["depth"][()])
        except KeyError as e:
            raise FormatError(path, f"/scan lacks {e}") from None
        bg = depth_from_mm(g["background"][()]) if "background" in g else None
        truth = {}
        if "truth" in g:
            for k in g["truth"]:
                truth[k] = hdf5.read_strings(g["truth"][k]) if k == "channel_names" else np.asarray(g["truth"][k][()])
        meta = {k: (v.item() if hasattr(v, "item") and np.ndim(v) == 0 else v) for k, v in g.attrs.items()
                if k in ("camera", "noise", "seed", "jitter_deg", "body", "distance_m")}
        facing = np.asarray(g.attrs.get("facing_deg", np.zeros(depth.shape[0])), dtype=float)
    return Scan(depth, intr, pose, facing, truth, bg, meta)


def read_body_set(path, body) -> dict:
    """Bodies stored as float16 offsets from the mean full mesh (``seed_S`` arrays of an ``.npz``).

    Returns {seed: (P, 3) float rest vertices}. The float16 rounding is < 0.05 mm.
    """
    out = {}
    with np.load(path) as z:
        for k in z.files:
            if not k.startswith("seed_"):
                continue
            off = z[k].astype(float)
            if off.shape != (body.full.n_vertices, 3):
                raise FormatError(path, f"{k}: expected ({body.full.n_vertices}, 3) offsets, got {off.shape}")
            out[int(k[5:])] = body.full.mean + off
    return out
