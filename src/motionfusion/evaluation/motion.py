"""Errors of a reconstructed motion against the truth: the metrics of DIP, TransPose and PIP.

Against a motion (:func:`motion_errors`; same skeleton, or any two skeletons through named
body parts, :mod:`motionfusion.bodyparts`):

* ``joint_position_error_cm`` — mean joint distance after *root alignment*: per frame, both
  poses are moved so the pelvis joint (:mod:`motionfusion.bodyparts`; bone 0 without one) is at
  the origin and turned about the vertical so their
  headings agree (accelerations and inclinations cannot observe the heading, and the peers
  align the root too);
* ``sip_error_deg`` — global orientation error of the upper arms and thighs (the
  "sensor-independent parts" of DIP), in the root-aligned frames;
* ``angular_error_deg`` — the same over every bone with a rotational DOF;
* ``jitter_km_s3`` — mean magnitude of the third derivative of the reconstructed joint
  positions (backward differences, world frame; km/s³), with the truth's as
  ``jitter_truth_km_s3``;
* ``mesh_error_cm`` — None: no body mesh is attached to mocap skeletons (the peers' SMPL
  vertex error has no counterpart here);
* ``frames``.

Across skeletons the orientation errors compare *segment directions* (a named joint → the next
named joint, :data:`SEGMENTS`; the SIP error uses the upper-arm and thigh segments), since the
two rigs' bone frames differ; on the same skeleton they are quaternion angles.

Against markers (:func:`marker_errors`): named joints of the motion (a bone or part name for
the joint, ``NAME:tip`` for the bone's end) against the mean of one or more markers; per frame
the compared point sets are aligned by a rotation about the vertical and a translation (a
4-DOF Procrustes fit), as the reconstruction knows neither the lab's heading nor its origin.

Examples
--------
>>> from motionfusion.datasets import bundled_motion
>>> m = bundled_motion("bd", "kickLFront1Reps")
>>> e = motion_errors(m, m)
>>> e["joint_position_error_cm"], e["sip_error_deg"], e["frames"] == m.n_frames
(0.0, 0.0, True)
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..errors import ParameterError, UnknownNameError
from ..motion import Motion

__all__ = ["motion_errors", "marker_errors", "jitter", "root_aligned", "SIP_PARTS", "COMMON_PARTS",
           "yaw_procrustes", "SEGMENTS"]

#: the sensor-independent parts of DIP's SIP error: upper arms and thighs
SIP_PARTS = ("upper_arm_l", "upper_arm_r", "thigh_l", "thigh_r")
#: parts compared across skeletons (joint positions are the bones' proximal joints)
COMMON_PARTS = ("pelvis", "lower_back", "upper_back", "neck", "head", "upper_arm_l", "upper_arm_r", "forearm_l",
                "forearm_r", "hand_l", "hand_r", "thigh_l", "thigh_r", "shank_l", "shank_r", "foot_l", "foot_r")


def _yaw(psi):
    out = np.zeros(np.shape(psi) + (4,))
    out[..., 0] = np.cos(np.asarray(psi) / 2)
    out[..., 3] = np.sin(np.asarray(psi) / 2)
    return out


def _heading(motion: Motion, P) -> np.ndarray:
    """Per-frame heading (rad) from the hips: forward = (left hip − right hip) × up."""
    from ..bodyparts import bone_for

    sk = motion.skeleton
    try:
        left = P[:, bone_for(sk, "thigh_l")] - P[:, bone_for(sk, "thigh_r")]
    except KeyError:
        raise ParameterError(f"motion {motion.name!r}: no thigh_l/thigh_r bones to define the heading") from None
    f = np.cross(left, [0.0, 0.0, 1.0])
    return np.arctan2(f[:, 1], f[:, 0])


def root_aligned(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (N, B, 3) and bone orientations (N, B, 4) in the root-heading frame.

    Per frame the pelvis joint (bone 0 without a pelvis) is moved to the origin and the pose turned
    about z so that the heading from the hips (forward = (left hip − right hip) × up) is +x.

    Parameters
    ----------
    motion : Motion
        Needs bones for the ``thigh_l`` and ``thigh_r`` parts (:mod:`motionfusion.bodyparts`).

    Returns
    -------
    positions : ndarray, shape (N, B, 3)
        Joint positions in metres, root-aligned.
    orientations : ndarray, shape (N, B, 4)
        Bone orientations (w, x, y, z), bone → root-heading frame.

    Raises
    ------
    ParameterError
        No thigh bones to define the heading.

    Examples
    --------
    >>> from motionfusion.datasets import bundled_motion
    >>> m = bundled_motion("bd", "kickLFront1Reps")   # 161 frames
    >>> sk = m.skeleton
    >>> P, Q = root_aligned(m)
    >>> P.shape, Q.shape, float(np.abs(P[:, 0]).max())               # the pelvis (bone 0) at the origin
    ((161, 31, 3), (161, 31, 4), 0.0)
    """
    from ..bodyparts import bone_for

    Q, P = motion.forward_kinematics()
    try:
        r = bone_for(motion.skeleton, "pelvis")
    except KeyError:
        r = 0
    qh = _yaw(-_heading(motion, P))
    Pa = rot.rotate(qh[:, None], P - P[:, r:r + 1])
    Qa = rot.multiply(qh[:, None], Q)
    return Pa, Qa


