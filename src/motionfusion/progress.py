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

__all__ = ["Progress", "track"]

#: ``False`` | ``True`` | ``callable(done, total, desc)``
Progress = Union[bool, Callable[[int, "int | None", str], None], None]


def track(iterable: Iterable, *, progress: Progress = False, total: int | None = None, desc: str = "",
          unit: str = "it") -> Iterator | Iterable:
    """Iterate over ``iterable`` reporting progress by the package's convention.

    Parameters
    ----------
    iterable : iterable
    progress : bool or callable
        ``False``/``None`` silent, ``True`` a tqdm bar on stderr, or ``callable(done, total, desc)``.
    total : int, optional
        Number of items (default ``len(iterable)`` where it has one).
    desc, unit : str
        Label and unit of the bar.

    Returns
    -------
    iterator over the same items.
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
    if not callable(progress):
        raise ParameterError(f"progress must be True, False or a callable(done, total, desc), got {progress!r}")
    return _calling(iterable, progress, total, desc)


def _calling(iterable, cb, total, desc):
    for i, x in enumerate(iterable, 1):
        yield x
        cb(i, total, desc)
