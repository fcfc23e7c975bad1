import numpy as np
import pytest

from motionfusion import rotations as rot
from motionfusion.errors import FormatError, ParameterError
from motionfusion.sensors.calibration import Calibration


def test_apply_inverse_compose_are_consistent():
    rng = np.random.default_rng(0)
    q1 = rot.normalize(rng.normal(size=4))
    q2 = rot.normalize(rng.normal(size=4))
    ab = Calibration("a", "b", q1, [0.1, -0.2, 0.3], 0.5)
    bc = Calibration("b", "c", q2, [1.0, 0.0, -1.0], -0.2)
    p = rng.normal(size=(7, 3))
    np.testing.assert_allclose(ab.inverse().apply_points(ab.apply_points(p)), p, atol=1e-12)
    np.testing.assert_allclose(ab.compose(bc).apply_points(p), ab.apply_points(bc.apply_points(p)), atol=1e-12)
    assert ab.compose(bc).offset_s == pytest.approx(0.3)
    # orientations: q_x_a = q_a_b ∘ q_x_b maps a sensor vector the same way as rotating its image
    qs = rot.normalize(rng.normal(size=(5, 4)))
    v = rng.normal(size=(5, 3))
    np.testing.assert_allclose(rot.rotate(ab.apply_orientations(qs), v), ab.apply_vectors(rot.rotate(qs, v)),
                               atol=1e-12)
    with pytest.raises(ParameterError):
        bc.compose(ab)  # a is not c


def test_json_round_trip_and_errors(tmp_path):
    c = Calibration("camera", "ENU", rot.from_axis_angle([1, 0, 0], 0.3), [0, 0, 1.2], 0.04, {"method": "test"})
    p = tmp_path / "c.json"
    p.write_text(c.to_json())
    c2 = Calibration.read(p)
    np.testing.assert_allclose(c2.q_a_b, c.q_a_b)
    np.testing.assert_allclose(c2.t_a_b, c.t_a_b)
    assert (c2.a, c2.b, c2.offset_s, c2.meta) == ("camera", "ENU", 0.04, {"method": "test"})
    p.write_text('{"a": "x", "q_a_b": [0, 0, 0, 0]}')
    with pytest.raises(FormatError, match="q_a_b"):
        Calibration.read(p)
    p.write_text('{"a": "x", "offset": 1}')
    with pytest.raises(FormatError, match="unknown calibration field"):
        Calibration.read(p)
    p.write_text('{"a": ')
    with pytest.raises(FormatError, match=":1"):
        Calibration.read(p)
