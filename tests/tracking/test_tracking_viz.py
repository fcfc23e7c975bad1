"""Tracker previews and the rerun export (only where rerun-sdk is installed)."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def tracked():
    from motionfusion.body import load
    from motionfusion.sensors.depth_camera import KINECT_V1_320x240, look_at
    from motionfusion.sensors.depth_sequence import DepthSequence
    from motionfusion.sensors.raster import render_depth
    from motionfusion.tracking.tracker import TrackResult

    body = load()
    ch = np.zeros((2, body.n_channels))
    V = body.pose(None, ch[0]).vertices
    cam = look_at([3.0, 0.0, 1.1], [0.0, 0.0, 0.95])
    z, _ = render_depth(V, body.decimated.faces, KINECT_V1_320x240, cam, cull_backfaces=True)
    z2 = np.full_like(z, np.nan)
    seq = DepthSequence(np.stack([z, z2]), KINECT_V1_320x240, 30.0, cam)
    J = body.pose(None, ch).joint_positions
    r = TrackResult(np.where([[True], [False]], ch, np.nan), np.where([[[True]], [[False]]], J, np.nan),
                    np.array([0.03, np.nan]), np.full(2, np.nan), np.full(2, np.nan), np.array([2, 0], np.int8),
                    np.full((2, 5), 0.5), np.array([[0, 1, 2, 3, 4], [-2] * 5], np.int8),
                    np.array([[[160, 50], [100, 120], [220, 120], [140, 210], [180, 210]], [[np.nan] * 2] * 5]),
                    np.zeros((2, 5, 3)), np.zeros(2), np.array([False, True]), np.zeros(2, bool), np.full(2, -1),
                    body.channel_names, body.bone_names, np.zeros(body.n_shape), 30.0)
    return body, seq, r


def test_preview_frame_draws_both_halves(tracked):
    from motionfusion.viz.tracking import preview_frame

    body, seq, r = tracked
    img = preview_frame(seq.frame(0), r, 0, body, seq.intrinsics, seq.pose, body.pose(None, r.channels[0]).vertices)
    assert img.shape == (240, 640, 3)
    assert img[:, 320:].any() and img[:, :320].any()  # the mesh was rendered next to the depth
    failed = preview_frame(seq.frame(1), r, 1, body, seq.intrinsics, seq.pose, None)
    assert failed[20:, 320:].max() == 0  # a failed frame shows no mesh (only the caption text at the top)


def test_rerun_recording(tracked, tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk (the [viewer] extra) not installed")
    from motionfusion.viz.tracking import save_rerun

    body, seq, r = tracked
    p = save_rerun(tmp_path / "t.rrd", seq, r, body)
    assert p.stat().st_size > 10_000
    with pytest.raises(FileExistsError):
        save_rerun(tmp_path / "t.rrd", seq, r, body)
