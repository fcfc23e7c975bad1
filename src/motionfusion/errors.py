"""The two error types a user can cause: bad files and bad arguments.

``FormatError`` names the file, the place (line, field, frame) and what was expected;
``ParameterError`` names the parameter and what was expected (librosa's
``util.exceptions.ParameterError`` is the model). The CLI prints either as one message and exits
with status 2 (``CONVENTIONS.md``); every other exception is a bug and surfaces with status 1.

Examples
--------
>>> from motionfusion.errors import ParameterError, check_positive
>>> check_positive("rate", 100.0)
100.0
>>> try:
...     check_positive("rate", 0)
... except ParameterError as e:
...     print(e)
rate: expected a finite number > 0, got 0
"""
from __future__ import annotations


__all__ = ["FormatError", "ParameterError", "UnknownNameError", "check_positive", "check_finite", "reject_infinite"]


class ParameterError(ValueError):
    """Invalid argument (value, range, shape or combination) given to a public function."""


class UnknownNameError(ParameterError, KeyError):
    """A name (bone, sensor, marker, feature, preset) the user gave is not there; the message lists
    what is. A ``KeyError`` too, so ``except KeyError`` keeps working."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` unless it is finite and > 0 (≥ 0).

    Parameters
    ----------
    name : str
        The parameter's name, as the user wrote it (``"--bvh-unit"``, ``"rate"``).
    value : float
    allow_zero : bool
        Accept 0 too.

    Returns
    -------
    float
    """
    import math

    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(f"{name}: expected a finite number {'≥' if allow_zero else '>'} 0, got {value!r}")
    return v


def check_finite(name: str, value) -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` unless it is a finite number."""
    import math

    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name}: expected a finite number, got {value!r}")
    return v


class FormatError(ValueError):
    """Invalid or unreadable input file."""

    def __init__(self, path, message, line=None):
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


def reject_infinite(path, what: str, a, hint: str = "use NaN for missing samples") -> None:
    """Raise :class:`FormatError` naming the first ±inf sample and column of array ``a`` (samples, …)."""
    import numpy as np

    inf = np.isinf(a)
    if inf.any():
        idx = np.argwhere(inf)[0]
        where = f"sample {idx[0]}" + (f", column {idx[1]}" if len(idx) > 1 else "")
        raise FormatError(path, f"{what}: infinite value at {where} ({hint})")
