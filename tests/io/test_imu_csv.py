"""IMU CSV: our layout (multi-sensor, orientations) and vendor exports, all converted to SI."""
import math
import warnings

import numpy as np
import pytest

from motionfusion.errors import FormatError
from motionfusion.io.imu_csv import read_imu_csv, write_imu_csv
from motionfusion.sensors.imu import ImuStream

N, RATE = 200, 100.0


def _signals():
    """A sensor turning about a tilted axis at rest on gravity: acc (m/s²), gyr (rad/s), mag (µT)."""
    t = np.arange(N) / RATE
    gyr = np.stack([0.3 * np.sin(2 * t), 1.5 * np.cos(3 * t), 0.2 + 0 * t], 1)
    acc = np.stack([0.5 * np.sin(t), 0.3 * np.cos(2 * t), 9.81 + 0.2 * np.sin(5 * t)], 1)
    mag = np.stack([20 + np.sin(t), 1 + 0 * t, -42 + np.cos(t)], 1)
    return t, acc, gyr, mag


def _write(path, header, rows, delim=",", decimal_comma=False, pre=""):
    def f(v):
        s = repr(float(v))
        return s.replace(".", ",") if decimal_comma else s
    path.write_text(pre + delim.join(header) + "\n" + "".join(delim.join(f(v) for v in r) + "\n" for r in rows))
    return path


def _check(stream, t, acc, gyr, mag=None, tol=1e-9, mag_tol=1e-9):
    np.testing.assert_allclose(stream.t - stream.t[0], t - t[0], atol=1e-9)
    np.testing.assert_allclose(stream.acc[:, 0], acc, rtol=tol, atol=tol)
    np.testing.assert_allclose(stream.gyr[:, 0], gyr, rtol=tol, atol=tol)
    if mag is not None:
        np.testing.assert_allclose(stream.mag[:, 0], mag, rtol=mag_tol, atol=mag_tol)
    assert stream.rate == pytest.approx(RATE)


def test_x_io_fusion_layout(tmp_path):
    """x-io's Fusion example sensor_data.csv: deg/s and g."""
    t, acc, gyr, mag = _signals()
    head = ["Time (s)", "Gyroscope X (deg/s)", "Gyroscope Y (deg/s)", "Gyroscope Z (deg/s)",
            "Accelerometer X (g)", "Accelerometer Y (g)", "Accelerometer Z (g)",
            "Magnetometer X (uT)", "Magnetometer Y (uT)", "Magnetometer Z (uT)"]
    rows = np.column_stack([t, np.rad2deg(gyr), acc / 9.80665, mag])
    s, _ = read_imu_csv(_write(tmp_path / "sensor_data.csv", head, rows))
    _check(s, t, acc, gyr, mag)
    assert s.meta["dialect"] == "x-io" and s.meta["units_in_file"]["gyr"] == "deg/s"


def test_xsens_mt_manager_export(tmp_path):
    """PacketCounter, SampleTimeFine (100 µs ticks, wrapping at 2³²), Acc/Gyr in SI, Mag in a.u."""
    t, acc, gyr, mag = _signals()
    ticks = (2 ** 32 - 5000 + np.round(t * 1e4)) % 2 ** 32  # wraps inside the log
    head = ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z",
            "Mag_X", "Mag_Y", "Mag_Z"]
    rows = np.column_stack([np.arange(N) % 65536, ticks, acc, gyr, mag / 50.0])
    p = _write(tmp_path / "MT_012005D6-000.txt.csv", head, rows, delim="\t",
               pre="// General information:\n//  MT Manager version: 2019.2\n// Update Rate: 100.0Hz\n")
    with pytest.warns(UserWarning, match="magnetometer in arbitrary units"):
        s, _ = read_imu_csv(p)
    _check(s, t, acc, gyr, mag)
    assert s.meta["dialect"] == "xsens"
    # without SampleTimeFine the packet counter and the update rate give the times
    p2 = _write(tmp_path / "counter.csv", [h for h in head if h != "SampleTimeFine"], np.delete(rows, 1, axis=1),
                pre="// Update Rate: 100.0Hz\n")
    with pytest.warns(UserWarning):
        _check(read_imu_csv(p2)[0], t, acc, gyr)
    p3 = _write(tmp_path / "norate.csv", [h for h in head if h != "SampleTimeFine"], np.delete(rows, 1, axis=1))
    with pytest.raises(FormatError, match="PacketCounter but no SampleTimeFine"):
        read_imu_csv(p3)


