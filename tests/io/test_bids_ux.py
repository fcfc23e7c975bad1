"""Broken BIDS sidecars give a FormatError naming the file and the field (not a traceback)."""
import json

import pytest

from motionfusion.errors import FormatError
from motionfusion.io.bids import read_bids_motion


def _write(d, sidecar):
    (d / "x_channels.tsv").write_text("name\ttype\tunits\ttracked_point\tcomponent\n"
                                      + "".join(f"h_ACC_{c}\tACC\tm/s^2\th\t{c}\n" for c in "xyz"))
    (d / "x_motion.tsv").write_text("0\t0\t9.81\n0\t0\t9.81\n")
    (d / "x_motion.json").write_text(sidecar)
    return d / "x_motion.tsv"


@pytest.mark.parametrize("sidecar, match", [
    ("[1, 2]", r"x_motion\.json: expected a JSON object"),                     # was AttributeError
    (json.dumps({"SamplingFrequency": -5}), r"SamplingFrequency: expected a sampling rate > 0 Hz, got -5"),
    (json.dumps({"SamplingFrequency": "fast"}), r"SamplingFrequency: .*got 'fast'"),
])
def test_bad_sidecar_names_the_field(tmp_path, sidecar, match):
    with pytest.raises(FormatError, match=match):
        read_bids_motion(_write(tmp_path, sidecar))


def test_good_sidecar_still_reads(tmp_path):
    rec = read_bids_motion(_write(tmp_path, json.dumps({"SamplingFrequency": 100})))
    assert rec.rate == 100.0 and rec.imu.acc.shape == (2, 1, 3)
