"""``Motion``: a skeleton, per-frame pose parameters and a frame rate (thesis §2.1.2).

``channels`` is ``(N, C)`` (N frames, C channels; B bones) in SI (radians, metres), in the order of
``skeleton.channel_names``; ``labels`` optionally gives one string per frame (a motion class,
``""`` for unlabelled). NaN channels mark missing frames and propagate through forward kinematics.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import rotations as rot
from .errors import ParameterError, UnknownNameError
from .timebase import check_time_stamps, interpolation_weights, lerp, resample_grid, sample_times
from .skeleton import ROT, TRANS, Skeleton


@dataclass
class Motion:
    """A skeleton in motion.

    Parameters
    ----------
    skeleton : Skeleton
        The kinematic chain (B bones, C channels).
    channels : array_like, shape (N, C)
        Pose parameters χ per frame (radians / metres).
    rate : float
        Frame rate in Hz (``CONVENTIONS.md``: every stream has ``rate``).
    labels : array_like of str, shape (N,), optional
        Per-frame labels.
    name : str, optional
        Clip name.
    meta : dict, optional
        Provenance (source file, format …).
    t : array_like, shape (N,), optional
        Time stamps in seconds (strictly increasing) of a motion whose frames are not evenly
        spaced; without it frame i is at i / rate (``CONVENTIONS.md``, Time).

    Raises
    ------
    ParameterError
        For a channel count other than the skeleton's, a non-positive rate, or labels or time
        stamps of the wrong length (or not increasing).

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf
    >>> from motionfusion.motion import Motion
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> m = Motion(sk, sk.zero_pose(30), rate=120.0, name="rest")
    >>> m.n_frames, m.duration, m.joint_positions().shape
    (30, 0.25, (30, 31, 3))
    """

    skeleton: Skeleton
    channels: np.ndarray
    rate: float
    labels: np.ndarray | None = None
    name: str = ""
    meta: dict = field(default_factory=dict)
    t: np.ndarray | None = None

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
        if self.t is not None:
            self.t = check_time_stamps(self.t, self.n_frames, f"Motion {self.name!r}: t", "frames")
        self._fk = None

    # ------------------------------------------------------------------ facts
    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return self.channels.shape[0]

    @property
    def duration(self) -> float:
        """Seconds covered, n_frames / rate."""
        return self.n_frames / self.rate

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds: the time stamps if the motion has them, else i / rate."""
        return sample_times(self.n_frames, self.rate, self.t)

    def __len__(self) -> int:
        return self.n_frames

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """Global bone orientations and joint positions of every frame (cached).

        Returns
        -------
        q : ndarray, shape (N, B, 4)
            Bone → world.
        p : ndarray, shape (N, B, 3)
            Joint positions (m).
        """
        if self._fk is None:
            self._fk = self.skeleton.forward_kinematics(self.channels)
        return self._fk

    def joint_positions(self) -> np.ndarray:
        """Positions of the bone frames' origins (the joints) in metres.

        Returns
        -------
        p : ndarray, shape (N, B, 3)
        """
        return self.forward_kinematics()[1]

    def joint_orientations(self) -> np.ndarray:
        """Global bone orientations, bone → world.

        Returns
        -------
        q : ndarray, shape (N, B, 4)
        """
        return self.forward_kinematics()[0]

    def tip_positions(self) -> np.ndarray:
        """Positions of the bone tips (ASF bone ends, BVH end sites).

        Returns
        -------
        tips : ndarray, shape (N, B, 3)
        """
        q, p = self.forward_kinematics()
        return self.skeleton.tip_positions(q, p)

    # ------------------------------------------------------------------ editing
    def _replace(self, channels, rate=None, labels=None, name=None, t=None) -> "Motion":
        return Motion(self.skeleton, channels, self.rate if rate is None else rate, labels,
                      self.name if name is None else name, dict(self.meta), t)

    def __getitem__(self, sl) -> "Motion":
        """Frames ``sl`` (a slice or index array) as a new motion.

        Parameters
        ----------
        sl : slice or array_like of int
            Frames to keep.

        Returns
        -------
        motion : Motion

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> from motionfusion.motion import Motion
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> Motion(sk, sk.zero_pose(30), rate=120.0)[10:20].n_frames
        10
        """
        lab = None if self.labels is None else self.labels[sl]
        return self._replace(self.channels[sl], labels=lab, t=None if self.t is None else self.t[sl])

    def with_labels(self, labels) -> "Motion":
        """A copy with per-frame labels (a single string labels every frame).

        Parameters
        ----------
        labels : str or array_like of str, shape (N,)
            The labels.

        Returns
        -------
        motion : Motion

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf
        >>> from motionfusion.motion import Motion
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> Motion(sk, sk.zero_pose(3), rate=120.0).with_labels("stand").labels.tolist()
        ['stand', 'stand', 'stand']
        """
        if isinstance(labels, str):
            labels = np.full(self.n_frames, labels)
        return self._replace(self.channels, labels=labels, t=self.t)

    def with_rest(self, seconds: float) -> "Motion":
        """The motion preceded by ``seconds`` of rest in its first pose.

        Recordings with body-worn IMUs start with the subject standing still (the sensors'
        filters settle, systems calibrate); clips cut from longer takes begin in mid-movement.
        A motion with time stamps is resampled to its rate first.

        Parameters
        ----------
        seconds : float
            Length of the rest (≥ 0), rounded to whole frames.

        Returns
        -------
        motion : Motion
            ``round(seconds · rate)`` more frames; the labels of the first frame continue.

        Raises
        ------
        ParameterError
            For a negative or non-finite length.

        Examples
        --------
        >>> from motionfusion.datasets import bundled_motion
        >>> m = bundled_motion("bd", "kickLFront1Reps")
        >>> r = m.with_rest(0.5)
        >>> r.n_frames - m.n_frames, bool((r.channels[:60] == m.channels[0]).all())
        (60, True)
        """
        if not (np.isfinite(seconds) and seconds >= 0):
            raise ParameterError(f"rest before the motion: expected seconds ≥ 0, got {seconds}")
        n = int(round(seconds * self.rate))
        if n == 0:
            return self
        m = self.resample(self.rate) if self.t is not None else self
        ch = np.concatenate([np.repeat(m.channels[:1], n, axis=0), m.channels])
        lab = None if m.labels is None else np.concatenate([np.repeat(m.labels[:1], n), m.labels])
        return m._replace(ch, labels=lab)

    def local_rotations(self) -> np.ndarray:
        """Joint rotations in the parent frame.

        Returns
        -------
        q : ndarray, shape (N, B, 4)
        """
        return self.skeleton.local_transforms(self.channels)[0]

    def resample(self, rate: float) -> "Motion":
        """The motion at another frame rate (the one clock of :mod:`motionfusion.timebase`).

        New frames sit at t₀ + k / rate over the original time span (time stamps ``t`` honoured).
        Joint rotations are interpolated by slerp (thesis §2.1.2 quaternions), translations
        linearly, labels by nearest frame; frames inside a gap of the time stamps are NaN. The
        result is converted back to the skeleton's channels (projected onto the DOFs, exact for
        rotations the joints can express). It keeps ``t`` only if the source had time stamps.

        Parameters
        ----------
        rate : float
            New frame rate in Hz.

        Returns
        -------
        motion : Motion
            ``meta["resampled_from_rate"]`` holds the old rate.

        Raises
        ------
        ParameterError
            If ``rate`` is not a positive number.

        Examples
        --------
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf, read_amc
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
        >>> r = m.resample(60.0)
        >>> m.n_frames, r.n_frames, r.rate
        (82, 41, 60.0)
        """
        if not (np.isfinite(rate) and rate > 0):
            raise ParameterError(f"resample: rate must be a positive number of Hz, got {rate!r}")
        N = self.n_frames
        src_t = self.times
        if N < 2:
            return self._replace(self.channels.copy(), rate=rate, labels=self.labels, t=self.t)
        new_t = resample_grid(src_t, rate)
        i0, w, ok = interpolation_weights(src_t, new_t)
        M = new_t.size
        q, r = self.skeleton.local_transforms(self.channels)
        q = rot.canonicalize_sequence(q)
        qi = rot.slerp(q[i0], q[i0 + 1], np.broadcast_to(w[:, None], (M, q.shape[1])))
        ri = lerp(r, i0, w)
        ch = self.skeleton.channels_from_local(qi, ri)
        # keep unwrapped angle continuity near the original values where possible
        ref = lerp(self.channels, i0, w)
        is_rot = np.ones(self.skeleton.n_channels, bool)
        is_rot[self.skeleton.dof_channel[self.skeleton.dof_kind == TRANS]] = False
        ch[:, is_rot] = ref[:, is_rot] + _wrap(ch[:, is_rot] - ref[:, is_rot])
        ch[~ok] = np.nan
        lab = None if self.labels is None else self.labels[np.minimum(i0 + (w >= 0.5), N - 1)]
        out = self._replace(ch, rate=rate, labels=lab, t=None if self.t is None else new_t)
        out.meta["resampled_from_rate"] = self.rate
        return out

    def retarget(self, skeleton: Skeleton, *, by: str = "auto", bone_map=None,
                 target_bone_map=None) -> "Motion":
        """The motion on another skeleton.

        Parameters
        ----------
        skeleton : Skeleton
            The target.
        by : {"auto", "name", "parts"}
            ``"name"``: each bone's local transform is copied by bone name and projected onto
            the target's DOFs: the joint rotation, and the joint translation (parent frame) where
            the target bone has translation DOFs — the root and any bone with BVH position
            channels (which replace the OFFSET: Bandai's walking ``Hips`` under a static
            ``joint_Root``); other target bones keep their own offsets. Exact for skeletons that
            share their rest frames (an ASF skeleton and a BVH written from it, a rig onto
            itself or a copy), *not* a T-pose/A-pose retargeting. ``"parts"``: bones are paired by body part
            (:mod:`motionfusion.bodyparts`; the ASF ``root`` is the BVH's hips) and each target
            bone takes its partner's world rotation relative to the partner's rest pose, after
            turning its own rest direction onto the partner's (shortest arc) and its rest
            facing onto the source's (yaw); "rest" is ``skeleton.meta["reference_pose"]`` where
            a reader found the all-zero pose not to be a standing human (Bandai); the target's pelvis follows the source's pelvis,
            scaled by the ratio of leg lengths (thigh + shank). Target bones without a partner
            keep their rest rotation (a ``UserWarning`` names those with DOFs). ``"auto"``:
            ``"name"`` when every target bone with DOFs exists in the source, else ``"parts"``.
        bone_map, target_bone_map : dict or path, optional
            Part overrides for the source and the target (see :mod:`motionfusion.bodyparts`).

        Returns
        -------
        motion : Motion
            Same frames, rate and labels, channels of ``skeleton``. NaN frames stay NaN.

        Raises
        ------
        ParameterError
            For an unknown ``by``.
        UnknownNameError
            If ``by="name"`` and a target bone with DOFs is not in the source, or ``by="parts"``
            and a skeleton has no pelvis.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.datasets import bundled
        >>> from motionfusion.io import read_asf, read_amc
        >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
        >>> m = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)
        >>> same = m.retarget(read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz")), by="name")
        >>> bool(np.allclose(same.joint_positions(), m.joint_positions(), atol=1e-9))
        True
        """
        if by not in ("auto", "name", "parts"):
            raise ParameterError(f"retarget: by must be 'auto', 'name' or 'parts', got {by!r}")
        if by == "auto":
            named = all(bn in self.skeleton.names for b, bn in enumerate(skeleton.names) if list(skeleton.bone_dofs(b)))
            by = "name" if named else "parts"
        if by == "parts":
            return _retarget_by_parts(self, skeleton, bone_map, target_bone_map)
        q, r = self.skeleton.local_transforms(self.channels)
        N = self.n_frames
        qt = np.broadcast_to(skeleton.rest_rotations, (N, skeleton.n_bones, 4)).copy()
        rt = np.broadcast_to(skeleton.offsets, (N, skeleton.n_bones, 3)).copy()
        for b, bn in enumerate(skeleton.names):
            if bn in self.skeleton.names:
                s = self.skeleton.index(bn)
                # the whole local transform; channels_from_local reads r only for bones with
                # prismatic DOFs (BVH position channels), the others keep the target's offset
                qt[:, b] = q[:, s]
                rt[:, b] = r[:, s]
            elif list(skeleton.bone_dofs(b)):
                raise UnknownNameError(f"retarget: bone {bn!r} of the target has DOFs but is not in the source motion")
        ch = skeleton.channels_from_local(qt, rt)
        return Motion(skeleton, ch, self.rate, self.labels, self.name, dict(self.meta))


