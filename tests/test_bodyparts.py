"""Body parts from bone names (motionfusion.bodyparts) and retargeting by part (Motion.retarget)."""
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from motionfusion.bodyparts import PARTS, bone_for, load_bone_map, map_parts, normalize_name, part_of_name
from motionfusion.cli import main
from motionfusion.errors import FormatError, ParameterError, UnknownNameError
from motionfusion.io.asf_amc import read_amc
from motionfusion.io.bvh import read_bvh
from motionfusion.motion import Motion
from motionfusion.skeleton import Skeleton

from conftest import SHARED, needs_shared

DATA = Path(__file__).parent / "io" / "data"
BANDAI = SHARED / "mocap_bandai_namco_1" / "data" / "dataset-1_walk_musical_001.bvh"


@pytest.mark.parametrize("name, part", [
    ("lhumerus", "upper_arm_l"), ("rradius", "forearm_r"), ("lfemur", "thigh_l"), ("rtibia", "shank_r"),
    ("ltoes", "toes_l"), ("lclavicle", "clavicle_l"), ("root", "pelvis"), ("lhipjoint", None), ("lwrist", None),
    ("mixamorig:LeftForeArm", "forearm_l"), ("mixamorig:RightUpLeg", "thigh_r"), ("mixamorig:LeftLeg", "shank_l"),
    ("mixamorig:LeftShoulder", "clavicle_l"), ("mixamorig:Hips", "pelvis"), ("mixamorig:LeftToe_End", None),
    ("UpperArm_L", "upper_arm_l"), ("LowerArm_L", "forearm_l"), ("UpperLeg_R", "thigh_r"), ("LowerLeg_L", "shank_l"),
    ("Shoulder_R", "clavicle_r"), ("Toes_L", "toes_l"), ("joint_Root", "pelvis"),
    ("upper_arm.L", "upper_arm_l"), ("DEF-forearm.R", "forearm_r"), ("shin.L", "shank_l"),
    ("Bip01 L UpperArm", "upper_arm_l"), ("Bip01 R Calf", "shank_r"), ("Bip01 L Toe0", "toes_l"),
    ("LeftUpArm", "upper_arm_l"), ("RightLowArm", "forearm_r"), ("LeftCollar", "clavicle_l"),
    ("l_upperarm", "upper_arm_l"), ("LThumb", None), ("Head", "head"), ("HeadTop_End", None),
])
def test_part_of_name(name, part):
    assert part_of_name(name) == part


def test_joint_named_limbs_and_normalizer():
    assert normalize_name("mixamorig:LeftHandIndex1") == ("l", "handindex1")
    smpl = "Pelvis L_Hip R_Hip Spine1 L_Knee R_Knee Spine2 L_Ankle R_Ankle Spine3 L_Foot R_Foot Neck L_Collar " \
           "R_Collar Head L_Shoulder R_Shoulder L_Elbow R_Elbow L_Wrist R_Wrist L_Hand R_Hand".split()
    par = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
    m = map_parts(smpl, par)
    assert (m["thigh_l"], m["shank_l"], m["foot_l"], m["toes_l"]) == ("L_Hip", "L_Knee", "L_Ankle", "L_Foot")
    assert (m["clavicle_r"], m["upper_arm_r"], m["forearm_r"], m["hand_r"]) == ("R_Collar", "R_Shoulder", "R_Elbow",
                                                                                 "R_Wrist")
    assert (m["lower_back"], m["mid_back"], m["upper_back"], m["neck"]) == ("Spine1", "Spine2", "Spine3", "Neck")
    assert "L_Hand" not in m.values()  # SMPL's hand is the fingers
    # a segment-named skeleton keeps 'Shoulder' as the clavicle
    assert map_parts(["Hips", "LeftShoulder", "LeftArm"], [-1, 0, 1])["clavicle_l"] == "LeftShoulder"


def _expect_standard(m, names):
    for part in ("pelvis", "head", "lower_back", "upper_back", "neck") + tuple(
            f"{p}_{s}" for p in ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shank", "foot", "toes")
            for s in "lr"):
        assert part in m, (part, m)
    assert len(set(m.values())) == len(m)  # one bone per part
    assert set(m.values()) <= set(names)


def test_asf_tree_parts(hdm05_bd):
    sk, _ = hdm05_bd
    m = map_parts(sk.names, sk.parents)
    _expect_standard(m, sk.names)
    assert (m["lower_back"], m["mid_back"], m["upper_back"], m["neck"], m["upper_neck"]) == (
        "lowerback", "upperback", "thorax", "lowerneck", "upperneck")
    assert (m["forearm_l"], m["hand_l"], m["shank_r"]) == ("lradius", "lhand", "rtibia")


