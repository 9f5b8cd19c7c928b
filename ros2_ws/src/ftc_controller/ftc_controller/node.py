"""The ``ftc_controller`` node: one law step per ``/joint_states`` message.

A thin adapter (style.md): the law is ``ftc_controller.core.law``, the
per-state logic (engagement, staleness, saturation, counters) is
:class:`ftc_controller.loop.ControlLoop`, the parameters are
:mod:`ftc_controller.schema` on :mod:`ftc_controller.params`. This module
converts messages and publishes.

Topics (``ftc_msgs_py.names``; QoS ``ftc_msgs_py.qos``): subscribes
``/joint_states`` serialised (``raw=True``: the ordinary state is read from
the CDR, ``ftc_msgs_py.cdr.JointStateReader``; anything else is deserialised
and matched by name), from the one publisher the source lock follows
(``ControlLoop.admit``); publishes ``/effort_controller/commands`` and
``/ftc_controller/diagnostics`` (``ftc_msgs_py.layouts.diagnostics_layout(n)``) per
state it steps (diagnostics alone while not engaged), and
``/ftc_controller/stats`` (JSON of the counters) once a second and at exit.
With ``use_sim_time`` its clock reads sim time from the latest state's stamp
(or ``/clock`` with ``sim_time_source: clock``, :mod:`ftc_controller.sim_time`).
With ``robot_description`` '' and ``robot_description_topic`` set it subscribes to that
topic (``qos.robot_description_profile``) and is unconfigured (no ``/joint_states``
subscription, no command) until a URDF gives the model (:mod:`ftc_controller.description`).

Event-driven: the subscription callback validates, steps and publishes; a
10 Hz wall-clock timer watches for stale input and sends the stats. ``main``
is ``ftc_runtime.runner.run_node`` (``EventsExecutor``, one executor call
per second, measured with ``ftc_tools.bench.spin_cost``).

Run: ``ftc_controller [--ros-args --params-file config/ftc_controller.yaml]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ftc_msgs_py import names, qos
from ftc_msgs_py.cdr import Float64ArrayWire, JointStateReader
from ftc_msgs_py.convert import JointStateError
from ftc_msgs_py.layouts import diagnostics_layout
from ftc_runtime.runner import NodeApp

from .description import DescriptionSource, model_source, topic_of
from .joint_input import state_from_message, take_queued
from .loop import DROPPED, NOT_ENGAGED, STEPPED, ControlLoop
from .param_events import ParameterAnnouncer
from .reports import (Throttle, classify_drop, final_summary, foreign_text, gap_text, params_changed_texts,
                      ready_text, state_reports, stats_document, stats_json, supervisor_reports)
from .settings import Settings, build_settings
from .sim_time import SimTimeSource

__all__ = ["ControllerNode", "main", "classify_drop"]

_STATS_PERIOD = 1.0
_WATCH_PERIOD = 0.1
#: main(): seconds per executor call (measured with ftc_tools.bench.spin_cost; a signal ends
#: the slice within ftc_runtime.runner.STOP_POLL_S)
_SPIN_SLICE = 1.0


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
        # gate knows sim_time_source (sim_time.apply below)
        self.gate = None
        self.loop = None              # ControlLoop once configured
        self.sim_time = SimTimeSource(self.node, self._sim_time_source,
                                      lambda: getattr(self.loop, "last_t", None))
        values = params.declare_all(self.node)
        signals = values.pop("__signals__")
        self.realtime_priority = values["realtime_priority"]   # run_node: executor + DDS threads
        topic = topic_of(values)      # the model from a topic: unconfigured until its URDF
        self.description = None if topic is None else DescriptionSource(
            topic, values, signals, configure=self._configure, warn=self.log.warning)
        settings = None if topic else build_settings(values, signals=signals)
        n = len(values["joints"])

        # reused, pre-serialised messages: the loop writes into numpy views of their bytes
        # (the diagnostics' labelled layout is encoded once)
        self._cmd = Float64ArrayWire(n)
        self._diag = Float64ArrayWire((layout := diagnostics_layout(n)).size, layout.to_msg_layout())
        self._last_q = self._last_dq = None
        self._param_changes, self._last_change = 0, None
        self._say = Throttle(self.log).say    # a text at most once per period per key

        self.gate = params.ParameterGate(self.node, values, settings, on_accept=self._on_params,
                                         state=self._latest_state, before_set=self.sim_time.sync,
                                         waiting=getattr(self.description, "waiting_text", None))
        self.sim_time.apply()
        self._param_service = params.AtomicParameterService(self.node, self.gate)

        # a deep history: a reliable reader that stalled (a starved recorder) is repaired
        self.pub_cmd = self.node.create_publisher(Float64MultiArray, names.TOPIC_COMMANDS,
                                                  qos.publisher_profile(names.TOPIC_COMMANDS))
        self.pub_diag = self.node.create_publisher(Float64MultiArray, names.TOPIC_DIAGNOSTICS,
                                                   qos.publisher_profile(names.TOPIC_DIAGNOSTICS))
        # the rcl publisher with the serialised bytes: Publisher.publish adds a type dispatch
        # and a handle context (3.1 -> 2.2 us per publish); callbacks never outlive the node
        self._send_cmd = self.pub_cmd.handle.publish_raw
        self._send_diag = self.pub_diag.handle.publish_raw
        self.pub_stats = self.node.create_publisher(
            String, names.TOPIC_CONTROLLER_STATS, qos.publisher_profile(names.TOPIC_CONTROLLER_STATS))
        self._stats_msg = String()
        self._js_type = JointState
        self._deserialize = deserialize_message
        self._js_reader = JointStateReader(tuple(values["joints"]))
        self.sub = None               # /joint_states, once configured
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._ticks = 0
        self._announcer = ParameterAnnouncer(self.node)
        self.timer = self.node.create_timer(_WATCH_PERIOD, self._on_watch, clock=self._wall)
        if self.description is None:
            self._configure(settings, model_source(values))
        else:
            self.sub_urdf = self.node.create_subscription(String, topic, self.description.on_message,
                                                          qos.robot_description_profile())
            self._say("unconfigured", self.description.waiting_text(), warn=True)

    def _configure(self, settings: Settings, model_from: str, fixed: dict | None = None) -> None:
        """The loop, the ``/joint_states`` subscription, the ready line (``fixed``: ParameterGate.fixed)."""
        if fixed is not None:
            self.gate.configure(settings, fixed)
        self.loop = ControlLoop(settings, diag_out=self._diag.values, tau_out=self._cmd.values)
        # drained: a starved controller answers the newest state, never a backlog; raw: the
        # callback reads the ordinary state from the CDR bytes (ftc_msgs_py.cdr)
        self.sub = self.node.create_subscription(self._js_type, names.TOPIC_JOINT_STATES, self._on_joint_state_raw,
                                                 qos.drained_profile(names.TOPIC_JOINT_STATES), raw=True)
        self.log.info(ready_text(self.gate.values, settings, self.node.get_parameter("use_sim_time").value,
                                 model_from))

    # -- the control path --------------------------------------------------------------------

    def _on_joint_state_raw(self, raw: bytes) -> None:
        """The subscription's callback: the serialised JointState and each one queued behind it
        (``qos.drained_profile``). The newest ordinary state of the followed source is stepped
        on (as a depth-1 queue would keep it); any other message takes ``_on_joint_state``, in order."""
        started = time.perf_counter_ns()
        loop = self.loop
        reader, joints = self._js_reader, loop.settings.joints
        if reader.joints is not joints and reader.joints != joints:
            reader = self._js_reader = JointStateReader(joints)
        newest = None
        while raw is not None:
            state = reader.read(raw)
            if state is None:          # not the ordinary message: deserialise, full path
                newest = self._step(newest, started)        # None: the newest so far first
                self._on_joint_state(self._deserialize(raw, self._js_type), started)
            elif loop.admit(reader.source, time.monotonic()):
                newest = (state, reader.effort)     # the applied torque, or None (applied_torque)
            else:                      # another publisher: not followed
                self._say("foreign", foreign_text(loop), warn=True)
            raw = take_queued(self.sub)
        self._step(newest, started)

    def _step(self, newest, started: int) -> None:
        """Step on ``newest`` (``((t, q, dq), effort)``; None: nothing) and publish; None."""
        if newest is not None:
            (t, pos, vel), effort = newest
            q, dq = list(pos), list(vel)            # the loop steps on plain floats
            status = self.loop.on_state(t, q, dq, time.monotonic(), started,
                                        None if effort is None else list(effort))
            self._last_q, self._last_dq = q, dq
            self._publish(status)

    def _on_joint_state(self, msg, started: int | None = None) -> None:
        """A JointState message, the full path (by name, checked; ``joint_input``): step, publish."""
        if started is None:
            started = time.perf_counter_ns()
        loop = self.loop
        try:
            t, q, dq, effort = state_from_message(msg, loop.settings.joints)
        except JointStateError as exc:
            reason = classify_drop(exc)
            loop.drop(reason)
            self._say(reason, f"dropping a JointState: {exc}", warn=True)
            return self._publish(DROPPED)
        if not loop.admit(msg.header.frame_id.encode(), time.monotonic()):
            self._say("foreign", foreign_text(loop), warn=True)
            return self._publish(DROPPED)
        self._step(((t, q, dq), effort), started)

    def _publish(self, status: str) -> None:
        loop = self.loop
        if loop.gap is not None:
            self.log.warning(gap_text(loop))
        if loop.transition is not None or loop.replanned is not None:
            for text in supervisor_reports(loop):
                self.log.warning(text)
        if status == STEPPED:
            self._send_cmd(self._cmd.wire())
            self._send_diag(self._diag.wire())
        elif status == NOT_ENGAGED:
            self._send_diag(self._diag.wire())
        for key, text in state_reports(loop, status):
            self._say(key, text, warn=True)

    def _sim_time_source(self) -> str | None:
        """``sim_time_source`` as accepted (``None`` while the parameters are being declared)."""
        return None if self.gate is None else self.gate.values["sim_time_source"]

    def _latest_state(self):
        q, dq = self._last_q, self._last_dq
        return (getattr(self.loop, "last_t", None), None if q is None else np.asarray(q, dtype=float),
                None if dq is None else np.asarray(dq, dtype=float))

    # -- parameters --------------------------------------------------------------------------

    def _on_params(self, settings: Settings, changes: dict, rbf_changed: bool) -> None:
        resets = self.loop.set_settings(settings)       # one reference assignment
        if "sim_time_source" in changes:
            self.sim_time.apply()
        self._param_changes += 1
        self._last_change = {"wall_time": time.time(), "changed": sorted(changes),
                             "rbf_reset": bool(rbf_changed and resets)}
        info, warn = params_changed_texts(settings, changes, rbf_changed)
        self.log.info(info)
        if warn:
            self.log.warning(warn)

    # -- wall-clock watch: staleness and stats -----------------------------------------------

    def _on_watch(self) -> None:
        self.sim_time.sync()
        self._announcer.tick()
        if self.loop is None:         # not configured: say so now and then
            self._say("unconfigured", self.description.waiting_text(), warn=True, period=5.0)
        elif self.loop.check_stale(time.monotonic()):
            self.log.warning(gap_text(self.loop))
        self._ticks += 1
        if self._ticks % round(_STATS_PERIOD / _WATCH_PERIOD) == 0:
            self.publish_stats()

    def stats(self, *, final: bool = False) -> dict:
        return stats_document(self.loop, self.gate.values, self._param_changes, self._last_change,
                              final=final, description=self.description)

    def publish_stats(self, *, final: bool = False) -> None:
        self._stats_msg.data = stats_json(self.stats(final=final))
        self.pub_stats.publish(self._stats_msg)

    # -- the end (ftc_runtime.runner.run_node) ----------------------------------------------

    def finish(self) -> None:
        """Log and publish the final stats."""
        self.log.info(final_summary(self.stats(final=True)))
        self.publish_stats(final=True)

    def reliable_publishers(self) -> dict:
        """What a starved recorder has not received yet lives only in this process."""
        return {names.TOPIC_COMMANDS: self.pub_cmd, names.TOPIC_DIAGNOSTICS: self.pub_diag,
                names.TOPIC_CONTROLLER_STATS: self.pub_stats}

    def destroy(self) -> None:
        self.node.destroy_node()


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

    ``ftc_runtime.runner.run_node``: one executor call per ``_SPIN_SLICE`` s, the start-up
    objects frozen out of the cyclic collector's generations.
    """
    from ftc_runtime.runner import run_node

    return run_node(names.NODE_CONTROLLER, _build, args=args, slice_s=_SPIN_SLICE, freeze_gc=True)


if __name__ == "__main__":
    sys.exit(main())
