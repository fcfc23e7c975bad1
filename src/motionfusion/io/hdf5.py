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

Shapes: N frames or samples, C channels, B bones, S sensors.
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
    """JSON text of ``d`` for an HDF5 attribute; NumPy arrays and scalars become lists and numbers.

    Parameters
    ----------
    d : object
        JSON-able data, possibly holding NumPy values (anything else becomes ``str``).

    Returns
    -------
    text : str

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.io.hdf5 import dumps_json
    >>> dumps_json({"rate": np.float64(100.0), "axes": np.arange(3)})
    '{"rate": 100.0, "axes": [0, 1, 2]}'
    """
    return json.dumps(d, default=_json_default)


@contextlib.contextmanager
def create(path, force: bool = False, sources=()):
    """Open a new container for writing; it appears at ``path`` only when complete.

    A context manager yielding the open ``h5py.File`` with the root attributes
    (``format_version``, ``creator``, ``sources``) written.

    Parameters
    ----------
    path : str or os.PathLike
        The container to write.
    force : bool, optional
        Replace an existing file (default False: refuse).
    sources : iterable of str, optional
        Source files, stored as a JSON list.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is False (see :mod:`motionfusion.io.atomic`).

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.io.hdf5 import create, open_checked
    >>> tmp = tempfile.TemporaryDirectory(); d = tmp.name
    >>> with create(os.path.join(d, "x.h5"), sources=["clip.amc"]) as f:
    ...     _ = f.create_group("extra")
    >>> with open_checked(os.path.join(d, "x.h5"), "extra") as f:
    ...     int(f.attrs["format_version"]), f.attrs["sources"]
    (2, '["clip.amc"]')
    >>> tmp.cleanup()
    """
    with atomic_path(path, force=force) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["creator"] = f"motionfusion {__version__}"
            f.attrs["sources"] = dumps_json([str(s) for s in sources])
            yield f


