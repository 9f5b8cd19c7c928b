"""The simulator's run: stepping, the held command, both clocks (ROS-free).

:class:`Stepper` owns the physics (:class:`arm_sim.sim.Sim`), the step
counter, the command held between steps and the run statistics
(:class:`arm_sim.stats.RunStats`); the node (:mod:`arm_sim.node`) only
moves messages: it hands valid commands to :meth:`Stepper.on_command` and
publishes what :meth:`Stepper` gives its ``publish(t, q, dq, effort)``.

Step ``k`` holds ``tau_k + d(t_k)`` over ``[t_k, t_k + dt)`` (zero-order
hold), where ``tau_k`` is the command after saturation (zero once the
command is older than ``command_timeout``, counted in sim time) and ``d``
the disturbance at the start of the step. The reported effort of state
``k+1`` is ``tau_k``; state 0 reports effort 0.

Clocks (``clock`` parameter):

- ``realtime``: a thread of its own steps on absolute wall-clock deadlines
  (:class:`arm_sim.pacing.Pacer`: no drift; a step starting > 0.5 ms after
  its deadline is late, counted) and applies the latest command; it starts
  at the answer to state 0 when asked (``arm_sim.start_rule``, step 3);
- ``lockstep``: step ``k+1`` is taken in :meth:`Stepper.on_command` as soon as
  the first valid command after publishing state ``k`` arrives; after
  ``lockstep_timeout`` without one it steps with the held command (counted,
  :meth:`Stepper.watchdog`). With a deterministic controller two runs give
  identical trajectories.
"""

from __future__ import annotations

import math
import threading
import time

from arm_scenario.metrics import rated_torques
from arm_scenario.signals import VectorSignal
from ftc_msgs_py import names
from ftc_runtime.realtime import set_fifo

from .pacing import Pacer, tighten_timer_slack
from .stats import RunStats

__all__ = ["Stepper", "disturbance_functions"]

_BRAKE = ("brake",)   # what _torque_locked returns while the holding brake is engaged

_WAIT_SLICE_S = 0.05      # how soon the wait for the first answer sees a stop
_WARN_THROTTLE_S = 1.0


def disturbance_functions(spec, n: int) -> tuple:
    """Scalar closures ``t -> d_i(t)`` of the ``disturbance`` expressions (none for ``[]``):
    the 1 kHz path evaluates them without numpy. ``ValueError`` names a bad item."""
    if not spec:
        return ()
    return tuple(e.float_fn for e in VectorSignal.from_spec(list(spec), n,
                                                            key="disturbance").exprs)


