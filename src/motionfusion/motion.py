"""``Motion``: a skeleton, per-frame pose parameters and a frame rate (thesis §2.1.2).

``channels`` is ``(frames, C)`` in SI (radians, metres), in the order of
``skeleton.channel_names``; ``labels`` optionally gives one string per frame (a motion class,
``""`` for unlabelled). NaN channels mark missing frames and propagate through forward kinematics.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import rotations as rot
from .errors import ParameterError, UnknownNameError
from .skeleton import TRANS, Skeleton


@dataclass
class Motion:
    """A skeleton in motion.

    Parameters
    ----------
    skeleton : Skeleton
    channels : (N, C) float
        Pose parameters χ per frame (radians / metres).
    rate : float
        Frame rate in Hz (``CONVENTIONS.md``: every stream has ``rate``).
    labels : (N,) str array, optional
        Per-frame labels.
    name : str
    meta : dict
        Provenance (source file, format …).
    """

    skeleton: Skeleton
    channels: np.ndarray
    rate: float
    labels: np.ndarray | None = None
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.channels = np.atleast_2d(np.asarray(self.channels, dtype=float))
        if self.channels.shape[1] != self.skeleton.n_channels:
            raise ParameterError(
                f"Motion {self.name!r}: {self.channels.shape[1]} channels, skeleton has {self.skeleton.n_channels}"
            )
        if not (self.rate > 0):
            raise ParameterError(f"Motion {self.name!r}: frame rate must be positive, got {self.rate!r}")
        self.rate = float(self.rate)
        if self.labels is not None:
            self.labels = np.asarray(self.labels, dtype=str)
            if self.labels.shape != (self.n_frames,):
                raise ParameterError(f"Motion {self.name!r}: {self.labels.shape[0]} labels for {self.n_frames} frames")
        self._fk = None

    # ------------------------------------------------------------------ facts
    @property
    def n_frames(self) -> int:
        return self.channels.shape[0]

    @property
    def duration(self) -> float:
        """Seconds covered, n_frames / rate."""
        return self.n_frames / self.rate

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.rate

    def __len__(self) -> int:
        return self.n_frames

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, p): global bone orientations (N,B,4) and joint positions (N,B,3); cached."""
        if self._fk is None:
            self._fk = self.skeleton.forward_kinematics(self.channels)
        return self._fk

    def joint_positions(self) -> np.ndarray:
        """Positions of the bone frames' origins (the joints), (N, B, 3), metres."""
        return self.forward_kinematics()[1]

    def joint_orientations(self) -> np.ndarray:
        """Global bone orientations, bone → world, (N, B, 4)."""
        return self.forward_kinematics()[0]

    def tip_positions(self) -> np.ndarray:
        """Positions of the bone tips (ASF bone ends, BVH end sites), (N, B, 3)."""
        q, p = self.forward_kinematics()
        return self.skeleton.tip_positions(q, p)

    # ------------------------------------------------------------------ editing
    def _replace(self, channels, rate=None, labels=None, name=None) -> "Motion":
        return Motion(self.skeleton, channels, self.rate if rate is None else rate, labels,
                      self.name if name is None else name, dict(self.meta))

    def __getitem__(self, sl) -> "Motion":
        """Frames ``sl`` (a slice or index array) as a new motion."""
        lab = None if self.labels is None else self.labels[sl]
        return self._replace(self.channels[sl], labels=lab)

    def with_labels(self, labels) -> "Motion":
        """A copy with per-frame labels (a single string labels every frame)."""
        if isinstance(labels, str):
            labels = np.full(self.n_frames, labels)
        return self._replace(self.channels, labels=labels)

    def local_rotations(self) -> np.ndarray:
        """Joint rotations in the parent frame, (N, B, 4)."""
        return self.skeleton.local_transforms(self.channels)[0]

    def resample(self, rate: float) -> "Motion":
        """The motion at another frame rate.

        New frames sit at t = k / rate over the original time span [0, (N-1)/rate₀]. Joint
        rotations are interpolated by slerp (thesis §2.1.2 quaternions), translations linearly,
        labels by nearest frame; the result is converted back to the skeleton's channels
        (projected onto the DOFs, exact for rotations the joints can express).
        """
        if not rate > 0:
            raise ParameterError(f"resample: rate must be positive, got {rate!r}")
        N = self.n_frames
        if N < 2:
            return self._replace(self.channels.copy(), rate=rate, labels=self.labels)
        t_end = (N - 1) / self.rate
        M = int(np.floor(t_end * rate + 1e-9)) + 1
        u = np.arange(M) * (self.rate / rate)
        i0 = np.minimum(np.floor(u).astype(int), N - 2)
        w = u - i0
        q, r = self.skeleton.local_transforms(self.channels)
        q = rot.canonicalize_sequence(q)
        qi = rot.slerp(q[i0], q[i0 + 1], np.broadcast_to(w[:, None], (M, q.shape[1])))
        ri = r[i0] * (1 - w)[:, None, None] + r[i0 + 1] * w[:, None, None]
        ch = self.skeleton.channels_from_local(qi, ri)
        # keep unwrapped angle continuity near the original values where possible
        ref = self.channels[i0] * (1 - w)[:, None] + self.channels[i0 + 1] * w[:, None]
        is_rot = np.ones(self.skeleton.n_channels, bool)
        is_rot[self.skeleton.dof_channel[self.skeleton.dof_kind == TRANS]] = False
        ch[:, is_rot] = ref[:, is_rot] + _wrap(ch[:, is_rot] - ref[:, is_rot])
        lab = None if self.labels is None else self.labels[np.minimum(np.rint(u).astype(int), N - 1)]
        out = self._replace(ch, rate=rate, labels=lab)
        out.meta["resampled_from_rate"] = self.rate
        return out

    def retarget(self, skeleton: Skeleton) -> "Motion":
        """The motion on another skeleton with the same bone names and rest frames.

        Joint rotations are copied by bone name and projected onto the target's DOFs; the root
        translation is copied. This is exact for skeletons that share their rest frames (e.g.
        an ASF skeleton and a BVH written from it); it is *not* a T-pose/A-pose retargeting.
        """
        q, r = self.skeleton.local_transforms(self.channels)
        N = self.n_frames
        qt = np.broadcast_to(skeleton.rest_rotations, (N, skeleton.n_bones, 4)).copy()
        rt = np.broadcast_to(skeleton.offsets, (N, skeleton.n_bones, 3)).copy()
        for b, bn in enumerate(skeleton.names):
            if bn in self.skeleton.names:
                s = self.skeleton.index(bn)
                qt[:, b] = q[:, s]
                if b == 0:
                    rt[:, b] = r[:, s]
            elif list(skeleton.bone_dofs(b)):
                raise UnknownNameError(f"retarget: bone {bn!r} of the target has DOFs but is not in the source motion")
        ch = skeleton.channels_from_local(qt, rt)
        return Motion(skeleton, ch, self.rate, self.labels, self.name, dict(self.meta))


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


def concatenate(motions, name: str = "") -> Motion:
    """Join motions on the same skeleton and frame rate end to end (labels kept; missing → "")."""
    motions = list(motions)
    if not motions:
        raise ParameterError("concatenate: no motions")
    m0 = motions[0]
    for m in motions[1:]:
        if m.skeleton.channel_names != m0.skeleton.channel_names:
            raise ParameterError(f"concatenate: {m.name!r} has a different skeleton than {m0.name!r}")
        if abs(m.rate - m0.rate) > 1e-9:
            raise ParameterError(f"concatenate: {m.name!r} runs at {m.rate} Hz, {m0.name!r} at {m0.rate} Hz; resample first")
    labels = None
    if any(m.labels is not None for m in motions):
        labels = np.concatenate([m.labels if m.labels is not None else np.full(m.n_frames, "") for m in motions])
    return Motion(m0.skeleton, np.concatenate([m.channels for m in motions]), m0.rate, labels, name or m0.name,
                  {"parts": [m.name for m in motions]})
