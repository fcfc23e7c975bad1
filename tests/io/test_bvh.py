"""BVH reader/writer: round trips, a cross-check with bvhio, and bad input."""
import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.asf_amc import read_amc, read_asf, write_amc, write_asf
from motionfusion.io.bvh import read_bvh, write_bvh


@pytest.fixture
def bvh_file(tmp_path, hdm05_bd):
    _, m = hdm05_bd
    p = tmp_path / "kick.bvh"
    write_bvh(p, m)
    return p


def test_amc_bvh_amc_roundtrip_within_0_1_mm(tmp_path, hdm05_bd, bvh_file):
    sk, m = hdm05_bd
    b = read_bvh(bvh_file)
    assert b.n_frames == m.n_frames and b.rate == pytest.approx(120.0)
    idx = [b.skeleton.index(n) for n in sk.names]
    np.testing.assert_allclose(b.joint_positions()[:, idx], m.joint_positions(), atol=1e-4)
    write_asf(tmp_path / "s.asf", sk)
    write_amc(tmp_path / "back.amc", b.retarget(sk))
    back = read_amc(tmp_path / "back.amc", read_asf(tmp_path / "s.asf"))
    err = np.abs(back.tip_positions() - m.tip_positions()).max()
    assert err < 1e-4, err  # 0.1 mm


def test_joint_positions_agree_with_bvhio(bvh_file):
    bvhio = pytest.importorskip("bvhio", reason="bvhio is the peer library (installed by the [peers] extra)")
    root = bvhio.readAsHierarchy(str(bvh_file))
    joints = root.layout()
    m = read_bvh(bvh_file, unit=1.0, up="z")  # the file's own frame and units, as bvhio reports them
    idx = [m.skeleton.index(j.Name) for j, _, _ in joints]
    P = m.joint_positions()
    for f in (0, 40, m.n_frames - 1):
        root.loadPose(f)
        theirs = np.array([list(j.PositionWorld) for j, _, _ in joints])
        np.testing.assert_allclose(P[f, idx], theirs, atol=2e-3)  # bvhio computes in float32 (cm)


def test_units_and_up_axis(bvh_file, hdm05_bd):
    _, m = hdm05_bd
    z = read_bvh(bvh_file, unit=1.0, up="y")
    np.testing.assert_allclose(z.joint_positions(), read_bvh(bvh_file).joint_positions() * 100, atol=1e-9)
    with pytest.raises(ValueError, match="up"):
        read_bvh(bvh_file, up="x")


def _lines(p):
    return p.read_text().splitlines()


def test_short_frame_line(tmp_path, bvh_file):
    lines = _lines(bvh_file)
    i = lines.index("MOTION") + 3 + 4
    lines[i] = " ".join(lines[i].split()[:-2])
    bad = tmp_path / "short.bvh"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"short.bvh:{i + 1}: frame 5 has 94 values, the hierarchy has 96 channels"):
        read_bvh(bad)


def test_truncated_and_non_numeric(tmp_path, bvh_file):
    lines = _lines(bvh_file)
    cut = tmp_path / "cut.bvh"
    cut.write_text("\n".join(lines[:-10]) + "\n")
    with pytest.raises(FormatError, match="truncated"):
        read_bvh(cut)
    i = lines.index("MOTION") + 3
    tok = lines[i].split()
    tok[7] = "1.2.3"
    lines[i] = " ".join(tok)
    bad = tmp_path / "nn.bvh"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"nn.bvh:{i + 1}: non-numeric value '1.2.3' in frame 1"):
        read_bvh(bad)


def test_channel_count_mismatch_in_hierarchy(tmp_path):
    bad = tmp_path / "h.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation\n}\nMOTION\nFrames: 1\n"
                   "Frame Time: 0.01\n0 0\n")
    with pytest.raises(FormatError, match="h.bvh:5: CHANNELS announces 3 channels but lists 2"):
        read_bvh(bad)