class Stepper:
    """One simulator run (see the module doc); every ``*_locked`` method wants :attr:`lock`.

    ``cfg``: ``arm_sim.params.SimConfig``; ``sim``: the physics, reset to the
    initial state; ``publish(t, q, dq, effort)``: send a state; ``log``: has
    ``info`` and ``warning`` (an rclpy logger); ``d_fns``: scalar functions
    ``t -> d_i(t)`` of the disturbance, one per joint (or none).
    """

    def __init__(self, cfg, sim, publish, log, d_fns=()):
        self.cfg, self.sim, self._publish, self.log = cfg, sim, publish, log
        self._d_fns = tuple(d_fns)
        self._dt = cfg.dt
        self.lockstep = cfg.clock == "lockstep"
        self._limit = tuple(float(x) for x in cfg.torque_limit)
        self._zero = (0.0,) * cfg.n
        self._brake = cfg.command_timeout_action == "brake"
        # CE's rated torques: the two-link model's are the paper's, a robot file's its effort limits
        rated = rated_torques(sim.effort if cfg.robot_file else None)
        self.stats = RunStats(cfg.n, cfg.clock, cfg.rate_hz, tau_rated=rated)
        self.lock = threading.Lock()
        self.running = False
        self._answered = threading.Event()   # the answer to state 0 came
        self._handshake = False               # realtime: wait for it before the clock starts
        self._stop: threading.Event | None = None
        self._thread: threading.Thread | None = None
        self._restart_pacer = False
        self.k = 0
        self._t_start = time.monotonic()
        self._last_step_at = self._t_start
        self._published_at = 0.0
        self._awaiting = False
        self._timed_out = False
        self._cmd = (self._zero, self._t_start, 0)
        self._warned: dict = {}

    # -- the run ----------------------------------------------------------------------------------
    def start(self, stop: threading.Event, handshake: bool = False) -> None:
        """State 0 out; the realtime clock's thread started (at the first answer if ``handshake``)."""
        self._stop = stop
        self._handshake = handshake and not self.lockstep
        with self.lock:
            self.running = True
            self.begin_locked()
        self.log.info(f"run started ({self.cfg.clock} clock, sim time 0)"
                      + (": the clock starts at the answer to state 0" if self._handshake else ""))
        if not self.lockstep:
            self._thread = threading.Thread(target=self._realtime_loop, name="arm_sim_pacer",
                                            daemon=True)
            self._thread.start()

    def begin_locked(self) -> None:
        """State 0: the initial state at sim time 0, counters zeroed, published."""
        self.sim.reset(self.cfg.q0, self.cfg.dq0)
        self.k = 0
        self.stats.clear()
        self._t_start = time.monotonic()
        self._cmd = (self._zero, self._t_start, 0)
        self._timed_out = False
        self._answered.clear()
        self._publish_state_locked(self.cfg.q0, self.cfg.dq0, self._zero)

    def _publish_state_locked(self, q, dq, effort) -> None:
        self._published_at = time.monotonic()
        self._awaiting = True
        self._publish(self.k * self._dt, q, dq, effort)

    def _torque_locked(self) -> tuple:
        """The command to apply now: the held one, or zero once it is too old.

        The age is counted in sim time, the steps since the command arrived, in
        both clocks: a controller that had no new state to answer (the
        simulator itself stalled and re-anchored its schedule, see
        ``arm_sim.pacing``) has not gone silent.
        """
        tau, _received, k_received = self._cmd
        timeout = self.cfg.command_timeout
        if timeout > 0 and (self.k - k_received) * self._dt > timeout:
            if not self._timed_out:
                self._timed_out = True
                self.stats.timeout_episodes += 1
                self.log.warning(f"no valid command on {names.TOPIC_COMMANDS} for {timeout:g} s: "
                                 + ("holding brake engaged" if self._brake else "applying zero torque"))
            self.stats.timed_out_steps += 1
            return _BRAKE if self._brake else self._zero
        return tau

    def _advance_locked(self, tau) -> None:
        """One physics step with ``tau + d(t_k)``; publish state ``k + 1``."""
        t = self.k * self._dt
        if tau is _BRAKE:           # command_timeout_action brake: held, no torque, no disturbance
            q, dq = self.sim.step_braked(self.cfg.torque_limit)
            tau = self._zero
        else:
            total = list(tau)
            for i, fn in enumerate(self._d_fns):
                di = fn(t)
                if math.isfinite(di):
                    total[i] += di
                else:
                    self.stats.disturbance_nonfinite += 1
            q, dq = self.sim.step(total)
        self._last_step_at = time.monotonic()
        self.k += 1
        self.stats.steps = self.k
        self._publish_state_locked(q, dq, tau)
        max_steps = self.cfg.max_steps
        if max_steps and self.k >= max_steps:
            self.running = False
            self._awaiting = False
            self.log.info(f"duration {self.cfg.duration:g} s reached")
            if self._stop is not None:
                self._stop.set()

    def _realtime_loop(self) -> None:
        tighten_timer_slack()
        prio = self.cfg.realtime_priority
        refused = set_fifo(prio, name="the stepping thread")
        if refused is not None:
            self.log.warning(f"realtime_priority {prio}: {refused}; normal scheduling")
        stats = self.stats
        stop = self._stop
        if self._handshake and self.cfg.first_answer_timeout > 0:
            self._await_first_answer(stop)
        with self.lock:
            pacer = Pacer(self._dt)
        while not stop.is_set():
            pacer.wait()
            with self.lock:
                if not self.running:
                    break
                restarted, self._restart_pacer = self._restart_pacer, False
                if not restarted:
                    if self._awaiting:
                        stats.stale_steps += 1
                    self._advance_locked(self._torque_locked())
                    stats.late_steps = pacer.late
                    stats.resyncs = pacer.resyncs
                    stats.max_late = pacer.max_late
                    continue
            # ~/reset published state 0 again: a new run, under the start rule's step 3 again
            # (a controller that answers it late must not find an arm that fell out of its bounds)
            if self._handshake and self.cfg.first_answer_timeout > 0:
                self._await_first_answer(stop)
            pacer.start()

    def _await_first_answer(self, stop: threading.Event) -> None:
        """Realtime: start the clock at the controller's answer to state 0 (``start_rule``, step 3)."""
        t0 = time.monotonic()
        answered = False
        limit = self.cfg.first_answer_timeout
        while not stop.is_set() and time.monotonic() - t0 < limit:
            if self._answered.wait(_WAIT_SLICE_S):
                answered = True
                break
        with self.lock:
            now = time.monotonic()
            self._t_start = now                     # wall time of the run from here
            if not answered:
                self._cmd = (self._cmd[0], now, self._cmd[2])
        if answered:
            self.log.info(f"state 0 answered after {now - t0:.3f} s: the clock starts")
        elif not stop.is_set():
            self.log.warning(f"no answer to state 0 within {limit:g} s: the clock starts anyway "
                             "(a controller does not answer an initial state outside its bounds)")

    # -- input (the node's executor thread) -------------------------------------------------------
    def on_command(self, data, now: float) -> None:
        """A valid command (finite, one value per joint): clip, hold; lockstep: step."""
        with self.lock:
            stats = self.stats
            tau = stats.clip_command(data, self._limit)
            self._cmd = (tau, now, self.k)
            self._timed_out = False
            if self._awaiting:
                stats.add_latency(now - self._published_at)
                self._awaiting = False
                if self.k == 0:
                    self._answered.set()
                if self.lockstep and self.running:
                    self._advance_locked(tau)

    def count_dropped(self, wrong_length: bool) -> None:
        with self.lock:
            if wrong_length:
                self.stats.dropped_length += 1
            else:
                self.stats.dropped_nonfinite += 1

    def watchdog(self) -> None:
        """Lockstep: step with the held command once ``lockstep_timeout`` passed without one."""
        with self.lock:
            if not (self.running and self._awaiting):
                return
            if time.monotonic() - self._published_at <= self.cfg.lockstep_timeout:
                return
            self.stats.lockstep_timeouts += 1
            self._awaiting = False
            self.warn_throttled("lockstep", f"lockstep: no command within "
                                f"{self.cfg.lockstep_timeout:g} s of state {self.k}: stepping "
                                "with the held command")
            self._advance_locked(self._torque_locked())

    def reset(self) -> None:
        """``~/reset``: back to state 0, counters zeroed; the realtime clock starts again at the
        answer to state 0 (``start_rule``, step 3), as at the run's start."""
        with self.lock:
            self.stats.resets += 1
            if self.running:
                self.begin_locked()
                self._restart_pacer = True
            else:
                self.sim.reset(self.cfg.q0, self.cfg.dq0)
                self.stats.clear()

    def stop_stepping(self) -> None:
        """The end: no more steps; the realtime thread joined."""
        with self.lock:
            self.running = False
            self._awaiting = False
        if self._stop is not None:
            self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def stats_dict(self, final: bool = False) -> dict:
        with self.lock:
            now = time.monotonic()
            stepped_at = self._last_step_at if self.k else now
            return self.stats.as_dict(dt=self._dt, wall_time=stepped_at - self._t_start,
                                      last_step_clock=time.time() - (now - stepped_at), final=final)

    def warn_throttled(self, key: str, text: str) -> None:
        """``log.warning(text)`` at most once a second per ``key``."""
        now = time.monotonic()
        if now - self._warned.get(key, -math.inf) >= _WARN_THROTTLE_S:
            self._warned[key] = now
            self.log.warning(text)
