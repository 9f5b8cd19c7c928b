"""scripts/_bootstrap.py: re-exec into a ready .venv, Python version messages, clean-up of a failed set-up.

Everything that could install runs against a *copy* of ``_bootstrap.py`` in a
temporary root (its ``ROOT`` is the parent of the directory it lives in), so
the project's own ``.venv`` is only ever used, never rebuilt, here.
"""

import importlib.util
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ROOT / "scripts"
# the interpreter the project's .venv was made from (a plain CPython 3.11, outside any venv)
BASE_PYTHON = getattr(sys, "_base_executable", None) or str(Path(sys.base_prefix) / "bin" / "python3")


def _load_bootstrap(path: Path):
    spec = importlib.util.spec_from_file_location(f"_bootstrap_under_test_{abs(hash(path))}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("FTC_NO_VENV", "VIRTUAL_ENV", "PYTHONHOME", "PYTHONPATH", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    env.update(extra)
    return env


def _temp_root(tmp_path: Path, requirements: str) -> Path:
    root = tmp_path / "repo"
    (root / "scripts").mkdir(parents=True)
    shutil.copy2(SCRIPTS / "_bootstrap.py", root / "scripts" / "_bootstrap.py")
    (root / "requirements.txt").write_text(requirements)
    return root


HARNESS = textwrap.dedent("""\
    import os, sys
    sys.path.insert(0, {scripts!r})
    fake = {fake!r}
    if fake is not None:  # pretend to be another CPython
        sys.version_info = tuple(fake) + ("final", 0)
        sys.version = ".".join(map(str, fake)) + " (faked by test_bootstrap)"
    import _bootstrap
    _bootstrap.ensure()
    print("ensure returned in", sys.prefix, "DDS range", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"))
""")


def _harness(path: Path, scripts: Path, fake=None) -> Path:
    path.write_text(HARNESS.format(scripts=str(scripts), fake=fake))
    return path


def test_ready_venv_reexec_is_quick(tmp_path):
    boot = _load_bootstrap(SCRIPTS / "_bootstrap.py")
    ready = boot._venv_python().exists() and boot.STAMP.exists() and boot.STAMP.read_text() == boot._stamp_text()
    if not ready:
        pytest.skip(".venv is not stamped for the current inputs (a setup.py changed during the run): "
                    "running ensure() would reinstall it")
    script = _harness(tmp_path / "probe.py", SCRIPTS)
    direct = tmp_path / "direct.py"
    direct.write_text("import sys; print(sys.prefix)\n")
    env = _clean_env()
    timings = {}
    for label, cmd in (("direct", [str(boot._venv_python()), str(direct)]),
                       ("bootstrap", [BASE_PYTHON, str(script)])):
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
            best = min(best, time.perf_counter() - start)
            assert proc.returncode == 0, proc.stderr
        timings[label] = best
        if label == "bootstrap":
            assert f"ensure returned in {boot.VENV}" in proc.stdout  # re-executed inside .venv
            assert "DDS range LOCALHOST" in proc.stdout
            assert "[setup]" not in proc.stderr  # nothing installed
    overhead = timings["bootstrap"] - timings["direct"]
    print(f"bootstrap re-exec into the ready .venv: {timings['bootstrap'] * 1e3:.0f} ms "
          f"(venv python alone {timings['direct'] * 1e3:.0f} ms, overhead {overhead * 1e3:.0f} ms)")
    assert timings["bootstrap"] < 3.0  # generous (shared machine); typically ~0.1 s


@pytest.mark.parametrize("fake,extra_env,code,message", [
    ((3, 10, 14), {}, 2, "[setup] error: Python 3.10.14 is too old: this project needs Python 3.11"),
    ((3, 12, 3), {}, 2, "[setup] error: this is Python 3.12.3; the ROS 2 Jazzy wheels need CPython 3.11 "
                        "and no python3.11 is on PATH"),
    ((3, 12, 3), {"FTC_NO_VENV": "1"}, 0, None),       # the Docker image: apt ROS on Ubuntu 24.04's 3.12
    ((3, 10, 14), {"FTC_NO_VENV": "1"}, 2, "is too old"),  # still refused: 3.11 is the floor
])
def test_python_version_messages(tmp_path, fake, extra_env, code, message):
    root = _temp_root(tmp_path, "numpy==2.4.6\n")
    script = _harness(root / "scripts" / "probe.py", root / "scripts", fake)
    empty_bin = tmp_path / "bin"  # a PATH without python3.11
    empty_bin.mkdir()
    env = _clean_env(PATH=str(empty_bin), **extra_env)
    proc = subprocess.run([BASE_PYTHON, str(script)], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == code, (proc.stdout, proc.stderr)
    if message is None:
        assert "ensure returned in" in proc.stdout and "DDS range LOCALHOST" in proc.stdout
    else:
        assert message in proc.stderr
        assert "ensure returned" not in proc.stdout
    assert not (root / ".venv").exists()


def test_failed_install_removes_the_half_made_venv(tmp_path):
    root = _temp_root(tmp_path, "this is not a requirement ==\n")
    script = _harness(root / "scripts" / "probe.py", root / "scripts")
    # no package index: pip refuses the line before any download, and nothing leaves the machine
    env = _clean_env(PIP_NO_INDEX="1", PIP_CONFIG_FILE=os.devnull)
    start = time.perf_counter()
    proc = subprocess.run([BASE_PYTHON, str(script)], env=env, capture_output=True, text=True, timeout=240)
    took = time.perf_counter() - start
    print(f"failed set-up detected and cleaned in {took:.1f} s")
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    assert f"[setup] creating {root / '.venv'}" in proc.stderr
    assert "[setup] error: installing the pinned requirements failed with exit code" in proc.stderr
    assert ".venv removed; fix the cause and run the command again" in proc.stderr
    assert "ensure returned" not in proc.stdout
    assert not (root / ".venv").exists()


def test_stamp_tracks_requirements_and_workspace_inputs(tmp_path):
    root = _temp_root(tmp_path, "numpy==2.4.6\n")
    pkg = root / "ros2_ws" / "src" / "demo"
    pkg.mkdir(parents=True)
    (pkg / "package.xml").write_text("<package/>")
    (pkg / "setup.py").write_text("# v1\n")
    boot = _load_bootstrap(root / "scripts" / "_bootstrap.py")
    assert boot.ROOT == root and boot.workspace_packages() == [pkg]
    first = boot._stamp_text()
    assert first.startswith("python=3.11 inputs=")
    (pkg / "setup.py").write_text("# v2\n")
    second = boot._stamp_text()
    (root / "requirements.txt").write_text("numpy==2.4.5\n")
    third = boot._stamp_text()
    assert len({first, second, third}) == 3


def test_a_module_started_with_dash_m_is_reexecuted_as_that_module(tmp_path):
    # ``python -m studies.<name>`` from the repository root: the re-exec into .venv must run
    # ``-m studies.<name>`` again (the module's package and relative imports), not its file
    boot = _load_bootstrap(SCRIPTS / "_bootstrap.py")
    ready = boot._venv_python().exists() and boot.STAMP.exists() and boot.STAMP.read_text() == boot._stamp_text()
    if not ready:
        pytest.skip(".venv is not stamped for the current inputs: running ensure() would reinstall it")
    pkg = tmp_path / "somestudies"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "entry.py").write_text(textwrap.dedent(f"""\
        import os, sys
        sys.path.insert(0, {str(SCRIPTS)!r})
        import _bootstrap
        _bootstrap.ensure()
        print("in", sys.prefix, "as", __spec__.name, "args", sys.argv[1:],
              "DDS range", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"))
    """))
    proc = subprocess.run([BASE_PYTHON, "-m", "somestudies.entry", "--x", "1"], env=_clean_env(),
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"in {boot.VENV} as somestudies.entry args ['--x', '1'] DDS range LOCALHOST"
