"""Batch layer: resumable, failures isolated, identical outputs in process and on a LocalCluster."""
import json
from pathlib import Path

import pytest

from batch_clips import DATA, write_clip_list
from motionfusion.batch.manifest import content_digest
from motionfusion.batch.run import cli_tasks, run_batch
from motionfusion.batch.scheduler import parse_scheduler
from motionfusion.cli import main
from motionfusion.errors import ParameterError


def test_scheduler_specs():
    assert parse_scheduler("local:3").workers == 3
    assert parse_scheduler("tcp://127.0.0.1:8786").address == "tcp://127.0.0.1:8786"
    for bad in ("local:0", "cluster", "http://x"):
        with pytest.raises(ParameterError):
            parse_scheduler(bad)


def test_resume_and_failure_isolation(tmp_path, capsys):
    clips, rows = write_clip_list(tmp_path, 3)
    out = tmp_path / "imu"
    argv = ["batch", "simulate-imu", "--clips", str(clips), "--out", str(out), "--format", "json",
            "--", "--sensors", "thesis-ch6", "--noise", "1", "--seed", "3"]
    assert main(argv) == 0
    first = {p.name: content_digest(p) for p in out.glob("*.h5")}
    assert len(first) == 3
    man = json.loads((out / "batch_manifest.json").read_text())
    assert set(man["tasks"]) == {Path(r["file"]).name.split(".")[0] for r in rows}
    capsys.readouterr()
    assert main(argv) == 0                                       # rerun: everything complete
    status = {r["status"] for r in json.loads(capsys.readouterr().out)}
    assert status == {"skipped"}
    # a changed option redoes the files (and needs --force to replace them)
    argv2 = argv[:-1] + ["4"]
    assert main(argv2) == 2                                      # outputs exist, no --force: each file refuses
    assert main(argv2[:8] + ["--force"] + argv2[8:]) == 0
    assert {p.name: content_digest(p) for p in out.glob("*.h5")} != first
    # one unreadable input fails alone; the batch reports it and exits non-zero
    bad = tmp_path / "broken.amc"
    bad.write_text("not an amc\n")
    good = str(DATA / rows[0]["file"])
    out2 = tmp_path / "imu2"
    capsys.readouterr()
    code = main(["batch", "simulate-imu", "--inputs", good, str(bad), "--out", str(out2), "--format", "json", "--",
                 "--asf", str(DATA / rows[0]["asf"])])
    res = {r["file"]: r for r in json.loads(capsys.readouterr().out)}
    assert code == 2 and res["broken"]["status"] == "failed" and "broken.amc" in res["broken"]["reason"]
    assert res[Path(good).name.split(".")[0]]["status"] == "done"


def test_local_cluster_outputs_equal_serial(tmp_path):
    clips, rows = write_clip_list(tmp_path, 4)
    files = [str(DATA / r["file"]) for r in rows]
    asf = {f: str(DATA / r["asf"]) for f, r in zip(files, rows)}
    serial = run_batch(cli_tasks("simulate-imu", files, tmp_path / "a", ext=".h5", asf=asf,
                                 verb_args=["--noise", "1", "--seed", "7"]), progress=False)
    par = run_batch(cli_tasks("simulate-imu", files, tmp_path / "b", ext=".h5", asf=asf,
                              verb_args=["--noise", "1", "--seed", "7"]), scheduler="local:2", progress=False)
    assert serial.ok and par.ok and len(par.done) == 4
    for p in (tmp_path / "a").glob("*.h5"):
        assert content_digest(p) == content_digest(tmp_path / "b" / p.name)
    assert par.peak_worker_rss_mb > 0


def test_hdf5_digest_is_by_content(tmp_path):
    """Two writes of the same data digest equal (HDF5 may place variable-length strings at other
    heap addresses); any changed value, name or attribute changes the digest."""
    import h5py
    import numpy as np

    def write(p, value=1.0, label="a"):
        with h5py.File(p, "w") as f:
            f.attrs["rate"] = 120.0
            g = f.create_group("imu")
            g.create_dataset("acc", data=np.full((4, 3), value))
            g.create_dataset("names", data=np.array([label, "b"], dtype=object), dtype=h5py.string_dtype())
    write(tmp_path / "x.h5")
    write(tmp_path / "y.h5")
    assert content_digest(tmp_path / "x.h5") == content_digest(tmp_path / "y.h5")
    write(tmp_path / "z.h5", value=1.0 + 1e-15)
    write(tmp_path / "w.h5", label="c")
    assert len({content_digest(tmp_path / n) for n in ("x.h5", "z.h5", "w.h5")}) == 3
    (tmp_path / "t.txt").write_text("x")
    assert content_digest(tmp_path / "t.txt") == __import__("hashlib").sha256(b"x").hexdigest()
