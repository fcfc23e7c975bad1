"""`Motion.retarget` by name copied only bone 0's translation: BVH position channels of other joints
(Bandai Namco's walking ``Hips`` under a static ``joint_Root``) were dropped, so retargeting a clip
onto its own rig (or an identical copy) froze the body at the hips' OFFSET."""
import numpy as np
import pytest

from conftest import SHARED, needs_shared
from motionfusion.io import read_bvh

BANDAI = SHARED / "mocap_bandai_namco_1" / "data"

# a static root, a 'Hips' that carries the global motion and a 'Spine' with stretching position
# channels (a non-root joint), then a rotation-only chain
SYNTHETIC = """HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Hips
  {
    OFFSET 1 90 -20
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    JOINT Spine
    {
      OFFSET 0 12 0
      CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
      JOINT Head
      {
        OFFSET 0 30 2
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 10 0
        }
      }
    }
    JOINT Leg
    {
      OFFSET 8 -5 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {
        OFFSET 0 -40 0
      }
    }
  }
}
MOTION
"""


def _synthetic_bvh(path, n=40, seed=7):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    rows = []
    for k in range(n):
        root = [0, 0, 0, 0, 0, 0]
        hips = [1 + 50 * t[k], 90 + 3 * np.sin(4 * t[k]), -20 + 20 * t[k], *rng.uniform(-40, 40, 3)]
        spine = [*(np.array([0, 12, 0]) + rng.uniform(-2, 2, 3)), *rng.uniform(-30, 30, 3)]
        rows.append(root + hips + spine + list(rng.uniform(-30, 30, 3)) + list(rng.uniform(-60, 60, 3)))
    body = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows)
    path.write_text(SYNTHETIC + f"Frames: {n}\nFrame Time: 0.0333333\n" + body + "\n")
    return path


def _assert_same_pose(r, m, atol=1e-9):
    q, p = r.forward_kinematics()
    qs, ps = m.forward_kinematics()
    np.testing.assert_allclose(p, ps, atol=atol, rtol=0)
    np.testing.assert_allclose(r.tip_positions(), m.tip_positions(), atol=atol, rtol=0)
    # same rotations up to the quaternion sign
    assert np.max(1 - np.abs(np.sum(q * qs, axis=-1))) < 1e-12


@pytest.mark.parametrize("by", ["auto", "name"])
def test_synthetic_rig_with_non_root_position_channels(tmp_path, by):
    f = _synthetic_bvh(tmp_path / "rig.bvh")
    m = read_bvh(f)
    # the hips travel about 0.65 m and the spine stretches: dropping either is a large error
    hips = m.skeleton.index("Hips")
    assert np.linalg.norm(m.joint_positions()[-1, hips] - m.joint_positions()[0, hips]) > 0.5
    _assert_same_pose(m.retarget(m.skeleton, by=by), m)
    copy = read_bvh(f).skeleton                      # an identical, separately read rig
    r = m.retarget(copy, by=by)
    assert r.skeleton is copy
    _assert_same_pose(r, m)


def test_target_bones_without_position_channels_keep_their_offsets(tmp_path):
    """Only translations the target has channels for are copied: a rotation-only 'Head' of a
    target with a longer neck keeps that neck."""
    f = _synthetic_bvh(tmp_path / "rig.bvh")
    g = tmp_path / "long_neck.bvh"
    g.write_text(f.read_text().replace("OFFSET 0 30 2", "OFFSET 0 36 2"))
    m, tgt = read_bvh(f), read_bvh(g).skeleton
    r = m.retarget(tgt, by="name")
    head = tgt.index("Head")
    spine = tgt.index("Spine")
    d = np.linalg.norm(r.joint_positions()[:, head] - r.joint_positions()[:, spine], axis=-1)
    np.testing.assert_allclose(d, np.linalg.norm([0, 0.36, 0.02]), atol=1e-9)
    others = [b for b in range(tgt.n_bones) if b != head]   # Root, Hips (travelling), Spine (stretching), Leg
    np.testing.assert_allclose(r.joint_positions()[:, others], m.joint_positions()[:, others], atol=1e-9)


@needs_shared
@pytest.mark.parametrize("clip", ["dataset-1_bow_active_001.bvh", "dataset-1_walk_normal_001.bvh"])
def test_bandai_clip_onto_its_own_rig_and_a_copy(clip):
    f = BANDAI / clip
    if not f.is_file():
        pytest.skip(f"{f} not present")
    m = read_bvh(f)
    _assert_same_pose(m.retarget(m.skeleton), m)
    _assert_same_pose(m.retarget(read_bvh(f).skeleton), m)
