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
    for s in (MAX_SHAPE_SIGMA, -MAX_SHAPE_SIGMA):   # the extremes accepted are people (1.0–2.5 m tall)
        V = body.shape(parse_shape(f"{s}", body))
        assert 1.0 < np.ptp(V[:, 2]) < 2.5
