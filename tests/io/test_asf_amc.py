"""ASF/AMC reader and writer on the real HDM05 and CMU data."""
import csv

import numpy as np
import pytest

from conftest import needs_shared
from motionfusion.datasets import bundled
from motionfusion.errors import FormatError
from motionfusion.io.asf_amc import read_amc, read_asf, write_amc, write_asf
from motionfusion.io.c3d import read_c3d


@needs_shared
def test_every_shared_amc_loads_against_its_asf(shared):
    rows = list(csv.DictReader(open(shared / "mocap_hdm05_cut" / "labels.csv")))
    assert len(rows) == 110
    skels = {}
    for r in rows:
        sk = skels.setdefault(r["asf"], read_asf(shared / "mocap_hdm05_cut" / r["asf"]))
        m = read_amc(shared / "mocap_hdm05_cut" / r["file"], sk)
        assert m.n_frames == int(r["n_frames"]), r["file"]
        assert m.channels.shape[1] == 62 and np.all(np.isfinite(m.channels))
        # z is up and in metres: the body's lowest point is the floor (±15 cm), the head above it
        tips = m.tip_positions()
        floor = np.percentile(tips[..., 2].min(axis=1), 5)
        assert -0.15 < floor < 0.15, (r["file"], floor)
        if r["hdm05_class"] != "lieDownFloor":
            assert tips[:, m.skeleton.index("head"), 2].max() > 1.3, r["file"]  # stands up at some point
    cmu = shared / "mocap_cmu_exercises"
    sk = read_asf(cmu / "13.asf")
    frames = {"13_29": 4592, "13_30": 2465, "13_31": 3017, "13_39": 351}
    for name, n in frames.items():
        m = read_amc(cmu / f"{name}.amc", sk)
        assert m.n_frames == n
        assert np.all(np.isfinite(m.joint_positions()))


def test_units_and_axes():
    sk = read_asf(bundled("hdm05", "asf", "HDM_dg.asf.gz"))
    assert sk.meta["asf"]["unit_m"] == pytest.approx(0.0254 / 0.45)
    q, p = sk.forward_kinematics(sk.zero_pose())
    tips = sk.tip_positions(q, p)[0]
    height = tips[:, 2].max() - tips[:, 2].min()
    assert height > 1.5 and height < 2.0  # an adult in T-pose, z is up
    # ASF y-up maps to z-up: head above pelvis along +z
    assert tips[sk.index("head"), 2] > tips[sk.index("lfemur"), 2] + 0.8


def test_fk_against_c3d_markers_in_every_frame():
    """Pins axis order, units and frames (data README §2: 45–76 mm means, hundreds for wrong conventions)."""
    root = bundled("hdm05")
    m = read_amc(root / "HDM_dg_06-03_03_120.amc.gz", read_asf(root / "asf" / "HDM_dg.asf.gz"))
    mk = read_c3d(root / "HDM_dg_06-03_03_120.c3d")
    assert m.n_frames == mk.n_frames == 202
    tips = m.tip_positions()
    for bone, marker, mean_lo, mean_hi in [("lfemur", "LKNE", 40, 80), ("rfemur", "RKNE", 40, 90),
                                           ("ltibia", "LANK", 35, 70), ("rtibia", "RANK", 35, 70),
                                           ("lhumerus", "LELB", 40, 80), ("rhumerus", "RELB", 40, 80)]:
        d = np.linalg.norm(tips[:, m.skeleton.index(bone)] - mk.get(marker), axis=1) * 1000
        assert mean_lo < d.mean() < mean_hi, (bone, d.mean())
        assert d.max() < 120, (bone, d.max())  # every frame within a few centimetres (skin marker)


def _clip_text():
    import gzip

    return gzip.open(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), "rt", errors="replace").read()


@pytest.fixture
def skel():
    return read_asf(bundled("hdm05", "asf", "HDM_bd.asf.gz"))


def test_truncated_amc_names_file_frame_and_missing_bones(tmp_path, skel):
    lines = _clip_text().splitlines()
    cut = tmp_path / "cut.amc"
    cut.write_text("\n".join(lines[: 3 + 30 * 5 + 12]) + "\n")  # stop inside frame 6
    with pytest.raises(FormatError) as e:
        read_amc(cut, skel)
    msg = str(e.value)
    assert "cut.amc" in msg and "frame 6" in msg and "truncated" in msg and "missing" in msg


def _corrupt(tmp_path, name, bone, edit):
    """The bundled kick clip with the first line of ``bone`` replaced by ``edit(line)``; (path, line number)."""
    lines = _clip_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(bone + " "))
    lines[i] = edit(lines[i])
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p, i + 1


def test_bone_line_with_too_few_values(tmp_path, skel):
    bad, ln = _corrupt(tmp_path, "few.amc", "lfemur", lambda s: " ".join(s.split()[:-1]))
    with pytest.raises(FormatError, match=rf"few.amc:{ln}: bone 'lfemur' has 2 values, expected 3"):
        read_amc(bad, skel)


def test_non_numeric_token(tmp_path, skel):
    bad, ln = _corrupt(tmp_path, "nan.amc", "rtibia", lambda s: "rtibia abc")
    with pytest.raises(FormatError, match=rf"nan.amc:{ln}: non-numeric value 'abc'"):
        read_amc(bad, skel)


