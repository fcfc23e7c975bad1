"""Acclaim ASF (skeleton) and AMC (motion) files, HDM05 and CMU dialect.

Conventions (verified against the HDM05 C3D markers of the same take, see
``../shared/data/README.md`` §1–2 and ``tests/io/test_asf_amc.py``):

* ``:units length L`` — one file unit is ``(1/L) × 2.54 cm`` (CMU/HDM05: L = 0.45 →
  56.444 mm). ``angle deg|rad`` applies to ``axis``, ``limits`` and the AMC values
  (``:DEGREES``/``:RADIANS`` in the AMC header override it). AMC angles are not wrapped.
* Rotation order strings apply the *first letter first*: ``axis … XYZ`` is
  C = Rz·Ry·Rx and ``dof rx ry rz`` is M = Rz(rz)·Ry(ry)·Rx(rx). A bone's world rotation is
  parent · C · M · C⁻¹. In the thesis's form this is three revolving joints about the axes
  C·ez, C·ey, C·ex with no rest rotation, so bone frames are aligned with the world at rest.
* Translations (the root's TX TY TZ) come first in the product, in world-aligned axes.
* The child of a bone starts at the bone's tip ``direction × length``.
* The files are y-up; inside motionfusion the world is z-up. The reader maps
  ``(x, y, z)_ASF → (z, x, y)`` — the cyclic permutation verified against C3D — and converts
  lengths to metres. The writer undoes both.

We parse these files ourselves: the format is a few lines of text, existing Python readers
(e.g. ``acclaim``-style snippets) do not validate DOF counts or keep line numbers for errors,
and we need the exact chain structure above.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..motion import Motion
from ..skeleton import ROT, TRANS, Skeleton
from ..errors import FormatError, ParameterError, check_positive
from ._text import read_text, reject_implausible, stem

#: world_motionfusion ← world_ASF: (x, y, z) → (z, x, y)
Q_ASF_TO_WORLD = rot.from_matrix(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
INCH = 0.0254
_AXIS = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def _order_quat(angles_deg_or_rad, order: str, to_rad: float) -> np.ndarray:
    """C for an ``axis`` line: first letter applied first → C = R_last ∘ … ∘ R_first."""
    q = rot.identity()
    for a, L in zip(angles_deg_or_rad, order.lower()):
        q = rot.multiply(rot.from_axis_angle(_AXIS[L], a * to_rad), q)
    return q


def read_asf(path) -> Skeleton:
    """Read an ASF skeleton into a :class:`Skeleton` in the z-up, metre world frame.

    ``skeleton.meta['asf']`` keeps what the writer needs to reproduce the file
    (units, per-bone ``axis`` angles and order, DOF names, limits).
    """
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    units = {"mass": 1.0, "length": 1.0, "angle": "deg"}
    root = {"order": ["tx", "ty", "tz", "rx", "ry", "rz"], "axis": "XYZ", "position": [0.0] * 3,
            "orientation": [0.0] * 3}
    bones: dict[str, dict] = {}
    hierarchy: list[tuple[str, list[str], int]] = []
    section = None
    cur = None
    name = None
    for ln, raw in enumerate(lines, 1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        if s.startswith(":"):
            parts = s.split()
            section = parts[0][1:].lower()
            if section == "name" and len(parts) > 1:
                name = parts[1]
            continue
        tok = s.split()
        key = tok[0].lower()
        try:
            if section == "units":
                units[key] = tok[1] if key == "angle" else float(tok[1])
            elif section == "root":
                if key == "order":
                    root["order"] = [t.lower() for t in tok[1:]]
                elif key == "axis":
                    root["axis"] = tok[1].upper()
                elif key in ("position", "orientation"):
                    root[key] = [float(t) for t in tok[1:4]]
                    if len(root[key]) != 3:
                        raise ValueError
            elif section == "bonedata":
                if key == "begin":
                    cur = {"line": ln, "dof": [], "limits": [], "axis": [0.0, 0.0, 0.0], "axis_order": "XYZ",
                           "direction": None, "length": None}
                elif key == "end":
                    if cur is None or "name" not in cur:
                        raise FormatError(path, "bone block without a name", ln)
                    for req in ("direction", "length"):
                        if cur[req] is None:
                            raise FormatError(path, f"bone {cur['name']!r} has no {req}", cur["line"])
                    bones[cur["name"]] = cur
                    cur = None
                elif cur is None:
                    raise FormatError(path, f"{tok[0]!r} outside a begin/end bone block", ln)
                elif key == "name":
                    cur["name"] = tok[1]
                elif key == "id":
                    cur["id"] = tok[1]
                elif key == "direction":
                    cur["direction"] = [float(t) for t in tok[1:4]]
                    if len(cur["direction"]) != 3:
                        raise ValueError
                elif key == "length":
                    cur["length"] = float(tok[1])
                elif key == "axis":
                    cur["axis"] = [float(t) for t in tok[1:4]]
                    cur["axis_order"] = tok[4].upper() if len(tok) > 4 else "XYZ"
                elif key == "dof":
                    cur["dof"] = [t.lower() for t in tok[1:]]
                    bad = [t for t in cur["dof"] if t not in ("rx", "ry", "rz", "tx", "ty", "tz", "l")]
                    if bad:
                        raise FormatError(path, f"unknown dof {bad[0]!r} (expected rx ry rz tx ty tz)", ln)
                    cur["dof"] = [t for t in cur["dof"] if t != "l"]
                elif key == "limits" or (cur.get("dof") and s.startswith("(")):
                    cur["limits"].append(s[len("limits"):].strip() if key == "limits" else s)
                elif s.startswith("("):
                    cur["limits"].append(s)
            elif section == "hierarchy":
                if key in ("begin", "end"):
                    continue
                hierarchy.append((tok[0], tok[1:], ln))
        except (ValueError, IndexError):
            raise FormatError(path, f"cannot parse {section or 'header'} line {s!r}", ln) from None
    if not bones and not hierarchy:
        raise FormatError(path, "no :bonedata or :hierarchy section — not an ASF file")
    to_rad = np.pi / 180.0 if str(units.get("angle", "deg")).lower().startswith("deg") else 1.0
    L = float(units.get("length", 1.0))
    if not L > 0:
        raise FormatError(path, f":units length must be positive, got {L}")
    unit_m = INCH / L

    children: dict[str, list[str]] = {}
    for parent, kids, ln in hierarchy:
        if parent != "root" and parent not in bones:
            raise FormatError(path, f"hierarchy names unknown bone {parent!r}", ln)
        for k in kids:
            if k not in bones:
                raise FormatError(path, f"hierarchy names unknown bone {k!r}", ln)
        children.setdefault(parent, []).extend(kids)
    order = ["root"]
    i = 0
    while i < len(order):
        order.extend(children.get(order[i], []))
        i += 1
    unreached = sorted(set(bones) - set(order))
    if unreached:
        raise FormatError(path, f"bones not connected to root in :hierarchy: {', '.join(unreached)}")
    parent_of = {k: p for p, ks in children.items() for k in ks}

    names, parents, offsets, tips = [], [], [], []
    dof_bone, dof_kind, dof_axis, dof_channel, dof_label, channel_names = [], [], [], [], [], []
    meta_bones = {}
    for b, bn in enumerate(order):
        if bn == "root":
            C = _order_quat(root["orientation"], root["axis"], to_rad)
            dofs = root["order"]
            tip = np.zeros(3)
            off = np.asarray(root["position"])
            pidx = -1
        else:
            info = bones[bn]
            C = _order_quat(info["axis"], info["axis_order"], to_rad)
            dofs = info["dof"]
            d = np.asarray(info["direction"], dtype=float)
            n = np.linalg.norm(d)
            tip = d / n * info["length"] if n > 0 else np.zeros(3)
            pn = parent_of[bn]
            pidx = order.index(pn)
            off = tips[pidx] if pn != "root" else np.zeros(3)
            meta_bones[bn] = {"axis": info["axis"], "axis_order": info["axis_order"], "limits": info["limits"],
                              "id": info.get("id")}
        names.append(bn)
        parents.append(pidx)
        offsets.append(np.asarray(off, dtype=float))
        tips.append(tip)
        # channel order = file order; product order = translations first, then rotations reversed
        first = len(channel_names)
        for d in dofs:
            channel_names.append(f"{bn}.{d}")
        trans = [(i, d) for i, d in enumerate(dofs) if d.startswith("t")]
        rots = [(i, d) for i, d in enumerate(dofs) if d.startswith("r")][::-1]
        for i, d in trans + rots:
            dof_bone.append(b)
            dof_kind.append(TRANS if d.startswith("t") else ROT)
            dof_axis.append(rot.rotate(C, _AXIS[d[1]]))
            dof_channel.append(first + i)
            dof_label.append(d)
    skel = Skeleton(
        names=names, parents=parents, offsets=np.array(offsets), rest_rotations=rot.identity(len(names)),
        tips=np.array(tips), dof_bone=dof_bone, dof_kind=dof_kind, dof_axis=np.array(dof_axis).reshape(-1, 3),
        dof_channel=dof_channel, dof_label=dof_label, channel_names=channel_names,
        meta={"format": "asf", "source": str(path), "name": name,
              "asf": {"units": dict(units), "unit_m": unit_m, "to_rad": to_rad, "root": root, "bones": meta_bones}},
    )
    return skel.transformed(Q_ASF_TO_WORLD, unit_m)


_INT_RE = re.compile(r"^\d+$")


def read_amc(path, skeleton: Skeleton | str | os.PathLike, rate: float = 120.0) -> Motion:
    """Read an AMC file against its ASF skeleton (a :class:`Skeleton` from :func:`read_asf`, or a path).

    Channels come out in SI: radians, and metres for translations. Every frame must list every
    bone that has DOFs, each with exactly its DOF count of numbers, frames must be numbered
    consecutively (a repeated, skipped or decreasing number is an error), and values must be
    finite and physically possible (|translation| ≤ 1e4 m, |angle| ≤ 1e6°); anything else raises
    :class:`FormatError` with the line number.
    """
    rate = check_positive("rate (frame rate of the AMC file in Hz, --rate)", rate)
    if not isinstance(skeleton, Skeleton):
        skeleton = read_asf(skeleton)
    meta = skeleton.meta.get("asf")
    if meta is None:
        raise ParameterError("read_amc needs an ASF-derived skeleton (from read_asf)")
    path = Path(path)
    text = read_text(path)
    to_rad = meta["to_rad"]
    bone_ch: dict[str, tuple[int, int]] = {}
    for c, cn in enumerate(skeleton.channel_names):
        bn = cn.rsplit(".", 1)[0]
        s, e = bone_ch.get(bn, (c, c))
        bone_ch[bn] = (min(s, c), c + 1)
    n_bones_dof = len(bone_ch)
    C = skeleton.n_channels
    lines = text.splitlines()
    values: list[str] = []
    frame_nums: list[int] = []
    frame_line: list[int] = []
    seen: set[str] = set()
    header = True
    for ln, raw in enumerate(lines, 1):
        s = raw.strip()
        if not s or s[0] == "#":
            continue
        if s[0] == ":":
            low = s.lower()
            if low.startswith(":degrees"):
                to_rad = np.pi / 180.0
            elif low.startswith(":radians"):
                to_rad = 1.0
            continue
        if _INT_RE.match(s):
            if not header and len(seen) != n_bones_dof:
                _missing(path, skeleton, bone_ch, seen, frame_nums[-1], frame_line[-1])
            header = False
            k = int(s)
            if frame_nums and k != frame_nums[-1] + 1:
                what = ("repeats a frame number (duplicate frame)" if k in frame_nums else
                        "goes back" if k < frame_nums[-1] else f"skips {k - frame_nums[-1] - 1} frame(s)")
                raise FormatError(path, f"frame number {k} after frame {frame_nums[-1]} (line {frame_line[-1]}) "
                                        f"{what}; AMC frames must be numbered consecutively", ln)
            frame_nums.append(k)
            frame_line.append(ln)
            seen = set()
            continue
        if header:
            raise FormatError(path, f"expected a frame number before bone data, got {s[:40]!r}", ln)
        tok = s.split()
        bn = tok[0]
        rng = bone_ch.get(bn)
        if rng is None:
            raise FormatError(path, f"bone {bn!r} has no DOFs in the skeleton {skeleton.meta.get('source')}", ln)
        if bn in seen:
            raise FormatError(path, f"bone {bn!r} appears twice in frame {frame_nums[-1]}", ln)
        n = rng[1] - rng[0]
        if len(tok) - 1 != n:
            raise FormatError(path, f"bone {bn!r} has {len(tok) - 1} values, expected {n} (its DOFs in the ASF)", ln)
        seen.add(bn)
        values.extend(tok[1:])
    if header:
        raise FormatError(path, "no frames found (not an AMC file?)")
    if len(seen) != n_bones_dof:
        _missing(path, skeleton, bone_ch, seen, frame_nums[-1], frame_line[-1], truncated=True)
    N = len(frame_nums)
    try:
        arr = np.array(values, dtype=float)
    except ValueError:
        _find_bad_token(path, lines)
        raise
    # every frame holds the same bones; the order inside a frame may vary, so map per frame
    order = _frame_orders(lines, frame_line, bone_ch)
    data = np.empty((N, C))
    pos = 0
    for f in range(N):
        for bn in order[f]:
            s, e = bone_ch[bn]
            data[f, s:e] = arr[pos:pos + e - s]
            pos += e - s
    if not np.all(np.isfinite(data)):
        f, c = np.argwhere(~np.isfinite(data))[0]
        raise FormatError(path, f"non-finite value in frame {frame_nums[f]}, channel {skeleton.channel_names[c]}",
                          frame_line[f])
    is_t = np.array([cn.rsplit(".", 1)[1].startswith("t") for cn in skeleton.channel_names])
    scale = np.where(is_t, meta["unit_m"], to_rad)
    reject_implausible(path, data, scale, is_t, lambda c: skeleton.channel_names[c],
                       lambda f, c: _bone_line(lines, frame_line, f, skeleton.channel_names[c].rsplit(".", 1)[0]))
    data *= scale
    return Motion(skeleton, data, rate=rate, name=stem(path), meta={"source": str(path), "format": "amc",
                                                                 "first_frame": frame_nums[0]})


def amc_header_asf(path) -> str | None:
    """The skeleton an AMC file names in its ``#!OML:ASF <path>`` header line (the file name
    only, e.g. ``'Bastian.ASF'``), or None."""
    import gzip

    p = Path(path)
    try:
        opener = gzip.open if p.suffix.lower() == ".gz" else open
        with opener(p, "rt", errors="replace") as fh:
            for _ in range(20):
                line = fh.readline()
                if not line or (line.strip() and not line.lstrip().startswith(("#", ":"))):
                    break
                if line.upper().startswith("#!OML:ASF"):
                    name = line.split(None, 1)[1].strip() if len(line.split(None, 1)) > 1 else ""
                    return re.split(r"[\\/]", name)[-1] or None
    except (OSError, EOFError):
        return None
    return None


def _bone_line(lines, frame_line, f, bone) -> int:
    """File line (1-based) of ``bone``'s values in frame index ``f``."""
    end = frame_line[f + 1] - 1 if f + 1 < len(frame_line) else len(lines)
    for ln in range(frame_line[f], end):
        tok = lines[ln].split(None, 1)
        if tok and tok[0] == bone:
            return ln + 1
    return frame_line[f]


