"""Pinhole depth-camera model: intrinsics, extrinsics, presets, depth image ↔ point cloud.

Conventions (``CONVENTIONS.md``, thesis §2.3.3)
------------------------------------------------
* **Camera frame**: x right, y down, z forward (optical axis), metres.
* **Pose** (extrinsics): the rigid transform *camera → world*, stored as a unit quaternion
  ``q`` (w, x, y, z) and the camera centre ``t`` in world coordinates, so that
  ``p_world = q[p_cam] + t`` (thesis eq. 2.3 with (q, r) = (q, t)).
* **Pixels**: a depth image is ``(height, width)``; pixel ``(i, j)`` (row, column) covers the
  continuous image square ``[j, j+1) × [i, i+1)`` and its **centre is at (j + 0.5, i + 0.5)**.
  A camera point projects to continuous image coordinates

  .. math::  u = f_x X / Z + c_x, \\qquad v = f_y Y / Z + c_y,

  and falls in pixel ``(floor(v), floor(u))``. Hence ``cx = width / 2`` is a centred principal
  point. OpenCV/ROS calibrations put pixel centres at integer coordinates: convert with
  ``cx_here = cx_opencv + 0.5`` (same for ``cy``).
* **Depth** is the z coordinate in the camera frame (what a Kinect reports), not the distance
  along the ray; :func:`depth_to_range` / :func:`range_to_depth` convert (a ToF camera measures
  range, thesis eq. 2.26).
* Inside the package depth is float metres with **NaN = no measurement**; on disk it is uint16
  millimetres with 0 = no measurement (:func:`depth_to_mm`, :func:`depth_from_mm`).

Back-projection of pixel ``(i, j)`` with depth ``z`` (thesis §2.3.3, "Point cloud"):

.. math::  X = \\frac{(j + 0.5) - c_x}{f_x} z, \\quad Y = \\frac{(i + 0.5) - c_y}{f_y} z, \\quad Z = z.

Presets
-------
``KINECT_V1_640x480``, ``KINECT_V1_320x240``
    Microsoft Kinect (v1, PrimeSense design) IR/depth camera. IR focal lengths of about
    580–585 px at 640×480 are quoted for it: ≈580 px in ROS ``kinect_calibration/technical``
    (Konolige & Mihelich), and per-device calibrations in the literature (Smisek, Jancosek &
    Pajdla, *3D with Kinect*, ICCV Workshops 2011; Khoshelham & Elberink, *Accuracy and
    resolution of Kinect depth data for indoor mapping applications*, Sensors 12(2):1437–1454,
    2012) land in the same few-pixel band; Microsoft's nominal 57° × 43° field of view gives
    ≈590 px horizontally. We use 580 px with a centred principal point (FOV 57.8° × 45.0°) and
    the 0.5–4.5 m working range (K&E 2012 evaluate 0.5–5 m; Microsoft's default mode is
    0.8–4 m). The 320×240 variant halves the focal length. Baseline ≈7.5 cm and 1/8-pixel
    disparity steps belong to the structured-light model (:mod:`.depth_noise`). Calibrate a
    real device; these are nominal values.
``SR4000``
    Mesa Imaging SwissRanger SR4000 (the camera of the Stanford ToF data set, Ganapathi et al.
    2010, thesis §6.6): 176×144 pixels, field of view 43.6° (h) × 34.6° (v), modulation
    frequency 30 MHz → unambiguous range c/(2 f_mod) ≈ 5.0 m (SR4000 user manual / data sheet,
    Mesa Imaging). The focal lengths are the pinhole fit of the data-sheet field of view,
    fx = (W/2)/tan(hfov/2) ≈ 220.0 px, fy = (H/2)/tan(vfov/2) ≈ 231.2 px. A square-pixel
    pinhole would have them equal; the mismatch is presumably the lens distortion, which this
    model ignores. Range 0.1–5.0 m.

Frame rates (:data:`PRESET_RATES`, what ``motionfusion render`` renders at by default): the
Kinect v1 streams depth at 30 Hz (640×480 and 320×240; thesis §6.1: "a Microsoft Kinect running
at 30 fps"). The SR4000's rate depends on its integration time and modulation settings: Mesa
quotes up to about 50 fps (a figure recalled from the data sheet, not re-checked here); we use
30 Hz, which is also the rate the thesis' tracker runs at ("around 30 fps", §6.5), so ToF and
Kinect test material have the same clock — override with ``--rate``.

Short names (:data:`CAMERA_ALIASES`): ``kinect1`` (= ``kinect1-640``), ``kinect1-320``,
``sr4000`` (= ``tof``); :func:`preset` accepts them and the full names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .. import rotations
from ..errors import ParameterError, UnknownNameError

__all__ = [
    "CameraIntrinsics", "CameraPose", "look_at",
    "KINECT_V1_640x480", "KINECT_V1_320x240", "SR4000", "PRESETS", "PRESET_RATES", "CAMERA_ALIASES",
    "preset", "preset_rate",
    "pixel_rays", "depth_to_points", "points_to_pixels", "points_to_depth",
    "depth_to_range", "range_to_depth", "depth_to_mm", "depth_from_mm",
    "normals_from_depth", "incidence_cosine", "as_pose",
]

SPEED_OF_LIGHT = 299_792_458.0  # m/s


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth camera (no lens distortion).

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in continuous image coordinates (pixel centres at +0.5; see module
        docstring).
    width, height : int
        Image size in pixels.
    near, far : float
        Working range in metres: depths outside ``[near, far]`` are "no measurement".
    name : str
        Free-form label (preset name).

    Raises
    ------
    ValueError
        Non-finite or non-positive focal lengths, a non-finite principal point, a size that is
        not a positive integer, or a range that is not ``0 <= near < far``.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    near: float = 0.0
    far: float = math.inf
    name: str = ""

    def __post_init__(self):
        for k in ("fx", "fy"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"CameraIntrinsics: {k} must be a finite positive focal length "
                                 f"in pixels, got {v}")
        for k in ("cx", "cy"):
            if not math.isfinite(getattr(self, k)):
                raise ParameterError(f"CameraIntrinsics: {k} must be finite, got {getattr(self, k)}")
        for k in ("width", "height"):
            v = getattr(self, k)
            if not (float(v).is_integer() and v >= 1):
                raise ParameterError(f"CameraIntrinsics: {k} must be a positive integer, got {v}")
            object.__setattr__(self, k, int(v))
        if not (self.near >= 0 and self.far > self.near):  # NaN fails both
            raise ParameterError(f"CameraIntrinsics: need 0 <= near < far (metres), got "
                             f"near={self.near}, far={self.far}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` of the depth image."""
        return (int(self.height), int(self.width))

    @property
    def K(self) -> np.ndarray:
        """3×3 calibration matrix (pixel-edge convention of this module)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view in degrees (for a centred principal point)."""
        h = math.degrees(math.atan(self.cx / self.fx) + math.atan((self.width - self.cx) / self.fx))
        v = math.degrees(math.atan(self.cy / self.fy) + math.atan((self.height - self.cy) / self.fy))
        return h, v

    def scaled(self, factor: float) -> "CameraIntrinsics":
        """Same camera at ``factor`` × the resolution (e.g. 0.5: 640×480 → 320×240; 3: ToF
        supersampling). Exact for the pixel-edge convention: ``cx ← factor·cx``."""
        w = int(round(self.width * factor))
        h = int(round(self.height * factor))
        if not (math.isclose(w, self.width * factor) and math.isclose(h, self.height * factor)):
            raise ParameterError(f"factor {factor} does not give an integer image size")
        return replace(self, fx=self.fx * factor, fy=self.fy * factor, cx=self.cx * factor,
                       cy=self.cy * factor, width=w, height=h)

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float | None = None,
                 near: float = 0.0, far: float = math.inf, name: str = "") -> "CameraIntrinsics":
        """Centred pinhole with the given field of view (vertical from square pixels if omitted)."""
        fx = 0.5 * width / math.tan(math.radians(hfov_deg) / 2)
        fy = fx if vfov_deg is None else 0.5 * height / math.tan(math.radians(vfov_deg) / 2)
        return cls(fx, fy, width / 2, height / 2, int(width), int(height), near, far, name)