def test_bvh_family_parts():
    sk = read_bvh(DATA / "mixamo_style.bvh").skeleton
    m = map_parts(sk.names, sk.parents)
    _expect_standard(m, sk.names)
    assert (m["lower_back"], m["mid_back"], m["upper_back"]) == ("mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2")
    sk = read_bvh(DATA / "cmu_pymo_style.bvh").skeleton
    m = map_parts(sk.names, sk.parents)
    _expect_standard(m, sk.names)
    assert (m["lower_back"], m["mid_back"], m["upper_back"], m["upper_neck"]) == ("LowerBack", "Spine", "Spine1", "Neck1")


@needs_shared
def test_bandai_parts():
    sk = read_bvh(BANDAI).skeleton
    m = map_parts(sk.names, sk.parents)
    _expect_standard(m, sk.names)
    assert (m["pelvis"], m["lower_back"], m["upper_back"], m["forearm_l"], m["shank_r"]) == (
        "Hips", "Spine", "Chest", "LowerArm_L", "LowerLeg_R")
    assert "mid_back" not in m and "joint_Root" not in m.values()


def test_override_both_directions_and_errors(tmp_path, hdm05_bd):
    sk, _ = hdm05_bd
    names = sk.names
    m = map_parts(names, sk.parents, override={"forearm_l": "lwrist", "mid_back": None})
    assert m["forearm_l"] == "lwrist" and "mid_back" not in m
    assert map_parts(names, sk.parents, override={"lwrist": "forearm_l"})["forearm_l"] == "lwrist"
    m = map_parts(names, sk.parents, override={"hand_l": "lradius"})  # the bone leaves its old part
    assert m["hand_l"] == "lradius" and "forearm_l" not in m
    with pytest.raises(UnknownNameError, match="no such bone"):
        map_parts(names, sk.parents, override={"forearm_l": "LeftForeArm"})
    with pytest.raises(ParameterError, match="not part names"):
        map_parts(names, sk.parents, override={"elbow": "lradius"})
    p = tmp_path / "map.json"
    p.write_text(json.dumps({"forearm_l": "lwrist"}))
    assert load_bone_map(p) == {"forearm_l": "lwrist"}
    p.write_text("{not json")
    with pytest.raises(FormatError, match="not JSON"):
        load_bone_map(p)
    p.write_text(json.dumps({"forearm_l": 3}))
    with pytest.raises(FormatError, match="part"):
        load_bone_map(p)
    with pytest.raises(UnknownNameError, match="bone-map"):
        bone_for(sk, "mid_back", bone_map={"mid_back": None})
    assert set(PARTS) >= set(m)


def _renamed(sk: Skeleton) -> Skeleton:
    """The HDM05 skeleton under Mixamo-like names (same geometry and DOFs)."""
    ren = {"root": "Hips", "lowerback": "Spine", "upperback": "Spine1", "thorax": "Spine2", "lowerneck": "Neck",
           "upperneck": "Neck1", "head": "Head"}
    limb = {"hipjoint": "HipJoint", "femur": "UpLeg", "tibia": "Leg", "foot": "Foot", "toes": "ToeBase",
            "clavicle": "Shoulder", "humerus": "Arm", "radius": "ForeArm", "wrist": "ForeArmRoll", "hand": "Hand",
            "fingers": "HandIndex1", "thumb": "HandThumb1"}
    for s, side in (("l", "Left"), ("r", "Right")):
        ren.update({s + k: side + v for k, v in limb.items()})
    names = ["mixamorig:" + ren[n] for n in sk.names]
    return Skeleton(names=names, parents=sk.parents, offsets=sk.offsets, rest_rotations=sk.rest_rotations,
                    tips=sk.tips, dof_bone=sk.dof_bone, dof_kind=sk.dof_kind, dof_axis=sk.dof_axis,
                    dof_channel=sk.dof_channel, dof_label=sk.dof_label, channel_names=sk.channel_names)


def test_retarget_by_parts_recovers_a_renamed_skeleton(hdm05_bd):
    sk, m = hdm05_bd
    src = Motion(_renamed(sk), m.channels, m.rate, name="renamed")
    with pytest.raises(UnknownNameError, match="not in the source"):
        src.retarget(sk, by="name")
    with pytest.warns(UserWarning, match="lwrist"):  # the roll bone has no part: it stays at rest
        back = src.retarget(sk)  # auto → by parts
    assert back.meta["retarget_pairs"]["root"] == "mixamorig:Hips" and back.meta["retarget_scale"] == pytest.approx(1)
    # joints up to the wrists depend only on mapped bones: exact
    keep = [b for b, n in enumerate(sk.names) if n not in ("lhand", "rhand", "lfingers", "rfingers", "lthumb", "rthumb")]
    err = np.abs(back.joint_positions()[:, keep] - m.joint_positions()[:, keep]).max()
    assert err < 1e-9, err


