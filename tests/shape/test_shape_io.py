"""SHAPE.h5 round trip and the --shape argument."""
import h5py
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.errors import FormatError
from motionfusion.io.atomic import OutputExistsError
from motionfusion.shape.io import ShapeResult, is_shape_file, load_shape_arg, read_shape, write_shape


@pytest.fixture(scope="module")
def body():
    return load()


def _result(body):
    phi = body.shape_std * np.linspace(-1, 1, body.n_shape)
    return ShapeResult(phi=phi, poses=np.arange(2 * body.n_channels, dtype=float).reshape(2, -1) * 1e-3,
                       channel_names=body.channel_names, rest_vertices=body.shape(phi, mesh="full"),
                       inputs=["a.png", "b.png"], residual_mm=4.5, iterations=12, seconds=1.5, method="lm",
                       meta={"facing_deg": [0.0, 180.0]})


def test_round_trip_and_shape_argument(tmp_path, body):
    r = _result(body)
    p = tmp_path / "s.h5"
    write_shape(p, r)
    with pytest.raises(OutputExistsError):
        write_shape(p, r)
    q = read_shape(p)
    assert np.array_equal(q.phi, r.phi) and np.array_equal(q.poses, r.poses)
    assert q.channel_names == body.channel_names and q.inputs == r.inputs and q.meta == r.meta
    assert np.allclose(q.rest_vertices, r.rest_vertices, atol=1e-6)  # float32 storage
    with h5py.File(p) as f:
        assert f["shape/phi"].shape == (body.n_shape,) and f["shape/rest_vertices"].shape == (body.full.n_vertices, 3)
    assert is_shape_file(p) and not is_shape_file(tmp_path / "none.h5")
    assert np.array_equal(load_shape_arg(str(p), body), r.phi)
    assert np.allclose(load_shape_arg("2,-1", body)[:2], [2 * body.shape_std[0], -body.shape_std[1]])
    # a φ with fewer components is padded, with more non-zero ones refused
    short = load(n_shape=5)
    with pytest.raises(ValueError, match="n_shape"):
        load_shape_arg(str(p), short)


def test_bad_files(tmp_path, body):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as f:
        f.attrs["format_version"] = 2
        f.create_group("motion")
    with pytest.raises(FormatError, match="shape"):
        read_shape(p)
    (tmp_path / "t.h5").write_text("not hdf5")
    with pytest.raises(FormatError):
        read_shape(tmp_path / "t.h5")
