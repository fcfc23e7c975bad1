"""``motionfusion --help`` and every verb's ``--help`` work and show an example."""
import argparse

import pytest

from motionfusion.cli import _parser, main


def _verbs():
    p = _parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for name, sp in sub.choices.items():
        inner = [a for a in sp._actions if isinstance(a, argparse._SubParsersAction)]
        out += [[name, n] for n in inner[0].choices] if inner else [[name]]
    return out


def test_top_level_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0 and "VERB" in capsys.readouterr().out


@pytest.mark.parametrize("verb", _verbs(), ids=" ".join)
def test_each_verb_help_has_an_example(capsys, verb):
    with pytest.raises(SystemExit) as e:
        main(verb + ["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "example:" in out and "motionfusion " + verb[0] in out.split("example:")[1]
