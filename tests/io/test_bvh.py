"""BVH reader/writer: round trips, a cross-check with bvhio, and bad input."""
from pathlib import Path

import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.asf_amc import read_amc, read_asf, write_amc, write_asf
from motionfusion.io.bvh import read_bvh, write_bvh

from conftest import SHARED, needs_shared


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


DATA = Path(__file__).parent / "data"
BANDAI = SHARED / "mocap_bandai_namco_1" / "data"
FIXTURES = ["mixamo_style.bvh", "cmu_pymo_style.bvh", "odd_channels.bvh"]
# one file per kind of content and style, all three actors' proportions appear
BANDAI_FILES = ["dataset-1_bow_active_001.bvh", "dataset-1_walk_musical_001.bvh", "dataset-1_dash_proud_001.bvh",
                "dataset-1_punch_normal_002.bvh", "dataset-1_walk-back_angry_001.bvh"]
EPS32 = np.finfo(np.float32).eps


def _bvhio_positions(path, frames):
    """bvhio's world joint positions (file units) and its joint order."""
    bvhio = pytest.importorskip("bvhio", reason="bvhio is the peer library (installed by the [peers] extra)")
    root = bvhio.readAsHierarchy(str(path))
    joints = root.layout()
    out = []
    for f in frames:
        root.loadPose(f)
        out.append([list(j.PositionWorld) for j, _, _ in joints])
    return np.array(out, dtype=float), [j.Name for j, _, _ in joints], max(d for _, _, d in joints) + 1


def _check_against_bvhio(path, unit=0.01, every=1):
    m = read_bvh(path, unit=unit, up="z")  # the file's own axes, as bvhio reports them
    frames = list(range(0, m.n_frames, every))
    theirs, names, depth = _bvhio_positions(path, frames)
    ours = m.joint_positions()[frames][:, [m.skeleton.index(n) for n in names]]
    # bvhio computes in float32 (glm.vec3) in file units: a few float32 ulps of the largest
    # coordinate per level of the chain; 1e-6 m is the floor asked for
    tol = max(1e-6, 2 * depth * EPS32 * np.abs(theirs).max() * unit)
    err = np.abs(ours - theirs * unit).max()
    assert err < tol, (path.name, err, tol)
    return err


def test_joint_positions_agree_with_bvhio(bvh_file):
    _check_against_bvhio(bvh_file, every=40)


@pytest.mark.parametrize("name", FIXTURES)
def test_bvh_families_agree_with_bvhio(name):
    """Mixamo (non-zero ROOT OFFSET, position channels = absolute hips position), CMU/PyMO and
    odd channel orders (positions after rotations, one position channel, non-root positions)."""
    _check_against_bvhio(DATA / name)


@needs_shared
@pytest.mark.parametrize("name", BANDAI_FILES)
def test_bandai_namco_agrees_with_bvhio(name):
    _check_against_bvhio(BANDAI / name, every=5)


@needs_shared
def test_bandai_namco_body_is_human_sized():
    """Six channels per joint: positions replace the offsets (added, every bone doubled: 2.8 m)."""
    m = read_bvh(BANDAI / "dataset-1_walk_musical_001.bvh")
    sk, P = m.skeleton, m.joint_positions()
    toes = P[:, [sk.index("Toes_L"), sk.index("Toes_R")], 2]
    head = P[:, sk.index("Head"), 2] - toes.min(axis=1)
    assert 1.2 < head.max() < 1.8, head.max()  # head joint above the toes, an adult
    assert -0.02 < toes.min() < 0.1, toes.min()  # toes at the floor, not 0.36 m above it


def test_mixamo_root_offset_does_not_shift_the_body():
    """ROOT OFFSET = hips rest height, channels = hips absolute position: the hips are where the
    channels say (added, the figure floats a metre up)."""
    path = DATA / "mixamo_style.bvh"
    m = read_bvh(path, up="z", unit=0.01)
    lines = path.read_text().splitlines()
    first = lines.index("MOTION") + 3
    x, y, z = (float(v) * 0.01 for v in lines[first].split()[:3])
    np.testing.assert_allclose(m.joint_positions()[0, 0], [x, y, z], atol=1e-12)


@pytest.mark.parametrize("name", FIXTURES + [pytest.param(f"bandai:{BANDAI_FILES[0]}", marks=needs_shared)])
def test_write_what_we_read_round_trip(tmp_path, name):
    path = BANDAI / name.split(":", 1)[1] if name.startswith("bandai:") else DATA / name
    m = read_bvh(path)
    write_bvh(tmp_path / "out.bvh", m)
    back = read_bvh(tmp_path / "out.bvh")
    assert back.skeleton.names == m.skeleton.names
    # printed with 6 decimals: 1e-6 cm and 1e-6 degree over a ≤ 3 m lever
    np.testing.assert_allclose(back.joint_positions(), m.joint_positions(), atol=1e-7)
    np.testing.assert_allclose(back.tip_positions(), m.tip_positions(), atol=1e-7)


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


