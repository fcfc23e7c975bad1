"""CLI verbs — The demo."""
from __future__ import annotations

import json

from ._common import log, print_table

EXAMPLES = {'demo': 'motionfusion demo --out demo_out'}


def cmd_demo(a) -> int:
    from ..demo import run_demo

    tables = run_demo(a.out, force=a.force, log=log)
    if a.format == "json":
        print(json.dumps(tables, indent=2, default=str))
        return 0
    for title, rows in tables.items():
        print(f"\n{title}")
        print_table(rows, a.format)
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    sp = verb("demo", "Run the demo on the HDM05 clips shipped in the package.", cmd_demo)
    sp.add_argument("--out", default="demo_out", help="folder for the demo's files (default demo_out)")
    sp.add_argument("--force", action="store_true", help="overwrite files of an earlier demo run")