def jitter(P: np.ndarray, rate: float) -> float:
    """Mean ‖d³p/dt³‖ over frames and joints of positions (N, J, 3) metres, in km/s³.

    Parameters
    ----------
    P : ndarray, shape (N, J, 3)
        Joint positions in metres (NaN entries are left out of the mean).
    rate : float
        Frame rate in Hz.

    Returns
    -------
    jitter : float
        km/s³ from third backward differences; NaN for fewer than 4 frames.

    Examples
    --------
    >>> t = np.arange(50)[:, None, None] / 100.0
    >>> jitter(np.concatenate([t, t ** 2, 0 * t], axis=2), 100.0)     # a parabola: d³p/dt³ = 0
    0.0
    >>> round(jitter(np.concatenate([t ** 3, 0 * t, 0 * t], axis=2), 100.0), 6)   # 6 m/s³
    0.006
    """
    if P.shape[0] < 4:
        return float("nan")
    j = (P[3:] - 3 * P[2:-1] + 3 * P[1:-2] - P[:-3]) * rate**3
    return float(np.nanmean(np.linalg.norm(j, axis=-1)) / 1000.0)


def _correspondence(a: Motion, b: Motion, parts=COMMON_PARTS):
    """Bone index pairs (same names, else shared body parts) and whether the skeletons are the same rig."""
    sa, sb = a.skeleton, b.skeleton
    if sa.names == sb.names:
        from ..bodyparts import bone_for

        try:  # bones above the pelvis (a static rig root such as Bandai's joint_Root) are not the body
            r = bone_for(sa, "pelvis")
        except KeyError:
            r = 0
        above = set()
        x = sa.parents[r]
        while x >= 0:
            above.add(int(x))
            x = sa.parents[x]
        idx = np.array([i for i in range(sa.n_bones) if i not in above])
        return idx, idx, [sa.names[i] for i in idx], True
    from ..bodyparts import bone_for

    ia, ib, names = [], [], []
    for p in parts:
        try:
            x, y = bone_for(sa, p), bone_for(sb, p)
        except KeyError:
            continue
        ia.append(x)
        ib.append(y)
        names.append(p)
    if len(ia) < 4:
        raise ParameterError(f"motions {a.name!r} and {b.name!r}: fewer than 4 body parts in common ({names})")
    return np.array(ia), np.array(ib), names, False


#: segments compared by direction across skeletons: (part, distal part) — the bone from one joint to the next
SEGMENTS = (("upper_arm_l", "forearm_l"), ("forearm_l", "hand_l"), ("upper_arm_r", "forearm_r"),
            ("forearm_r", "hand_r"), ("thigh_l", "shank_l"), ("shank_l", "foot_l"), ("thigh_r", "shank_r"),
            ("shank_r", "foot_r"), ("lower_back", "upper_back"), ("upper_back", "neck"), ("neck", "head"))


def _segment_dirs(motion: Motion, P, segments):
    """Unit directions (N, len(segments), 3) from each segment's joint to its distal joint."""
    from ..bodyparts import bone_for

    sk = motion.skeleton
    out = []
    for a, b in segments:
        v = P[:, bone_for(sk, b)] - P[:, bone_for(sk, a)]
        out.append(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))
    return np.stack(out, axis=1)


def _shared_segments(sa, sb, segments):
    from ..bodyparts import bone_for

    out = []
    for seg in segments:
        try:
            for sk in (sa, sb):
                bone_for(sk, seg[0]), bone_for(sk, seg[1])
        except KeyError:
            continue
        out.append(seg)
    return out


def _common_rate(pred: Motion, truth: Motion) -> Motion:
    return truth if abs(truth.rate - pred.rate) < 1e-9 else truth.resample(pred.rate)


