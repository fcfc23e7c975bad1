"""`info` on the files of db build / shape fit says what they hold (it used to print only the group name)."""
from pathlib import Path

import numpy as np

from motionfusion.io.formats import describe
from motionfusion.retrieval.database import build_database, read_clip_list

DATA = Path(__file__).resolve().parents[2] / "src" / "motionfusion" / "data" / "hdm05"


def test_info_of_a_database(tmp_path):
    clips = ["HDM_bd_depositFloorR_001_120.amc.gz", "HDM_bd_grabHighR_001_120.amc.gz"]
    csv = tmp_path / "clips.csv"
    csv.write_text("file,asf,cls\n" + "".join(f"{DATA / 'amc' / c},{DATA / 'asf' / 'HDM_bd.asf.gz'},{c.split('_')[2]}\n"
                                               for c in clips))
    out = build_database(read_clip_list(csv, "cls"), tmp_path / "db.h5", "cls", progress=False)
    d = describe(out)
    assert d["kind"] == "container: database"
    assert d["database_clips"] == 2 and d["database_classes"] == 2 and d["database_label_column"] == "cls"
    assert d["database_sensors"].split() == ["hip", "forearm_l", "forearm_r", "shank_l", "shank_r"]
    assert d["database_rate_hz"] > 0 and d["database_frames"] > 2 * d["database_rate_hz"]  # two clips of > 1 s


def test_info_of_a_shape_file(tmp_path):
    from motionfusion.body import load
    from motionfusion.shape.io import ShapeResult, read_shape, write_shape

    body = load()
    sk = body.skeleton(np.zeros(body.n_shape))
    res = ShapeResult(phi=np.zeros(body.n_shape), poses=np.zeros((2, sk.n_channels)),
                      channel_names=list(sk.channel_names), rest_vertices=body.full.mean,
                      inputs=["a.png", "b.png"], residual_mm=4.5)
    write_shape(tmp_path / "s.h5", res)
    d = describe(tmp_path / "s.h5")
    assert d["shape_n_shape"] == body.n_shape and d["shape_poses"] == 2
    assert d["shape_inputs"] == "a.png b.png" and d["shape_residual_mm"] == 4.5
    z = body.full.mean[:, 2]
    assert d["shape_height_m"] == round(float(z.max() - z.min()), 3)
    assert read_shape(tmp_path / "s.h5").residual_mm == 4.5
