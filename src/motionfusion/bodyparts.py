"""Semantic body parts of a skeleton, whatever its bone names.

Skeletons from different sources name the same bone differently (``lhumerus``, ``LeftArm``,
``mixamorig:LeftArm``, ``UpperArm_L``, ``upper_arm.L``, ``Bip01 L UpperArm``, ``L_Shoulder``).
Sensor presets, retargeting and reconstruction need the *part*: this module maps a skeleton's
bones to the parts of :data:`PARTS` once, by rules on the names and on the tree, and a user's
JSON file overrides what the rules get wrong (``--bone-map MAP.json``).

Parts
-----
``pelvis``, ``lower_back``, ``mid_back``, ``upper_back``, ``neck``, ``upper_neck``, ``head``,
and per side (``_l``/``_r``) ``clavicle``, ``upper_arm``, ``forearm``, ``hand``, ``thigh``,
``shank``, ``foot``, ``toes``. A bone is the segment its joint rotates (BVH/ASF semantics: the
bone ``LeftForeArm`` starts at the elbow). Aliases accepted where a part is asked for:
``trunk`` (the uppermost back bone: ``upper_back``, else ``mid_back``, else ``lower_back``),
``hip`` (``pelvis``).

Name rules
----------
A name is normalized before it is looked up:

1. A namespace up to the last ``:`` is dropped (``mixamorig:Hips``, ``Daniel:LFHD``), and so are
   the tokens ``mixamorig``, ``Bip01``/``Bip001``, ``joint``, ``def``, ``mch`` (Blender/Max rigs).
2. The name is split into lower-case tokens at ``_ . - :``, spaces, digits→letters changes and
   camelCase (``LeftForeArm`` → left fore arm, ``UpperArm_L`` → upper arm l).
3. The side is the token ``l``/``left`` or ``r``/``right`` (prefix or suffix: ``L_Hip``,
   ``Hand_L``, ``upper_arm.L``, ``LeftLeg``, ``Bip01 L Calf``), or the ASF glued prefix
   ``l``/``r`` in front of a known word (``lfemur``, ``rradius``, ``lhipjoint``).
4. The remaining tokens are joined (``fore arm`` → ``forearm``) and looked up:

=================  =============================================================  ================
part               segment names (ASF, Mixamo, CMU, Bandai, Blender, Biped)       joint names*
=================  =============================================================  ================
pelvis             pelvis, hips, hip (unsided), root, spinebase                   —
clavicle           clavicle, collar, shoulder                                     clavicle, collar
upper_arm          humerus, upperarm, uparm, arm                                  shoulder
forearm            radius, forearm, lowerarm, lowarm                              elbow
hand               hand, palm                                                     wrist
thigh              femur, upleg, upperleg, thigh                                  hip (sided)
shank              tibia, leg, lowerleg, lowleg, shin, calf                       knee
foot               foot                                                           ankle
toes               toes, toebase, toe, toe0, ball                                 foot
head               head                                                           head
=================  =============================================================  ================

\\* *Joint-named* skeletons (Kinect ``ElbowLeft``, SMPL ``L_Elbow``, old BVH ``LeftKnee``) name
a bone after its proximal joint; a limb is read that way when a sided ``elbow`` (arms) or
``knee`` (legs) exists and no segment name of the forearm (shank) does.

Trunk and neck come from the tree: the bones on the path from the pelvis bone to the head bone,
in order, are split into back bones and neck bones (names containing ``neck``; without any, the
last one before the head). The back bones are ``lower_back`` (first), ``upper_back`` (last, if
there are two or more) and ``mid_back`` (the middle one, if three or more): ASF ``lowerback,
upperback, thorax``, Mixamo ``Spine, Spine1, Spine2``, CMU-BVH ``LowerBack, Spine, Spine1`` all
give the same parts; Bandai ``Spine, Chest`` has no ``mid_back``. A single back bone
(Biovision ``Chest``) is ``upper_back``. The first neck bone is ``neck``, a second one
``upper_neck``.

A bone maps to one part at most and a part to one bone (the first bone in skeleton order that
the rules give; ``pelvis`` prefers ``pelvis``/``hips`` over ``root``, so Bandai's ``joint_Root``
above ``Hips`` stays unmapped).

Reference pose
--------------
Rules that speak of "up" or "forward" at rest (sensor axes, retargeting) need a rest pose that
is a standing human. Some rigs rest in a pose that is not one: Bandai Namco's BVH files put every
bone along its parent's x axis (the figure lies along a line; the joint orientations are in the
channels). :func:`reference_pose` then picks the most upright frame of the motion (head above
pelvis above feet); the BVH reader stores it as ``skeleton.meta["reference_pose"]``, and the
sensor layouts and :meth:`Motion.retarget` use it in place of the all-zero pose.

Override file
-------------
``{"forearm_l": "L_lowarm", "mid_back": null}``: part → bone name (``null`` removes the part).
The inverse form ``{"L_lowarm": "forearm_l"}`` (bone → part) is accepted too; keys are told apart
by whether they are part names.
"""
from __future__ import annotations