def motion_errors(pred: Motion, truth: Motion, *, frames=None) -> dict:
    """The peers' metrics of ``pred`` against ``truth`` (see the module docstring).

    Parameters
    ----------
    pred, truth : Motion
        ``truth`` is resampled to ``pred.rate``; both are cut to the shorter.
    frames : array_like of int, shape (F,), optional, keyword-only
        Evaluate only these frames (after resampling) — jitter still uses consecutive frames.

    Returns
    -------
    errors : dict
        ``joint_position_error_cm``, ``sip_error_deg``, ``angular_error_deg``, ``jitter_km_s3``,
        ``jitter_truth_km_s3``, ``mesh_error_cm`` (None), ``frames``, ``joints``, ``same_skeleton``.

    Raises
    ------
    ParameterError
        No frames, no heading bones, or (across skeletons) fewer than 4 shared parts / no shared
        limb segment.

    Examples
    --------
    A motion against itself 50 ms later (6 frames at 120 Hz):

    >>> from motionfusion.datasets import bundled_motion
    >>> m = bundled_motion("bd", "kickLFront1Reps")   # 161 frames
    >>> sk = m.skeleton
    >>> e = motion_errors(m[6:], m[:-6])
    >>> round(e["joint_position_error_cm"], 1), round(e["sip_error_deg"], 1), e["frames"], e["same_skeleton"]
    (2.9, 6.8, 155, True)
    >>> motion_errors(m, m, frames=[0, 10])["angular_error_deg"]
    0.0
    """
    truth = _common_rate(pred, truth)
    n = min(pred.n_frames, truth.n_frames)
    if n < 1:
        raise ParameterError("motion_errors: no frames to compare")
    a, b = pred[:n], truth[:n]
    ia, ib, names, same = _correspondence(a, b)
    Pa, Qa = root_aligned(a)
    Pb, Qb = root_aligned(b)
    sel = np.arange(n) if frames is None else np.asarray(frames)
    d = np.linalg.norm(Pa[sel][:, ia] - Pb[sel][:, ib], axis=-1)
    from ..bodyparts import bone_for

    def part_idx(sk, parts):
        out = []
        for p in parts:
            try:
                out.append(bone_for(sk, p))
            except KeyError:
                pass
        return out

    sip_a = part_idx(a.skeleton, SIP_PARTS)
    if same:
        rotb = [int(bb) for bb in ia if any(a.skeleton.dof_kind[k] == 0 for k in a.skeleton.bone_dofs(int(bb)))]
        ang = np.degrees(rot.angle_between(Qa[sel][:, rotb], Qb[sel][:, rotb]))
        sip = np.degrees(rot.angle_between(Qa[sel][:, sip_a], Qb[sel][:, sip_a])) if sip_a else np.full(1, np.nan)
    else:  # different rigs: directions of the segments between named joints
        qh_a = _yaw(-_heading(a, a.forward_kinematics()[1]))[:, None]
        qh_b = _yaw(-_heading(b, b.forward_kinematics()[1]))[:, None]
        Pwa, Pwb = a.forward_kinematics()[1], b.forward_kinematics()[1]
        segs = _shared_segments(a.skeleton, b.skeleton, SEGMENTS)
        if not segs:
            raise ParameterError("motion_errors: the two skeletons share no limb segment to compare")
        da = rot.rotate(qh_a, _segment_dirs(a, Pwa, segs))[sel]
        db = rot.rotate(qh_b, _segment_dirs(b, Pwb, segs))[sel]
        ang = np.degrees(np.arccos(np.clip(np.sum(da * db, -1), -1, 1)))
        sip_cols = [i for i, sg in enumerate(segs) if sg[0] in SIP_PARTS]
        sip = ang[:, sip_cols] if sip_cols else np.full(1, np.nan)
    Pw = a.forward_kinematics()[1][:, ia]
    return {
        "joint_position_error_cm": float(100 * np.nanmean(d)),
        "sip_error_deg": float(np.nanmean(sip)),
        "angular_error_deg": float(np.nanmean(ang)),
        "jitter_km_s3": jitter(Pw, a.rate),
        "jitter_truth_km_s3": jitter(b.forward_kinematics()[1][:, ib], b.rate),
        "mesh_error_cm": None,
        "frames": int(len(sel)),
        "joints": len(ia),
        "same_skeleton": bool(same),
    }


