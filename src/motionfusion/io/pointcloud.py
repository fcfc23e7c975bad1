"""Point-cloud files: PLY (ascii, binary little/big endian) and OBJ vertex lists → :class:`PointCloud`.

PLY: the ``vertex`` element's ``x y z`` (any numeric type; ``nx ny nz`` become normals when
present); other elements (faces, edges …) are skipped. OBJ: ``v x y z [w | r g b]`` lines (PDT13
ships its depth views as such vertex-only OBJ clouds) and, when there is one per vertex, ``vn``
normals; faces are ignored. Coordinates are taken as metres (``unit`` scales them: 0.001 for a
file in millimetres); the frame is ``"file"``: a cloud file does not say which frame it is in.

Why our own reader and not ``plyfile``: ``plyfile`` is not installed with the project's
dependencies, and the part needed here — the header and one element decoded with a NumPy
structured dtype — is about eighty lines; lists before the vertex element (rare) are walked
element by element.

Examples
--------
>>> import tempfile, os, numpy as np
>>> from motionfusion.io.pointcloud import read_point_cloud, write_ply
>>> from motionfusion.sensors.point_cloud import PointCloud
>>> p = os.path.join(tempfile.mkdtemp(), "c.ply")
>>> write_ply(p, PointCloud(np.array([[0.0, 0.1, 2.0], [0.2, 0.0, 2.5]])))
>>> pc = read_point_cloud(p)
>>> len(pc), pc.points[1].tolist()
(2, [0.2, 0.0, 2.5])
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError
from ..sensors.point_cloud import PointCloud
from ._text import fmt_suffix, read_text
from .atomic import atomic_path

__all__ = ["CLOUD_FORMATS", "read_point_cloud", "read_ply", "read_obj", "read_ply_header", "write_ply",
           "read_mesh_vertices"]

CLOUD_FORMATS = (".ply", ".obj")

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_point_cloud(path, *, unit: float = 1.0) -> PointCloud:
    """Read a PLY or OBJ point cloud (see the module docstring).

    Parameters
    ----------
    path : str or Path
    unit : float
        Metres per file unit (1: the file is in metres; 0.001: millimetres).

    Returns
    -------
    PointCloud
        ``frame="file"``, ``source`` the path.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    if not (np.isfinite(unit) and unit > 0):
        raise ParameterError(f"unit: expected metres per file unit > 0, got {unit!r}")
    ext = fmt_suffix(path)
    if ext == ".ply":
        P, N, meta = read_ply(path)
    elif ext == ".obj":
        P, N, meta = read_obj(path)
    else:
        raise FormatError(path, f"unknown point-cloud format {ext or '(no extension)'!r}; expected .ply or .obj")
    return PointCloud(P * unit, N, "file", str(path), meta)


