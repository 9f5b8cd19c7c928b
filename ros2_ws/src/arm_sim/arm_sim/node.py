"""The ``arm_sim`` node: a pybullet two-link arm standing in for a ros2_control robot.

Topics (names from :mod:`ftc_msgs_py.names`, QoS from :mod:`ftc_msgs_py.qos`):

- publishes ``/joint_states`` (``sensor_msgs/JointState``, like
  joint_state_broadcaster: ``name`` from the ``joints`` parameter, ``position``,
  ``velocity``, ``effort``; stamp = sim time ``k dt``) and ``/clock`` (the same
  sim time) after every step: the JointState first, since that is what the
  controller waits for. Both go out as CDR bytes refilled in place
  (:mod:`arm_sim.wire`, checked against ``ftc_msgs_py.convert``), which spares
  rclpy's per-call message conversion;
- subscribes ``/effort_controller/commands`` (``std_msgs/Float64MultiArray``, as
  effort_controllers/JointGroupEffortController: ``data[i]`` is the torque of
  ``joints[i]``). A command with a non-finite value or the wrong length is
  dropped (throttled warning, counted); a valid one is clipped to
  ``torque_limit`` (counted) and held until the next;
- publishes its run statistics as JSON (``std_msgs/String``, keys in
  :mod:`arm_sim.stats`) on ``/arm_sim/stats`` once a second and at shutdown;
- serves ``~/reset`` (``std_srvs/Trigger``): back to ``initial.q``,
  ``initial.dq``, sim time 0, counters zeroed; and ``~/start``
  (``std_srvs/Trigger``): start the run now (the launcher's start signal, see
  ``wait_for_start``; a second call answers ``success: false``).

Step ``k`` holds ``tau_k + d(t_k)`` over ``[t_k, t_k + dt)`` (zero-order hold),
where ``tau_k`` is the command after saturation (zero once the command is older
than ``command_timeout``) and ``d`` the ``disturbance`` expressions at the
start of the step. **The reported ``effort`` of state ``k+1`` is ``tau_k``, the
torque the controller commanded as applied (after saturation or timeout),
without ``d(t)``**: ros2_control reports the commanded effort, and the
disturbance is unknown to a real robot's interfaces. State 0 reports effort 0.

Clocks (``clock`` parameter):

- ``realtime``: a dedicated thread steps on absolute wall-clock deadlines
  (:class:`arm_sim.pacing.Pacer`: no drift; a step starting > 0.5 ms after
  its deadline is late, counted) and applies the latest command;
- ``lockstep``: step ``k+1`` is taken, in the subscription callback, as soon as
  the first valid command after publishing state ``k`` arrives; after
  ``lockstep_timeout`` without one it steps with the held command (counted).
  With a deterministic controller two runs give identical trajectories.

Starting a run (state 0, sim time 0) without losing it:

1. *Start condition.* Without ``wait_for_start`` the node tries to start at
   once; with it, at the call of ``~/start`` (which answers at once, saying
   whether the run started or waits for the matches below).
2. *Matches.* A message published before its reader has matched the writer is
   lost (``shared/dds/README.md``), and the ROS graph shows endpoints, not
   matches; nor does one node's graph show what another's does (runs were seen
   where, at the launcher's start signal, this node's graph did not show the
   controller at all, or showed the controller's reader but not yet the
   recorder's). So state 0 goes out only once

   - every ``/joint_states`` and ``/clock`` reader and every command writer
     that this node's graph shows has matched this node's endpoints
     (``get_subscription_count()`` / ``get_publisher_count()`` against the
     graph's counts),
   - at least ``wait_for_readers`` JointState readers have matched (the
     launcher passes 2: the controller's and the recorder's), and
   - a *controller* is among them: a node, named in the graph, that both
     publishes commands and reads JointStates.

   A reliable writer that has matched a reader repairs what that reader
   missed while its own side was still matching, so state 0 reaches it.
   After ``wait_for_controller`` s without all that (0: do not wait) the run
   starts anyway, with a warning giving the counts.
3. *First answer (realtime clock).* The realtime clock starts only once the
   controller has answered state 0, or after ``first_answer_timeout`` s
   without an answer (a controller rightly does not answer an initial state
   outside its bounds; 0 starts the clock at once). State 0 is published once:
   stamps stay strictly increasing on the ``k dt`` grid. Without this a
   controller that took its first state late (a depth-1 queue keeps only the
   newest, and a starved process takes it tens of milliseconds late) found an
   arm that had fallen out of its bounds: with the paper's initial state, zero
   torque and the disturbance the arm leaves the velocity bound at t = 43 ms
   and is outside until t = 7.6 s, and the controller does not engage outside
   the bounds (Assumption 1), so a run ended with no control step at all. The
   default 0.25 s is ten times the slowest answer seen on a loaded machine and
   below the controller's ``stale_timeout`` (0.5 s): a controller that
   answered but whose answer was slow to arrive is still engaged when the
   states come (waiting longer, it went stale, and re-engaged on state 1).
   The lockstep clock waits for every answer anyway (``lockstep_timeout``).

A run of ``duration`` > 0 sim seconds ends by itself; SIGINT and SIGTERM end it too.
Either way the final statistics are published, logged and written to
``stats_file``; then the node waits (at most ``ftc_msgs_py.qos.FINAL_ACK_TIMEOUT_S``)
until every reliable reader has acknowledged every state, ``/clock`` tick and
those statistics (a starved recorder catches up from this process's history,
which ends with it), rclpy is shut down and the process exits 0 (2 for bad
parameters). A reader that was killed is not dropped by discovery for a while
and costs the whole wait.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from arm_scenario.signals import VectorSignal
from ftc_msgs_py import convert, dds, names, qos
from ftc_msgs_py.startup import init_or_exit
from ftc_runtime.parameters import declare_specs

from .pacing import Pacer, tighten_timer_slack
from .params import PARAMETERS, ConfigError, SimConfig, load_config
from .sim import Sim
from .stats import RunStats
from .wire import ClockWire, JointStateWire

__all__ = ["ArmSimNode", "main"]

_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's node name of an endpoint not yet described
_STATS_PERIOD_S = 1.0
_SWITCH_INTERVAL_S = 2e-4
_SPIN_SLICE_S = 0.05      # executor slice: how soon a signal or the end of a run is seen
_WARN_THROTTLE_S = 1.0


def _disturbance(spec: tuple[str, ...], n: int):
    """``t -> (n,)`` of the disturbance expressions, or None for none (``[]``)."""
    if not spec:
        return None
    try:
        return VectorSignal.from_spec(list(spec), n, key="disturbance")
    except ValueError as exc:  # SignalError names the key, the item and the position
        raise ConfigError([str(exc)]) from exc


class ArmSimNode(Node):
    """The simulator node: :meth:`start`, then :meth:`tick` between executor slices."""

    def __init__(self, **kwargs):
        super().__init__(names.NODE_SIM, **kwargs)
        values = declare_specs(self, PARAMETERS, read_only=True, dynamic_typing=True)
        cfg = load_config(values)
        self.cfg: SimConfig = cfg
        self._disturbance = _disturbance(cfg.disturbance, cfg.n)
        # scalar closures of the expressions: the 1 kHz path evaluates them without numpy
        self._d_fns = (tuple(e.float_fn for e in self._disturbance.exprs)
                       if self._disturbance is not None else ())
        self._dt = cfg.dt
        self._lockstep = cfg.clock == "lockstep"
        self._limit = tuple(float(x) for x in cfg.torque_limit)
        self._zero = (0.0,) * cfg.n
        self.stats = RunStats(cfg.n, cfg.clock, cfg.rate_hz)
        self._lock = threading.Lock()
        self._running = False
        self._started = False
        self._start_requested = False
        self._wait_t0 = time.monotonic()
        self._answered = threading.Event()   # the answer to state 0 came
        self._handshake = False               # realtime: wait for it before the clock starts
        self._stop: threading.Event | None = None
        self._thread: threading.Thread | None = None
        self._restart_pacer = False
        self._k = 0
        self._t_start = time.monotonic()
        self._last_step_at = self._t_start
        self._published_at = 0.0
        self._awaiting = False
        self._timed_out = False
        self._cmd = (self._zero, self._t_start, 0)

        try:
            self.sim = Sim(cfg.model, dt=cfg.dt, gui=cfg.gui, joints=cfg.joints,
                           damping=cfg.joint_damping, friction=cfg.joint_friction)
        except (RuntimeError, ValueError) as exc:
            raise ConfigError([str(exc)]) from exc
        self.sim.reset(cfg.q0, cfg.dq0)
        self._js_wire = JointStateWire(cfg.joints)
        self._clock_wire = ClockWire()
        # deep publisher history: a reliable reader that stalled (a starved recorder) is
        # repaired from it instead of losing states (ftc_msgs_py.qos.publisher_profile)
        self._pub_js = self.create_publisher(JointState, names.TOPIC_JOINT_STATES,
                                             qos.publisher_profile(names.TOPIC_JOINT_STATES))
        self._pub_clock = self.create_publisher(Clock, names.TOPIC_CLOCK,
                                                qos.publisher_profile(names.TOPIC_CLOCK))
        self._pub_stats = self.create_publisher(String, names.TOPIC_SIM_STATS,
                                                qos.publisher_profile(names.TOPIC_SIM_STATS))
        self._sub_cmd = self.create_subscription(Float64MultiArray, names.TOPIC_COMMANDS,
                                                 self._on_command,
                                                 qos.profile(names.TOPIC_COMMANDS))
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_timer(_STATS_PERIOD_S, self.publish_stats)
        if self._lockstep and cfg.lockstep_timeout > 0:
            self.create_timer(min(max(cfg.lockstep_timeout / 5.0, 1e-3), 0.1), self._on_watchdog)
        self.get_logger().info(
            f"{cfg.clock} clock at {cfg.rate_hz:g} Hz, joints {list(cfg.joints)}, "
            f"model {cfg.model.as_dict()}, torque_limit {list(cfg.torque_limit)}, "
            f"disturbance {list(cfg.disturbance)}, command_timeout {cfg.command_timeout:g} s")

    # -- the run --------------------------------------------------------------------------------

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
        """Whether state 0 may go out (module doc, step 2), and a text of the counts.

        True when this node's graph shows a controller (a node publishing
        commands and subscribing JointStates) and every reader of
        ``/joint_states`` and ``/clock`` and every command writer in the graph
        has matched this node's endpoints.
        """
        js = self.get_subscriptions_info_by_topic(names.TOPIC_JOINT_STATES)
        writers = self.get_publishers_info_by_topic(names.TOPIC_COMMANDS)
        n_clock = self.count_subscribers(names.TOPIC_CLOCK)
        m_js = self._pub_js.get_subscription_count()
        m_clock = self._pub_clock.get_subscription_count()
        m_cmd = self._sub_cmd.get_publisher_count()
        # an endpoint seen before its node's description shows as _NODE_NAME_UNKNOWN_: a
        # controller is recognised by name only
        commanding = {(i.node_namespace, i.node_name) for i in writers
                      if i.node_name != _UNKNOWN_NODE}
        reading = {(i.node_namespace, i.node_name) for i in js}
        controllers = sorted(f"{ns.rstrip('/')}/{n}" for ns, n in commanding & reading)
        need = max(len(js), self.cfg.wait_for_readers)
        ok = bool(controllers) and m_js >= need and m_clock >= n_clock and m_cmd >= len(writers)
        text = (f"matched {names.TOPIC_JOINT_STATES} readers {m_js}/{len(js)} (at least "
                f"{self.cfg.wait_for_readers}), "
                f"{names.TOPIC_CLOCK} readers {m_clock}/{n_clock}, {names.TOPIC_COMMANDS} writers "
                f"{m_cmd}/{len(writers)} (matched/in the graph); controller "
                f"{', '.join(controllers) if controllers else 'none yet'}")
        return ok, text

    def tick(self) -> None:
        """Called from the executor thread between spins: start the run once the peers matched."""
        if (self._running or self._started or not self._start_requested or self._stop is None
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
        self._start_run(handshake)

    def _start_run(self, handshake: bool = False) -> None:
        self._started = True
        self._handshake = handshake and not self._lockstep
        with self._lock:
            self._running = True
            self._begin_locked()
        self.get_logger().info(f"run started ({self.cfg.clock} clock, sim time 0)"
                               + (": the clock starts at the answer to state 0"
                                  if self._handshake else ""))
        if not self._lockstep:
            self._thread = threading.Thread(target=self._realtime_loop, name="arm_sim_pacer",
                                            daemon=True)
            self._thread.start()

    def _begin_locked(self) -> None:
        """State 0: the initial state at sim time 0, counters zeroed, published."""
        self.sim.reset(self.cfg.q0, self.cfg.dq0)
        self._k = 0
        self.stats.clear()
        self._t_start = time.monotonic()
        self._cmd = (self._zero, self._t_start, 0)
        self._timed_out = False
        self._answered.clear()
        self._publish_state_locked(self.cfg.q0, self.cfg.dq0, self._zero)

    def _publish_state_locked(self, q, dq, effort) -> None:
        t = self._k * self._dt
        self._published_at = time.monotonic()
        self._awaiting = True
        # the JointState first: it is what the controller waits for; /clock right after
        self._pub_js.publish(self._js_wire.fill(t, q, dq, effort))
        self._pub_clock.publish(self._clock_wire.fill(t))

    def _torque_locked(self, now: float) -> tuple:
        """The command to apply now: the held one, or zero once it is too old.

        The age is counted in sim time, the steps since the command arrived, in
        both clocks: a controller that had no new state to answer (the
        simulator itself stalled and re-anchored its schedule, see
        ``arm_sim.pacing``) has not gone silent.
        """
        tau, received, k_received = self._cmd
        timeout = self.cfg.command_timeout
        if timeout > 0:
            age = (self._k - k_received) * self._dt
            if age > timeout:
                if not self._timed_out:
                    self._timed_out = True
                    self.stats.timeout_episodes += 1
                    self.get_logger().warning(
                        f"no valid command on {names.TOPIC_COMMANDS} for {timeout:g} s: "
                        "applying zero torque")
                self.stats.timed_out_steps += 1
                return self._zero
        return tau

    def _advance_locked(self, tau) -> None:
        """One physics step with ``tau + d(t_k)``; publish state ``k + 1``."""
        t = self._k * self._dt
        total = list(tau)
        for i, fn in enumerate(self._d_fns):
            di = fn(t)
            if math.isfinite(di):
                total[i] += di
            else:
                self.stats.disturbance_nonfinite += 1
        q, dq = self.sim.step(total)
        self._last_step_at = time.monotonic()
        self._k += 1
        self.stats.steps = self._k
        self._publish_state_locked(q, dq, tau)
        max_steps = self.cfg.max_steps
        if max_steps and self._k >= max_steps:
            self._running = False
            self._awaiting = False
            self.get_logger().info(f"duration {self.cfg.duration:g} s reached")
            if self._stop is not None:
                self._stop.set()

    def _realtime_loop(self) -> None:
        tighten_timer_slack()
        prio = self.cfg.realtime_priority
        if prio > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            except (OSError, AttributeError) as exc:
                self.get_logger().info(f"realtime_priority {prio} not permitted ({exc}): "
                                       "normal scheduling")
        stats = self.stats
        stop = self._stop
        if self._handshake and self.cfg.first_answer_timeout > 0:
            self._await_first_answer(stop)
        with self._lock:
            pacer = Pacer(self._dt)
        while not stop.is_set():
            pacer.wait()
            with self._lock:
                if not self._running:
                    break
                if self._restart_pacer:
                    self._restart_pacer = False
                    pacer.start()
                    continue
                if self._awaiting:
                    stats.stale_steps += 1
                self._advance_locked(self._torque_locked(time.monotonic()))
                stats.late_steps = pacer.late
                stats.resyncs = pacer.resyncs
                stats.max_late = pacer.max_late

    def _await_first_answer(self, stop: threading.Event) -> None:
        """Realtime: start the clock at the controller's answer to state 0 (module doc, step 3)."""
        t0 = time.monotonic()
        answered = False
        limit = self.cfg.first_answer_timeout
        while not stop.is_set() and time.monotonic() - t0 < limit:
            if self._answered.wait(_SPIN_SLICE_S):
                answered = True
                break
        with self._lock:
            now = time.monotonic()
            self._t_start = now                     # wall time of the run from here
            if not answered:
                self._cmd = (self._cmd[0], now, self._cmd[2])
        if answered:
            self.get_logger().info(f"state 0 answered after {now - t0:.3f} s: the clock starts")
        elif not stop.is_set():
            self.get_logger().warning(
                f"no answer to state 0 within {limit:g} s: the clock starts anyway "
                "(a controller does not answer an initial state outside its bounds)")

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
            with self._lock:
                if len(data) != n:
                    self.stats.dropped_length += 1
                else:
                    self.stats.dropped_nonfinite += 1
            self.get_logger().warning(f"dropping command on {names.TOPIC_COMMANDS}: {reason}",
                                      throttle_duration_sec=_WARN_THROTTLE_S)
            return
        tau = [float(x) for x in data]
        with self._lock:
            stats = self.stats
            clipped = False
            for i, lim in enumerate(self._limit):
                if tau[i] > lim:
                    tau[i], clipped = lim, True
                    stats.saturated_by_joint[i] += 1
                elif tau[i] < -lim:
                    tau[i], clipped = -lim, True
                    stats.saturated_by_joint[i] += 1
            if clipped:
                stats.saturated += 1
            tau = tuple(tau)
            stats.commands += 1
            self._cmd = (tau, now, self._k)
            self._timed_out = False
            if self._awaiting:
                stats.add_latency(now - self._published_at)
                self._awaiting = False
                if self._k == 0:
                    self._answered.set()
                if self._lockstep and self._running:
                    self._advance_locked(tau)

    def _on_watchdog(self) -> None:
        with self._lock:
            if not (self._running and self._awaiting):
                return
            if time.monotonic() - self._published_at <= self.cfg.lockstep_timeout:
                return
            self.stats.lockstep_timeouts += 1
            self._awaiting = False
            self.get_logger().warning(
                f"lockstep: no command within {self.cfg.lockstep_timeout:g} s of state "
                f"{self._k}: stepping with the held command",
                throttle_duration_sec=_WARN_THROTTLE_S)
            self._advance_locked(self._torque_locked(time.monotonic()))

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
        with self._lock:
            self.stats.resets += 1
            if self._running:
                self._begin_locked()
                self._restart_pacer = True
            else:
                self.sim.reset(self.cfg.q0, self.cfg.dq0)
                self.stats.clear()
        response.success = True
        response.message = (f"reset to initial.q {list(self.cfg.q0)}, initial.dq "
                            f"{list(self.cfg.dq0)}, sim time 0")
        self.get_logger().info(response.message)
        return response

    # -- statistics -------------------------------------------------------------------------------

    def stats_dict(self, final: bool = False) -> dict:
        with self._lock:
            wall = (self._last_step_at if self._k else time.monotonic()) - self._t_start
            d = self.stats.as_dict(dt=self._dt, wall_time=wall, final=final)
        return d

    def publish_stats(self, final: bool = False) -> dict:
        d = self.stats_dict(final)
        self._pub_stats.publish(String(data=json.dumps(d)))
        return d

    def finish(self) -> dict:
        """Stop stepping; publish, log and write the final statistics."""
        with self._lock:
            self._running = False
            self._awaiting = False
        if self._stop is not None:
            self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        d = self.publish_stats(final=True)
        # log and file first: they need no reader, and survive a SIGTERM during the wait
        self.get_logger().info("run statistics: " + json.dumps(d))
        if self.cfg.stats_file:
            try:
                path = Path(self.cfg.stats_file)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(d, indent=2) + "\n", encoding="utf-8")
            except OSError as exc:
                self.get_logger().error(f"stats_file {self.cfg.stats_file!r}: {exc}")
        # the states a starved recorder has not received yet live only in this process; one
        # wait for all three (acknowledgements come with the writers' heartbeats)
        late = qos.wait_for_acks({names.TOPIC_JOINT_STATES: self._pub_js,
                                  names.TOPIC_CLOCK: self._pub_clock,
                                  names.TOPIC_SIM_STATS: self._pub_stats})
        if late:
            self.get_logger().warning(qos.unacked_text(late))
        return d

    def destroy_node(self):
        self.sim.close()
        return super().destroy_node()


