"""The shape fit on material that does not flatter it: a held-out anny body (not on the PCA space,
not a tuning body), rendered with the FULL mesh, structured-light noise, pose jitter, floor and
wall in the frame; fitted with the decimated mesh."""
from pathlib import Path

import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.errors import ParameterError
from motionfusion.evaluation.shape import evaluate_shape, pca_floor
from motionfusion.shape.clouds import person_cloud, person_from_points, views_from_depth
from motionfusion.shape.fit import MIN_POINTS, FitOptions, View, fit_shape
from motionfusion.shape.scan import read_body_set, scan_body

DATA = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "anny_bodies.npz"
SEED = 37  # held out: the fit's options were tuned on seeds 1-10, the benchmark reports 11-30
SEED4 = 31  # held out too; its K = 4 side views split into several image regions (view 3)


@pytest.fixture(scope="module")
def body():
    return load()


@pytest.fixture(scope="module")
def scanned(body):
    Vt = read_body_set(DATA, body)[SEED]
    sc = scan_body(body, rest_vertices=Vt, noise="structured-light", jitter_deg=15.0, seed=SEED)
    return Vt, sc


def test_segmentation_removes_floor_and_wall(body, scanned):
    Vt, sc = scanned
    views = views_from_depth(sc.depth, sc.intrinsics, sc.pose, sc.facing)
    root_xy = sc.truth["joints"][0, :2]
    for v in views:
        P = v.points
        assert P.shape[0] > 5000
        # nothing of the floor (z = 0; 4 cm band removed) and nothing of the wall 1.5 m behind the body
        assert np.percentile(P[:, 2], 0.5) > 0.03
        assert np.abs(P[:, 0] - root_xy[0]).max() < 0.8
        assert np.ptp(P[:, 2]) > 0.8 * np.ptp(Vt[:, 2])


def test_fit_beats_the_mean_body_by_far(body, scanned):
    Vt, sc = scanned
    views = views_from_depth(sc.depth, sc.intrinsics, sc.pose, sc.facing)
    r = fit_shape(body, views, options=FitOptions(levels=((400, 800, 6), (1500, 3000, 4), (None, None, 3))))
    e = evaluate_shape(body, r.phi, Vt)["mean_mm_no_head"]
    e0 = evaluate_shape(body, None, Vt)["mean_mm_no_head"]
    floor = evaluate_shape(body, pca_floor(body, Vt), Vt)["mean_mm_no_head"]
    # Kinect-v1 depth noise at the body's 2.7 m: sigma_z = 1.43e-3 z^2 = 10.4 mm per pixel
    sigma_z = 1.43e-3 * 2.7 ** 2 * 1000
    assert floor < e < floor + sigma_z
    assert e < 0.3 * e0
    assert r.poses.shape == (2, body.n_channels) and np.isfinite(r.residual_mm)
    # the fitted height follows the true one (mean body 1.71 m, this body is taller)
    assert abs(np.ptp(r.rest_vertices[:, 2]) - np.ptp(Vt[:, 2])) < 0.03


def test_empty_or_tiny_clouds_are_clear_errors(body, scanned):
    _, sc = scanned
    with pytest.raises(ParameterError, match="no person"):
        person_cloud(np.full(sc.intrinsics.shape, np.nan), sc.intrinsics, sc.pose)
    # only floor and wall: no person-sized region
    bg = sc.background
    with pytest.raises(ParameterError, match="person"):
        person_cloud(bg, sc.intrinsics, sc.pose)
    with pytest.raises(ParameterError, match=str(MIN_POINTS)):
        View(np.random.default_rng(0).normal(size=(MIN_POINTS - 1, 3)), [3.0, 0, 1])
    rng = np.random.default_rng(1)
    with pytest.raises(ParameterError, match="no person"):
        person_from_points(rng.uniform(-1, 1, size=(100, 3)))


def test_pose_only_fit_keeps_phi(body):
    V = body.pose(None, None, mesh="full").vertices
    front = View(V[V[:, 0] > 0.0] + [0.05, 0.02, 0.0], camera_center=[3.0, 0.0, 1.0], facing=0.0)
    phi0 = body.shape_std * 0.5
    r = fit_shape(body, [front], phi0=phi0, fit_phi=False,
                  options=FitOptions(levels=((300, 600, 3),), gates=(0.2,)))
    assert np.array_equal(r.phi, phi0)


