"""Safe outputs: checked before the work, written atomically, never half-replaced by an interrupt.

Three pieces, used by every writer and every CLI verb that writes (``CONVENTIONS.md``):

* :func:`check_new` — call it *before* any work with every output path of the job: it refuses an
  existing output without ``force``, a missing or read-only folder, a folder where a file is
  expected, and the same path named twice — with a message naming the user's path.
* :func:`atomic_path` — a temporary file ``.NAME.XXXX.tmp`` next to the target, renamed into place
  when the body completes. On any exception, and on SIGINT/SIGTERM, the temporary file is
  removed and the old output stays.
* :func:`interrupt_guard` — while active, SIGINT and SIGTERM (when they have their default
  handlers) raise :class:`Interrupted` (a ``KeyboardInterrupt`` that carries the signal number,
  so the CLI exits 130 or 143) and are *recorded*: code that swallows a ``KeyboardInterrupt``
  (an ``except BaseException`` in a library, a ``__del__``) cannot make :func:`atomic_path`
  rename an interrupted write into place. The rename and the clean-up run with both signals
  blocked, so an interrupt cannot land between "complete" and "renamed" or leave the temporary
  file behind.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> [p.name for p in check_new([d / "a.h5", d / "a.png"], force=False)]
['a.h5', 'a.png']
>>> with atomic_path(d / "a.txt") as tmp:
...     _ = pathlib.Path(tmp).write_text("done")
>>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
('done', ['a.txt'])
>>> try:
...     check_new([d / "a.txt"], force=False)
... except OutputExistsError as e:
...     print(type(e).__name__)
OutputExistsError
"""
from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from pathlib import Path

