"""Database, search, quality measures and the evaluation protocol on the bundled HDM05 clips."""
import csv
import json

import numpy as np
import pytest

from motionfusion.cli import main
from motionfusion.datasets import bundled
from motionfusion.errors import FormatError
from motionfusion.io.atomic import OutputExistsError
from motionfusion.retrieval.database import Database, build_database, clip_stream, read_clip_list, stream_features
from motionfusion.retrieval.evaluation import max_f_measure, quality_measures
from motionfusion.retrieval.search import RankedMatch, retrieve

CLIPS = bundled("hdm05", "clips.csv")


@pytest.fixture(scope="module")
def db_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("db") / "hdm05.h5"
    build_database(read_clip_list(CLIPS, "hdm05_class"), p, "hdm05_class", progress=False)
    return p


def test_database_layout_and_lazy_features(db_path):
    rows = read_clip_list(CLIPS, "hdm05_class")
    with Database(db_path) as db:
        assert len(db.clips) == 55 and db.rate == 50 and db.layout == "thesis-ch3"
        assert db.clips[-1].stop == db.n_frames
        # every frame carries its clip's label; clips are contiguous
        for i, c in enumerate(db.clips):
            assert set(db.labels[c.start:c.stop]) == {c.label} and np.all(db.clip_of[c.start:c.stop] == i)
        # stored features equal a fresh simulation of the clip
        from motionfusion.io.formats import load_motion

        r = rows[7]
        f = stream_features(clip_stream(load_motion(r["path"], asf=r["asf_path"]), "thesis-ch3"))
        c = db.clips[7]
        for k in ("a", "ahat", "ghat"):
            np.testing.assert_allclose(db.features(k, c.start, c.stop), f[k], atol=1e-6)  # float32 storage
        assert db.features("ghat").shape[1] == 10 and db.features("a").shape[1] == 15
        assert sum(x.shape[0] for x in db.iter_features("a", chunk=1000)) == db.n_frames


def test_no_overwrite_and_bad_csv(db_path, tmp_path):
    with pytest.raises(OutputExistsError):
        build_database(read_clip_list(CLIPS, "hdm05_class")[:2], db_path, "hdm05_class", progress=False)
    # outputs are checked before any clip is simulated (a generator that fails if it is read)
    def no_work():
        raise AssertionError("clips were read before the output was checked")
        yield

    with pytest.raises(FileNotFoundError, match=r"nofolder/x.h5: output folder"):
        build_database(no_work(), tmp_path / "nofolder" / "x.h5", "hdm05_class", progress=False)
    with pytest.raises(OutputExistsError):
        build_database(no_work(), db_path, "hdm05_class", progress=False)
    with pytest.raises(FormatError, match="no column 'kind'"):
        read_clip_list(CLIPS, "kind")
    bad = tmp_path / "c.csv"
    bad.write_text("file,label\nnothere.amc,x\n")
    with pytest.raises(FormatError, match=r"c.csv:2: file 'nothere.amc' does not exist"):
        read_clip_list(bad, "label")


def test_a_clip_of_the_database_finds_itself_first(db_path):
    with Database(db_path) as db:
        c = db.clips[20]
        X = db.features("ghat", c.start, c.stop)
        matches, delta = retrieve(db, X, "ghat", top=5)
        assert matches[0].cost < 1e-6 and matches[0].label == c.label
        assert abs(matches[0].start - c.start) <= 1 and abs(matches[0].end - (c.stop - 1)) <= 1
        assert [m.rank for m in matches] == [1, 2, 3, 4, 5]
        assert all(matches[i].cost <= matches[i + 1].cost for i in range(4))
        with pytest.raises(ValueError, match="feature dimensions"):
            retrieve(db, X[:, :4], "ghat")


def test_matches_lie_in_one_clip_and_are_disjoint(db_path):
    from motionfusion.retrieval.dtw import subsequence_dtw
    from motionfusion.retrieval.search import distance_function, match_rows

    with Database(db_path) as db:
        # a query straddling two clips: before the per-clip search its best match did too
        c1, c2 = db.clips[20], db.clips[21]
        X = db.features("ghat", c1.stop - 60, c2.start + 60)
        matches, _ = retrieve(db, X, "ghat", top=40)
        clip_of = db.clip_of
        for m in matches:
            assert clip_of[m.start] == clip_of[m.end] == m.clip and m.label == db.clips[m.clip].label
        for r in match_rows(db, matches):
            assert 0 <= r["start_s"] <= r["end_s"]
        # one hit per neighbourhood: ranked matches share no frame
        iv = sorted((m.start, m.end) for m in matches)
        assert all(a[1] < b[0] for a, b in zip(iv, iv[1:]))
        # per-clip Δ is exactly the DTW of the query against that clip alone
        delta, start = distance_function(db, X, "ghat", chunk=777)
        for c in (db.clips[0], c1, c2, db.clips[-1]):
            d_ref, s_ref = subsequence_dtw(X, db.features("ghat", c.start, c.stop))
            np.testing.assert_array_equal(delta[c.start:c.stop], d_ref)
            fin = np.isfinite(d_ref)
            np.testing.assert_array_equal(start[c.start:c.stop][fin], s_ref[fin] + c.start)