def test_camera_frame_obj_clouds_with_floor_and_wall(tmp_path, body, scanned, capsys):
    """PDT13-style input: vertex-only OBJ clouds in the camera frame, nothing segmented yet."""
    import json

    from motionfusion.cli import main
    from motionfusion.sensors.depth_camera import depth_to_points

    Vt, sc = scanned
    names = []
    for k in range(2):
        P = depth_to_points(sc.depth[k], sc.intrinsics, None, flat=True)
        p = tmp_path / f"view{k}.obj"
        np.savetxt(p, P, fmt="v %.5f %.5f %.5f")
        names.append(str(p))
    truth = tmp_path / "truth.obj"
    np.savetxt(truth, Vt, fmt="v %.6f %.6f %.6f")
    out = tmp_path / "s.h5"
    assert main(["shape", "fit", *names, "-o", str(out), "--format", "json"]) == 0
    capsys.readouterr()
    assert main(["evaluate-shape", str(out), "--truth", str(truth), "--format", "json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    e0 = evaluate_shape(body, None, Vt)["mean_mm_no_head"]
    assert ev["mean_mm_no_head"] < 0.3 * e0


@pytest.fixture(scope="module")
def scanned4(body):
    Vt = read_body_set(DATA, body)[SEED4]
    sc = scan_body(body, rest_vertices=Vt, views=4, noise="structured-light", jitter_deg=15.0, seed=SEED4)
    return Vt, sc


def _posed_truth(body, rest, pose):
    """The scanned body's full mesh in one of its scan poses (as scan_body poses it)."""
    from motionfusion.body.model import BodyModel, skin_vertices
    from motionfusion.shape.scan import skeleton_shape

    sk = BodyModel.load(body.source or None, n_shape=body.n_shape_max)
    R, t, _, _ = sk.bone_transforms(skeleton_shape(sk, rest), pose)
    return skin_vertices(rest, body.full.skin_index, body.full.skin_weight, R, t)[0]


def test_side_views_keep_the_whole_body(body, scanned4):
    """In profile the near arm hides a band of the torso and the far leg is behind a depth jump:
    the body is several image regions. All of them belong to the person (the largest alone lost
    head and upper torso)."""
    from scipy.spatial import cKDTree

    Vt, sc = scanned4
    for k in (1, 3):
        V = _posed_truth(body, Vt, sc.truth["poses"][k])
        P = person_cloud(sc.depth[k], sc.intrinsics, sc.pose)
        # top of the head seen within the depth noise (sigma_z ~ 10 mm at 2.7 m; head top is grazing)
        assert abs(P[:, 2].max() - V[:, 2].max()) < 0.03
        # feet down to the removed 4 cm floor band
        assert P[:, 2].min() < 0.06
        # nothing that is not the body (3 sigma_z plus the 2 cm mesh spacing at grazing angles)
        assert cKDTree(V).query(P)[0].max() < 0.05
        # every visible body part: the near arm reaches towards the camera
        near = V[:, 0] > np.percentile(V[:, 0], 95)
        assert cKDTree(P).query(V[near])[0].mean() < 0.03


def _turn_errors_deg(body, r, truth):
    iz = body.channel_names.index("root.rz")
    jz = list(truth["channel_names"]).index("root.rz")
    d = np.degrees(r.poses[:, iz] - truth["poses"][:, jz])
    return (d + 180.0) % 360.0 - 180.0


def test_four_views_are_not_worse_than_two(body, scanned4):
    """K = 4 (every 90°) on a held-out body is not worse than front/back alone.

    Tolerance: on the tuning bodies (seeds 1-10) the per-body difference K4 - K2 has mean
    -0.02 mm and sigma 1.0 mm (max +1.4); 2 sigma = 2 mm. Before the side views were segmented
    whole and the turn was held, K = 4 was 4-80 mm worse on 8 of those 10 bodies."""
    Vt, sc4 = scanned4
    sc2 = scan_body(body, rest_vertices=Vt, views=2, noise="structured-light", jitter_deg=15.0, seed=SEED4)
    r2 = fit_shape(body, views_from_depth(sc2.depth, sc2.intrinsics, sc2.pose, sc2.facing))
    r4 = fit_shape(body, views_from_depth(sc4.depth, sc4.intrinsics, sc4.pose, sc4.facing))
    e2 = evaluate_shape(body, r2.phi, Vt)["mean_mm_no_head"]
    e4 = evaluate_shape(body, r4.phi, Vt)["mean_mm_no_head"]
    assert e4 < e2 + 2.0
    # every view keeps its turn: the user's turn is jittered by +-15 deg, the fit finds it to
    # within half of that (side views drifted by 20-90 deg)
    assert np.abs(_turn_errors_deg(body, r4, sc4.truth)).max() < 7.5
    assert np.abs(_turn_errors_deg(body, r2, sc2.truth)).max() < 7.5


def test_fit_recovers_a_body_of_the_model(body):
    """A body on the model's own PCA space (known phi, +-1.5 sigma per component), scanned with
    structured-light noise: the fit averages the per-pixel noise (sigma_z = 10.4 mm at 2.7 m)
    down to well under half of it (measured 2.0-3.3 mm on three such bodies; 1.1-1.4 mm noiseless:
    the decimated mesh and unseen flanks)."""
    rng = np.random.default_rng(5)
    phi = body.shape_std * rng.uniform(-1.5, 1.5, body.n_shape)
    sc = scan_body(body, phi=phi, views=2, noise="structured-light", jitter_deg=15.0, seed=100)
    r = fit_shape(body, views_from_depth(sc.depth, sc.intrinsics, sc.pose, sc.facing))
    e = evaluate_shape(body, r.phi, body.shape(phi, mesh="full"))["mean_mm_no_head"]
    e0 = evaluate_shape(body, None, body.shape(phi, mesh="full"))["mean_mm_no_head"]
    sigma_z = 1.43e-3 * 2.7 ** 2 * 1000
    assert e < 0.5 * sigma_z
    assert e < 0.2 * e0  # measured 0.14 of the mean body's error
    # the dominant components (stature, girth) are found to a fraction of their spread
    assert np.all(np.abs(r.phi[:3] - phi[:3]) < 0.3 * body.shape_std[:3])