def _reference(sk: Skeleton) -> np.ndarray:
    ref = sk.meta.get("reference_pose")
    return sk.zero_pose() if ref is None else np.asarray(ref, dtype=float)[None]


def _rest_direction(sk: Skeleton, q0, p0, b):
    """World direction of bone ``b`` at rest: its tip, else towards the mean of its children."""
    d = rot.rotate(q0[b], sk.tips[b])
    if np.linalg.norm(d) < 1e-9:
        kids = sk.children(b)
        d = p0[kids].mean(axis=0) - p0[b] if kids else np.zeros(3)
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else None


def _twist_for_hinge(tgt, c, want, pairs, q, src, q0s, p0s):
    """Turn bone ``c`` about its own direction so that a 1-DOF child (an ASF elbow or knee) can
    point where its source partner points: the angle between the child's hinge axis and the
    source child's direction is made the one the hinge keeps (90° for an axis perpendicular to
    the bone; the solution with the smaller turn, faded out towards a straight limb, where any
    twist works)."""
    kids = [k for k in tgt.children(c) if k in pairs and len(tgt.bone_dofs(k)) == 1
            and tgt.dof_kind[tgt.dof_ptr[k]] == ROT]
    if not kids:
        return want
    k = kids[0]
    dk = _rest_direction(src, q0s, p0s, pairs[k])
    tk = np.linalg.norm(tgt.tips[k])
    if dk is None or tk < 1e-9 or np.linalg.norm(tgt.offsets[k]) < 1e-9:
        return want
    axis = tgt.dof_axis[tgt.dof_ptr[k]]
    c0 = float(axis @ tgt.tips[k]) / tk  # h · (child direction) is fixed by the hinge: a cone, a plane if 0
    sk = pairs[k]
    u = rot.rotate(rot.multiply(q[:, sk], rot.conjugate(q0s[sk])), dk)  # source child direction (N, 3)
    d = rot.rotate(want, tgt.offsets[k])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    h = rot.rotate(rot.multiply(want, tgt.rest_rotations[k]), axis)
    hd = np.sum(h * d, axis=1, keepdims=True)
    hp = h - hd * d
    w = np.cross(d, h)
    a, b = np.sum(hp * u, axis=1), np.sum(w * u, axis=1)
    cc = hd[:, 0] * np.sum(d * u, axis=1)
    r = np.hypot(a, b)
    phi = np.arctan2(b, a)
    delta = np.arccos(np.clip((c0 - cc) / np.maximum(r, 1e-12), -1.0, 1.0))
    t1, t2 = _wrap(phi + delta), _wrap(phi - delta)
    theta = np.where(np.abs(t1) <= np.abs(t2), t1, t2) * np.clip(r / 0.2, 0.0, 1.0)
    theta[np.abs(np.sum(h * u, axis=1) - c0) < 1e-9] = 0.0  # the hinge reaches already (same rest frames)
    return rot.multiply(rot.from_axis_angle(d, theta), want)


