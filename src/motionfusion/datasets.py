"""Where data lives: the excerpt bundled in the package, and the project's ``shared/data``.

The bundled excerpt (``motionfusion/data/hdm05``, CC BY-SA 3.0, see its README) lets the demo
and the quick tests run on a fresh clone; the full real data sets sit in ``../shared/data``
beside the repository (``MOTIONFUSION_DATA`` overrides that location).
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

BUNDLED = Path(__file__).parent / "data"


def bundled(*parts) -> Path:
    """Path inside the bundled data folder."""
    return BUNDLED.joinpath(*parts)


def bundled_clips() -> list[dict]:
    """Rows of ``data/hdm05/clips.csv`` with absolute ``path`` and ``asf_path`` added."""
    root = bundled("hdm05")
    with open(root / "clips.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["path"] = str(root / r["file"])
        r["asf_path"] = str(root / r["asf"])
    return rows


def bundled_motion(actor: str = "bd", hdm05_class: str = "kickLFront1Reps"):
    """One bundled HDM05 clip as a :class:`~motionfusion.motion.Motion` on its actor's skeleton.

    Parameters
    ----------
    actor : str
        ``bd``, ``bk``, ``dg``, ``mm`` or ``tr``.
    hdm05_class : str
        A class of ``data/hdm05/clips.csv`` (e.g. ``kickLFront1Reps``, ``squat1Reps``).

    Returns
    -------
    motion : Motion
        At the clip's rate (120 Hz).

    Raises
    ------
    UnknownNameError
        For an actor/class pair that is not bundled.

    Examples
    --------
    >>> m = bundled_motion("bd", "kickLFront1Reps")
    >>> m.n_frames, m.rate, m.skeleton.n_bones
    (161, 120.0, 31)
    """
    from .errors import UnknownNameError
    from .io.asf_amc import read_amc, read_asf

    rows = bundled_clips()
    for r in rows:
        if r["actor"] == actor and r["hdm05_class"] == hdm05_class:
            return read_amc(r["path"], read_asf(r["asf_path"]), rate=float(r["fps"]))
    raise UnknownNameError(f"no bundled clip of actor {actor!r} and class {hdm05_class!r}; have actors "
                           f"{sorted({r['actor'] for r in rows})} and classes {sorted({r['hdm05_class'] for r in rows})}")


def shared_data_dir() -> Path | None:
    """``$MOTIONFUSION_DATA``, else ``shared/data`` next to the repository root (None if absent)."""
    env = os.environ.get("MOTIONFUSION_DATA")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for up in here.parents:
        cand = up.parent / "shared" / "data"
        if (up / "pyproject.toml").is_file() and cand.is_dir():
            return cand
    return None
