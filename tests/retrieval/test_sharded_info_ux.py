"""`info` reads a sharded database folder back; a broken shards.json is a FormatError (not a traceback)."""
import json
from pathlib import Path

import pytest

from motionfusion.cli import main
from motionfusion.errors import FormatError
from motionfusion.retrieval.database import read_clip_list
from motionfusion.retrieval.shards import ShardedDatabase, build_sharded_database

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


@pytest.fixture(scope="module")
def sharded(tmp_path_factory):
    d = tmp_path_factory.mktemp("sh")
    clips = ["HDM_bd_depositFloorR_001_120.amc.gz", "HDM_bd_grabHighR_001_120.amc.gz"]
    csv = d / "clips.csv"
    csv.write_text("file,asf,cls\n" + "".join(f"{DATA / 'amc' / c},{DATA / 'asf' / 'HDM_bd.asf.gz'},{c.split('_')[2]}\n"
                                               for c in clips))
    return build_sharded_database(read_clip_list(csv, "cls"), d / "db", "cls", shard_clips=1)


def test_info_of_a_sharded_database(sharded, capsys):
    # used to say "folder holds no depth images" (exit 2): the user could not read back what db build wrote
    assert main(["info", str(sharded), "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)[0]
    assert d["kind"] == "sharded database" and d["shards"] == 2 and d["clips"] == 2 and d["classes"] == 2
    assert d["frames"] == ShardedDatabase(sharded).n_frames and d["label_column"] == "cls"


@pytest.mark.parametrize("index", ['[1]', '{"format": "motionfusion-sharded-database", "version": 1}',
                                   '{"format": "motionfusion-sharded-database", "shards": [3]}'])
def test_broken_shards_index_is_a_format_error(sharded, tmp_path, index):
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(sharded, d)
    (d / "shards.json").write_text(index)
    with pytest.raises(FormatError, match="shards.json"):
        ShardedDatabase(d)
