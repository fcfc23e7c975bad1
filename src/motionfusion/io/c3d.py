"""C3D marker data through `ezc3d <https://github.com/pyomeca/ezc3d>`_ (the field's own reader).

Markers come out as ``(frames, markers, 3)`` metres in our z-up world. Most labs are z-up (the
HDM05 lab is; see ``../shared/data/README.md`` §2 for how it relates to the ASF frame); a lab
whose vertical axis is y or x is mapped by ``up="y"`` (``(x, y, z) → (z, x, y)``) or ``up="x"``
(``(x, y, z) → (y, z, x)``), cyclic permutations like the ASF/BVH readers' (``--c3d-up``). A
``POINT:X_SCREEN``/``Y_SCREEN`` pair that points at another vertical axis than ``up`` gives a
warning. Invalid samples — a negative residual (the C3D convention for "not reconstructed"),
ezc3d's NaN, or an exact (0, 0, 0) — become NaN, with a warning that names the file, the markers
and the number of frames.

Units: ``POINT:UNITS`` is matched by prefix, since the parameter is often a fixed-width 4-char
field (``'mete'`` = metres, ``'mill'`` = millimetres); an empty or missing value is read as
millimetres (the C3D default) unless the marker cloud is then implausibly small (< 2 cm: read as
metres) — with a warning either way; ``units=`` overrides.

Model outputs: Vicon Plug-in Gait and similar pipelines store joint angles, forces, moments,
powers and scalars as POINTs too, listed in ``POINT:ANGLES``, ``FORCES``, ``MOMENTS``,
``POWERS``, ``SCALARS``. They are not markers and are left out (their labels are kept in
``meta["model_outputs"]``).

Integrity: before ezc3d runs, the raw header is checked (byte 2 = 0x50, a parameter section that
starts with the same key) so that a file that is no C3D is refused at once instead of after a
long parse, and the data size the header implies — ``(4·points + analog samples per frame) ×
(4 bytes if POINT:SCALE < 0 (float) else 2) × frames`` from the data start block — is compared
with the file size: a file shorter than that is truncated (ezc3d would shorten it silently). A
file larger than 20 MB prints ``reading …`` first when ``progress`` is on.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError, UnknownNameError

_UNIT = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254, "inch": 0.0254}
# long spellings a (truncated) POINT:UNITS may start with
_UNIT_WORDS = {"millimeters": "mm", "millimetres": "mm", "centimeters": "cm", "centimetres": "cm",
               "decimeters": "dm", "decimetres": "dm", "meters": "m", "metres": "m", "inches": "in"}
#: POINT groups that list model outputs (not markers)
MODEL_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
_UP = {"z": np.eye(3), "y": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
       "x": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])}
_BIG_FILE = 20e6


def unit_of(text: str) -> str | None:
    """Normalized unit of a ``POINT:UNITS`` string (``'mete'`` → ``'m'``), None if unknown.

    Examples
    --------
    >>> [unit_of(u) for u in ("mm", "mete", "Millimeters", "mill", "furlong", "")]
    ['mm', 'm', 'mm', 'mm', None, None]
    """
    u = text.strip().lower().rstrip(".")
    if u in _UNIT:
        return u
    if len(u) >= 3:
        hits = {v for k, v in _UNIT_WORDS.items() if k.startswith(u)}
        if len(hits) == 1:
            return hits.pop()
    return None


class MissingMarkerWarning(UserWarning):
    """Some marker samples are missing and were set to NaN."""


@dataclass
class MarkerData:
    """Optical marker trajectories P = (p₁, …, p_M) per frame (thesis §2.1.2)."""

    labels: list
    positions: np.ndarray  # (N, M, 3) metres, NaN = missing
    rate: float
    first_frame: int = 1
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def duration(self) -> float:
        return self.n_frames / self.rate

    def index(self, label: str) -> int:
        """Index of a marker by its label; a prefix such as ``Daniel:`` may be omitted."""
        if label in self.labels:
            return self.labels.index(label)
        hits = [i for i, lab in enumerate(self.labels) if lab.split(":")[-1] == label]
        if len(hits) == 1:
            return hits[0]
        raise UnknownNameError(f"marker {label!r} not in {self.meta.get('source', 'marker data')} "
                       f"(markers: {', '.join(self.labels)})")

    def get(self, label: str) -> np.ndarray:
        return self.positions[:, self.index(label)]


def _raw_layout(path) -> dict:
    """What the raw C3D header says, without ezc3d (FormatError for a file that is no C3D).

    Words (16-bit) of the 512-byte header: 1 = parameter block | 0x50, 2 = points, 3 = analog
    samples per 3-D frame, 4/5 = first/last frame, 7–8 = scale (float, negative: float storage),
    9 = data start block. The byte order comes from the processor type, the 4th byte of the
    parameter section (84 Intel, 85 DEC: little-endian; 86 MIPS: big-endian).
    """
    import struct

    size = Path(path).stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(512)
        if len(head) < 512:
            raise FormatError(path, f"not a C3D file: {len(head)} bytes, shorter than the 512-byte header")
        if head[1] != 0x50:
            raise FormatError(path, f"not a C3D file: header byte 2 is {head[1]:#04x}, a C3D has 0x50")
        block = head[0]
        if block < 2 or (block - 1) * 512 + 4 > size:
            raise FormatError(path, f"not a C3D file: parameter section at block {block} (file of {size} bytes)")
        fh.seek((block - 1) * 512)
        par = fh.read(4)
    proc = par[3]
    if proc not in (84, 85, 86):
        raise FormatError(path, f"not a C3D file: processor type {proc} in the parameter section (84/85/86 expected)")
    e = ">" if proc == 86 else "<"
    n_pts, n_analog, first, last = struct.unpack(e + "HHHH", head[2:10])
    start = struct.unpack(e + "H", head[16:18])[0]
    # sign of the scale factor: IEEE (Intel/MIPS) or VAX F-float (DEC: 16-bit words swapped)
    sign_byte = {84: head[15], 85: head[13], 86: head[12]}[proc]
    is_float = bool(sign_byte & 0x80)
    frames = None if last == 0xFFFF or last < first else last - first + 1
    return dict(size=size, points=n_pts, analog=n_analog, first=first, last=last, frames=frames,
                data_start=start, float=is_float, processor=proc)


def _frames_held(lay: dict) -> int | None:
    """Frames the file's bytes can hold after the data start block."""
    bpf = (4 * lay["points"] + lay["analog"]) * (4 if lay["float"] else 2)
    if bpf == 0 or lay["data_start"] < 1:
        return None
    return max(0, (lay["size"] - (lay["data_start"] - 1) * 512) // bpf)


def _labels(P, key) -> list[str]:
    v = P.get(key, {}).get("value", [])
    return [str(x).strip() for x in (v if isinstance(v, (list, tuple)) else list(np.atleast_1d(v)))]


def read_c3d(path, *, up: str = "z", units: str | None = None, progress=False) -> MarkerData:
    """Read the 3-D points of a C3D file (labels, rate, units → metres, missing → NaN).

    Parameters
    ----------
    path : path
    up : {"z", "y", "x"}
        The lab's vertical axis; mapped to our z-up world (see the module notes).
    units : str, optional
        Override ``POINT:UNITS`` (``"mm"``, ``"m"`` …).
    progress : bool or callable
        The package's progress convention; a file over 20 MB reports ``reading …`` before ezc3d
        parses it.

    Returns
    -------
    MarkerData
        ``positions`` (N, M, 3) metres, world z-up, NaN = missing; model outputs left out.
    """
    import ezc3d

    up = str(up).lower()
    if up not in _UP:
        raise ParameterError(f"up (the lab's vertical axis, --c3d-up) must be 'z', 'y' or 'x', got {up!r}")
    if units is not None and unit_of(units) is None:
        raise ParameterError(f"units must be one of {', '.join(_UNIT)}, got {units!r}")
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    lay = _raw_layout(path)
    held = _frames_held(lay)
    if lay["frames"] is not None and held is not None and held < lay["frames"]:
        raise FormatError(path, f"header announces {lay['frames']} frames, the file holds {held} "
                                f"({lay['size']} bytes; truncated file?)")
    big = lay["size"] > _BIG_FILE
    if big and progress:
        desc = f"reading {path} ({lay['size'] / 1e6:.0f} MB) with ezc3d"
        if callable(progress):
            progress(0, 1, desc)
        else:
            import sys

            print(desc + " …", file=sys.stderr, flush=True)
    try:
        c = ezc3d.c3d(str(path))
    except Exception as e:  # ezc3d raises RuntimeError/IOError with C++ messages
        raise FormatError(path, f"not a readable C3D file ({e})") from None
    if big and callable(progress):
        progress(1, 1, f"read {path}")
    P = c["parameters"].get("POINT", {})
    if "LABELS" not in P:
        raise FormatError(path, "POINT:LABELS is missing")
    labels = _labels(P, "LABELS") + _labels(P, "LABELS2")
    raw_units = _labels(P, "UNITS")
    raw_units = raw_units[0] if raw_units else ""
    rate = float(c["header"]["points"]["frame_rate"])
    if not rate > 0:
        raise FormatError(path, f"point frame rate is {rate}; expected a positive rate")
    pts = np.asarray(c["data"]["points"], dtype=float)  # (4, M, N)
    got = pts.shape[2] if pts.ndim == 3 else 0
    if lay["frames"] is not None and got < lay["frames"]:
        warnings.warn(f"{path}: ezc3d returned {got} of the {lay['frames']} frames the header announces, although "
                      f"the file holds them all; using the {got}", UserWarning, stacklevel=2)
    if pts.shape[1] != len(labels):
        labels = (labels + [f"*{i}" for i in range(len(labels), pts.shape[1])])[: pts.shape[1]]
    xyz = np.transpose(pts[:3], (2, 1, 0))
    res = np.asarray(c["data"]["meta_points"]["residuals"], dtype=float)[0].T  # (N, M)
    bad = (res < 0) | ~np.all(np.isfinite(xyz), axis=2) | np.all(xyz == 0.0, axis=2)
    # model outputs (Plug-in Gait angles, forces …) are POINTs but not markers
    outputs = {lab for g in MODEL_OUTPUT_GROUPS for lab in _labels(P, g) if lab}
    keep = [i for i, lab in enumerate(labels) if lab not in outputs and lab.split(":")[-1] not in outputs]
    model_outputs = [labels[i] for i in range(len(labels)) if i not in set(keep)]
    labels = [labels[i] for i in keep]
    xyz, bad = xyz[:, keep], bad[:, keep]
    unit = unit_of(units) if units is not None else unit_of(raw_units)
    if unit is None and raw_units.strip() and units is None:
        raise FormatError(path, f"POINT:UNITS is {raw_units!r}; expected one of {', '.join(_UNIT)} (or a word "
                                f"starting like {', '.join(_UNIT_WORDS)})")
    if unit is None:  # empty or missing: the C3D default, unless the data plainly are metres
        ok = ~bad
        extent = float(np.nanmedian([np.ptp(xyz[f][ok[f]], axis=0).max() for f in range(xyz.shape[0]) if ok[f].sum()
                                     >= 2])) if ok.any(axis=1).sum() else float("nan")
        unit = "m" if np.isfinite(extent) and extent * 1e-3 < 0.02 else "mm"
        warnings.warn(f"{path}: POINT:UNITS is empty; reading the points as {unit} (marker cloud spans "
                      f"{extent * _UNIT[unit]:.3g} m that way); pass units= to override", UserWarning, stacklevel=2)
    xyz = xyz * _UNIT[unit]
    xyz = xyz @ _UP[up].T
    screen = [s[-1].lower() for s in (_labels(P, "X_SCREEN")[:1] + _labels(P, "Y_SCREEN")[:1]) if s]
    if len(screen) == 2 and screen[1] in "xyz" and screen[1] != up:
        warnings.warn(f"{path}: POINT:Y_SCREEN points along {screen[1]} — a {screen[1]}-up lab? read as {up}-up; "
                      f"pass up={screen[1]!r} (--c3d-up {screen[1]}) if that is the vertical", UserWarning, stacklevel=2)
    if bad.any():
        xyz[bad] = np.nan
        which = [f"{labels[m]} ({int(bad[:, m].sum())} frames)" for m in np.nonzero(bad.any(axis=0))[0]]
        warnings.warn(f"{path}: missing marker samples set to NaN: {', '.join(which[:8])}"
                      + (" …" if len(which) > 8 else ""), MissingMarkerWarning, stacklevel=2)
    return MarkerData(labels=labels, positions=xyz, rate=rate,
                      first_frame=int(c["header"]["points"]["first_frame"]) + 1,
                      meta={"source": str(path), "units_in_file": raw_units.strip() or "(empty)", "units": unit,
                            "up": up, "format": "c3d", "model_outputs": model_outputs})
