"""Depth files in and out: every depth input users have → :class:`DepthSequence`, and the ``/depth`` group.

Inputs (:func:`read_depth`)
---------------------------
* **16-bit PNG** (one file per frame; a file, a folder or a glob such as ``'seq/*.png'``) —
  Kinect / OpenNI / TUM RGB-D style: unsigned integer depth, 0 = no measurement, ``depth_scale``
  units per metre (1000: millimetres, Kinect/OpenNI; **5000 for TUM RGB-D**). Read and written
  with Pillow (16-bit grayscale is its mode ``I;16``): Pillow is already installed as a
  dependency of matplotlib, so PNG support adds no package; imageio/pypng/OpenCV would.
* **raw uint16** frames (``.u16``/``.raw``), little-endian, row-major, ``size`` W×H (as the
  Skeltrack Kinect v1 frames, 640×480); one file may hold several frames back to back (read
  through a memory map). Without ``size`` it is taken from ``camera``, or from the file size if
  that is one frame of a preset resolution (640×480, 320×240, 176×144).
* **.npy** ``(N, H, W)`` or ``(H, W)``: a float array is depth in **metres** (non-finite and
  ≤ 0 → no measurement); an integer array is depth in units of ``1/depth_scale`` m (uint16 mm by
  default, 0 → no measurement). Memory-mapped.
* the project's **HDF5** container with a ``/depth`` group (a ``motionfusion render`` output or
  :func:`write_depth_h5`).

Point clouds (PLY/OBJ) are not depth images: :mod:`motionfusion.io.pointcloud` reads them, and
:func:`read_views` turns any of these inputs into one :class:`PointCloud` per view.

Intrinsics come from a preset name (``kinect1``, ``kinect1-320``, ``sr4000``, see
:mod:`motionfusion.sensors.depth_camera`) or a JSON file (:func:`read_intrinsics`); without
``camera`` a preset of the frames' resolution is used (640×480 / 320×240: Kinect v1, 176×144:
SR4000), any other size needs one.

Laziness
--------
Frames are read on access: ``DepthSequence.depth`` is then an array-like (:class:`LazyFrames`)
whose ``[i]`` / ``[a:b]`` read those frames and convert them to float metres with NaN.
:class:`H5DepthFrames` **reopens the HDF5 file for every access** (read-only, closed again at
once), so no handle is left open, the sequence can be pickled and sent to worker processes, and
the file can be replaced in between; the cost is ≈0.1–0.3 ms per access, small next to decoding
a gzip-compressed 640×480 frame. ``lazy=False`` reads everything into memory.

The ``/depth`` group (:func:`write_depth_group`, :func:`read_depth_group`)::

    /depth   attrs: fx, fy, cx, cy [px, pixel-edge convention], width, height [px], near, far [m],
                    camera (preset or calibration name), rate [Hz] (version-1 files: fps),
                    pose_q (w,x,y,z camera → world), pose_t [m] (both absent: no extrinsics),
                    meta (JSON)
        depth  (N, H, W) uint16, attrs units="mm"; 0 = no measurement; chunks of one frame, gzip
        t      (N,) float64 [s], optional time stamps

Examples
--------
>>> import os, tempfile, numpy as np
>>> from motionfusion.io.depth import read_depth, write_depth_h5
>>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240
>>> from motionfusion.sensors.depth_sequence import DepthSequence
>>> z = np.full((2, 240, 320), 1.5); z[:, :10] = np.nan
>>> p = os.path.join(tempfile.mkdtemp(), "d.h5")
>>> write_depth_h5(p, DepthSequence(z, KINECT_V1_320x240, rate=30.0))
>>> seq = read_depth(p)                      # lazy: frames are read on access
>>> len(seq), seq.intrinsics.name, float(seq.frame(1)[20, 20]), bool(np.isnan(seq.frame(0)[0, 0]))
(2, 'kinect_v1_320x240', 1.5, True)
"""
from __future__ import annotations

import glob as _glob
import json
import math
import re
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..sensors.depth_camera import (CAMERA_ALIASES, PRESETS, CameraIntrinsics, CameraPose, depth_to_mm,
                                    preset, preset_rate)
from ..sensors.depth_sequence import DepthSequence
from ._text import fmt_suffix
from .atomic import OutputExistsError, atomic_path

__all__ = [
    "DEPTH_IMAGE_FORMATS", "LazyFrames", "H5DepthFrames",
    "read_depth", "read_depth_h5", "write_depth_h5", "write_depth_group", "read_depth_group",
    "create_depth_group", "create_mm_dataset", "write_depth_pngs", "read_png_depth", "write_png_depth",
    "read_intrinsics", "camera_rate", "parse_size", "read_views", "describe_depth", "is_depth_input",
    "depth_files",
]