@dataclass(frozen=True, eq=False)
class CameraPose:
    """Rigid transform camera → world: ``p_world = q[p_cam] + t``.

    Parameters
    ----------
    q : (4,) array
        Unit quaternion (w, x, y, z), camera → world (``q_world_cam``).
    t : (3,) array
        Camera centre in world coordinates, metres.
    """

    q: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        q = rotations.normalize(np.asarray(self.q, dtype=float).reshape(4))
        if not np.all(np.isfinite(q)):
            raise ParameterError(f"camera pose quaternion must be finite and non-zero, got {self.q}")
        t = np.asarray(self.t, dtype=float).reshape(3)
        if not np.all(np.isfinite(t)):
            raise ParameterError(f"camera pose position must be finite, got {self.t}")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "t", t)
        R = np.ascontiguousarray(rotations.to_matrix(q))
        q.setflags(write=False)
        t.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "_R", R)

    @property
    def R(self) -> np.ndarray:
        """3×3 rotation camera → world (columns: camera x, y, z axes in world), read-only."""
        return self._R

    @property
    def matrix(self) -> np.ndarray:
        """4×4 homogeneous camera → world matrix."""
        M = np.eye(4)
        M[:3, :3] = self.R
        M[:3, 3] = self.t
        return M

    def camera_to_world(self, p) -> np.ndarray:
        """Map camera-frame points ``(..., 3)`` to world (NaN propagates)."""
        return np.asarray(p, dtype=float) @ self.R.T + self.t

    def world_to_camera(self, p) -> np.ndarray:
        """Map world points ``(..., 3)`` to the camera frame (NaN propagates)."""
        return (np.asarray(p, dtype=float) - self.t) @ self.R

    def inverse(self) -> "CameraPose":
        """The world → camera transform as a pose object."""
        qi = rotations.conjugate(self.q)
        return CameraPose(qi, -rotations.rotate(qi, self.t))


