"""BIDS motion reader: real Kiel sample (units wrong in the metadata, duplicated groups) and made-up files."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from motionfusion.errors import FormatError, ParameterError
from motionfusion.io.bids import (G0, DuplicateChannelsWarning, UnitMismatchWarning, detect_unit, parse_units,
                                  read_bids_imu, read_bids_markers, read_bids_motion)

from conftest import HAVE_SHARED, SHARED

KIEL = SHARED / "bids_motion_kiel_sample" / "sub-pp003_task-obstacleHigh_tracksys-"
needs_kiel = pytest.mark.skipif(not (HAVE_SHARED and (SHARED / "bids_motion_kiel_sample").is_dir()),
                                reason="../shared/data/bids_motion_kiel_sample not present")


def _write(d, chans, rows, rate=100.0, header=False):
    d.mkdir(exist_ok=True)
    (d / "r_channels.tsv").write_text("name\ttype\tunits\ttracked_point\tcomponent\n"
                                      + "".join("\t".join(c) + "\n" for c in chans))
    (d / "r_motion.json").write_text(json.dumps({"SamplingFrequency": rate}))
    lines = (["\t".join(c[0] for c in chans)] if header else []) + ["\t".join(map(str, r)) for r in rows]
    (d / "r_motion.tsv").write_text("\n".join(lines) + "\n")
    return d / "r_motion.tsv"


def _acc_chans(tp, unit="m/s^2", kind="ACC"):
    return [(f"{tp}_{kind}_{c}", kind, unit, tp, c) for c in "xyz"]


@needs_kiel
def test_kiel_imu_units_and_duplicates():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = read_bids_motion(str(KIEL) + "imu_motion.tsv")
    cats = {x.category for x in w}
    assert DuplicateChannelsWarning in cats and UnitMismatchWarning in cats
    s = rec.imu
    assert s.n_sensors == 16 and s.fields() == ["acc"]  # ANGVEL and MAGN were copies of ACC
    assert len(rec.dropped) == 32 and rec.units["ACC"] == "g"
    assert s.rate == pytest.approx(199.8746, abs=1e-3) and s.n_samples == 300
    # at (near) rest in gait the specific force averages to gravity: median |a| within 5 % of g
    assert np.median(np.linalg.norm(s.acc, axis=-1)) == pytest.approx(G0, rel=0.05)


@needs_kiel
def test_kiel_markers_mm_to_m():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        mk = read_bids_markers(str(KIEL) + "omc_channels.tsv")
    assert any(x.category is UnitMismatchWarning for x in w)
    assert len(mk.labels) == 53 and mk.positions.shape == (300, 53, 3)
    # ankle marker to knee-level shank markers: a shank is 0.3-0.5 m; heels near the floor
    lank, lheel = mk.get("lAnk"), mk.get("lHeel")
    assert 0.0 < np.nanmedian(lank[:, 2]) < 0.2
    assert np.nanmedian(np.linalg.norm(lank - lheel, axis=1)) < 0.15
    assert np.isnan(mk.positions).any()  # NaN fields stay NaN


@needs_kiel
def test_kiel_units_override_wins():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = read_bids_imu(str(KIEL) + "imu_motion.json", units="ACC=m/s^2")
    assert np.median(np.linalg.norm(s.acc, axis=-1)) == pytest.approx(1.0, rel=0.05)


def test_header_optional_latency_and_no_duplicates(tmp_path):
    chans = [("lat", "LATENCY", "ms", "n/a", "n/a")] + _acc_chans("wrist") + _acc_chans("wrist", "deg/s", "ANGVEL")
    rows = [[10 * k, 0.1, 0.2, 9.8, 1.0 * k, -2.0, 90.0] for k in range(5)]
    for header in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # consistent file: no warning at all
            s = read_bids_imu(_write(tmp_path / str(header), chans, rows, header=header))
        assert s.fields() == ["acc", "gyr"] and s.t == pytest.approx(np.arange(5) * 0.01)
        assert s.gyr[0, 0, 2] == pytest.approx(np.pi / 2)


def test_bad_number_names_line_and_column(tmp_path):
    p = _write(tmp_path, _acc_chans("a"), [[0, 0, 9.8], [0, "x1", 9.8]])
    with pytest.raises(FormatError, match=r"r_motion.tsv:2: column 2 \(a_ACC_y\)"):
        read_bids_motion(p)
    p = _write(tmp_path, _acc_chans("a"), [[0, 0, 9.8], [0, 9.8]])
    with pytest.raises(FormatError, match=r":2: 2 columns"):
        read_bids_motion(p)


def test_units_parse_and_detect():
    assert parse_units("POS=mm") == {"POS": "mm"}
    with pytest.raises(ParameterError):
        parse_units("ACC=furlong")
    with pytest.raises(ParameterError):
        parse_units("FOO=g")
    rng = np.random.default_rng(1)
    body = rng.uniform(-0.3, 0.3, (20, 40, 3)) + [0, 0, 1.0]  # 40 markers on a 1.8 m figure, metres
    body[..., 2] *= 1.0
    assert detect_unit("POS", body) == "m"
    assert detect_unit("POS", body * 1000) == "mm"
    assert detect_unit("MAGN", np.array([[[20e-6, 5e-6, -40e-6]]])) == "T"
    assert detect_unit("ACC", np.array([[[3.0, 0, 0]]])) is None
