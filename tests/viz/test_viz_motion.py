"""Stick-figure videos of a motion (viz.motion): frame count, colours, duration, errors."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from motionfusion.datasets import bundled
from motionfusion.errors import ParameterError
from motionfusion.io.asf_amc import read_amc, read_asf
from motionfusion.io.atomic import OutputExistsError
from motionfusion.viz.motion import COLORS, save_motion_video


@pytest.fixture(scope="module")
def clips():
    sk = read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))
    hop = read_amc(bundled("hdm05", "amc", "HDM_bd_hopBothLegs1hops_001_120.amc.gz"), sk)  # 82 frames
    squat = read_amc(bundled("hdm05", "amc", "HDM_bd_squat1Reps_001_120.amc.gz"), sk)
    return hop, squat


def _gif_frames(path):
    im = Image.open(path)
    frames, delays = [], []
    for k in range(im.n_frames):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")))
        delays.append(im.info["duration"])
    return frames, np.array(delays)


def _count(frame, colour, tol=40):
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(frame.astype(int) - rgb) <= tol, axis=-1)))


def test_gif_frames_at_real_time(clips, tmp_path):
    hop, _ = clips
    out = save_motion_video(tmp_path / "hop.gif", hop)  # 120 Hz → the default 25 Hz video
    frames, delays = _gif_frames(out)
    assert len(frames) == round(hop.duration * 25)
    assert np.all(delays == 40)
    assert frames[0].shape[2] == 3 and frames[0].shape[0] >= 200
    # the body moves: consecutive frames differ, and blue bone pixels are drawn in every frame
    assert any(np.any(a != b) for a, b in zip(frames, frames[1:]))
    assert min(_count(f, COLORS[0]) for f in frames) > 200
    assert max(_count(f, COLORS[1]) for f in frames) == 0  # no truth: nothing orange


def test_truth_in_a_second_colour(clips, tmp_path):
    hop, squat = clips
    out = save_motion_video(tmp_path / "two.gif", hop, truth=squat, max_frames=8)
    frames, _ = _gif_frames(out)
    assert len(frames) <= 8
    blue = np.array([_count(f, COLORS[0]) for f in frames])
    orange = np.array([_count(f, COLORS[1]) for f in frames])
    # both skeletons (same rig, same line width) are drawn, not only their legend handles: their
    # pixel counts are of one size (overlap and perspective make them differ by less than 2x)
    assert np.all(orange > 200) and np.all(blue > 200)
    assert np.all((orange / blue > 0.5) & (orange / blue < 2.0))


def test_truth_resampled_and_cut_to_the_shorter(clips, tmp_path):
    hop, squat = clips
    slow = squat.resample(60.0)  # the truth at another rate: resampled to the motion's 120 Hz
    out = save_motion_video(tmp_path / "rs.gif", hop, truth=slow, rate=20)
    frames, delays = _gif_frames(out)
    n = min(hop.n_frames, squat.n_frames)
    assert len(frames) == round(n / hop.rate * 20) and np.all(delays == 50)


def test_decimation_keeps_the_duration(clips, tmp_path):
    _, squat = clips
    out = save_motion_video(tmp_path / "dec.gif", squat, max_frames=12)
    frames, delays = _gif_frames(out)
    assert len(frames) <= 12
    # GIF delays are whole centiseconds: the video lasts the clip ± half a frame's delay
    assert abs(delays.sum() / 1000 - squat.duration) <= delays[0] / 2000 + 1e-9
    full, fd = _gif_frames(save_motion_video(tmp_path / "full.gif", squat))
    assert len(full) > len(frames) and abs(fd.sum() / 1000 - squat.duration) <= fd[0] / 2000 + 1e-9


def test_progress_and_png_strip(clips, tmp_path):
    hop, squat = clips
    seen = []
    save_motion_video(tmp_path / "p.gif", hop, max_frames=5, progress=lambda d, n, s: seen.append((d, n)))
    assert seen[-1] == (5, 5)
    save_motion_video(tmp_path / "one.png", hop)  # the skeleton-frame strip of viz.imu
    strip = np.asarray(Image.open(tmp_path / "one.png").convert("RGB"))
    assert strip.shape[1] > 2 * strip.shape[0]
    save_motion_video(tmp_path / "two.png", hop, truth=squat)  # 5 frames of both
    strip = np.asarray(Image.open(tmp_path / "two.png").convert("RGB"))
    assert strip.shape[1] == 5 * strip.shape[0] and _count(strip, COLORS[1], tol=10) > 500


def test_align_start_puts_the_truth_on_the_motion(clips, tmp_path):
    """A truth turned 90° about z and shifted 3 m is brought back onto the motion by the fit of the
    first frame (align='start') and of every frame ('frame'); align='none' leaves it where it is."""
    from motionfusion import rotations as rot
    from motionfusion.viz.motion import _align, _segments

    hop, _ = clips
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    seg = _segments(hop)
    moved = rot.rotate(q, seg) + np.array([3.0, -1.0, 0.0])
    back = _align(moved, hop, hop, seg, "start")
    assert np.nanmax(np.abs(back - seg)) < 1e-9  # a rigid yaw + shift is undone exactly, in every frame
    assert np.nanmax(np.abs(_align(moved, hop, hop, seg, "frame") - seg)) < 1e-9
    assert np.nanmax(np.abs(_align(moved, hop, hop, seg, "none") - seg)) > 2.0
    # a drift after the first frame stays visible with 'start' and is removed by 'frame'
    drift = moved + np.linspace(0, 1, hop.n_frames)[:, None, None, None] * np.array([0.5, 0.0, 0.0])
    assert abs(np.nanmax(np.abs(_align(drift, hop, hop, seg, "start") - seg)) - 0.5) < 1e-6
    assert np.nanmax(np.abs(_align(drift, hop, hop, seg, "frame") - seg)) < 1e-9


def test_errors_before_any_work(clips, tmp_path):
    hop, _ = clips
    with pytest.raises(ParameterError, match=r"\.gif or \.mp4 or \.png"):
        save_motion_video(tmp_path / "x.avi", hop)
    (tmp_path / "old.gif").write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        save_motion_video(tmp_path / "old.gif", hop)
    assert (tmp_path / "old.gif").read_bytes() == b"keep"
    save_motion_video(tmp_path / "old.gif", hop, force=True, max_frames=3)
    assert Image.open(tmp_path / "old.gif").n_frames == 3
    with pytest.raises(ParameterError, match="max_frames"):
        save_motion_video(tmp_path / "y.gif", hop, max_frames=0)
    with pytest.raises(ParameterError, match="align"):
        save_motion_video(tmp_path / "y.gif", hop, align="sideways")
    assert not (tmp_path / "y.gif").exists() and not (tmp_path / "x.avi").exists()


def test_mp4(clips, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v2 as iio

    hop, _ = clips
    out = save_motion_video(tmp_path / "hop.mp4", hop, max_frames=10)
    r = iio.get_reader(out)
    assert r.count_frames() == 10
    assert abs(r.get_meta_data()["duration"] - hop.duration) < 0.1


def test_mp4_without_the_encoder_is_refused_first(clips, tmp_path, monkeypatch):
    import sys

    from motionfusion.viz.motion import check_video_path

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if the [viewer] extra were missing
    with pytest.raises(ParameterError, match="imageio-ffmpeg"):
        check_video_path(tmp_path / "x.mp4")
    with pytest.raises(ParameterError, match="imageio-ffmpeg"):
        save_motion_video(tmp_path / "x.mp4", clips[0])
    assert not (tmp_path / "x.mp4").exists()