def open_hdf5(path, hint: str = "") -> h5py.File:
    """Open any HDF5 file for reading.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    hint : str, optional
        Added to the message when the file is not HDF5.

    Returns
    -------
    f : h5py.File
        Open for reading; the caller closes it.

    Raises
    ------
    FormatError
        If the file is missing or is not HDF5.

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.errors import FormatError
    >>> from motionfusion.io.hdf5 import open_hdf5
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "notes.txt")
    >>> _ = open(p, "w").write("hello")
    >>> try:
    ...     open_hdf5(p, hint="expected a .h5 container")
    ... except FormatError as e:
    ...     print(str(e).endswith("not an HDF5 file (expected a .h5 container)"))
    True
    >>> tmp.cleanup()
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise FormatError(path, "not an HDF5 file" + (f" ({hint})" if hint else "")) from None


@contextlib.contextmanager
def open_checked(path, group: str | None = None):
    """Open a container for reading; check its version and (optionally) that ``group`` exists.

    A context manager yielding the open ``h5py.File``; it is closed on exit.

    Parameters
    ----------
    path : str or os.PathLike
        The container.
    group : str, optional
        A group that must be there (``"motion"``, ``"imu"`` …).

    Raises
    ------
    FormatError
        If the file is missing, not HDF5, has no ``format_version``, a newer version than this
        motionfusion reads, or lacks ``group``.

    Examples
    --------
    >>> import os, tempfile
    >>> from motionfusion.errors import FormatError
    >>> from motionfusion.io.hdf5 import create, open_checked
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "x.h5")
    >>> with create(p) as f:
    ...     pass
    >>> try:
    ...     with open_checked(p, "imu"):
    ...         pass
    ... except FormatError as e:
    ...     print(str(e).split(": ", 1)[1])
    no '/imu' group (has: nothing)
    >>> tmp.cleanup()
    """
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
        try:
            yield f
        except KeyError as e:
            # h5py's "object/attribute doesn't exist" while a reader walks the file: an incomplete
            # or foreign group, the file's fault (a KeyError of ours, e.g. UnknownNameError, passes)
            msg = str(e.args[0]) if e.args else ""
            if isinstance(e, ParameterError) or not ("Unable to" in msg or "Can't open attribute" in msg):
                raise
            raise FormatError(path, f"incomplete container: a dataset or attribute the reader needs is missing "
                                    f"({msg})") from None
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
    """A string dataset (bytes or str elements) as a list of ``str``.

    Parameters
    ----------
    ds : h5py.Dataset
        A 1-D string dataset.

    Returns
    -------
    strings : list of str

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.io.hdf5 import STRING_DTYPE, create, open_checked, read_strings
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "x.h5")
    >>> with create(p) as f:
    ...     _ = f.create_dataset("names", data=np.array(["hip", "wrist"], dtype=object), dtype=STRING_DTYPE)
    >>> with open_checked(p) as f:
    ...     read_strings(f["names"])
    ['hip', 'wrist']
    >>> tmp.cleanup()
    """
    return [s.decode() if isinstance(s, bytes) else str(s) for s in ds[()]]


# ---------------------------------------------------------------------- motion
def write_motion_group(f: h5py.Group, motion: Motion, name: str = "motion") -> None:
    """Write a motion (channels, names, units, labels, time stamps, skeleton) as a group.

    The layout is in the module docstring.

    Parameters
    ----------
    f : h5py.Group
        Parent group (usually the file from :func:`create`).
    motion : Motion
        N frames of C channels.
    name : str, optional
        Group name (default ``"motion"``).

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf
    >>> from motionfusion.motion import Motion
    >>> from motionfusion.io.hdf5 import create, open_checked, read_motion_group, write_motion_group
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "m.h5")
    >>> with create(p) as f:
    ...     write_motion_group(f, Motion(sk, np.zeros((4, sk.n_channels)), rate=120.0), name="take1")
    >>> with open_checked(p, "take1") as f:
    ...     m = read_motion_group(f["take1"])
    >>> m.n_frames, m.rate, m.skeleton.names == sk.names
    (4, 120.0, True)
    >>> tmp.cleanup()
    """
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
    """Read a group written by :func:`write_motion_group`.

    Parameters
    ----------
    g : h5py.Group
        The motion group.

    Returns
    -------
    motion : Motion
        Version-1 groups (``fps`` attribute) read too.

    Raises
    ------
    FormatError
        If the group has no rate.

    Examples
    --------
    See :func:`write_motion_group`.
    """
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
    """Write an IMU stream as a group: sensor names, bones, each field with its ``units``, ``t``.

    Parameters
    ----------
    f : h5py.Group
        Parent group (usually the file from :func:`create`).
    stream : ImuStream
        N samples of S sensors.
    name : str, optional
        Group name (default ``"imu"``).

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.io.hdf5 import create, open_checked, read_imu_group, write_imu_group
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "s.h5")
    >>> with create(p) as f:
    ...     write_imu_group(f, ImuStream(["hip"], rate=50.0, gyr=np.ones((3, 1, 3))))
    >>> with open_checked(p, "imu") as f:
    ...     f["imu/gyr"].attrs["units"], read_imu_group(f["imu"], p).gyr.shape
    ('rad/s', (3, 1, 3))
    >>> tmp.cleanup()
    """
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
    """Read a group written by :func:`write_imu_group`.

    Parameters
    ----------
    g : h5py.Group
        The IMU group.
    path : str, optional
        The file, for messages.

    Returns
    -------
    stream : ImuStream

    Raises
    ------
    FormatError
        If a field is stored in other units than the package's.

    Examples
    --------
    See :func:`write_imu_group`.
    """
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
    """Write a motion and/or an IMU stream into one container (atomically).

    Parameters
    ----------
    path : str or os.PathLike
        The container to write.
    motion : Motion, optional
        Written as ``/motion``.
    imu : ImuStream, optional
        Written as ``/imu``.
    force : bool, optional
        Replace an existing file.
    sources : iterable of str, optional
        Source files, stored as a root attribute.

    Raises
    ------
    ParameterError
        If neither ``motion`` nor ``imu`` is given.
    OutputExistsError
        If ``path`` exists and ``force`` is False.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.io.hdf5 import describe_h5, read_imu_h5, write_h5
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "s.h5")
    >>> acc = np.zeros((10, 2, 3)); acc[..., 2] = 9.81
    >>> write_h5(p, imu=ImuStream(["hip", "wrist"], rate=100.0, acc=acc))
    >>> read_imu_h5(p).names
    ['hip', 'wrist']
    >>> describe_h5(p)["imu"]["samples"]
    10
    >>> tmp.cleanup()
    """
    if motion is None and imu is None:
        raise ParameterError("write_h5: nothing to write")
    with create(path, force=force, sources=sources) as f:
        if motion is not None:
            write_motion_group(f, motion)
        if imu is not None:
            write_imu_group(f, imu)


def read_motion_h5(path) -> Motion:
    """Read the ``/motion`` group of a container.

    Parameters
    ----------
    path : str or os.PathLike
        The container.

    Returns
    -------
    motion : Motion

    Raises
    ------
    FormatError
        If the file is not a readable container or has no ``/motion``.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf
    >>> from motionfusion.motion import Motion
    >>> from motionfusion.io.hdf5 import read_motion_h5, write_h5
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "m.h5")
    >>> write_h5(p, motion=Motion(sk, np.zeros((2, sk.n_channels)), rate=120.0, name="rest"))
    >>> read_motion_h5(p).name
    'rest'
    >>> tmp.cleanup()
    """
    with open_checked(path, "motion") as f:
        return read_motion_group(f["motion"])


def read_imu_h5(path) -> ImuStream:
    """Read the ``/imu`` group of a container.

    Parameters
    ----------
    path : str or os.PathLike
        The container.

    Returns
    -------
    stream : ImuStream

    Raises
    ------
    FormatError
        If the file is not a readable container, has no ``/imu`` or stores other units.

    Examples
    --------
    See :func:`write_h5`.
    """
    with open_checked(path, "imu") as f:
        return read_imu_group(f["imu"], path)


def describe_h5(path) -> dict:
    """Groups and headline facts of a container, for ``motionfusion info``.

    Parameters
    ----------
    path : str or os.PathLike
        The container.

    Returns
    -------
    info : dict
        ``format_version``, ``groups`` and, where present, ``motion`` (frames, channels, rate,
        bones), ``imu`` (sensors, samples, rate, fields, frame) and the headline facts of
        ``database``, ``templates``, ``shape`` and ``scan`` groups (clips, classes, views, …).

    Raises
    ------
    FormatError
        If the file is not a readable container.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> from motionfusion.io.hdf5 import describe_h5, write_h5
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "s.h5")
    >>> write_h5(p, imu=ImuStream(["hip"], rate=50.0, gyr=np.zeros((5, 1, 3))))
    >>> info = describe_h5(p)
    >>> info["groups"], info["imu"]["fields"], info["imu"]["rate"]
    (['imu'], ['gyr'], 50.0)
    >>> tmp.cleanup()
    """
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
        for name, summary in _SUMMARIES.items():
            if name in f and isinstance(f[name], h5py.Group):
                try:
                    out[name] = summary(f[name])
                except (KeyError, ValueError, TypeError, json.JSONDecodeError):
                    out[name] = {}  # a layout this summary does not know: `info` still names the group
    return out


def _attr_text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _attr_json(g, key, default):
    return json.loads(_attr_text(g.attrs[key])) if key in g.attrs else default


def _summary_database(g) -> dict:
    labels = read_strings(g["labels"]) if "labels" in g else []
    clips = g.get("clips")
    n = next((int(clips[k].shape[0]) for k in clips), 0) if isinstance(clips, h5py.Group) else 0
    return {"clips": n, "frames": len(labels), "classes": len(set(labels)),
            "label_column": _attr_text(g.attrs.get("label_column", "")), "layout": _attr_text(g.attrs.get("layout", "")),
            "sensors": _attr_json(g, "sensor_names", []), "features": _attr_json(g, "features", []),
            "rate_hz": float(g.attrs["rate"]) if "rate" in g.attrs else None}


def _summary_templates(g) -> dict:
    keys = sorted(g, key=lambda k: (not k.isdigit(), int(k) if k.isdigit() else 0, k))  # "10" after "9"
    classes = [_attr_text(g[k].attrs.get("label", k)) for k in keys if isinstance(g[k], h5py.Group)]
    return {"classes": len(classes), "labels": classes, "label_column": _attr_text(g.attrs.get("label_column", "")),
            "layout": _attr_text(g.attrs.get("layout", "")), "features": _attr_text(g.attrs.get("features", "")),
            "rate_hz": float(g.attrs["rate"]) if "rate" in g.attrs else None}


def _summary_shape(g) -> dict:
    out = {"n_shape": int(g["phi"].shape[0]), "poses": int(g["poses"].shape[0]) if "poses" in g else 0,
           "residual_mm": round(float(g.attrs["residual_mm"]), 3) if "residual_mm" in g.attrs else None,
           "inputs": _attr_json(g, "inputs", [])}
    if "rest_vertices" in g:
        z = np.asarray(g["rest_vertices"][:, 2])
        out["height_m"] = round(float(z.max() - z.min()), 3)
    return out


def _summary_scan(g) -> dict:
    d = g["depth"]
    return {"views": int(d.shape[0]), "resolution": f"{d.shape[2]}x{d.shape[1]}",
            "camera": _attr_text(g.attrs.get("camera_name", g.attrs.get("camera", ""))),
            "noise": _attr_text(g.attrs.get("noise", "")), "body": _attr_text(g.attrs.get("body", ""))}


#: headline facts of the other groups (written by db build, templates learn, shape fit, scan)
_SUMMARIES = {"database": _summary_database, "templates": _summary_templates, "shape": _summary_shape,
              "scan": _summary_scan}


_dumps = dumps_json  # older private names, kept for modules not yet moved to the public ones
_strs = read_strings
