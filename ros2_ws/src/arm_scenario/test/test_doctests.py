"""The examples in arm_scenario's docstrings run, and pass (doctest.testmod on every module)."""

import doctest
import importlib
import pkgutil

import pytest

import arm_scenario

MODULES = sorted(m.name for m in pkgutil.iter_modules(arm_scenario.__path__))

#: Modules whose docstrings hold examples (a module that loses them fails here).
WITH_EXAMPLES = {"expr", "model", "signal_check", "signals"}


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests_pass(name):
    module = importlib.import_module(f"arm_scenario.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of arm_scenario.{name} failed"
    if name in WITH_EXAMPLES:
        assert result.attempted > 0, f"arm_scenario.{name} lost its examples"


def test_the_modules_with_examples_exist():
    assert WITH_EXAMPLES <= set(MODULES)
