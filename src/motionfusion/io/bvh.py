"""Biovision BVH files, reading and writing.

A BVH ``JOINT`` becomes one bone of a :class:`~motionfusion.skeleton.Skeleton`: its ``OFFSET``
is r_b, its rotation ``CHANNELS`` are revolving DOFs in *the listed order as product order* (BVH
semantics: ``Zrotation Xrotation Yrotation`` is R = Rz·Rx·Ry, intrinsic). An ``End Site``
offset is the bone's tip; a joint with one child and no end site gets that child's offset as tip.

Position channels
-----------------
``Xposition``/``Yposition``/``Zposition`` are the joint's *translation in its parent's frame*:
a channel value **replaces** the OFFSET component it names, it is not added to it. This holds
for the ROOT (its OFFSET only matters when it has no position channels) and for any other joint
that has position channels (Bandai Namco's files give every joint six). The translation acts
before the joint's rotation whatever the listed order of position and rotation channels. This
is what bvhio 1.5 does (``_deserializeMotion`` starts from the OFFSET and overwrites the named
components, for every joint), and what Blender's importer and PyMO do for the root. PyMO adds a
non-root joint's position channels to its OFFSET, which doubles every bone of a Bandai Namco
file (a 2.8 m figure; read as replacing, the same files put the head joint 1.3–1.4 m above
the toes and the toes 4 cm above the floor); Meredith & Maddock's description ("for the root, the sum of the offset and the
translation data") is contradicted by the files in the wild: Mixamo exports put the hips' rest
height in the ROOT OFFSET *and* the hips' absolute position in the channels. In the skeleton a position channel is a prismatic DOF
that precedes the bone's revolving ones; the reader stores ``value − OFFSET component``, so the
rest pose (all channels zero) is the OFFSET pose, and :func:`write_bvh` writes the full
translation back (round trip exact to the printed digits).

Units and axes
--------------
BVH carries no units and no up axis. ``unit`` (metres per file unit, default 0.01: centimetres)
and ``up`` (``"y"``, the common case, or ``"z"``) say what the file uses; a y-up file maps to
our z-up world by ``(x, y, z) → (z, x, y)``, the same permutation as ASF, so a BVH written from
HDM05/CMU data faces the same way as the ASF it came from.

Rest pose
---------
The all-zero pose is the OFFSET pose. Where it is not a standing human (Bandai Namco's rig puts
every bone along its parent's x axis), the most upright of up to 200 evenly spaced frames is
stored as ``skeleton.meta["reference_pose"]`` for the rules that need "up" and "forward" at rest
(:mod:`motionfusion.bodyparts`).

Errors
------
A frame line whose number of values differs from the hierarchy's channel count, a non-numeric
or non-finite value, a value no motion can have (|translation| > 1e4 m, |angle| > 1e6°), fewer
frame lines than ``Frames:`` announces, or more (data after the announced frames would be
dropped silently) raise :class:`FormatError` with the line.

We parse BVH ourselves (it is a small text format) so that errors carry line numbers and the
chain maps one-to-one onto the thesis's kinematic chain; ``bvhio`` is used as the peer in
``benchmarks/bench_kinematics.py`` and to cross-check joint positions in the tests (Bandai
Namco, Mixamo-, CMU/PyMO- and bvh-python-style files: within bvhio's float32 precision, ≤ 3e-6 m
on all 174 Bandai files, and within 1e-14 m of bvhio's reading recomputed in float64).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..bodyparts import reference_pose
from ..motion import Motion
from ..skeleton import ROT, TRANS, Skeleton
from .asf_amc import Q_ASF_TO_WORLD
from .atomic import atomic_path
from ..errors import FormatError, ParameterError, check_positive
from ._text import read_text, reject_implausible, stem

_CH = {"xposition": ("tx", TRANS, 0), "yposition": ("ty", TRANS, 1), "zposition": ("tz", TRANS, 2),
       "xrotation": ("rx", ROT, 0), "yrotation": ("ry", ROT, 1), "zrotation": ("rz", ROT, 2)}
_CH_NAME = {"tx": "Xposition", "ty": "Yposition", "tz": "Zposition",
            "rx": "Xrotation", "ry": "Yrotation", "rz": "Zrotation"}


def _up_quat(up: str):
    up = up.lower()
    if up == "y":
        return Q_ASF_TO_WORLD
    if up == "z":
        return rot.identity()
    raise ParameterError(f"up must be 'y' or 'z', got {up!r}")


def read_bvh(path, unit: float = 0.01, up: str = "y") -> Motion:
    """Read a BVH file into a :class:`Motion` (z-up, metres, radians).

    Parameters
    ----------
    path : path
        A ``.bvh`` file (``.bvh.gz`` too).
    unit : float
        Metres per file length unit (> 0; default 0.01: centimetres).
    up : {"y", "z"}
        The file's up axis.

    Returns
    -------
    Motion
        z-up, metres, radians; ``rate`` = 1 / ``Frame Time``.
    """
    unit = check_positive("unit (metres per BVH length unit, --bvh-unit)", unit)
    _up_quat(up)
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    names, parents, offsets, tips = [], [], [], []
    dofs: list[tuple[int, str, int]] = []  # (bone, label, channel index)
    stack: list[int] = []
    pending = None  # kind of the next '{': 'joint' or 'end'
    in_end = False
    end_offset = None
    ln = 0
    n_ch = 0
    i = 0
    while i < len(lines):
        ln = i + 1
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        key = tok[0].upper()
        if key == "HIERARCHY":
            continue
        if key == "MOTION":
            break
        try:
            if key in ("ROOT", "JOINT"):
                if key == "ROOT" and names:
                    raise FormatError(path, "a second ROOT; only one skeleton per file is supported", ln)
                if key == "JOINT" and not stack:
                    raise FormatError(path, "JOINT outside of the ROOT block", ln)
                name = " ".join(tok[1:]) or f"joint{len(names)}"
                names.append(name)
                parents.append(stack[-1] if stack else -1)
                offsets.append(np.zeros(3))
                tips.append(None)
                pending = "joint"
            elif key == "END":
                pending = "end"
            elif key == "{":
                if pending == "joint":
                    stack.append(len(names) - 1)
                elif pending == "end":
                    in_end = True
                else:
                    raise FormatError(path, "unexpected '{'", ln)
                pending = None
            elif key == "}":
                if in_end:
                    in_end = False
                    tips[stack[-1]] = end_offset
                elif stack:
                    stack.pop()
                else:
                    raise FormatError(path, "unbalanced '}'", ln)
            elif key == "OFFSET":
                v = np.array([float(t) for t in tok[1:4]])
                if v.size != 3:
                    raise FormatError(path, "OFFSET needs 3 numbers", ln)
                if in_end:
                    end_offset = v
                else:
                    offsets[-1] = v
            elif key == "CHANNELS":
                k = int(tok[1])
                chans = [t.lower() for t in tok[2:]]
                if len(chans) != k:
                    raise FormatError(path, f"CHANNELS announces {k} channels but lists {len(chans)}", ln)
                for c in chans:
                    if c not in _CH:
                        raise FormatError(path, f"unknown channel {c!r}", ln)
                    dofs.append((len(names) - 1, c, n_ch))
                    n_ch += 1
            else:
                raise FormatError(path, f"unexpected token {tok[0]!r} in HIERARCHY", ln)
        except (ValueError, IndexError) as e:
            if isinstance(e, FormatError):
                raise
            raise FormatError(path, f"cannot parse {lines[ln - 1].strip()!r}", ln) from None
    else:
        raise FormatError(path, "no MOTION section" if names else "no HIERARCHY/ROOT — not a BVH file")
    if stack:
        raise FormatError(path, "HIERARCHY ends with unclosed '{'", ln)
    if not names:
        raise FormatError(path, "no ROOT joint in HIERARCHY")
    # MOTION header
    n_frames = frame_time = None
    while i < len(lines) and (n_frames is None or frame_time is None):
        ln = i + 1
        s = lines[i].strip()
        i += 1
        if not s:
            continue
        low = s.lower()
        try:
            if low.startswith("frames:"):
                n_frames = int(s.split(":", 1)[1])
            elif low.startswith("frame time:"):
                frame_time = float(s.split(":", 1)[1])
            else:
                raise FormatError(path, f"expected 'Frames:' and 'Frame Time:', got {s[:40]!r}", ln)
        except ValueError:
            raise FormatError(path, f"cannot parse {s!r}", ln) from None
    if n_frames is None or frame_time is None:
        raise FormatError(path, "MOTION section lacks 'Frames:' or 'Frame Time:'", ln)
    frames_ln = next(k + 1 for k in range(i - 1, -1, -1) if lines[k].strip().lower().startswith("frames:"))
    if n_frames < 0:
        raise FormatError(path, f"'Frames: {n_frames}' is negative", frames_ln)
    if not frame_time > 0:
        raise FormatError(path, f"Frame Time must be positive, got {frame_time}", ln)
    data = np.empty((n_frames, n_ch))
    frame_line = np.zeros(n_frames, dtype=np.int64)
    f = 0
    while f < n_frames:
        if i >= len(lines):
            raise FormatError(path, f"file ends after {f} of {n_frames} frames announced by 'Frames:' (truncated?)",
                              len(lines))
        ln = i + 1
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        if len(tok) != n_ch:
            raise FormatError(path, f"frame {f + 1} has {len(tok)} values, the hierarchy has {n_ch} channels", ln)
        try:
            data[f] = np.array(tok, dtype=float)
        except ValueError:
            bad = next(t for t in tok if not _isfloat(t))
            raise FormatError(path, f"non-numeric value {bad!r} in frame {f + 1}", ln) from None
        frame_line[f] = ln
        f += 1
    extra = next((k for k in range(i, len(lines)) if lines[k].strip()), None)
    if extra is not None:
        n_more = sum(1 for k in range(extra, len(lines)) if lines[k].strip())
        raise FormatError(path, f"'Frames: {n_frames}' (line {frames_ln}) announces fewer frames than the file holds: "
                                f"{n_more} more line(s) of data from here on (a wrong count would drop them; fix the "
                                f"'Frames:' line)", extra + 1)
    file_channel = {d[2]: f"{names[d[0]]} {d[1].capitalize()}" for d in dofs}
    if not np.all(np.isfinite(data)):
        fr, c = np.argwhere(~np.isfinite(data))[0]
        raise FormatError(path, f"non-finite value in frame {fr + 1}, channel {file_channel[c]} ({c + 1})",
                          int(frame_line[fr]))
    B = len(names)
    tip_arr = np.zeros((B, 3))
    for b in range(B):
        if tips[b] is not None:
            tip_arr[b] = tips[b]
        else:
            kids = [k for k in range(B) if parents[k] == b]
            if len(kids) == 1:
                tip_arr[b] = offsets[kids[0]]
    # Position channels are the joint's translation in the parent frame and *replace* the
    # OFFSET components they name (bvhio, Blender, PyMO): store them as displacements from the
    # offset, so the rest pose (all channels 0) is the OFFSET pose and FK gives the file's
    # translation. Within a bone, translations come first in product order whatever the listed
    # order (they act in the parent frame), rotations follow in listed order.
    is_t = np.zeros(n_ch, bool)
    for b, c, k in dofs:
        is_t[k] = _CH[c][1] == TRANS
    reject_implausible(path, data, np.where(is_t, unit, np.pi / 180), is_t, lambda c: file_channel[c],
                       lambda f, c: int(frame_line[f]))
    offsets_arr = np.array(offsets)
    for b, c, k in dofs:
        if _CH[c][1] == TRANS:
            data[:, k] -= offsets_arr[b, _CH[c][2]]
    dofs.sort(key=lambda d: (d[0], _CH[d[1]][1] != TRANS))
    # TRANS channels scale to metres, ROT to radians
    dof_bone = [d[0] for d in dofs]
    labels = [_CH[d[1]][0] for d in dofs]
    kinds = [_CH[d[1]][1] for d in dofs]
    axes = np.eye(3)[[_CH[d[1]][2] for d in dofs]] if dofs else np.zeros((0, 3))
    chan = [d[2] for d in dofs]
    order = np.arange(len(dofs))  # sorted above: grouped by bone, translations first
    ch_names = [""] * n_ch
    for d in dofs:
        ch_names[d[2]] = f"{names[d[0]]}.{_CH[d[1]][0]}"
    kinds_arr = np.asarray(kinds, dtype=np.int64)
    chan_arr = np.asarray(chan, dtype=np.int64)
    data[:, chan_arr[kinds_arr == TRANS]] *= unit
    data[:, chan_arr[kinds_arr == ROT]] = np.deg2rad(data[:, chan_arr[kinds_arr == ROT]])

    skel = Skeleton(names=names, parents=parents, offsets=offsets_arr, rest_rotations=rot.identity(B),
                    tips=tip_arr, dof_bone=np.asarray(dof_bone)[order], dof_kind=kinds_arr[order],
                    dof_axis=axes[order], dof_channel=np.asarray(chan)[order],
                    dof_label=[labels[k] for k in order], channel_names=ch_names,
                    meta={"format": "bvh", "source": str(path), "unit_m": unit, "up": up})
    skel = skel.transformed(_up_quat(up), unit)
    ref = reference_pose(skel, data[:: max(1, n_frames // 200)])  # rigs whose rest is no standing pose
    if ref is not None:
        skel.meta["reference_pose"] = ref
    return Motion(skel, data, rate=1.0 / frame_time, name=stem(path),
                  meta={"source": str(path), "format": "bvh", "frame_time": frame_time})


def _isfloat(t):
    try:
        float(t)
        return True
    except ValueError:
        return False


def write_bvh(path, motion: Motion, unit: float = 0.01, up: str = "y", rotation_order: str = "ZYX",
              force: bool = False) -> None:
    """Write a motion as BVH.

    Every bone becomes a joint with three rotation channels in ``rotation_order`` (listed
    order = product order, e.g. ``"ZYX"`` → ``Zrotation Yrotation Xrotation``); the root and any
    bone with prismatic DOFs also get ``Xposition Yposition Zposition``. Angles are recomputed
    from each joint's rotation (rest rotation included), so any skeleton can be written; leaf
    bones with a tip get an ``End Site``. Rotations are unwrapped over time.
    """
    unit = check_positive("unit (metres per BVH length unit, --bvh-unit)", unit)
    order = rotation_order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ParameterError(f"rotation_order must be a permutation of XYZ, got {rotation_order!r}")
    sk = motion.skeleton.transformed(rot.conjugate(_up_quat(up)), 1.0 / unit)
    ch = motion.channels.copy()
    trans_ch = sk.dof_channel[sk.dof_kind == TRANS]
    ch[:, trans_ch] /= unit
    q, r = sk.local_transforms(ch)
    N, B = motion.n_frames, sk.n_bones
    has_t = np.zeros(B, bool)
    has_t[0] = True
    has_t[sk.dof_bone[sk.dof_kind == TRANS]] = True
    eul = np.rad2deg(np.unwrap(rot.to_euler(order, q.reshape(-1, 4)).reshape(N, B, 3), axis=0))
    cols = []
    head = ["HIERARCHY"]

    def emit(b, depth):
        ind = "  " * depth
        head.append(f"{ind}{'ROOT' if b == 0 else 'JOINT'} {sk.names[b]}")
        head.append(ind + "{")
        off = sk.offsets[b]
        head.append(f"{ind}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        names = []
        if has_t[b]:
            names += ["Xposition", "Yposition", "Zposition"]
            cols.append(r[:, b])  # BVH position channels are the translation, not added to OFFSET
        names += [f"{L}rotation" for L in order]
        cols.append(eul[:, b])
        head.append(f"{ind}  CHANNELS {len(names)} " + " ".join(names))
        kids = sk.children(b)
        for k in kids:
            emit(k, depth + 1)
        if not kids and np.any(sk.tips[b] != 0):
            t = sk.tips[b]
            head.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {t[0]:.6f} {t[1]:.6f} {t[2]:.6f}", f"{ind}  }}"])
        head.append(ind + "}")

    emit(0, 0)
    table = np.concatenate(cols, axis=1)
    head += ["MOTION", f"Frames: {N}", f"Frame Time: {1.0 / motion.rate:.8f}"]
    with atomic_path(path, force=force) as tmp:
        with open(tmp, "w") as fh:
            fh.write("\n".join(head) + "\n")
            np.savetxt(fh, table, fmt="%.6f")
