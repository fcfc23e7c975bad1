"""Realistic virtual IMUs: simulated raw signals + sensor noise, orientations re-estimated by our filter."""
import numpy as np
import pytest

from motionfusion.body import load, retarget
from motionfusion.sensors.imu_realism import orientation_error_deg, realistic_imu
from motionfusion.sensors.noise import NoiseModel


STILL = 3 * 120  # 3 s standing before the clip: any filter needs a few seconds to converge


@pytest.fixture(scope="module")
def motion(hdm05_bd):
    from motionfusion.motion import Motion

    m = retarget(hdm05_bd[1], load())
    ch = np.concatenate([np.repeat(m.channels[:1], STILL, axis=0), m.channels])
    return Motion(m.skeleton, ch, m.rate)


def test_orientations_come_from_the_filter_not_the_truth(motion):
    est, exact = realistic_imu(motion, sensors="thesis-ch6", return_exact=True, rng=np.random.default_rng(0))
    assert est.frame == "ENU" and est.meta["orientation_method"] == "ours"
    assert not np.allclose(est.acc, exact.acc)  # noise on the raw signals
    err = orientation_error_deg(est, exact)
    # after the standing start, during the kick: errors of a real MEMS/Xsens-class unit (degrees), not zero
    late = err[STILL:]
    assert 0.05 < np.median(late) < 5.0
    assert np.all(np.isfinite(late))


def test_a_turned_north_is_the_earth_frame(motion):
    yaw = np.radians(30.0)
    est, exact = realistic_imu(motion, sensors="thesis-ch6", return_exact=True, earth_yaw=yaw, noise=NoiseModel.none())
    late = slice(STILL, None)
    assert np.median(orientation_error_deg(est, exact, earth_yaw=yaw)[late]) < 5.0
    assert np.median(orientation_error_deg(est, exact)[late]) > 20.0  # without undoing the yaw
