"""``DepthSequence``: depth frames of one camera, the depth twin of :class:`~motionfusion.sensors.imu.ImuStream`.

Frames follow ``CONVENTIONS.md``: ``(N, H, W)`` depth z along the camera's optical axis in metres,
NaN = no measurement (never 0). The camera is a pinhole :class:`CameraIntrinsics`; ``pose`` is
the rigid transform camera → world (``None``: the camera frame is the world frame, as for a file
that carries no extrinsics). Time follows the one clock rule: ``rate`` in Hz, optional strictly
increasing time stamps ``t`` (N,) in seconds; without ``t`` frame i is at ``i / rate``.

``depth`` may be an in-memory array or any lazily read array-like with ``shape``, ``dtype`` and
``__getitem__`` (an HDF5 dataset wrapper from :mod:`motionfusion.io.depth`): :meth:`frame` and
:meth:`iter_frames` read one frame at a time, so a long recording never has to be in memory.

Examples
--------
>>> import numpy as np
>>> from motionfusion.sensors.depth_camera import KINECT_V1_320x240
>>> from motionfusion.sensors.depth_sequence import DepthSequence
>>> z = np.full((3, 240, 320), 2.0)
>>> seq = DepthSequence(z, KINECT_V1_320x240, rate=30.0)
>>> len(seq), seq.duration, float(seq.times[-1])
(3, 0.1, 0.06666666666666667)
>>> seq.points(0).shape      # valid pixels as (P, 3) points in the world (here: camera) frame
(76800, 3)
>>> round(seq.valid_fraction(), 3)
1.0
>>> seq.cloud(0).frame     # no pose: the points stay in the camera frame
'camera'
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ParameterError
from ..timebase import check_time_stamps
from .depth_camera import CameraIntrinsics, CameraPose, as_pose, depth_to_points

__all__ = ["DepthSequence"]


@dataclass
class DepthSequence:
    """Depth frames of one camera with intrinsics, pose and clock.

    Parameters
    ----------
    depth : (N, H, W) array-like of float
        Depth z in metres, NaN = no measurement. A 2-D array is taken as one frame.
    intrinsics : CameraIntrinsics
        Must match the frames' ``(H, W)``.
    rate : float
        Frame rate in Hz.
    pose : CameraPose, (q, t) pair or None
        Camera → world. ``None`` means world = camera frame.
    t : (N,) array, optional
        Time stamps in seconds, finite and strictly increasing.
    meta : dict
        Provenance (source files, noise model, sensor name …).
    """

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    rate: float = 30.0
    pose: CameraPose | None = None
    t: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.depth, np.ndarray) and self.depth.ndim == 2:
            self.depth = self.depth[None]
        shape = tuple(getattr(self.depth, "shape", ()))
        if len(shape) != 3:
            raise ParameterError(f"DepthSequence: depth must be (N, H, W), got shape {shape}")
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise ParameterError(f"DepthSequence: intrinsics must be a CameraIntrinsics, got {type(self.intrinsics)}")
        if shape[1:] != self.intrinsics.shape:
            raise ParameterError(f"DepthSequence: frames are {shape[2]}x{shape[1]} but the intrinsics "
                                 f"{self.intrinsics.name or ''} are {self.intrinsics.width}x{self.intrinsics.height}")
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ParameterError(f"DepthSequence: rate must be a positive number of Hz, got {self.rate!r}")
        self.rate = float(self.rate)
        self.pose = as_pose(self.pose)
        if self.t is not None:
            self.t = check_time_stamps(self.t, shape[0], "DepthSequence.t", "frames")

    # ------------------------------------------------------------------ facts
    @property
    def n_frames(self) -> int:
        return int(self.depth.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of one frame."""
        return self.intrinsics.shape

    @property
    def duration(self) -> float:
        """Seconds covered, n_frames / rate."""
        return self.n_frames / self.rate

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds: the time stamps if given, else i / rate."""
        return self.t.copy() if self.t is not None else np.arange(self.n_frames) / self.rate

    def __len__(self) -> int:
        return self.n_frames

    # ------------------------------------------------------------------ access
    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` as a (H, W) float64 array in metres (NaN = none)."""
        if not -self.n_frames <= i < self.n_frames:
            raise ParameterError(f"DepthSequence.frame: frame {i} outside 0…{self.n_frames - 1}")
        return np.asarray(self.depth[i], dtype=float)

    def iter_frames(self):
        """Yield (H, W) float64 frames one at a time (lazy sources are read frame by frame)."""
        for i in range(self.n_frames):
            yield self.frame(i)

    def points(self, i: int, *, world: bool = True) -> np.ndarray:
        """Valid pixels of frame ``i`` as (P, 3) points, in the world frame (or the camera's)."""
        return depth_to_points(self.frame(i), self.intrinsics, self.pose if world else None, flat=True)

    def cloud(self, i: int, *, world: bool = True, normals: bool = False):
        """Frame ``i`` as a :class:`~motionfusion.sensors.point_cloud.PointCloud` (world frame if the
        sequence has a pose and ``world``, else the camera's)."""
        from .point_cloud import PointCloud

        return PointCloud.from_depth(self.frame(i), self.intrinsics, self.pose if world else None, normals=normals,
                                     source=f"{self.meta.get('source', 'depth')} frame {i}")

    def valid_fraction(self) -> float:
        """Fraction of pixels with a measurement over all frames."""
        n = 0
        for z in self.iter_frames():
            n += int(np.isfinite(z).sum())
        return n / float(self.n_frames * self.shape[0] * self.shape[1])

    def depth_range(self) -> tuple[float, float]:
        """(min, max) measured depth in metres over all frames (NaN, NaN if nothing is measured)."""
        lo, hi = np.inf, -np.inf
        for z in self.iter_frames():
            if np.isfinite(z).any():
                lo, hi = min(lo, float(np.nanmin(z))), max(hi, float(np.nanmax(z)))
        return (lo, hi) if lo <= hi else (float("nan"), float("nan"))

    def to_array(self) -> np.ndarray:
        """All frames as one in-memory (N, H, W) float array in metres."""
        return np.asarray(self.depth[:], dtype=float) if not isinstance(self.depth, np.ndarray) else self.depth

    def resample(self, rate: float) -> "DepthSequence":
        """The sequence at another rate: each new frame is the source frame nearest in time.

        Depth is not interpolated between frames (that would invent surfaces between a person
        and the background); times follow :mod:`motionfusion.timebase`. Reads the chosen frames.

        Parameters
        ----------
        rate : float
            New frame rate in Hz.

        Returns
        -------
        DepthSequence
        """
        from ..timebase import interpolation_weights, resample_grid

        if not (np.isfinite(rate) and rate > 0):
            raise ParameterError(f"DepthSequence.resample: rate must be a positive number of Hz, got {rate!r}")
        src_t = self.times
        new_t = resample_grid(src_t, rate)
        i0, w, _ = interpolation_weights(src_t, new_t, max_gap=np.inf)
        idx = np.minimum(i0 + (w >= 0.5), self.n_frames - 1)
        d = np.stack([self.frame(int(i)) for i in idx]) if len(idx) else np.zeros((0, *self.shape))
        return replace(self, depth=d, rate=float(rate), t=None if self.t is None else new_t,
                       meta={**self.meta, "resampled_from_rate": self.rate})

    def __getitem__(self, sl) -> "DepthSequence":
        """Slice along time: ``seq[10:20]`` (reads those frames)."""
        if not isinstance(sl, slice):
            raise TypeError("DepthSequence indexing takes a slice of frames; use .frame(i) for one frame")
        idx = range(self.n_frames)[sl]
        d = np.stack([self.frame(i) for i in idx]) if len(idx) else np.zeros((0, *self.shape))
        return replace(self, depth=d, t=None if self.t is None else self.t[sl], meta=dict(self.meta))
