"""Fixtures for the node tests: the simulator in a real process, a peer node in this one.

``sim_process(**params)`` starts ``python -m arm_sim.node --ros-args -p ...`` with the
``ros_env`` environment (a ROS domain of the test's own, DDS on loopback) and a
``stats_file`` in ``tmp_path``. ``peer`` is a node in this process, in its own
``rclpy.context.Context`` on the same domain: it records every JointState, /clock
and stats message, publishes commands and calls ``/arm_sim/reset``; given an
``answer`` function it answers each JointState in its callback (a scripted
controller for lockstep runs). ``call("reset" | "start")`` calls the services.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest

from ftc_runtime.child import ChildProcess, node_command

_NODE_START_TIMEOUT_S = 30.0  # python + rclpy + pybullet import; generous on a loaded machine


class SimProcess(ChildProcess):
    """A running ``arm_sim`` node (``ftc_runtime.child``); ``stop()`` signals it and returns
    the exit code."""

    def __init__(self, env, tmp_path, params: dict):
        self.stats_path = tmp_path / f"sim_stats_{time.monotonic_ns()}.json"
        params = dict(params)
        params.setdefault("stats_file", str(self.stats_path))
        super().__init__("arm_sim", node_command("arm_sim.node", params=params),
                         tmp_path / f"sim_log_{time.monotonic_ns()}.txt")
        self.start(env)

    def wait(self, timeout: float) -> int:
        """The exit code (``subprocess.TimeoutExpired`` after ``timeout``)."""
        return self.proc.wait(timeout=timeout)

    def stop(self, sig=signal.SIGINT, timeout: float = 15.0) -> int:
        self.send(sig)
        return self.wait(timeout)

    def stats(self) -> dict:
        return json.loads(self.stats_path.read_text())


class Peer:
    """A test node (own context, same domain): records states, publishes commands."""

    def __init__(self, env, answer=None):
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String
        from std_srvs.srv import Trigger

        from ftc_msgs_py import names, qos

        os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("arm_sim_test_peer", context=self.ctx)
        self.answer = answer
        self.lock = threading.Lock()
        self.states: list[tuple] = []   # (wall, t, position, velocity, effort)
        self.clock: list[float] = []
        self.stats: list[dict] = []
        self._Float64MultiArray = Float64MultiArray
        self.pub = self.node.create_publisher(Float64MultiArray, names.TOPIC_COMMANDS,
                                              qos.profile(names.TOPIC_COMMANDS))
        # it records every state, as the recorder does: a deep queue (the simulator's reliable
        # history repairs what a starved peer misses); with profile()'s 10 a peer starved for
        # more than 10 ms lost state 0 after a reset (test_reset_service_..., 1 of 3 full runs
        # under a busy loop)
        self.sub = self.node.create_subscription(JointState, names.TOPIC_JOINT_STATES,
                                                 self._on_state,
                                                 qos.recorder_profile(names.TOPIC_JOINT_STATES))
        self.node.create_subscription(Clock, names.TOPIC_CLOCK, self._on_clock,
                                      qos.profile(names.TOPIC_CLOCK))
        self.node.create_subscription(String, names.TOPIC_SIM_STATS, self._on_stats,
                                      qos.profile(names.TOPIC_SIM_STATS))
        self._clients = {name: self.node.create_client(Trigger, f"/{names.NODE_SIM}/{name}")
                         for name in ("reset", "start")}
        self._Trigger = Trigger
        # the EventsExecutor keeps up at 1 kHz on a loaded machine; the SingleThreadedExecutor
        # took about 100 states a second at load 5 and the realtime test found its peer at
        # t = 1.4 s when the 3 s run had ended (studies/bench/probe.py measured the same)
        self.executor = EventsExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException

        try:
            while self.ctx.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):  # noqa: BLE001 - context gone
            pass

    def _on_state(self, msg):
        from ftc_msgs_py.convert import stamp_to_sec

        rec = (time.monotonic(), stamp_to_sec(msg.header.stamp), tuple(msg.position),
               tuple(msg.velocity), tuple(msg.effort))
        with self.lock:
            self.states.append(rec)
        if self.answer is not None:
            for data in self.answer(rec):
                self.publish(data)

    def _on_clock(self, msg):
        from ftc_msgs_py.convert import stamp_to_sec

        with self.lock:
            self.clock.append(stamp_to_sec(msg.clock))

    def _on_stats(self, msg):
        with self.lock:
            self.stats.append(json.loads(msg.data))

    def publish(self, data) -> None:
        msg = self._Float64MultiArray()
        msg.data = [float(x) for x in data]
        self.pub.publish(msg)

    def wait_for_sim(self, timeout: float = _NODE_START_TIMEOUT_S) -> None:
        """Until the simulator's JointState publisher and command subscriber matched ours."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.sub.get_publisher_count() > 0 and self.pub.get_subscription_count() > 0:
                return
            time.sleep(0.02)
        raise TimeoutError("the simulator did not appear on the ROS graph")

    def wait_for(self, predicate, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                result = predicate(self)
            if result:
                return result
            time.sleep(0.01)
        raise TimeoutError(f"timed out waiting for {what}")

    def reset(self, timeout: float = 10.0):
        return self.call("reset", timeout)

    def call(self, service: str, timeout: float = 10.0):
        """Call ``/arm_sim/<service>`` (std_srvs/Trigger) and return the response."""
        client = self._clients[service]
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"no /arm_sim/{service} service")
        future = client.call_async(self._Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        return future.result()

    def close(self) -> None:
        import rclpy

        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=5)
        self.node.destroy_node()


@pytest.fixture
def sim_process(ros_env, tmp_path):
    started = []

    def start(**params) -> SimProcess:
        p = SimProcess(ros_env, tmp_path, params)
        started.append(p)
        return p

    yield start
    for p in started:
        p.close()


@pytest.fixture
def peer_factory(ros_env):
    peers = []

    def make(answer=None) -> Peer:
        p = Peer(ros_env, answer)
        peers.append(p)
        return p

    yield make
    for p in peers:
        p.close()
