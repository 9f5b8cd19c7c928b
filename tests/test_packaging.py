"""Every package declares what it imports, and every command of a package is an entry point.

The imports are read with ``ast`` (nothing is imported): the third-party
top-level modules of a package's own ``.py`` files must be ``exec_depend``s of
its package.xml (its ``test/`` files: ``exec_depend`` or ``test_depend``),
through the name map below; the ones that pip installs must also be in its
setup.py ``install_requires`` and pinned in requirements.txt.
"""

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "ros2_ws" / "src"
PACKAGES = sorted(p.parent for p in SRC.glob("*/package.xml"))
WORKSPACE = {p.name for p in PACKAGES}

#: top-level module -> (package.xml key, pip project or None when it comes with ROS)
NAME_MAP = {
    "rclpy": ("rclpy", None),
    "rcl_interfaces": ("rcl_interfaces", None),
    "sensor_msgs": ("sensor_msgs", None),
    "std_msgs": ("std_msgs", None),
    "std_srvs": ("std_srvs", None),
    "rosgraph_msgs": ("rosgraph_msgs", None),
    "ament_index_python": ("ament_index_python", None),
    "numpy": ("python3-numpy", "numpy"),
    "yaml": ("python3-yaml", "pyyaml"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "pybullet": ("python3-pybullet", "pybullet"),
    "psutil": ("python3-psutil", "psutil"),
    "mcap": ("mcap", "mcap"),
    "mcap_ros2": ("mcap_ros2", "mcap-ros2-support"),
    "zstandard": ("python3-zstandard", "zstandard"),
    "lz4": ("python3-lz4", "lz4"),
    "tqdm": ("python3-tqdm", "tqdm"),
    "rosbags": ("python3-rosbags", "rosbags"),
    "foxglove": ("python3-foxglove-sdk", "foxglove-sdk"),
    "websockets": ("python3-websockets", "websockets"),
    "pytest": ("python3-pytest", "pytest"),
    "hypothesis": ("python3-hypothesis", "hypothesis"),
    "pinocchio": ("pinocchio", "pin"),
}

#: package modules run with ``python -m`` that are maintainer tools writing into the source tree,
#: not commands of an installed package
NOT_COMMANDS = {"ftc_controller.schema": "writes config/ and docs/ of the source tree",
                "arm_sim.params": "writes docs/ of the source tree"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def third_party_imports(files, local: set[str]) -> dict[str, list[str]]:
    """``{top-level module: [file names]}`` of absolute imports that are neither stdlib nor ``local``."""
    found: dict[str, set[str]] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), filename=str(f))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in local:
                    found.setdefault(top, set()).add(f.name)
    return {k: sorted(v) for k, v in sorted(found.items())}


def package_xml_depends(pkg: Path, *tags: str) -> set[str]:
    root = ET.parse(pkg / "package.xml").getroot()
    return {el.text.strip() for tag in tags for el in root.iter(tag) if el.text}