def as_pose(pose) -> CameraPose | None:
    """Accept ``None``, a :class:`CameraPose`, or a ``(q, t)`` pair."""
    if pose is None or isinstance(pose, CameraPose):
        return pose
    q, t = pose
    return CameraPose(q, t)


def look_at(eye, target, *, up=(0.0, 0.0, 1.0)) -> CameraPose:
    """Pose of a camera at ``eye`` whose optical axis (+z) points at ``target``.

    The camera's +x (image right) is ``forward × up`` and +y (image down) is
    ``forward × right``, so with the world's z-up default the image is upright.

    Raises
    ------
    ValueError
        If an input is not finite, ``eye == target`` or the viewing direction is parallel to
        ``up``.
    """
    eye = np.asarray(eye, dtype=float)
    for name, v in (("eye", eye), ("target", target), ("up", up)):
        if not np.all(np.isfinite(np.asarray(v, dtype=float))):
            raise ParameterError(f"look_at: {name} must be finite, got {v}")
    f = np.asarray(target, dtype=float) - eye
    nf = np.linalg.norm(f)
    if not nf > 0:
        raise ParameterError("look_at: eye and target coincide")
    f = f / nf
    r = np.cross(f, np.asarray(up, dtype=float))
    nr = np.linalg.norm(r)
    if not nr > 1e-9:
        raise ParameterError("look_at: viewing direction is parallel to 'up'; pass another up vector")
    r = r / nr
    d = np.cross(f, r)
    R = np.stack([r, d, f], axis=1)
    return CameraPose(rotations.from_matrix(R), eye)


# --------------------------------------------------------------------------- presets
KINECT_V1_640x480 = CameraIntrinsics(580.0, 580.0, 320.0, 240.0, 640, 480, 0.5, 4.5,
                                     "kinect_v1_640x480")
KINECT_V1_320x240 = replace(KINECT_V1_640x480.scaled(0.5), name="kinect_v1_320x240")
SR4000 = CameraIntrinsics.from_fov(176, 144, 43.6, 34.6, near=0.1, far=5.0, name="sr4000")
PRESETS = {c.name: c for c in (KINECT_V1_640x480, KINECT_V1_320x240, SR4000)}
#: depth frame rate of each preset in Hz (see the module docstring for the sources)
PRESET_RATES = {"kinect_v1_640x480": 30.0, "kinect_v1_320x240": 30.0, "sr4000": 30.0}
#: short names the CLI takes (``--camera kinect1``)
CAMERA_ALIASES = {"kinect1": "kinect_v1_640x480", "kinect1-640": "kinect_v1_640x480",
                  "kinect1-320": "kinect_v1_320x240", "sr4000": "sr4000", "tof": "sr4000"}


def _preset_key(name: str) -> str:
    key = CAMERA_ALIASES.get(str(name).lower(), str(name).lower())
    if key not in PRESETS:
        raise UnknownNameError(f"unknown camera preset {name!r}; known: "
                               f"{', '.join(sorted(set(CAMERA_ALIASES) | set(PRESETS)))}")
    return key


