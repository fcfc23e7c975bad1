"""reconstruct / evaluate-motion --preview: stick-figure videos of the result (and its truth) from the CLI."""
from __future__ import annotations

import numpy as np
from PIL import Image

from motionfusion.cli import main
from motionfusion.viz.motion import COLORS

from test_reconstruction_cli import files  # noqa: F401  (the small knowledge base + simulated IMUs)


def _has(frame, colour, tol=40, n=200):
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(frame.astype(int) - rgb) <= tol, axis=-1))) > n


def _check_decimated(im, max_frames, seconds):
    """A clip longer than ``max_frames`` video frames: (nearly) that many frames, and the video
    still lasts as long as the motion (to one frame delay)."""
    delays = []
    for k in range(im.n_frames):
        im.seek(k)
        delays.append(im.info["duration"])
    assert 0.9 * max_frames <= im.n_frames <= max_frames, im.n_frames
    assert abs(sum(delays) / 1000.0 - seconds) <= max(delays) / 1000.0, (sum(delays), seconds)


def test_reconstruct_and_evaluate_previews(files, tmp_path, capsys):  # noqa: F811
    d, amc, asf = files
    rec, gif = tmp_path / "rec.bvh", tmp_path / "rec.gif"
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "--features", "ghat",
                 "--skeleton", str(amc), "--asf", str(asf), "-o", str(rec), "--preview", str(gif),
                 "--preview-frames", "20", "--format", "json"]) == 0
    assert f"wrote {gif}" in capsys.readouterr().err
    from motionfusion.io.formats import load_motion

    T = load_motion(str(rec)).duration
    assert T * 25 > 20  # the default 25 Hz video would need more than 20 frames: decimated
    im = Image.open(gif)
    _check_decimated(im, 20, T)
    im.seek(im.n_frames // 2)
    assert _has(np.asarray(im.convert("RGB")), COLORS[0])
    cmp = tmp_path / "cmp.gif"
    assert main(["evaluate-motion", str(rec), "--truth", str(amc), "--asf", str(asf), "--preview", str(cmp),
                 "--preview-frames", "10", "--format", "json"]) == 0
    im = Image.open(cmp)
    _check_decimated(im, 10, T)  # motion and truth span the same take
    im.seek(im.n_frames - 1)
    last = np.asarray(im.convert("RGB"))
    assert _has(last, COLORS[0]) and _has(last, COLORS[1])  # the reconstruction and the truth
    # the PNG strip of both
    assert main(["evaluate-motion", str(rec), "--truth", str(amc), "--asf", str(asf),
                 "--preview", str(tmp_path / "cmp.png"), "--preview-align", "frame"]) == 0
    assert Image.open(tmp_path / "cmp.png").size[0] == 5 * Image.open(tmp_path / "cmp.png").size[1]


def test_preview_errors_exit_2_before_the_work(files, tmp_path, capsys):  # noqa: F811
    d, amc, asf = files
    rec = tmp_path / "r.bvh"
    # a wrong extension: refused before the reconstruction (no motion written)
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "-o", str(rec),
                 "--preview", str(tmp_path / "r.avi")]) == 2
    assert ".gif or .mp4 or .png" in capsys.readouterr().err and not rec.exists()
    # an existing preview without --force
    (tmp_path / "old.gif").write_bytes(b"keep")
    assert main(["reconstruct", str(d / "imu.h5"), "--db", str(d / "kb.h5"), "-o", str(rec),
                 "--preview", str(tmp_path / "old.gif")]) == 2
    assert "exists" in capsys.readouterr().err and not rec.exists()
    assert main(["evaluate-motion", str(amc), "--asf", str(asf), "--truth", str(amc),
                 "--preview", str(tmp_path / "old.gif")]) == 2
    assert "exists" in capsys.readouterr().err and (tmp_path / "old.gif").read_bytes() == b"keep"
    # marker truth has no skeleton to draw
    assert main(["evaluate-motion", str(amc), "--asf", str(asf), "--truth", str(d / "m.c3d"),
                 "--marker-map", "map.json", "--preview", str(tmp_path / "m.gif")]) == 2
    assert "marker truth" in capsys.readouterr().err and not (tmp_path / "m.gif").exists()