def read_mesh_vertices(path) -> np.ndarray:
    """The vertices (P, 3) of a PLY/OBJ mesh in file order and file units (faces are not read)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    ext = fmt_suffix(path)
    if ext not in CLOUD_FORMATS:
        raise FormatError(path, f"expected a .obj or .ply mesh, got {ext or '(no extension)'!r}")
    P, _, _ = read_ply(path) if ext == ".ply" else read_obj(path)
    return P


# ---------------------------------------------------------------------------------------- PLY
def read_ply_header(path) -> dict:
    """The header of a PLY file: ``format``, ``elements`` [(name, count, [(prop, dtype | (count_dtype,
    item_dtype))])], ``comments``, ``data_offset`` (bytes)."""
    path = Path(path)
    with open(path, "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise FormatError(path, "not a PLY file (first line is not 'ply')", line=1)
        fmt, elements, comments = None, [], []
        n = 1
        while True:
            raw = fh.readline()
            n += 1
            if not raw:
                raise FormatError(path, "PLY header without 'end_header'", line=n)
            words = raw.decode("ascii", "replace").split()
            if not words:
                continue
            key = words[0]
            if key == "end_header":
                break
            if key == "format":
                if len(words) < 2 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                    raise FormatError(path, f"unknown PLY format {' '.join(words[1:])!r}", line=n)
                fmt = words[1]
            elif key in ("comment", "obj_info"):
                comments.append(" ".join(words[1:]))
            elif key == "element":
                if len(words) != 3 or not words[2].isdigit():
                    raise FormatError(path, f"expected 'element NAME COUNT', got {raw.strip()!r}", line=n)
                elements.append((words[1], int(words[2]), []))
            elif key == "property":
                if not elements:
                    raise FormatError(path, "property before any element", line=n)
                try:
                    if words[1] == "list":
                        prop = (words[4], (_PLY_TYPES[words[2]], _PLY_TYPES[words[3]]))
                    else:
                        prop = (words[2], _PLY_TYPES[words[1]])
                except (KeyError, IndexError):
                    raise FormatError(path, f"cannot read property line {raw.strip()!r}", line=n) from None
                elements[-1][2].append(prop)
            else:
                raise FormatError(path, f"unexpected PLY header line {raw.strip()!r}", line=n)
        if fmt is None:
            raise FormatError(path, "PLY header has no 'format' line")
        return {"format": fmt, "elements": elements, "comments": comments, "data_offset": fh.tell(),
                "header_lines": n}


def read_ply(path):
    """Vertices (P, 3), normals (P, 3) or None, and meta (header comments) of a PLY file."""
    path = Path(path)
    h = read_ply_header(path)
    names = [e[0] for e in h["elements"]]
    if "vertex" not in names:
        raise FormatError(path, f"PLY file has no 'vertex' element (has: {', '.join(names) or 'none'})")
    vi = names.index("vertex")
    _, count, props = h["elements"][vi]
    pnames = [p[0] for p in props]
    missing = [k for k in "xyz" if k not in pnames]
    if missing:
        raise FormatError(path, f"PLY vertex element lacks the properties {', '.join(missing)} (has: {', '.join(pnames)})")
    if any(isinstance(p[1], tuple) for p in props):
        raise FormatError(path, "PLY vertex element with list properties is not supported")
    with open(path, "rb") as fh:
        fh.seek(h["data_offset"])
        if h["format"] == "ascii":
            data = _ply_ascii_vertices(fh, path, h, vi)
        else:
            end = "<" if h["format"] == "binary_little_endian" else ">"
            for name, n, pr in h["elements"][:vi]:
                _skip_binary_element(fh, path, n, pr, end)
            dt = np.dtype([(p, end + t) for p, t in props])
            buf = fh.read(dt.itemsize * count)
            if len(buf) < dt.itemsize * count:
                raise FormatError(path, f"PLY file ends inside the vertex data ({len(buf) // dt.itemsize} of "
                                        f"{count} vertices)")
            rec = np.frombuffer(buf, dtype=dt, count=count)
            data = {p: rec[p].astype(float) for p in pnames}
    P = np.stack([data["x"], data["y"], data["z"]], axis=1)
    N = np.stack([data[k] for k in ("nx", "ny", "nz")], axis=1) if all(k in data for k in ("nx", "ny", "nz")) else None
    return P, N, {"format": h["format"], "comments": h["comments"]}


def _ply_ascii_vertices(fh, path, h, vi):
    line = h["header_lines"]
    for _, n, _ in h["elements"][:vi]:  # every ascii element row is one line
        for _ in range(n):
            if not fh.readline():
                raise FormatError(path, "PLY file ends before the vertex data")
            line += 1
    _, count, props = h["elements"][vi]
    rows = []
    for k in range(count):
        raw = fh.readline()
        line += 1
        w = raw.split()
        if len(w) < len(props):
            raise FormatError(path, f"expected {len(props)} values for vertex {k}, got {len(w)}"
                              + ("" if raw else " (file ends)"), line=line)
        rows.append(w[:len(props)])
    try:
        a = np.array(rows, dtype=float).reshape(count, len(props))
    except ValueError:
        raise FormatError(path, "non-numeric value in the PLY vertex data") from None
    return {p[0]: a[:, i] for i, p in enumerate(props)}


def _skip_binary_element(fh, path, n, props, end):
    if not any(isinstance(p[1], tuple) for p in props):
        fh.seek(np.dtype([(p, end + t) for p, t in props]).itemsize * n, 1)
        return
    for _ in range(n):  # rows of varying length: walk them
        for _, t in props:
            if isinstance(t, tuple):
                cdt = np.dtype(end + t[0])
                c = fh.read(cdt.itemsize)
                if len(c) < cdt.itemsize:
                    raise FormatError(path, "PLY file ends inside an element before the vertices")
                k = int(np.frombuffer(c, cdt)[0])
                fh.seek(k * np.dtype(t[1]).itemsize, 1)
            else:
                fh.seek(np.dtype(t).itemsize, 1)


def write_ply(path, cloud: PointCloud, *, force: bool = False, ascii: bool = False) -> None:
    """Write a cloud as PLY (``binary_little_endian`` float32 x y z [nx ny nz]; ``ascii`` optional)."""
    P = np.asarray(cloud.points, dtype=np.float32)
    cols = [("x", P[:, 0]), ("y", P[:, 1]), ("z", P[:, 2])]
    if cloud.normals is not None:
        Nn = np.asarray(cloud.normals, dtype=np.float32)
        cols += [("nx", Nn[:, 0]), ("ny", Nn[:, 1]), ("nz", Nn[:, 2])]
    head = ["ply", f"format {'ascii' if ascii else 'binary_little_endian'} 1.0",
            f"comment motionfusion point cloud, metres, frame {cloud.frame}",
            f"element vertex {len(P)}"] + [f"property float {c}" for c, _ in cols] + ["end_header"]
    rec = np.empty(len(P), dtype=[(c, "<f4") for c, _ in cols])
    for c, v in cols:
        rec[c] = v
    with atomic_path(path, force=force) as tmp, open(tmp, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode("ascii"))
        if ascii:
            np.savetxt(fh, np.stack([v for _, v in cols], axis=1), fmt="%.7g")
        else:
            fh.write(rec.tobytes())


# ---------------------------------------------------------------------------------------- OBJ
def read_obj(path):
    """Vertices (P, 3), per-vertex ``vn`` normals (or None) and meta of an OBJ file."""
    path = Path(path)
    V, Nn = [], []
    for n, line in enumerate(read_text(path).splitlines(), 1):
        if line.startswith("v ") or line.startswith("v\t"):
            w = line.split()
            if len(w) < 4:
                raise FormatError(path, f"expected 'v x y z', got {line.strip()!r}", line=n)
            try:
                V.append((float(w[1]), float(w[2]), float(w[3])))
            except ValueError:
                raise FormatError(path, f"non-numeric vertex {line.strip()!r}", line=n) from None
        elif line.startswith("vn "):
            w = line.split()
            try:
                Nn.append((float(w[1]), float(w[2]), float(w[3])))
            except (ValueError, IndexError):
                raise FormatError(path, f"expected 'vn x y z', got {line.strip()!r}", line=n) from None
    if not V:
        raise FormatError(path, "OBJ file has no 'v x y z' vertex lines")
    P = np.array(V, dtype=float)
    N = np.array(Nn, dtype=float) if len(Nn) == len(V) else None
    return P, N, {"format": "obj"}