DEPTH_IMAGE_FORMATS = (".png", ".u16", ".raw", ".npy")
_RAW = (".u16", ".raw")
_GLOB = re.compile(r"[*?\[]")


# ------------------------------------------------------------------------------ array-likes
class LazyFrames:
    """An ``(N, H, W)`` float64 array-like (metres, NaN = none) whose frames are read on access.

    ``read(i)`` returns frame ``i`` as float metres; ``read_block(a, b)`` (optional) frames
    ``a:b`` at once. Supports ``len``, ``shape``, ``dtype``, ``ndim``, ``x[i]``, ``x[a:b:s]``,
    ``x[i, rows, cols]`` and ``np.asarray(x)`` (reads everything).
    """

    dtype = np.dtype(np.float64)
    ndim = 3

    def __init__(self, n: int, frame_shape, read, read_block=None, source: str = ""):
        self.shape = (int(n), int(frame_shape[0]), int(frame_shape[1]))
        self._read = read
        self._block = read_block
        self.source = source

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.source!r}, shape={self.shape})"

    def _index(self, i) -> int:
        i = int(i)
        n = self.shape[0]
        if not -n <= i < n:
            raise IndexError(f"frame {i} outside 0…{n - 1} of {self.source}")
        return i + n if i < 0 else i

    def __getitem__(self, key):
        rest = ()
        if isinstance(key, tuple):
            key, rest = (key[0], key[1:]) if key else (slice(None), ())
        if key is Ellipsis:
            key = slice(None)
        if isinstance(key, (int, np.integer)):
            out = self._read(self._index(key))
            return out[rest] if rest else out
        if isinstance(key, slice):
            idx = range(self.shape[0])[key]
            if len(idx) == 0:
                out = np.zeros((0, *self.shape[1:]))
            elif self._block is not None and idx.step == 1:
                out = self._block(idx.start, idx.stop)
            else:
                out = np.stack([self._read(i) for i in idx])
            return out[(slice(None),) + rest] if rest else out
        if isinstance(key, (list, np.ndarray)):
            out = np.stack([self._read(self._index(i)) for i in np.asarray(key).reshape(-1)])
            return out[(slice(None),) + rest] if rest else out
        raise TypeError(f"cannot index depth frames with {key!r}")

    def __array__(self, dtype=None, copy=None):
        a = self[:]
        return a if dtype is None else a.astype(dtype)


def _to_metres(a, scale: float) -> np.ndarray:
    """Unsigned depth units (0 = none, ``scale`` per metre) → float metres with NaN."""
    a = np.asarray(a)
    out = a.astype(np.float64) / float(scale)
    out[a == 0] = np.nan
    return out


def _float_metres(a) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out[~(np.isfinite(out) & (out > 0))] = np.nan
    return out


class H5DepthFrames(LazyFrames):
    """Lazy view of an HDF5 uint16 dataset (``units`` "mm") as float metres.

    The file is **reopened for every access** (see the module docstring); ``path`` and ``name``
    (e.g. ``"/depth/depth"``) locate the dataset.
    """

    def __init__(self, path, name: str, scale: float = 1000.0):
        import h5py

        self.path, self.name, self.scale = str(path), name, float(scale)
        with h5py.File(self.path, "r") as f:
            shape = f[name].shape
        super().__init__(shape[0], shape[1:], self._one, self._range, f"{path}:{name}")

    def _one(self, i):
        import h5py

        with h5py.File(self.path, "r") as f:
            return _to_metres(f[self.name][i], self.scale)

    def _range(self, a, b):
        import h5py

        with h5py.File(self.path, "r") as f:
            return _to_metres(f[self.name][a:b], self.scale)

    def __reduce__(self):
        return (H5DepthFrames, (self.path, self.name, self.scale))


# ------------------------------------------------------------------------------ intrinsics
def read_intrinsics(spec) -> CameraIntrinsics:
    """Camera intrinsics from a preset name, a JSON file, or a :class:`CameraIntrinsics` (returned).

    The JSON file holds ``{"fx": …, "fy": …, "cx": …, "cy": …, "width": …, "height": …}`` (pixels;
    optional ``near``, ``far`` [m], ``name``, ``rate`` [Hz]). ``cx, cy`` follow this package's
    pixel-edge convention (pixel centres at +0.5); a calibration from OpenCV/ROS (pixel centres at
    integers) says ``"convention": "opencv"`` and gets 0.5 px added.

    Raises
    ------
    FormatError
        The JSON file is unreadable or a field is missing or not a number (the message names it).
    UnknownNameError
        Neither a file nor a preset name.

    Examples
    --------
    >>> read_intrinsics("kinect1").shape
    (480, 640)
    """
    if isinstance(spec, CameraIntrinsics):
        return spec
    p = Path(str(spec))
    if p.suffix.lower() == ".json" or p.is_file():
        return _intrinsics_json(p)[0]
    return preset(str(spec))


