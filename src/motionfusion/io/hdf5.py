"""The project's own container: HDF5 through h5py.

Layout (``format_version`` 2, see ``CONVENTIONS.md``)::

    /                      attrs: format_version, creator, sources (JSON list of source files)
    /motion                attrs: rate (Hz), name, meta (JSON)
        channels   (N, C)  float64, attrs units="rad|m per channel_units"
        channel_names (C,) str;  channel_units (C,) str ("rad" or "m")
        labels     (N,)    str, optional
        skeleton/          names, parents, offsets [m], rest_rotations [wxyz], tips [m],
                           dof_bone, dof_kind (0 rot, 1 trans), dof_axis, dof_channel, dof_label;
                           attrs meta (JSON)
    /imu                   attrs: rate [Hz], frame, meta (JSON)
        names (S,) str, bones (S,) str (optional)
        q (N,S,4) [1], acc (N,S,3) [m/s^2], gyr (N,S,3) [rad/s], mag (N,S,3) [uT], pos (N,S,3) [m],
        t (N,) [s] (optional time stamps of an irregular log; /motion/t likewise)
                           each with a ``units`` attribute; absent fields are absent datasets

Other rooms add groups (``depth``, ``database``, ``templates``, ``shape``, ``posedb`` …) with the
helpers :func:`create` (atomic, no silent overwrite), :func:`open_checked` (version check),
:data:`STRING_DTYPE` (variable-length UTF-8 strings), :func:`dumps_json` (JSON attributes that
accept NumPy values) and :func:`read_strings` (a string dataset as a list of ``str``).
"""
from __future__ import annotations

import contextlib
import json
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..motion import Motion
from ..sensors.imu import FIELDS, UNITS, ImuStream
from ..skeleton import TRANS, Skeleton
from .atomic import atomic_path
from ..errors import FormatError, ParameterError

FORMAT_VERSION = 2  # 2: stream rates are the attribute "rate" (was "fps"); version-1 files still read
#: dtype of variable-length UTF-8 string datasets
STRING_DTYPE = h5py.string_dtype()
_STR = STRING_DTYPE  # older private name


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def dumps_json(d) -> str:
    """JSON text of ``d`` for an HDF5 attribute; NumPy arrays and scalars become lists and numbers."""
    return json.dumps(d, default=_json_default)


@contextlib.contextmanager
def create(path, force: bool = False, sources=()):
    """Open a new container for writing; it appears at ``path`` only when complete."""
    with atomic_path(path, force=force) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["creator"] = f"motionfusion {__version__}"
            f.attrs["sources"] = dumps_json([str(s) for s in sources])
            yield f


def open_hdf5(path, hint: str = "") -> h5py.File:
    """Open any HDF5 file for reading; a missing or non-HDF5 file is a :class:`FormatError`."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise FormatError(path, "not an HDF5 file" + (f" ({hint})" if hint else "")) from None


@contextlib.contextmanager
def open_checked(path, group: str | None = None):
    """Open a container for reading; check its version and (optionally) that ``group`` exists."""
    path = Path(path)
    f = open_hdf5(path)
    try:
        v = f.attrs.get("format_version")
        if v is None:
            raise FormatError(path, "HDF5 file without a motionfusion 'format_version' attribute")
        if int(v) > FORMAT_VERSION:
            raise FormatError(path, f"format_version {int(v)} is newer than this motionfusion reads "
                                    f"({FORMAT_VERSION}); upgrade motionfusion")
        if group is not None and group not in f:
            raise FormatError(path, f"no '/{group}' group (has: {', '.join(f.keys()) or 'nothing'})")
        yield f
    finally:
        f.close()


def _rate_attr(g: h5py.Group) -> float:
    """The group's ``rate`` attribute (Hz); files written before version 2 call it ``fps``."""
    if "rate" in g.attrs:
        return float(g.attrs["rate"])
    if "fps" in g.attrs:
        return float(g.attrs["fps"])
    raise FormatError(g.file.filename, f"{g.name} has no 'rate' attribute")


def read_strings(ds) -> list[str]:
    """A string dataset (bytes or str elements) as a list of ``str``."""
    return [s.decode() if isinstance(s, bytes) else str(s) for s in ds[()]]


# ---------------------------------------------------------------------- motion
def write_motion_group(f: h5py.Group, motion: Motion, name: str = "motion") -> None:
    g = f.create_group(name)
    sk = motion.skeleton
    g.attrs["rate"] = motion.rate
    g.attrs["name"] = motion.name
    g.attrs["meta"] = dumps_json(motion.meta)
    units = ["rad"] * sk.n_channels
    for c in sk.dof_channel[sk.dof_kind == TRANS]:
        units[c] = "m"
    d = g.create_dataset("channels", data=motion.channels, compression="gzip", compression_opts=4)
    d.attrs["units"] = "per channel_units"
    g.create_dataset("channel_names", data=np.array(sk.channel_names, dtype=object), dtype=STRING_DTYPE)
    g.create_dataset("channel_units", data=np.array(units, dtype=object), dtype=STRING_DTYPE)
    if motion.labels is not None:
        g.create_dataset("labels", data=np.array(motion.labels, dtype=object), dtype=STRING_DTYPE)
    if motion.t is not None:
        g.create_dataset("t", data=motion.t).attrs["units"] = "s"
    s = g.create_group("skeleton")
    s.create_dataset("names", data=np.array(sk.names, dtype=object), dtype=STRING_DTYPE)
    s.create_dataset("parents", data=sk.parents)
    for k, u in (("offsets", "m"), ("rest_rotations", "1 (w,x,y,z)"), ("tips", "m"), ("dof_axis", "1")):
        s.create_dataset(k, data=getattr(sk, k)).attrs["units"] = u
    for k in ("dof_bone", "dof_kind", "dof_channel"):
        s.create_dataset(k, data=getattr(sk, k))
    s.create_dataset("dof_label", data=np.array(sk.dof_label, dtype=object), dtype=STRING_DTYPE)
    s.attrs["meta"] = dumps_json(sk.meta)