def _frame_orders(lines, frame_line, bone_ch):
    orders = []
    prev = None
    for i, fl in enumerate(frame_line):
        end = frame_line[i + 1] - 1 if i + 1 < len(frame_line) else len(lines)
        o = tuple(ln.split(None, 1)[0] for ln in lines[fl:end] if ln.strip() and not ln.lstrip().startswith("#"))
        if o == prev:
            o = prev
        orders.append(o)
        prev = o
    return orders


def _missing(path, skeleton, bone_ch, seen, frame, line, truncated=False):
    miss = [b for b in bone_ch if b not in seen]
    what = "file ends inside frame" if truncated else "frame"
    raise FormatError(path, f"{what} {frame} lists {len(seen)} of {len(bone_ch)} bones; missing: {', '.join(miss)}"
                      + (" (truncated file?)" if truncated else ""), line)


def _find_bad_token(path, lines):
    for ln, raw in enumerate(lines, 1):
        tok = raw.split()
        if not tok or raw.lstrip()[:1] in "#:" or _INT_RE.match(raw.strip()):
            continue
        for t in tok[1:]:
            try:
                float(t)
            except ValueError:
                raise FormatError(path, f"non-numeric value {t!r} for bone {tok[0]!r}", ln) from None


def read_asf_amc(asf_path, amc_path, rate: float = 120.0) -> Motion:
    """Convenience: read the skeleton and the motion."""
    return read_amc(amc_path, read_asf(asf_path), rate=rate)


