"""Product code never imports the studies: every module of every package under ros2_ws/src
loads, and no ``studies`` module comes with it; no product package ships the moved code."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "ros2_ws" / "src"
IMPORT_STUDIES = re.compile(r"^\s*(from|import)\s+studies\b", re.M)

#: every module of every package, imported in a clean interpreter with the studies importable
#: (the repository root on sys.path): what is loaded afterwards tells who imported what
CODE = """
import importlib, pkgutil, sys
sys.path.insert(0, {root!r})
names = []
for pkg in {packages!r}:
    top = importlib.import_module(pkg)
    names.append(pkg)
    for info in pkgutil.walk_packages(top.__path__, pkg + "."):
        importlib.import_module(info.name)
        names.append(info.name)
print(len(names))
print(sorted(n for n in sys.modules if n == "studies" or n.startswith("studies.")))
"""


def _packages() -> list[str]:
    return sorted(p.parent.name for p in SRC.glob("*/package.xml"))


def test_importing_every_product_module_loads_no_studies_module():
    packages = _packages()
    assert {"arm_scenario", "arm_sim", "ftc_controller", "ftc_msgs_py", "ftc_tools"} <= set(packages)
    code = CODE.format(root=str(ROOT), packages=packages)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=str(SRC))
    assert out.returncode == 0, out.stderr[-3000:]
    count, loaded = out.stdout.strip().splitlines()[-2:]
    assert int(count) > 50          # the walk really imported the packages' modules
    assert loaded == "[]"


def test_the_moved_benchmarks_are_not_in_any_product_package():
    for moved in ("ftc_tools/ftc_tools/bench", "ftc_tools/ftc_tools/pingpong.py", "arm_sim/arm_sim/bench.py",
                  "ftc_controller/ftc_controller/bench.py",
                  "ftc_controller/ftc_controller/core/timing_model.py",
                  "ftc_controller/ftc_controller/core/baselines.py"):
        assert not (SRC / moved).exists(), moved
    importing = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
                 if IMPORT_STUDIES.search(p.read_text(encoding="utf-8"))]
    assert importing == []
