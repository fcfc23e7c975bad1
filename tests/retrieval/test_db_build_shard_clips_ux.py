"""`db build --shard-clips 0` silently built shards of 64 clips (``a.shard_clips or 64``); it is exit 2 now,
and a given count is used as given."""
import json
from pathlib import Path

import pytest

from motionfusion.cli import main

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"
CLIPS = ["HDM_bd_depositFloorR_001_120.amc.gz", "HDM_bd_grabHighR_001_120.amc.gz"]


def _run(argv):
    try:
        return main(argv)
    except SystemExit as e:   # argparse reports a bad option value by exiting
        return e.code


@pytest.fixture
def clip_list(tmp_path):
    csv = tmp_path / "clips.csv"
    csv.write_text("file,asf,cls\n" + "".join(f"{DATA / 'amc' / c},{DATA / 'asf' / 'HDM_bd.asf.gz'},{c.split('_')[2]}\n"
                                               for c in CLIPS))
    return csv


@pytest.mark.parametrize("count", ["0", "-2", "1.5"])
def test_shard_clips_below_one_exits_2_naming_the_option(tmp_path, capsys, clip_list, count):
    out = tmp_path / "db"
    assert _run(["db", "build", str(clip_list), "--label-column", "cls", "-o", str(out), "--shard-clips", count]) == 2
    err = capsys.readouterr().err
    assert "--shard-clips: expected a whole number ≥ 1" in err and "Traceback" not in err
    assert not out.exists()


def test_shard_clips_count_is_used(tmp_path, clip_list):
    out = tmp_path / "db"
    assert _run(["db", "build", str(clip_list), "--label-column", "cls", "-o", str(out), "--shard-clips", "1"]) == 0
    index = json.loads((out / "shards.json").read_text())
    assert index["shard_clips"] == 1 and len(index["shards"]) == len(CLIPS)
