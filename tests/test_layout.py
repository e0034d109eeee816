"""The package's families import one way: none imports a family that comes after it."""

import ast
import pathlib

import interception

PACKAGE = pathlib.Path(interception.__file__).parent
#: The families in import order; the shared modules come before all of them.
ORDER = ("people", "estimation", "control", "interceptors", "simulation", "batch", "comparison", "export")
SHARED = ("generated", "validation", "evaluate", "build", "progress", "parallel")


def _imported(path):
    """The interception.* modules a file imports (at any depth: lazy imports count too)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        yield from (n for n in names if n.startswith("interception."))


def _rank(name):
    part = name.split(".")[1]
    return -1 if part in SHARED else ORDER.index(part) if part in ORDER else None


def test_families_import_one_way():
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(("interception",) + path.relative_to(PACKAGE).with_suffix("").parts)
        own = _rank(module) if module.count(".") else None
        if own is None:
            continue  # the top-level front ends (cli, plotting, bags) may import any family
        for name in _imported(path):
            other = _rank(name)
            if other is not None and other > own:
                wrong.append(f"{module} imports {name}")
    assert not wrong, wrong

