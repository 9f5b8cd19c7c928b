"""The ``arm_sim`` node: a pybullet two-link arm standing in for a ros2_control robot.

Topics (names from :mod:`ftc_msgs_py.names`, QoS from :mod:`ftc_msgs_py.qos`):

- publishes ``/joint_states`` (``sensor_msgs/JointState``, like
  joint_state_broadcaster: ``name`` from the ``joints`` parameter, ``position``,
  ``velocity``, ``effort``; stamp = sim time ``k dt``) and ``/clock`` (the same
  sim time) after every step: the JointState first, since that is what the
  controller waits for. Both go out as CDR bytes refilled in place
  (:mod:`ftc_msgs_py.cdr`), which spares rclpy's per-call message conversion;
- subscribes ``/effort_controller/commands`` (``std_msgs/Float64MultiArray``, as
  effort_controllers/JointGroupEffortController: ``data[i]`` is the torque of
  ``joints[i]``). A command with a non-finite value or the wrong length is
  dropped (throttled warning, counted); a valid one is clipped to
  ``torque_limit`` (counted) and held until the next;
- publishes its run statistics as JSON (``std_msgs/String``, keys in
  :mod:`arm_sim.stats`) on ``/arm_sim/stats`` once a second and at shutdown;
- serves ``~/reset`` (``std_srvs/Trigger``: back to ``initial.q``, ``initial.dq``, sim time
  0, counters zeroed, the clock started as at a run's start) and ``~/start`` (``std_srvs/Trigger``: start the run now, the
  launcher's start signal, see ``wait_for_start``; a second call answers ``success: false``).

Stepping, the held command and the two clocks (``clock``: ``realtime``,
``lockstep``) are :mod:`arm_sim.stepping`. **The reported ``effort`` of state
``k+1`` is ``tau_k``, the torque the controller commanded as applied (after
saturation or timeout), without ``d(t)``**: ros2_control reports the
commanded effort, and the disturbance is unknown to a real robot's interfaces.

Starting a run (state 0, sim time 0) without losing it: the start condition,
the matches state 0 waits for and the first answer are :mod:`arm_sim.start_rule`.

A run of ``duration`` > 0 sim seconds ends by itself; SIGINT and SIGTERM end it
too. Either way the final statistics are published, logged and written to
``stats_file``; then (``ftc_runtime.runner.run_node``) the node waits, bounded,
until every reliable reader has acknowledged every state, ``/clock`` tick and
those statistics, and exits 0 (2 for bad parameters).
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time

import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from ftc_msgs_py import convert, names, qos
from ftc_msgs_py.cdr import ClockWire, JointStateWire
from ftc_msgs_py.source_lock import source_id
from ftc_runtime.parameters import declare_specs
from ftc_runtime.runner import NodeApp

from .params import PARAMETERS, ConfigError, SimConfig, load_config
from .robot_sim import make_sim
from .start_rule import peers_ready
from .stats import write_stats_file
from .stepping import Stepper, disturbance_functions

__all__ = ["ArmSimNode", "main"]

_STATS_PERIOD_S = 1.0
_SWITCH_INTERVAL_S = 2e-4
_SPIN_SLICE_S = 0.05      # executor slice: how soon a signal or the end of a run is seen
_WARN_THROTTLE_S = 1.0


class ArmSimNode(Node, NodeApp):
    """The simulator node: :meth:`start`, then :meth:`tick` between executor slices."""

    def __init__(self, **kwargs):
        super().__init__(names.NODE_SIM, **kwargs)
        self.cfg: SimConfig = load_config(declare_specs(self, PARAMETERS, read_only=True,
                                                      dynamic_typing=True))
        try:
            self.sim, self.cfg = make_sim(self.cfg)           # two-link Sim, or any URDF (issue 17)
        except (RuntimeError, ValueError) as exc:
            raise ConfigError(getattr(exc, "errors", [str(exc)])) from exc
        cfg = self.cfg
        self.realtime_priority = cfg.realtime_priority if cfg.realtime_dds else 0  # executor, DDS
        try:
            d_fns = disturbance_functions(cfg.disturbance, cfg.n)
        except ValueError as exc:  # SignalError names the key, the item and the position
            self.sim.close()
            raise ConfigError([str(exc)]) from exc
        self._started = self._start_requested = False
        self._wait_t0 = time.monotonic()
        self._stop: threading.Event | None = None
        self.sim.reset(cfg.q0, cfg.dq0)
        self.run = Stepper(cfg, self.sim, self._publish_state, self.get_logger(), d_fns)
        self._js_wire = JointStateWire(cfg.joints, source_id(self.get_name()))   # frame_id: source lock
        self._clock_wire = ClockWire()
        # deep publisher history: a reliable reader that stalled (a starved recorder) is
        # repaired from it instead of losing states (ftc_msgs_py.qos.publisher_profile)
        self._pub_js = self.create_publisher(JointState, names.TOPIC_JOINT_STATES,
                                             qos.publisher_profile(names.TOPIC_JOINT_STATES))
        self._pub_clock = self.create_publisher(Clock, names.TOPIC_CLOCK,
                                                qos.publisher_profile(names.TOPIC_CLOCK))
        self._pub_stats = self.create_publisher(String, names.TOPIC_SIM_STATS,
                                                qos.publisher_profile(names.TOPIC_SIM_STATS))
        self._pub_urdf = self.create_publisher(String, names.TOPIC_ROBOT_DESCRIPTION,
                                               qos.robot_description_profile())
        self._pub_urdf.publish(String(data=self.sim.urdf))   # transient local: late joiners too
        self._sub_cmd = self.create_subscription(Float64MultiArray, names.TOPIC_COMMANDS,
                                                 self._on_command,
                                                 qos.profile(names.TOPIC_COMMANDS))
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_timer(_STATS_PERIOD_S, self.publish_stats)
        if self.run.lockstep and cfg.lockstep_timeout > 0:
            self.create_timer(min(max(cfg.lockstep_timeout / 5.0, 1e-3), 0.1), self.run.watchdog)
        self.get_logger().info(
            f"{cfg.clock} clock at {cfg.rate_hz:g} Hz, joints {list(cfg.joints)}, "
            f"robot {cfg.robot_file or cfg.model.as_dict()}, torque_limit {list(cfg.torque_limit)}, "
            f"disturbance {list(cfg.disturbance)}, command_timeout {cfg.command_timeout:g} s")

    @property
    def stats(self):
        """The run statistics (:class:`arm_sim.stats.RunStats`)."""
        return self.run.stats

    def _publish_state(self, t: float, q, dq, effort) -> None:
        # the JointState first: it is what the controller waits for; /clock right after
        self._pub_js.publish(self._js_wire.fill(t, q, dq, effort))
        self._pub_clock.publish(self._clock_wire.fill(t))

    # -- starting the run (arm_sim.start_rule) ----------------------------------------------------

    def start(self, stop: threading.Event) -> None:
        """Arm the run: wait for the controller (see :meth:`tick`), then step until ``stop``."""
        self._stop = stop
        self._wait_t0 = time.monotonic()
        limit = self.cfg.wait_for_controller
        if self.cfg.wait_for_start:
            self.get_logger().info(f"waiting for a call of /{names.NODE_SIM}/start")
        else:
            self._start_requested = True
            if limit > 0:
                self.get_logger().info(
                    f"waiting up to {limit:g} s for a controller on {names.TOPIC_COMMANDS} and "
                    f"{names.TOPIC_JOINT_STATES}, every reader and writer matched")
        self.tick()

    def peers_matched(self) -> tuple[bool, str]:
        """Whether state 0 may go out, and a text of the counts (``start_rule.peers_ready``
        on this node's graph and matches)."""
        js = self.get_subscriptions_info_by_topic(names.TOPIC_JOINT_STATES)
        writers = self.get_publishers_info_by_topic(names.TOPIC_COMMANDS)
        return peers_ready([(i.node_namespace, i.node_name) for i in js],
                           [(i.node_namespace, i.node_name) for i in writers],
                           self.count_subscribers(names.TOPIC_CLOCK),
                           self._pub_js.get_subscription_count(),
                           self._pub_clock.get_subscription_count(),
                           self._sub_cmd.get_publisher_count(), self.cfg.wait_for_readers)

    def tick(self) -> None:
        """Called from the executor thread between spins: start the run once the peers matched."""
        if (self.run.running or self._started or not self._start_requested or self._stop is None
                or self._stop.is_set()):
            return
        limit = self.cfg.wait_for_controller
        handshake = False
        if limit > 0:
            ok, text = self.peers_matched()
            waited = time.monotonic() - self._wait_t0
            if ok:
                self.get_logger().info(f"controller found after {waited:.2f} s: {text}")
                handshake = True
            elif waited <= limit:
                return
            else:
                self.get_logger().warning(f"no controller after {limit:g} s ({text}): "
                                          "starting anyway")
        self._started = True
        self.run.start(self._stop, handshake)

    # -- callbacks (executor thread) --------------------------------------------------------------

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        n = self.cfg.n
        data = msg.data
        # the same checks as convert.command_array, in plain Python for two joints (numpy
        # costs more than the check here); the bad path asks command_array for its message
        if len(data) != n or not all(math.isfinite(x) for x in data):
            try:
                convert.command_array(msg, n)
                reason = "invalid command"
            except ValueError as exc:
                reason = str(exc)
            self.run.count_dropped(len(data) != n)
            self.get_logger().warning(f"dropping command on {names.TOPIC_COMMANDS}: {reason}",
                                      throttle_duration_sec=_WARN_THROTTLE_S)
            return
        self.run.on_command(data, now)

    def _on_start(self, request, response):
        if self._started or self._start_requested:
            response.success = False
            response.message = "the run has already started"
        elif self._stop is None or self._stop.is_set():
            response.success = False
            response.message = "the node is not ready (starting up or shutting down)"
        else:
            self._start_requested = True
            self._wait_t0 = time.monotonic()
            self.tick()
            response.success = True
            if self._started:
                response.message = f"run started ({self.cfg.clock} clock, sim time 0)"
            else:
                response.message = (
                    f"run starts ({self.cfg.clock} clock, sim time 0) once every reader and "
                    f"writer has matched (at most {self.cfg.wait_for_controller:g} s): "
                    + self.peers_matched()[1])
                self.get_logger().info(response.message)
        return response

    def _on_reset(self, request, response):
        self.run.reset()
        response.success = True
        response.message = (f"reset to initial.q {list(self.cfg.q0)}, initial.dq "
                            f"{list(self.cfg.dq0)}, sim time 0")
        self.get_logger().info(response.message)
        return response

    # -- statistics and the end (ftc_runtime.runner.run_node) -------------------------------------

    def stats_dict(self, final: bool = False) -> dict:
        return self.run.stats_dict(final)

    def publish_stats(self, final: bool = False) -> dict:
        d = self.stats_dict(final)
        self._pub_stats.publish(String(data=json.dumps(d)))
        return d

    def finish(self) -> None:
        """Stop stepping; publish, log and write the final statistics (``run_node`` then waits
        for their acknowledgement, :meth:`reliable_publishers`)."""
        self.run.stop_stepping()
        d = self.publish_stats(final=True)
        # log and file first: they need no reader, and survive a SIGTERM during the wait
        self.get_logger().info("run statistics: " + json.dumps(d))
        if self.cfg.stats_file:
            try:
                write_stats_file(self.cfg.stats_file, d)
            except OSError as exc:
                self.get_logger().error(f"stats_file {self.cfg.stats_file!r}: {exc}")

    def reliable_publishers(self) -> dict:
        """The states a starved recorder has not received yet live only in this process."""
        return {names.TOPIC_JOINT_STATES: self._pub_js, names.TOPIC_CLOCK: self._pub_clock,
                names.TOPIC_SIM_STATS: self._pub_stats}

    @property
    def node(self):
        """The rclpy node ``run_node`` spins: this one."""
        return self

    def destroy(self) -> None:
        self.destroy_node()

    def destroy_node(self):
        self.sim.close()
        return super().destroy_node()


def _build(context, _stop):
    """``run_node``'s builder: the node, or exit code 2 (each bad parameter logged)."""
    try:
        return ArmSimNode(context=context)
    except ConfigError as exc:
        logger = rclpy.logging.get_logger(names.NODE_SIM)
        for err in exc.errors:
            logger.error(f"bad parameter {err}")
        return 2


def main(args=None) -> int:
    """Entry point (``arm_sim`` console script, ``python -m arm_sim.node``).

    ``ftc_runtime.runner.run_node``: the executor in this (the main) thread, in
    slices of ``_SPIN_SLICE_S`` with :meth:`ArmSimNode.tick` between them;
    SIGINT/SIGTERM end the run, so that the final statistics still go out.
    """
    from ftc_runtime.runner import run_node

    # a thread waiting for the GIL waits up to the switch interval (5 ms by default) when
    # another one runs Python: keep the stepping thread's worst case well under a period
    sys.setswitchinterval(_SWITCH_INTERVAL_S)
    return run_node(names.NODE_SIM, _build, args=args, slice_s=_SPIN_SLICE_S)


if __name__ == "__main__":
    raise SystemExit(main())
