"""Sensor presets find their bones by body part on ASF, Mixamo-, CMU- and Bandai-style skeletons."""
from pathlib import Path

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.errors import UnknownNameError
from motionfusion.io.bvh import read_bvh
from motionfusion.sensors.layouts import PRESETS, layout, resolve_bone

from conftest import SHARED, needs_shared

DATA = Path(__file__).parents[1] / "io" / "data"
BANDAI = SHARED / "mocap_bandai_namco_1" / "data" / "dataset-1_walk_musical_001.bvh"

EXPECT = {  # preset sensor → bone, per skeleton family
    "asf": {"hip": "root", "trunk": "thorax", "head": "head", "forearm_l": "lradius", "shank_r": "rtibia",
            "thigh_l": "lfemur"},
    "mixamo": {"hip": "mixamorig:Hips", "trunk": "mixamorig:Spine2", "head": "mixamorig:Head",
               "forearm_l": "mixamorig:LeftForeArm", "shank_r": "mixamorig:RightLeg", "thigh_l": "mixamorig:LeftUpLeg"},
    "cmu": {"hip": "Hips", "trunk": "Spine1", "head": "Head", "forearm_l": "LeftForeArm", "shank_r": "RightLeg",
            "thigh_l": "LeftUpLeg"},
    "bandai": {"hip": "Hips", "trunk": "Chest", "head": "Head", "forearm_l": "LowerArm_L", "shank_r": "LowerLeg_R",
               "thigh_l": "UpperLeg_L"},
}


def _skeleton(family, hdm05_bd):
    if family == "asf":
        return hdm05_bd[0]
    if family == "bandai":
        return read_bvh(BANDAI).skeleton
    return read_bvh(DATA / {"mixamo": "mixamo_style.bvh", "cmu": "cmu_pymo_style.bvh"}[family]).skeleton


@pytest.mark.parametrize("family", [pytest.param(f, marks=needs_shared) if f == "bandai" else f for f in EXPECT])
@pytest.mark.parametrize("preset", list(PRESETS))
def test_presets_resolve_on_every_family(family, preset, hdm05_bd):
    sk = _skeleton(family, hdm05_bd)
    specs = layout(sk, preset)
    assert [s.name for s in specs] == [p[0] for p in PRESETS[preset]]
    ref = sk.meta.get("reference_pose")  # Bandai's rest is no standing pose: the reader picked a frame
    assert (ref is not None) == (family == "bandai")
    q0, p0 = (a[0] for a in sk.forward_kinematics(sk.zero_pose() if ref is None else ref[None]))
    for s in specs:
        if s.name in EXPECT[family]:
            assert s.bone_name == EXPECT[family][s.name]
        # the axis rules: X along the bone (distal) on limbs, up on the trunk; a proper rotation
        X = rot.rotate(rot.multiply(q0[s.bone], s.rotation), [1.0, 0.0, 0.0])
        if s.name.startswith(("forearm", "shank", "wrist", "ankle", "thigh")):
            tip = rot.rotate(q0[s.bone], sk.tips[s.bone])
            assert X @ tip / np.linalg.norm(tip) > 0.999
        elif s.name in ("hip", "trunk", "head"):
            assert X[2] > 0.7, (s.name, X)


@needs_shared
def test_zero_length_head_uses_the_neck_direction():
    sk = read_bvh(BANDAI).skeleton
    h = sk.index("Head")
    assert np.linalg.norm(sk.tips[h]) == 0  # Bandai's End Site sits on the joint
    s = layout(sk, "thesis-ch6")[-1]
    q0, p0 = (a[0] for a in sk.forward_kinematics(sk.meta["reference_pose"][None]))
    X = rot.rotate(rot.multiply(q0[h], s.rotation), [1.0, 0.0, 0.0])
    d = p0[h] - p0[sk.parents[h]]
    assert X @ d / np.linalg.norm(d) > 0.999 and np.allclose(s.position, 0)


def test_bone_map_in_meta_overrides_and_errors_name_the_fix(hdm05_bd):
    sk = read_bvh(DATA / "mixamo_style.bvh").skeleton
    sk.meta["bone_map"] = {"forearm_l": "mixamorig:LeftHand"}
    assert sk.names[resolve_bone(sk, "forearm_l")] == "mixamorig:LeftHand"
    sk.meta["bone_map"] = {"head": None}
    with pytest.raises(UnknownNameError, match=r"--bone-map"):
        layout(sk, "thesis-ch6")


def test_plug_in_gait_marker_preset(tmp_path, capsys):
    """HDM05's C3D under Plug-in Gait names (LFWT→LASI, LBWT→LPSI, LSHN→LTIB, …) gives the
    hdm05-ch3 sensors exactly; the CLI takes the preset and --c3d-up."""
    import warnings

    ezc3d = pytest.importorskip("ezc3d")
    from motionfusion.cli import main
    from motionfusion.datasets import bundled
    from motionfusion.io.c3d import read_c3d
    from motionfusion.sensors.layouts import MARKER_PRESETS
    from motionfusion.sensors.virtual import simulate_imu_from_markers

    src = bundled("hdm05", "HDM_dg_06-03_03_120.c3d")
    ren = {"LFWT": "LASI", "RFWT": "RASI", "LBWT": "LPSI", "RBWT": "RPSI", "LSHN": "LTIB", "RSHN": "RTIB"}
    c = ezc3d.c3d(str(src))
    labels = [str(x) for x in c["parameters"]["POINT"]["LABELS"]["value"]]
    c["parameters"]["POINT"]["LABELS"]["value"] = [ren.get(x.split(":")[-1], x.split(":")[-1]) for x in labels]
    pig = tmp_path / "pig.c3d"
    c.write(str(pig))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = simulate_imu_from_markers(read_c3d(src), 120.0, MARKER_PRESETS["hdm05-ch3"])
        groups = {k: v for k, v in MARKER_PRESETS["plug-in-gait"].items() if k != "trunk"}
        b = simulate_imu_from_markers(read_c3d(pig), 120.0, groups)
    np.testing.assert_allclose(b.acc, a.acc, atol=1e-9)
    np.testing.assert_allclose(b.q, a.q, atol=1e-12)
    code = main(["simulate-imu", str(pig), "--markers", "plug-in-gait", "--c3d-up", "z", "-o", str(tmp_path / "s.h5"),
                 "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "trunk" in out and "markers:T10+C7+CLAV+STRN" in out