def preset(name: str) -> CameraIntrinsics:
    """Intrinsics preset by name: ``kinect1`` / ``kinect_v1_640x480``, ``kinect1-320`` /
    ``kinect_v1_320x240``, ``sr4000`` (``tof``).

    Examples
    --------
    >>> preset("kinect1-320").shape
    (240, 320)
    """
    return PRESETS[_preset_key(name)]


def preset_rate(name: str) -> float:
    """Depth frame rate (Hz) of a preset (by any name :func:`preset` takes).

    Examples
    --------
    >>> preset_rate("kinect1")
    30.0
    """
    return PRESET_RATES[_preset_key(name)]


# --------------------------------------------------------------------------- projection
def pixel_rays(intrinsics: CameraIntrinsics) -> np.ndarray:
    """Ray directions ``(H, W, 3)`` through the pixel centres, camera frame, scaled to z = 1."""
    c = intrinsics
    j = (np.arange(c.width) + 0.5 - c.cx) / c.fx
    i = (np.arange(c.height) + 0.5 - c.cy) / c.fy
    rays = np.empty((c.height, c.width, 3))
    rays[..., 0] = j[None, :]
    rays[..., 1] = i[:, None]
    rays[..., 2] = 1.0
    return rays


def depth_to_points(depth, intrinsics: CameraIntrinsics, pose=None, *, flat: bool = False):
    """Back-project a depth image to a point cloud (thesis §2.3.3).

    Parameters
    ----------
    depth : (H, W) or (T, H, W) array
        Depth (z) in metres; NaN = no measurement.
    intrinsics : CameraIntrinsics
    pose : CameraPose or (q, t), optional
        If given, points are returned in the world frame, else in the camera frame.
    flat : bool
        If True return only the valid points as ``(N, 3)`` (single image only), else the
        organised cloud ``(..., H, W, 3)`` with NaN rows where there is no measurement.
    """
    depth = np.asarray(depth, dtype=float)
    if depth.shape[-2:] != intrinsics.shape:
        raise ParameterError(f"depth shape {depth.shape} does not match camera {intrinsics.shape}")
    pts = pixel_rays(intrinsics) * depth[..., None]
    pose = as_pose(pose)
    if pose is not None:
        pts = pose.camera_to_world(pts)
    if flat:
        if depth.ndim != 2:
            raise ParameterError("flat=True needs a single (H, W) image")
        return pts[np.isfinite(depth)]
    return pts


