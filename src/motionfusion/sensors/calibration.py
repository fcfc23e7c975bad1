"""Calibration between two measuring systems: a rotation (+ translation) and a clock offset.

Two systems — an IMU's earth frame F_GS and the world F_GO, a depth camera and a mocap system, a
tracker and its ground truth — see the same motion in different frames and on different clocks.
One :class:`Calibration` relates system *b* to system *a* (the ``q_a_b`` rule of
``CONVENTIONS.md``):

* ``p_a = q_a_b[p_b] + t_a_b`` for points, ``q_x_a = q_a_b ∘ q_x_b`` for orientations that map
  a sensor frame x to the system's frame (``q_a_b`` is "b → a");
* ``time_a = time_b + offset_s`` for time stamps (``offset_s`` is added to the second system's
  ``t``, as ``CONVENTIONS.md`` says).

The CLI reads and writes it as JSON (:meth:`Calibration.read`, :meth:`Calibration.to_json`; writing
goes through ``io.atomic`` like every output).
Estimation lives elsewhere: the orientation offset between an IMU's earth frame and the world from
a few seconds of standing still (:mod:`motionfusion.tracking`), time offset and rigid
registration of trajectories (:mod:`motionfusion.evaluation.calibration`).

Examples
--------
>>> import numpy as np
>>> from motionfusion import rotations as rot
>>> c = Calibration(a="world", b="ENU", q_a_b=rot.from_axis_angle([0, 0, 1], np.pi / 2), offset_s=0.25)
>>> np.round(c.apply_points([1.0, 0.0, 0.0]), 6).tolist()    # b's x axis is a's y axis
[0.0, 1.0, 0.0]
>>> c.apply_times([0.0, 1.0]).tolist()
[0.25, 1.25]
>>> c2 = Calibration.from_json(c.to_json())
>>> bool(np.allclose(c2.q_a_b, c.q_a_b)) and c2.offset_s == 0.25 and c2.b == "ENU"
True
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..errors import FormatError, ParameterError

__all__ = ["Calibration"]


@dataclass(frozen=True, eq=False)
class Calibration:
    """How system ``b`` relates to system ``a``: rotation, translation and clock offset.

    Parameters
    ----------
    a, b : str
        Names of the two systems' frames (``"world"``, ``"ENU"``, ``"camera"``, ``"mocap"`` …).
    q_a_b : (4,) array
        Unit quaternion (w, x, y, z) mapping b-coordinates to a-coordinates.
    t_a_b : (3,) array
        Origin of b in a's coordinates, metres (zero for pure frame rotations like ENU → world).
    offset_s : float
        Seconds added to b's time stamps to express them on a's clock.
    meta : dict
        How it was obtained (method, residuals, source files).
    """

    a: str = "world"
    b: str = "ENU"
    q_a_b: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    t_a_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    offset_s: float = 0.0
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        q = np.asarray(self.q_a_b, dtype=float).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ParameterError(f"Calibration.q_a_b must be a finite non-zero (w, x, y, z) quaternion, got {self.q_a_b}")
        t = np.asarray(self.t_a_b, dtype=float).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ParameterError(f"Calibration.t_a_b must be 3 finite numbers (metres), got {self.t_a_b}")
        if not np.isfinite(self.offset_s):
            raise ParameterError(f"Calibration.offset_s must be finite (seconds), got {self.offset_s}")
        object.__setattr__(self, "q_a_b", rot.normalize(q))
        object.__setattr__(self, "t_a_b", t)
        object.__setattr__(self, "offset_s", float(self.offset_s))

    # ------------------------------------------------------------------ apply
    def apply_points(self, p) -> np.ndarray:
        """Points ``(..., 3)`` in b → a."""
        return rot.rotate(self.q_a_b, np.asarray(p, dtype=float)) + self.t_a_b

    def apply_vectors(self, v) -> np.ndarray:
        """Free vectors ``(..., 3)`` (directions, accelerations) in b → a: rotation only."""
        return rot.rotate(self.q_a_b, np.asarray(v, dtype=float))

    def apply_orientations(self, q_b_x) -> np.ndarray:
        """Orientations ``(..., 4)`` x → b become x → a: ``q_a_b ∘ q_b_x``."""
        q = np.asarray(q_b_x, dtype=float)
        return rot.multiply(np.broadcast_to(self.q_a_b, q.shape), q)

    def apply_times(self, t_b) -> np.ndarray:
        """Time stamps on b's clock → a's clock."""
        return np.asarray(t_b, dtype=float) + self.offset_s

    def inverse(self) -> "Calibration":
        """The calibration of a relative to b."""
        qi = rot.conjugate(self.q_a_b)
        return Calibration(self.b, self.a, qi, -rot.rotate(qi, self.t_a_b), -self.offset_s, dict(self.meta))

    def compose(self, other: "Calibration") -> "Calibration":
        """``self`` (b → a) after ``other`` (c → b): the calibration c → a."""
        if other.a != self.b:
            raise ParameterError(f"Calibration.compose: {self.a}←{self.b} cannot follow {other.a}←{other.b}")
        return Calibration(self.a, other.b, rot.multiply(self.q_a_b, other.q_a_b), self.apply_points(other.t_a_b),
                           self.offset_s + other.offset_s)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "q_a_b": [float(x) for x in self.q_a_b],
                "t_a_b_m": [float(x) for x in self.t_a_b], "offset_s": self.offset_s, "meta": self.meta}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=str)

    @classmethod
    def from_dict(cls, d: dict, *, path="calibration") -> "Calibration":
        if not isinstance(d, dict):
            raise FormatError(path, "expected a JSON object with a, b, q_a_b, t_a_b_m, offset_s")
        unknown = set(d) - {"a", "b", "q_a_b", "t_a_b_m", "offset_s", "meta"}
        if unknown:
            raise FormatError(path, f"unknown calibration field(s) {', '.join(sorted(unknown))}")
        try:
            return cls(str(d.get("a", "world")), str(d.get("b", "ENU")), d.get("q_a_b", [1, 0, 0, 0]),
                       d.get("t_a_b_m", [0, 0, 0]), float(d.get("offset_s", 0.0)), dict(d.get("meta", {})))
        except (ParameterError, TypeError, ValueError) as e:
            raise FormatError(path, str(e)) from None

    @classmethod
    def from_json(cls, text: str, *, path="calibration") -> "Calibration":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise FormatError(path, f"not JSON: {e.msg}", line=e.lineno) from None
        return cls.from_dict(d, path=path)

    @classmethod
    def read(cls, path) -> "Calibration":
        """Read a calibration JSON file."""
        p = Path(path)
        if not p.is_file():
            raise FormatError(p, "no such file")
        return cls.from_json(p.read_text(), path=p)
