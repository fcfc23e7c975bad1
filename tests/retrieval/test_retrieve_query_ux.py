"""retrieve: a missing query .h5 is 'no such file' (was h5py's errno text), a query whose sensors miss the
database's names the query file."""
from pathlib import Path

import numpy as np
import pytest

from motionfusion.cli import main
from motionfusion.io.hdf5 import write_h5
from motionfusion.retrieval.database import build_database, read_clip_list
from motionfusion.sensors.imu import ImuStream

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    d = tmp_path_factory.mktemp("rq")
    c = "HDM_bd_depositFloorR_001_120.amc.gz"
    (d / "clips.csv").write_text(f"file,asf,cls\n{DATA / 'amc' / c},{DATA / 'asf' / 'HDM_bd.asf.gz'},x\n")
    return build_database(read_clip_list(d / "clips.csv", "cls"), d / "db.h5", "cls", progress=False)


def test_missing_query_file(db, tmp_path, capsys):
    assert main(["retrieve", str(db), str(tmp_path / "nothere.h5")]) == 2
    err = capsys.readouterr().err
    assert "nothere.h5: no such file" in err and "errno" not in err


def test_query_without_the_database_sensors(db, tmp_path, capsys):
    q = np.tile([1.0, 0, 0, 0], (50, 1, 1))
    s = ImuStream(["head"], rate=50.0, q=q, acc=np.zeros((50, 1, 3)), gyr=np.zeros((50, 1, 3)))
    write_h5(tmp_path / "head.h5", imu=s)
    assert main(["retrieve", str(db), str(tmp_path / "head.h5")]) == 2
    err = capsys.readouterr().err
    assert "head.h5: its sensors do not cover the database's (thesis-ch3)" in err
