"""Test harness: the controller in a real process, and a probe node that talks to it.

Used by this package's tests (and usable by the launcher's): no mocks, real
DDS on loopback in a domain of the caller's (the ``ros_env`` fixture).

- :class:`ControllerProcess` starts ``python -m ftc_controller.node`` with
  ``--ros-args`` parameters (``ftc_runtime.child``), stops it with a signal,
  returns its output;
- :class:`Probe` is an rclpy node in its own ``Context`` that publishes
  JointStates and records commands, diagnostics and stats.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time

import numpy as np

from ftc_msgs_py import names, qos
from ftc_msgs_py.convert import fill_joint_state, make_joint_state, sec_to_stamp
from ftc_msgs_py.layouts import unpack_labelled
from ftc_runtime.child import ChildProcess, node_command, ros_args

__all__ = ["ControllerProcess", "Probe", "ros_args"]


class ControllerProcess(ChildProcess):
    """``python -m ftc_controller.node`` in a child process (``ftc_runtime.child``), output
    in ``log_path`` (a temporary file when not given); :meth:`stop` and :meth:`wait` give
    ``(exit code, output)``."""

    def __init__(self, env: dict, *, params: dict | None = None, params_file=None,
                 log_path=None):
        env = dict(env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        if log_path is None:
            fd, log_path = tempfile.mkstemp(prefix="ftc_controller_", suffix=".log")
            os.close(fd)
        super().__init__(names.NODE_CONTROLLER,
                         node_command("ftc_controller.node", params=params, params_file=params_file),
                         log_path)
        self.args = self.cmd
        self.start(env)

    def stop(self, sig=signal.SIGTERM, timeout: float = 15.0) -> tuple[int, str]:
        """Send ``sig``, wait, return ``(exit code, output)`` (SIGTERM, SIGKILL after ``timeout``)."""
        code = super().stop(sig, timeout)
        return code, self.output()

    def wait(self, timeout: float = 20.0) -> tuple[int, str]:
        """Wait for the exit (``subprocess.TimeoutExpired`` after ``timeout``): ``(code, output)``."""
        code = self.proc.wait(timeout=timeout)
        return code, self.output()

    def output(self) -> str:
        return self.log()


class Probe:
    """A node of the test's own: publishes JointStates, records what the controller sends.

    Sets ``ROS_DOMAIN_ID`` (and loopback discovery) in ``os.environ`` from
    ``env`` before ``rclpy.init`` of its own context, as the team rules ask.
    """

    def __init__(self, env: dict, joints=names.JOINTS):
        os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                              "LOCALHOST")
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"ftc_probe_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joints = tuple(joints)
        self.pub = self.node.create_publisher(JointState, names.TOPIC_JOINT_STATES,
                                              qos.profile(names.TOPIC_JOINT_STATES))
        self.commands: list[tuple[float, list]] = []   # (wall time, data)
        self.diags: list[dict] = []
        self.stats: list[dict] = []
        self.node.create_subscription(Float64MultiArray, names.TOPIC_COMMANDS, self._on_cmd,
                                      qos.profile(names.TOPIC_COMMANDS))
        self.node.create_subscription(Float64MultiArray, names.TOPIC_DIAGNOSTICS, self._on_diag,
                                      qos.profile(names.TOPIC_DIAGNOSTICS))
        self.node.create_subscription(String, names.TOPIC_CONTROLLER_STATS, self._on_stats,
                                      qos.profile(names.TOPIC_CONTROLLER_STATS))
        self._msg_type = JointState

    def _on_cmd(self, msg):
        self.commands.append((time.monotonic(), list(msg.data)))

    def _on_diag(self, msg):
        self.diags.append({k: v.copy() for k, v in unpack_labelled(msg.layout.dim, msg.data).items()})

    def _on_stats(self, msg):
        self.stats.append(json.loads(msg.data))

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self._rclpy.shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- spinning ----------------------------------------------------------------------------

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(end - time.monotonic(), 0.001)))

    def wait_for(self, predicate, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    def wait_for_controller(self, timeout: float = 30.0) -> bool:
        """Until the controller's subscription and all three publishers have matched."""
        def matched():
            return (self.pub.get_subscription_count() > 0
                    and self.node.count_publishers(names.TOPIC_COMMANDS) > 0
                    and self.node.count_publishers(names.TOPIC_DIAGNOSTICS) > 0
                    and self.node.count_publishers(names.TOPIC_CONTROLLER_STATS) > 0)
        ok = self.wait_for(matched, timeout)
        self.spin_for(0.3)  # let the reverse direction match too
        return ok

    # -- sending -----------------------------------------------------------------------------

    def state_msg(self, t: float, q, dq, *, names_=None, effort=None, frame_id: str = ""):
        """A JointState; ``frame_id`` is its source id (``ftc_msgs_py.source_lock``)."""
        msg = make_joint_state(self.joints if names_ is None else names_)
        msg.header.frame_id = frame_id
        n = len(msg.name)
        fill_joint_state(msg, 0.0, [0.0] * n, [0.0] * n, [0.0] * n)
        sec_to_stamp(t, msg.header.stamp)
        msg.position = [float(v) for v in q]
        msg.velocity = [float(v) for v in dq]
        msg.effort = [0.0] * len(msg.position) if effort is None else [float(v) for v in effort]
        return msg

    def send(self, t: float, q, dq, **kw) -> None:
        self.pub.publish(self.state_msg(t, q, dq, **kw))

    def send_and_wait(self, t: float, q, dq, *, timeout: float = 5.0, **kw) -> bool:
        """Publish one state; True when a diagnostics message answers it (by its ``t``)."""
        self.send(t, q, dq, **kw)
        return self.wait_for(lambda: any(abs(float(d["t"][0]) - t) < 1e-9 for d in self.diags[-5:]),
                             timeout)

    def latest_stats(self, timeout: float = 5.0) -> dict:
        """The next stats message after now."""
        count = len(self.stats)
        self.wait_for(lambda: len(self.stats) > count, timeout)
        return self.stats[-1] if self.stats else {}

    def diag_at(self, t: float) -> dict | None:
        for d in reversed(self.diags):
            if abs(float(d["t"][0]) - t) < 1e-9:
                return d
        return None


def paper_state(t: float = 0.0):
    """The paper's initial state ``q(0) = [0.2, 0.1]``, ``q'(0) = [0.4, 0.5]`` as arrays."""
    return np.array([0.2, 0.1]), np.array([0.4, 0.5])