def points_to_pixels(points, intrinsics: CameraIntrinsics, pose=None):
    """Project points to continuous image coordinates.

    Parameters
    ----------
    points : (..., 3) array
        World points if ``pose`` is given, else camera-frame points.

    Returns
    -------
    u, v, z : arrays of shape ``points.shape[:-1]``
        Column and row coordinates (pixel ``(floor(v), floor(u))``) and depth. Points with
        ``z <= 0`` get NaN ``u, v``.
    """
    p = np.asarray(points, dtype=float)
    pose = as_pose(pose)
    if pose is not None:
        p = pose.world_to_camera(p)
    z = p[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = z > 0
        u = np.where(ok, intrinsics.fx * p[..., 0] / z + intrinsics.cx, np.nan)
        v = np.where(ok, intrinsics.fy * p[..., 1] / z + intrinsics.cy, np.nan)
    return u, v, z


def points_to_depth(points, intrinsics: CameraIntrinsics, pose=None, *,
                    clip_range: bool = False) -> np.ndarray:
    """Splat a point cloud into a depth image (nearest pixel, smallest z wins).

    Each point lands in the pixel containing its projection; pixels receiving no point are NaN.
    This is the inverse of :func:`depth_to_points` for an organised cloud (up to rounding).
    NaN points are ignored. With ``clip_range`` points outside ``[near, far]`` are dropped.
    """
    u, v, z = points_to_pixels(np.asarray(points, dtype=float).reshape(-1, 3), intrinsics, pose)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(u) & np.isfinite(v) & (z > 0)
        if clip_range:
            ok &= (z >= intrinsics.near) & (z <= intrinsics.far)
    u, v, z = u[ok], v[ok], z[ok]
    j = np.floor(u).astype(np.int64)
    i = np.floor(v).astype(np.int64)
    inside = (j >= 0) & (j < intrinsics.width) & (i >= 0) & (i < intrinsics.height)
    flat = np.full(intrinsics.height * intrinsics.width, np.inf)
    np.minimum.at(flat, i[inside] * intrinsics.width + j[inside], z[inside])
    flat[np.isinf(flat)] = np.nan
    return flat.reshape(intrinsics.shape)


def depth_to_range(depth, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Radial distance from the camera centre, ``r = z·|ray|`` (NaN propagates)."""
    n = np.linalg.norm(pixel_rays(intrinsics), axis=-1)
    return np.asarray(depth, dtype=float) * n


def range_to_depth(rng, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Inverse of :func:`depth_to_range`: z from the distance along each pixel's ray."""
    n = np.linalg.norm(pixel_rays(intrinsics), axis=-1)
    return np.asarray(rng, dtype=float) / n


# --------------------------------------------------------------------------- disk format
def depth_to_mm(depth) -> np.ndarray:
    """Metres (NaN = none) → uint16 millimetres (0 = none), as depth cameras write them.

    Values are rounded to the nearest millimetre. NaN, non-positive depths, depths that round
    to 0 mm and depths beyond 65.535 m (not representable) become 0.
    """
    d = np.asarray(depth, dtype=float)
    with np.errstate(invalid="ignore"):
        mm = np.rint(d * 1000.0)
        ok = np.isfinite(mm) & (mm >= 1) & (mm <= 65535)
    return np.where(ok, mm, 0).astype(np.uint16)


def depth_from_mm(mm) -> np.ndarray:
    """uint16 millimetres (0 = none) → float metres with NaN for no measurement.

    Raises ``TypeError`` for non-integer arrays and ``ValueError`` for negative values (a
    signed array that is not millimetre depth).
    """
    m = np.asarray(mm)
    if not np.issubdtype(m.dtype, np.integer):
        raise TypeError(f"expected an integer (uint16 mm) array, got {m.dtype}")
    if np.issubdtype(m.dtype, np.signedinteger) and m.size and m.min() < 0:
        raise ParameterError(f"depth in millimetres cannot be negative (min {m.min()})")
    out = m.astype(float) / 1000.0
    out[m == 0] = np.nan
    return out


# --------------------------------------------------------------------------- normals
def normals_from_depth(depth, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Per-pixel unit normals ``(H, W, 3)`` in the camera frame from a depth image.

    ``n ∝ ∂P/∂u × ∂P/∂v`` of the back-projected cloud ``P``, oriented towards the camera
    (``n·P < 0``). Along each image axis the one-sided difference (forward or backward) with
    the smaller depth change is used, so pixels next to a depth discontinuity get the normal of
    their own surface rather than a spurious grazing one. NaN where the pixel or both of its
    neighbours along an axis have no measurement.
    """
    depth = np.asarray(depth, dtype=float)
    if depth.ndim != 2:
        raise ParameterError(f"normals_from_depth needs a single (H, W) image, got {depth.shape}")
    P = depth_to_points(depth, intrinsics)

    def diff(axis):
        d = np.diff(P, axis=axis)
        dz = np.abs(np.diff(depth, axis=axis))
        pad = [(0, 0)] * 2 + [(0, 0)]
        pad_z = [(0, 0)] * 2
        pad[axis] = (0, 1)
        pad_z[axis] = (0, 1)
        fwd = np.pad(d, pad, constant_values=np.nan)
        fz = np.pad(dz, pad_z, constant_values=np.nan)
        pad[axis] = (1, 0)
        pad_z[axis] = (1, 0)
        bwd = np.pad(d, pad, constant_values=np.nan)
        bz = np.pad(dz, pad_z, constant_values=np.nan)
        use_b = np.isnan(fz) | (bz < fz)
        return np.where(use_b[..., None], bwd, fwd)

    n = np.cross(diff(1), diff(0))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        flip = np.sum(n * P, axis=-1, keepdims=True) > 0
    return np.where(flip, -n, n)


def incidence_cosine(normals, intrinsics: CameraIntrinsics) -> np.ndarray:
    """cos θ between each pixel's surface normal and the direction back to the camera.

    1 = surface faces the camera, 0 = grazing. ``normals`` are camera-frame ``(H, W, 3)``;
    NaN propagates.
    """
    rays = pixel_rays(intrinsics)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    return np.abs(np.sum(np.asarray(normals, dtype=float) * rays, axis=-1))
