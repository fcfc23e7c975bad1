"""Virtual IMUs from marker clusters: gaps, partial visibility, rigidity, sensor placement;
checked on synthetic clusters and on the real IMUs of the Kiel trial."""
import json
import warnings

import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.io.c3d import MarkerData
from motionfusion.sensors.layouts import marker_groups
from motionfusion.sensors.virtual import RigidityWarning, _lowpass, estimate_sensor_placement, fit_cluster, \
    imu_from_trajectory, simulate_imu_from_markers
from tests.conftest import SHARED, needs_shared

RATE = 100.0


def _body(n=600, seed=0):
    """Two rigid clusters on a smoothly moving, turning body (orientation, origin per frame)."""
    t = np.arange(n) / RATE
    q = rot.from_rotvec(np.stack([0.6 * np.sin(5.3 * t), 0.4 * np.cos(3.9 * t), 0.5 * np.sin(2.7 * t)], 1))
    p = np.stack([0.8 * np.sin(0.5 * t), 0.3 * np.sin(1.1 * t), 1.0 + 0.03 * np.sin(4 * np.pi * t)], 1)  # 2 Hz bounce
    rng = np.random.default_rng(seed)
    shapes = [rng.normal(size=(4, 3)) * 0.06, rng.normal(size=(4, 3)) * 0.06 + [0, 0, -0.4]]
    M = np.concatenate([rot.rotate(q[:, None], s[None]) + p[:, None] for s in shapes], axis=1)
    return q, p, shapes, M


def _truth(q, p, shape, offset=np.zeros(3), mount=np.array([1.0, 0, 0, 0])):
    """The exact IMU of a sensor on cluster ``shape`` (at its centroid + offset in the cluster frame)."""
    f = fit_cluster(rot.rotate(q[:, None], shape[None]) + p[:, None])  # the cluster frame of the shape
    qs = rot.multiply(f.q, mount)
    return imu_from_trajectory(qs[:, None], (f.p + rot.rotate(f.q, offset))[:, None], RATE, ["s"], smooth_hz=None)


def _markers(M):
    return MarkerData([f"m{i}" for i in range(M.shape[1])], M, RATE)


GROUPS = {"upper": ["m0", "m1", "m2", "m3"], "lower": ["m4", "m5", "m6", "m7"]}


def test_gaps_and_partial_visibility_with_smoothing():
    q, p, shapes, M = _body()
    M[100:160, 1] = np.nan   # one marker of "upper" gone for 0.6 s: the other three carry the frame
    M[300:310, :4] = np.nan  # all of "upper" gone for 0.1 s: filled (≤ 0.2 s)
    M[400:450, 4:6] = np.nan  # "lower" down to two markers for 0.5 s: too long, NaN there only
    tr = _truth(q, p, shapes[0]).acc[:, 0]
    # noise-free, raw differences: where three markers are seen the sensor is exact (rigid fill)
    s = simulate_imu_from_markers(_markers(M), RATE, GROUPS, smooth_hz=None)
    err = np.linalg.norm(s.acc[:, 0] - tr, axis=1)
    spread = np.sqrt(np.mean(np.linalg.norm(tr - tr.mean(0), axis=1) ** 2))
    assert err[:290].max() < 1e-9 and err[320:].max() < 1e-9
    # the spline-filled 0.1 s (+ trimmed edges, a quarter of the 2 Hz bounce) stays within 10 % of
    # the signal's spread
    assert np.sqrt(np.mean(err[290:320] ** 2)) < 0.1 * spread
    bad = ~np.isfinite(s.acc[:, 1]).all(axis=1)
    assert bad[400:450].all() and not bad[:395].any() and not bad[455:].any()  # that sensor, that gap only
    # two markers left for 0.15 s: the filled pose puts them where they were seen (only the twist
    # about their axis is interpolated), closer to the truth than the spline alone
    M2 = M.copy()
    M2[200:215, 2:4] = np.nan
    f = fit_cluster(M2[:, :4], rate=RATE)
    assert f.filled[200:215].all()
    for k in (0, 1):
        placed = rot.rotate(f.q[200:215], f.reference[k]) + f.p[200:215]
        np.testing.assert_allclose(placed, M2[200:215, k], atol=1e-9)
    exact = fit_cluster(M[:, :4], rate=RATE)
    err = np.abs(f.p[200:215] - exact.p[200:215]).max()
    M3 = M2.copy()
    M3[200:215, :4] = np.nan
    err_spline = np.abs(fit_cluster(M3[:, :4], rate=RATE).p[200:215] - exact.p[200:215]).max()
    assert err < err_spline
    # 0.5 mm marker noise (the Kiel clusters' median fit residual is 0.1–0.8 mm) and the default
    # 10 Hz low-pass: no abort, each group smoothed on its own
    rng = np.random.default_rng(1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RigidityWarning)  # both clusters are rigid
        sn = simulate_imu_from_markers(_markers(M + rng.normal(scale=0.0005, size=M.shape)), RATE, GROUPS)
    assert sn.meta["smooth_hz"] == 10.0 and np.isfinite(sn.acc[:, 0]).all()
    assert sn.meta["marker_fit"]["upper"]["filled_frames"] >= 10
    ref = _lowpass(tr, RATE, 10.0)
    assert np.corrcoef(np.linalg.norm(sn.acc[10:-10, 0], axis=1), np.linalg.norm(ref[10:-10], axis=1))[0, 1] > 0.95
    ok = np.isfinite(sn.acc[:, 1]).all(axis=1)
    assert ok[:395].all() and ok[460:].all()


