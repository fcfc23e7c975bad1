"""IMU files as retrieve queries and classify streams: one loader (.h5, BROAD, .csv, qmt .mat),
real sensor names mapped to the layout's (qmt forearm_left → forearm_l), missing extras exit 2."""
from types import SimpleNamespace

import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.features.motion_features import required_sensors
from motionfusion.io.imu_csv import write_imu_csv
from motionfusion.sensors.imu import ImuStream

from conftest import SHARED

QMT = SHARED / "imu_fullbody_qmt" / "full_body_example_data.mat"
FEATURES = "I5A3W"
QMT_NAMES = {"trunk": "upper_back", "shank_l": "lower_leg_left", "shank_r": "lower_leg_right",
             "forearm_l": "forearm_left", "forearm_r": "forearm_right", "thigh_l": "upper_leg_left",
             "thigh_r": "upper_leg_right"}


def _tset(rate=50.0):
    return SimpleNamespace(features=FEATURES, rate=rate, layout="thesis-ch4", smooth_hz=10.0)


def _stream(names, n=400, rate=100.0):
    rng = np.random.default_rng(0)
    k = len(names)
    return ImuStream(names=names, rate=rate, acc=rng.standard_normal((n, k, 3)) * 0.3 + [0, 0, 9.81],
                     gyr=rng.standard_normal((n, k, 3)) * 0.5)


def test_classify_maps_real_sensor_names_from_csv(tmp_path):
    from motionfusion.templates.jobs import read_stream

    need = required_sensors(FEATURES)
    s = _stream([QMT_NAMES[n] for n in need] + ["head"])
    write_imu_csv(tmp_path / "log.csv", s, sensor=None)
    out = read_stream(tmp_path / "log.csv", _tset())
    assert out.names == need and out.rate == pytest.approx(50.0)
    assert out.meta["sensor_names_in_file"] == [QMT_NAMES[n] for n in need]
    # the data follow the mapping: forearm_l is the file's forearm_left, resampled to 50 Hz
    src = s.select(["forearm_left"]).resample(50.0)
    np.testing.assert_allclose(out.select(["forearm_l"]).acc, src.acc)
    bad = _stream(["forearm_left", "head"])
    write_imu_csv(tmp_path / "few.csv", bad, sensor=None)
    with pytest.raises(FormatError, match=r"few.csv: lacks sensor\(s\) that feature set I5A3W reads: .*trunk"):
        read_stream(tmp_path / "few.csv", _tset())


def test_retrieve_query_from_csv(tmp_path):
    from motionfusion.cli._retrieval import _query_features

    s = _stream(["hip", "forearm_left", "forearm_right", "lower_leg_left", "lower_leg_right"])
    write_imu_csv(tmp_path / "q.csv", s, sensor=None)
    db = SimpleNamespace(sensor_names=["hip", "forearm_l", "forearm_r", "shank_l", "shank_r"], rate=50.0)
    f = _query_features(db, tmp_path / "q.csv", None)
    assert set(f) == {"a", "ahat", "ghat"} and all(v.shape[0] == 200 for v in f.values())


@pytest.mark.skipif(not QMT.is_file(), reason="../shared/data qmt recording not present")
def test_qmt_mat_is_a_query_and_a_stream():
    from motionfusion.cli._retrieval import _query_features
    from motionfusion.templates.jobs import read_stream

    out = read_stream(QMT, _tset(rate=25.0))
    assert out.names == required_sensors(FEATURES) and out.n_samples == pytest.approx(2500, abs=2)
    db = SimpleNamespace(sensor_names=["hip", "forearm_l", "forearm_r", "shank_l", "shank_r"], rate=25.0)
    f = _query_features(db, QMT, None)
    assert f["a"].shape[0] == out.n_samples


def test_missing_optional_extra_is_exit_2(capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "anny", None)  # as without the [body] extra, installed or not
    from motionfusion.cli import main

    code = main(["body", "build"])
    err = capsys.readouterr().err
    assert code == 2 and "pip install" in err and "Traceback" not in err