def test_phone_apps(tmp_path):
    t, acc, gyr, mag = _signals()
    # phyphox "semicolon, decimal comma" export with quoted names
    head = ['"Time (s)"', '"Acceleration x (m/s^2)"', '"Acceleration y (m/s^2)"', '"Acceleration z (m/s^2)"',
            '"Gyroscope x (rad/s)"', '"Gyroscope y (rad/s)"', '"Gyroscope z (rad/s)"']
    s, _ = read_imu_csv(_write(tmp_path / "phyphox.csv", head, np.column_stack([t, acc, gyr]), delim=";",
                               decimal_comma=True))
    _check(s, t, acc, gyr)
    # compact names with units: time in ms, ax in mg, wx in dps, Bx in nT
    head = ["time (ms)", "ax (mg)", "ay (mg)", "az (mg)", "wx (dps)", "wy (dps)", "wz (dps)", "Bx (nT)", "By (nT)",
            "Bz (nT)"]
    rows = np.column_stack([t * 1000, acc / 9.80665e-3, np.rad2deg(gyr), mag * 1000])
    _check(read_imu_csv(_write(tmp_path / "app.csv", head, rows))[0], t, acc, gyr, mag)
    # Sensor Logger style: epoch ns plus seconds_elapsed; a gravity-free column is never used
    head = ["time", "seconds_elapsed", "accelerometerAccelerationX (m/s^2)", "accelerometerAccelerationY (m/s^2)",
            "accelerometerAccelerationZ (m/s^2)", "userAccelerationX", "userAccelerationY", "userAccelerationZ",
            "rotationRateX (rad/s)", "rotationRateY (rad/s)", "rotationRateZ (rad/s)"]
    rows = np.column_stack([1.7e18 + t * 1e9, t, acc, acc - [0, 0, 9.81], gyr])
    s, _ = read_imu_csv(_write(tmp_path / "logger.csv", head, rows))
    _check(s, t, acc, gyr)
    assert "userAccelerationX" in s.meta["ignored_columns"]


def test_gravity_free_acceleration_is_refused(tmp_path):
    t, acc, gyr, _ = _signals()
    head = ["time", "ax (m/s^2)", "ay (m/s^2)", "az (m/s^2)", "gx (rad/s)", "gy (rad/s)", "gz (rad/s)"]
    lin = acc - [0, 0, 9.81] + np.stack([3.0 * np.sin(7 * t), 0 * t, 0 * t], 1)  # reaches 3 m/s²
    with pytest.raises(FormatError, match="gravity-free"):
        read_imu_csv(_write(tmp_path / "lin.csv", head, np.column_stack([t, lin, gyr])))
    with pytest.raises(FormatError, match=r"no gyroscope x/y/z columns recognized"):
        read_imu_csv(_write(tmp_path / "acc_only.csv", head[:4], np.column_stack([t, acc])))
    with pytest.raises(FormatError, match=r"unknown unit 'furlong/s' for gyr"):
        read_imu_csv(_write(tmp_path / "u.csv", head[:4] + [h.replace("rad/s", "furlong/s") for h in head[4:]],
                            np.column_stack([t, acc, gyr])))


