"""The workspace builds with colcon (as on a full ROS 2 install), into a temporary build/install/log base."""

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "ros2_ws" / "src"
COLCON = Path(sys.executable).parent / "colcon"


def _packages() -> list[Path]:
    return sorted(p.parent for p in SRC.glob("*/package.xml"))


def _console_scripts(setup_py: Path) -> list[str]:
    """Names of the ``console_scripts`` entry points a setup.py declares (read with ast, not run)."""
    tree = ast.parse(setup_py.read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if (isinstance(k, ast.Constant) and k.value == "console_scripts"
                        and isinstance(v, (ast.List, ast.Tuple))):
                    for elt in v.elts:
                        if isinstance(elt, ast.Constant) and isinstance(elt.value, str):
                            names.append(elt.value.split("=", 1)[0].strip())
    return names


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_colcon_build_of_the_workspace_installs_every_package(tmp_path):
    assert COLCON.exists(), f"colcon not found beside {sys.executable} (requirements.txt: colcon-common-extensions)"
    pkgs = _packages()
    assert pkgs, "no packages under ros2_ws/src"
    env = dict(os.environ)
    # isolate from any sourced ROS/colcon environment and user colcon defaults
    for var in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_DEFAULTS_FILE"):
        env.pop(var, None)
    env["COLCON_HOME"] = str(tmp_path / "colcon_home")
    env["COLCON_LOG_PATH"] = str(tmp_path / "log")
    cmd = [str(COLCON), "--log-base", str(tmp_path / "log"), "build",
           "--base-paths", str(SRC),
           "--build-base", str(tmp_path / "build"),
           "--install-base", str(tmp_path / "install"),
           "--event-handlers", "console_direct-", "summary+"]
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=280)
    took = time.perf_counter() - start
    print(f"colcon build of {len(pkgs)} packages: {took:.1f} s")
    assert proc.returncode == 0, \
        f"colcon build failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert f"{len(pkgs)} packages finished" in proc.stdout, proc.stdout[-2000:]
    assert "failed" not in proc.stdout.lower().split("summary:")[-1], proc.stdout[-2000:]

    install = tmp_path / "install"
    for pkg in pkgs:
        name = pkg.name
        prefix = install / name
        assert (prefix / "share" / name / "package.xml").is_file(), f"{name}: no share/{name}/package.xml"
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / name).is_file(), \
            f"{name}: not registered in the ament index"
        inits = list(prefix.glob(f"lib/python3*/site-packages/{name}/__init__.py"))
        assert inits, f"{name}: the Python package is not installed under lib/python3*/site-packages"
        for script in _console_scripts(pkg / "setup.py"):
            exe = prefix / "lib" / name / script
            assert exe.is_file() and os.access(exe, os.X_OK), f"{name}: console script lib/{name}/{script} missing"
    # subpackages are installed too (find_packages), e.g. the core of the controller
    core = list((install / "ftc_controller").glob("lib/python3*/site-packages/ftc_controller/core/law.py"))
    assert core, "ftc_controller.core was not installed"
    # package data: the paper's scenario every tool reads (arm_scenario.scenario.default_scenario_path)
    paper = list((install / "arm_scenario").glob("lib/python3*/site-packages/arm_scenario/scenarios/paper.yaml"))
    assert paper and paper[0].is_file(), "arm_scenario/scenarios/paper.yaml was not installed (setup.py package_data)"
    # package data: the Fast DDS profile every entry point points at (ftc_msgs_py.dds)
    profile = list((install / "ftc_msgs_py").glob("lib/python3*/site-packages/ftc_msgs_py/fastdds_profiles.xml"))
    assert profile, "ftc_msgs_py/fastdds_profiles.xml was not installed (setup.py package_data)"
    # the benchmarks and studies are not installed with any package (they live in studies/)
    shipped = sorted(str(p.relative_to(install)) for p in install.rglob("*")
                     if p.name in ("studies", "bench", "bench.py", "timing_model.py", "baselines.py"))
    assert shipped == [], f"studies installed with a package: {shipped}"
    # the build leaves the workspace alone: nothing new in ros2_ws/{build,install,log} or src/
    for leftover in (SRC.parent / "build", SRC.parent / "install", SRC.parent / "log", SRC / "build",
                     SRC / "install", SRC / "log"):
        assert not leftover.exists() or leftover.stat().st_mtime < start, f"colcon wrote {leftover}"
