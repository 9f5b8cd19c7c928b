"""The examples in the docstrings of arm_scenario and of the core run, and pass.

``doctest.testmod`` on every module of both packages (the core's maths and
the arm package below it); a module known to hold examples must keep them.
"""

import doctest
import importlib
import pkgutil

import pytest

import arm_scenario
import ftc_controller.core

PACKAGES = (arm_scenario, ftc_controller.core)
MODULES = sorted(f"{p.__name__}.{m.name}" for p in PACKAGES for m in pkgutil.iter_modules(p.__path__))

#: Modules whose docstrings hold examples (a module that loses them fails here).
WITH_EXAMPLES = {"arm_scenario.expr", "arm_scenario.kinematics", "arm_scenario.metrics", "arm_scenario.model",
                 "arm_scenario.signal_check", "arm_scenario.signals", "arm_scenario.start_check",
                 "ftc_controller.core.law", "ftc_controller.core.mapping", "ftc_controller.core.observer",
                 "ftc_controller.core.rbf"}


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests_pass(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"
    if name in WITH_EXAMPLES:
        assert result.attempted > 0, f"{name} lost its examples"


def test_the_modules_with_examples_exist():
    assert WITH_EXAMPLES <= set(MODULES)
