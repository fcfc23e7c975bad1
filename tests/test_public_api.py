"""Every room's ``__init__`` has a docstring and an explicit ``__all__`` whose names all resolve."""
import importlib
import pkgutil

import pytest

import motionfusion

ROOMS = sorted(m.name for m in pkgutil.iter_modules(motionfusion.__path__) if m.ispkg and m.name != "data")


@pytest.mark.parametrize("room", ROOMS)
def test_room_has_docstring_and_all_names_resolve(room):
    mod = importlib.import_module(f"motionfusion.{room}")
    assert (mod.__doc__ or "").strip(), f"motionfusion.{room} has no docstring"
    names = getattr(mod, "__all__", None)
    assert names, f"motionfusion.{room} has no __all__"
    for n in names:
        assert getattr(mod, n) is not None, f"motionfusion.{room}.{n}"


def test_lower_rooms_do_not_import_higher_ones():
    """io never imports evaluation/algorithms; algorithm rooms never import viz or matplotlib."""
    import ast
    from pathlib import Path

    root = Path(motionfusion.__file__).parent
    higher = {"io": {"evaluation", "retrieval", "templates", "shape", "tracking", "reconstruction", "viz", "cli",
                     "body", "features"},
              "sensors": {"evaluation", "retrieval", "templates", "shape", "tracking", "reconstruction", "viz", "cli"},
              "features": {"evaluation", "retrieval", "templates", "shape", "tracking", "reconstruction", "viz", "cli"}}
    for room in ("retrieval", "templates", "body", "shape", "tracking", "reconstruction", "evaluation"):
        higher[room] = {"viz", "cli", "jobs"}
    higher["viz"] = {"cli", "jobs"}
    bad = []
    for room, banned in higher.items():
        for p in (root / room).glob("*.py"):
            for node in ast.walk(ast.parse(p.read_text())):
                mods = []
                if isinstance(node, ast.ImportFrom) and node.module:
                    if node.level >= 1:
                        mods.append(node.module.split(".")[0] if node.level == 2 else room)
                    elif node.module.startswith("motionfusion."):
                        mods.append(node.module.split(".")[1])
                    if node.module.split(".")[0] == "matplotlib":
                        mods.append("viz")
                elif isinstance(node, ast.Import):
                    mods += ["viz" for a in node.names if a.name.split(".")[0] == "matplotlib"]
                bad += [f"{p.relative_to(root)} imports {m}" for m in mods if m in banned]
    assert not bad, "\n".join(bad)


#: the lowest modules, each importing from motionfusion only modules before it in this list: the
#: numba quaternion/FK helpers sit at the level of rotations, below the skeleton and every room
LOW_MODULES = ["errors", "rotations", "_quat_kernels", "_skeleton_kernels", "skeleton"]


def test_low_modules_import_only_lower_ones():
    import ast
    from pathlib import Path

    root = Path(motionfusion.__file__).parent
    bad = []
    for i, name in enumerate(LOW_MODULES):
        allowed = set(LOW_MODULES[:i])
        for node in ast.walk(ast.parse((root / f"{name}.py").read_text())):
            mods = []
            if isinstance(node, ast.ImportFrom):
                if node.level >= 1:
                    mods += [node.module.split(".")[0]] if node.module else [a.name for a in node.names]
                elif node.module and node.module.split(".")[0] == "motionfusion":
                    mods.append(node.module.split(".")[1] if "." in node.module else "motionfusion")
            elif isinstance(node, ast.Import):
                mods += [a.name.split(".")[1] if "." in a.name else "motionfusion"
                         for a in node.names if a.name.split(".")[0] == "motionfusion"]
            bad += [f"{name}.py imports {m}" for m in mods if m not in allowed]
    assert not bad, "\n".join(bad)
