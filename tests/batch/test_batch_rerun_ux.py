"""Batch reruns: --force redoes complete files (they were skipped), changed options give one
message before any work (was one "output exists" failure per file), a broken manifest is named."""
import json

import pytest

from batch_clips import write_clip_list
from motionfusion.batch.manifest import Manifest, content_digest
from motionfusion.cli import main
from motionfusion.errors import FormatError


@pytest.fixture
def clips(tmp_path):
    return write_clip_list(tmp_path, 2)[0]


def test_force_redoes_and_changed_options_are_one_message(tmp_path, clips, capsys):
    out = tmp_path / "imu"
    argv = ["batch", "simulate-imu", "--clips", str(clips), "--out", str(out), "--format", "json",
            "--", "--sensors", "thesis-ch3", "--noise", "1", "--seed", "3"]
    assert main(argv) == 0
    before = {p.name: content_digest(p) for p in out.glob("*.h5")}
    capsys.readouterr()
    forced = argv[:8] + ["--force"] + argv[8:]
    assert main(forced) == 0                                    # --force: "redo and replace every file's output"
    assert {r["status"] for r in json.loads(capsys.readouterr().out)} == {"done"}
    changed = argv[:-1] + ["4"]
    assert main(changed) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "earlier run with other options" in err and "--seed 3" in err
    assert "so do 1 more" in err and "--force" in err
    assert {p.name: content_digest(p) for p in out.glob("*.h5")} == before   # nothing replaced


def test_manifest_that_is_not_an_object_is_named(tmp_path):
    p = tmp_path / "batch_manifest.json"
    p.write_text("[1, 2]")
    with pytest.raises(FormatError, match="batch_manifest.json: not a motionfusion batch manifest"):
        Manifest(p)
