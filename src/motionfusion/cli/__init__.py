"""``motionfusion VERB [ARGS]`` — thin: parse arguments, call the library, print.

Tables go to stdout, logs and progress to stderr. Exit codes (``CONVENTIONS.md``): 0 success,
2 user error (one message naming the file and the problem, no traceback), 1 internal failure
(a bug: the traceback is shown). Only the user-error types listed in :data:`USER_ERRORS` become
status 2 — a ``ValueError`` or ``KeyError`` from inside the library is a bug, not bad input.

Each verb group lives in its own module ``cli/_<group>.py`` with a ``register(sub, verb)``
function and an ``EXAMPLES`` dict (verb → example command line shown by ``--help``); add a
group by listing its module in :data:`GROUPS`.
"""
from __future__ import annotations

import argparse
import importlib
import signal
import sys

from ._common import FORMATS, UserError, kv_rows, log, motion_opts, print_table

__all__ = ["main", "UserError", "print_table", "kv_rows", "log", "motion_opts", "GROUPS"]

#: verb-group modules, in the order their verbs appear in ``motionfusion --help``
GROUPS = ["_files", "_orientation", "_retrieval", "_templates", "_reconstruction", "_depth", "_shape", "_tracking", "_batch", "_demo"]


def _user_errors() -> tuple[type, ...]:
    from ..errors import FormatError, ParameterError
    from ..io.atomic import OutputExistsError

    return (UserError, FormatError, ParameterError, OutputExistsError, FileNotFoundError, FileExistsError,
            IsADirectoryError, NotADirectoryError, PermissionError)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="motionfusion", description="Process and track human motion from optical, "
                                "inertial and depth sensors (after Helten 2013).")
    sub = p.add_subparsers(dest="verb", metavar="VERB")
    mods = [importlib.import_module(f".{g}", __name__) for g in GROUPS]
    examples = {k: v for m in mods for k, v in getattr(m, "EXAMPLES", {}).items()}

    def verb(name, help_, func):
        sp = sub.add_parser(name, help=help_.replace("%", "%%"), description=help_,
                            epilog="example:\n  " + examples.get(name, ""),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.set_defaults(func=func)
        sp.add_argument("--format", choices=FORMATS, default="table", help="output format")
        return sp

    for m in mods:
        m.register(sub, verb)
    return p


def _say(a, msg: str) -> None:
    """One message on stderr, named by the full verb (``db build``), on a line of its own."""
    sub = [str(v) for k, v in sorted(vars(a).items()) if k.endswith("_verb") and isinstance(v, str) and v]
    if sys.stderr.isatty():
        sys.stderr.write("\r\033[K")  # a progress bar may still hold the line
    print(f"motionfusion {' '.join([a.verb, *sub])}: {msg}", file=sys.stderr)


def main(argv=None) -> int:
    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    passthrough = []
    if argv[:1] == ["batch"] and "--" in argv:  # batch VERB … -- VERB_OPTIONS
        k = argv.index("--")
        argv, passthrough = argv[:k], argv[k + 1:]
    a = parser.parse_args(argv)
    if passthrough:
        a.verb_args = passthrough
    if not getattr(a, "func", None):
        parser.print_help()
        return 2
    from ..io.atomic import interrupt_guard

    try:
        # SIGINT/SIGTERM raise Interrupted and unwind through the atomic writers (temp files
        # removed, old outputs kept); the exit status is the shell's 128 + signal (130, 143)
        with interrupt_guard():
            return int(a.func(a) or 0)
    except _user_errors() as e:
        _say(a, f"error: {e}")
        return 2
    except ImportError as e:  # a missing optional extra (the message names its pip install) is the user's to fix
        if "pip install" not in str(e):
            raise
        _say(a, f"error: {e}")
        return 2
    except KeyboardInterrupt as e:
        _say(a, "interrupted; no output was replaced")
        return 128 + getattr(e, "signum", signal.SIGINT)
    except BrokenPipeError:
        return 0
