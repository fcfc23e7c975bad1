"""--shape in standard deviations refuses values far outside the model's bodies (a 12 m giant at +99σ)."""
import numpy as np
import pytest

from motionfusion.body import load
from motionfusion.body.recording import MAX_SHAPE_SIGMA, parse_shape
from motionfusion.errors import ParameterError


def test_absurd_sigma_is_refused_and_the_limit_is_still_a_human():
    body = load()
    with pytest.raises(ParameterError, match="99"):
        parse_shape("99", body)
    with pytest.raises(ParameterError, match="standard deviations"):
        parse_shape(f"0,-{MAX_SHAPE_SIGMA + 0.5}", body)
    # the extremes accepted are still adults. Adult stature (men and women together) has a mean of
    # about 1.70 m and an SD of about 0.10 m (0.07 m within one sex); the model's first component is
    # stature, so: the mean body is 1.70 ± 0.05 m, one σ of it changes the height by one adult SD
    # (0.07–0.13 m), the change is linear out to ±5σ (the component is linear in φ; 5 % slack for
    # the mesh's top and bottom vertices changing), and ±5σ stays within 1.1–2.3 m (±6 SD)
    sig = (-MAX_SHAPE_SIGMA, -1, 0, 1, MAX_SHAPE_SIGMA)
    h = {s: float(np.ptp(body.shape(parse_shape(f"{s}", body))[:, 2])) for s in sig}
    per_sigma = (h[1] - h[-1]) / 2
    assert abs(h[0] - 1.70) < 0.05, h
    assert 0.07 < per_sigma < 0.13, per_sigma
    for s in (-MAX_SHAPE_SIGMA, MAX_SHAPE_SIGMA):
        assert abs(h[s] - (h[0] + s * per_sigma)) < 0.05 * abs(s) * per_sigma, (s, h)
    assert 1.1 < h[-MAX_SHAPE_SIGMA] and h[MAX_SHAPE_SIGMA] < 2.3, h