def test_unknown_bone_and_not_an_asf(tmp_path, skel):
    bad, _ = _corrupt(tmp_path, "bone.amc", "rtibia", lambda s: "rshin 10")
    with pytest.raises(FormatError, match="bone 'rshin' has no DOFs"):
        read_amc(bad, skel)
    junk = tmp_path / "x.asf"
    junk.write_text("hello\n")
    with pytest.raises(FormatError, match="not an ASF"):
        read_asf(junk)


def test_write_read_roundtrip(tmp_path, skel):
    m = read_amc(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"), skel)
    write_asf(tmp_path / "s.asf", skel)
    write_amc(tmp_path / "m.amc", m)
    back = read_amc(tmp_path / "m.amc", read_asf(tmp_path / "s.asf"))
    np.testing.assert_allclose(back.joint_positions(), m.joint_positions(), atol=1e-6)  # 6 decimals in file
    with pytest.raises(FileExistsError):
        write_amc(tmp_path / "m.amc", m)  # no silent overwrite


def test_frame_rate_from_file_names():
    from motionfusion.io.formats import rate_from_name

    assert rate_from_name("HDM_bd_squat1Reps_001_120.amc.gz") == 120.0
    assert rate_from_name("HDM_dg_06-03_03_120.amc") == 120.0
    assert rate_from_name("x/HDM_tr_kick_007_60.amc") == 60.0
    # CMU: the number is the trial, not a rate
    assert rate_from_name("13_39.amc") == 120.0 and rate_from_name("13_29.amc", default=60.0) == 60.0


def test_absurd_value_names_file_line_and_channel(tmp_path, skel):
    bad, ln = _corrupt(tmp_path, "big.amc", "rtibia", lambda s: "rtibia 1e30")
    with pytest.raises(FormatError, match=rf"big.amc:{ln}: channel rtibia.rx of frame 1 is 1e\+30 \(1e\+30°\), "
                                          r"physically impossible \(accepted: \|translation\| ≤ 10000 m, \|angle\| ≤ 1e\+06°\)"):
        read_amc(bad, skel)
    bad, ln = _corrupt(tmp_path, "far.amc", "root", lambda s: "root 1e9 0 0 0 0 0")  # 1e9 units = 5.6e7 m
    with pytest.raises(FormatError, match=rf"far.amc:{ln}: channel root.tx of frame 1 is 1e\+09 \(5.64e\+07 m\), physically impossible"):
        read_amc(bad, skel)


@pytest.mark.parametrize("rate", [0, -1, float("nan"), float("inf")])
def test_rate_must_be_positive(rate, skel):
    from motionfusion.errors import ParameterError
    from motionfusion.io.formats import load_motion

    amc = bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz")
    with pytest.raises(ParameterError, match="rate"):
        read_amc(amc, skel, rate=rate)
    with pytest.raises(ParameterError, match="rate"):
        load_motion(amc, rate=rate)  # 0 used to mean "from the name": silently 120 Hz


@pytest.mark.parametrize("new, what", [("1", "repeats a frame number"), ("7", "skips 4 frame"), ("2", "repeats")])
def test_frame_numbers_must_be_consecutive(tmp_path, skel, new, what):
    lines = _clip_text().splitlines()
    i = [k for k, ln in enumerate(lines) if ln.strip() == "3"][0]  # frame 3's number line
    lines[i] = new
    bad = tmp_path / "dup.amc"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"dup.amc:{i + 1}: frame number {new} after frame 2 .*{what}"):
        read_amc(bad, skel)


def _clip_csv(tmp_path, rows):
    p = tmp_path / "clips.csv"
    p.write_text("file,asf,label\n" + "".join(f"{a},{b},x\n" for a, b in rows))
    return p


def test_clip_list_with_another_actors_skeleton_warns(tmp_path):
    import warnings

    from motionfusion.retrieval.database import read_clip_list

    amc = bundled("hdm05", "amc")
    asf = bundled("hdm05", "asf")
    bd, dg = amc / "HDM_bd_kickLFront1Reps_001_120.amc.gz", amc / "HDM_dg_squat1Reps_025_120.amc.gz"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the right skeletons: silent
        read_clip_list(_clip_csv(tmp_path, [(bd, asf / "HDM_bd.asf.gz"), (dg, asf / "HDM_dg.asf.gz")]), "label")
        read_clip_list(bundled("hdm05", "clips.csv"), "hdm05_class")  # the bundled list, 5 actors
    dg2 = amc / "HDM_dg_hopBothLegs1hops_022_120.amc.gz"
    with pytest.warns(UserWarning) as rec:
        read_clip_list(_clip_csv(tmp_path, [(bd, asf / "HDM_dg.asf.gz"), (dg, asf / "HDM_dg.asf.gz"),
                                            (dg2, asf / "HDM_dg.asf.gz")]), "label")
    msgs = [str(w.message) for w in rec]
    assert any("HDM_bd_kickLFront1Reps_001_120.amc.gz: the clip list gives skeleton HDM_dg.asf.gz, but the file "
               "name says actor 'HDM_bd'" in m for m in msgs), msgs
    assert any("1 clip(s) listed with HDM_dg.asf.gz name another skeleton in their '#!OML:ASF' line (bastian.asf, "
               "the other 2: daniel.asf)" in m for m in msgs), msgs
    # a custom-named ASF: only the header check can tell
    own = tmp_path / "bastian_skeleton.asf"
    own.write_bytes(__import__("gzip").open(asf / "HDM_bd.asf.gz").read())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_clip_list(_clip_csv(tmp_path, [(bd, own)]), "label")