def test_a_mislabelled_marker_is_reported():
    q, p, shapes, M = _body()
    rng = np.random.default_rng(2)
    M = M + rng.normal(scale=0.0005, size=M.shape)
    swap = rng.random(M.shape[0]) < 0.2  # m2 labelled as m3's neighbour in 20 % of the frames
    M[swap, 2] = M[swap, 3] + 0.03
    with pytest.warns(RigidityWarning, match=r"upper \(m0\+m1\+m2\+m3\) is not rigid.*marker m2 moves most"):
        s = simulate_imu_from_markers(_markers(M), RATE, GROUPS)
    assert s.meta["marker_fit"]["upper"]["fraction_above_tol"] > 0.15
    assert s.meta["marker_fit"]["lower"]["fraction_above_tol"] == 0.0
    f = fit_cluster(M[:, :4], rate=RATE)
    assert np.nanmedian(f.residual[swap]) > 10 * np.nanmedian(f.residual[~swap])


def test_sensor_placement_from_the_layout_and_estimated(tmp_path):
    q, p, shapes, M = _body(n=800)
    r_true, mount = np.array([0.03, -0.09, 0.04]), rot.from_rotvec([0.4, -0.3, 1.2])
    truth = _truth(q, p, shapes[1], r_true, mount)
    # the layout JSON places the sensor: offset (m, cluster frame) and rotation (quaternion or rotvec)
    f = tmp_path / "groups.json"
    f.write_text(json.dumps({"lower": {"markers": GROUPS["lower"], "offset": r_true.tolist(),
                                       "rotation": [0.4, -0.3, 1.2]}}))
    s = simulate_imu_from_markers(_markers(M), RATE, marker_groups(str(f)), smooth_hz=None)
    np.testing.assert_allclose(s.acc[:, 0], truth.acc[:, 0], atol=1e-8)
    np.testing.assert_allclose(s.gyr[:, 0], truth.gyr[:, 0], atol=1e-8)
    # estimated from noisy markers and a noisy accelerometer, on the first half only
    rng = np.random.default_rng(3)
    Mn = M + rng.normal(scale=0.001, size=M.shape)
    acc = truth.acc[:, 0] + rng.normal(scale=0.05, size=truth.acc[:, 0].shape)
    # 6 Hz: 1 mm noise on a 6 cm cluster makes the lever-arm regressor noisy (errors in variables,
    # see estimate_sensor_placement); at 10 Hz the fit finds only ~60 % of the lever arm
    est = estimate_sensor_placement(Mn[:, 4:], acc, RATE, frames=np.arange(20, 400), smooth_hz=6.0)
    assert np.linalg.norm(est.offset - r_true) < 0.01  # within 1 cm
    assert rot.angle_between(est.rotation, mount) < np.radians(2)
    assert est.rms_after < 0.5 * est.rms_before
    # the held-out half: the placed sensor follows the real one better than the centroid sensor
    placed = simulate_imu_from_markers(_markers(Mn), RATE, {"lower": est.as_group(GROUPS["lower"])})
    centroid = simulate_imu_from_markers(_markers(Mn), RATE, {"lower": GROUPS["lower"]})
    real = _lowpass(acc, RATE, 10.0)
    test = slice(420, 780)

    def r(s):
        return np.corrcoef(np.linalg.norm(s.acc[test, 0], axis=1), np.linalg.norm(real[test], axis=1))[0, 1]

    def rms(s):
        return np.sqrt(np.mean((np.linalg.norm(s.acc[test, 0], axis=1) - np.linalg.norm(real[test], axis=1)) ** 2))

    assert r(placed) > 0.95 and r(placed) > r(centroid) and rms(placed) < 0.7 * rms(centroid)
    with pytest.raises(ValueError, match="rotation"):
        simulate_imu_from_markers(_markers(M), RATE, {"lower": {"markers": GROUPS["lower"], "rotation": [1, 2]}})


