"""The examples in the core's docstrings run, and pass (doctest.testmod on every core module)."""

import doctest
import importlib
import pkgutil

import pytest

import ftc_controller.core as core

MODULES = sorted(m.name for m in pkgutil.iter_modules(core.__path__))

#: Modules whose docstrings hold examples (a module that loses them fails here).
WITH_EXAMPLES = {"law", "mapping", "observer", "rbf"}


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests_pass(name):
    module = importlib.import_module(f"ftc_controller.core.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of core.{name} failed"
    if name in WITH_EXAMPLES:
        assert result.attempted > 0, f"core.{name} lost its examples"


def test_the_modules_with_examples_exist():
    assert WITH_EXAMPLES <= set(MODULES)