def _leg_length(sk: Skeleton, parts, p0) -> float | None:
    total = 0.0
    for side in "lr":
        names = [parts.get(f"{x}_{side}") for x in ("thigh", "shank", "foot")]
        if None in names:
            return None
        hip, knee, ankle = (p0[sk.index(n)] for n in names)
        total += np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    return total


def _retarget_by_parts(motion: Motion, tgt: Skeleton, bone_map, target_bone_map) -> Motion:
    import warnings

    from .bodyparts import skeleton_parts

    src = motion.skeleton
    ps = skeleton_parts(src, bone_map=bone_map)
    pt = skeleton_parts(tgt, bone_map=target_bone_map)
    for who, parts, sk in (("source", ps, src), ("target", pt, tgt)):
        if "pelvis" not in parts:
            raise UnknownNameError(f"retarget by parts: no pelvis/hips bone in the {who} skeleton (bones: "
                                   f"{', '.join(sk.names)}); name it in a bone map {{\"pelvis\": \"BONE\"}}")
    part_of_t = {b: p for p, b in pt.items()}
    pairs = {}
    for c, name in enumerate(tgt.names):
        p = part_of_t.get(name)
        if p is not None and p in ps:
            pairs[c] = src.index(ps[p])
        elif p is None and name in src.names:
            pairs[c] = src.index(name)
    q, p = motion.forward_kinematics()
    N = motion.n_frames
    # "rest": the all-zero pose, or a reader's standing reference pose where the rest is none
    q0s, p0s = (a[0] for a in src.forward_kinematics(_reference(src)))
    q0t, p0t = (a[0] for a in tgt.forward_kinematics(_reference(tgt)))
    F = rot.identity()
    if all(k in ps and k in pt for k in ("thigh_l", "thigh_r")):
        ls = p0s[src.index(ps["thigh_l"])] - p0s[src.index(ps["thigh_r"])]
        lt = p0t[tgt.index(pt["thigh_l"])] - p0t[tgt.index(pt["thigh_r"])]
        yaw = np.arctan2(ls[1], ls[0]) - np.arctan2(lt[1], lt[0])
        F = rot.from_axis_angle([0.0, 0.0, 1.0], yaw)  # target rest facing → source rest facing
    pelvis_t = tgt.index(pt["pelvis"])
    ls, lt = _leg_length(src, ps, p0s), _leg_length(tgt, pt, p0t)
    scale = lt / ls if ls and lt else 1.0
    goal = scale * p[:, src.index(ps["pelvis"])]  # where the target's pelvis joint goes
    ok = np.all(np.isfinite(q.reshape(N, -1)), axis=1) & np.all(np.isfinite(goal), axis=1)
    q, goal = q[ok], goal[ok]
    n = int(ok.sum())
    r_local = np.broadcast_to(tgt.offsets, (n, tgt.n_bones, 3)).copy()
    r_local[:, 0] = goal
    ch = np.zeros((n, tgt.n_channels))
    Qa = np.empty((n, tgt.n_bones, 4))  # achieved world rotations: a child corrects what its parent's DOFs missed
    for c in range(tgt.n_bones):
        par = tgt.parents[c]
        if c in pairs:
            s = pairs[c]
            dq = rot.multiply(q[:, s], rot.conjugate(q0s[s]))
            A = F
            ds, dt = _rest_direction(src, q0s, p0s, s), _rest_direction(tgt, q0t, p0t, c)
            if c != pelvis_t and ds is not None and dt is not None:
                A = rot.multiply(rot.from_two_vectors(rot.rotate(F, dt), ds), F)
            want = rot.multiply(dq, rot.multiply(A, q0t[c]))
            if c != pelvis_t:
                want = _twist_for_hinge(tgt, c, want, pairs, q, src, q0s, p0s)
        elif par < 0:
            want = np.broadcast_to(rot.multiply(F, q0t[c]), (n, 4))
        else:
            want = rot.multiply(Qa[:, par], tgt.rest_rotations[c])
        local = want if par < 0 else rot.multiply(rot.conjugate(Qa[:, par]), want)
        tgt._bone_channels(c, local, r_local[:, c], ch)
        got = tgt._bone_rotation(c, ch)
        Qa[:, c] = got if par < 0 else rot.multiply(Qa[:, par], got)
    if pelvis_t != 0 and n:  # the root is above the pelvis (e.g. Bandai's joint_Root): move it so the pelvis lands
        r_local[:, 0] += goal - tgt.forward_kinematics(ch)[1][:, pelvis_t]
        tgt._bone_channels(0, Qa[:, 0], r_local[:, 0], ch)
    out = np.full((N, tgt.n_channels), np.nan)
    out[ok] = ch
    ch = out
    missing = [tgt.names[c] for c in range(tgt.n_bones) if c not in pairs and list(tgt.bone_dofs(c))]
    if missing:
        warnings.warn(f"retarget by parts: target bones without a source partner keep their rest pose: "
                      f"{', '.join(missing)}", UserWarning, stacklevel=3)
    meta = dict(motion.meta)
    meta.update(retargeted_from=motion.name, retarget="by parts (motionfusion.bodyparts)",
                retarget_pairs={tgt.names[c]: src.names[s] for c, s in pairs.items()}, retarget_scale=scale)
    return Motion(tgt, ch, motion.rate, motion.labels, motion.name, meta)


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


def concatenate(motions, name: str = "") -> Motion:
    """Join motions on the same skeleton and frame rate end to end.

    Labels are kept; motions without labels get ``""`` where another has some.

    Parameters
    ----------
    motions : iterable of Motion
        Same channel names and rate.
    name : str, optional
        Name of the result (default: the first motion's).

    Returns
    -------
    motion : Motion
        ``meta["parts"]`` lists the names of the parts.

    Raises
    ------
    ParameterError
        For no motions, different skeletons or different rates.

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io import read_asf
    >>> from motionfusion.motion import Motion, concatenate
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> a = Motion(sk, sk.zero_pose(2), rate=120.0, name="a")
    >>> b = Motion(sk, sk.zero_pose(3), rate=120.0, name="b").with_labels("x")
    >>> c = concatenate([a, b])
    >>> c.n_frames, c.labels.tolist(), c.meta["parts"]
    (5, ['', '', 'x', 'x', 'x'], ['a', 'b'])
    """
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
