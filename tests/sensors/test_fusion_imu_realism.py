"""Realistic virtual IMUs: simulated raw signals + sensor noise, orientations re-estimated by our filter."""
import numpy as np
import pytest

from motionfusion.body import load, retarget
from motionfusion.sensors.imu_realism import orientation_error_deg, realistic_imu
from motionfusion.sensors.noise import NoiseModel


@pytest.fixture(scope="module")
def motion(hdm05_bd):
    return retarget(hdm05_bd[1], load())


def test_orientations_come_from_the_filter_not_the_truth(motion):
    est, exact = realistic_imu(motion, "thesis-ch6", return_exact=True, rng=np.random.default_rng(0))
    assert est.frame == "ENU" and est.meta["orientation_method"] == "ours"
    assert not np.allclose(est.acc, exact.acc)  # noise on the raw signals
    err = orientation_error_deg(est, exact)
    # converged after the first second: errors of a real MEMS/Xsens-class unit (degrees), not zero
    late = err[int(est.rate):]
    assert 0.05 < np.median(late) < 5.0
    assert np.all(np.isfinite(late))


def test_a_turned_north_is_the_earth_frame(motion):
    yaw = np.radians(30.0)
    est, exact = realistic_imu(motion, "thesis-ch6", return_exact=True, earth_yaw=yaw, noise=NoiseModel.none())
    late = slice(int(est.rate), None)
    assert np.median(orientation_error_deg(est, exact, earth_yaw=yaw)[late]) < 5.0
    assert np.median(orientation_error_deg(est, exact)[late]) > 20.0  # without undoing the yaw