# ---------------------------------------------------------------------- writing
def _fmt(x: float) -> str:
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def write_asf(path, skeleton: Skeleton, force: bool = False) -> None:
    """Write an ASF file for an ASF-derived skeleton (from :func:`read_asf`)."""
    meta = skeleton.meta.get("asf")
    if meta is None:
        raise ParameterError("write_asf: skeleton does not come from an ASF file; convert by retargeting to one")
    inv = skeleton.transformed(rot.conjugate(Q_ASF_TO_WORLD), 1.0 / meta["unit_m"])
    u = meta["units"]
    root = meta["root"]
    out = ["# AST/ASF file written by motionfusion", ":version 1.10", f":name {skeleton.meta.get('name') or 'VICON'}",
           ":units", f"  mass {u.get('mass', 1.0)}", f"  length {u.get('length', 1.0)}",
           f"  angle {u.get('angle', 'deg')}", ":documentation", "  written by motionfusion", ":root",
           "   order " + " ".join(t.upper() for t in root["order"]), f"   axis {root['axis']}",
           "   position " + " ".join(_fmt(v) for v in root["position"]),
           "   orientation " + " ".join(_fmt(v) for v in root["orientation"]), ":bonedata"]
    for b in range(1, skeleton.n_bones):
        bn = skeleton.names[b]
        bm = meta["bones"].get(bn, {"axis": [0, 0, 0], "axis_order": "XYZ", "limits": [], "id": None})
        tip = inv.tips[b]
        length = np.linalg.norm(tip)
        d = tip / length if length > 0 else np.array([0.0, 0.0, 0.0])
        dofs = [c.rsplit(".", 1)[1] for c in skeleton.channel_names if c.rsplit(".", 1)[0] == bn]
        out += ["  begin", f"     id {bm.get('id') or b}", f"     name {bn}",
                "     direction " + " ".join(f"{v:.6f}" for v in d), f"     length {length:.6f}",
                "     axis " + " ".join(_fmt(v) for v in bm["axis"]) + f"  {bm['axis_order']}"]
        if dofs:
            out.append("    dof " + " ".join(dofs))
            lim = bm["limits"] or ["(-inf inf)"] * len(dofs)
            out.append("    limits " + lim[0])
            out += ["           " + x for x in lim[1:]]
        out.append("  end")
    out.append(":hierarchy")
    out.append("  begin")
    for b in range(skeleton.n_bones):
        kids = skeleton.children(b)
        if kids:
            out.append("    " + " ".join([skeleton.names[b]] + [skeleton.names[k] for k in kids]))
    out.append("  end")
    _atomic_write_text(path, "\n".join(out) + "\n", force=force)