def setup_py_keyword(pkg: Path, keyword: str):
    """The literal value of a ``setup(keyword=...)`` argument (read with ast, not run)."""
    for node in ast.walk(ast.parse((pkg / "setup.py").read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == keyword:
                    return ast.literal_eval(kw.value)
    return None


def _pinned() -> set[str]:
    out = set()
    for raw in (ROOT / "requirements.txt").read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if line:
            out.add(_norm(re.split(r"[\[=]", line, maxsplit=1)[0]))
    return out


def _own_files(pkg: Path) -> list[Path]:
    return sorted((pkg / pkg.name).rglob("*.py"))


def _test_files(pkg: Path) -> list[Path]:
    return sorted((pkg / "test").rglob("*.py")) if (pkg / "test").is_dir() else []


def test_the_import_scan_sees_a_third_party_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import os\nimport numpy as np\nfrom yaml import safe_load\nfrom . import sibling\n"
                 "from mypkg.sub import x\ndef g():\n    import lz4.frame\n")
    assert third_party_imports([f], {"mypkg"}) == {"lz4": ["m.py"], "numpy": ["m.py"], "yaml": ["m.py"]}


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_every_import_of_a_package_is_an_exec_depend(pkg):
    depends = package_xml_depends(pkg, "exec_depend", "depend")
    for module, files in third_party_imports(_own_files(pkg), {pkg.name}).items():
        key = module if module in WORKSPACE else NAME_MAP.get(module, (None,))[0]
        assert key is not None, f"{pkg.name}: {module} (imported in {', '.join(files)}) is not in NAME_MAP " \
                                "of tests/test_packaging.py: add its package.xml key and pip project"
        assert key in depends, f"{pkg.name}/package.xml: no <exec_depend>{key}</exec_depend> for the " \
                               f"import of {module} in {', '.join(files)}"


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_every_import_of_a_package_test_is_declared(pkg):
    depends = package_xml_depends(pkg, "exec_depend", "depend", "test_depend")
    local = {pkg.name} | {f.stem for f in _test_files(pkg)} | {"conftest"}
    for module, files in third_party_imports(_test_files(pkg), local).items():
        if module in WORKSPACE:
            continue  # a test may use a sibling package of the workspace
        key = NAME_MAP.get(module, (None,))[0]
        assert key is not None, f"{pkg.name}/test: {module} (in {', '.join(files)}) is not in NAME_MAP"
        assert key in depends, f"{pkg.name}/package.xml: no <test_depend>{key}</test_depend> for the " \
                               f"import of {module} in test/{', '.join(files)}"


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_every_pip_dependency_is_in_install_requires_and_pinned(pkg):
    requires = {_norm(r) for r in setup_py_keyword(pkg, "install_requires") or []}
    pinned = _pinned()
    for module, files in third_party_imports(_own_files(pkg), {pkg.name} | WORKSPACE).items():
        project = NAME_MAP[module][1]
        if project is None:
            continue  # ROS itself: package.xml only
        assert _norm(project) in requires, f"{pkg.name}/setup.py: install_requires lacks {project!r} " \
                                           f"(imported as {module} in {', '.join(files)})"
        assert _norm(project) in pinned, f"requirements.txt does not pin {project} (used by {pkg.name})"


def _commands_of(pkg: Path) -> set[str]:
    """``module:main`` of every package module that is a command: a ``main`` or ``if __name__ == "__main__"``."""
    out = set()
    for f in _own_files(pkg):
        tree = ast.parse(f.read_text())
        runs = any((isinstance(n, ast.If) and "__main__" in ast.unparse(n.test))
                   or (isinstance(n, ast.FunctionDef) and n.name == "main") for n in tree.body)
        module = ".".join(f.relative_to(pkg).with_suffix("").parts)
        if runs and module not in NOT_COMMANDS:
            out.add(f"{module}:main")
    return out


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_every_command_of_a_package_is_a_console_script(pkg):
    entry = setup_py_keyword(pkg, "entry_points") or {}
    targets = {spec.split("=", 1)[1].strip() for spec in entry.get("console_scripts", [])}
    missing = sorted(_commands_of(pkg) - targets)
    assert not missing, f"{pkg.name}/setup.py: no console_scripts entry point for {missing}"
    for target in targets:
        module, _, func = target.partition(":")
        f = pkg / (module.replace(".", "/") + ".py")
        assert f.is_file(), f"{pkg.name}: entry point {target}: no {f.relative_to(pkg)}"
        assert any(isinstance(n, ast.FunctionDef) and n.name == func for n in ast.parse(f.read_text()).body), \
            f"{pkg.name}: entry point {target}: {module} has no function {func}"


def test_the_named_commands_are_entry_points():
    tools = setup_py_keyword(SRC / "ftc_tools", "entry_points")["console_scripts"]
    names = {spec.split("=", 1)[0].strip() for spec in tools}
    assert {"play_bag", "ftc_param", "start_system", "analyze_bag", "recorder"} <= names, names
