"""Put an HDM05/CMU motion on the body model by world bone orientations.

The body's standard pose is anny's A-pose (arms about 45° below horizontal, slightly forward)
while ASF skeletons rest in a T-pose, and the body's segment lengths are its own, not the
actor's. Copying local joint angles would therefore put the arms in the wrong place. Instead,
for every body bone c we take the world rotation of the corresponding source segment s
*relative to the source's rest pose*, Δq_s = q_s(χ) ∘ q̄_s(χ=0), and set

    q_c = Δq_s ∘ A_c,        A_c = shortest arc (body rest direction of c → source rest direction of s)

so that in the source's rest pose every body bone points along its source bone (the body goes
to the T-pose), and in any pose it points where the source bone points, with the twist about
the bone carried by Δq_s. The body's joints then follow from its own skeleton (bone lengths of
the body, not of the actor): p_c = p_parent + R_parent (h_c − h_parent).

Special cases:

* ``root`` and the zero-DOF ``l/rhipjoint``: A = identity (the pelvis keeps its own shape and
  turns rigidly with the source root). If the source skeleton does not face +x at rest (left
  hip towards +y), A also contains the turn about z that makes the rests face alike.
* Wrist twist: in the ASF the forearm is ``radius`` (flexion only) + ``wrist`` (the twist,
  ``ry``), and ``hand`` is the palm. The body's forearm bone (``lradius``, elbow → wrist) gets
  the rotation halfway (slerp ½) between the source's ``radius`` and ``wrist``, so half of the
  pronation twist lands on the forearm skin and all of it on the hand; the body's palm bones
  (``lwrist`` = anny LeftHand, ``lhand`` = anny LeftFingerBase) both follow the source ``hand``.
* Root position: the body's root joint goes to s · (source root position) with
  s = (body thigh + shank length) / (source thigh + shank length), averaged over both legs, so
  step lengths match the body's legs. With ``ground=True`` (default) the whole trajectory is
  then shifted vertically by one constant so that the lowest foot vertex of the body over the
  whole clip touches z = 0 — i.e. the clip is assumed to have a foot on the floor at some
  frame, and the source's floor height does not matter. There is no foot-contact IK: within a clip feet can float or sink by a few cm.

Source bones are found by ASF name (``lfemur``), for CMU BVH files by the cmu_mb rig name
(``LeftUpLeg``), else by body part (:mod:`motionfusion.bodyparts`: Mixamo, Bandai … names). NaN frames stay NaN.
"""
from __future__ import annotations

import numpy as np

from .. import rotations as rot
from ..motion import Motion

__all__ = ["SOURCE_OF", "retarget_world", "retarget", "leg_scale", "body_joint_positions",
           "lowest_foot_point"]

#: body bone → (source bone(s) giving the rotation, source bone giving the rest direction).
#: A tuple of two rotation sources means the slerp ½ between them.
SOURCE_OF = {
    "root": ("root", None), "lhipjoint": ("root", None), "rhipjoint": ("root", None),
    "lradius": (("lradius", "lwrist"), "lradius"), "rradius": (("rradius", "rwrist"), "rradius"),
    "lwrist": ("lhand", "lhand"), "rwrist": ("rhand", "rhand"),
    "lhand": ("lhand", "lhand"), "rhand": ("rhand", "rhand"),
}

from .build import RIG_TO_ASF  # noqa: E402  (build imports anny lazily; the table is plain data)
from ..bodyparts import ASF_PARTS, bone_for
from ..errors import UnknownNameError

_ASF_TO_RIG = {asf: rig for rig, asf in RIG_TO_ASF.items()}


def _src_index(skeleton, asf_name):
    for n in (asf_name, _ASF_TO_RIG.get(asf_name)):
        if n is not None and n in skeleton.names:
            return skeleton.index(n)
    for part in ASF_PARTS.get(asf_name, ()):  # other naming schemes (Mixamo, Bandai, …): by body part
        try:
            return bone_for(skeleton, part)
        except UnknownNameError:
            pass
    raise UnknownNameError(f"retarget: the source skeleton has no bone {asf_name!r} "
                   f"(nor {_ASF_TO_RIG.get(asf_name)!r}); bones: {', '.join(skeleton.names)}")


def _rest(skeleton):
    q0, p0 = skeleton.forward_kinematics(skeleton.zero_pose())
    return q0[0], p0[0]


def leg_scale(body, phi, skeleton) -> float:
    """Body (thigh + shank) over source (thigh + shank) length, both legs averaged."""
    h = body.joints(phi)
    q0, p0 = _rest(skeleton)
    tips = skeleton.tip_positions(q0, p0)
    num = den = 0.0
    for side in "lr":
        hip, knee, ankle = (body.bone_index(side + n) for n in ("femur", "tibia", "foot"))
        num += np.linalg.norm(h[knee] - h[hip]) + np.linalg.norm(h[ankle] - h[knee])
        f, t = _src_index(skeleton, side + "femur"), _src_index(skeleton, side + "tibia")
        den += np.linalg.norm(tips[f] - p0[f]) + np.linalg.norm(tips[t] - p0[t])
    return float(num / den)