import functools
import json
import re
from pathlib import Path

from .errors import FormatError, ParameterError, UnknownNameError

__all__ = ["PARTS", "PART_ALIASES", "ASF_PARTS", "normalize_name", "part_of_name", "map_parts", "bone_for", "load_bone_map",
           "skeleton_parts", "uprightness", "reference_pose"]

_SIDED = ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shank", "foot", "toes")
#: every part name, trunk first, then left/right limbs
PARTS = ("pelvis", "lower_back", "mid_back", "upper_back", "neck", "upper_neck", "head") + tuple(
    f"{p}_{s}" for p in _SIDED for s in "lr")
#: names accepted for a part where one is asked for → parts tried in order
PART_ALIASES = {"trunk": ("upper_back", "mid_back", "lower_back"), "hip": ("pelvis",)}

#: HDM05/CMU ASF bone → parts that stand in for it on another skeleton, best first (a skeleton
#: without ``upperback`` lends its lower back; one without a wrist-twist bone its forearm)
ASF_PARTS = {
    "root": ("pelvis",), "lowerback": ("lower_back",), "upperback": ("mid_back", "lower_back"),
    "thorax": ("upper_back", "mid_back"), "lowerneck": ("neck",), "upperneck": ("upper_neck", "neck"),
    "head": ("head",),
    **{f"{s}{k}": tuple(f"{p}_{s}" for p in v) for s in "lr" for k, v in {
        "hipjoint": ("pelvis",), "femur": ("thigh",), "tibia": ("shank",), "foot": ("foot",), "toes": ("toes",),
        "clavicle": ("clavicle",), "humerus": ("upper_arm",), "radius": ("forearm",), "wrist": ("forearm",),
        "hand": ("hand",), "fingers": ("hand",), "thumb": ("hand",)}.items()},
}
ASF_PARTS.update({f"{s}hipjoint": ("pelvis",) for s in "lr"})

_SEGMENT = {
    "clavicle": "clavicle", "collar": "clavicle", "shoulder": "clavicle",
    "humerus": "upper_arm", "upperarm": "upper_arm", "uparm": "upper_arm", "arm": "upper_arm",
    "radius": "forearm", "forearm": "forearm", "lowerarm": "forearm", "lowarm": "forearm",
    "hand": "hand", "palm": "hand",
    "femur": "thigh", "upleg": "thigh", "upperleg": "thigh", "thigh": "thigh",
    "tibia": "shank", "leg": "shank", "lowerleg": "shank", "lowleg": "shank", "shin": "shank", "calf": "shank",
    "foot": "foot",
    "toes": "toes", "toebase": "toes", "toe": "toes", "toe0": "toes", "ball": "toes",
}
_JOINT = {"clavicle": "clavicle", "collar": "clavicle", "shoulder": "upper_arm", "elbow": "forearm",
          "wrist": "hand", "hip": "thigh", "knee": "shank", "ankle": "foot", "foot": "toes"}
_ARM = ("clavicle", "upper_arm", "forearm", "hand")
_UNSIDED = {"pelvis": "pelvis", "hips": "pelvis", "hip": "pelvis", "root": "pelvis", "spinebase": "pelvis",
            "head": "head"}
