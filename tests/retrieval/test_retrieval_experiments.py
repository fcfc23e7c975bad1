"""speed_experiment: an instance's cost is its own, whatever sits beside it in the document."""
import numpy as np

from motionfusion.datasets import bundled
from motionfusion.retrieval.database import read_clip_list
from motionfusion.retrieval.experiments import speed_experiment

ROWS = read_clip_list(bundled("hdm05", "clips.csv"), "thesis_class")


def test_touching_instances_do_not_borrow_the_query_s_own_zero():
    """With one distractor for three speeds the 1× and 2× instances touch. Only the query itself
    (the 1× instance) may cost 0: re-timing by 2 quadruples the accelerations, so the 2× instance
    must cost more than nothing (it was read as 0, the 1× zero at its border, before)."""
    out = speed_experiment(ROWS[10:11], ROWS[5], "thesis_class", speeds=(0.5, 1.0, 2.0), features=("a", "ahat"))
    for f in ("a", "ahat"):
        rel = out[f]["relative_cost_by_speed"]
        assert rel["1.0"] == 0.0
        assert rel["2.0"] > 0.1, (f, rel)
        assert np.isfinite(rel["2.0"]) and np.isfinite(rel["0.5"])

