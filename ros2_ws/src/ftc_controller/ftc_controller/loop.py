"""The controller's per-state logic, without ROS: engage, step, saturate, count.

:class:`ControlLoop` is what the node does with each valid JointState
``(t, q, dq)``; the node only converts messages and publishes. Keeping it
free of rclpy lets the benchmark time the whole callback minus DDS, and a
test compare one node step with ``core.law.step``.

Behaviour (shared/spec/system.md, Assumption 1 of the paper):

- The law's state starts at the first valid state that lies strictly inside
  the position and velocity bounds at its stamp: ``init_state(t, q, dq)``
  (``W_hat = 0``, ``zeta = 0``, ``xi = q'``, ``a_d = a(t)``), then one
  ``step`` answers that same state. Outside the bounds the loop does not
  engage: no torque, status :data:`NOT_ENGAGED`, the offending joint in
  :attr:`ControlLoop.outside` (the tracking bound is not an engagement
  condition: it is wide at the start by design, Remark 10).
- Engaged, a state that leaves the bounds is a constraint violation: the
  law floors its map margins (``diag["floored"]``, counted as ``floors``)
  and the loop keeps publishing, because the law's mapped coordinates are
  built to push the state back (``eps -> +-inf`` at a bound); stopping the
  torque there would leave the arm to gravity. It is flagged
  (``margin_floored``) and counted (``violations``).
- Stale input: more than ``stale_timeout`` seconds of wall clock without a
  state disengages (:meth:`ControlLoop.check_stale`, or found at the next
  state); the next fresh state re-initialises the estimates and engages
  again (if inside the bounds). After a stale gap any stamp is accepted
  (a restarted simulator starts again at t = 0). Either way the gap is
  kept in :attr:`ControlLoop.gap` until read, so that the node says every
  stale episode it counts (``stale_events``).
- Engaged, a stamp older than the last one is dropped (``time_backwards``),
  an equal one too (``repeated_stamp``): the law would integrate over a
  non-positive period. A stamp more than :data:`RESTART_JUMP_S` older is a
  restart of the source (the simulator's ``~/reset`` starts again at
  t = 0): counted (``restarts``, :attr:`ControlLoop.restart`) and
  answered like the first state of a run (re-initialised, engaged if
  inside the bounds), not dropped until the input goes stale.
- The torque is saturated at ``torque_limit`` (``saturations``, flag
  ``saturated``). A non-finite torque is never returned: the step is
  refused (``nonfinite_torque``) and the law re-initialises at the next
  state.
- A new RBF layout (:attr:`Settings.rbf_key`) resets ``W_hat`` to zeros at
  the next step (``rbf_resets``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ftc_msgs_py.layouts import FLAGS, diagnostics_layout
from ftc_msgs_py.source_lock import SourceLock, source_name

from arm_scenario.model import gravity, mass_matrix

from .core.funnel import plan_funnel, with_funnel
from .core.law import DIAG_JOINT_FIELDS, SAMPLE_FIELDS, init_state, step
from .core.recovery import recovery_torque
from .settings import Settings
from .supervisor import REASONS, TRACKING, WAITING, Supervisor

REASONS_BY_NAME = {name: code for code, name in REASONS.items()}

__all__ = ["ControlLoop", "source_name", "STEPPED", "NOT_ENGAGED", "DROPPED", "DROP_REASONS", "RESTART_JUMP_S"]

STEPPED = "stepped"
NOT_ENGAGED = "not_engaged"
DROPPED = "dropped"

#: Reasons a state is dropped (the keys of the ``dropped`` counter).
DROP_REASONS = ("missing_joint", "unknown_joint", "duplicated_joint", "wrong_length",
                "non_finite", "time_backwards", "repeated_stamp", "nonfinite_torque")

_F_ENGAGED = float(FLAGS["engaged"])
_F_SATURATED = FLAGS["saturated"]
_F_FLOORED = FLAGS["margin_floored"]
_F_OUTSIDE = float(FLAGS["outside_bounds"])
_F_RECOVERING = float(FLAGS["recovering"])
_ENGAGED = REASONS_BY_NAME["engaged"]

#: A stamp more than this [s] before the last one, while engaged, is a restart of the
#: source (a simulator reset goes back to t = 0), not a late or reordered message.
RESTART_JUMP_S = 0.1

_TIME_BINS = 20_000  # 1 us bins of the step-time histogram; the last holds everything >= 20 ms


class ControlLoop:
    """Engagement, stepping and counting for one controller (see the module doc).

    ``settings`` may be replaced at any time between steps (one reference
    assignment: :meth:`set_settings`); each step reads it once.
    After :meth:`on_state` returns :data:`STEPPED`, :attr:`tau` holds the
    saturated torques and :attr:`diag` (a float64 array in the layout of
    ``ftc_msgs_py.layouts.diagnostics_layout(n)``) the diagnostics; after
    :data:`NOT_ENGAGED` :attr:`diag` holds the measured state, the reference
    and the bounds (the law's fields NaN).
    """

    def __init__(self, settings: Settings, *, diag_out: np.ndarray | None = None,
                 tau_out: np.ndarray | None = None):
        self._settings = settings
        n = settings.n
        layout = self.layout = diagnostics_layout(n)   # n from the joints
        self.diag = diag_out if diag_out is not None else np.full(layout.size, np.nan)
        self.tau = tau_out if tau_out is not None else np.zeros(n)
        if self.diag.shape != (layout.size,) or self.tau.shape != (n,):
            raise ValueError(f"diag/tau buffers must have shapes ({layout.size},), ({n},)")
        self.state = None               # core.law.ControllerState while engaged
        self._state_rbf_key = None
        self.last_t: float | None = None
        self.last_wall: float | None = None
        self.stale = False
        self.outside: str | None = None    # why the last state did not engage
        self.violation: str | None = None  # engaged, this step's state outside its bounds
        self.last_drop: str | None = None  # reason of the last drop
        self.counters = {
            "received": 0, "stepped": 0, "dropped": {r: 0 for r in DROP_REASONS},
            "saturations": 0, "floors": 0, "violations": 0, "not_engaged": 0,
            "stale_events": 0, "engagements": 0, "rbf_resets": 0, "period_mismatch": 0,
            "effort_ignored": 0, "restarts": 0, "transitions": 0, "recovery_steps": 0,
            "funnel_replans": 0, "foreign": 0,
        }
        self.restart: tuple | None = None  # (last t, new t) of the latest restart, until read
        # (gap [s], t of the state that found it or None) of the latest stale episode, until read
        self.gap: tuple | None = None
        self._hist = np.zeros(_TIME_BINS, dtype=np.int64)
        self._n_times = 0
        self._last_bin = None
        self._max_time = 0.0
        self._law_slices = [(layout.slice(k), k) for k in DIAG_JOINT_FIELDS]
        starts = [layout.slice(k).start for k in DIAG_JOINT_FIELDS]
        contiguous = all(b - a == n for a, b in zip(starts, starts[1:]))
        self._joint_block = (slice(starts[0], starts[-1] + n) if contiguous else None)
        self._joint_shape = (len(DIAG_JOINT_FIELDS), n)
        # the law writes its per-joint diagnostics straight into this view of the buffer
        self._joint_out = (self.diag[self._joint_block].reshape(self._joint_shape)
                           if contiguous else None)
        self._sl_t = layout.slice("t").start
        self._sl_tau = layout.slice("tau")
        self._sl_w = layout.slice("w_norm").start
        self._sl_us = layout.slice("compute_us").start
        self._sl_flags = layout.slice("flags").start
        self._sl_q, self._sl_dq = layout.slice("q"), layout.slice("dq")
        self._sl_mode = layout.slice("mode").start
        self._sl_reason = layout.slice("reason").start
        self._sl_use_lo, self._sl_use_hi = layout.slice("trk_use_lo"), layout.slice("trk_use_hi")
        self._sl_trk_lo, self._sl_trk_hi = layout.slice("trk_lo"), layout.slice("trk_hi")
        for k in ("mode", "reason", "trk_use_lo", "trk_use_hi"):
            self.diag[layout.slice(k)] = np.nan         # without the supervisor they stay nan
        self.lock = SourceLock(settings.stale_timeout)   # the one /joint_states publisher followed
        self.supervisor: Supervisor | None = None   # created at the first supervised state
        self.plan = None           # core.funnel.FunnelPlan in use (None: the configured funnel)
        self._settled = False      # the recovery law settled at its last step (the hand-over waits)
        self._fresh = True         # no engagement since the first state / a stale gap / a restart
        self.transition = None     # the latest supervisor Transition, until read (the node logs it)
        self.replanned: str | None = None   # the latest "funnel re-planned: ..." text, until read
        self._sample_slices = [(layout.slice(k), k) for k in
                               ("yd", "yd_dot", "pos_lo", "pos_hi", "vel_lo", "vel_hi",
                                "trk_lo", "trk_hi")]

    # -- settings ----------------------------------------------------------------------------

    @property
    def settings(self) -> Settings:
        return self._settings

    def set_settings(self, settings: Settings) -> bool:
        """Swap in a new bundle (effective at the next state); True if it resets the weights."""
        resets = self.state is not None and settings.rbf_key != self._state_rbf_key
        self._settings = settings
        return resets

    # -- staleness ---------------------------------------------------------------------------

    def check_stale(self, now: float) -> bool:
        """Disengage if no state came for ``stale_timeout`` s; True when it just went stale."""
        if self.stale or self.last_wall is None:
            return False
        if now - self.last_wall > self._settings.stale_timeout:
            self._go_stale(now - self.last_wall, None)
            return True
        return False

    def _go_stale(self, gap: float, t: float | None) -> None:
        self.gap = (gap, t)
        self.stale = True
        self.state = None
        self.counters["stale_events"] += 1

    # -- the source lock ---------------------------------------------------------------------

    def admit(self, source, now: float) -> bool:
        """Whether a state from ``source`` (its id, ``ftc_msgs_py.source_lock``) is from the followed
        publisher; a refused one is counted (``received``, ``foreign``) and never reaches :meth:`on_state`."""
        lock = self.lock
        lock.timeout = self._settings.stale_timeout
        if lock.admit(source, now):
            return True
        self.counters["received"] += 1
        self.counters["foreign"] += 1
        return False

    # -- dropping ----------------------------------------------------------------------------

    def drop(self, reason: str) -> str:
        """Count a state dropped before it reached :meth:`on_state` (bad message)."""
        self.counters["received"] += 1
        return self._drop(reason)

    def _drop(self, reason: str) -> str:
        self.counters["dropped"][reason] += 1
        self.last_drop = reason
        return DROPPED

    # -- the step ----------------------------------------------------------------------------

    def on_state(self, t: float, q: np.ndarray, dq: np.ndarray, now: float | None = None,
                 started_ns: int | None = None, effort=None) -> str:
        """Handle one valid state: :data:`STEPPED`, :data:`NOT_ENGAGED` or :data:`DROPPED`.

        ``now``: wall clock [s] (``time.monotonic()``); ``started_ns``:
        ``perf_counter_ns`` when the callback began (for ``compute_us``);
        ``effort``: the state's reported applied torque per joint (in the
        order of ``joints``), or None; the law uses it under the option
        ``applied_torque``, and only when it has ``n`` finite values.
        """
        if started_ns is None:
            started_ns = time.perf_counter_ns()
        if now is None:
            now = time.monotonic()
        cfg = self._settings                        # read once: never half a retune
        c = self.counters
        c["received"] += 1
        if not self.stale and self.last_wall is not None and now - self.last_wall > cfg.stale_timeout:
            self._go_stale(now - self.last_wall, t)
        # engaged: the law has a state, or the supervisor is past waiting (recovering has no law state)
        engaged = self.state is not None or (self.supervisor is not None and self.supervisor.mode != WAITING
                                             and cfg.supervisor is not None)
        fresh = self.stale or not engaged
        last_t = self.last_t
        if not self.stale and last_t is not None and engaged:
            if t < last_t:
                if last_t - t <= RESTART_JUMP_S:
                    return self._drop("time_backwards")
                # the source started again (a simulator's ~/reset, a new run on the same
                # topic): a new run of the law from this state, as after a stale gap
                c["restarts"] += 1
                self.restart = (last_t, t)
                self.state = None
                fresh = True
            if t == last_t:
                return self._drop("repeated_stamp")
            if abs((t - last_t) - cfg.law.dt) > 0.5 * cfg.law.dt:
                c["period_mismatch"] += 1
        self.last_wall = now
        self.stale = False
        self.last_t = t
        law = cfg.law
        sample = law.signals.sample_row(t)          # plain floats: the law's single-run fast path
        q = q.tolist() if type(q) is not list else q
        dq = dq.tolist() if type(dq) is not list else dq
        outside = _outside(q, dq, sample, cfg.joints)
        if cfg.supervisor is not None:
            return self._supervised(t, q, dq, sample, fresh, outside, cfg, effort, started_ns)
        diag = self.diag
        if fresh:
            if outside is not None:
                c["not_engaged"] += 1
                self.outside = outside
                self.state = None
                diag.fill(np.nan)
                diag[self._sl_t] = t
                diag[self.layout.slice("q")] = q
                diag[self.layout.slice("dq")] = dq
                for sl, name in self._sample_slices:
                    diag[sl] = getattr(sample, name)
                diag[self._sl_flags] = _F_OUTSIDE
                diag[self._sl_us] = (time.perf_counter_ns() - started_ns) * 1e-3
                return NOT_ENGAGED
            self.state = init_state(t, q, dq, law, sample)
            self._state_rbf_key = cfg.rbf_key
            self.outside = None
            c["engagements"] += 1
        elif cfg.rbf_key != self._state_rbf_key:
            self.state = dataclasses.replace(self.state, W_hat=np.zeros((law.rbf.size, cfg.n)))
            self._state_rbf_key = cfg.rbf_key
            c["rbf_resets"] += 1
        self.violation = outside
        if outside is not None:
            c["violations"] += 1
        status = self._law_step(t, q, dq, sample, cfg, effort)
        if status is STEPPED:
            self._finish_step(started_ns)
        return status

    def _supervised(self, t, q, dq, sample, fresh, outside, cfg, effort, started_ns) -> str:
        """One state under the supervisor (module doc): the law inside its domain, recovery outside."""
        c = self.counters
        sup = self.supervisor
        if sup is None:
            sup = self.supervisor = Supervisor(cfg.supervisor, keep_events=64)
        elif sup.config is not cfg.supervisor:
            sup.config = cfg.supervisor
        if fresh:
            sup.restart()                           # a stale gap or a restarted source: a time gap
            self._fresh = True                      # the next engagement is a fresh start
        plan = self.plan
        use = sample if plan is None else with_funnel(sample, t, plan)
        rec = sup.update(t, q, dq, use, ready=self._settled)
        reason = rec.reason
        law = cfg.law
        if reason:
            self.transition = sup.events[-1]
            c["transitions"] += 1
        self.violation = outside
        if outside is not None:
            c["violations"] += 1
        if rec.engage or (rec.mode == TRACKING and self.state is None):
            self._engage(t, q, dq, sample, cfg, reason)
            plan = self.plan
            use = sample if plan is None else with_funnel(sample, t, plan)
        elif self.state is not None and cfg.rbf_key != self._state_rbf_key:
            self.state = dataclasses.replace(self.state, W_hat=np.zeros((law.rbf.size, cfg.n)))
            self._state_rbf_key = cfg.rbf_key
            c["rbf_resets"] += 1
        diag = self.diag
        mode = rec.mode
        if mode == TRACKING:
            status = self._law_step(t, q, dq, use, cfg, effort)
            if status is not STEPPED:
                return status
        else:
            self.state = None
            out = recovery_torque(q, dq, sample, law.model, cfg.torque_limit, cfg.recovery)
            self._settled = out.settled
            tau = out.tau if type(out.tau) is list else out.tau.tolist()
            if not math.isfinite(sum(tau)):
                return self._drop("nonfinite_torque")
            c["recovery_steps"] += 1
            diag.fill(np.nan)
            diag[self._sl_t] = t
            diag[self._sl_q] = q
            diag[self._sl_dq] = dq
            for sl, name in self._sample_slices:
                diag[sl] = getattr(sample, name)
            self.tau[:] = tau
            diag[self._sl_tau] = tau
            diag[self._sl_flags] = _F_RECOVERING + (_F_OUTSIDE if outside is not None else 0.0)
        diag[self._sl_mode] = mode
        diag[self._sl_reason] = reason
        diag[self._sl_use_lo] = use.trk_lo
        diag[self._sl_use_hi] = use.trk_hi
        if plan is not None:                        # the configured funnel beside the one in use
            diag[self._sl_trk_lo] = sample.trk_lo
            diag[self._sl_trk_hi] = sample.trk_hi
        self._finish_step(started_ns)
        return STEPPED

    def _engage(self, t, q, dq, sample, cfg, reason) -> None:
        """Start the law at ``(t, q, dq)``: the funnel re-planned (Remark 10), the estimates restarted.

        At a re-engagement the observer is seeded with the gravity the recovery law was
        compensating, ``D_hat(t0) = -M^-1 G(q0)`` (``xi = q' - D_hat / gamma``, eq. 6; the
        policy ``seed`` of docs/supervisor.md); the first engagement of a fresh start (the first
        state, after a stale gap or a restart of the source) is ``init_state`` as is, counted
        in ``engagements``.
        """
        c = self.counters
        law = cfg.law
        plan = plan_funnel(t, q, law.signals)
        self.plan = plan if np.any(plan.replanned) else None
        use = sample
        if self.plan is not None:
            use = with_funnel(sample, t, self.plan)
            c["funnel_replans"] += 1
            self.replanned = (f"funnel re-planned: t={t:.3f} s, lam {np.round(plan.lam, 3).tolist()} 1/s, "
                              f"excess lo {np.round(plan.c_lo, 4).tolist()}, hi {np.round(plan.c_hi, 4).tolist()} "
                              f"(trk_lo {np.round(use.trk_lo, 4).tolist()}, trk_hi {np.round(use.trk_hi, 4).tolist()}"
                              f" in use at t0)")
        state = init_state(t, q, dq, law, use)
        fresh, self._fresh = self._fresh, False
        if not fresh and law.ftc:
            qa = np.asarray(q, dtype=float)
            d0 = -np.linalg.solve(mass_matrix(law.model, qa), gravity(law.model, qa))
            state = dataclasses.replace(state, xi=np.asarray(dq, dtype=float) - d0 / np.asarray(law.gains["gamma"]))
        self.state = state
        self._state_rbf_key = cfg.rbf_key
        self.outside = None
        if fresh:       # a run of the law from a fresh start (the supervisor counts its re-engagements)
            c["engagements"] += 1

    def _law_step(self, t, q, dq, sample, cfg, effort, flags=_F_ENGAGED) -> str:
        """One step of the paper's law from :attr:`state`: saturated torque and diagnostics."""
        c = self.counters
        law = cfg.law
        diag = self.diag
        applied = None
        if effort is not None and law.options["applied_torque"]:
            applied = effort if type(effort) is list else list(effort)
            if len(applied) != cfg.n or not math.isfinite(sum(applied)):
                applied = None
                c["effort_ignored"] += 1
        tau_cmd, next_state, d = step(t, q, dq, self.state, law, sample, self._joint_out, applied)
        saturated = False
        tau = []
        for x, lim in zip(tau_cmd.tolist(), cfg.torque_limit.tolist()):
            if not math.isfinite(x):
                self.state = None                   # re-initialise at the next state
                return self._drop("nonfinite_torque")
            if x > lim:
                x, saturated = lim, True
            elif x < -lim:
                x, saturated = -lim, True
            tau.append(x)
        self.state = next_state
        if saturated:
            c["saturations"] += 1
            flags += _F_SATURATED
        floored = d["floored"]
        if floored if type(floored) is bool else np.any(floored):
            c["floors"] += 1
            flags += _F_FLOORED
        self.tau[:] = tau
        self._fill_law_diag(d)
        diag[self._sl_t] = t
        diag[self._sl_tau] = tau
        diag[self._sl_w] = d["w_norm"]
        diag[self._sl_flags] = flags
        return STEPPED

    def _finish_step(self, started_ns: int) -> None:
        self.counters["stepped"] += 1
        elapsed_us = (time.perf_counter_ns() - started_ns) * 1e-3
        self.diag[self._sl_us] = elapsed_us
        self.record_time(elapsed_us)

    def _fill_law_diag(self, d: dict) -> None:
        """The law's per-joint fields into the diagnostics buffer.

        The layout holds ``DIAG_JOINT_FIELDS`` as one contiguous block in the
        same order, passed to the step as its ``out``: then there is nothing
        to copy. Otherwise (a layout that is not contiguous) field by field.
        """
        if self._joint_out is not None and d["q"].base is self._joint_out.base:
            return
        for sl, name in self._law_slices:
            self.diag[sl] = d[name]

    # -- timing ------------------------------------------------------------------------------

    def record_time(self, us: float) -> None:
        """Count one step time [us] in the histogram of the whole run (1 us bins)."""
        b = int(us) if us < _TIME_BINS - 1 else _TIME_BINS - 1
        if b < 0:
            b = 0
        self._hist[b] += 1
        self._last_bin = b
        self._n_times += 1
        if us > self._max_time:
            self._max_time = us

    def set_last_time(self, us: float) -> None:
        """Replace the last recorded step time (the node adds its message filling)."""
        if self._last_bin is not None:
            self._hist[self._last_bin] -= 1
            self._n_times -= 1
            self.record_time(us)

    def step_time_stats(self) -> dict:
        """``{"p50", "p99", "max", "n"}`` of the step times [us] (None when empty).

        Percentiles from the 1 us histogram (the middle of the bin holding the
        rank; ~1 us resolution; a percentile past 20 ms reads as the largest
        time), in a fixed time (one cumulative sum of 2 10^4 bins, tens of
        us) however long the run: the stats timer runs on the
        executor's thread, and percentiles of a ring of 2^20 samples blocked
        the 1 kHz loop for 27 ms every second after 17 minutes.
        """
        n = self._n_times
        if n == 0:
            return {"p50": None, "p99": None, "max": None, "n": 0}
        cum = np.cumsum(self._hist)
        p50, p99 = (float(np.searchsorted(cum, q * n, side="left")) + 0.5 for q in (0.5, 0.99))
        return {"p50": round(min(p50, self._max_time), 2), "p99": round(min(p99, self._max_time), 2),
                "max": round(float(self._max_time), 2), "n": int(n)}

    def stats(self) -> dict:
        """The counters, the step-time percentiles and the engagement state (JSON-ready)."""
        c = self.counters
        out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in c.items()}
        out["dropped_total"] = sum(c["dropped"].values())
        out["engaged"] = self.state is not None
        out["stale"] = self.stale
        out["step_us"] = self.step_time_stats()
        out["last_t"] = self.last_t
        out["source"] = self.lock.stats()
        return out


_POS_LO, _POS_HI, _VEL_LO, _VEL_HI = (SAMPLE_FIELDS.index(k) for k in ("pos_lo", "pos_hi", "vel_lo", "vel_hi"))


def _outside(q, dq, sample, joints) -> str | None:
    """Text naming the first joint outside (or on) its position or velocity bound, or None.

    ``q``, ``dq``: lists of floats; ``sample``: a ``arm_scenario.signals.SampleRow``.
    """
    cols = sample.columns
    for kind, x, lo, hi, unit in (("position", q, cols[_POS_LO], cols[_POS_HI], "rad"),
                                  ("velocity", dq, cols[_VEL_LO], cols[_VEL_HI], "rad/s")):
        for i, xi in enumerate(x):
            if not lo[i] < xi < hi[i]:
                return (f"{joints[i]} {kind} {xi:.6g} {unit} is not inside "
                        f"({lo[i]:.6g}, {hi[i]:.6g})")
    return None