_PELVIS_RANK = {"pelvis": 0, "hips": 0, "hip": 1, "spinebase": 1, "root": 2}
_DROP = {"mixamorig", "bip1", "joint", "def", "mch", "org", "b", "jnt", "bone"}
# words an ASF glues its side letter to
_ASF_WORDS = {"femur", "tibia", "foot", "toes", "humerus", "radius", "wrist", "hand", "fingers", "thumb",
              "clavicle", "hipjoint", "shoulder", "elbow", "knee", "ankle", "hip", "collar", "upperarm", "forearm",
              "thigh", "shin", "calf", "toe"}


def _tokens(name: str) -> list[str]:
    s = str(name).rsplit(":", 1)[-1]
    s = re.sub(r"([a-z])([A-Z])", r"\1 \2", s)  # camelCase
    s = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", s)  # LThumb → L Thumb
    s = re.sub(r"([A-Za-z])(\d)", r"\1 \2", s)
    toks = [t for t in re.split(r"[\s_.\-:]+", s.lower()) if t]
    out = []
    for t in toks:
        if t.isdigit() and out:  # Spine1, toe0, spine.001: keep the number on its word
            out[-1] = out[-1] + str(int(t))
        else:
            out.append(t)
    return [t for t in out if t not in _DROP]


@functools.lru_cache(maxsize=4096)  # a pure function of the name; layouts ask for every bone each time
def normalize_name(name: str) -> tuple[str | None, str]:
    """``(side, key)`` of a bone name: side ``"l"``/``"r"``/``None``, key the joined words.

    Examples
    --------
    >>> normalize_name("mixamorig:LeftForeArm")
    ('l', 'forearm')
    >>> normalize_name("UpperArm_L"), normalize_name("lfemur"), normalize_name("Bip01 R Calf")
    (('l', 'upperarm'), ('l', 'femur'), ('r', 'calf'))
    """
    toks = _tokens(name)
    side = None
    rest = []
    for i, t in enumerate(toks):
        if side is None and t in ("l", "left", "r", "right") and (len(toks) > 1):
            side = t[0]
        else:
            rest.append(t)
    key = "".join(rest)
    if side is None and len(key) > 1 and key[0] in "lr" and key[1:] in _ASF_WORDS:
        side, key = key[0], key[1:]
    return side, key


def part_of_name(name: str, *, joint_named: bool = False) -> str | None:
    """The part a bone name means by itself (no tree: trunk parts other than pelvis/head are
    left to :func:`map_parts`); ``joint_named`` reads limbs as joint names (see the table).

    Examples
    --------
    >>> [part_of_name(n) for n in ("lhumerus", "mixamorig:LeftArm", "LowerLeg_L", "thorax")]
    ['upper_arm_l', 'upper_arm_l', 'shank_l', None]
    >>> part_of_name("L_Elbow", joint_named=True)
    'forearm_l'
    """
    side, key = normalize_name(name)
    if side is None:
        return _UNSIDED.get(key)
    part = (_JOINT if joint_named else _SEGMENT).get(key)
    return f"{part}_{side}" if part else None


def _joint_named(keys, limb: str) -> bool:
    seg = {"arm": ("radius", "forearm", "lowerarm", "lowarm"),
           "leg": ("tibia", "leg", "lowerleg", "lowleg", "shin", "calf")}[limb]
    marker = {"arm": "elbow", "leg": "knee"}[limb]
    return any(s is not None and k == marker for s, k in keys) and not any(s is not None and k in seg
                                                                          for s, k in keys)


