"""The examples in the package's docstrings run and print what they show."""

import doctest
import importlib
import pkgutil

import pytest

import graindem

MODULES = sorted(m.name for m in pkgutil.walk_packages(graindem.__path__, "graindem.")
                 if not m.name.endswith("__main__"))


@pytest.mark.parametrize("name", MODULES)
def test_the_docstring_examples_of(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


def test_the_walk_reaches_the_modules_with_examples():
    assert {"graindem.simulation", "graindem.units", "graindem.io.checkpoint"} <= set(MODULES)
