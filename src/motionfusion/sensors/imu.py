"""``ImuStream``: one container for real and virtual IMU data.

Arrays follow ``CONVENTIONS.md``: time first, ``(N, S, 3)`` for vectors and ``(N, S, 4)`` for
quaternions (N samples, S sensors), SI units:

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
``t`` optionally holds the time stamps ``(N,)`` in seconds of a log with an irregular clock
(dropouts, gaps); without it sample k is at k / rate.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from ..errors import ParameterError, UnknownNameError, check_positive
from ..timebase import check_time_stamps

FIELDS = ("q", "acc", "gyr", "mag", "pos")
UNITS = {"q": "1", "acc": "m/s^2", "gyr": "rad/s", "mag": "uT", "pos": "m"}
WIDTH = {"q": 4, "acc": 3, "gyr": 3, "mag": 3, "pos": 3}


@dataclass
class ImuStream:
    """Samples of several IMUs at one common rate.

    Parameters
    ----------
    names : list of str
        One name per sensor (S sensors, e.g. ``"lower_arm_left"``).
    rate : float
        Sampling rate in Hz (> 0).
    q : array_like, shape (N, S, 4), optional
        Orientations sensor → global, (w, x, y, z).
    acc, gyr, mag : array_like, shape (N, S, 3), optional
        Specific force (m/s²), angular velocity (rad/s), magnetic field (µT), sensor frame.
    pos : array_like, shape (N, S, 3), optional
        Sensor positions in the global frame (m).
    frame : str, optional
        Name of the global frame of ``q`` and ``pos`` (default ``"F_GO"``).
    bones : list of str, optional
        Bone each sensor is attached to (virtual sensors).
    meta : dict, optional
        Free-form provenance (source files, layout, noise model …).
    t : array_like, shape (N,), optional
        Time stamps in seconds, finite and strictly increasing.

    With one sensor the fields may also be given as ``(N, 3)`` / ``(N, 4)``.

    Raises
    ------
    ParameterError
        For a non-positive rate, no field at all, wrong shapes, fields of different lengths, or
        bad time stamps.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> acc = np.zeros((200, 2, 3)); acc[..., 2] = 9.81
    >>> s = ImuStream(["hip", "wrist"], rate=100.0, acc=acc)
    >>> s.n_samples, s.n_sensors, s.duration, s.fields()
    (200, 2, 2.0, ['acc'])
    >>> s.select("wrist")[50:60].acc.shape
    (10, 1, 3)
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
            self.t = check_time_stamps(self.t, n, "ImuStream.t")

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return next(getattr(self, f).shape[0] for f in FIELDS if getattr(self, f) is not None)

    @property
    def n_sensors(self) -> int:
        """Number of sensors S."""
        return len(self.names)

    @property
    def duration(self) -> float:
        """Duration in seconds (n_samples / rate)."""
        return self.n_samples / self.rate

    @property
    def times(self) -> np.ndarray:
        """Sample times in seconds: the time stamps if the stream has them, else k / rate.

        Returns
        -------
        times : ndarray, shape (N,)

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.sensors.imu import ImuStream
        >>> ImuStream(["a"], rate=4.0, gyr=np.zeros((3, 1, 3))).times.tolist()
        [0.0, 0.25, 0.5]
        """
        return self.t.copy() if self.t is not None else np.arange(self.n_samples) / self.rate

    def fields(self) -> list[str]:
        """Names of the fields that hold data, in the order q, acc, gyr, mag, pos.

        Returns
        -------
        fields : list of str
        """
        return [f for f in FIELDS if getattr(self, f) is not None]

    def select(self, names) -> "ImuStream":
        """A stream with only the named sensors, in the given order.

        Parameters
        ----------
        names : str or list of str
            Sensor names.

        Returns
        -------
        stream : ImuStream
            The same samples for those sensors (arrays are copies).

        Raises
        ------
        UnknownNameError
            If a name is not in the stream.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.sensors.imu import ImuStream
        >>> s = ImuStream(["a", "b", "c"], rate=10.0, gyr=np.arange(9.0).reshape(1, 3, 3))
        >>> s.select(["c", "a"]).gyr.tolist()
        [[[6.0, 7.0, 8.0], [0.0, 1.0, 2.0]]]
        """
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
            Longest source interval in seconds that is interpolated across.

        Returns
        -------
        stream : ImuStream
            M samples; ``meta["resampled_from_rate"]`` holds the old rate.

        Raises
        ------
        ParameterError
            If ``rate`` is not positive.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.sensors.imu import ImuStream
        >>> s = ImuStream(["a"], rate=10.0, gyr=np.array([[[0.0, 0, 0]], [[1.0, 0, 0]], [[2.0, 0, 0]]]))
        >>> r = s.resample(20.0)
        >>> r.n_samples, r.gyr[:, 0, 0].tolist()
        (5, [0.0, 0.5, 1.0, 1.5, 2.0])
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
        """Slice along time: ``stream[100:200]``.

        Parameters
        ----------
        sl : slice
            Samples to keep.

        Returns
        -------
        stream : ImuStream
            With ``t`` sliced too.

        Raises
        ------
        TypeError
            For anything but a slice.
        """
        if not isinstance(sl, slice):
            raise TypeError("ImuStream indexing takes a slice of samples")
        kw = {f: (getattr(self, f)[sl] if getattr(self, f) is not None else None) for f in FIELDS}
        return replace(self, meta=dict(self.meta), t=None if self.t is None else self.t[sl], **kw)

    def __len__(self) -> int:
        return self.n_samples