def map_parts(names, parents=None, *, override=None) -> dict[str, str]:
    """Part → bone name for a skeleton (see the module rules); ``parents`` (B,) enables the
    trunk/neck parts; ``override`` is a dict as in the override file.

    Examples
    --------
    >>> names = ["Hips", "Spine", "Chest", "Neck", "Head", "UpperLeg_L"]
    >>> m = map_parts(names, [-1, 0, 1, 2, 3, 0])
    >>> m["pelvis"], m["lower_back"], m["upper_back"], m["neck"], m["thigh_l"], "mid_back" in m
    ('Hips', 'Spine', 'Chest', 'Neck', 'UpperLeg_L', False)
    """
    names = [str(n) for n in names]
    keys = [normalize_name(n) for n in names]
    jn = {"arm": _joint_named(keys, "arm"), "leg": _joint_named(keys, "leg")}
    out: dict[str, str] = {}
    pelvis_rank = 99
    for n, (side, key) in zip(names, keys):
        if side is None:
            p = _UNSIDED.get(key)
            if p == "pelvis":
                r = _PELVIS_RANK.get(key, 3)
                if r < pelvis_rank:
                    out["pelvis"], pelvis_rank = n, r
            elif p and p not in out:
                out[p] = n
            continue
        base = _SEGMENT.get(key)
        limb = "arm" if base in _ARM else "leg"
        if jn["arm"] or jn["leg"]:
            jbase = _JOINT.get(key)
            jlimb = "arm" if jbase in _ARM else "leg"
            if jbase and jn[jlimb]:
                base, limb = jbase, jlimb
            elif base and jn[limb]:
                base = None  # a segment word of a joint-named limb (e.g. SMPL L_Hand = fingers)
        if base:
            part = f"{base}_{side}"
            out.setdefault(part, n)
    if parents is not None and "pelvis" in out and "head" in out:
        parents = [int(p) for p in parents]
        path = []
        b = names.index(out["head"])
        pel = names.index(out["pelvis"])
        while b >= 0 and b != pel:
            b = parents[b]
            if b >= 0 and b != pel:
                path.append(b)
        if b == pel:
            path.reverse()  # pelvis → head, both excluded
            taken = set(out.values())
            path = [i for i in path if names[i] not in taken]
            neck = [i for i in path if "neck" in keys[i][1]]
            if not neck and len(path) >= 2:
                neck = [path[-1]]
            back = [i for i in path if i not in neck]
            if back:
                if len(back) == 1:
                    out["upper_back"] = names[back[0]]
                else:
                    out["lower_back"] = names[back[0]]
                    out["upper_back"] = names[back[-1]]
                    if len(back) >= 3:
                        out["mid_back"] = names[back[len(back) // 2]]
            if neck:
                out["neck"] = names[neck[0]]
                if len(neck) >= 2:
                    out["upper_neck"] = names[neck[1]]
    if override:
        for part, bone in _override_pairs(override, names).items():
            if bone is None:
                out.pop(part, None)
            else:
                for p in [p for p, b in out.items() if b == bone]:
                    del out[p]  # a bone serves one part
                out[part] = bone
    return out


def _override_pairs(override: dict, names) -> dict:
    if not isinstance(override, dict):
        raise ParameterError(f"bone map must be a JSON object {{part: bone}}, got {type(override).__name__}")
    parts = set(PARTS)
    if override and all(k in parts for k in override):
        pairs = dict(override)
    elif override and all(v in parts for v in override.values()):
        pairs = {v: k for k, v in override.items()}
    else:
        bad = [k for k in override if k not in parts]
        raise ParameterError(f"bone map: {', '.join(map(repr, bad[:5]))} are not part names "
                             f"(parts: {', '.join(PARTS)})")
    for part, bone in pairs.items():
        if bone is not None and bone not in names:
            raise UnknownNameError(f"bone map: {part} → {bone!r}, but the skeleton has no such bone "
                                   f"(bones: {', '.join(names)})")
    return pairs


def skeleton_parts(skeleton, *, bone_map=None) -> dict[str, str]:
    """:func:`map_parts` for a :class:`~motionfusion.skeleton.Skeleton`; ``bone_map`` (dict or JSON
    path) defaults to ``skeleton.meta["bone_map"]`` (set by the CLI's ``--bone-map``).

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_asf
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> parts = skeleton_parts(sk, bone_map={"hand_l": "lwrist"})
    >>> parts["pelvis"], parts["mid_back"], parts["hand_l"], len(parts)
    ('root', 'upperback', 'lwrist', 23)
    """
    if bone_map is None:
        bone_map = skeleton.meta.get("bone_map")
    if isinstance(bone_map, (str, Path)):
        bone_map = load_bone_map(bone_map)
    if bone_map and not (isinstance(bone_map, dict) and all(isinstance(x, str) for kv in bone_map.items() for x in kv)):
        return map_parts(skeleton.names, skeleton.parents, override=bone_map)  # its checks name the problem
    over = tuple(sorted(bone_map.items())) if bone_map else None
    return dict(_skeleton_parts(tuple(skeleton.names), tuple(int(x) for x in skeleton.parents), over))


@functools.lru_cache(maxsize=256)  # one mapping per skeleton, not one per sensor and call
def _skeleton_parts(names: tuple, parents: tuple, override: tuple | None) -> dict[str, str]:
    return map_parts(names, parents, override=dict(override) if override else None)


def bone_for(skeleton, part: str, *, bone_map=None) -> int:
    """Index of the bone playing ``part`` (a part of :data:`PARTS`, an alias, or a bone name).

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_asf
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    >>> [sk.names[bone_for(sk, p)] for p in ("pelvis", "trunk", "forearm_l", "shank_r")]
    ['root', 'thorax', 'lradius', 'rtibia']
    """
    if part in skeleton.names:
        return skeleton.index(part)
    m = skeleton_parts(skeleton, bone_map=bone_map)
    for p in PART_ALIASES.get(part, (part,)):
        if p in m:
            return skeleton.index(m[p])
    known = "" if part in PARTS or part in PART_ALIASES else f"; {part!r} is neither a bone nor a part ({', '.join(PARTS)})"
    raise UnknownNameError(f"no bone for {part!r} in skeleton{known} (parts found: "
                           f"{', '.join(f'{k}={v}' for k, v in m.items()) or 'none'}; bones: "
                           f"{', '.join(skeleton.names)}); name it in a --bone-map JSON file {{\"{part}\": \"BONE\"}}")


def load_bone_map(path) -> dict:
    """Read a bone-map JSON file (see the module docstring)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise FormatError(path, "no such file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FormatError(path, f"not JSON ({e})") from None
    if not isinstance(doc, dict) or not all(isinstance(k, str) and (v is None or isinstance(v, str))
                                            for k, v in doc.items()):
        raise FormatError(path, 'expected a JSON object {"part": "bone", …} (e.g. {"forearm_l": "L_lowarm"})')
    try:
        _override_pairs(doc, [v for v in doc.values() if v] + list(doc))  # names are checked later
    except ParameterError as e:
        raise FormatError(path, str(e)) from None
    return doc


def uprightness(skeleton, channels, *, parts=None):
    """How upright each pose is, (N,): the smaller of cos(pelvis→head, +z) and cos(feet→pelvis,
    +z) (1 standing, ≤ 0 lying or upside down); NaN where the parts are missing or the pose is NaN."""
    import numpy as np

    parts = parts if parts is not None else skeleton_parts(skeleton)
    ch = np.atleast_2d(channels)
    need = ("pelvis", "head", "foot_l", "foot_r")
    if not all(p in parts for p in need):
        return np.full(ch.shape[0], np.nan)
    _, P = skeleton.forward_kinematics(ch)
    pel, head, fl, fr = (P[:, skeleton.index(parts[p])] for p in need)

    def up(v):
        return v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-12)

    return np.minimum(up(head - pel), up(pel - 0.5 * (fl + fr)))


def reference_pose(skeleton, channels=None, *, threshold: float = 0.9):
    """Channels (C,) of a standing pose for rules that need one: ``None`` when the all-zero rest
    pose is upright already (:func:`uprightness` ≥ ``threshold``) or cannot be judged, else the
    most upright frame of ``channels`` (N, C) (``None`` if no frame reaches ``threshold``).

    Examples
    --------
    >>> from motionfusion.datasets import bundled
    >>> from motionfusion.io.asf_amc import read_asf
    >>> sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))  # an ASF rests in a standing T-pose
    >>> float(uprightness(sk, sk.zero_pose())[0]) > 0.99, reference_pose(sk, sk.zero_pose(3)) is None
    (True, True)
    """
    import numpy as np

    parts = skeleton_parts(skeleton)
    rest = uprightness(skeleton, skeleton.zero_pose(), parts=parts)[0]
    if not np.isfinite(rest) or rest >= threshold or channels is None or len(channels) == 0:
        return None
    u = uprightness(skeleton, channels, parts=parts)
    if not np.any(np.isfinite(u)) or np.nanmax(u) < threshold:
        return None
    return np.asarray(channels)[int(np.nanargmax(u))].copy()