def write_amc(path, motion: Motion, force: bool = False) -> None:
    """Write a motion on an ASF-derived skeleton as AMC (degrees, ASF length units)."""
    skel = motion.skeleton
    meta = skel.meta.get("asf")
    if meta is None:
        raise ParameterError("write_amc: the motion's skeleton is not from an ASF file; retarget it first "
                         "(Motion.retarget(read_asf(...)))")
    to_deg = 1.0 / meta["to_rad"]
    is_t = np.array([cn.rsplit(".", 1)[1].startswith("t") for cn in skel.channel_names])
    data = motion.channels.copy()
    data[:, is_t] /= meta["unit_m"]
    data[:, ~is_t] *= to_deg
    groups: list[tuple[str, list[int]]] = []
    for c, cn in enumerate(skel.channel_names):
        bn = cn.rsplit(".", 1)[0]
        if groups and groups[-1][0] == bn:
            groups[-1][1].append(c)
        else:
            groups.append((bn, [c]))
    out = ["#!OML:ASF " + str(skel.meta.get("source", "")), ":FULLY-SPECIFIED",
           ":DEGREES" if meta["to_rad"] != 1.0 else ":RADIANS"]
    for f in range(motion.n_frames):
        out.append(str(f + 1))
        row = data[f]
        for bn, cs in groups:
            out.append(bn + " " + " ".join(_fmt(row[c]) for c in cs))
    _atomic_write_text(path, "\n".join(out) + "\n", force=force)


def _atomic_write_text(path, text: str, force: bool = False) -> None:
    from .atomic import atomic_path

    with atomic_path(path, force=force) as tmp:
        Path(tmp).write_text(text)
