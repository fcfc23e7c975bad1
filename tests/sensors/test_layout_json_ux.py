"""A hand-written layout JSON with a wrong entry is a FormatError naming the file and the entry."""
import json
from pathlib import Path

import pytest

from motionfusion.errors import FormatError
from motionfusion.io.formats import load_motion
from motionfusion.sensors.layouts import layout

AMC = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05" / "HDM_dg_06-03_03_120.amc.gz"


@pytest.fixture(scope="module")
def skeleton():
    return load_motion(AMC)[:2].skeleton


@pytest.mark.parametrize("sensors, match", [
    (5, r'"sensors": expected a list'),                                   # was TypeError (exit 1)
    ([3], r'"sensors"\[0\]: expected an object with a "bone"'),
    ([{"bone": "forearm_l", "along": "x"}], r'"along" must be a number'),  # was ValueError (exit 1)
    ([{"bone": "forearm_l", "x": "sideways"}], r'"x" .* must be "bone", "up"'),
    ([{"bone": "forearm_l", "offset": [1, 2]}], r'"offset" must be \[x, y, z\]'),  # was a broadcast error
])
def test_bad_layout_entry_is_named(tmp_path, skeleton, sensors, match):
    p = tmp_path / "lay.json"
    p.write_text(json.dumps({"sensors": sensors}))
    with pytest.raises(FormatError, match=r"lay\.json: .*" + match):
        layout(skeleton, str(p))


def test_good_layout_file_reads(tmp_path, skeleton):
    p = tmp_path / "ok.json"
    p.write_text(json.dumps({"sensors": [{"name": "w", "bone": "forearm_l", "along": 0.9},
                                         {"name": "b", "bone": "pelvis", "x": [0, 0, 1], "offset": [0, 0, 0.1]}]}))
    specs = layout(skeleton, str(p))
    assert [s.name for s in specs] == ["w", "b"] and specs[1].position[2] == pytest.approx(0.1)
