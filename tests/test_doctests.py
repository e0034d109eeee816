"""The examples in the runtime's docstrings run and print what they say."""

import doctest
import importlib
import pathlib

import pytest

import interception

PACKAGE = pathlib.Path(interception.__file__).parent
MODULES = sorted(
    ".".join(("interception",) + p.relative_to(PACKAGE).with_suffix("").parts) for p in PACKAGE.rglob("*.py")
    if p.stem != "__init__" and ">>>" in p.read_text()
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_examples_of_every_family_collected():
    """The modules live in subpackages: the collection walks them all (a flat glob found none)."""
    assert {"interception.control.controller", "interception.estimation.ekf", "interception.simulation.camera",
            "interception.people.pedestrians"} <= set(MODULES)
