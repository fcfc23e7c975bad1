"""Sensor layouts: where virtual IMUs sit on a skeleton (thesis §2.2.5, §3.1, §4.2, §6.2).

A layout is a list of :class:`SensorSpec` — a bone, a position in the bone's frame, and the
sensor's orientation relative to the bone (sensor → bone). Presets name body parts, which
:mod:`motionfusion.bodyparts` finds on the skeleton, so they work on ASF/AMC (HDM05, CMU) and
on BVH skeletons (``LeftForeArm``, ``mixamorig:LeftForeArm``, ``LowerArm_L`` …); a
``--bone-map`` JSON file names the bones the rules miss.

Sensor axes (``CONVENTIONS.md``): the local X axis runs along the bone, pointing away from the
body centre (distally on limbs, upwards on trunk and head). Z is the outward surface normal in
the rest pose: *up* for a bone that is horizontal at rest (forearms in the T-pose), *forward*
for a bone pointing down (legs, sensor on the front of the shin/thigh) and *backward* for a bone
pointing up (trunk and hip sensors sit on the back, as in thesis Fig. 3.1). Y = Z × X.
"Forward" is derived from the rest pose: ``left × up`` with ``left`` from the right to the left
hip. "At rest" means the all-zero pose, or ``skeleton.meta["reference_pose"]`` where a reader
found the rest not to be a standing human (Bandai Namco's BVH rig;
:func:`motionfusion.bodyparts.reference_pose`). Positions: the middle of the bone (``along = 0.5``) unless a preset says otherwise. A bone
without length (a BVH ``End Site`` at the joint, as Bandai's ``Head``) takes its X axis from the
parent bone's direction and its sensor sits at the joint.

Presets
-------
``thesis-ch3``  hip, lower arms, lower legs (5 sensors, §3.1, Fig. 3.1)
``thesis-ch4``  trunk, forearms, upper legs, lower legs (7 sensors, §4.2, Fig. 4.4)
``thesis-ch6``  trunk, forearms, lower legs, head (6 sensors, §6.2, Fig. 6.6)
``tautges2011`` accelerometers at both wrists and ankles (4 sensors, Tautges et al. 2011)
``dip6``        the 6 IMUs of DIP, TransPose and PIP: pelvis, forearms (near the wrist), lower
                legs, head

Custom layouts are JSON files::

    {"sensors": [{"name": "shin_l", "bone": "ltibia", "along": 0.5, "x": "bone"},
                 {"name": "back", "bone": "thorax", "along": 0.0, "x": "up",
                  "offset": [0.0, 0.0, 0.0]}]}

``bone`` may be a bone name or a part name of :data:`motionfusion.bodyparts.PARTS`; ``x`` is
``"bone"`` (tip direction), ``"up"`` (world up at rest) or a 3-vector in the bone frame;
``offset`` (metres, bone frame) is added to the point ``along × tip``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..bodyparts import bone_for
from ..skeleton import Skeleton
from ..errors import ParameterError, UnknownNameError

# (sensor name, part, along, x-rule)
PRESETS = {
    "thesis-ch3": [
        ("hip", "pelvis", 0.0, "up"),
        ("forearm_l", "forearm_l", 0.5, "bone"),
        ("forearm_r", "forearm_r", 0.5, "bone"),
        ("shank_l", "shank_l", 0.5, "bone"),
        ("shank_r", "shank_r", 0.5, "bone"),
    ],
    "thesis-ch4": [
        ("trunk", "trunk", 0.5, "up"),
        ("forearm_l", "forearm_l", 0.5, "bone"),
        ("forearm_r", "forearm_r", 0.5, "bone"),
        ("thigh_l", "thigh_l", 0.5, "bone"),
        ("thigh_r", "thigh_r", 0.5, "bone"),
        ("shank_l", "shank_l", 0.5, "bone"),
        ("shank_r", "shank_r", 0.5, "bone"),
    ],
    "thesis-ch6": [
        ("trunk", "trunk", 0.5, "up"),
        ("forearm_l", "forearm_l", 0.5, "bone"),
        ("forearm_r", "forearm_r", 0.5, "bone"),
        ("shank_l", "shank_l", 0.5, "bone"),
        ("shank_r", "shank_r", 0.5, "bone"),
        ("head", "head", 0.5, "bone"),
    ],
    "tautges2011": [
        ("wrist_l", "forearm_l", 1.0, "bone"),
        ("wrist_r", "forearm_r", 1.0, "bone"),
        ("ankle_l", "shank_l", 1.0, "bone"),
        ("ankle_r", "shank_r", 1.0, "bone"),
    ],
    "dip6": [
        ("pelvis", "pelvis", 0.0, "up"),
        ("forearm_l", "forearm_l", 0.8, "bone"),
        ("forearm_r", "forearm_r", 0.8, "bone"),
        ("shank_l", "shank_l", 0.5, "bone"),
        ("shank_r", "shank_r", 0.5, "bone"),
        ("head", "head", 0.5, "bone"),
    ],
}


#: sensor name → names real recordings use for the same place (e.g. the qmt full-body set)
SENSOR_ALIASES = {
    "hip": ["hip", "pelvis", "sacrum", "lower_back"],
    "trunk": ["trunk", "upper_back", "chest", "sternum", "lower_back"],
    "head": ["head"],
    "forearm_l": ["forearm_l", "forearm_left", "lower_arm_left", "left_forearm", "larm"],
    "forearm_r": ["forearm_r", "forearm_right", "lower_arm_right", "right_forearm", "rarm"],
    "thigh_l": ["thigh_l", "upper_leg_left", "left_thigh"],
    "thigh_r": ["thigh_r", "upper_leg_right", "right_thigh"],
    "shank_l": ["shank_l", "lower_leg_left", "left_shank", "lleg"],
    "shank_r": ["shank_r", "lower_leg_right", "right_shank", "rleg"],
    "wrist_l": ["wrist_l", "hand_left", "left_wrist"],
    "wrist_r": ["wrist_r", "hand_right", "right_wrist"],
    "ankle_l": ["ankle_l", "foot_left", "left_ankle"],
    "ankle_r": ["ankle_r", "foot_right", "right_ankle"],
}


def match_sensor_names(available, wanted) -> list[str]:
    """For each wanted layout sensor, the name of the available sensor at that place.

    Exact names win; otherwise :data:`SENSOR_ALIASES` is tried. ``KeyError`` names what is missing.
    """
    out = []
    for w in wanted:
        if w in available:
            out.append(w)
            continue
        hit = next((a for a in SENSOR_ALIASES.get(w, []) if a in available), None)
        if hit is None:
            raise UnknownNameError(f"no sensor for {w!r} among {', '.join(available)} (aliases tried: "
                           f"{', '.join(SENSOR_ALIASES.get(w, [w]))})")
        out.append(hit)
    return out


def select_sensors(stream, wanted):
    """The sensors of ``stream`` that stand for the layout sensors ``wanted``, renamed to them.

    Names are matched by :func:`match_sensor_names` (exact, else :data:`SENSOR_ALIASES`: a qmt
    ``forearm_left`` stands for ``forearm_l``); the file's names are kept in
    ``meta["sensor_names_in_file"]``. ``KeyError`` (:class:`UnknownNameError`) names what is missing.

    Returns
    -------
    (ImuStream, list of str)
        The selected stream and the names picked from the file.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.sensors.imu import ImuStream
    >>> s = ImuStream(names=["head", "forearm_left"], rate=100.0, acc=np.zeros((5, 2, 3)))
    >>> out, picked = select_sensors(s, ["forearm_l"])
    >>> out.names, picked
    (['forearm_l'], ['forearm_left'])
    """
    picked = match_sensor_names(stream.names, list(wanted))
    out = stream.select(picked)
    out.names = list(wanted)
    out.meta["sensor_names_in_file"] = picked
    return out, picked


#: virtual sensors from optical markers (thesis §3.4 built them from HDM05 C3D markers): sensor →
#: ≥3 marker labels of one segment of the 41-marker Vicon set used by HDM05 (and CMU). The frame
#: is defined by the order (``virtual.marker_frame``): X from the first to the second marker
#: (elbow → wrist, knee → ankle: along the bone, away from the body centre), Z normal to the
#: plane of the first three.
MARKER_PRESETS = {
    "hdm05-ch3": {
        "hip": ["LBWT", "T10", "RBWT", "LFWT", "RFWT"],
        "forearm_l": ["LELB", "LWRA", "LWRB", "LFRM"],
        "forearm_r": ["RELB", "RWRA", "RWRB", "RFRM"],
        "shank_l": ["LKNE", "LANK", "LSHN"],  # not the heel: it sits on the foot and moves with the ankle
        "shank_r": ["RKNE", "RANK", "RSHN"],
    },
    # Vicon Plug-in Gait (full body): the same segments under PiG's names (pelvis LASI/RASI/
    # LPSI/RPSI, shank LTIB), plus a trunk sensor on the thorax markers (X from T10 up to C7)
    "plug-in-gait": {
        "hip": ["LPSI", "T10", "RPSI", "LASI", "RASI"],
        "trunk": ["T10", "C7", "CLAV", "STRN"],
        "forearm_l": ["LELB", "LWRA", "LWRB", "LFRM"],
        "forearm_r": ["RELB", "RWRA", "RWRB", "RFRM"],
        "shank_l": ["LKNE", "LANK", "LTIB"],
        "shank_r": ["RKNE", "RANK", "RTIB"],
    },
}


def marker_groups(spec) -> dict:
    """Marker groups: a preset name of :data:`MARKER_PRESETS` or a JSON file ``{sensor: [labels…]}``."""
    if isinstance(spec, dict):
        return spec
    if spec in MARKER_PRESETS:
        return MARKER_PRESETS[spec]
    path = Path(spec)
    if not path.is_file():
        raise ParameterError(f"unknown marker groups {spec!r}: not a preset ({', '.join(MARKER_PRESETS)}) and no such file")
    from ..errors import FormatError

    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise FormatError(path, f"not JSON ({e})") from None
    def _ok(v):  # a label list, or {"markers": [...], "offset": [x, y, z] m, "rotation": [w, x, y, z] | rotvec}
        return (isinstance(v, list) and len(v) >= 3) or (isinstance(v, dict) and isinstance(v.get("markers"), list)
                                                          and len(v["markers"]) >= 3)

    if not isinstance(doc, dict) or not all(_ok(v) for v in doc.values()):
        raise FormatError(path, 'expected {"sensor": ["MARKER1", "MARKER2", "MARKER3", …], …} with ≥3 markers each '
                                '(or {"sensor": {"markers": [...], "offset": [x, y, z], "rotation": [w, x, y, z]}})')
    return doc


@dataclass
class SensorSpec:
    """One virtual sensor rigidly attached to a bone."""

    name: str
    bone: int
    bone_name: str
    position: np.ndarray  # (3,) in the bone frame, metres
    rotation: np.ndarray  # (4,) sensor → bone


def resolve_bone(skeleton: Skeleton, part_or_bone: str) -> int:
    """Bone index for a bone name or a body-part name (:data:`motionfusion.bodyparts.PARTS`,
    ``trunk``, ``hip``), found by :func:`motionfusion.bodyparts.bone_for` — name rules for ASF,
    Mixamo, CMU, Bandai, Blender, Biped, Kinect/SMPL skeletons, overridden by
    ``skeleton.meta["bone_map"]`` (the CLI's ``--bone-map``)."""
    return bone_for(skeleton, part_or_bone)


def _rest_frame(skeleton: Skeleton):
    """Bone frames of the pose the axis rules read: the rest pose, or the skeleton's reference
    pose where the rest is not a standing human (:func:`motionfusion.bodyparts.reference_pose`)."""
    ref = skeleton.meta.get("reference_pose")
    q, p = skeleton.forward_kinematics(skeleton.zero_pose() if ref is None else np.asarray(ref)[None])
    return q[0], p[0]


def _forward(skeleton: Skeleton, p0) -> np.ndarray:
    up = np.array([0.0, 0.0, 1.0])
    try:
        left = p0[resolve_bone(skeleton, "thigh_l")] - p0[resolve_bone(skeleton, "thigh_r")]
    except KeyError:
        return np.array([1.0, 0.0, 0.0])
    f = np.cross(left, up)
    n = np.linalg.norm(f)
    return f / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def make_sensor(skeleton: Skeleton, name: str, bone: str, *, along: float = 0.5, x="bone", offset=None,
                _rest=None) -> SensorSpec:
    """Build one :class:`SensorSpec` following the axis rules of the module docstring."""
    b = resolve_bone(skeleton, bone)
    q0, p0 = _rest or _rest_frame(skeleton)
    up = np.array([0.0, 0.0, 1.0])
    fwd = _forward(skeleton, p0)
    tip = skeleton.tips[b]
    if isinstance(x, str) and x == "bone":
        if np.linalg.norm(tip) >= 1e-9:
            X = rot.rotate(q0[b], tip)
        else:  # no tip (a BVH end site at the joint, e.g. Bandai's Head): continue the parent bone
            pb = skeleton.parents[b]
            X = p0[b] - p0[pb] if pb >= 0 else np.zeros(3)
            if np.linalg.norm(X) < 1e-9:
                raise ParameterError(f"sensor {name!r}: bone {skeleton.names[b]!r} has no length; use x='up' "
                                     "or a vector")
    elif isinstance(x, str) and x == "up":
        X = up.copy()
    else:
        X = rot.rotate(q0[b], np.asarray(x, dtype=float))
    X = X / np.linalg.norm(X)
    c = float(X @ up)
    if abs(c) < 0.7:
        Z = up - c * X
    else:
        Z = fwd if c < 0 else -fwd
        Z = Z - (Z @ X) * X
    Z = Z / np.linalg.norm(Z)
    Y = np.cross(Z, X)
    q_world_sensor = rot.from_matrix(np.stack([X, Y, Z], axis=1))
    q_bone_sensor = rot.multiply(rot.conjugate(q0[b]), q_world_sensor)
    pos = along * tip + (np.zeros(3) if offset is None else np.asarray(offset, dtype=float))
    return SensorSpec(name=name, bone=b, bone_name=skeleton.names[b], position=pos, rotation=q_bone_sensor)


def _check_entries(path, entries) -> None:
    """A layout file's "sensors" must be a list of {"bone": str, "name"?: str, "along"?: number, …}."""
    from ..errors import FormatError

    if not isinstance(entries, list):
        raise FormatError(path, f'"sensors": expected a list of {{"name", "bone", …}} objects, '
                                f"got {type(entries).__name__}")
    for i, e in enumerate(entries):
        if not isinstance(e, dict) or not isinstance(e.get("bone"), str):
            raise FormatError(path, f'"sensors"[{i}]: expected an object with a "bone" name '
                                    f'(e.g. {{"name": "wrist_l", "bone": "forearm_l", "along": 0.9}}), got {e!r}')
        along = e.get("along", 0.5)
        if isinstance(along, bool) or not isinstance(along, (int, float)) or not np.isfinite(along):
            raise FormatError(path, f'"sensors"[{i}] ({e.get("name", e["bone"])}): "along" must be a number '
                                    f"(fraction of the bone, 0 at its joint, 1 at its tip), got {along!r}")

        def _vec3(v):
            return (isinstance(v, list) and len(v) == 3
                    and all(isinstance(c, (int, float)) and not isinstance(c, bool) and np.isfinite(c) for c in v))

        x = e.get("x", "bone")
        if x not in ("bone", "up") and not (_vec3(x) and any(x)):
            raise FormatError(path, f'"sensors"[{i}] ({e.get("name", e["bone"])}): "x" (the sensor\'s X axis) must '
                                    f'be "bone", "up" or a non-zero [x, y, z] in the bone frame, got {x!r}')
        if e.get("offset") is not None and not _vec3(e["offset"]):
            raise FormatError(path, f'"sensors"[{i}] ({e.get("name", e["bone"])}): "offset" must be [x, y, z] '
                                    f"in metres (bone frame), got {e['offset']!r}")


def layout(skeleton: Skeleton, spec) -> list[SensorSpec]:
    """Resolve a layout: a preset name, a path to a JSON file, or a list of dicts."""
    if isinstance(spec, str) and spec in PRESETS:
        entries = [dict(name=n, bone=p, along=a, x=x) for n, p, a, x in PRESETS[spec]]
    elif isinstance(spec, (str, Path)):
        path = Path(spec)
        if not path.is_file():
            raise ParameterError(f"unknown sensor layout {str(spec)!r}: not a preset ({', '.join(PRESETS)}) "
                             f"and no such file")
        try:
            doc = json.loads(path.read_text())
            entries = doc["sensors"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            from ..errors import FormatError

            raise FormatError(path, f"expected JSON {{\"sensors\": [{{\"name\", \"bone\", …}}]}} ({e})") from None
        _check_entries(path, entries)
    else:
        entries = list(spec)
    rest = _rest_frame(skeleton)
    out = []
    for i, e in enumerate(entries):
        if "bone" not in e:
            raise ParameterError(f"layout entry {i} has no 'bone'")
        out.append(make_sensor(skeleton, e.get("name", f"s{i}"), e["bone"], along=float(e.get("along", 0.5)),
                               x=e.get("x", "bone"), offset=e.get("offset"), _rest=rest))
    return out