__all__ = ["OutputExistsError", "Interrupted", "check_new", "check_suffix", "atomic_path", "interrupt_guard"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class OutputExistsError(FileExistsError):
    """The target exists and ``force`` was not given."""

    def __init__(self, path):
        self.path = str(path)
        super().__init__(f"{path}: output exists; pass --force (force=True) to overwrite it")


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``exit_status`` is the shell's ``128 + signum`` (130, 143)."""

    def __init__(self, signum: int = signal.SIGINT):
        self.signum = int(signum)
        super().__init__(f"interrupted by {signal.Signals(self.signum).name}")

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


#: every SIGINT/SIGTERM received while a guard's handler was installed (never cleared)
_received: list[int] = []


def _handler(signum, frame):
    _received.append(signum)
    raise Interrupted(signum)


@contextlib.contextmanager
def interrupt_guard():
    """Turn SIGINT/SIGTERM into :class:`Interrupted` and record them while the block runs.

    Only default handlers are replaced (SIG_DFL, Python's ``default_int_handler``); an ignored
    signal (``SIG_IGN``, e.g. a background job of a non-interactive shell) or a handler the
    application installed is left alone. Outside the main thread nothing is installed. Nested
    guards are cheap (the inner one finds the handler already there). Yields the number of
    signals recorded before the *outermost* active guard began (the whole job, e.g. a CLI verb):
    ``interrupted_since(mark)`` tells whether one came since — so an interrupt swallowed during
    the computation, before the write began, still stops the rename.
    """
    global _outer_mark
    installed = {}
    if threading.current_thread() is threading.main_thread():
        for s in _SIGNALS:
            cur = signal.getsignal(s)
            if cur in (signal.SIG_DFL, signal.default_int_handler):
                installed[s] = cur
                signal.signal(s, _handler)
    outermost = _outer_mark is None
    if outermost:
        _outer_mark = len(_received)
    try:
        yield _outer_mark
    finally:
        if outermost:
            _outer_mark = None
        for s, h in installed.items():
            signal.signal(s, h)


_outer_mark: int | None = None


def interrupted_since(mark: int) -> int | None:
    """The first signal recorded since ``mark`` (from :func:`interrupt_guard`), else None."""
    return _received[mark] if len(_received) > mark else None


@contextlib.contextmanager
def _signals_blocked():
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # pending handlers run now


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def check_suffix(path, suffixes, what: str) -> None:
    """Refuse an output whose extension is not one of ``suffixes`` (before any work).

    A verb that writes an HDF5 container (or a PNG) under any name leaves a ``clip.png`` that is
    no image and that ``motionfusion info`` cannot identify.

    Parameters
    ----------
    path : str or os.PathLike or None
        The output (None: nothing to check).
    suffixes : sequence of str
        Allowed extensions, lower case with the dot (``(".h5", ".hdf5")``).
    what : str
        What is written there, for the message (``"the depth recording (HDF5)"``).

    Raises
    ------
    ParameterError
        If the extension is another one.

    Examples
    --------
    >>> check_suffix("seq.h5", (".h5", ".hdf5"), "the recording (HDF5)")
    >>> try:
    ...     check_suffix("seq.png", (".h5", ".hdf5"), "the recording (HDF5)")
    ... except ValueError as e:
    ...     print(e)
    seq.png: the recording (HDF5) is written as .h5 or .hdf5; name the output so (got '.png')
    """
    if path is None:
        return
    from ..errors import ParameterError

    ext = Path(path).suffix.lower()
    if ext not in suffixes:
        raise ParameterError(f"{path}: {what} is written as {' or '.join(suffixes)}; name the output so "
                             f"(got {ext or 'no extension'!r})")


def check_new(paths, *, force: bool = False, make_parents: bool = False) -> list[Path]:
    """Check the outputs of a job before it does any work.

    Parameters
    ----------
    paths : path or iterable of paths (None entries are skipped)
        Every file the job will write.
    force : bool
        Existing outputs may be replaced (they still must be files, not folders).
    make_parents : bool
        A missing output folder is fine when the job creates it (``mkdir -p``): then the
        nearest existing ancestor must be a writable folder.

    Returns
    -------
    list of Path
        The checked paths (None entries dropped), in order.

    Raises
    ------
    OutputExistsError
        An output exists and ``force`` is False.
    IsADirectoryError
        An output names an existing folder.
    FileNotFoundError, NotADirectoryError
        Its folder does not exist (and ``make_parents`` is False) or is a file.
    PermissionError
        Its folder is not writable.
    motionfusion.errors.ParameterError
        Two outputs are the same file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> [p.name for p in check_new([d / "x.h5", None, d / "sub" / "y.png"], make_parents=True)]
    ['x.h5', 'y.png']
    >>> try:
    ...     check_new([d / "x.h5", d / "." / "x.h5"])
    ... except ValueError as e:
    ...     print(str(e).split(": ")[-1])
    the same file is named as two outputs
    """
    from ..errors import ParameterError

    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out: list[Path] = []
    seen: dict[str, Path] = {}
    for p in paths:
        if p is None:
            continue
        p = Path(p)
        key = os.path.realpath(p)
        if key in seen:
            raise ParameterError(f"{seen[key]} and {p}: the same file is named as two outputs")
        seen[key] = p
        if p.is_dir():
            raise IsADirectoryError(f"{p}: is a folder; expected the path of a file to write")
        if p.exists() and not force:
            raise OutputExistsError(p)
        folder = _folder(p)
        if not folder.exists() and make_parents:
            folder = next(a for a in folder.parents if a.exists()) if folder.parents else Path(".")
        if not folder.exists():
            raise FileNotFoundError(f"{p}: output folder {folder} does not exist")
        if not folder.is_dir():
            raise NotADirectoryError(f"{p}: {folder} is not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PermissionError(f"{p}: output folder {folder} is not writable")
        out.append(p)
    return out


@contextlib.contextmanager
def atomic_path(path, force: bool = False):
    """Yield a temporary path in the target's folder; rename it to ``path`` when the block completes.

    The target is checked first (:func:`check_new`). If the block raises — or a SIGINT/SIGTERM
    arrived during it, even one that something inside swallowed — the temporary file is removed,
    ``path`` is left as it was and the exception (or :class:`Interrupted`) propagates. An
    ``OSError`` about the temporary file is re-raised naming ``path``.
    """
    path = Path(path)
    check_new([path], force=force)
    with interrupt_guard() as mark:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=_folder(path))
        try:
            os.close(fd)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual permissions
            yield tmp
        except BaseException as e:
            with _signals_blocked():
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
            if isinstance(e, OSError) and tmp in str(e):
                msg = f"{path}: " + str(e).replace(tmp, str(path))
                try:
                    new = type(e)(msg) if e.errno is None else type(e)(e.errno, msg)
                except Exception:  # an OSError subclass with another signature
                    raise e from None
                raise new from e
            raise
        with _signals_blocked():
            sig = interrupted_since(mark)
            if sig is None:
                os.replace(tmp, path)
            else:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        if sig is not None:
            raise Interrupted(sig)
