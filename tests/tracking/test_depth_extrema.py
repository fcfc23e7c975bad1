"""Geodesic extrema: rendered bodies (labels against the true end effectors) and the real Skeltrack frames."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import HAVE_SHARED, SHARED
from motionfusion.sensors.depth_camera import KINECT_V1_320x240, KINECT_V1_640x480, look_at
from motionfusion.sensors.raster import render_depth
from motionfusion.tracking.extrema import LABELS, geodesic_extrema
from motionfusion.tracking.tracker import default_camera_pose


@pytest.fixture(scope="module")
def body():
    from motionfusion.body import load

    return load()


@pytest.mark.parametrize("azimuth", [0.0, 25.0, -30.0])
def test_five_extrema_are_head_hands_feet(body, azimuth):
    from motionfusion.tracking.posedb import effector_vertices

    V = body.pose(None, np.zeros(body.n_channels)).vertices  # A-pose: limbs apart
    a = np.radians(azimuth)
    cam = look_at([3.2 * np.cos(a), 3.2 * np.sin(a), 1.1], [0, 0, 0.95])
    z, _ = render_depth(V, body.decimated.faces, KINECT_V1_320x240, cam, cull_backfaces=True)
    ex = geodesic_extrema(z, KINECT_V1_320x240, cam)
    lab = ex.labelled()
    assert set(lab) == set(LABELS) and not ex.cut_bottom
    eff = V[effector_vertices(body)]
    for k, n in enumerate(LABELS):
        # the extremum is a 2-cm grid node of the seen surface near the end-effector vertex
        assert np.linalg.norm(lab[n] - eff[k]) < 0.12, n


def test_empty_frame_gives_no_extrema():
    z = np.full((240, 320), np.nan)
    ex = geodesic_extrema(z, KINECT_V1_320x240, None)
    assert len(ex.points) == 0 and ex.labels == []


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data (Skeltrack Kinect frames) not present")
def test_skeltrack_head_and_hands_are_found():
    files = sorted((SHARED / "depth_kinect_skeltrack").glob("*.u16"))
    assert len(files) == 6
    pose = default_camera_pose()
    for f in files:
        z = np.fromfile(f, "<u2").reshape(480, 640).astype(float) / 1000.0
        z[z == 0] = np.nan
        ex = geodesic_extrema(z, KINECT_V1_640x480, pose)
        lab = ex.labelled()
        assert {"head", "lhand", "rhand"} <= set(lab), f.name
        # the head is above both shoulders' level and between the hands (image columns)
        u = {n: ex.pixels[ex.labels.index(n), 0] for n in ("head", "lhand", "rhand")}
        assert u["rhand"] < u["head"] < u["lhand"], f.name  # the person faces the camera: left hand on the right
        # the bodies are cut off by the bottom of the image: no feet
        assert ex.cut_bottom and "lfoot" not in lab and "rfoot" not in lab, f.name
