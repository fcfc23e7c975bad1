"""Tests of IMU orientation estimation (motionfusion.sensors.orientation) and its evaluation.

Real data: BROAD trials 02 and 32 (short excerpts) and the qmt body-worn recording, from
``../shared/data``. Bounds were measured on these excerpts and given a margin; each test
also checks a variant that must fail the same bound (so the test can fail). The kernel-vs-twin
tests are in ``test_orientation_twin.py``, the disturbances a body-worn user meets in
``test_orientation_robustness.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.sensors import orientation as ori
from motionfusion.sensors.imu import ImuStream
from motionfusion.sensors.orientation import (
    FLAG_ACC_USED, FLAG_GYR_INVALID, FLAG_MAG_DISTURBED,
    FLAG_HARD_IRON, FLAG_MAG_USED, FLAG_REST, estimate_orientation, orient_stream,
)
from motionfusion.errors import ParameterError
from motionfusion.evaluation.orientation import (
    orientation_errors, orientation_rmse, rmse_deg, body_sanity, neighbour_rest_drift,
    rest_mask, load_reference_results,
)
from motionfusion.jobs.orientation import evaluate_orientation_files

from conftest import SHARED, needs_shared

BROAD = SHARED / "imu_broad"
QMT = SHARED / "imu_fullbody_qmt" / "full_body_example_data.mat"


# ---------------------------------------------------------------------------------------------
# fixtures: real excerpts
# ---------------------------------------------------------------------------------------------
def _excerpt(name, t0, t1):
    from motionfusion.io.broad import read_broad

    tr = read_broad(BROAD / f"{name}.hdf5")
    i0, i1 = int(t0 * tr.rate), int(t1 * tr.rate)
    s = tr.stream
    return dict(acc=s.acc[i0:i1, 0].copy(), gyr=s.gyr[i0:i1, 0].copy(), mag=s.mag[i0:i1, 0].copy(),
                ref=tr.opt_quat[i0:i1], mov=tr.movement[i0:i1], rate=tr.rate)


@pytest.fixture(scope="module")
def t02():
    """Trial 02, 25–55 s: 15 s rest (bias), then 15 s of slow rotation."""
    return _excerpt("02_undisturbed_slow_rotation_B", 25.0, 55.0)


@pytest.fixture(scope="module")
def t32():
    """Trial 32, 20–75 s: the magnet is brought to 1 cm at ≈30 s, movement from 41 s."""
    return _excerpt("32_disturbed_attached_magnet_1cm", 20.0, 75.0)


# ---------------------------------------------------------------------------------------------
# accuracy on real data
# ---------------------------------------------------------------------------------------------
@needs_shared
def test_real_trial02_accuracy(t02):
    """30 s of trial 02: total RMSE over the movement samples.

    Measured 0.76° (ours with BROAD's magnetometer latency; VQF 0.69°, ahrs Madgwick 1.61°);
    bound 1.3°, below BROAD's published Madgwick result for the whole trial (1.497°). A pure
    gyroscope integration without bias estimation (acc/mag/rest off, 7.6°) fails the bound.
    """
    from motionfusion.io.broad import BROAD_SENSOR_PARAMS

    q = estimate_orientation(t02["acc"], t02["gyr"], t02["mag"], rate=t02["rate"], **BROAD_SENSOR_PARAMS)
    r = orientation_rmse(q, t02["ref"], t02["mov"])
    assert r["total_rmse_deg"] < 1.3 < 1.497
    assert r["inclination_rmse_deg"] < 0.8
    bad = estimate_orientation(t02["acc"], t02["gyr"], t02["mag"], rate=t02["rate"], acc_noise=1e6,
                               mag_noise=1e6, rest_gyr_th=1e-9, bias_init_sigma=1e-9)
    assert orientation_rmse(bad, t02["ref"], t02["mov"])["total_rmse_deg"] > 1.3


@needs_shared
def test_real_trial32_magnetic_disturbance_rejection(t32):
    """Magnet at 1 cm: with rejection the heading stays good; trusting the field does not.

    Measured heading RMSE 1.59° (after 20 s the raw field is flagged disturbed on 18 % of the
    samples and the hard-iron corrected field is used on 84 %), 1.03° with the hard-iron fit
    off (gyroscope only while disturbed), VQF 7.2°, 12.3° with the field always trusted.
    """
    q = estimate_orientation(t32["acc"], t32["gyr"], t32["mag"], rate=t32["rate"], return_info=True)
    r = orientation_rmse(q[0], t32["ref"], t32["mov"])
    assert r["heading_rmse_deg"] < 3.0
    fl = q[1]["flags"][int(20 * t32["rate"]):]
    assert ((fl & FLAG_MAG_DISTURBED) | (fl & FLAG_HARD_IRON) > 0).mean() > 0.5
    trust = estimate_orientation(t32["acc"], t32["gyr"], t32["mag"], rate=t32["rate"], mag_norm_th=1e9,
                                 mag_dip_th=1e9, hard_iron_tau=0.0)
    assert orientation_rmse(trust, t32["ref"], t32["mov"])["heading_rmse_deg"] > 10.0


@needs_shared
@pytest.mark.parametrize("method", ["vqf", "fusion", "madgwick", "vqf_offline"])
def test_peers_use_the_enu_convention(t02, method):
    """The peers' outputs are sensor → ENU: their error against BROAD's opt_quat is small."""
    sl = slice(0, int(8 * t02["rate"]))  # rest: 8 s
    q = estimate_orientation(t02["acc"][sl], t02["gyr"][sl], t02["mag"][sl], rate=t02["rate"], method=method)
    e = np.degrees(orientation_errors(q, t02["ref"][sl])["total"])
    assert np.nanmedian(e[-200:]) < 5.0


# ---------------------------------------------------------------------------------------------
# synthetic static checks
# ---------------------------------------------------------------------------------------------
def _static(q0, n=3000, rate=100.0, bias=(0.01, -0.02, 0.005), seed=1, mag=True):
    rng = np.random.default_rng(seed)
    acc = rot.rotate(rot.conjugate(q0), [0.0, 0.0, 9.81]) + 0.05 * rng.standard_normal((n, 3))
    gyr = np.asarray(bias) + 0.002 * rng.standard_normal((n, 3))
    m = rot.rotate(rot.conjugate(q0), [0.0, 18.0, -40.0]) + 0.5 * rng.standard_normal((n, 3)) if mag else None
    return acc, gyr, m, rate


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_static_sensor_converges_and_bias_estimated(seed):
    q0 = rot.normalize(np.random.default_rng(10 + seed).standard_normal(4))
    acc, gyr, mag, rate = _static(q0, seed=seed)
    q, info = estimate_orientation(acc, gyr, mag, rate=rate, return_info=True)
    err = np.degrees(rot.angle_between(q[-1], q0))
    assert err < 0.5
    assert np.abs(info["bias"][-1] - [0.01, -0.02, 0.005]).max() < 5e-4  # rad/s (0.03°/s)
    assert (info["flags"][-100:] & FLAG_REST).all()
    # without the rest (zero-rate) update the 30 s are not enough to learn the bias this well
    q2, info2 = estimate_orientation(acc, gyr, mag, rate=rate, return_info=True, rest_gyr_th=1e-9)
    assert np.abs(info2["bias"][-1] - [0.01, -0.02, 0.005]).max() > 5e-4


def test_static_6d_inclination():
    q0 = rot.from_euler("ZYX", [1.0, 0.3, -0.5])
    acc, gyr, _, rate = _static(q0, mag=False)
    q = estimate_orientation(acc, gyr, None, rate=rate)
    e = orientation_errors(q[-1:], q0[None])
    assert np.degrees(e["inclination"][0]) < 0.3
    up = rot.rotate(q[-1], acc[-500:].mean(0))
    assert np.degrees(np.arccos(up[2] / np.linalg.norm(up))) < 0.3


def test_orientation_from_acc_mag_and_frames():
    q0 = rot.from_euler("ZYX", [0.4, -0.2, 0.7])
    acc = rot.rotate(rot.conjugate(q0), [0, 0, 9.81])
    mag = rot.rotate(rot.conjugate(q0), [0, 18.0, -40.0])
    q = ori.orientation_from_acc_mag(acc, mag)
    assert np.degrees(rot.angle_between(q, q0)) < 1e-6
    # NED: gravity (specific force) points to −z, North is x; NWU: North x, Up z
    np.testing.assert_allclose(rot.rotate(ori.enu_to_ned(q), acc), [0, 0, -9.81], atol=1e-9)
    mn = rot.rotate(ori.enu_to_nwu(q), mag)
    assert abs(mn[1]) < 1e-9 and mn[0] > 0
    np.testing.assert_allclose(ori.ned_to_enu(ori.enu_to_ned(q)), q, atol=1e-12)
    np.testing.assert_allclose(rot.positive_w(ori.convert_earth_frame(ori.enu_to_ned(q), src="NED", dst="NWU")),
                               rot.positive_w(ori.enu_to_nwu(q)), atol=1e-12)
    assert np.isnan(ori.orientation_from_acc_mag([0, 0, 9.81], [0, 0, 5.0])).all()  # no horizontal field
    with pytest.raises(ValueError, match="earth frame"):
        ori.convert_earth_frame(q, src="ENU", dst="XYZ")


# ---------------------------------------------------------------------------------------------
# robustness: NaN, gaps, missing magnetometer, saturation, errors
# ---------------------------------------------------------------------------------------------
@needs_shared
def test_nan_samples_are_skipped(t02):
    rng = np.random.default_rng(3)
    a, g, m = t02["acc"].copy(), t02["gyr"].copy(), t02["mag"].copy()
    clean = orientation_rmse(estimate_orientation(a, g, m, rate=t02["rate"]), t02["ref"], t02["mov"])
    for arr in (a, g, m):
        arr[rng.random(len(arr)) < 0.01] = np.nan
    a[:5] = np.nan  # no usable sample at the start: NaN output until the first one
    q, info = estimate_orientation(a, g, m, rate=t02["rate"], return_info=True)
    assert np.isnan(q[:5]).all() and np.isfinite(q[5:]).all()
    fl = info["flags"]
    bad_g = np.isnan(g).any(1)
    assert (fl[6:][bad_g[6:]] & FLAG_GYR_INVALID).all()
    assert not (fl[np.isnan(a).any(1)] & FLAG_ACC_USED).any()
    assert not (fl[np.isnan(m).any(1)] & FLAG_MAG_USED).any()
    noisy = orientation_rmse(q, t02["ref"], t02["mov"])
    assert noisy["total_rmse_deg"] < clean["total_rmse_deg"] + 0.3


@needs_shared
def test_time_gap_is_bridged(t02):
    """Drop 2 s of a real recording (time stamps keep the gap): the filter recovers."""
    rate = t02["rate"]
    keep = np.ones(len(t02["acc"]), bool)
    g0 = int(20 * rate)
    keep[g0:g0 + int(2 * rate)] = False
    t = (np.arange(len(keep)) / rate)[keep]
    a, g, m = t02["acc"][keep], t02["gyr"][keep], t02["mag"][keep]
    q, info = estimate_orientation(a, g, m, t=t, return_info=True)
    assert info["flags"][g0] & FLAG_GYR_INVALID
    e = np.degrees(orientation_errors(q, t02["ref"][keep])["total"])
    after = slice(g0 + int(6 * rate), None)
    assert np.sqrt(np.nanmean(e[after] ** 2)) < 2.0
    # ignoring the stamps (rate only) integrates through the gap as if nothing happened:
    # the first seconds after it are worse than with the gap handled
    # (measured over the first 3 s after the gap: 5.0° with the stamps, 120° without — the
    # unseen 2 s of rotation is then a heading jump that the magnetometer gate keeps rejecting)
    q_bad = estimate_orientation(a, g, m, rate=rate)
    e_bad = np.degrees(orientation_errors(q_bad, t02["ref"][keep])["total"])
    first = slice(g0, g0 + int(3 * rate))
    assert np.sqrt(np.nanmean(e[first] ** 2)) < 10.0 < np.sqrt(np.nanmean(e_bad[first] ** 2))
    with pytest.raises(ValueError, match="uniformly sampled"):
        estimate_orientation(a, g, m, t=t, method="vqf")


@needs_shared
def test_magnetometer_missing_part_of_the_time(t02):
    rate = t02["rate"]
    # BROAD's sensor x axis happens to point East at rest; turn the sensor frame by 90° about
    # its z axis (data and reference) so that a 6-D start is visibly wrong in heading
    c = rot.from_axis_angle([0, 0, 1], np.pi / 2)
    a, g, m = (rot.rotate(c, t02[k]) for k in ("acc", "gyr", "mag"))
    ref = rot.multiply(t02["ref"], rot.conjugate(c))
    m[: int(5 * rate)] = np.nan               # not there at the start: 6-D start
    m[int(17 * rate): int(27 * rate)] = np.nan  # 10 s dropout during the motion
    q, info = estimate_orientation(a, g, m, rate=rate, return_info=True)
    e = np.degrees(orientation_errors(q, ref)["heading"])
    assert np.nanmax(e[: int(4 * rate)]) > 5.0           # heading unknown before the field
    assert np.sqrt(np.nanmean(e[int(10 * rate):] ** 2)) < 2.0  # acquired, and bridged the dropout
    assert (info["flags"][int(17 * rate): int(27 * rate)] & FLAG_MAG_USED).sum() == 0


def test_gyro_saturation_is_flagged():
    q0 = rot.identity()
    acc, gyr, mag, rate = _static(q0, n=600)
    gyr = gyr.copy()
    gyr[300:310] = [9.0, 0, 0]  # an unknown fast rotation clipped at the sensor's range
    q, info = estimate_orientation(acc, gyr, mag, rate=rate, gyr_range=9.0, return_info=True)
    assert (info["flags"][300:310] & FLAG_GYR_INVALID).all()
    assert not (info["flags"][:300] & FLAG_GYR_INVALID).any()


@pytest.mark.parametrize("kw, match", [
    (dict(t=np.r_[0.0, 0.01, 0.01, 0.03]), r"t\[2\]"),
    (dict(t=np.r_[0.0, np.nan, 0.02, 0.03]), "sample 1"),
    (dict(acc=np.zeros((4, 2))), r"acc: expected shape"),
    (dict(mag_delay=100.0), "mag_delay must be between"),
    (dict(gyr=np.zeros((4, 2))), r"gyr: expected shape"),
    (dict(mag=np.zeros((3, 3))), "mag: 3 samples"),
    (dict(method="kalman"), "unknown orientation estimator"),
    (dict(acc_noise=-1.0), "acc_noise must be positive"),
    (dict(acc_tau=-1.0), "acc_tau must be positive"),
    (dict(bias_max=-1.0), "bias_max must be >= 0"),
    (dict(acc_reject=float("nan")), "acc_reject must be >= 0"),
    (dict(foo=1.0), "unknown parameter"),
])
def test_errors_name_field_and_sample(kw, match):
    args = dict(acc=np.tile([0, 0, 9.8], (4, 1)), gyr=np.zeros((4, 3)), mag=None, rate=100.0)
    args.update(kw)
    if "t" in kw:
        args["rate"] = None
    with pytest.raises(ParameterError, match=match):
        estimate_orientation(**args)


def test_orient_stream_multi_sensor():
    q0 = [rot.identity(), rot.from_euler("ZYX", [0.5, 0.2, 0.1])]
    parts = [_static(q, n=3000, seed=i) for i, q in enumerate(q0)]
    s = ImuStream(names=["a", "b"], rate=100.0, acc=np.stack([p[0] for p in parts], 1),
                  gyr=np.stack([p[1] for p in parts], 1), mag=np.stack([p[2] for p in parts], 1))
    o = orient_stream(s, method="ours")
    assert o.q.shape == (3000, 2, 4) and o.frame == "ENU" and o.meta["orientation_method"] == "ours"
    for j in range(2):
        assert np.degrees(rot.angle_between(o.q[-1, j], q0[j])) < 1.0
    o6 = orient_stream(s, method="vqf", use_mag=False)
    assert o6.meta["orientation_6d"]
    with pytest.raises(ValueError, match="needs acc and gyr"):
        orient_stream(ImuStream(names=["a"], rate=100.0, acc=s.acc[:, :1]))


# ---------------------------------------------------------------------------------------------
# evaluation: BROAD's metrics, the evaluate job, body-worn sanity
# ---------------------------------------------------------------------------------------------
def test_broad_metrics_on_known_rotations():
    ref = rot.from_euler("ZYX", [[0.3, 0.1, -0.2]] * 4)
    err_earth = np.stack([rot.from_axis_angle([0, 0, 1], np.radians(10)),    # pure heading
                          rot.from_axis_angle([1, 0, 0], np.radians(5)),     # pure inclination
                          rot.from_axis_angle([0, 1, 1], np.radians(20)),
                          rot.identity()])
    est = rot.multiply(err_earth, ref) * np.array([[1], [-1], [1], [2]])  # sign and scale ignored
    e = {k: np.degrees(v) for k, v in orientation_errors(est, ref).items()}
    np.testing.assert_allclose(e["total"], [10, 5, 20, 0], atol=1e-6)
    np.testing.assert_allclose(e["heading"][:2], [10, 0], atol=1e-6)
    np.testing.assert_allclose(e["inclination"][:2], [0, 5], atol=1e-6)
    # BROAD's decomposition: heading = 2 atan|z/w|, inclination = 2 acos √(w²+z²)
    qe = rot.normalize(err_earth[2])
    assert e["heading"][2] == pytest.approx(np.degrees(2 * np.arctan(abs(qe[3] / qe[0]))))
    ref_nan = ref.copy()
    ref_nan[1] = np.nan
    r = orientation_rmse(est, ref_nan, np.array([True, True, False, True]))
    assert r["total_rmse_deg"] == pytest.approx(np.sqrt((100 + 0) / 2))  # NaN ignored, mask applied
    assert math.isnan(rmse_deg(np.array([np.nan])))


@needs_shared
def test_evaluate_orientation_files_job(tmp_path):
    rows = evaluate_orientation_files([BROAD / "02_undisturbed_slow_rotation_B.hdf5"], methods="ours,vqf",
                                      out_dir=tmp_path)
    by = {r["method"]: r for r in rows}
    assert set(by) == {"ours", "vqf", "madgwick_ref", "mahony_ref"}
    assert by["madgwick_ref"]["total_rmse_deg"] == pytest.approx(1.4968, abs=1e-3)
    assert by["ours"]["total_rmse_deg"] < by["madgwick_ref"]["total_rmse_deg"]
    assert by["ours"]["samples_per_s"] > 0
    png = tmp_path / "02_undisturbed_slow_rotation_B_orientation_error.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="unknown orientation estimator"):
        evaluate_orientation_files([BROAD / "02_undisturbed_slow_rotation_B.hdf5"], methods="ours,ekf")
    refs = load_reference_results(BROAD / "reference_results")
    assert refs["madgwick_params"] == {"beta": 0.12}


@pytest.fixture(scope="module")
def qmt():
    from motionfusion.io.qmt_mat import read_qmt_mat

    return read_qmt_mat(QMT)


@pytest.mark.skipif(not QMT.is_file(), reason="qmt recording (../shared/data) not present")
def test_body_worn_sanity_on_real_imus(qmt, tmp_path):
    """16 real body-worn IMUs, 6-D, 100 s. Measured: worst segment's median rest inclination
    0.58° (VQF 0.39°), worst neighbour drift at rest 10.2°/min (VQF 5.6°/min); bounds 2° and
    15°/min."""
    o = orient_stream(qmt, method="ours")
    chk = body_sanity(o)
    inc = chk["rest_inclination"]
    assert len(inc) == 16 and min(v["n"] for v in inc.values()) > 500
    assert max(v["median"] for v in inc.values()) < 2.0
    dr = [v["max_deg_per_min"] for v in chk["rest_drift"].values()]
    assert np.nanmax(dr) < 15.0 and sum(np.isfinite(dr)) >= 12
    # identity orientations fail the gravity check
    bad = ImuStream(names=o.names, rate=o.rate, acc=o.acc, gyr=o.gyr, q=np.tile([1.0, 0, 0, 0], o.q.shape[:2] + (1,)))
    assert max(v["median"] for v in body_sanity(bad)["rest_inclination"].values()) > 10.0
    from motionfusion.viz.orientation import plot_body_sanity

    plot_body_sanity({"ours": chk}, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000


@pytest.mark.skipif(not QMT.is_file(), reason="qmt recording (../shared/data) not present")
def test_body_worn_drift_detects_gyro_bias(qmt):
    """A 0.5°/s bias added to one real gyro: drift shows it without bias estimation, not with ours."""
    s = qmt.select(qmt.names)
    s.gyr = qmt.gyr.copy()
    j = s.names.index("lower_leg_left")
    s.gyr[:, j, 2] += np.radians(0.5)
    pairs = [("foot_left", "lower_leg_left"), ("lower_leg_left", "upper_leg_left")]
    sub = s.select(["foot_left", "lower_leg_left", "upper_leg_left"])
    ours = neighbour_rest_drift(orient_stream(sub, method="ours"), pairs)
    raw = neighbour_rest_drift(orient_stream(sub, method="ours", acc_noise=1e6, rest_gyr_th=1e-9,
                                             bias_init_sigma=1e-9), pairs)
    assert max(v["max_deg_per_min"] for v in raw.values()) > 25.0
    assert max(v["max_deg_per_min"] for v in ours.values()) < 15.0
    assert rest_mask(sub).mean() > 0.2


def test_neighbour_rest_drift_is_exact_on_a_known_drift():
    """Sensor a turns at 6°/min about z against a still sensor b during one 8 s rest: the
    drift is the angle between the two edge samples over the time between them, exactly."""
    rate, n = 100.0, 1000
    t = np.arange(n) / rate
    qa = rot.from_axis_angle(np.tile([0.0, 0, 1], (n, 1)), np.radians(6.0 / 60.0) * t)
    q = np.stack([qa, np.tile(rot.identity(), (n, 1))], 1)
    s = ImuStream(names=["a", "b"], rate=rate, acc=np.tile([0.0, 0, 9.81], (n, 2, 1)),
                  gyr=np.zeros((n, 2, 3)), q=q)
    rest = np.zeros((n, 2), bool)
    rest[100:900] = True
    r = neighbour_rest_drift(s, [("a", "b")], rest=rest)["a–b"]
    assert r["phases"] == 1 and r["max_deg_per_min"] == pytest.approx(6.0, rel=1e-9)
    q2 = q.copy()
    q2[:200, 0] = np.nan  # an undefined orientation at the phase start: the phase is skipped
    s2 = ImuStream(names=["a", "b"], rate=rate, acc=s.acc, gyr=s.gyr, q=q2)
    assert neighbour_rest_drift(s2, [("a", "b")], rest=rest)["a–b"]["phases"] == 0
    with pytest.raises(ValueError, match="twice edge"):
        neighbour_rest_drift(s, [("a", "b")], rest=rest, min_rest=0.4, edge=0.25)


@pytest.mark.parametrize("method", ["ours", "vqf", "fusion", "madgwick"])
def test_peers_survive_nan_rows(method):
    q0 = rot.from_euler("ZYX", [0.3, 0.1, 0.2])
    acc, gyr, mag, rate = _static(q0, n=400)
    acc, gyr, mag = acc.copy(), gyr.copy(), mag.copy()
    acc[50:53] = np.nan
    gyr[60] = np.nan
    mag[70:80] = np.nan
    q = estimate_orientation(acc, gyr, mag, rate=rate, method=method)
    assert np.isfinite(q).all() and q.shape == (400, 4)


@pytest.mark.parametrize("method", ["ours", "vqf", "fusion", "madgwick"])
def test_magnetometer_missing_at_the_start(method):
    """No field in the first samples: a 6-D start, then the heading from the field — never an
    all-NaN result (Madgwick used to start from the acc/mag orientation of a NaN field)."""
    q0 = rot.from_euler("ZYX", [0.3, 0.1, 0.2])
    acc, gyr, mag, rate = _static(q0, n=1500)
    mag = mag.copy()
    mag[:5] = np.nan
    q = estimate_orientation(acc, gyr, mag, rate=rate, method=method)
    assert np.isfinite(q).all()
    e = {k: np.degrees(v) for k, v in orientation_errors(q[[0, -1]], np.stack([q0, q0])).items()}
    # measured at the end: inclination ≤ 0.8° (Fusion), heading ≤ 1.5° (Fusion); the 6-D start
    # puts the sensor's x axis on East, 17° off in heading (q0 turns it by 0.3 rad)
    assert e["heading"][0] > 10.0
    assert e["inclination"][1] < 1.5 and e["heading"][1] < 5.0


def test_orient_file_csv_to_container(tmp_path):
    from motionfusion.jobs.orientation import orient_file
    from motionfusion.io.hdf5 import read_imu_h5
    from motionfusion.io.imu_csv import write_imu_csv

    q0 = rot.from_euler("ZYX", [0.3, 0.1, 0.2])
    acc, gyr, mag, rate = _static(q0, n=1500)
    s = ImuStream(names=["x"], rate=rate, acc=acc, gyr=gyr, mag=mag)
    t = np.arange(1500) / rate
    t[800:] += 0.3  # the CSV's time stamps (with a gap) reach the filter
    write_imu_csv(tmp_path / "log.csv", s, t)
    out = orient_file(tmp_path / "log.csv", tmp_path / "o.h5", method="ours")
    r = read_imu_h5(tmp_path / "o.h5")
    assert r.frame == "ENU" and r.q.shape == (1500, 1, 4)
    np.testing.assert_allclose(r.q, out.q)
    assert np.degrees(rot.angle_between(r.q[-1, 0], q0)) < 1.0
    with pytest.raises(FileExistsError):
        orient_file(tmp_path / "log.csv", tmp_path / "o.h5")
    with pytest.raises(ValueError, match="uniformly sampled"):
        orient_file(tmp_path / "log.csv", tmp_path / "o2.h5", method="vqf")
