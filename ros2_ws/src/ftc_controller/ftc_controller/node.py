"""The ``ftc_controller`` node: one law step per ``/joint_states`` message.

A thin adapter (style.md): the law is ``ftc_controller.core.law``, the
per-state logic (engagement, staleness, saturation, counters) is
:class:`ftc_controller.loop.ControlLoop`, the parameters are
:mod:`ftc_controller.schema` on :mod:`ftc_controller.params`. This module
converts messages and publishes.

Topics (``ftc_msgs_py.names``; QoS ``ftc_msgs_py.qos``):

- subscribes ``/joint_states`` (``sensor_msgs/JointState``), matched by
  joint name, any order (``ftc_msgs_py.convert.joint_state_arrays``); taken
  serialised (``raw=True``): the ordinary state (names in the order of
  ``joints``, all finite) is read from the CDR bytes
  (``ftc_msgs_py.cdr.JointStateReader``), anything else is deserialised;
- publishes ``/effort_controller/commands`` (``std_msgs/Float64MultiArray``,
  ``data[i]`` = torque of ``joints[i]``) and ``/ftc_controller/diagnostics``
  (labelled layout ``ftc_msgs_py.layouts.DIAGNOSTICS``, set once on a reused
  message) for each state it steps; diagnostics alone (flag
  ``outside_bounds``) while it waits for a state inside the bounds;
- publishes ``/ftc_controller/stats`` (``std_msgs/String``, JSON of the
  counters) once a second and at exit;
- with ``use_sim_time`` its ROS clock reads sim time: by default
  (``sim_time_source: joint_states``) the stamp of the latest state, set on
  the watch timer and before each parameter request, with no ``/clock``
  subscription; ``sim_time_source: clock`` subscribes ``/clock``
  (serialised, :meth:`ControllerNode._take_over_clock_topic`).

Event-driven: the subscription callback validates, steps and publishes
(no timer, no queue: the lowest latency). A wall-clock timer (10 Hz) only
watches for stale input and sends the stats. ``main`` is
``ftc_runtime.runner.run_node``: ``EventsExecutor`` in the main thread, one
executor call per second (not one per message: measured with
``ftc_tools.bench.spin_cost``); SIGINT/SIGTERM end the loop within about
0.1 s; the final stats are published and acknowledged, then the node shuts
down.

Run: ``ftc_controller [--ros-args --params-file config/ftc_controller.yaml]``.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from ftc_msgs_py import names, qos
from ftc_msgs_py.cdr import Float64ArrayWire, JointStateReader, read_clock
from ftc_msgs_py.convert import JointStateError, joint_state_arrays, stamp_to_sec
from ftc_msgs_py.layouts import DIAGNOSTICS
from ftc_runtime.runner import NodeApp

from .loop import DROPPED, NOT_ENGAGED, STEPPED, ControlLoop
from .settings import Settings, build_settings

__all__ = ["ControllerNode", "main", "classify_drop"]

_STATS_PERIOD = 1.0
_WATCH_PERIOD = 0.1
#: main(): seconds per executor call (measured with ftc_tools.bench.spin_cost; a signal ends
#: the slice within ftc_runtime.runner.STOP_POLL_S)
_SPIN_SLICE = 1.0


def classify_drop(error: JointStateError) -> str:
    """The ``dropped`` counter key of a ``JointStateError`` (from its message)."""
    text = str(error)
    for prefix, reason in (("duplicated", "duplicated_joint"), ("missing", "missing_joint"),
                           ("unknown", "unknown_joint"), ("non-finite", "non_finite")):
        if text.startswith(prefix):
            return reason
    return "wrong_length"


class ControllerNode(NodeApp):
    """The controller node (composition: owns an rclpy ``Node``; see the module doc).

    ``context``, ``cli_args``: as for ``rclpy.node.Node`` (tests run it in
    their own context). Raises ``params.StartupError`` when the start-up
    parameters cannot run the controller.
    """

    def __init__(self, *, context=None, cli_args=None):
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String

        from . import params

        self.node = Node(names.NODE_CONTROLLER, context=context, cli_args=cli_args,
                         start_parameter_services=False)
        self.log = self.node.get_logger()
        # before the declarations turn use_sim_time on: no /clock subscription until the
        # gate knows sim_time_source (_apply_sim_time_source below)
        self.gate = None
        self._ros_time = None
        self._take_over_clock_topic()
        values = params.declare_all(self.node)
        signals = values.pop("__signals__")
        settings = build_settings(values, signals=signals)
        n = settings.n

        # reused, pre-serialised messages: the loop writes into numpy views of their bytes
        # (the diagnostics' labelled layout is encoded once)
        self._cmd = Float64ArrayWire(n)
        self._diag = Float64ArrayWire(DIAGNOSTICS.size, DIAGNOSTICS.to_msg_layout())
        self.loop = ControlLoop(settings, diag_out=self._diag.values, tau_out=self._cmd.values)
        self._last_q = None
        self._last_dq = None
        self._param_changes = 0
        self._last_change = None
        self._throttle: dict = {}

        self.gate = params.ParameterGate(self.node, values, settings, on_accept=self._on_params,
                                         state=self._latest_state, before_set=self._sync_sim_time)
        self._apply_sim_time_source()
        self._param_service = params.AtomicParameterService(self.node, self.gate)

        # publishers keep a deep history so a reliable reader that stalled (a starved
        # recorder) is repaired; the subscription keeps the shallow queue (newest state wins)
        self.pub_cmd = self.node.create_publisher(Float64MultiArray, names.TOPIC_COMMANDS,
                                                  qos.publisher_profile(names.TOPIC_COMMANDS))
        self.pub_diag = self.node.create_publisher(Float64MultiArray, names.TOPIC_DIAGNOSTICS,
                                                   qos.publisher_profile(names.TOPIC_DIAGNOSTICS))
        # the per-step publishes call the rcl publisher directly with the serialised bytes:
        # Publisher.publish adds a type dispatch and a handle context around the same call
        # (3.1 -> 2.2 us per publish in a tight loop); callbacks never outlive the node
        self._send_cmd = self.pub_cmd.handle.publish_raw
        self._send_diag = self.pub_diag.handle.publish_raw
        self.pub_stats = self.node.create_publisher(
            String, names.TOPIC_CONTROLLER_STATS, qos.publisher_profile(names.TOPIC_CONTROLLER_STATS))
        self._stats_msg = String()
        # depth 1: a starved controller answers the newest state, never a backlog
        # raw: the callback gets the CDR bytes and reads the ordinary state from them
        # (ftc_msgs_py.cdr); anything else is deserialised and takes the message path
        self._js_type = JointState
        self._deserialize = deserialize_message
        self._js_reader = JointStateReader(settings.joints)
        self.sub = self.node.create_subscription(JointState, names.TOPIC_JOINT_STATES,
                                                 self._on_joint_state_raw,
                                                 qos.latest_profile(names.TOPIC_JOINT_STATES),
                                                 raw=True)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._ticks = 0
        self._announced_to = 0
        self.timer = self.node.create_timer(_WATCH_PERIOD, self._on_watch, clock=self._wall)
        self.log.info(
            f"ready: law {values['law']}, preset {values['preset']}, joints {list(settings.joints)}, "
            f"{settings.law.rbf.size} RBF neurons, dt {settings.law.dt:g} s, torque_limit "
            f"{settings.torque_limit.tolist()} N m, use_sim_time "
            f"{self.node.get_parameter('use_sim_time').value} (sim time from "
            f"{values['sim_time_source']}); waiting for {names.TOPIC_JOINT_STATES}")

    # -- the control path --------------------------------------------------------------------

    def compute(self, msg, started_ns: int | None = None) -> str:
        """Validate ``msg``, step, fill the reused messages: everything but publishing."""
        if started_ns is None:
            started_ns = time.perf_counter_ns()
        loop = self.loop
        joints = loop.settings.joints
        pos, vel, name = msg.position, msg.velocity, msg.name
        # fast path: the names exactly in the order of ``joints`` (what the simulator and
        # joint_state_broadcaster send), lengths right, every value finite; anything else
        # (another order, missing, extra, duplicated, non-finite) goes through convert
        if (len(name) == len(joints) and len(pos) == len(joints) and len(vel) == len(joints)
                and tuple(name) == joints and all(map(math.isfinite, pos))
                and all(map(math.isfinite, vel))):
            t = stamp_to_sec(msg.header.stamp)
            q, dq = list(pos), list(vel)          # the loop steps on plain floats
            effort = msg.effort          # the applied torque (option applied_torque; the loop checks it)
            effort = list(effort) if len(effort) == len(joints) else None
        else:
            try:
                t, q, dq = joint_state_arrays(msg, joints)
            except JointStateError as exc:
                reason = classify_drop(exc)
                loop.drop(reason)
                self._say(reason, f"dropping a JointState: {exc}", warn=True)
                return DROPPED
            # the names are now known complete and unique: the effort follows them
            effort = ([msg.effort[list(name).index(j)] for j in joints]
                      if len(msg.effort) == len(name) else None)
        status = loop.on_state(t, q, dq, time.monotonic(), started_ns, effort)
        self._last_q, self._last_dq = q, dq
        return status

    def _on_joint_state_raw(self, raw: bytes) -> None:
        """The subscription's callback: the serialised JointState (see ``compute``)."""
        started = time.perf_counter_ns()
        loop = self.loop
        reader, joints = self._js_reader, loop.settings.joints
        if reader.joints is not joints and reader.joints != joints:
            reader = self._js_reader = JointStateReader(joints)
        state = reader.read(raw)
        if state is None:          # not the ordinary message: deserialise, full path
            self._on_joint_state(self._deserialize(raw, self._js_type), started)
            return
        t, pos, vel = state
        q, dq = list(pos), list(vel)    # the loop steps on plain floats (ControlLoop.on_state)
        effort = reader.effort          # the applied torque, or None (option applied_torque)
        status = loop.on_state(t, q, dq, time.monotonic(), started,
                               None if effort is None else list(effort))
        self._last_q, self._last_dq = q, dq
        self._publish(status)

    def _on_joint_state(self, msg, started: int | None = None) -> None:
        """A JointState message: step (``compute``) and publish."""
        if started is None:
            started = time.perf_counter_ns()
        self._publish(self.compute(msg, started))

    def _say_gap(self) -> None:
        """Say the stale episode the loop just counted (:attr:`ControlLoop.gap`), every one.

        Found by the watch, the input has stopped; found at a state, it came
        after a gap (a starved peer or process) and engages afresh. Episodes
        are at least ``stale_timeout`` apart, so this is not throttled.
        """
        (gap, t), self.loop.gap = self.loop.gap, None
        head = (f"{names.TOPIC_JOINT_STATES} stale: nothing for {gap:.3f} s (stale_timeout "
                f"{self.loop.settings.stale_timeout:g} s)")
        if t is None:
            self.log.warning(f"{head}; stopped publishing commands. The next state "
                             "re-initialises the estimates (W_hat, xi, zeta, a_d) before engaging")
        else:
            self.log.warning(f"{head} before the state at t = {t:.4f} s: the estimates (W_hat, "
                             "xi, zeta, a_d) start again from it")

    def _publish(self, status: str) -> None:
        loop = self.loop
        if loop.gap is not None:
            self._say_gap()
        if loop.restart is not None:
            (before, now), loop.restart = loop.restart, None
            self._say("restart", f"{names.TOPIC_JOINT_STATES} went back in time from t = {before:.4f} s "
                      f"to t = {now:.4f} s: the source restarted (e.g. the simulator's ~/reset); "
                      "the estimates (W_hat, xi, zeta, a_d) start again from this state", warn=True)
        if status == STEPPED:
            self._send_cmd(self._cmd.wire())
            self._send_diag(self._diag.wire())
            if loop.violation is not None:
                self._say("violation", f"constraint violation while engaged at t = "
                          f"{loop.last_t:.4f} s: {loop.violation}; still publishing (the mapped "
                          "law pushes back; margins floored and counted)", warn=True)
        elif status == NOT_ENGAGED:
            self._send_diag(self._diag.wire())
            self._say("not_engaged", f"not engaged at t = {loop.last_t:.4f} s: {loop.outside}; "
                      "no command until the state is inside its position and velocity bounds "
                      "(Assumption 1)", warn=True)
        elif loop.last_drop in ("time_backwards", "repeated_stamp"):
            d = loop.counters["dropped"]
            self._say("time", f"dropping a JointState whose stamp does not advance past "
                      f"t = {loop.last_t:.6f} s ({d['time_backwards']} backwards, "
                      f"{d['repeated_stamp']} repeated so far)", warn=True)
        elif loop.last_drop == "nonfinite_torque":
            self._say("nonfinite", "the law gave a non-finite torque: command dropped, "
                      "re-initialising at the next state", warn=True)

    # -- sim time (use_sim_time) -------------------------------------------------------------

    def _take_over_clock_topic(self) -> None:
        """Own rclpy's ``TimeSource`` subscription of ``/clock`` (see :meth:`_apply_sim_time_source`).

        With ``use_sim_time`` rclpy subscribes ``/clock`` (1 kHz from the
        simulator) with a callback that builds the Python ``Clock`` message,
        then a ``Time``, then sets every attached clock: about 12 % of the
        node's per-cycle CPU in ``ftc_tools.bench.callback_cost``, and a second
        wake-up of the node per step. Here the time source's subscribe method
        is replaced on this instance by one that subscribes only when
        ``sim_time_source`` is ``clock``, and then ``raw=True``, reading the
        stamp from the CDR bytes (:meth:`_on_clock_raw`; same topic, QoS and
        effect as rclpy's). Toggling ``use_sim_time`` keeps working through
        rclpy's own setter, which calls it. rclpy internals (7.1.6): if they
        are not there, rclpy's subscription stays (the ``clock`` behaviour).
        """
        ts = getattr(self.node, "_time_source", None)
        if ts is None or not all(hasattr(ts, a) for a in (
                "_clock_sub", "_associated_clocks", "_last_time_set", "_subscribe_to_clock_topic",
                "ros_time_is_active")):
            return
        from rclpy.clock import ClockType
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.time import Time
        from rclpy.time_source import CLOCK_TOPIC
        from rosgraph_msgs.msg import Clock as ClockMsg

        self._ros_time = (Time, ClockType.ROS_TIME, ClockMsg, ts)

        def subscribe_raw():
            if ts._clock_sub is None and self._sim_time_source() == "clock":
                ts._clock_sub = self.node.create_subscription(
                    ClockMsg, CLOCK_TOPIC, self._on_clock_raw,
                    QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)

        ts._subscribe_to_clock_topic = subscribe_raw
        if ts._clock_sub is not None:                   # use_sim_time already: drop rclpy's
            self.node.destroy_subscription(ts._clock_sub)
            ts._clock_sub = None
            subscribe_raw()

    def _sim_time_source(self) -> str | None:
        """``sim_time_source`` as accepted (``None`` while the parameters are being declared)."""
        return None if self.gate is None else self.gate.values["sim_time_source"]

    def _apply_sim_time_source(self) -> None:
        """Subscribe ``/clock`` or not, as ``use_sim_time`` and ``sim_time_source`` say."""
        if self._ros_time is None:
            return
        ts = self._ros_time[3]
        if self._sim_time_source() == "clock":
            if ts.ros_time_is_active:
                ts._subscribe_to_clock_topic()
            return
        if ts._clock_sub is not None:
            self.node.destroy_subscription(ts._clock_sub)
            ts._clock_sub = None
        self._sync_sim_time()

    def _sync_sim_time(self) -> None:
        """``sim_time_source: joint_states``: set the ROS clock to the latest state's stamp.

        Called by the 10 Hz watch timer and by the parameter gate before every
        request (not per step: a ``Time`` and the override cost microseconds
        of the 50 us step budget), so the clock lags the states by at most
        0.1 s between those and a ``ParameterEvent`` (stamped by rclpy from
        this clock) carries the sim time of the last state the node stepped
        on. Set whether or not ``use_sim_time`` is on (without it the clock
        reads the system time and ignores the override), so turning it on
        reads the last state's time at once. Before the first state the
        clock reads 0, rclpy's "not set yet".
        """
        if self._ros_time is None or self._sim_time_source() != "joint_states":
            return
        t = self.loop.last_t
        if t is None:
            return
        self._set_ros_time(0, round(t * 1e9))

    def _on_clock_raw(self, raw: bytes) -> None:
        """``TimeSource.clock_callback`` on the serialised ``rosgraph_msgs/Clock``."""
        stamp = read_clock(raw)
        if stamp is None:                               # another encoding: let rclpy read it
            clock = self._deserialize(raw, self._ros_time[2]).clock
            stamp = clock.sec, clock.nanosec
        sec, nanosec = stamp
        self._set_ros_time(sec, nanosec)

    def _set_ros_time(self, sec: int, nanosec: int) -> None:
        """What rclpy's ``TimeSource.clock_callback`` does with a time: every attached clock reads it."""
        Time, ros_time, _msg_type, ts = self._ros_time
        t = Time(seconds=sec, nanoseconds=nanosec, clock_type=ros_time)
        ts._last_time_set = t
        for clock in ts._associated_clocks:
            clock.set_ros_time_override(t)

    def _latest_state(self):
        q, dq = self._last_q, self._last_dq
        return (self.loop.last_t, None if q is None else np.asarray(q, dtype=float),
                None if dq is None else np.asarray(dq, dtype=float))

    # -- parameters --------------------------------------------------------------------------

    def _on_params(self, settings: Settings, changes: dict, rbf_changed: bool) -> None:
        resets = self.loop.set_settings(settings)       # one reference assignment
        if "sim_time_source" in changes:
            self._apply_sim_time_source()
        self._param_changes += 1
        text = ", ".join(f"{k}: {_short(a)} -> {_short(b)}" for k, (a, b) in sorted(changes.items()))
        self._last_change = {"wall_time": time.time(), "changed": sorted(changes),
                             "rbf_reset": bool(rbf_changed and resets)}
        self.log.info(f"parameters changed ({text}); effective at the next step")
        if rbf_changed:
            self.log.warning(f"RBF layout changed ({settings.law.rbf.size} neurons): the weights "
                             "W_hat are reset to zero at the next step")

    # -- wall-clock watch: staleness and stats -----------------------------------------------

    def _announce_parameters(self) -> None:
        """Publish every parameter as one ``ParameterEvent`` when a new reader appears.

        rclpy announces the declarations once, inside the constructor, before
        DDS has matched any reader of ``/parameter_events``, so a recorder never
        sees them. Re-announcing them (as ``new_parameters``) whenever the
        number of readers grows puts the full initial set in every bag; the
        replay (``ftc_tools.replay``) starts from it.
        """
        pub = getattr(self.node, "_parameter_event_publisher", None)
        if pub is None:
            return
        readers = pub.get_subscription_count()
        if readers <= self._announced_to:
            self._announced_to = min(self._announced_to, readers)
            return
        from rcl_interfaces.msg import ParameterEvent

        event = ParameterEvent()
        event.stamp = self.node.get_clock().now().to_msg()
        event.node = self.node.get_fully_qualified_name()
        event.new_parameters = [p.to_parameter_msg()
                                for p in self.node.get_parameters_by_prefix("").values()]
        pub.publish(event)
        self._announced_to = readers

    def _on_watch(self) -> None:
        self._sync_sim_time()
        self._announce_parameters()
        if self.loop.check_stale(time.monotonic()):
            self._say_gap()
        self._ticks += 1
        if self._ticks % round(_STATS_PERIOD / _WATCH_PERIOD) == 0:
            self.publish_stats()

    def stats(self, *, final: bool = False) -> dict:
        out = {"node": names.NODE_CONTROLLER, "wall_time": round(time.time(), 3)}
        out.update(self.loop.stats())
        v = self.gate.values
        out.update({"law": v["law"], "preset": v["preset"], "param_changes": self._param_changes,
                    "last_param_change": self._last_change, "final": final})
        return out

    def publish_stats(self, *, final: bool = False) -> None:
        self._stats_msg.data = json.dumps(self.stats(final=final), allow_nan=False,
                                          default=_json_default)
        self.pub_stats.publish(self._stats_msg)

    # -- logging -----------------------------------------------------------------------------

    def _say(self, key: str, text: str, *, warn: bool = False, period: float = 1.0) -> None:
        """Log ``text`` at most once per ``period`` seconds per ``key`` (wall clock)."""
        now = time.monotonic()
        last = self._throttle.get(key)
        if last is not None and now - last < period:
            return
        self._throttle[key] = now
        (self.log.warning if warn else self.log.info)(text)

    # -- the end (ftc_runtime.runner.run_node) ----------------------------------------------

    def finish(self) -> None:
        """Log and publish the final stats."""
        final = self.stats(final=True)
        self.log.info("final stats: " + json.dumps(
            {k: final[k] for k in ("received", "stepped", "dropped_total", "not_engaged",
                                   "saturations", "floors", "violations", "stale_events",
                                   "engagements", "step_us")}, default=_json_default))
        self.publish_stats(final=True)

    def reliable_publishers(self) -> dict:
        """What a starved recorder has not received yet lives only in this process."""
        return {names.TOPIC_COMMANDS: self.pub_cmd, names.TOPIC_DIAGNOSTICS: self.pub_diag,
                names.TOPIC_CONTROLLER_STATS: self.pub_stats}

    def destroy(self) -> None:
        self.node.destroy_node()


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _build(context, _stop):
    """``run_node``'s builder: the node, or exit code 2 (said on stderr) for bad parameters."""
    from .params import StartupError

    try:
        return ControllerNode(context=context)
    except StartupError as exc:
        sys.stderr.write(f"[ftc_controller] error: invalid parameters: {exc}\n")
        return 2


def main(args=None) -> int:
    """Console entry ``ftc_controller``: spin until SIGINT/SIGTERM; exit 2 on bad parameters.

    ``ftc_runtime.runner.run_node``: one executor call per ``_SPIN_SLICE`` s
    (not one per message: measured with ``ftc_tools.bench.spin_cost``), the
    start-up objects frozen out of the cyclic collector's generations.
    """
    from ftc_runtime.runner import run_node

    return run_node(names.NODE_CONTROLLER, _build, args=args, slice_s=_SPIN_SLICE, freeze_gc=True)


if __name__ == "__main__":
    sys.exit(main())
