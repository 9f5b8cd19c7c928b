"""The nodes of the system as real child processes, and their CPU and memory.

:func:`simulator`, :func:`controller` and :func:`recorder` start
``python -m arm_sim.node`` / ``ftc_controller.node`` / ``ftc_tools.recorder``
with ``--ros-args -p name:=value ...`` in the given environment (a ROS
domain of the caller's, DDS on loopback: :func:`system_env`), output to a
log file each. :class:`NodeProcess` stops them by signal (escalating to
SIGKILL), kills them outright for the fault tests, and finds lines in their
logs. :class:`ProcessMeter` samples a process's CPU time and resident
memory (psutil) so that a CPU share over a window and a memory curve can be
computed after the fact.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["NodeProcess", "ProcessMeter", "system_env", "release_env", "ros_args", "param_text",
           "simulator", "controller", "recorder", "log_records"]

#: start-up of a node (python, rclpy, numpy, pybullet imports) on a loaded 2-core machine
START_TIMEOUT_S = 60.0

_LOG_LINE = re.compile(r"^\[(?P<level>[A-Z]+)\] \[(?P<stamp>\d+\.\d+)\] \[(?P<logger>[^\]]+)\]: "
                       r"(?P<text>.*)$")


def param_text(value) -> str:
    """``value`` as the YAML text of ``-p name:=value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(json.dumps(v) if isinstance(v, str) else param_text(v)
                               for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def ros_args(params: dict | None = None, params_file=None) -> list[str]:
    """``--ros-args [--params-file F] -p name:=value ...``."""
    out = ["--ros-args"]
    if params_file is not None:
        out += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        out += ["-p", f"{name}:={param_text(value)}"]
    return out


def system_env(base: dict | None = None) -> dict:
    """A copy of ``base`` (default ``os.environ``) with a ROS domain claimed for this process.

    The claim (``ftc_msgs_py.dds``) is held until :func:`release_env` or the
    process exits; DDS stays on loopback.
    """
    from ftc_msgs_py.dds import claim_free_domain

    env = dict(os.environ if base is None else base)
    env.pop("ROS_DOMAIN_ID", None)
    claim_free_domain(env, respect_user=False)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def release_env(env: dict) -> None:
    """Give back the domain :func:`system_env` claimed."""
    from ftc_msgs_py.dds import release_domain

    if env.get("ROS_DOMAIN_ID", "").strip():
        release_domain(int(env["ROS_DOMAIN_ID"]))


def log_records(text: str, contains: str = "") -> list[tuple[float, str, str]]:
    """``(wall stamp, level, text)`` of the ROS log lines of ``text`` that contain ``contains``."""
    out = []
    for line in text.splitlines():
        m = _LOG_LINE.match(line.strip())
        if m and contains in m.group("text"):
            out.append((float(m.group("stamp")), m.group("level"), m.group("text")))
    return out


class NodeProcess:
    """One node in a child process, its output in ``log_path`` (started at once)."""

    def __init__(self, name: str, argv: list[str], log_path: Path, env: dict):
        self.name = name
        self.argv = list(argv)
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "w", encoding="utf-8")
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(self.argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self):
        return self.proc.poll()

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def wait_for_log(self, text: str, timeout: float = START_TIMEOUT_S) -> bool:
        """True once ``text`` is in the log; False after ``timeout`` or if the process exited."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.log():
                return True
            if not self.alive():
                return text in self.log()
            time.sleep(0.05)
        return False

    def send(self, sig) -> None:
        if self.alive():
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def kill(self) -> int:
        """SIGKILL, wait, return the exit code (-9)."""
        self.send(signal.SIGKILL)
        code = self.proc.wait(timeout=30)
        self._log.flush()
        return code

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0) -> int:
        """``sig``, then SIGTERM, then SIGKILL, until the process has exited; its exit code."""
        for s, wait in ((sig, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 10.0)):
            if not self.alive():
                break
            self.send(s)
            self.wait(wait)
        code = self.proc.wait(timeout=10)
        self.close()
        return code

    def close(self) -> None:
        if self.alive():
            self.kill()
        if not self._log.closed:
            self._log.close()

    def __repr__(self) -> str:
        return f"NodeProcess({self.name!r}, pid={self.pid}, rc={self.returncode})"


def simulator(env: dict, log_dir, *, log_name: str = "arm_sim.log", **params) -> NodeProcess:
    """``python -m arm_sim.node --ros-args -p ...`` (parameters of ``arm_sim.params``)."""
    return NodeProcess("arm_sim", [sys.executable, "-m", "arm_sim.node", *ros_args(params)],
                       Path(log_dir) / log_name, env)


def controller(env: dict, log_dir, *, log_name: str = "ftc_controller.log", params_file=None,
               joint_state_depth: int | None = None, **params) -> NodeProcess:
    """``python -m ftc_controller.node --ros-args -p ...`` (the controller's schema).

    ``joint_state_depth`` (an experiment, :mod:`.queue_depth`): run the same node with its
    ``/joint_states`` subscription keeping that many messages instead of
    ``ftc_msgs_py.qos``'s depth, set in the child process before the node is built.
    """
    if joint_state_depth is None:
        head = [sys.executable, "-m", "ftc_controller.node"]
    else:
        code = depth_patch(joint_state_depth) + "from ftc_controller.node import main; sys.exit(main())\n"
        head = [sys.executable, "-c", code]
    return NodeProcess("ftc_controller", [*head, *ros_args(params, params_file)],
                       Path(log_dir) / log_name, env)


def depth_patch(depth: int) -> str:
    """Python source that makes ``ftc_msgs_py.qos.latest_profile`` keep ``depth`` messages
    for ``/joint_states`` (the controller's subscription), run before the node is built."""
    return ("import sys\n"
            "import ftc_msgs_py.qos as q\n"
            "_latest = q.latest_profile\n"
            "def _deep(topic):\n"
            "    p = _latest(topic)\n"
            f"    if topic == {names_joint_states()!r}:\n"
            f"        p.depth = {int(depth)}\n"
            "    return p\n"
            "q.latest_profile = _deep\n")


def names_joint_states() -> str:
    from ftc_msgs_py import names

    return names.TOPIC_JOINT_STATES


def recorder(env: dict, log_dir, bag, *, log_name: str = "recorder.log", **params) -> NodeProcess:
    """``python -m ftc_tools.recorder --bag BAG --ros-args -p ...``."""
    argv = [sys.executable, "-m", "ftc_tools.recorder", "--bag", str(bag)]
    if params:
        argv += ros_args(params)
    return NodeProcess("recorder", argv, Path(log_dir) / log_name, env)


class ProcessMeter:
    """Samples of one process's CPU time and resident memory (psutil).

    :meth:`sample` appends ``(monotonic, cpu seconds, rss bytes)``; after the
    process has exited it keeps the last sample. :meth:`cpu_pct` is the CPU
    share over the samples taken in a window (100 = one core).
    """

    def __init__(self, pid: int):
        import psutil

        self._p = psutil.Process(pid)
        self.samples: list[tuple[float, float, int]] = []

    def sample(self) -> tuple[float, float, int] | None:
        try:
            with self._p.oneshot():
                t = self._p.cpu_times()
                rss = self._p.memory_info().rss
        except Exception:  # noqa: BLE001 - the process has exited (or is a zombie)
            return None
        s = (time.monotonic(), t.user + t.system, int(rss))
        self.samples.append(s)
        return s

    def cpu_pct(self, since: float | None = None, until: float | None = None) -> float | None:
        """CPU share [%] between the first and last sample inside ``[since, until]``."""
        inside = [s for s in self.samples
                  if (since is None or s[0] >= since) and (until is None or s[0] <= until)]
        if len(inside) < 2 or inside[-1][0] <= inside[0][0]:
            return None
        a, b = inside[0], inside[-1]
        return 100.0 * (b[1] - a[1]) / (b[0] - a[0])

    def rss_mb(self) -> float | None:
        return self.samples[-1][2] / 2**20 if self.samples else None
