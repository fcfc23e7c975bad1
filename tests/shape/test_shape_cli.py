"""motionfusion scan → shape fit → evaluate-shape, and body sample's guards (without the [body] extra)."""
import json

import numpy as np
import pytest

from motionfusion.cli import main


def test_scan_fit_evaluate(tmp_path, capsys):
    scan, shape, png = tmp_path / "scan.h5", tmp_path / "shape.h5", tmp_path / "err.png"
    assert main(["scan", "--body", "1.5,-1,0.5", "-o", str(scan), "--seed", "2", "--pose-jitter", "10"]) == 0
    capsys.readouterr()
    assert main(["shape", "fit", str(scan), "-o", str(shape), "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"seconds", "residual_mm", "iterations", "phi_mm"} <= set(out) and out["views"] == 2
    assert main(["evaluate-shape", str(shape), "--truth", str(scan), "--format", "json", "--plot", str(png)]) == 0
    ev = json.loads(capsys.readouterr().out)
    for k in ("mean_mm", "std_mm", "max_mm", "mean_mm_no_head", "max_mm_no_head", "per_part"):
        assert k in ev
    # a model body (on the PCA space) seen by a noisy Kinect at 2.7 m: well under the noise σ_z ≈ 10 mm
    assert ev["mean_mm_no_head"] < 10.0 and png.stat().st_size > 10000
    # outputs are not overwritten, and render/body show accept the SHAPE.h5 through load_shape_arg
    assert main(["shape", "fit", str(scan), "-o", str(shape)]) == 2
    from motionfusion.body import load
    from motionfusion.shape.io import load_shape_arg, read_shape

    assert np.array_equal(load_shape_arg(str(shape), load()), read_shape(shape).phi)


def test_clouds_without_a_person_are_user_errors(tmp_path, capsys):
    from motionfusion.io.pointcloud import write_ply
    from motionfusion.sensors.point_cloud import PointCloud

    rng = np.random.default_rng(0)
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    write_ply(a, PointCloud(rng.uniform(-0.1, 0.1, size=(200, 3)) + [0, 0, 2.5]))
    write_ply(b, PointCloud(rng.uniform(-0.1, 0.1, size=(200, 3)) + [0, 0, 2.5]))
    assert main(["shape", "fit", str(a), str(b), "-o", str(tmp_path / "s.h5")]) == 2
    assert "no person" in capsys.readouterr().err
    assert not (tmp_path / "s.h5").exists()


def test_body_sample_refuses_the_pca_seeds(tmp_path, capsys):
    assert main(["body", "sample", "--seed", "20130", "-o", str(tmp_path / "b.obj")]) == 2
    assert "PCA" in capsys.readouterr().err


def test_sampled_body_reproduces_the_stored_one():
    """--seed alone reproduces a body (needs the [body] extra; ~1 min on first use for anny's cache)."""
    pytest.importorskip("anny")
    from pathlib import Path

    from motionfusion.body import load
    from motionfusion.body.sample import sample_body
    from motionfusion.shape.scan import read_body_set

    body = load()
    stored = read_body_set(Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "anny_bodies.npz", body)
    b = sample_body(7, body=body)
    assert np.abs(b.vertices - stored[7]).max() < 1e-4  # float16 storage
