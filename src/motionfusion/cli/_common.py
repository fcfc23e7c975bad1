"""Shared pieces of the CLI: the user-error type, table printing, logging, common options."""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys

__all__ = ["UserError", "print_table", "kv_rows", "log", "motion_opts", "count_arg", "seed_arg", "verb_group",
           "action", "FORMATS"]

FORMATS = ("table", "csv", "json")


class UserError(Exception):
    """A problem with the user's arguments or files (exit status 2)."""


def print_table(rows: list[dict], fmt: str = "table", file=None) -> None:
    """Print rows as an aligned table, CSV or JSON."""
    file = file or sys.stdout
    if fmt == "json":
        print(json.dumps(rows, indent=2, default=str), file=file)
        return
    if not rows:
        return
    cols = list(dict.fromkeys(k for r in rows for k in r))
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        file.write(buf.getvalue())
        return

    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    widths = {c: max(len(c), *(len(cell(r.get(c, ""))) for r in rows)) for c in cols}
    print("  ".join(c.ljust(widths[c]) for c in cols), file=file)
    print("  ".join("-" * widths[c] for c in cols), file=file)
    for r in rows:
        print("  ".join(cell(r.get(c, "")).ljust(widths[c]) for c in cols), file=file)


def kv_rows(d: dict) -> list[dict]:
    return [{"field": k, "value": v} for k, v in d.items()]


def log(msg: str) -> None:
    print(msg, file=sys.stderr)


def _whole_number(text: str, least: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ {least}, got {text!r}") from None
    if v < least:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ {least}, got {v}")
    return v


def count_arg(text: str) -> int:
    """argparse type of every count option (``--max-frames``, ``--preview-frames``, ``--max-poses``):
    a whole number ≥ 1; anything else is argparse's exit 2 naming the option."""
    return _whole_number(text, 1)


def seed_arg(text: str) -> int:
    """argparse type of ``--seed``: a whole number ≥ 0 (NumPy's generators refuse negative seeds)."""
    return _whole_number(text, 0)


def verb_group(sub, name: str, help_: str, example: str | None = None):
    """A verb with actions (``motionfusion NAME ACTION …``); without an action it prints its help
    (exit 2). Returns the actions' sub-parsers (the action is stored as ``NAME_verb``)."""
    kw = {} if example is None else {"epilog": "example:\n  " + example,
                                     "formatter_class": argparse.RawDescriptionHelpFormatter}
    gp = sub.add_parser(name, help=help_, description=help_, **kw)
    gp.set_defaults(func=lambda a: gp.print_help() or 2)
    return gp.add_subparsers(dest=f"{name}_verb", metavar="ACTION")


def action(actions, name: str, help_: str, func, example: str, description: str | None = None):
    """One action of a :func:`verb_group`, with its example under ``--help``; the description is
    ``help_`` unless given."""
    sp = actions.add_parser(name, help=help_.replace("%", "%%"), description=description or help_,
                            epilog="example:\n  " + example, formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=func)
    return sp


def motion_opts(sp: argparse.ArgumentParser) -> None:
    """The options every verb that reads a motion file takes."""
    sp.add_argument("--asf", help="ASF skeleton of an AMC file (default: found next to it)")
    sp.add_argument("--rate", "--fps", dest="rate", type=float,
                    help="frame rate of an AMC file in Hz (default: from its name, else 120)")
    sp.add_argument("--bvh-unit", type=float, default=0.01, help="metres per BVH length unit (default 0.01: cm)")
    sp.add_argument("--bvh-up", choices=("y", "z"), default="y", help="up axis of BVH files (default y)")