def _intrinsics_json(p: Path):
    if not p.is_file():
        raise FormatError(p, "no such file")
    try:
        d = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FormatError(p, f"not JSON ({e})") from None
    if not isinstance(d, dict):
        raise FormatError(p, "expected a JSON object {\"fx\": …, \"fy\": …, \"cx\": …, \"cy\": …, \"width\": …, "
                             "\"height\": …}")
    vals = {}
    for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far", "rate"):
        if k not in d:
            if k in ("near", "far", "rate"):
                continue
            raise FormatError(p, f"missing field '{k}' (need fx, fy, cx, cy, width, height)")
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) and k != "far":
            raise FormatError(p, f"field '{k}': expected a finite number, got {v!r}")
        if k in ("width", "height") and not float(v).is_integer():
            raise FormatError(p, f"field '{k}': expected an integer number of pixels, got {v!r}")
        vals[k] = float(v)
    conv = str(d.get("convention", "pixel-edge")).lower()
    if conv not in ("pixel-edge", "opencv", "ros"):
        raise FormatError(p, f"field 'convention': expected 'pixel-edge' or 'opencv', got {conv!r}")
    half = 0.5 if conv in ("opencv", "ros") else 0.0
    try:
        intr = CameraIntrinsics(vals["fx"], vals["fy"], vals["cx"] + half, vals["cy"] + half, int(vals["width"]),
                                int(vals["height"]), vals.get("near", 0.0), vals.get("far", math.inf),
                                str(d.get("name", p.stem)))
    except ParameterError as e:
        raise FormatError(p, str(e)) from None
    if "rate" in vals and not vals["rate"] > 0:
        raise FormatError(p, f"field 'rate': expected a frame rate > 0 Hz, got {vals['rate']!r}")
    return intr, vals.get("rate")


def camera_rate(spec) -> float | None:
    """The frame rate (Hz) a camera spec implies: a preset's rate, a JSON file's ``rate``, else None."""
    if spec is None or isinstance(spec, CameraIntrinsics):
        name = getattr(spec, "name", "")
        return preset_rate(name) if name in PRESETS else None
    p = Path(str(spec))
    if p.suffix.lower() == ".json" or p.is_file():
        return _intrinsics_json(p)[1]
    return preset_rate(str(spec))