KIEL = SHARED / "bids_motion_kiel_sample"


@needs_shared
def test_kiel_markers_follow_the_real_imus():
    """Real markers against the real IMUs of the same trial (README §7: acc in g, markers in mm,
    read and converted by io.bids): the well-marked segments follow at the 10 Hz default, the
    right forearm's mislabelled wrist marker is reported, and a lever arm fitted on the first half
    lifts the left shank on the second half."""
    from motionfusion.io.bids import read_bids_motion

    stem = "sub-pp003_task-obstacleHigh_tracksys-"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the file's unit metadata is wrong: the reader warns and converts
        mk = read_bids_motion(KIEL / f"{stem}omc_motion.tsv").markers
        imu = read_bids_motion(KIEL / f"{stem}imu_motion.tsv").imu
    groups = {"leftForeArm": ["lFrm", "lWrr", "lWru"], "leftUpperArm": ["lSho", "lUa", "lElbl"],
              "rightThigh": ["rTh1", "rTh2", "rTh3", "rTh4"], "sternum": ["mSter1", "mSter2", "mSter3"],
              "rightForeArm": ["rFrm", "rWrr", "rWru"], "leftShank": ["lSk1", "lSk2", "lSk3", "lSk4"]}
    lag = 1  # the systems were not started together: IMU sample n + 1 ↔ marker frame n (best mean r)
    n = min(mk.n_frames, imu.n_samples - lag)
    m2 = MarkerData(mk.labels, mk.positions[:n], mk.rate)
    real_raw = imu.acc[lag:lag + n]
    real = _lowpass(real_raw, imu.rate, 10.0)
    with pytest.warns(RigidityWarning, match="rightForeArm .* not rigid"):
        s = simulate_imu_from_markers(m2, mk.rate, groups)
    sl = slice(5, n - 5)

    def r(sim, k, name, sl=sl):
        a = np.linalg.norm(sim.acc[sl, k], axis=1)
        b = np.linalg.norm(real[sl, imu.names.index(name)], axis=1)
        ok = np.isfinite(a)
        return np.corrcoef(a[ok], b[ok])[0, 1]

    rs = {g: r(s, k, g) for k, g in enumerate(groups)}
    for g in ("leftForeArm", "leftUpperArm", "rightThigh"):
        assert rs[g] > 0.95, rs
    assert rs["sternum"] > 0.8, rs  # three markers, one of them flickering: gaps filled, edges trimmed
    raw = simulate_imu_from_markers(m2, mk.rate, {"sternum": groups["sternum"]}, smooth_hz=None)
    assert np.nanmean(np.linalg.norm(raw.acc[:, 0], axis=1)) > 2 * np.mean(np.linalg.norm(real[:, 1], axis=1))
    half = n // 2
    idx = [mk.index(x) for x in groups["leftShank"]]
    est = estimate_sensor_placement(m2.positions[:, idx], real_raw[:, imu.names.index("leftShank")], mk.rate,
                                    frames=np.arange(5, half))
    assert 0.03 < np.linalg.norm(est.offset) < 0.2  # a lever arm of centimetres, not metres
    placed = simulate_imu_from_markers(m2, mk.rate, {"leftShank": est.as_group(groups["leftShank"])})
    test = slice(half + 5, n - 5)
    k = list(groups).index("leftShank")
    assert r(placed, 0, "leftShank", test) > max(0.9, r(s, k, "leftShank", test) + 0.1)


@needs_shared
def test_simulate_imu_cli_from_bids_markers_with_placement(tmp_path, capsys):
    from motionfusion.cli import main

    groups = tmp_path / "kiel.json"
    groups.write_text(json.dumps({"leftForeArm": ["lFrm", "lWrr", "lWru"], "rightForeArm": ["rFrm", "rWrr", "rWru"],
                                  "leftShank": {"markers": ["lSk1", "lSk2", "lSk3", "lSk4"],
                                                "offset": [0.05, -0.03, 0.06], "rotation": [0.1, 0.0, 0.2]}}))
    out = tmp_path / "kiel.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reader's unit warnings (the file says m, holds mm)
        code = main(["simulate-imu", str(KIEL / "sub-pp003_task-obstacleHigh_tracksys-omc_motion.tsv"),
                     "--markers", str(groups), "-o", str(out), "--format", "json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    rows = {r["sensor"]: r for r in json.loads(cap.out)}
    assert "warning:" in cap.err and "rightForeArm" in cap.err and "not rigid" in cap.err
    assert "leftForeArm" not in cap.err
    assert 9.0 < rows["leftShank"]["mean_|acc|_m/s2"] < 11.0  # ~1 g while walking, in m/s²
