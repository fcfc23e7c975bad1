"""Pose database: normalization for heading and position, hypotheses, the /posedb file."""
from __future__ import annotations

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.datasets import bundled


@pytest.fixture(scope="module")
def setup():
    from motionfusion.body import load
    from motionfusion.io.asf_amc import read_amc, read_asf
    from motionfusion.tracking.posedb import build_posedb

    body = load()
    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    m = read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), sk)
    db = build_posedb([m], body, None, rate=30.0, render_offset=False)
    return body, m, db


def test_features_are_invariant_to_heading_and_position(setup):
    from motionfusion.tracking.posedb import build_posedb

    body, m, db = setup
    turned = m.skeleton.transformed(rot.from_axis_angle([0, 0, 1], 1.1))  # the same motion, turned about z
    from motionfusion.motion import Motion

    m2 = Motion(turned, m.channels, m.rate, name="turned")
    db2 = build_posedb([m2], body, None, rate=30.0, render_offset=False)
    assert db2.n_poses == db.n_poses
    np.testing.assert_allclose(db2.effectors, db.effectors, atol=2e-3)
    dpsi = np.angle(np.exp(1j * (db2.heading - db.heading)))
    np.testing.assert_allclose(dpsi, 1.1, atol=2e-3)


def test_hypothesis_reproduces_the_source_pose(setup):
    body, m, db = setup
    from motionfusion.body.retarget import retarget
    from motionfusion.tracking.optimize import BodyRig
    from motionfusion.tracking.posedb import body_centre_weights

    bm = retarget(m.resample(30.0), body, None)
    i = 20
    ch = bm.channels[i]
    rig = BodyRig.build(body, None, n_model=50)
    eff = rig.effector_points(ch)
    *_, R, t = rig.transforms(ch)
    mb, sb = body_centre_weights(body, None)
    c = np.einsum("bij,bj->i", R, mb) + sb @ t
    h = db.hypothesis(i, float(db.heading[i]), centre=c, rest_root=body.joints(None)[0])
    np.testing.assert_allclose(rig.effector_points(h), eff, atol=1e-4)
    # the upper-body placement by the head end effector lands on the same pose
    h2 = db.hypothesis(i, float(db.heading[i]), head=eff[0], rest_root=body.joints(None)[0])
    np.testing.assert_allclose(rig.effector_points(h2), eff, atol=1e-4)


def test_query_finds_itself_and_file_round_trip(setup, tmp_path):
    from motionfusion.tracking.posedb import pose_features, read_posedb, write_posedb

    body, m, db = setup
    full, upper = pose_features(db.effectors)
    d, i = db.query(full[7])
    assert i[0] == 7 and d[0] < 1e-6
    p = tmp_path / "db.h5"
    write_posedb(p, db)
    db2 = read_posedb(p)
    np.testing.assert_array_equal(db2.channels, db.channels)
    assert db2.channel_names == db.channel_names and db2.n_poses == db.n_poses
    assert np.all(db2.lo[6:] <= db2.channels[:, 6:].min(0)) and np.all(db2.hi[6:] >= db2.channels[:, 6:].max(0))
    with pytest.raises(FileExistsError):
        write_posedb(p, db)
