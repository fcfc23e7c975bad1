import warnings

import numpy as np
import pytest

from motionfusion.datasets import bundled
from motionfusion.errors import FormatError
from motionfusion.io.c3d import MissingMarkerWarning, read_c3d


def test_read_hdm05_c3d():
    mk = read_c3d(bundled("hdm05", "HDM_dg_06-03_03_120.c3d"))
    assert mk.rate == 120.0 and mk.n_frames == 202 and len(mk.labels) == 44
    assert mk.labels[3] == "Daniel:LFHD"
    # mm → m, z-up: pelvis markers ≈ 1.03 m, head markers ≈ 1.76 m (data README §2)
    assert np.nanmean(mk.get("LFWT")[:, 2]) == pytest.approx(1.03, abs=0.05)
    assert np.nanmean(mk.get("LFHD")[:, 2]) == pytest.approx(1.76, abs=0.06)
    assert not np.isnan(mk.positions[:, 3:]).any()


def test_missing_markers_become_nan_with_warning(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, 2, 10)) * 500.0
    pts[3] = 1
    pts[:3, 1, 4:7] = np.nan  # marker B lost for 3 frames
    c["data"]["points"] = pts
    path = tmp_path / "gap.c3d"
    c.write(str(path))
    with pytest.warns(MissingMarkerWarning, match=r"gap.c3d: missing marker samples set to NaN: B \(3 frames\)"):
        mk = read_c3d(path)
    assert np.isnan(mk.get("B")[4:7]).all() and np.isfinite(mk.get("B")[[0, 3, 7]]).all()
    np.testing.assert_allclose(mk.get("A"), 0.5)


