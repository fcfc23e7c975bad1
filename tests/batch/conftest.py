"""Shared by the batch tests: a clip list of the bundled HDM05 excerpt."""
import csv
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


@pytest.fixture
def clip_list(tmp_path):
    """``write(n)`` → (path of ``clips.csv`` in ``tmp_path``, its rows): the first n bundled clips,
    with absolute file and asf paths and the HDM05 class as ``label``."""
    def write(n):
        rows = list(csv.DictReader(open(DATA / "clips.csv")))[:n]
        out = tmp_path / "clips.csv"
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=["file", "asf", "label"])
            w.writeheader()
            for r in rows:
                w.writerow({"file": str(DATA / r["file"]), "asf": str(DATA / r["asf"]), "label": r["hdm05_class"]})
        return out, rows

    return write