def body_joint_positions(body, phi, q, root) -> np.ndarray:
    """Joint positions (N,B,3) of the body for world bone rotations q (N,B,4) and root positions (N,3)."""
    h = body.joints(phi)
    R = rot.to_matrix(q)
    p = np.empty(q.shape[:2] + (3,))
    p[:, 0] = root
    for b in range(1, body.n_bones):
        a = body.parents[b]
        p[:, b] = p[:, a] + np.einsum("nij,j->ni", R[:, a], h[b] - h[a])
    return p


def lowest_foot_point(body, phi, q, root) -> np.ndarray:
    """Per frame, the lowest z (N,) of the body's feet (decimated-mesh vertices of the foot/toe bones)."""
    from .model import skin_vertices

    m = body.decimated
    feet = [body.bone_index(n) for n in ("lfoot", "ltoes", "rfoot", "rtoes")]
    sel = np.nonzero(np.isin(m.skin_index[np.arange(m.n_vertices), np.argmax(m.skin_weight, 1)], feet))[0]
    R = rot.to_matrix(q)
    h = body.joints(phi)
    p = body_joint_positions(body, phi, q, root)
    t = p - np.einsum("nbij,bj->nbi", R, h)
    V = skin_vertices(body.shape(phi, mesh="decimated")[sel], m.skin_index[sel], m.skin_weight[sel], R, t)
    return V[:, :, 2].min(axis=1)


def retarget_world(motion: Motion, body, phi=None, *, scale_root: bool | float = True, ground: bool = True):
    """World bone rotations (N,B,4) and root joint positions (N,3) of the body for ``motion``.

    ``scale_root``: True scales the source root trajectory by :func:`leg_scale`, False keeps it,
    a float uses that factor. ``ground``: shift the trajectory vertically so the body's lowest
    foot vertex over the clip touches z = 0 (see the module notes).
    Feed the result to :meth:`BodyModel.pose_world` or :meth:`BodyModel.channels_from_world`.
    """
    sk = motion.skeleton
    q, p = motion.forward_kinematics()
    q0, p0 = _rest(sk)
    tips0 = sk.tip_positions(q0[None], p0[None])[0]
    N = q.shape[0]
    # turn about z that makes the source rest face like the body's (+x, left towards +y)
    lf, rf = _src_index(sk, "lfemur"), _src_index(sk, "rfemur")
    left = p0[lf] - p0[rf]
    yaw = np.arctan2(left[1], left[0]) - np.pi / 2
    F = rot.from_axis_angle([0.0, 0.0, 1.0], yaw)  # body rest → source rest facing
    h = body.joints(phi)
    tails = body.bone_tails(phi)
    out = np.empty((N, body.n_bones, 4))
    for c, name in enumerate(body.bone_names):
        src_rot, src_dir = SOURCE_OF.get(name, (name, name))
        if isinstance(src_rot, tuple):
            a, b = (_src_index(sk, n) for n in src_rot)
            da = rot.multiply(q[:, a], rot.conjugate(q0[a]))
            db = rot.multiply(q[:, b], rot.conjugate(q0[b]))
            dq = rot.slerp(da, db, np.full(N, 0.5))
        else:
            s = _src_index(sk, src_rot)
            dq = rot.multiply(q[:, s], rot.conjugate(q0[s]))
        A = F
        if src_dir is not None:
            s = _src_index(sk, src_dir)
            d_src = tips0[s] - p0[s]
            d_body = rot.rotate(F, tails[c] - h[c])
            if np.linalg.norm(d_src) > 1e-9 and np.linalg.norm(d_body) > 1e-9:
                A = rot.multiply(rot.from_two_vectors(d_body, d_src), F)
        out[:, c] = rot.multiply(dq, A)
    root = p[:, _src_index(sk, "root")]
    scale = leg_scale(body, phi, sk) if scale_root is True else (1.0 if scale_root is False else float(scale_root))
    root = root * scale
    if ground:
        low = lowest_foot_point(body, phi, out, root)
        if np.any(np.isfinite(low)):
            root = root + [0.0, 0.0, -np.nanmin(low)]
    return out, root


def retarget(motion: Motion, body, phi=None, *, scale_root: bool | float = True, ground: bool = True) -> Motion:
    """The motion as channels of ``body.skeleton(phi)`` (a new :class:`Motion`, same rate and labels)."""
    q, r = retarget_world(motion, body, phi, scale_root=scale_root, ground=ground)
    ch = body.channels_from_world(phi, q, r)
    meta = dict(motion.meta)
    meta.update({"retargeted_from": motion.name, "retarget": "world bone orientations (motionfusion.body.retarget)"})
    return Motion(body.skeleton(phi), ch, motion.rate, motion.labels, motion.name, meta)
