"""Visibility model (thesis §6.2, eq. 6.2) and the active pose parameters χ_act (§6.3)."""
import numpy as np
import pytest

from motionfusion.body import PART_NAMES, load
from motionfusion.errors import ParameterError, UnknownNameError
from motionfusion.sensors.depth_camera import look_at, preset
from motionfusion.sensors.raster import visible_vertices
from motionfusion.tracking.visibility import (part_active_channels, bone_parts, part_channels, triangle_part_visibility,
                                              render_visibility, visible_parts)

INTR = preset("kinect_v1_320x240")


@pytest.fixture(scope="module")
def body():
    return load()


def test_bone_parts_follow_the_limbs(body):
    bp = bone_parts(body)
    assert bp.shape == (body.n_bones,)
    for side, arm, leg in (("l", "larm", "lleg"), ("r", "rarm", "rleg")):
        for b in ("humerus", "radius", "wrist", "hand", "fingers", "thumb"):
            assert PART_NAMES[bp[body.bone_index(side + b)]] == arm, side + b
        for b in ("femur", "tibia", "foot", "toes"):
            assert PART_NAMES[bp[body.bone_index(side + b)]] == leg, side + b
    for b in ("root", "lowerback", "thorax", "head", "lclavicle", "rhipjoint"):
        assert PART_NAMES[bp[body.bone_index(b)]] == "body", b


def test_part_channels_partition_every_channel_once(body):
    pc = part_channels(body)
    allc = np.concatenate(list(pc.values()))
    assert np.array_equal(np.sort(allc), np.arange(body.n_channels))
    names = body.channel_names
    assert {names[i].split(".")[0] for i in pc["larm"]} == {"lhumerus", "lradius", "lwrist", "lhand", "lfingers",
                                                             "lthumb"}
    assert "root.tx" in [names[i] for i in pc["body"]]


def test_active_channels_is_the_union_of_the_parts(body):
    pc = part_channels(body)
    act = part_active_channels(body, ("body", "rleg"))
    assert np.array_equal(act, np.union1d(pc["body"], pc["rleg"]))
    assert part_active_channels(body, ()).size == 0
    with pytest.raises(UnknownNameError):
        part_active_channels(body, ("tail",))


def test_visible_parts_threshold_is_strict_and_ignores_nan():
    assert visible_parts([0.1, 0.11, np.nan, 1.0, 0.0], tau3=0.1) == ("rarm", "rleg")
    with pytest.raises(ParameterError):
        visible_parts([0.5] * 4)
    with pytest.raises(ParameterError):
        visible_parts([0.5] * 5, tau3=1.5)


def test_eq_6_2_matches_a_direct_count(body):
    ch = np.zeros(body.n_channels)
    vis = render_visibility(body, None, ch, INTR, look_at([2.5, -1.5, 1.2], [0, 0, 0.9]))
    m = body.decimated
    vv = visible_vertices(vis.tri_index, m.faces, m.n_vertices)
    assert np.array_equal(vv, vis.vertices)
    for k in range(len(PART_NAMES)):
        sel = m.parts == k
        assert vis.fraction[k] == pytest.approx(vv[sel].mean())
    assert np.allclose(triangle_part_visibility(vis.tri_index, body), vis.fraction)


def test_side_view_hides_the_far_arm(body):
    """Seen from the body's right (−y), the left arm is behind the torso."""
    ch = np.zeros(body.n_channels)
    front = render_visibility(body, None, ch, INTR, look_at([3.0, 0.0, 1.0], [0, 0, 0.95]))
    side = render_visibility(body, None, ch, INTR, look_at([0.0, -3.0, 1.0], [0, 0, 0.95]))
    L, R = PART_NAMES.index("larm"), PART_NAMES.index("rarm")
    assert side.fraction[R] > 2 * side.fraction[L]
    assert front.fraction[L] == pytest.approx(front.fraction[R], abs=0.05)  # symmetric body, frontal view


def test_arm_behind_the_back_is_not_visible(body):
    """Swinging the left arm far back (about the shoulder's y axis) hides it from a frontal camera."""
    ch = np.zeros(body.n_channels)
    names = body.channel_names
    ch[names.index("lhumerus.ry")] = 1.2  # +y is the body's left: the arm swings backwards
    ch[names.index("lradius.rz")] = -1.5  # forearm bent towards the spine
    cam = look_at([3.0, 0.0, 1.0], [0, 0, 0.95])
    vis = render_visibility(body, None, ch, INTR, cam)
    ref = render_visibility(body, None, np.zeros(body.n_channels), INTR, cam)
    L = PART_NAMES.index("larm")
    assert vis.fraction[L] < 0.6 * ref.fraction[L]  # the upper arm still shows beside the torso
    assert vis.fraction[L] < 0.6 * vis.fraction[PART_NAMES.index("rarm")]
