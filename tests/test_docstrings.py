"""numpydoc coverage of the public API cannot regress.

For every public callable of the rooms below — the names in a room's ``__all__``, in each public
submodule's own ``__all__``, and, for a module without ``__all__`` (``motion``, ``skeleton``), the
names it defines without a leading underscore:

* a docstring;
* a ``Parameters`` section when it takes arguments (a class: its constructor), naming every
  argument (``a, b : type`` lines count for both; ``**kw`` by its name);
* a ``Returns`` (or ``Yields``) section when it is a function that returns something (a
  ``return <value>`` or ``yield`` in its own body, not in a nested function);
* in the rooms of :data:`EXAMPLE_ROOMS`, an ``Examples`` section with a ``>>>`` line (they run as
  doctests: ``pytest --doctest-modules`` over ``src/``).

Constants (tuples, arrays, dicts) carry no docstring of their own and are skipped. Exemptions are
listed in :data:`EXEMPT` with the reason.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

ROOMS = ("retrieval", "tracking", "evaluation", "rotations", "timebase", "motion", "skeleton", "features",
         "reconstruction")
#: rooms whose every public callable also has a running example
EXAMPLE_ROOMS = ("retrieval", "tracking", "evaluation")
#: (qualified name, check) → reason
EXEMPT: dict[tuple[str, str], str] = {}


def _public(room: str) -> dict[str, object]:
    """{qualified name: object} of the room's public callables."""
    mod = importlib.import_module(f"motionfusion.{room}")
    out: dict[str, object] = {}

    def add(m, names):
        for n in names:
            obj = getattr(m, n)
            if inspect.ismodule(obj) or not callable(obj):
                continue
            home = getattr(obj, "__module__", m.__name__) or m.__name__
            out.setdefault(f"{home}.{getattr(obj, '__qualname__', n)}", obj)

    if hasattr(mod, "__path__"):
        for info in pkgutil.iter_modules(mod.__path__):
            if not info.name.startswith("_"):
                sub = importlib.import_module(f"{mod.__name__}.{info.name}")
                add(sub, getattr(sub, "__all__", ()))
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, o in vars(mod).items() if not n.startswith("_") and getattr(o, "__module__", None) == mod.__name__]
    add(mod, names)
    return out


CASES = [(room, name, obj) for room in ROOMS for name, obj in sorted(_public(room).items())]


def _section(doc: str, title: str) -> str | None:
    """Body of a numpydoc section of a cleaned docstring (None if absent)."""
    m = re.search(rf"^{title}\n-{{3,}}\n(.*?)(?=^\S[^\n]*\n-{{3,}}\n|\Z)", doc, re.M | re.S)
    return None if m is None else m.group(1)


def _documented_names(section: str) -> set[str]:
    names = set()
    for line in section.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _arguments(obj) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def _own_constructor(cls) -> bool:
    """A class whose constructor is its own (a dataclass, a NamedTuple, or ``__init__``/``__new__``)."""
    return any(k in vars(cls) for k in ("__init__", "__new__", "__dataclass_fields__", "_fields"))


class _Returns(ast.NodeVisitor):
    """Does a function's own body return a value or yield (nested functions not counted)?"""

    def __init__(self):
        self.found = False
        self.depth = 0

    def visit_FunctionDef(self, node):
        self.depth += 1
        if self.depth == 1:
            self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node):
        pass

    def visit_Return(self, node):
        if node.value is not None and not (isinstance(node.value, ast.Constant) and node.value.value is None):
            self.found = True

    def visit_Yield(self, node):
        self.found = True

    visit_YieldFrom = visit_Yield


def _returns_value(fn) -> bool:
    try:
        src = textwrap.dedent(inspect.getsource(fn))
    except (OSError, TypeError):
        return False
    v = _Returns()
    v.visit(ast.parse(src))
    return v.found


def _check(name, check):
    reason = EXEMPT.get((name, check))
    if reason:
        pytest.skip(f"exempt: {reason}")


def test_rooms_have_public_callables():
    rooms = {r for r, _, _ in CASES}
    assert rooms == set(ROOMS), f"no public callables found in {set(ROOMS) - rooms}"
    assert len(CASES) > 150


@pytest.mark.parametrize("room,name,obj", CASES, ids=[n for _, n, _ in CASES])
def test_docstring_sections(room, name, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name}: no docstring"
    is_class = inspect.isclass(obj)
    args = _arguments(obj) if (not is_class or _own_constructor(obj)) else []
    if args:
        _check(name, "Parameters")
        sec = _section(doc, "Parameters")
        assert sec is not None, f"{name}: takes {', '.join(args)} but has no Parameters section"
        missing = [a for a in args if a not in _documented_names(sec)]
        assert not missing, f"{name}: Parameters does not name {', '.join(missing)}"
    if not is_class and _returns_value(obj):
        _check(name, "Returns")
        assert _section(doc, "Returns") is not None or _section(doc, "Yields") is not None, \
            f"{name}: returns a value but has no Returns section"
    if room in EXAMPLE_ROOMS:
        _check(name, "Examples")
        ex = _section(doc, "Examples")
        assert ex is not None and ">>>" in ex, f"{name}: no Examples section with a running example"


def test_the_checks_can_fail():
    """The section parser and the return detection reject what they should."""

    def bare(a, *, b=1):
        """One line."""
        return a + b

    def nested_only(a):
        """Parameters
        ----------
        a : int
        """

        def inner():
            return 1

        inner()

    doc = inspect.getdoc(bare)
    assert _section(doc, "Parameters") is None and _returns_value(bare)
    assert not _returns_value(nested_only)
    assert _documented_names(_section(inspect.getdoc(nested_only), "Parameters")) == {"a"}
    assert _documented_names("a, b : int\n    text\n**kwargs\n") == {"a", "b", "kwargs"}
