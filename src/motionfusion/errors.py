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

import math

__all__ = ["FormatError", "ParameterError", "UnknownNameError", "check_positive", "check_finite", "reject_infinite"]


class ParameterError(ValueError):
    """Invalid argument (value, range, shape or combination) given to a public function.

    A ``ValueError``, so ``except ValueError`` keeps working.

    Examples
    --------
    >>> from motionfusion.errors import ParameterError
    >>> issubclass(ParameterError, ValueError)
    True
    """


class UnknownNameError(ParameterError, KeyError):
    """A name (bone, sensor, marker, feature, preset) the user gave is not there.

    The message lists what is. A ``KeyError`` too, so ``except KeyError`` keeps working, and
    ``str()`` gives the message unquoted.

    Examples
    --------
    >>> from motionfusion.errors import UnknownNameError
    >>> e = UnknownNameError("no bone named 'tail'; have: root, lhip")
    >>> isinstance(e, KeyError), str(e)
    (True, "no bone named 'tail'; have: root, lhip")
    """

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``float(value)`` or raise unless it is finite and > 0 (≥ 0 with ``allow_zero``).

    Parameters
    ----------
    name : str
        The parameter's name, as the user wrote it (``"--bvh-unit"``, ``"rate"``).
    value : float
        The value to check.
    allow_zero : bool, optional
        Accept 0 too (default False).

    Returns
    -------
    value : float
        ``float(value)``.

    Raises
    ------
    ParameterError
        If ``value`` is not a number, not finite, negative, or zero without ``allow_zero``.

    Examples
    --------
    >>> from motionfusion.errors import check_positive
    >>> check_positive("rate", "120")
    120.0
    >>> check_positive("offset", 0, allow_zero=True)
    0.0
    """
    v = _as_float(name, value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(f"{name}: expected a finite number {'≥' if allow_zero else '>'} 0, got {value!r}")
    return v


def check_finite(name: str, value) -> float:
    """Return ``float(value)`` or raise unless it is a finite number.

    Parameters
    ----------
    name : str
        The parameter's name, as the user wrote it.
    value : float
        The value to check.

    Returns
    -------
    value : float
        ``float(value)``.

    Raises
    ------
    ParameterError
        If ``value`` is not a number or is ±inf or NaN.

    Examples
    --------
    >>> from motionfusion.errors import ParameterError, check_finite
    >>> check_finite("offset", -0.5)
    -0.5
    >>> try:
    ...     check_finite("offset", float("nan"))
    ... except ParameterError as e:
    ...     print(e)
    offset: expected a finite number, got nan
    """
    v = _as_float(name, value)
    if not math.isfinite(v):
        raise ParameterError(f"{name}: expected a finite number, got {value!r}")
    return v


def _as_float(name: str, value) -> float:
    """``float(value)``, or :class:`ParameterError` naming ``name`` if it is not a number."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None


class FormatError(ValueError):
    """Invalid or unreadable input file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    message : str
        What was expected (and what was found).
    line : int, optional
        Line (or record) number, shown as ``path:line``.

    Examples
    --------
    >>> from motionfusion.errors import FormatError
    >>> e = FormatError("clip.amc", "expected a frame number", line=12)
    >>> str(e), e.path, e.line
    ('clip.amc:12: expected a frame number', 'clip.amc', 12)
    """

    def __init__(self, path, message, line=None):
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


def reject_infinite(path, what: str, a, hint: str = "use NaN for missing samples") -> None:
    """Raise :class:`FormatError` naming the first ±inf sample and column of an array.

    Parameters
    ----------
    path : str or os.PathLike
        The file the array was read from.
    what : str
        What the array holds (``"gyroscope"``), for the message.
    a : array_like, shape (N, ...)
        Samples first.
    hint : str, optional
        Advice appended to the message.

    Raises
    ------
    FormatError
        If ``a`` contains ±inf (NaN is allowed: it is a missing sample).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.errors import FormatError, reject_infinite
    >>> reject_infinite("imu.csv", "gyroscope", np.array([[0.0, np.nan]]))  # NaN is fine
    >>> try:
    ...     reject_infinite("imu.csv", "gyroscope", np.array([[0.0, 1.0], [np.inf, 0.0]]))
    ... except FormatError as e:
    ...     print(e)
    imu.csv: gyroscope: infinite value at sample 1, column 0 (use NaN for missing samples)
    """
    import numpy as np

    inf = np.isinf(a)
    if inf.any():
        idx = np.argwhere(inf)[0]
        where = f"sample {idx[0]}" + (f", column {idx[1]}" if len(idx) > 1 else "")
        raise FormatError(path, f"{what}: infinite value at {where} ({hint})")
