"""A node of the caller's own that watches a running system and injects messages into it.

:class:`SystemProbe` lives in its own ``rclpy.context.Context`` on the
domain of ``env`` (``ROS_DOMAIN_ID`` is put into ``os.environ`` before
``rclpy.init``, as the team rules ask) and spins an
``EventsExecutor`` in a thread of its own, so the caller can sleep,
kill processes and look at what arrived. It records, with the receive time
(``time.monotonic()``):

- ``states``: ``(recv, stamp, names, position, velocity, effort)`` per JointState, and with
  ``source_times=True`` a seventh element ``sent``: the publisher's DDS source timestamp
  (``time.time()`` seconds), when the state was written however late the probe took it.
  That needs a ``(msg, info)`` callback, which only the ``SingleThreadedExecutor`` runs
  (``ftc_msgs_py.source_lock``), and that executor takes far fewer messages a second;
- ``commands``: ``(recv, data)`` per ``/effort_controller/commands`` message;
- ``diags``: the diagnostics messages (optional), unpacked by :meth:`diagnostics`;
- ``sim_stats`` / ``controller_stats``: the JSON objects of the stats topics.

Subscriptions use the recorder's deep reliable profile, so a slow probe
does not lose messages. :meth:`send_state` and :meth:`send_command` publish
anything, including NaN, wrong lengths and unknown names;
:meth:`reset_sim` and :meth:`start_sim` call ``/arm_sim/reset`` and ``/arm_sim/start``.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time

from ftc_msgs_py import dds, names, qos

__all__ = ["SystemProbe"]


class SystemProbe:
    """See the module doc. Use as a context manager or call :meth:`close`."""

    def __init__(self, env: dict, *, joint_states: bool = True, commands: bool = True,
                 diagnostics: bool = False, stats: bool = True, node_name: str | None = None,
                 source_times: bool = False):
        env = dict(env)
        dds.ensure_local_dds(env)
        dds.adopt(env)
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String
        from std_srvs.srv import Trigger

        self._rclpy = rclpy
        self._JointState = JointState
        self._Float64MultiArray = Float64MultiArray
        self._Trigger = Trigger
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(node_name or f"ftc_probe_{os.getpid()}_{id(self) % 10000}",
                                      context=self.context, start_parameter_services=False)
        self.lock = threading.Lock()
        self.states: list[tuple] = []
        self.commands: list[tuple] = []
        self.diags: list[tuple] = []
        self.sim_stats: list[dict] = []
        self.controller_stats: list[dict] = []
        # publishers only on demand: a command publisher would make the simulator take the
        # probe for a controller and start its run
        self.pub_state = self.pub_command = None
        self.sub_state = self.sub_command = None
        if joint_states:
            on_state = self._on_state_sent if source_times else self._on_state
            self.sub_state = self.node.create_subscription(
                JointState, names.TOPIC_JOINT_STATES, on_state,
                qos.recorder_profile(names.TOPIC_JOINT_STATES))
        if commands:
            self.sub_command = self.node.create_subscription(
                Float64MultiArray, names.TOPIC_COMMANDS, self._on_command,
                qos.recorder_profile(names.TOPIC_COMMANDS))
        if diagnostics:
            self.node.create_subscription(Float64MultiArray, names.TOPIC_DIAGNOSTICS,
                                          self._on_diag, qos.recorder_profile(names.TOPIC_DIAGNOSTICS))
        if stats:
            self.node.create_subscription(String, names.TOPIC_SIM_STATS,
                                          lambda m: self._on_stats(self.sim_stats, m),
                                          qos.recorder_profile(names.TOPIC_SIM_STATS))
            self.node.create_subscription(String, names.TOPIC_CONTROLLER_STATS,
                                          lambda m: self._on_stats(self.controller_stats, m),
                                          qos.recorder_profile(names.TOPIC_CONTROLLER_STATS))
        # the simulator's Trigger clients exist from the start: rmw_fastrtps sends a response
        # only to a client reader the service has matched, waiting 100 ms for it
        # (ros2/rmw_fastrtps#390, #467), and a client made just before its call can lose that
        # race under load ("failed to send response (timeout)" in the server, and the call is
        # never answered: a full suite at load 5, 2026-12-21)
        self._triggers: dict = {
            service: self.node.create_client(Trigger, service)
            for service in (f"/{names.NODE_SIM}/reset", f"/{names.NODE_SIM}/start")}
        # the EventsExecutor: with the SingleThreadedExecutor a probe of states, commands and
        # diagnostics (3 kHz) took 70-130 messages per second per topic at load 3 and fell
        # seconds behind (the stall and kill tests then judged states long after their
        # step); the EventsExecutor kept up with all 3 kHz (a 5 s flood from another process,
        # same load, 2026-12-21)
        executor = SingleThreadedExecutor if source_times else EventsExecutor
        self.executor = executor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="ftc_probe_spin", daemon=True)
        self._thread.start()

    # -- spinning and callbacks (executor thread) ---------------------------------------------

    def _spin(self) -> None:
        # timed slices (shared/dds/README.md: the EventsExecutor's untimed spin burns a core)
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context is going away
                if self._stop.is_set() or not self.context.ok():
                    return
                raise

    def _on_state(self, msg) -> None:
        rec = (time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
               tuple(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
        with self.lock:
            self.states.append(rec)

    def _on_state_sent(self, msg, info) -> None:
        rec = (time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
               tuple(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort),
               info["source_timestamp"] * 1e-9)
        with self.lock:
            self.states.append(rec)

    def _on_command(self, msg) -> None:
        rec = (time.monotonic(), tuple(msg.data))
        with self.lock:
            self.commands.append(rec)

    def _on_diag(self, msg) -> None:
        rec = (time.monotonic(), msg)        # unpacked later (diagnostics()): keep up at 1 kHz
        with self.lock:
            self.diags.append(rec)

    def diagnostics(self, since: float | None = None) -> list[tuple[float, dict]]:
        """``(recv, {label: array})`` of the diagnostics received (after ``since``)."""
        from ftc_msgs_py.layouts import unpack_labelled

        out = []
        for recv, msg in self.snapshot("diags"):
            if since is None or recv >= since:
                out.append((recv, {k: v.copy() for k, v in
                                   unpack_labelled(msg.layout.dim, msg.data).items()}))
        return out

    def _on_stats(self, into: list, msg) -> None:
        try:
            doc = json.loads(msg.data)
        except ValueError:
            doc = {"unparsable": msg.data}
        doc["_recv"] = time.monotonic()
        with self.lock:
            into.append(doc)

    # -- waiting ------------------------------------------------------------------------------

    def snapshot(self, what: str) -> list:
        """A copy of one of the recorded lists (``states``, ``commands``, ...)."""
        with self.lock:
            return list(getattr(self, what))

    def wait_for(self, predicate, timeout: float, what: str = "a condition"):
        """Poll ``predicate(self)`` (under the lock) until true; ``TimeoutError`` naming ``what``."""
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                result = predicate(self)
            if result:
                return result
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
            time.sleep(0.01)

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while self.node.count_publishers(topic) < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no publisher on {topic} after {timeout:g} s")
            time.sleep(0.02)

    def wait_for_subscribers(self, publisher, count: int = 1, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while publisher.get_subscription_count() < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no subscriber on {publisher.topic_name} after {timeout:g} s")
            time.sleep(0.02)

    # -- injecting ----------------------------------------------------------------------------

    def state_publisher(self):
        """The JointState publisher (created on first use)."""
        if self.pub_state is None:
            self.pub_state = self.node.create_publisher(self._JointState, names.TOPIC_JOINT_STATES,
                                                        qos.profile(names.TOPIC_JOINT_STATES))
        return self.pub_state

    def command_publisher(self):
        """The command publisher (created on first use)."""
        if self.pub_command is None:
            self.pub_command = self.node.create_publisher(
                self._Float64MultiArray, names.TOPIC_COMMANDS, qos.profile(names.TOPIC_COMMANDS))
        return self.pub_command

    def send_state(self, t: float, position, velocity, effort=None, *, joints=names.JOINTS,
                   sec: int | None = None, nanosec: int | None = None) -> None:
        """Publish a JointState as given (no checks: bad input is the point)."""
        msg = self._JointState()
        if sec is None:
            sec = int(math.floor(t))
            nanosec = int(round((t - sec) * 1e9))
            if nanosec >= 1_000_000_000:
                sec, nanosec = sec + 1, nanosec - 1_000_000_000
        msg.header.stamp.sec = int(sec)
        msg.header.stamp.nanosec = int(nanosec or 0)
        msg.name = list(joints)
        msg.position = [float(v) for v in position]
        msg.velocity = [float(v) for v in velocity]
        msg.effort = [0.0] * len(msg.position) if effort is None else [float(v) for v in effort]
        self.state_publisher().publish(msg)

    def send_command(self, data) -> None:
        msg = self._Float64MultiArray()
        msg.data = [float(v) for v in data]
        self.command_publisher().publish(msg)

    def trigger(self, service: str, timeout: float = 20.0):
        """Call a ``std_srvs/Trigger`` service; its response (``TimeoutError`` if none)."""
        client = self._triggers.get(service)
        if client is None:
            client = self._triggers[service] = self.node.create_client(self._Trigger, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"no {service} service after {timeout:g} s")
        future = client.call_async(self._Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{service} did not answer")
            time.sleep(0.01)
        return future.result()

    def reset_sim(self, timeout: float = 20.0) -> str:
        """Call ``/arm_sim/reset``; its message."""
        return self.trigger(f"/{names.NODE_SIM}/reset", timeout).message

    def start_sim(self, timeout: float = 20.0) -> str:
        """Call ``/arm_sim/start`` (a simulator started with ``wait_for_start``); its message."""
        r = self.trigger(f"/{names.NODE_SIM}/start", timeout)
        if not r.success:
            raise RuntimeError(f"/{names.NODE_SIM}/start refused: {r.message}")
        return r.message

    # -- closing ------------------------------------------------------------------------------

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
