"""A sharded database gives exactly the single-file results (matches, Δ, evaluation), built and
searched in process or on a LocalCluster."""
import csv
from pathlib import Path

import numpy as np
import pytest

from motionfusion.io.formats import load_clip
from motionfusion.retrieval.database import Database, build_database, read_clip_list
from motionfusion.retrieval.experiments import evaluate_queries, query_features
from motionfusion.retrieval.search import retrieve
from motionfusion.retrieval.shards import ShardedDatabase, build_sharded_database, open_database
from motionfusion.sensors.noise import NoiseModel

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


@pytest.fixture(scope="module")
def dbs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("shards")
    rows = read_clip_list(DATA / "clips.csv", "hdm05_class")
    db_rows = [r for r in rows if r["actor"] != "tr"][:14]
    kw = dict(sensors="thesis-ch3", noise=NoiseModel(), seed=5)
    single = build_database(db_rows, tmp / "single.h5", "hdm05_class", progress=False, **kw)
    sharded = build_sharded_database(db_rows, tmp / "sharded", "hdm05_class", shard_clips=4, **kw)
    return single, sharded, [r for r in rows if r["actor"] == "tr"][:4]


def test_sharded_equals_single_file(dbs):
    single, sharded, queries = dbs
    with Database(single) as a, ShardedDatabase(sharded) as b:
        assert len(b.shards) == 4 and b.n_frames == a.n_frames
        assert [(c.file, c.start, c.stop) for c in b.clips] == [(c.file, c.start, c.stop) for c in a.clips]
        np.testing.assert_array_equal(b.features("ghat"), a.features("ghat"))  # same noise per clip
        np.testing.assert_array_equal(b.clip_of, a.clip_of)
        for q in queries:
            X = query_features(a, load_clip(q))["ghat"]
            ma, da = retrieve(a, X, "ghat", top=8)
            mb, db_ = retrieve(b, X, "ghat", top=8)
            np.testing.assert_array_equal(da, db_)
            assert [(m.start, m.end, m.cost, m.clip, m.label) for m in ma] == \
                   [(m.start, m.end, m.cost, m.clip, m.label) for m in mb]
        ra, _, _ = evaluate_queries(a, queries, "hdm05_class", features=("ghat",), progress=False)
        rb, _, _ = evaluate_queries(b, queries, "hdm05_class", features=("ghat",), progress=False)
        assert [(r.alpha, r.beta, r.max_f) for r in ra] == [(r.alpha, r.beta, r.max_f) for r in rb]


def test_sharded_search_on_a_local_cluster(dbs):
    single, sharded, queries = dbs
    with Database(single) as a, open_database(sharded, scheduler="local:2") as b:
        X = query_features(a, load_clip(queries[0]))["a"]
        ma, _ = retrieve(a, X, "a", top=5)
        mb, _ = retrieve(b, X, "a", top=5)
        assert [(m.start, m.end, m.cost) for m in ma] == [(m.start, m.end, m.cost) for m in mb]
