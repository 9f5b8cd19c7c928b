"""Make every ``python scripts/<name>.py`` and ``python -m studies.<name>`` run inside ``.venv``.

Each script starts with::

    import _bootstrap; _bootstrap.ensure()

which, in order:

1. refuses a Python older than 3.11 (the ROS 2 Jazzy wheels are built for
   CPython 3.11 only, so a newer ``python3`` looks for ``python3.11``);
2. if ``.venv`` exists and its stamp matches the pinned ``requirements.txt``
   and the workspace packages, re-executes the script inside it (well under
   a second);
3. otherwise creates ``.venv``, installs ``requirements.txt`` and every
   package of ``ros2_ws/src`` editable, showing pip's progress, writes the
   stamp last, and re-executes. A failed set-up removes ``.venv`` so the next
   run starts clean instead of trusting a half-made environment;
4. sets the DDS locality variable (``ROS_AUTOMATIC_DISCOVERY_RANGE``) and,
   inside the venv, Fast DDS's profile file (``ftc_msgs_py.dds``) before
   anything imports rclpy, unless the user did.

Only the standard library is used here: it runs before anything is installed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
REQUIREMENTS = ROOT / "requirements.txt"
WORKSPACE_SRC = ROOT / "ros2_ws" / "src"
STAMP = VENV / ".ftc-stamp"
REQUIRED_PYTHON = (3, 11)


def _fail(message: str, code: int = 1) -> None:
    sys.stderr.write(f"[setup] error: {message}\n")
    sys.exit(code)


def _say(message: str) -> None:
    sys.stderr.write(f"[setup] {message}\n")
    sys.stderr.flush()


def workspace_packages() -> list[Path]:
    """Every ament_python package of the workspace, in a stable order."""
    if not WORKSPACE_SRC.is_dir():
        return []
    return sorted(p.parent for p in WORKSPACE_SRC.glob("*/package.xml"))


def _stamp_text() -> str:
    """What the stamp records: the inputs of the set-up, hashed."""
    digest = hashlib.sha256()
    digest.update(REQUIREMENTS.read_bytes())
    for pkg in workspace_packages():
        for name in ("setup.py", "package.xml", "setup.cfg"):
            f = pkg / name
            if f.exists():
                digest.update(str(f.relative_to(ROOT)).encode())
                digest.update(f.read_bytes())
    return f"python={REQUIRED_PYTHON[0]}.{REQUIRED_PYTHON[1]} inputs={digest.hexdigest()}\n"


def _venv_python() -> Path:
    return VENV / "bin" / "python"


def _inside_venv() -> bool:
    return Path(sys.prefix).resolve() == VENV.resolve()


def _find_python311() -> str | None:
    if sys.version_info[:2] == REQUIRED_PYTHON:
        return sys.executable
    return shutil.which("python3.11")


def _run(cmd: list[str], what: str) -> None:
    _say(f"{what}: {' '.join(cmd[:4])} ...")
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    except OSError as exc:
        raise RuntimeError(f"{what} could not start: {exc}") from exc
    tail: list[str] = []
    assert proc.stdout is not None
    for line in proc.stdout:
        line = line.rstrip()
        if not line or line.startswith("WARNING: Location"):
            continue
        tail = (tail + [line])[-25:]
        if line.startswith(("Collecting", "Installing", "Successfully", "Building", "ERROR")):
            _say("  " + line[:160])
    code = proc.wait()
    if code != 0:
        hint = ""
        joined = "\n".join(tail)
        if "No matching distribution" in joined or "Could not find a version" in joined or "connection" in joined.lower():
            hint = " (is the package registry reachable from this machine?)"
        raise RuntimeError(f"{what} failed with exit code {code}{hint}; last lines:\n" + joined)


def _set_up(python: str) -> None:
    """Create ``.venv`` if needed, install the pinned list and the workspace.

    The stamp is removed first and written last, so an interrupted or failed
    install is never taken for a good one. A venv made by this call is
    removed again on failure; an existing one is kept (without its stamp) so
    that the next run only installs what is missing.
    """
    started = time.monotonic()
    fresh = not _venv_python().exists()
    try:
        if fresh:
            if VENV.exists():
                shutil.rmtree(VENV)
            _say(f"creating {VENV} with {python} (first run only; about a minute)")
            _run([python, "-m", "venv", str(VENV)], "venv")
        else:
            _say(f"{VENV} is out of date with requirements.txt or ros2_ws/src: updating it")
        STAMP.unlink(missing_ok=True)
        pip = [str(_venv_python()), "-m", "pip", "install", "--disable-pip-version-check"]
        _run(pip + ["-r", str(REQUIREMENTS)], "installing the pinned requirements")
        pkgs = workspace_packages()
        if pkgs:
            editable: list[str] = []
            for pkg in pkgs:
                editable += ["-e", str(pkg)]
            _run(pip + ["--no-deps", "--no-build-isolation"] + editable,
                 "installing the workspace packages (editable)")
        STAMP.write_text(_stamp_text())
    except BaseException as exc:  # includes KeyboardInterrupt: never leave a venv that looks good
        if fresh:
            shutil.rmtree(VENV, ignore_errors=True)
            what = ".venv removed"
        else:
            what = ".venv left unstamped: the next run retries the install"
        if isinstance(exc, KeyboardInterrupt):
            _fail(f"set-up interrupted; {what}", 130)
        _fail(f"{exc}\n{what}; fix the cause and run the command again")
    _say(f"environment ready in {time.monotonic() - started:.0f} s")


def set_local_dds_env(environ: "os._Environ[str] | dict[str, str]" = os.environ) -> None:
    """Keep DDS on this machine (see shared/dds/README.md) unless the user chose.

    ``ROS_DOMAIN_ID`` is not set here: the system launcher and the tests claim
    a free domain of their own (``ftc_msgs_py.dds``). Once the packages are
    importable (inside the venv), ``ftc_msgs_py.dds.ensure_local_dds`` adds the
    rest (Fast DDS's profile file).
    """
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        from ftc_msgs_py.dds import ensure_local_dds
    except ImportError:  # before the venv exists or outside it: the re-exec comes back here
        return
    ensure_local_dds(environ)


def ensure() -> None:
    """Re-execute the calling script inside a ready ``.venv`` (see module doc)."""
    if sys.version_info < REQUIRED_PYTHON:
        _fail(f"Python {sys.version.split()[0]} is too old: this project needs Python 3.11 "
              "(the ROS 2 Jazzy wheels are built for CPython 3.11)", 2)
    set_local_dds_env()
    if _inside_venv():
        return
    if os.environ.get("FTC_NO_VENV") == "1":  # e.g. the Docker image, where ROS comes from apt
        return
    python = _find_python311()
    if python is None:
        _fail(f"this is Python {sys.version.split()[0]}; the ROS 2 Jazzy wheels need CPython 3.11 "
              "and no python3.11 is on PATH", 2)
    ready = _venv_python().exists() and STAMP.exists() and STAMP.read_text() == _stamp_text()
    if not ready:
        _set_up(python)
    os.execv(str(_venv_python()), [str(_venv_python()), *_entry_argv(), *sys.argv[1:]])


def _entry_argv() -> list[str]:
    """How the caller was started: ``-m pkg.mod`` (``python -m studies.<name>``) or its file."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name and spec.name != "__main__":
        return ["-m", spec.name]
    return [os.path.abspath(sys.argv[0])]