def test_multi_sensor_and_orientation_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    q = rng.standard_normal((N, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    s = ImuStream(names=["forearm_l", "shank_r"], rate=RATE, q=q, acc=rng.standard_normal((N, 2, 3)) + [0, 0, 9.81],
                  gyr=rng.standard_normal((N, 2, 3)), mag=rng.standard_normal((N, 2, 3)) * 30)
    write_imu_csv(tmp_path / "all.csv", s, sensor=None)
    assert open(tmp_path / "all.csv").readline().startswith("time_s,forearm_l/acc_x,")
    r, _ = read_imu_csv(tmp_path / "all.csv")
    assert r.names == ["forearm_l", "shank_r"]
    for f in ("q", "acc", "gyr", "mag"):
        np.testing.assert_array_equal(getattr(r, f), getattr(s, f))
    o = ImuStream(names=["hip"], rate=RATE, q=q[:, :1])  # an orientation export: q only
    write_imu_csv(tmp_path / "q.csv", o)
    r, _ = read_imu_csv(tmp_path / "q.csv")
    np.testing.assert_array_equal(r.q, o.q)
    assert r.acc is None and r.names == ["q"]
    assert math.isclose(r.rate, RATE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_imu_csv(tmp_path / "all.csv")


def test_physics_toolbox_g_force_is_in_g(tmp_path):
    t, acc, gyr, _ = _signals()
    head = ["time", "gFx", "gFy", "gFz", "ax", "ay", "az", "wx", "wy", "wz"]
    rows = np.column_stack([t, acc / 9.80665, acc - [0, 0, 9.81], gyr])  # ax…: gravity-free, not taken
    _check(read_imu_csv(_write(tmp_path / "toolbox.csv", head, rows))[0], t, acc, gyr)


def test_cli_outputs_by_extension(tmp_path, capsys):
    """-o chooses the writer by extension (.h5/.hdf5 container, .csv layout) or refuses (exit 2)."""
    import json

    from motionfusion.cli import main
    from motionfusion.datasets import bundled

    amc = str(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))

    def run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    for bad in ("sim.png", "sim", "sim.txt"):
        code, _, err = run("simulate-imu", amc, "-o", tmp_path / bad)
        assert code == 2 and "unknown output format" in err and ".csv" in err, err
        assert not (tmp_path / bad).exists()
    code, _, err = run("simulate-imu", amc, "--sensors", "thesis-ch3", "-o", tmp_path / "sim.csv")
    assert code == 0, err
    s, _ = read_imu_csv(tmp_path / "sim.csv")
    assert s.names == ["hip", "forearm_l", "forearm_r", "shank_l", "shank_r"] and s.n_samples == 161
    code, out, err = run("info", tmp_path / "sim.csv", "--format", "json")
    assert code == 0, err
    assert json.loads(out)[0]["sensors"].split() == s.names
    # orient: CSV in, CSV out with q
    one = ImuStream(names=["hip"], rate=s.rate, acc=s.acc[:, :1], gyr=s.gyr[:, :1])
    write_imu_csv(tmp_path / "hip.csv", one)
    code, _, err = run("orient", tmp_path / "hip.csv", "--method", "madgwick", "-o", tmp_path / "q.png")
    assert code == 2 and "unknown output format" in err
    code, _, err = run("orient", tmp_path / "hip.csv", "--method", "madgwick", "-o", tmp_path / "q.csv")
    assert code == 0, err
    q, _ = read_imu_csv(tmp_path / "q.csv")
    assert q.q is not None and np.allclose(np.linalg.norm(q.q[:, 0], axis=-1), 1.0)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"] == []
    code, _, err = run("orient", tmp_path / "hip.csv", "--method", "madgwick", "-o", tmp_path / "q.csv")
    assert code == 2 and "exists" in err  # no silent overwrite
    # convert refuses a CSV motion output
    code, _, err = run("convert", amc, tmp_path / "m.csv")
    assert code == 2 and "unknown output format '.csv'" in err
