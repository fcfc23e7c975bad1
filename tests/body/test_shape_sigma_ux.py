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
    # the extremes accepted are still adults: adult stature has a mean of about 1.70 m and an SD of
    # about 0.10 m, so ±5 SD spans 1.2–2.2 m; the model's first component is stature, so its ±5σ
    # bodies must fall in that span (widened by 10 cm), on either side of the mean body
    h = {s: float(np.ptp(body.shape(parse_shape(f"{s}", body))[:, 2])) for s in (-MAX_SHAPE_SIGMA, 0, MAX_SHAPE_SIGMA)}
    assert 1.6 < h[0] < 1.8
    assert 1.1 < h[-MAX_SHAPE_SIGMA] < h[0] < h[MAX_SHAPE_SIGMA] < 2.3