def test_db_build_progress_counts_frames(tmp_path, monkeypatch):
    import motionfusion.sensors.virtual as virtual

    monkeypatch.setattr(virtual, "FK_CHUNK", 50)  # so that one clip reports several steps
    rows = read_clip_list(CLIPS, "hdm05_class")[:2]
    seen = []
    build_database(rows, tmp_path / "two.h5", "hdm05_class", progress=lambda d, n, s: seen.append((d, n)))
    from motionfusion.io.formats import load_motion

    frames = [load_motion(r["path"], asf=r["asf_path"]).n_frames for r in rows]
    assert seen[-1] == (sum(frames), sum(frames))
    done = [d for d, _ in seen]
    assert done == sorted(done) and len(seen) > 4  # within-clip steps, not one per clip


def test_clips_too_short_for_the_query_are_skipped_exactly(db_path):
    from motionfusion.retrieval.dtw import SubsequenceDTW, subsequence_dtw
    from motionfusion.retrieval.search import distance_function

    with Database(db_path) as db:
        lens = sorted(c.stop - c.start for c in db.clips)
        K = 3 * lens[len(lens) // 2]  # half of the clips are shorter than a third of the query
        c0 = db.clips[0]
        X = np.tile(db.features("ghat", c0.start, c0.stop), (K // (c0.stop - c0.start) + 1, 1))[:K]
        search = SubsequenceDTW(X)
        assert search.min_match_length() == -(-(K - 1) // 3) + 1
        delta, start = distance_function(db, X, "ghat")
        for c in db.clips[:12]:
            d_ref, s_ref = subsequence_dtw(X, db.features("ghat", c.start, c.stop))
            np.testing.assert_array_equal(delta[c.start:c.stop], d_ref)
            if c.stop - c.start < search.min_match_length():
                assert np.isinf(d_ref).all() and (start[c.start:c.stop] == -1).all()
        # a query one frame shorter than that bound does reach the longest clip
        L = lens[-1]
        assert SubsequenceDTW(np.zeros((3 * (L - 1) + 1, 2))).min_match_length() == L
        assert SubsequenceDTW(np.zeros((50, 2)), step_sizes_sigma="classic").min_match_length() == 1


def test_reset_equals_a_fresh_search():
    from motionfusion.retrieval.dtw import SubsequenceDTW

    rng = np.random.default_rng(3)
    X, A, B = rng.standard_normal((30, 4)), rng.standard_normal((200, 4)), rng.standard_normal((150, 4))
    s = SubsequenceDTW(X)
    s.update(A)
    s.reset()
    d, st = s.update(B)
    d0, st0 = SubsequenceDTW(X).update(B)
    np.testing.assert_array_equal(d, d0)
    np.testing.assert_array_equal(st[np.isfinite(d)], st0[np.isfinite(d0)] + 200)


def test_empty_results_and_bad_max_cost_are_errors(db_path, capsys, tmp_path):
    from motionfusion.errors import ParameterError
    from motionfusion.retrieval.search import NoMatchError

    with Database(db_path) as db:
        c = db.clips[3]
        X = db.features("ghat", c.start, c.stop)
        for bad in (-1.0, float("nan")):
            with pytest.raises(ParameterError, match="max.cost must be a number >= 0"):
                retrieve(db, X, "ghat", max_cost=bad)
        with pytest.raises(NoMatchError, match=r"no match below --max-cost 1e-09 \(the best match costs"):
            retrieve(db, X + 0.3, "ghat", max_cost=1e-9)
        longest = max(k.stop - k.start for k in db.clips)
        Xl = np.tile(X, (3 * longest // len(X) + 2, 1))
        with pytest.raises(NoMatchError, match="is longer than every clip allows"):
            retrieve(db, Xl, "ghat")
    clip = bundled("hdm05", "amc", "HDM_mm_squat1Reps_037_120.amc.gz")
    for extra, needle in ((["--max-cost", "-1"], "--max-cost must be a number >= 0"),
                          (["--max-cost", "0"], "no match below --max-cost 0")):
        code = main(["retrieve", str(db_path), str(clip), "--plot", str(tmp_path / "d.png")] + extra)
        err = capsys.readouterr().err
        assert code == 2 and needle in err, err
        assert not (tmp_path / "d.png").exists()


def test_quality_measures_by_hand():
    delta = np.array([5.0, 4, 1, 4, 5, 6, 7, 2, 8, 9, 10, 3])
    mu_t, mu_f, mu_f5 = quality_measures(delta, [(2, 3)], K=2)  # neighbourhood [1, 3]
    fa = np.array([5.0, 5, 6, 7, 2, 8, 9, 10, 3])
    assert mu_t == 1.0 and mu_f == pytest.approx(fa.mean())
    assert mu_f5 == pytest.approx(fa[fa <= np.quantile(fa, 0.05)].mean())


def test_max_f_counts_each_true_clip_once():
    class DB:
        from motionfusion.retrieval.database import Clip

        clips = [Clip("a", "x", 0, 10, {}), Clip("b", "y", 10, 20, {}), Clip("c", "x", 20, 30, {})]

    ms = [RankedMatch(1, 0, 9, 0.1, "x", 0), RankedMatch(2, 1, 8, 0.2, "x", 0),
          RankedMatch(3, 12, 18, 0.3, "y", 1), RankedMatch(4, 21, 29, 0.4, "x", 2)]
    # ranks: TP 1 (P1 R.5 F.667), dup (P.5 R.5), false, TP 2 (P.5 R1 F.667)
    assert max_f_measure(ms, DB, "x", [0, 2]) == pytest.approx(2 / 3)
    ms2 = [ms[0], ms[3]]
    assert max_f_measure(ms2, DB, "x", [0, 2]) == pytest.approx(1.0)


def test_evaluate_retrieval_cli_and_thesis_ordering(db_path, tmp_path, capsys):
    # queries: the bundled clips plus one whose class the database does not have
    q = tmp_path / "q.csv"
    rows = list(csv.DictReader(open(CLIPS)))
    with open(q, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({**r, "file": str(bundled("hdm05", r["file"])), "asf": str(bundled("hdm05", r["asf"]))})
        w.writerow({**rows[0], "file": str(bundled("hdm05", rows[0]["file"])),
                    "asf": str(bundled("hdm05", rows[0]["asf"])), "hdm05_class": "cartwheel"})
    out = tmp_path / "ev"
    code = main(["evaluate-retrieval", str(db_path), "--queries", str(q), "--label-column", "hdm05_class",
                 "--out", str(out), "--format", "json"])
    assert code == 0
    table = json.loads(capsys.readouterr().out)
    s = json.loads((out / "summary.json").read_text())
    assert s["skipped_queries"] == [{"file": str(bundled("hdm05", rows[0]["file"])), "label": "cartwheel"}]
    al = {f: v["alpha"] for f, v in s["features"].items()}
    # the thesis's qualitative result: gravity-based directions separate best, raw accelerations worst
    assert al["ghat"] < al["ahat"] < al["a"], al
    assert {t["feature"] for t in table} == {"a", "ahat", "ghat"}
    for name in ("summary.md", "queries.csv", "confusion_ghat.png", "true_matches_a.png", "distance_function.png"):
        assert (out / name).stat().st_size > 0
    # an earlier report is not replaced without --force
    before = (out / "summary.json").read_bytes()
    argv = ["evaluate-retrieval", str(db_path), "--queries", str(q), "--label-column", "hdm05_class",
            "--out", str(out), "--features", "ghat"]
    capsys.readouterr()
    assert main(argv) == 2
    assert "queries.csv: output exists; pass --force" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == before
    assert main(argv + ["--force"]) == 0
    assert (out / "summary.json").read_bytes() != before


def test_retrieve_cli_with_imu_query(db_path, tmp_path, capsys):
    sim = tmp_path / "q.h5"
    clip = bundled("hdm05", "amc", "HDM_mm_squat1Reps_037_120.amc.gz")
    assert main(["simulate-imu", str(clip), "-o", str(sim), "--smooth-hz", "10"]) == 0
    capsys.readouterr()
    assert main(["retrieve", str(db_path), str(sim), "--feature", "ghat", "--top", "3", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["label"] == "squat1Reps" and rows[0]["cost"] < 1e-3  # the same clip, as an IMU file