def test_truncated_c3d(tmp_path):
    src = bundled("hdm05", "HDM_dg_06-03_03_120.c3d").read_bytes()
    p = tmp_path / "cut.c3d"
    p.write_bytes(src[: len(src) // 3])
    with pytest.raises(FormatError, match=r"cut.c3d: header announces 202 frames, the file holds \d+ \(\d+ bytes; truncated"):
        read_c3d(p)


def test_not_a_c3d(tmp_path):
    p = tmp_path / "x.c3d"
    p.write_bytes(b"nope" * 10)
    with pytest.raises(FormatError, match="x.c3d"):
        read_c3d(p)
    with pytest.raises(FormatError, match="no such file"):
        read_c3d(tmp_path / "missing.c3d")


def _write(path, labels=("A", "B", "C"), units=("mm",), n=10, analog=False, edit=None, pts=None):
    """A small C3D written by ezc3d itself, reproducing one layout seen in the wild."""
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = list(units)
    if pts is None:
        pts = np.ones((4, len(labels), n))
        pts[:3] = np.random.default_rng(0).normal(size=(3, len(labels), n)) * 300 + 900
    c["data"]["points"] = pts
    if analog:
        c["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
        c["parameters"]["ANALOG"]["LABELS"]["value"] = ("EMG1", "EMG2", "EMG3")
        c["data"]["analogs"] = np.zeros((1, 3, n * 10))
    if edit:
        edit(c)
    c.write(str(path))
    return path


@pytest.mark.parametrize("units", [[], [""]])
def test_empty_point_units_read_as_mm_with_a_warning(tmp_path, units):
    """BTK's dynamic.C3D / phasespace_sample.c3d have an empty POINT:UNITS (was an IndexError)."""
    p = _write(tmp_path / "empty.c3d", units=units)
    with pytest.warns(UserWarning, match=r"empty.c3d: POINT:UNITS is empty; reading the points as mm"):
        mk = read_c3d(p)
    assert mk.meta["units"] == "mm" and 0.2 < np.nanmean(mk.positions) < 1.5
    pts = np.ones((4, 3, 10))
    pts[:3] = np.random.default_rng(1).normal(size=(3, 3, 10)) * 0.3 + 0.9  # plainly metres
    with pytest.warns(UserWarning, match="reading the points as m "):
        mk = read_c3d(_write(tmp_path / "empty_m.c3d", units=units, pts=pts))
    np.testing.assert_allclose(mk.positions, np.transpose(pts[:3], (2, 1, 0)))
    np.testing.assert_allclose(read_c3d(p, units="cm").positions * 10, read_c3d(p, units="mm").positions * 100)


@pytest.mark.parametrize("text, unit", [("mete", "m"), ("meters", "m"), ("mill", "mm"), ("cent", "cm"), ("MM", "mm")])
def test_truncated_unit_words(tmp_path, text, unit):
    p = _write(tmp_path / "u.c3d", units=[text])
    mk = read_c3d(p)
    assert mk.meta["units"] == unit
    scale = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}[unit]
    assert np.nanmean(mk.positions) == pytest.approx(np.mean(np.random.default_rng(0).normal(size=(3, 3, 10)) * 300
                                                             + 900) * scale)
    with pytest.raises(FormatError, match="POINT:UNITS is 'furlong'"):
        read_c3d(_write(tmp_path / "f.c3d", units=["furlong"]))


def test_model_outputs_are_not_markers(tmp_path):
    def edit(c):
        c.add_parameter("POINT", "ANGLES", ["LKneeAngles", "RKneeAngles"])
        c.add_parameter("POINT", "POWERS", ["LHipPower"])
    p = _write(tmp_path / "pig.c3d", labels=("LASI", "LKneeAngles", "RASI", "RKneeAngles", "LHipPower", "LKNE"),
               edit=edit)
    mk = read_c3d(p)
    assert mk.labels == ["LASI", "RASI", "LKNE"]
    assert mk.meta["model_outputs"] == ["LKneeAngles", "RKneeAngles", "LHipPower"]
    assert mk.positions.shape == (10, 3, 3)


def test_y_up_lab(tmp_path):
    pts = np.ones((4, 2, 10))
    pts[:3, 0] = np.array([100.0, 1700.0, 200.0])[:, None]  # head: high y
    pts[:3, 1] = np.array([120.0, 50.0, 210.0])[:, None]  # foot
    p = _write(tmp_path / "yup.c3d", labels=("HEAD", "FOOT"), pts=pts)
    mk = read_c3d(p, up="y")
    np.testing.assert_allclose(mk.get("HEAD")[0], [0.2, 0.1, 1.7])  # (x, y, z) → (z, x, y)
    assert mk.get("HEAD")[0, 2] - mk.get("FOOT")[0, 2] == pytest.approx(1.65)
    np.testing.assert_allclose(read_c3d(p, up="x").get("HEAD")[0], [1.7, 0.2, 0.1])
    with pytest.raises(ValueError, match="c3d-up"):
        read_c3d(p, up="w")

    def screen(c):
        c.add_parameter("POINT", "X_SCREEN", ["+X"])
        c.add_parameter("POINT", "Y_SCREEN", ["+Y"])
    q = _write(tmp_path / "yscreen.c3d", labels=("HEAD", "FOOT"), pts=pts, edit=screen)
    with pytest.warns(UserWarning, match=r"Y_SCREEN points along y — a y-up lab\? read as z-up; pass up='y'"):
        read_c3d(q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_c3d(q, up="y")


def test_truncation_from_the_data_size_with_analog_channels(tmp_path):
    """The data block is (4·points + analog samples) × 4 bytes per frame (float storage): a full
    file with analog channels or an unpadded last block is not truncated; a short one is."""
    p = _write(tmp_path / "an.c3d", analog=True)
    assert read_c3d(p).n_frames == 10
    raw = p.read_bytes()
    bpf = (4 * 3 + 30) * 4
    start = (raw[16] + 256 * raw[17] - 1) * 512
    exact = tmp_path / "exact.c3d"
    exact.write_bytes(raw[: start + 10 * bpf])  # no padding after the last frame
    assert read_c3d(exact).n_frames == 10
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(raw[: start + 10 * bpf - 1])
    with pytest.raises(FormatError, match=r"cut.c3d: header announces 10 frames, the file holds 9"):
        read_c3d(cut)


def test_big_or_foreign_files_fail_fast_or_say_they_read(tmp_path, monkeypatch):
    junk = tmp_path / "big.c3d"
    junk.write_bytes(b"\0" * 3_000_000)
    with pytest.raises(FormatError, match=r"big.c3d: not a C3D file: header byte 2 is 0x00"):
        read_c3d(junk)  # refused from the header, before ezc3d parses 3 MB
    import motionfusion.io.c3d as c3d_mod

    monkeypatch.setattr(c3d_mod, "_BIG_FILE", 100)
    seen = []
    read_c3d(_write(tmp_path / "ok.c3d"), progress=lambda d, n, s: seen.append(s))
    assert seen and seen[0].startswith("reading ") and "ok.c3d" in seen[0]


def _as_int_storage(float_c3d: bytes, n_points: int, n_frames: int, scale: float = 0.1) -> bytes:
    """The same points stored as 16-bit integers (POINT:SCALE > 0), the older C3D layout ezc3d
    reads but does not write: header and POINT:SCALE set to ``scale``, x y z / scale, residual word 1."""
    import struct

    raw = bytearray(float_c3d)
    start = (struct.unpack("<H", raw[16:18])[0] - 1) * 512
    j = raw.find(b"\x01SCALE", 512) + 1  # POINT (group 1) : SCALE, a float after name, offset, type, dims
    assert raw[j - 2] in (5, 0xFB)
    raw[j + 9:j + 13] = struct.pack("<f", scale)
    raw[12:16] = struct.pack("<f", scale)
    data = np.frombuffer(bytes(raw[start:start + n_frames * n_points * 16]), dtype="<f4").reshape(n_frames, n_points, 4)
    ints = np.empty((n_frames, n_points, 4), dtype="<i2")
    ints[..., :3] = np.round(data[..., :3] / scale)
    ints[..., 3] = 1
    return bytes(raw[:start]) + ints.tobytes()


def test_truncation_with_integer_storage(tmp_path):
    """2-byte integers per value: a complete file must not look truncated (4-byte reasoning would
    say it holds half the frames), one byte short must."""
    p = _write(tmp_path / "f.c3d")
    body = _as_int_storage(p.read_bytes(), 3, 10)
    full = tmp_path / "int.c3d"
    full.write_bytes(body)  # unpadded: ends with the last frame
    a, b = read_c3d(p), read_c3d(full)
    assert b.n_frames == 10
    np.testing.assert_allclose(b.positions, a.positions, atol=0.05e-3)  # 0.1 mm integer steps
    cut = tmp_path / "intcut.c3d"
    cut.write_bytes(body[:-1])
    with pytest.raises(FormatError, match=r"intcut.c3d: header announces 10 frames, the file holds 9"):
        read_c3d(cut)


def test_info_takes_the_c3d_up_axis(tmp_path, capsys):
    import json

    from motionfusion.cli import main

    pts = np.ones((4, 2, 10))
    pts[:3, 0] = np.array([100.0, 1700.0, 200.0])[:, None]
    pts[:3, 1] = np.array([120.0, 50.0, 210.0])[:, None]
    p = _write(tmp_path / "yup.c3d", labels=("HEAD", "FOOT"), pts=pts)
    assert main(["info", str(p), "--c3d-up", "y", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)[0]
    assert d["markers"] == 2 and d["frames"] == 10 and d["lab_up_axis"] == "y"
    assert d["height_range_m"] == pytest.approx(1.65)  # head above foot once y is the vertical
    assert main(["info", str(p), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["height_range_m"] == pytest.approx(0.01)
    with pytest.raises(SystemExit):
        main(["info", str(p), "--c3d-up", "w"])  # argparse: not a choice