def main(args=None) -> int:
    """Entry point (``arm_sim`` console script, ``python -m arm_sim.node``).

    The executor runs in this (the main) thread, in slices of ``spin_until_future_complete``
    with a finite timeout: in rclpy 7.1.6 ``EventsExecutor.spin()`` (no timeout) never fires
    timers and deadlocks with other threads calling into rclpy (``try_shutdown``, publishing
    to a topic subscribed in the process); with a timeout both work. rclpy's own signal
    handlers would shut the context down at once; ours end the run, so that the final
    statistics still go out before shutdown.
    """
    dds.ensure_local_dds()
    # a thread waiting for the GIL waits up to the switch interval (5 ms by default) when
    # another one runs Python: keep the stepping thread's worst case well under a period
    sys.setswitchinterval(_SWITCH_INTERVAL_S)
    init_or_exit(names.NODE_SIM, args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def _on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        try:
            node = ArmSimNode()
        except ConfigError as exc:
            logger = rclpy.logging.get_logger(names.NODE_SIM)
            for err in exc.errors:
                logger.error(f"bad parameter {err}")
            return 2
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
        executor.add_node(node)
        never = Future()
        node.start(stop)
        while not stop.is_set():
            executor.spin_until_future_complete(never, timeout_sec=_SPIN_SLICE_S)
            node.tick()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.finish()
            except Exception as exc:  # noqa: BLE001 - shutting down regardless
                rclpy.logging.get_logger(names.NODE_SIM).error(f"finishing the run: {exc}")
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
