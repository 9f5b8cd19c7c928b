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

import os
import re
import sys
import time
from pathlib import Path

# START_TIMEOUT_S, param_text and ros_args are this module's API (the studies use them)
from ftc_runtime.child import START_TIMEOUT_S, ChildProcess, param_text, ros_args  # noqa: F401

__all__ = ["NodeProcess", "ProcessMeter", "system_env", "release_env", "ros_args", "param_text",
           "simulator", "controller", "recorder", "log_records"]


_LOG_LINE = re.compile(r"^\[(?P<level>[A-Z]+)\] \[(?P<stamp>\d+\.\d+)\] \[(?P<logger>[^\]]+)\]: "
                       r"(?P<text>.*)$")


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


class NodeProcess(ChildProcess):
    """One node in a child process (``ftc_runtime.child``), its output in ``log_path``, started
    at once."""

    def __init__(self, name: str, argv: list[str], log_path: Path, env: dict):
        super().__init__(name, argv, log_path)
        self.argv = self.cmd
        self.start(env)


def simulator(env: dict, log_dir, *, log_name: str = "arm_sim.log", params_file=None,
              **params) -> NodeProcess:
    """``python -m arm_sim.node --ros-args [--params-file F] -p ...`` (parameters of ``arm_sim.params``)."""
    return NodeProcess("arm_sim", [sys.executable, "-m", "arm_sim.node", *ros_args(params, params_file)],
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