def yaw_procrustes(X, Y) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame rotation about z and translation taking X onto Y (N, M, 3), NaN points ignored.

    The 4-DOF least-squares fit (yaw in closed form from the horizontal cross-covariance, then the
    centroids); frames with fewer than 2 finite pairs are NaN.

    Parameters
    ----------
    X : array_like, shape (N, M, 3)
        Points to move, metres.
    Y : array_like, shape (N, M, 3)
        Their targets.

    Returns
    -------
    aligned : ndarray, shape (N, M, 3)
        X rotated about z and translated onto Y.
    yaw : ndarray, shape (N,)
        The rotation angles in radians (X → Y).

    Examples
    --------
    >>> X = np.array([[[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]])
    >>> Y = X @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]).T + [2.0, 0, 0]   # 90° about z, shifted
    >>> Xa, yaw = yaw_procrustes(X, Y)
    >>> bool(np.allclose(Xa, Y)), round(float(np.degrees(yaw[0])), 6)
    (True, 90.0)
    """
    X = np.asarray(X, float)
    Y = np.asarray(Y, float)
    out = np.full_like(X, np.nan)
    psi = np.full(X.shape[0], np.nan)
    for t in range(X.shape[0]):
        ok = np.all(np.isfinite(X[t]), axis=1) & np.all(np.isfinite(Y[t]), axis=1)
        if ok.sum() < 2:
            continue
        x, y = X[t, ok], Y[t, ok]
        cx, cy = x.mean(0), y.mean(0)
        u, v = x[:, :2] - cx[:2], y[:, :2] - cy[:2]
        s = np.sum(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        c = np.sum(u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1])
        a = np.arctan2(s, c)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
        out[t] = (X[t] - cx) @ R.T + cy
        psi[t] = a
    return out, psi


def _joint_point(motion: Motion, key: str, Q, P):
    from ..bodyparts import bone_for

    name, _, where = key.partition(":")
    b = bone_for(motion.skeleton, name)
    if where == "tip":
        return P[:, b] + rot.rotate(Q[:, b], motion.skeleton.tips[b])
    if where:
        raise ParameterError(f"joint map key {key!r}: only NAME or NAME:tip are understood")
    return P[:, b]


def marker_errors(pred: Motion, markers, joint_map: dict, *, time_offset: float = 0.0) -> dict:
    """Distances between named joints of ``pred`` and markers after per-frame 4-DOF alignment.

    Parameters
    ----------
    pred : Motion
    markers : MarkerData
        Marker trajectories (metres); ``markers.meta["t"]`` time stamps if any, else k / rate.
    joint_map : dict
        ``{joint: marker label or [labels]}``; a joint is a bone or part name (its proximal joint)
        or ``NAME:tip``; several labels are averaged (e.g. both malleoli for the ankle).
    time_offset : float, keyword-only
        Seconds to add to the motion's times to get the markers' times. The markers are
        interpolated linearly at those times; motion frames outside their span are left out.

    Returns
    -------
    errors : dict
        ``marker_error_cm`` (mean), ``per_joint_cm`` {joint: cm}, ``frames``, ``joints``.

    Raises
    ------
    ParameterError
        Empty joint map, a bad key, or fewer than 2 overlapping frames.
    UnknownNameError
        A marker label that is not in ``markers``.

    Examples
    --------
    Markers on the knees and the head of the motion itself, in a lab turned by 30° and shifted:

    >>> from motionfusion.io.c3d import MarkerData
    >>> from motionfusion.datasets import bundled_motion
    >>> m = bundled_motion("bd", "kickLFront1Reps")   # 161 frames
    >>> sk = m.skeleton
    >>> Q, P = m.forward_kinematics()
    >>> parts = ["shank_l", "shank_r", "head"]
    >>> from motionfusion.bodyparts import bone_for
    >>> pts = P[:, [bone_for(sk, p) for p in parts]]
    >>> c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    >>> lab = MarkerData(["LKNE", "RKNE", "HEAD"], pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + 1.0, 120.0)
    >>> e = marker_errors(m, lab, {"shank_l": "LKNE", "shank_r": "RKNE", "head": "HEAD"})
    >>> round(e["marker_error_cm"], 6), e["frames"], e["joints"]
    (0.0, 161, 3)
    """
    if not joint_map:
        raise ParameterError("marker_errors: empty joint map")
    Q, P = pred.forward_kinematics()
    keys = list(joint_map)
    X = np.stack([_joint_point(pred, k, Q, P) for k in keys], axis=1)
    labs = {k: ([v] if isinstance(v, str) else list(v)) for k, v in joint_map.items()}
    try:
        Ym = np.stack([np.mean([markers.get(lab) for lab in labs[k]], axis=0) for k in keys], axis=1)
    except KeyError as e:
        raise UnknownNameError(str(e)) from None
    mt = markers.meta.get("t")
    mt = np.asarray(mt) if mt is not None else np.arange(markers.n_frames) / markers.rate
    t = pred.times + time_offset
    inside = (t >= mt[0]) & (t <= mt[-1])
    if inside.sum() < 2:
        raise ParameterError(f"marker_errors: the motion's {pred.duration:.2f} s do not overlap the markers' time "
                             f"span at offset {time_offset:+.3f} s")
    Y = np.empty((int(inside.sum()), len(keys), 3))
    for j in range(len(keys)):
        for c in range(3):
            Y[:, j, c] = np.interp(t[inside], mt, Ym[:, j, c])
    Xa, _ = yaw_procrustes(X[inside], Y)
    d = np.linalg.norm(Xa - Y, axis=-1)
    return {"marker_error_cm": float(100 * np.nanmean(d)),
            "per_joint_cm": {k: float(100 * np.nanmean(d[:, j])) for j, k in enumerate(keys)},
            "frames": int(inside.sum()), "joints": len(keys)}
