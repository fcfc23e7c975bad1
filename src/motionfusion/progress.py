"""One progress convention for every long-running library function.

Every function that may run longer than a second takes a keyword ``progress`` with one of:

* ``False`` (the default in the library): silent;
* ``True``: a tqdm bar on stderr (what the CLI passes);
* a callable ``progress(done, total, desc)``: called after each unit of work (a batch
  scheduler, a GUI or a test can follow the work this way; ``total`` may be ``None``).

Wrap the work loop in :func:`track`; it returns the iterable unchanged when progress is off.

Examples
--------
>>> seen = []
>>> list(track(range(3), progress=lambda d, n, s: seen.append((d, n, s)), desc="frames"))
[0, 1, 2]
>>> seen
[(1, 3, 'frames'), (2, 3, 'frames'), (3, 3, 'frames')]
>>> list(track("ab", progress=False))
['a', 'b']
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Union

from .errors import ParameterError

__all__ = ["Progress", "track", "meter"]

#: ``False`` | ``True`` | ``callable(done, total, desc)``
Progress = Union[bool, Callable[[int, "int | None", str], None], None]


def track(iterable: Iterable, *, progress: Progress = False, total: int | None = None, desc: str = "",
          unit: str = "it") -> Iterator | Iterable:
    """Iterate over ``iterable`` reporting progress by the package's convention.

    Parameters
    ----------
    iterable : iterable
        The work items.
    progress : bool or callable, optional
        ``False``/``None`` silent (default), ``True`` a tqdm bar on stderr, or
        ``callable(done, total, desc)`` called after each item.
    total : int, optional
        Number of items (default ``len(iterable)`` where it has one).
    desc, unit : str, optional
        Label and unit of the bar.

    Returns
    -------
    items : iterator or iterable
        The same items; ``iterable`` itself when progress is off.

    Raises
    ------
    ParameterError
        If ``progress`` is neither a bool, None nor a callable.

    Examples
    --------
    >>> from motionfusion.progress import track
    >>> done = []
    >>> sum(track([1, 2, 3], progress=lambda d, n, s: done.append(d)))
    6
    >>> done
    [1, 2, 3]
    """
    if total is None:
        try:
            total = len(iterable)  # type: ignore[arg-type]
        except TypeError:
            total = None
    if progress is None or progress is False:
        return iterable
    if progress is True:
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False)
    _check(progress)
    return _calling(iterable, progress, total, desc)


def _check(progress) -> None:
    """Raise :class:`ParameterError` unless ``progress`` follows the convention of :func:`track`."""
    if progress is not None and progress is not False and progress is not True and not callable(progress):
        raise ParameterError(f"progress must be True, False or a callable(done, total, desc), got {progress!r}")


def _calling(iterable, cb, total, desc):
    for i, x in enumerate(iterable, 1):
        yield x
        cb(i, total, desc)


class _Meter:
    """Progress advanced by amounts (frames, bytes) rather than items; see :func:`meter`."""

    def __init__(self, progress, total, desc, unit):
        _check(progress)
        self._cb = progress if callable(progress) else None
        self.done, self.total, self.desc = 0, total, desc
        self._bar = None
        if progress is True:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=True, leave=False)

    def add_total(self, n: int) -> None:
        """Grow the total (work discovered on the way, e.g. the frames of the next clip)."""
        self.total = (self.total or 0) + int(n)
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.refresh()

    def update(self, n: int) -> None:
        """Advance by ``n`` units of work and report."""
        self.done += int(n)
        if self._bar is not None:
            self._bar.update(int(n))
        if self._cb is not None:
            self._cb(self.done, self.total, self.desc)

    def close(self) -> None:
        """Close the bar (if any)."""
        if self._bar is not None:
            self._bar.close()


def meter(*, progress: Progress = False, total: int | None = None, desc: str = "", unit: str = "it") -> _Meter:
    """A progress counter advanced by amounts — :func:`track` for work measured in frames.

    Same convention as :func:`track`; call ``.update(n)`` after ``n`` units of work,
    ``.add_total(n)`` when more work is discovered, and ``.close()`` at the end.

    Parameters
    ----------
    progress : bool or callable, optional
        ``False`` silent (default), ``True`` a tqdm bar on stderr, or ``callable(done, total, desc)``.
    total : int, optional
        Units of work expected (may grow with ``add_total``).
    desc, unit : str, optional
        Label and unit of the bar.

    Returns
    -------
    meter : object
        With ``update(n)``, ``add_total(n)``, ``close()`` and the attributes ``done``, ``total``.

    Raises
    ------
    ParameterError
        If ``progress`` is neither a bool, None nor a callable.

    Examples
    --------
    >>> from motionfusion.progress import meter
    >>> seen = []
    >>> m = meter(progress=lambda d, n, s: seen.append((d, n)), total=10, desc="frames")
    >>> m.update(4); m.add_total(5); m.update(11); m.close()
    >>> seen
    [(4, 10), (15, 15)]
    """
    return _Meter(progress, total, desc, unit)