def parse_size(size) -> tuple[int, int] | None:
    """``"640x480"`` or (640, 480) → (width, height); None stays None."""
    if size is None:
        return None
    if isinstance(size, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", size)
        if not m:
            raise ParameterError(f"--size: expected WIDTHxHEIGHT such as 640x480, got {size!r}")
        w, h = int(m.group(1)), int(m.group(2))
    else:
        w, h = (int(v) for v in size)
    if w < 1 or h < 1:
        raise ParameterError(f"--size: width and height must be positive, got {size!r}")
    return w, h


def _default_intrinsics(path, shape) -> CameraIntrinsics:
    for c in PRESETS.values():
        if c.shape == tuple(shape):
            return c
    raise FormatError(path, f"{shape[1]}x{shape[0]} frames match no camera preset; pass --camera "
                            f"({', '.join(sorted(CAMERA_ALIASES))} or an intrinsics JSON file)")


# ------------------------------------------------------------------------------ PNG
def read_png_depth(path) -> np.ndarray:
    """The raw unsigned values (H, W) uint16 of a 16-bit grayscale PNG (0 = no measurement)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            mode = im.mode
            a = np.array(im)
    except FileNotFoundError:
        raise FormatError(path, "no such file") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise FormatError(path, f"cannot read as PNG ({e})") from None
    if mode.startswith("I;16") or (mode == "I" and a.size and a.min() >= 0 and a.max() <= 65535):
        return a.astype(np.uint16, copy=False)
    raise FormatError(path, f"expected a 16-bit grayscale depth PNG, got PIL mode {mode!r} "
                            f"({'8-bit: not depth' if mode in ('L', 'P', 'RGB', 'RGBA') else 'unsupported'})")


def write_png_depth(path, values, *, force: bool = False) -> None:
    """Write (H, W) uint16 values as a 16-bit grayscale PNG (atomically)."""
    from PIL import Image

    v = np.asarray(values)
    if v.dtype != np.uint16 or v.ndim != 2:
        raise ParameterError(f"write_png_depth: expected a (H, W) uint16 array, got {v.dtype} {v.shape}")
    with atomic_path(path, force=force) as tmp:
        Image.fromarray(v).save(tmp, format="PNG")


def _to_units(z, scale: float) -> np.ndarray:
    """Float metres (NaN = none) → uint16 in units of 1/scale m (0 = none, out of range → 0)."""
    if scale == 1000.0:
        return depth_to_mm(z)
    d = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore"):
        u = np.rint(d * scale)
        ok = np.isfinite(u) & (u >= 1) & (u <= 65535)
    return np.where(ok, u, 0).astype(np.uint16)


# ------------------------------------------------------------------------------ files
def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def depth_files(path) -> list[Path]:
    """The frame files of a depth input: a folder's depth images (one kind), a glob's matches, or
    the file itself; in natural order (``frame2`` before ``frame10``)."""
    s = str(path)
    if _GLOB.search(s) and not Path(s).exists():
        files = [Path(f) for f in _glob.glob(s) if Path(f).is_file()]
        if not files:
            raise FormatError(path, "the pattern matches no file")
    elif Path(s).is_dir():
        files = [f for f in Path(s).iterdir() if f.is_file() and fmt_suffix(f) in DEPTH_IMAGE_FORMATS
                 and not f.name.startswith(".")]
        if not files:
            held = sorted({fmt_suffix(f) or "(no extension)" for f in Path(s).iterdir()
                           if f.is_file() and not f.name.startswith(".")})
            raise FormatError(path, f"folder holds no depth images ({', '.join(DEPTH_IMAGE_FORMATS)})"
                                    + (f"; it holds {', '.join(held[:6])} files: name one file, not the folder"
                                       if held else "; it is empty"))
    else:
        if not Path(s).is_file():
            raise FormatError(path, "no such file")
        return [Path(s)]
    kinds = sorted({fmt_suffix(f) for f in files})
    if len(kinds) > 1:
        raise FormatError(path, f"mixed depth file types {', '.join(kinds)}; select one with a glob ('*.png')")
    if kinds[0] not in DEPTH_IMAGE_FORMATS:
        raise FormatError(path, f"unknown depth image type {kinds[0]!r}; expected one of {', '.join(DEPTH_IMAGE_FORMATS)}")
    return sorted(files, key=_natural_key)


def is_depth_input(path) -> bool:
    """True for inputs :func:`read_depth` reads as depth images (not HDF5): a folder, a glob, or a
    ``.png``/``.u16``/``.raw``/``.npy`` file."""
    s = str(path)
    if _GLOB.search(s) and not Path(s).exists():
        return True
    return Path(s).is_dir() or fmt_suffix(s) in DEPTH_IMAGE_FORMATS


def _raw_frames(path, size, intrinsics):
    """(W, H) and frame count of a raw uint16 file."""
    nbytes = Path(path).stat().st_size
    if size is None and intrinsics is not None:
        size = (intrinsics.width, intrinsics.height)
    if size is None:
        hits = [c for c in PRESETS.values() if c.width * c.height * 2 == nbytes]
        if not hits:
            raise FormatError(path, f"raw depth of {nbytes} bytes: pass --size WIDTHxHEIGHT (no preset resolution "
                                    f"has frames of this size)")
        size = (hits[0].width, hits[0].height)
    w, h = size
    fb = w * h * 2
    if nbytes == 0 or nbytes % fb:
        raise FormatError(path, f"{nbytes} bytes is not a whole number of {w}x{h} uint16 frames ({fb} bytes each)")
    return (w, h), nbytes // fb


def read_depth(path, *, camera=None, size=None, depth_scale: float = 1000.0, rate: float | None = None,
               lazy: bool = True) -> DepthSequence:
    """Read any supported depth input as a :class:`DepthSequence` (see the module docstring).

    Parameters
    ----------
    path : str or Path
        A 16-bit PNG, raw ``.u16``/``.raw``, ``.npy``, or ``.h5`` file; a folder of one kind of
        them; or a glob pattern (quote it in the shell).
    camera : str, Path or CameraIntrinsics, optional
        Preset name or intrinsics JSON; default: the HDF5 file's own, else a preset of the frame
        size.
    size : "WxH" or (W, H), optional
        Frame size of raw files (default: from ``camera`` or the file size).
    depth_scale : float
        Units per metre of integer depth (PNG, raw, integer .npy): 1000 = millimetres, TUM RGB-D 5000.
    rate : float, optional
        Frame rate in Hz (default: the file's, else the camera's, else 30). Folders whose file
        names are time stamps in seconds (TUM: ``1305031102.160407.png``) also get ``t`` from them.
    lazy : bool
        Read frames on access (default) or all at once.

    Returns
    -------
    DepthSequence
        ``meta["source"]`` names the input.
    """
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise ParameterError(f"depth_scale: expected units per metre > 0, got {depth_scale!r}")
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate: expected a frame rate > 0 Hz, got {rate!r}")
    wh = parse_size(size)
    s = str(path)
    if fmt_suffix(s) in (".h5", ".hdf5") and not Path(s).is_dir():
        seq = read_depth_h5(path, lazy=lazy)
        if camera is not None:
            intr = read_intrinsics(camera)
            if intr.shape != seq.shape:
                raise ParameterError(f"--camera {camera}: {intr.width}x{intr.height} but {path} has "
                                     f"{seq.shape[1]}x{seq.shape[0]} frames")
            seq.intrinsics = intr
        if rate is not None:
            seq.rate, seq.t = float(rate), None
        return seq
    if fmt_suffix(s) in (".ply", ".obj"):
        raise FormatError(path, "a point cloud, not a depth image: read it with io.pointcloud.read_point_cloud "
                                "(or read_views)")
    intr = read_intrinsics(camera) if camera is not None else None
    files = depth_files(path)
    kind = fmt_suffix(files[0])
    meta = {"source": s, "format": kind.lstrip("."), "depth_scale": float(depth_scale)}
    if kind == ".npy":
        if len(files) > 1:
            arrays = [np.load(f, mmap_mode="r") for f in files]
            for f, a in zip(files, arrays):
                if a.ndim != 2:
                    raise FormatError(f, f"a folder of .npy files needs one (H, W) frame per file, got {a.shape}")
            frames = _ListFrames(files, lambda f: _npy_metres(np.load(f), f, depth_scale), arrays[0].shape)
        else:
            a = np.load(files[0], mmap_mode="r")
            if a.ndim == 2:
                a = a[None]
            if a.ndim != 3:
                raise FormatError(files[0], f"expected an (N, H, W) or (H, W) array, got shape {a.shape}")
            _npy_kind(a, files[0])
            f0 = files[0]
            frames = LazyFrames(a.shape[0], a.shape[1:], lambda i: _npy_metres(a[i], f0, depth_scale),
                                lambda i, j: _npy_metres(a[i:j], f0, depth_scale), str(f0))
        is_float = _npy_kind(np.load(files[0], mmap_mode="r"), files[0]) == "f"
        meta["units_in_file"] = "m" if is_float else f"1/{depth_scale:g} m"
    elif kind == ".png":
        first = read_png_depth(files[0])
        frames = _ListFrames(files, lambda f: _to_metres(read_png_depth(f), depth_scale), first.shape)
        meta["units_in_file"] = f"1/{depth_scale:g} m"
    else:  # raw
        (w, h), n = _raw_frames(files[0], wh, intr)
        if len(files) == 1:
            mm = np.memmap(files[0], dtype="<u2", mode="r", shape=(n, h, w))
            frames = LazyFrames(n, (h, w), lambda i: _to_metres(mm[i], depth_scale),
                                lambda i, j: _to_metres(mm[i:j], depth_scale), str(files[0]))
        else:
            for f in files:
                if _raw_frames(f, (w, h), None)[1] != 1:
                    raise FormatError(f, f"expected one {w}x{h} frame per file in a folder of raw frames")
            frames = _ListFrames(files, lambda f: _to_metres(np.fromfile(f, dtype="<u2").reshape(h, w),
                                                             depth_scale), (h, w))
        meta["units_in_file"] = f"1/{depth_scale:g} m (uint16 little-endian)"
    if intr is None:
        intr = _default_intrinsics(path, frames.shape[1:])
    elif intr.shape != frames.shape[1:]:
        raise FormatError(path, f"frames are {frames.shape[2]}x{frames.shape[1]} but the camera "
                                f"{intr.name or camera} is {intr.width}x{intr.height}")
    t = _stamps(files) if len(files) > 1 else None
    if rate is None:
        rate = (1.0 / float(np.median(np.diff(t))) if t is not None
                else camera_rate(camera if camera is not None else intr) or 30.0)
    if len(files) > 1:
        meta["files"] = len(files)
    depth = frames if lazy else frames[:]
    return DepthSequence(depth, intr, rate=float(rate), t=t, meta=meta)


class _ListFrames(LazyFrames):
    """One file per frame."""

    def __init__(self, files, read_file, frame_shape):
        self.files = list(files)
        shp = tuple(frame_shape)

        def one(i):
            z = read_file(self.files[i])
            if z.shape != shp:
                raise FormatError(self.files[i], f"frame is {z.shape[1]}x{z.shape[0]}, the first frame "
                                                 f"{shp[1]}x{shp[0]}")
            return z

        super().__init__(len(self.files), shp, one, None, str(Path(self.files[0]).parent))


#: Largest float depth [m] accepted from a .npy (the uint16-mm container's limit, 65.535 m): larger
#: values are millimetres saved as float, not metres.
_MAX_FLOAT_METRES = 65.535


def _npy_kind(a, path) -> str:
    if np.issubdtype(a.dtype, np.floating):
        return "f"
    if np.issubdtype(a.dtype, np.unsignedinteger) or np.issubdtype(a.dtype, np.signedinteger):
        return "i"
    raise FormatError(path, f"expected float metres or integer depth units, got dtype {a.dtype}")


def _npy_metres(a, path, scale) -> np.ndarray:
    a = np.asarray(a)
    if _npy_kind(a, path) == "f":
        if np.isinf(a).any():
            raise FormatError(path, "depth holds infinite values (use NaN for no measurement)")
        z = _float_metres(a)
        if z.size and np.nanmax(z, initial=0.0) > _MAX_FLOAT_METRES:
            raise FormatError(path, f"a float .npy is depth in metres, but it holds values up to "
                                    f"{np.nanmax(z):g} (no depth camera measures beyond "
                                    f"{_MAX_FLOAT_METRES:g} m): millimetres? save it as an integer "
                                    f"array (units per metre: --depth-scale) or divide by 1000")
        return z
    if a.size and a.min() < 0:
        raise FormatError(path, f"integer depth cannot be negative (min {a.min()})")
    return _to_metres(a, scale)


def _stamps(files):
    """TUM-style names ``<seconds>.<fraction>.png`` → time stamps from the first (else None)."""
    try:
        vals = [float(f.name[: -len(f.suffix)]) for f in files
                if re.fullmatch(r"\d+\.\d+", f.name[: -len(f.suffix)])]
    except ValueError:
        return None
    if len(vals) != len(files):
        return None
    t = np.asarray(vals) - vals[0]
    return t if np.all(np.diff(t) > 0) else None


# ------------------------------------------------------------------------------ HDF5
def create_mm_dataset(g, name: str, n_frames: int, shape, *, units: str = "mm"):
    """An empty (N, H, W) uint16 dataset in ``g``, chunked by frame and gzip-compressed, to fill frame
    by frame (``ds[i] = depth_to_mm(z)``); 0 = no measurement."""
    H, W = shape
    ds = g.create_dataset(name, shape=(int(n_frames), H, W), dtype=np.uint16, chunks=(1, H, W),
                          compression="gzip", compression_opts=4, fillvalue=0)
    ds.attrs["units"] = units
    return ds


def create_depth_group(f, intrinsics: CameraIntrinsics, *, n_frames: int, rate: float, pose=None, t=None,
                       meta=None, name: str = "depth"):
    """Create the ``/depth`` group (attributes and an empty pre-sized ``depth`` dataset) to stream
    frames into: ``g["depth"][i] = depth_to_mm(frame)``. Returns the group."""
    from .hdf5 import _dumps

    g = f.create_group(name)
    i = intrinsics
    for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far"):
        g.attrs[k] = float(getattr(i, k))
    g.attrs["camera"] = i.name
    g.attrs["rate"] = float(rate)
    if pose is not None:
        g.attrs["pose_q"] = np.asarray(pose.q, dtype=float)
        g.attrs["pose_t"] = np.asarray(pose.t, dtype=float)
    g.attrs["meta"] = _dumps(dict(meta or {}))
    create_mm_dataset(g, "depth", n_frames, i.shape)
    if t is not None:
        g.create_dataset("t", data=np.asarray(t, dtype=float)).attrs["units"] = "s"
    return g


def write_depth_group(f, seq: DepthSequence, *, name: str = "depth", progress=False):
    """Write a sequence as the ``/depth`` group of an open HDF5 file, frame by frame (a lazy
    sequence is never read whole). Returns the group."""
    from ..progress import track

    g = create_depth_group(f, seq.intrinsics, n_frames=len(seq), rate=seq.rate, pose=seq.pose, t=seq.t,
                           meta=seq.meta, name=name)
    ds = g["depth"]
    for i in track(range(len(seq)), progress=progress, desc="writing depth", unit="frame"):
        ds[i] = depth_to_mm(seq.frame(i))
    return g


def _attr_str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def read_depth_group(g, path, lazy: bool = True) -> DepthSequence:
    """The ``/depth`` group of an open file as a :class:`DepthSequence` (lazy: an
    :class:`H5DepthFrames` that reopens ``path`` per access; else read now)."""
    from .hdf5 import _rate_attr

    if "depth" not in g:
        raise FormatError(path, f"{g.name} has no 'depth' dataset")
    ds = g["depth"]
    u = _attr_str(ds.attrs.get("units", ""))
    if u != "mm":
        raise FormatError(path, f"{ds.name} has units {u!r}; expected 'mm'")
    if ds.ndim != 3 or ds.dtype.kind not in "ui":
        raise FormatError(path, f"{ds.name}: expected (N, H, W) integer millimetres, got {ds.dtype} {ds.shape}")
    a = g.attrs
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height", "near", "far") if k not in a]
    if missing:
        raise FormatError(path, f"{g.name} lacks the attributes {', '.join(missing)}")
    try:
        intr = CameraIntrinsics(float(a["fx"]), float(a["fy"]), float(a["cx"]), float(a["cy"]), int(a["width"]),
                                int(a["height"]), float(a["near"]), float(a["far"]), _attr_str(a.get("camera", "")))
    except ParameterError as e:
        raise FormatError(path, f"{g.name}: {e}") from None
    pose = CameraPose(np.asarray(a["pose_q"]), np.asarray(a["pose_t"])) if "pose_q" in a and "pose_t" in a else None
    try:
        meta = json.loads(_attr_str(a["meta"])) if "meta" in a else {}
    except json.JSONDecodeError:
        raise FormatError(path, f"{g.name}: attribute 'meta' is not JSON") from None
    for k in ("noise", "seed", "floor"):  # recording attributes of format_version ≤ 2 files
        if k in a and k not in meta:
            v = a[k]
            meta[k] = _attr_str(v) if isinstance(v, (str, bytes)) else v.item() if hasattr(v, "item") else v
    meta.setdefault("source", str(path))
    t = None
    if "t" in g:
        if _attr_str(g["t"].attrs.get("units", "s")) != "s":
            raise FormatError(path, f"{g.name}/t: expected units 's'")
        t = g["t"][()]
    depth = H5DepthFrames(path, ds.name) if lazy else _to_metres(ds[()], 1000.0)
    try:
        return DepthSequence(depth, intr, rate=_rate_attr(g), pose=pose, t=t, meta=meta)
    except ParameterError as e:
        raise FormatError(path, f"{g.name}: {e}") from None


def read_depth_h5(path, *, lazy: bool = True, group: str = "depth") -> DepthSequence:
    """The ``/depth`` group of a project container (see :func:`read_depth_group`)."""
    from .hdf5 import open_checked

    with open_checked(path, group) as f:
        return read_depth_group(f[group], path, lazy=lazy)


def write_depth_h5(path, seq: DepthSequence, *, force: bool = False, sources=(), progress=False) -> None:
    """Write a sequence alone into a new project container (atomically)."""
    from . import hdf5

    with hdf5.create(path, force=force, sources=list(sources) or [seq.meta.get("source", "")]) as f:
        write_depth_group(f, seq, progress=progress)


def write_depth_pngs(folder, seq: DepthSequence, *, depth_scale: float = 1000.0, force: bool = False,
                     name: str = "depth_{i:06d}.png", progress=False) -> list[Path]:
    """Write every frame as a 16-bit PNG (``depth_scale`` units per metre, 0 = none) into ``folder``.

    The folder is created if needed; existing PNGs of the same names are not overwritten without
    ``force``, and a folder holding other depth frames (which would be read back with these) is
    refused. Returns the paths written.
    """
    from ..progress import track

    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise ParameterError(f"depth_scale: expected units per metre > 0, got {depth_scale!r}")
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputExistsError(folder)
    paths = [folder / name.format(i=i) for i in range(len(seq))]
    if folder.is_dir():
        # a folder of frames is read back whole: frames left from another sequence would join it
        new = {p.name for p in paths}
        other = sorted((f for f in folder.iterdir() if f.is_file() and f.suffix.lower() in DEPTH_IMAGE_FORMATS
                        and f.name not in new), key=_natural_key)
        if other:
            raise ParameterError(f"{folder}: holds {len(other)} other depth frame file(s) ({other[0].name}"
                                 f"{', …' if len(other) > 1 else ''}) that would be read back with the "
                                 f"{len(paths)} written; write into an empty or new folder")
    if not force:
        for p in paths:
            if p.exists():
                raise OutputExistsError(p)
    folder.mkdir(parents=True, exist_ok=True)
    for i in track(range(len(seq)), progress=progress, desc="writing PNG", unit="frame"):
        write_png_depth(paths[i], _to_units(seq.frame(i), depth_scale), force=force)
    return paths


# ------------------------------------------------------------------------------ views, info
def read_views(path, *, camera=None, size=None, depth_scale: float = 1000.0, unit: float = 1.0, world: bool = False,
               frames=None):
    """One :class:`PointCloud` per view from any depth or cloud input (the shape fit's input).

    A PLY/OBJ file (or a folder/glob of them) gives its clouds (``unit`` metres per file unit);
    any depth input gives the valid pixels of each frame back-projected through its intrinsics
    (camera frame, or the world frame with ``world`` and a posed sequence). ``frames`` selects
    frame indices of a depth input.

    Returns
    -------
    list of PointCloud
    """
    from ..sensors.point_cloud import PointCloud
    from .pointcloud import CLOUD_FORMATS, read_point_cloud

    s = str(path)
    cloud_files = None
    if fmt_suffix(s) in CLOUD_FORMATS and Path(s).is_file():
        cloud_files = [Path(s)]
    elif Path(s).is_dir() or (_GLOB.search(s) and not Path(s).exists()):
        cand = sorted((Path(f) for f in (_glob.glob(s) if not Path(s).is_dir() else Path(s).iterdir())),
                      key=_natural_key)
        clouds = [f for f in cand if fmt_suffix(f) in CLOUD_FORMATS]
        if clouds and len(clouds) == len([f for f in cand if Path(f).is_file() and not f.name.startswith(".")]):
            cloud_files = clouds
    if cloud_files is not None:
        return [read_point_cloud(f, unit=unit) for f in cloud_files]
    seq = read_depth(path, camera=camera, size=size, depth_scale=depth_scale)
    idx = range(len(seq)) if frames is None else [int(i) for i in frames]
    return [PointCloud.from_depth(seq.frame(i), seq.intrinsics, seq.pose if world else None,
                                  source=f"{s} frame {i}") for i in idx]


def describe_depth(path, *, camera=None, size=None, depth_scale: float = 1000.0, max_frames: int = 200) -> dict:
    """Facts for ``motionfusion info`` about a depth input or point cloud: frames, resolution,
    valid-pixel fraction and depth range (over at most ``max_frames`` evenly spaced frames), or
    points and bounding box of a cloud."""
    from .pointcloud import CLOUD_FORMATS, read_point_cloud

    s = str(path)
    if fmt_suffix(s) in CLOUD_FORMATS and not Path(s).is_dir():
        pc = read_point_cloud(path)
        lo, hi = pc.bounds()
        return {"kind": "point cloud", "points": len(pc), "normals": pc.normals is not None,
                "bbox_min_m": np.round(lo, 4).tolist(), "bbox_max_m": np.round(hi, 4).tolist(),
                "extent_m": np.round(hi - lo, 4).tolist(), "units": "m (as stored in the file)"}
    seq = read_depth(path, camera=camera, size=size, depth_scale=depth_scale)
    N = len(seq)
    idx = np.unique(np.linspace(0, N - 1, min(N, max_frames)).astype(int)) if N else np.zeros(0, int)
    n_ok, lo, hi = 0, np.inf, -np.inf
    for i in idx:
        z = seq.frame(int(i))
        ok = np.isfinite(z)
        n_ok += int(ok.sum())
        if ok.any():
            lo, hi = min(lo, float(z[ok].min())), max(hi, float(z[ok].max()))
    H, W = seq.shape
    kind = {"png": "depth images (16-bit PNG)", "u16": "depth frames (raw uint16)", "raw": "depth frames (raw uint16)",
            "npy": "depth array (.npy)"}.get(seq.meta.get("format", ""), "depth sequence (/depth)")
    if Path(s).is_dir() or seq.meta.get("files"):
        kind += ", one file per frame"
    out = {"kind": kind, "frames": N, "resolution": f"{W}x{H}", "rate_hz": seq.rate,
           "duration_s": round(seq.duration, 3), "camera": seq.intrinsics.name,
           "valid_fraction": round(n_ok / float(max(len(idx), 1) * H * W), 4),
           "depth_min_m": round(lo, 4) if lo <= hi else None, "depth_max_m": round(hi, 4) if lo <= hi else None}
    if len(idx) < N:
        out["sampled_frames"] = int(len(idx))
    out["units"] = "m (file: " + str(seq.meta.get("units_in_file", "uint16 mm")) + ")"
    return out
