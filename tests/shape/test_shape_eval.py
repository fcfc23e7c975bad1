"""Table 5.1 protocol: pose compensation, head removal, per part; the PCA floor."""
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.evaluation.shape import evaluate_shape, pca_floor
from motionfusion.shape.fit import head_mask


@pytest.fixture(scope="module")
def body():
    return load()


def test_pose_is_compensated_and_head_counted_apart(body):
    rng = np.random.default_rng(3)
    phi = rng.normal(size=body.n_shape) * body.shape_std
    ch = np.zeros(body.n_channels)
    names = body.channel_names
    ch[names.index("root.tx")] = 0.05
    ch[names.index("lhumerus.rx")] = 0.2
    ch[names.index("root.rz")] = 0.1
    truth = body.pose(phi, ch, mesh="full").vertices
    raw = evaluate_shape(body, phi, truth, compensate=False)
    comp = evaluate_shape(body, phi, truth)
    assert raw["mean_mm"] > 30 and comp["max_mm"] < 0.5  # the same shape in another pose: no error left
    # a bump on the head only shows with the head
    head = head_mask(body)
    assert 3000 < head.sum() < 5000
    bumped = body.shape(phi, mesh="full").copy()
    bumped[head] += 0.01 * body.rest_normals(phi, mesh="full")[head]  # a 1 cm thicker head: no pose undoes it
    e = evaluate_shape(body, phi, bumped)
    assert e["mean_mm_no_head"] < 2.0 < 5.0 < e["per_part"]["head"]["mean_mm"]
    assert set(e["per_part"]) == {"larm", "rarm", "lleg", "rleg", "body", "head"}


def test_pca_floor_is_exact_on_the_model_and_positive_off_it(body):
    rng = np.random.default_rng(4)
    phi = rng.normal(size=body.n_shape) * body.shape_std
    truth = body.shape(phi, mesh="full")
    assert np.allclose(pca_floor(body, truth), phi, atol=1e-6)
    body30 = load(n_shape=30)
    phi30 = rng.normal(size=30) * body30.shape_std
    off = body30.shape(phi30, mesh="full")  # components 14-30 are outside the 13-component space
    f = evaluate_shape(body, pca_floor(body, off), off)["mean_mm"]
    m = evaluate_shape(body, None, off)["mean_mm"]
    assert 0.1 < f < m