def read_motion_group(g: h5py.Group) -> Motion:
    s = g["skeleton"]
    sk = Skeleton(
        names=read_strings(s["names"]), parents=s["parents"][()], offsets=s["offsets"][()],
        rest_rotations=s["rest_rotations"][()], tips=s["tips"][()], dof_bone=s["dof_bone"][()],
        dof_kind=s["dof_kind"][()], dof_axis=s["dof_axis"][()], dof_channel=s["dof_channel"][()],
        dof_label=read_strings(s["dof_label"]), channel_names=read_strings(g["channel_names"]),
        meta=json.loads(s.attrs.get("meta", "{}")),
    )
    labels = np.array(read_strings(g["labels"])) if "labels" in g else None
    return Motion(sk, g["channels"][()], _rate_attr(g), labels, str(g.attrs.get("name", "")),
                  json.loads(g.attrs.get("meta", "{}")), g["t"][()] if "t" in g else None)


# ---------------------------------------------------------------------- imu
def write_imu_group(f: h5py.Group, stream: ImuStream, name: str = "imu") -> None:
    g = f.create_group(name)
    g.attrs["rate"] = stream.rate
    g.attrs["frame"] = stream.frame
    g.attrs["meta"] = dumps_json(stream.meta)
    g.create_dataset("names", data=np.array(stream.names, dtype=object), dtype=STRING_DTYPE)
    if stream.bones:
        g.create_dataset("bones", data=np.array(stream.bones, dtype=object), dtype=STRING_DTYPE)
    for k in FIELDS:
        a = getattr(stream, k)
        if a is not None:
            g.create_dataset(k, data=a, compression="gzip", compression_opts=4).attrs["units"] = UNITS[k]
    if stream.t is not None:
        g.create_dataset("t", data=stream.t).attrs["units"] = "s"


def read_imu_group(g: h5py.Group, path="") -> ImuStream:
    kw = {}
    for k in FIELDS:
        if k in g:
            u = g[k].attrs.get("units", UNITS[k])
            u = u.decode() if isinstance(u, bytes) else str(u)
            if u != UNITS[k]:
                raise FormatError(path, f"/{g.name.strip('/')}/{k} has units {u!r}; expected {UNITS[k]!r}")
            kw[k] = g[k][()]
    t = None
    if "t" in g:
        u = g["t"].attrs.get("units", "s")
        if (u.decode() if isinstance(u, bytes) else str(u)) != "s":
            raise FormatError(path, f"/{g.name.strip('/')}/t has units {u!r}; expected 's'")
        t = g["t"][()]
    return ImuStream(names=read_strings(g["names"]), rate=float(g.attrs["rate"]), frame=str(g.attrs.get("frame", "F_GO")), t=t,
                     bones=read_strings(g["bones"]) if "bones" in g else None,
                     meta=json.loads(g.attrs.get("meta", "{}")), **kw)


# ---------------------------------------------------------------------- files
def write_h5(path, motion: Motion | None = None, imu: ImuStream | None = None, force: bool = False,
             sources=()) -> None:
    """Write a motion and/or an IMU stream into one container (atomically)."""
    if motion is None and imu is None:
        raise ParameterError("write_h5: nothing to write")
    with create(path, force=force, sources=sources) as f:
        if motion is not None:
            write_motion_group(f, motion)
        if imu is not None:
            write_imu_group(f, imu)


def read_motion_h5(path) -> Motion:
    with open_checked(path, "motion") as f:
        return read_motion_group(f["motion"])


def read_imu_h5(path) -> ImuStream:
    with open_checked(path, "imu") as f:
        return read_imu_group(f["imu"], path)


def describe_h5(path) -> dict:
    """Groups and headline facts of a container, for ``motionfusion info``."""
    out = {}
    with open_checked(path) as f:
        out["format_version"] = int(f.attrs["format_version"])
        out["groups"] = list(f.keys())
        if "motion" in f:
            g = f["motion"]
            out["motion"] = {"frames": int(g["channels"].shape[0]), "channels": int(g["channels"].shape[1]),
                             "rate": _rate_attr(g), "bones": int(g["skeleton/names"].shape[0])}
        if "imu" in f:
            g = f["imu"]
            n = next(int(g[k].shape[0]) for k in FIELDS if k in g)
            out["imu"] = {"sensors": read_strings(g["names"]), "samples": n, "rate": float(g.attrs["rate"]),
                          "fields": [k for k in FIELDS if k in g], "frame": str(g.attrs.get("frame", ""))}
    return out


_dumps = dumps_json  # older private names, kept for modules not yet moved to the public ones
_strs = read_strings