def _bone_dir(motion, parts, part, child):
    P = motion.joint_positions()
    sk = motion.skeleton
    d = P[:, sk.index(parts[child])] - P[:, sk.index(parts[part])]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@needs_shared
def test_bandai_to_asf_follows_the_limbs(hdm05_bd):
    """Bandai (T-pose rest, 3-DOF elbows and knees, 'Hips' under 'joint_Root') onto HDM05's ASF
    (1-DOF elbows and knees): every limb segment points where the source's does."""
    from motionfusion.bodyparts import skeleton_parts

    sk, _ = hdm05_bd
    src = read_bvh(BANDAI)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        out = src.retarget(sk)
    ps, pt = skeleton_parts(src.skeleton), skeleton_parts(sk)
    for side in "lr":
        for part, child in (("upper_arm", "forearm"), ("forearm", "hand"), ("thigh", "shank"), ("shank", "foot")):
            a = _bone_dir(src, ps, f"{part}_{side}", f"{child}_{side}")
            b = _bone_dir(out, pt, f"{part}_{side}", f"{child}_{side}")
            ang = np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1, 1)))
            # 1-DOF hinges reach the source direction except near a straight limb (twist faded out)
            assert ang.max() < 5.0, (part, side, ang.max())
    # the pelvis turns with the source's (Bandai's rest lies flat: the reader's reference pose is used)
    P, T = src.joint_positions(), out.joint_positions()

    def ang(a, b):
        c = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        return np.degrees(np.arccos(np.clip(c, -1, 1))).max()

    s = src.skeleton
    assert ang(P[:, s.index("UpperLeg_L")] - P[:, s.index("UpperLeg_R")],
               T[:, sk.index("lfemur")] - T[:, sk.index("rfemur")]) < 5.0
    assert ang(P[:, s.index("Neck")] - P[:, s.index("Hips")], T[:, sk.index("lowerneck")] - T[:, sk.index("root")]) < 5.0
    # 1-DOF elbows and knees come out as flexion inside the ASF limits (-10°…170°), not wrapped
    for b in ("lradius", "rradius", "ltibia", "rtibia"):
        k = sk.dof_channel[list(sk.bone_dofs(sk.index(b)))[0]]
        ang = np.degrees(out.channels[:, k])
        assert -10.0 <= ang.min() and ang.max() <= 170.0, (b, ang.min(), ang.max())
    # pelvis follows, scaled by leg length; the ASF actor's feet stay near the floor
    assert 0.8 < out.meta["retarget_scale"] < 1.25
    feet = out.joint_positions()[:, [sk.index("lfoot"), sk.index("rfoot")], 2]
    assert 0.0 < feet.min() < 0.15, feet.min()


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("src", [DATA / "mixamo_style.bvh", pytest.param(BANDAI, marks=needs_shared)])
def test_cli_simulate_imu_and_convert_on_external_bvh(capsys, tmp_path, src, hdm05_bd):
    from motionfusion.datasets import bundled
    from motionfusion.io import hdf5

    code, out, err = run(capsys, "simulate-imu", src, "--sensors", "thesis-ch6", "-o", tmp_path / "s.h5",
                         "--format", "json")
    assert code == 0, err
    rows = json.loads(out)
    assert [r["sensor"] for r in rows] == ["trunk", "forearm_l", "forearm_r", "shank_l", "shank_r", "head"]
    bones = [r["bone"] for r in rows]
    assert bones[1].endswith(("LeftForeArm", "LowerArm_L")) and bones[4].endswith(("RightLeg", "LowerLeg_R"))
    asf = str(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    code, _, err = run(capsys, "convert", src, tmp_path / "c.amc", "--target-asf", asf)
    assert code == 0, err
    from motionfusion.io.asf_amc import read_asf

    back = read_amc(tmp_path / "c.amc", read_asf(asf))
    assert back.n_frames == read_bvh(src).n_frames and np.all(np.isfinite(back.channels))
    # a bone map moves a sensor
    mp = tmp_path / "map.json"
    sk = read_bvh(src).skeleton
    mp.write_text(json.dumps({"forearm_l": sk.names[sk.index(bones[1]) - 1]}))  # the upper arm instead
    code, out, err = run(capsys, "simulate-imu", src, "--sensors", "thesis-ch6", "-o", tmp_path / "s2.h5",
                         "--bone-map", mp, "--format", "json")
    assert code == 0, err
    assert json.loads(out)[1]["bone"] == sk.names[sk.index(bones[1]) - 1]
    mp.write_text(json.dumps({"forearm_l": "NoSuchBone"}))
    code, _, err = run(capsys, "simulate-imu", src, "-o", tmp_path / "s3.h5", "--bone-map", mp)
    assert code == 2 and "NoSuchBone" in err
    assert hdf5 is not None