def test_absurd_values_name_file_line_and_channel(tmp_path):
    lines = (DATA / "odd_channels.bvh").read_text().splitlines()
    i = lines.index("MOTION") + 3 + 2  # frame 3
    for col, chan, si in ((1, "root Yposition", r"1e\+28 m"), (9, "neck Zrotation", r"1e\+30°")):
        tok = lines[i].split()
        tok[col] = "1e30"
        bad = tmp_path / "big.bvh"
        bad.write_text("\n".join(lines[:i] + [" ".join(tok)] + lines[i + 1:]) + "\n")
        with pytest.raises(FormatError, match=rf"big.bvh:{i + 1}: channel {chan} of frame 3 is 1e\+30 \({si}\), "
                                              r"physically impossible \(accepted: \|translation\| ≤ 10000 m"):
            read_bvh(bad)
    tok = lines[i].split()
    tok[4] = "inf"
    bad.write_text("\n".join(lines[:i] + [" ".join(tok)] + lines[i + 1:]) + "\n")
    with pytest.raises(FormatError, match=rf"big.bvh:{i + 1}: non-finite value in frame 3, channel root Xrotation"):
        read_bvh(bad)


@pytest.mark.parametrize("unit", [0, -1, float("nan")])
def test_bvh_unit_must_be_positive(unit, tmp_path):
    from motionfusion.errors import ParameterError
    from motionfusion.io.formats import load_motion

    with pytest.raises(ParameterError, match="bvh-unit"):
        read_bvh(DATA / "odd_channels.bvh", unit=unit)
    with pytest.raises(ParameterError, match="bvh-unit"):
        load_motion(DATA / "odd_channels.bvh", bvh_unit=unit)
    with pytest.raises(ParameterError, match="bvh-unit"):
        write_bvh(tmp_path / "x.bvh", read_bvh(DATA / "odd_channels.bvh"), unit=unit)


@pytest.mark.parametrize("argv", [["--bvh-unit", "0"], ["--bvh-unit", "-1"], ["--bvh-unit", "nan"], ["--rate", "0"]])
def test_cli_bad_units_and_rates_exit_2(argv, tmp_path, capsys):
    from motionfusion.cli import main

    src = DATA / "odd_channels.bvh" if argv[0] == "--bvh-unit" else bundled_amc()
    code = main(["convert", str(src), str(tmp_path / "o.bvh"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and argv[0].lstrip("-").split("-")[-1] in err and "Traceback" not in err
    assert not (tmp_path / "o.bvh").exists()


def bundled_amc():
    from motionfusion.datasets import bundled

    return bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")


def test_frames_line_smaller_than_the_data_is_an_error(tmp_path):
    lines = (DATA / "odd_channels.bvh").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("Frames:"))
    lines[k] = "Frames: 4"  # 6 frame lines follow
    bad = tmp_path / "few.bvh"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"few.bvh:{k + 7}: 'Frames: 4' \(line {k + 1}\) announces fewer frames "
                                          r"than the file holds: 2 more line\(s\)"):
        read_bvh(bad)


def _bvhio_semantics_fk(path, frames):
    """bvhio's reading of a BVH in float64 (its own code computes in float32): the hierarchy from
    bvhio's parser, numbers re-read from the text. Per joint, the local translation starts at the
    OFFSET and each position channel overwrites its component; the rotation is the listed Euler
    order, intrinsic; world = parent ∘ local. Returns (F, J, 3) world positions and joint names."""
    bvhio = pytest.importorskip("bvhio", reason="bvhio is the peer library (installed by the [peers] extra)")
    from scipy.spatial.transform import Rotation

    text = path.read_text().splitlines()
    offsets = iter([np.array(ln.split()[1:4], dtype=float) for ln in text if ln.split()[:1] == ["OFFSET"]])
    first = next(i for i, ln in enumerate(text) if ln.strip().lower().startswith("frame time")) + 1
    data = np.array([ln.split() for ln in text[first:] if ln.strip()], dtype=float)[frames]
    root = bvhio.readAsBvh(str(path), loadKeyFrames=False).Root
    joints = []

    def walk(j, parent):
        k = len(joints)
        joints.append((j, parent, next(offsets)))
        for c in j.Children:
            walk(c, k)
        if not j.Children:
            next(offsets)  # its End Site

    walk(root, -1)
    F, J = len(frames), len(joints)
    R = np.empty((F, J, 3, 3))
    P = np.empty((F, J, 3))
    col = 0
    for k, (j, parent, off) in enumerate(joints):
        t = np.tile(off, (F, 1))
        order, ang = "", []
        for ch in j.Channels:
            v = data[:, col]
            col += 1
            if ch.endswith("position"):
                t[:, "XYZ".index(ch[0])] = v
            else:
                order += ch[0]
                ang.append(v)
        Rl = Rotation.from_euler(order, np.stack(ang, 1), degrees=True).as_matrix() if order else np.tile(np.eye(3), (F, 1, 1))
        if parent < 0:
            R[:, k], P[:, k] = Rl, t
        else:
            R[:, k] = R[:, parent] @ Rl
            P[:, k] = P[:, parent] + np.einsum("fij,fj->fi", R[:, parent], t)
    return P, [j.Name for j, _, _ in joints]


@pytest.mark.parametrize("name", FIXTURES + [pytest.param(f"bandai:{n}", marks=needs_shared) for n in BANDAI_FILES])
def test_joint_positions_match_bvhio_semantics_in_float64(name):
    """Within 1e-9 m of bvhio's reading computed in float64 (bvhio itself stays within float32)."""
    path = BANDAI / name.split(":", 1)[1] if name.startswith("bandai:") else DATA / name
    m = read_bvh(path, unit=0.01, up="z")
    frames = np.arange(0, m.n_frames, 3)
    P, names = _bvhio_semantics_fk(path, frames)
    ours = m.joint_positions()[frames][:, [m.skeleton.index(n) for n in names]]
    err = np.abs(ours - P * 0.01).max()
    assert err < 1e-9, err
