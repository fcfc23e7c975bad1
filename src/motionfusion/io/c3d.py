"""C3D marker data through `ezc3d <https://github.com/pyomeca/ezc3d>`_ (the field's own reader).

Markers come out as ``(frames, markers, 3)`` metres in the file's lab frame (C3D labs are
z-up, which is our world frame; no axis change is applied — see ``../shared/data/README.md``
§2 for how the HDM05 lab frame relates to the ASF frame). Invalid samples — a negative
residual (the C3D convention for "not reconstructed"), ezc3d's NaN, or an exact (0, 0, 0) —
become NaN, with a warning that names the file, the markers and the number of frames.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, UnknownNameError

_UNIT = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254, "inch": 0.0254}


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


def _announced_frames(path) -> int | None:
    """Frame count the raw C3D header announces (ezc3d silently shortens a truncated file).

    Header words 4 and 5 are the first and last frame (16-bit, byte order from the processor
    type in the parameter section: 84 Intel / 85 DEC little-endian, 86 MIPS big-endian); long
    files store the real last frame in TRIAL:ACTUAL_END_FIELD instead, so None is returned
    when the 16-bit value is saturated.
    """
    import struct

    with open(path, "rb") as fh:
        head = fh.read(512)
        if len(head) < 512:
            return None
        block = head[0]
        fh.seek(max(block - 1, 0) * 512)
        par = fh.read(4)
    big = len(par) == 4 and par[3] == 86
    first, last = struct.unpack(">HH" if big else "<HH", head[6:10])
    if last == 0xFFFF or last < first:
        return None
    return last - first + 1


def read_c3d(path) -> MarkerData:
    """Read the 3-D points of a C3D file (labels, rate, units → metres, missing → NaN)."""
    import ezc3d

    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    try:
        c = ezc3d.c3d(str(path))
    except Exception as e:  # ezc3d raises RuntimeError/IOError with C++ messages
        raise FormatError(path, f"not a readable C3D file ({e})") from None
    P = c["parameters"].get("POINT", {})
    try:
        labels = [str(s).strip() for s in P["LABELS"]["value"]]
    except KeyError:
        raise FormatError(path, "POINT:LABELS is missing") from None
    units = str(P.get("UNITS", {}).get("value", ["mm"])[0]).strip().lower() or "mm"
    if units not in _UNIT:
        raise FormatError(path, f"POINT:UNITS is {units!r}; expected one of {', '.join(_UNIT)}")
    rate = float(c["header"]["points"]["frame_rate"])
    if not rate > 0:
        raise FormatError(path, f"point frame rate is {rate}; expected a positive rate")
    pts = np.asarray(c["data"]["points"], dtype=float)  # (4, M, N)
    announced = _announced_frames(path)
    if announced is not None and (pts.ndim != 3 or pts.shape[2] < announced):
        got = pts.shape[2] if pts.ndim == 3 else 0
        raise FormatError(path, f"header announces {announced} frames, the file holds {got} (truncated file?)")
    if pts.shape[1] != len(labels):
        labels = (labels + [f"*{i}" for i in range(len(labels), pts.shape[1])])[: pts.shape[1]]
    xyz = np.transpose(pts[:3], (2, 1, 0)) * _UNIT[units]
    res = np.asarray(c["data"]["meta_points"]["residuals"], dtype=float)[0].T  # (N, M)
    bad = (res < 0) | ~np.all(np.isfinite(xyz), axis=2) | np.all(xyz == 0.0, axis=2)
    if bad.any():
        xyz[bad] = np.nan
        which = [f"{labels[m]} ({int(bad[:, m].sum())} frames)" for m in np.nonzero(bad.any(axis=0))[0]]
        warnings.warn(f"{path}: missing marker samples set to NaN: {', '.join(which[:8])}"
                      + (" …" if len(which) > 8 else ""), MissingMarkerWarning, stacklevel=2)
    return MarkerData(labels=labels, positions=xyz, rate=rate,
                      first_frame=int(c["header"]["points"]["first_frame"]) + 1,
                      meta={"source": str(path), "units_in_file": units, "format": "c3d"})
