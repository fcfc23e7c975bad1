"""A 30 fps BVH (Frame Time 0.0333333 → 30.00003 Hz) renders frame for frame at the camera's 30 Hz:
it was resampled, every frame slerp-blurred and the last one dropped (10 motion frames → 9 depth frames)."""
from pathlib import Path

from motionfusion.body import load
from motionfusion.body.recording import render_recording
from motionfusion.io.formats import load_motion

AMC = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05" / "HDM_dg_06-03_03_120.amc.gz"


def test_rate_within_bvh_rounding_is_not_resampled():
    m = load_motion(AMC)[:40:4]                       # 10 frames
    m.rate = 1 / 0.0333333
    rec = render_recording(m, load(), camera="kinect1-320", noise="none", floor=False, mesh="decimated")
    assert len(rec) == 10 and rec.rate == 30.0
