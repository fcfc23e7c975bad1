"""Reading text files, plain or gzip-compressed (``.gz``), with errors that name the file."""
from __future__ import annotations

import gzip
from pathlib import Path

from ..errors import FormatError


def read_text(path) -> str:
    path = Path(path)
    try:
        if path.suffix.lower() == ".gz":
            with gzip.open(path, "rt", errors="replace") as fh:
                return fh.read()
        return path.read_text(errors="replace")
    except FileNotFoundError:
        raise FormatError(path, "no such file") from None
    except (OSError, EOFError) as e:
        raise FormatError(path, f"cannot read: {getattr(e, 'strerror', None) or e}") from None


def stem(path) -> str:
    """File name without ``.gz`` and the format extension."""
    name = Path(path).name
    if name.lower().endswith(".gz"):
        name = name[:-3]
    return name.rsplit(".", 1)[0]


def fmt_suffix(path) -> str:
    """Format extension, ignoring ``.gz``: ``'x.amc.gz'`` → ``'.amc'``."""
    name = Path(path).name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    return "." + name.rsplit(".", 1)[1] if "." in name else ""


#: largest plausible translation (metres) and joint angle (degrees, unwrapped) in a motion file;
#: anything beyond is a corrupt number (1e30), not motion
MAX_TRANSLATION_M = 1e4
MAX_ANGLE_DEG = 1e6


def reject_implausible(path, raw, scale, is_trans, channel, line) -> None:
    """Raise :class:`FormatError` at the first channel value no motion can have.

    ``raw`` (N, C) holds the file's numbers, ``scale`` (C,) converts them to SI (metres,
    radians), ``is_trans`` (C,) marks translations; ``channel(c)`` names channel c as the file
    does and ``line(f, c)`` gives the file line of frame f's value of channel c.
    """
    import numpy as np

    is_trans = np.asarray(is_trans, bool)
    lim = np.where(is_trans, MAX_TRANSLATION_M, np.deg2rad(MAX_ANGLE_DEG))
    with np.errstate(invalid="ignore", over="ignore"):
        bad = np.abs(raw * scale) > lim
    if bad.any():
        f, c = (int(i) for i in np.argwhere(bad)[0])
        si = raw[f, c] * scale[c]
        si_txt = f"{si:.3g} m" if is_trans[c] else f"{np.rad2deg(si):.3g}°"
        raise FormatError(path, f"channel {channel(c)} of frame {f + 1} is {raw[f, c]:.6g} ({si_txt}), physically "
                                f"impossible (accepted: |translation| ≤ {MAX_TRANSLATION_M:g} m, "
                                f"|angle| ≤ {MAX_ANGLE_DEG:g}°)", line(f, c))
