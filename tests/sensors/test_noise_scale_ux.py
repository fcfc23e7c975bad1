"""--noise -1 was a numpy 'scale < 0' traceback (exit 1); the smooth_hz limit prints readable numbers."""
import numpy as np
import pytest

from motionfusion.cli import main
from motionfusion.errors import ParameterError
from motionfusion.sensors.noise import NoiseModel
from motionfusion.sensors.virtual import _lowpass


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_bad_noise_scale_is_a_parameter_error(bad):
    with pytest.raises(ParameterError, match="--noise"):
        NoiseModel().scaled(bad)
    assert NoiseModel().scaled(0.0).acc.density == 0.0


def test_negative_noise_exits_2(tmp_path, capsys):
    from pathlib import Path

    amc = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05" / "HDM_dg_06-03_03_120.amc.gz"
    assert main(["simulate-imu", str(amc), "-o", str(tmp_path / "x.h5"), "--noise", "-1"]) == 2
    assert "factor ≥ 0" in capsys.readouterr().err and not (tmp_path / "x.h5").exists()


def test_smooth_hz_limit_message_is_readable():
    rate = 1 / 0.0333333   # a BVH "Frame Time: 0.0333333"
    with pytest.raises(ParameterError, match=r"\(0, 15\) for a 30 Hz stream, got 20 "):
        _lowpass(np.zeros((10, 1, 3)), rate, 20.0)
