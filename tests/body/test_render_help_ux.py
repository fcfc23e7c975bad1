"""`render --help` says what --max-frames counts (the motion's frames, not the depth frames)."""
import pytest

from motionfusion.cli import main


def test_render_max_frames_help_names_the_motion_frames(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "first N frames of the motion, at its own rate" in out
