"""Cross-modal motion retrieval (thesis ch. 3): IMU queries against a mocap database.

* :mod:`.database` — the HDF5 motion database of virtual-sensor features (``db build``);
* :mod:`.dtw` — subsequence DTW (eq. 3.10) and full DTW, numba kernels, match extraction;
* :mod:`.search` — ranked matches of a query (``retrieve``);
* :mod:`.evaluation` — the quality measures μ_T, μ_F, α, β, max F (§3.2);
* :mod:`.experiments` — evaluation runs over query lists (``evaluate-retrieval``).

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["database", "dtw", "search", "evaluation", "experiments"]
_ATTRS = {
    "database": ["Clip", "Database", "build_database", "read_clip_list", "stream_features", "bundled_database"],
    "dtw": ["STEPS_THESIS", "STEPS_CLASSIC", "Match", "cost_matrix", "subsequence_dtw", "SubsequenceDTW", "dtw",
            "find_matches"],
    "search": ["RankedMatch", "NoMatchError", "distance_function", "rank_matches", "retrieve", "match_rows"],
    "evaluation": ["QueryResult", "quality_measures", "max_f_measure", "evaluate_query", "summarize", "confusion"],
    "experiments": ["evaluate_queries", "speed_experiment"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
