"""One node (or tool) in a child process: how the launcher, the benchmarks and the tests run them.

:class:`ChildProcess` starts a command (:func:`node_command`: ``python -m
module ... --ros-args ...``) in its own session (a Ctrl-C at the terminal
reaches the parent only, which stops its children in order), stdin closed,
stdout and stderr into its log file; it waits for a line of the log or any
condition (:meth:`ChildProcess.wait_for_log`), stops the process by
SIGINT, then SIGTERM, then SIGKILL with a grace time each
(:meth:`ChildProcess.stop`), and gives its exit code and its last log
lines (:meth:`ChildProcess.tail`, :meth:`ChildProcess.last_errors`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["ChildProcess", "node_command", "ros_args", "param_text", "START_TIMEOUT_S"]

#: start-up of a node (python, rclpy, numpy, pybullet imports) on a loaded 2-core machine
START_TIMEOUT_S = 60.0
#: grace times of :meth:`ChildProcess.stop` after its first signal: SIGTERM, then SIGKILL
TERM_GRACE_S = 5.0
KILL_GRACE_S = 10.0


def param_text(value) -> str:
    """A parameter value as ``-p name:=TEXT`` wants it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(param_text(v) for v in value) + "]"
    return repr(value)


def ros_args(params: dict | None = None, params_file=None) -> list[str]:
    """``--ros-args [--params-file F] -p name:=value ...``."""
    out = ["--ros-args"]
    if params_file is not None:
        out += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        out += ["-p", f"{name}:={param_text(value)}"]
    return out


def node_command(module: str, *args, params: dict | None = None, params_file=None) -> list[str]:
    """``python -m module ARGS... --ros-args ...`` with this interpreter."""
    return [sys.executable, "-m", module, *map(str, args), *ros_args(params, params_file)]


def _renice(nice: int) -> None:
    """In the child before exec: change the niceness if permitted (else leave it)."""
    try:
        os.nice(nice)
    except OSError:
        pass


class ChildProcess:
    """One child process and its log file; :meth:`start` runs it (see the module doc).

    ``header``: write ``$ command`` as the log's first line. ``nice``: the
    child's niceness increment (ignored when not permitted).
    """

    def __init__(self, name: str, cmd: list[str], log_path, *, nice: int = 0,
                 header: bool = False):
        self.name = name
        self.cmd = [str(c) for c in cmd]
        self.log_path = Path(log_path)
        self.nice = int(nice)
        self.header = header
        self.proc: subprocess.Popen | None = None
        self.started_at: float | None = None
        #: set by :meth:`stop` once it has signalled the process
        self.stop_sent = False
        #: the owner's mark: this process is meant to end now (not a failure)
        self.expected_exit = False
        self._log = None

    def start(self, env: dict) -> "ChildProcess":
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "w", encoding="utf-8")
        if self.header:
            self._log.write("$ " + " ".join(self.cmd) + "\n")
            self._log.flush()
        nice = self.nice
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(self.cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=(lambda: _renice(nice)) if nice else None)
        return self

    # -- state -----------------------------------------------------------------------------------
    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    # -- signals and ends ------------------------------------------------------------------------
    def send(self, sig) -> None:
        if self.alive():
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int | None:
        """The exit code, or ``None`` if still running after ``timeout`` s."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0, *, term_grace: float = TERM_GRACE_S,
             kill_grace: float = KILL_GRACE_S) -> int | None:
        """``sig``, then SIGTERM, then SIGKILL, each after the previous grace time, until the
        process has exited; its exit code (the log is closed)."""
        if self.proc is None:
            return None
        for s, grace in ((sig, timeout), (signal.SIGTERM, term_grace), (signal.SIGKILL, kill_grace)):
            if not self.alive():
                break
            self.stop_sent = True
            self.send(s)
            self.wait(grace)
        self.close_log()
        return self.returncode

    def kill(self) -> int | None:
        """SIGKILL, wait, the exit code (-9)."""
        self.send(signal.SIGKILL)
        code = self.wait(30.0)
        if self._log is not None and not self._log.closed:
            self._log.flush()
        return code

    def close(self) -> None:
        """Kill the process if it still runs; close the log."""
        if self.alive():
            self.kill()
        self.close_log()

    def close_log(self) -> None:
        if self._log is not None and not self._log.closed:
            self._log.close()

    # -- the log ---------------------------------------------------------------------------------
    def log(self) -> str:
        if self._log is not None and not self._log.closed:
            self._log.flush()
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def wait_for_log(self, text, timeout: float = START_TIMEOUT_S) -> bool:
        """True once ``text`` is in the log (or ``text(log)`` is true, for a callable);
        False after ``timeout`` s, or when the process has exited without it."""
        found = text if callable(text) else (lambda log: text in log)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if found(self.log()):
                return True
            if not self.alive():
                return found(self.log())
            time.sleep(0.05)
        return False

    def tail(self, n: int = 12) -> list[str]:
        return self.log().splitlines()[-n:]

    def last_errors(self, n: int = 12) -> list[str]:
        """The last log lines, from the first error or traceback among them if any."""
        lines = self.tail(200)
        for i, line in enumerate(lines):
            if "Traceback" in line or "[ERROR]" in line or "error:" in line.lower():
                return lines[i:][-n:]
        return lines[-n:]

    def __repr__(self) -> str:
        return f"ChildProcess({self.name!r}, pid={self.pid}, rc={self.returncode})"
