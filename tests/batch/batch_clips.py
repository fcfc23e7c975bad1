"""Shared by the batch tests: a clip list of the bundled HDM05 excerpt (a helper module, not a
conftest: ``tests/conftest.py`` is imported by name elsewhere)."""
import csv
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


def write_clip_list(folder, n):
    """(path of ``clips.csv`` written into ``folder``, its rows): the first n bundled clips, with
    absolute file and asf paths and the HDM05 class as ``label``."""
    rows = list(csv.DictReader(open(DATA / "clips.csv")))[:n]
    out = Path(folder) / "clips.csv"
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["file", "asf", "label"])
        w.writeheader()
        for r in rows:
            w.writerow({"file": str(DATA / r["file"]), "asf": str(DATA / r["asf"]), "label": r["hdm05_class"]})
    return out, rows
