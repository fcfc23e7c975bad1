"""IMU CSV unit mistakes a user makes are named (not read as 10 g of acceleration)."""
import math

import pytest

from motionfusion.errors import FormatError
from motionfusion.io.imu_csv import read_imu_csv

HEAD = ("Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
        "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)\n")


def _xio(path, acc_z, times=None):
    times = times or [i / 100 for i in range(200)]
    path.write_text(HEAD + "".join(f"{t:.3f},{5 * math.sin(t):.3f},0,0,0.01,0.02,{acc_z}\n" for t in times))
    return path


def test_m_per_s2_values_under_a_g_header_are_refused(tmp_path):
    with pytest.raises(FormatError, match=r"median \|a\| is 96\.\d+ m/s².*g"):
        read_imu_csv(_xio(tmp_path / "wrong.csv", 9.8))
    s, _ = read_imu_csv(_xio(tmp_path / "right.csv", 1.0))         # the same log in g reads
    assert s.acc[:, 0, 2].mean() == pytest.approx(9.80665, rel=1e-6)


def test_time_going_back_prints_plain_numbers(tmp_path):
    t = [i / 100 for i in range(200)]
    t[50] = t[48]
    with pytest.raises(FormatError) as e:
        read_imu_csv(_xio(tmp_path / "t.csv", 1.0, t))
    assert ":52:" in str(e.value) and "(0.48 after 0.49)" in str(e.value) and "np.float64" not in str(e.value)
