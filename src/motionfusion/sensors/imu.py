"""``ImuStream``: one container for real and virtual IMU data.

Arrays follow ``CONVENTIONS.md``: time first, ``(samples, sensors, 3)`` for vectors and
``(samples, sensors, 4)`` for quaternions, SI units:

========  ===============  =====================================================
field     unit             meaning
========  ===============  =====================================================
``q``     (w, x, y, z)     orientation, sensor → global (q[v] maps F_LS to F_G)
``acc``   m/s²             specific force in the sensor frame, a = q̄[m + g]
                           (at rest: +9.81 along the sensor's up direction)
``gyr``   rad/s            angular velocity in the sensor frame
``mag``   µT               magnetic field in the sensor frame
``pos``   m                sensor position in the global frame (virtual sensors)
========  ===============  =====================================================

Every field is optional; missing samples are NaN. ``frame`` names the global frame the
orientations refer to (``"F_GO"`` for mocap-derived sensors, ``"ENU"`` for an IMU's earth frame).
``t`` optionally holds the time stamps (samples,) in seconds of a log with an irregular clock
(dropouts, gaps); without it sample k is at k / rate.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from ..errors import ParameterError, UnknownNameError, check_positive

FIELDS = ("q", "acc", "gyr", "mag", "pos")
UNITS = {"q": "1", "acc": "m/s^2", "gyr": "rad/s", "mag": "uT", "pos": "m"}
WIDTH = {"q": 4, "acc": 3, "gyr": 3, "mag": 3, "pos": 3}


@dataclass
class ImuStream:
    """Samples of several IMUs at one common rate.

    Parameters
    ----------
    names : list of str
        One name per sensor (e.g. ``"lower_arm_left"``).
    rate : float
        Sampling rate in Hz.
    q, acc, gyr, mag, pos : ndarray or None
        See the module docstring for shapes and units.
    frame : str
        Name of the global frame of ``q`` and ``pos``.
    bones : list of str, optional
        Bone each sensor is attached to (virtual sensors).
    meta : dict
        Free-form provenance (source files, layout, noise model …).
    """

    names: list
    rate: float
    q: np.ndarray | None = None
    acc: np.ndarray | None = None
    gyr: np.ndarray | None = None
    mag: np.ndarray | None = None
    pos: np.ndarray | None = None
    frame: str = "F_GO"
    bones: list | None = None
    meta: dict = field(default_factory=dict)
    t: np.ndarray | None = None

    def __post_init__(self):
        self.names = [str(n) for n in self.names]
        if not self.rate > 0:
            raise ParameterError(f"ImuStream: rate must be positive, got {self.rate!r}")
        self.rate = float(self.rate)
        n = None
        for f in FIELDS:
            a = getattr(self, f)
            if a is None:
                continue
            a = np.asarray(a, dtype=float)
            if a.ndim == 2 and len(self.names) == 1:
                a = a[:, None, :]
            if a.ndim != 3 or a.shape[1] != len(self.names) or a.shape[2] != WIDTH[f]:
                raise ParameterError(
                    f"ImuStream.{f}: expected shape (samples, {len(self.names)}, {WIDTH[f]}), got {a.shape}"
                )
            if n is None:
                n = a.shape[0]
            elif a.shape[0] != n:
                raise ParameterError(f"ImuStream.{f}: {a.shape[0]} samples, other fields have {n}")
            setattr(self, f, a)
        if n is None:
            raise ParameterError("ImuStream: at least one of q, acc, gyr, mag, pos is required")
        if self.t is not None:
            t = np.asarray(self.t, dtype=float).reshape(-1)
            if t.shape[0] != n:
                raise ParameterError(f"ImuStream.t: {t.shape[0]} time stamps for {n} samples")
            if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
                k = int(np.argmax(~np.isfinite(t))) if not np.all(np.isfinite(t)) else int(np.argmax(np.diff(t) <= 0)) + 1
                raise ParameterError(f"ImuStream.t: time stamps must be finite and strictly increasing (sample {k})")
            self.t = t

    @property
    def n_samples(self) -> int:
        return next(getattr(self, f).shape[0] for f in FIELDS if getattr(self, f) is not None)

    @property
    def n_sensors(self) -> int:
        return len(self.names)

    @property
    def duration(self) -> float:
        """Duration in seconds (n_samples / rate)."""
        return self.n_samples / self.rate

    @property
    def times(self) -> np.ndarray:
        """Sample times in seconds: the time stamps if the stream has them, else k / rate."""
        return self.t.copy() if self.t is not None else np.arange(self.n_samples) / self.rate

    def fields(self) -> list[str]:
        """Names of the fields that hold data."""
        return [f for f in FIELDS if getattr(self, f) is not None]

    def select(self, names) -> "ImuStream":
        """A stream with only the named sensors, in the given order."""
        names = [names] if isinstance(names, str) else list(names)
        missing = [n for n in names if n not in self.names]
        if missing:
            raise UnknownNameError(f"sensor(s) {missing} not in stream (has {self.names})")
        idx = [self.names.index(n) for n in names]
        kw = {f: (getattr(self, f)[:, idx] if getattr(self, f) is not None else None) for f in FIELDS}
        bones = [self.bones[i] for i in idx] if self.bones else None
        return replace(self, names=names, bones=bones, meta=dict(self.meta), **kw)

    def resample(self, rate: float, *, max_gap: float | None = None) -> "ImuStream":
        """The stream at another rate (the one clock of :mod:`motionfusion.timebase`).

        New samples sit at t₀ + k / rate over the stream's span, time stamps ``t`` honoured:
        acc, gyr, mag and pos are interpolated linearly, q by slerp; samples inside a gap of the
        time stamps longer than ``max_gap`` seconds (default 2.5 nominal periods) are NaN, never
        drawn across the gap. The result keeps ``t`` only if the source had time stamps.

        Parameters
        ----------
        rate : float
            New rate in Hz.
        max_gap : float, optional

        Returns
        -------
        ImuStream
        """
        from .. import rotations as rot
        from ..timebase import interpolation_weights, lerp, resample_grid

        rate = check_positive("rate", rate)
        src_t = self.times
        new_t = resample_grid(src_t, rate)
        i0, w, ok = interpolation_weights(src_t, new_t, max_gap=max_gap)
        kw = {f: (None if getattr(self, f) is None else lerp(getattr(self, f), i0, w, ok))
              for f in ("acc", "gyr", "mag", "pos")}
        if self.q is not None:
            q = rot.canonicalize_sequence(self.q)
            if q.shape[0] == 1:
                qi = np.repeat(q, new_t.size, axis=0)
            else:
                ww = np.broadcast_to(w[:, None], (new_t.size, q.shape[1]))
                qi = rot.slerp(q[i0], q[i0 + 1], ww)
            qi[~ok] = np.nan
            kw["q"] = qi
        return replace(self, rate=rate, meta={**self.meta, "resampled_from_rate": self.rate},
                       t=None if self.t is None else new_t, **kw)

    def __getitem__(self, sl) -> "ImuStream":
        """Slice along time: ``stream[100:200]``."""
        if not isinstance(sl, slice):
            raise TypeError("ImuStream indexing takes a slice of samples")
        kw = {f: (getattr(self, f)[sl] if getattr(self, f) is not None else None) for f in FIELDS}
        return replace(self, meta=dict(self.meta), t=None if self.t is None else self.t[sl], **kw)

    def __len__(self) -> int:
        return self.n_samples
