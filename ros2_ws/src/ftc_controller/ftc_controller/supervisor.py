"""Supervisor between the paper's law and the wire: explicit modes, transitions with reasons, counters.

Pure and ROS-free (next to ``loop.py``); any number of joints ``n`` and any
leading batch shape (one run: shape ``()``; offline batches: ``(B,)``).

Modes (:data:`MODES`, the number is what the diagnostics publish)::

    0 waiting     no state yet                                   torque: none
    1 tracking    the paper's law (eqs. 7-18 of [1])             inside its domain only
    2 recovering  core.recovery (bounded PD+ with gravity)       until back inside with a margin
    3 holding     recovery law on the clipped reference (budget  the law disengaged
                  spent) or zero torque (state/bounds unusable)

The law's domain (eq. 3 and Remark 10 of [1]): every position and velocity
strictly inside its bounds -- here with a margin, as a fraction of each
bound's width -- and a tracking funnel that can be met (``core.funnel``
re-plans it at every engagement). Hysteresis: the law is left when a
margin falls below ``exit_margin`` -- now, or ``lookahead`` states on at
the trend of the last two states (measured: the law, driven to a velocity
bound, crossed the 1 % band within one 1 ms step) -- and engaged again only once every
margin is at least ``enter_margin > exit_margin`` for ``dwell`` seconds.

Transitions (:data:`REASONS`; each one is counted, kept as a
:class:`Transition` with a text, and its code is in the step record)::

    waiting    -> tracking    engaged            first state inside with enter_margin
    waiting    -> recovering  start_outside      first state outside (or within enter_margin of a bound)
    tracking   -> recovering  position_bound     a position margin < exit_margin (now or lookahead states on)
    tracking   -> recovering  velocity_bound     a velocity margin < exit_margin (now or lookahead states on)
    tracking   -> recovering  time_gap           no state for > gap_timeout and not inside with enter_margin
    tracking   -> tracking    gap_reengaged      no state for > gap_timeout, inside: the law restarts
    tracking   -> tracking    funnel_left        e1 on/outside the funnel in use: re-engaged, funnel re-planned
    recovering -> tracking    back_inside        every margin >= enter_margin for dwell, recovery settled
    recovering -> holding     recovery_budget    more than max_recoveries in recovery_window
    holding    -> recovering  hold_released      hold_time over (the budget starts again) / state and
                                                 bounds usable again
    any        -> holding     nonfinite_state    q or q' not finite
    any        -> holding     bounds_invalid     a bound not finite or lo >= hi

``engage`` in the record marks the rows where the caller must start the
law again (``init_state``) with a re-planned funnel.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eq. 3, Remark 10.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from arm_scenario.signals import SAMPLE_FIELDS, SampleRow

from .core.funnel import mapped_error

__all__ = ["MODES", "REASONS", "WAITING", "TRACKING", "RECOVERING", "HOLDING", "SupervisorConfig",
           "Transition", "StepRecord", "Supervisor", "margins"]

WAITING, TRACKING, RECOVERING, HOLDING = 0, 1, 2, 3
#: Mode number -> name.
MODES = {WAITING: "waiting", TRACKING: "tracking", RECOVERING: "recovering", HOLDING: "holding"}
#: Reason code -> name (0: no transition this step).
REASONS = {0: "none", 1: "engaged", 2: "start_outside", 3: "position_bound", 4: "velocity_bound",
           5: "time_gap", 6: "gap_reengaged", 7: "funnel_left", 8: "back_inside", 9: "recovery_budget",
           10: "hold_released", 11: "nonfinite_state", 12: "bounds_invalid"}
_R = {name: code for code, name in REASONS.items()}


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of the transitions (module doc); margins are fractions of a bound's width, times in s."""

    exit_margin: float = 0.01
    enter_margin: float = 0.05
    dwell: float = 0.1
    gap_timeout: float = 0.1
    max_recoveries: int = 5
    recovery_window: float = 10.0
    hold_time: float = 1.0
    check_funnel: bool = True
    lookahead: float = 2.0

    def __post_init__(self):
        if not (0.0 <= self.exit_margin < self.enter_margin < 0.5):
            raise ValueError(f"supervisor: need 0 <= exit_margin < enter_margin < 0.5, got "
                             f"exit_margin={self.exit_margin!r}, enter_margin={self.enter_margin!r}")
        for name in ("dwell", "gap_timeout", "recovery_window", "hold_time"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"supervisor.{name}: must be a non-negative number, got {v!r}")
        if int(self.max_recoveries) < 0:
            raise ValueError(f"supervisor.max_recoveries: must be >= 0, got {self.max_recoveries!r}")


@dataclass(frozen=True)
class Transition:
    """One mode change: time, batch index (``()`` for one run), from/to mode, reason code and text."""

    t: float
    index: tuple
    src: int
    dst: int
    reason: int
    detail: str

    def __str__(self):
        where = f" run {self.index}" if self.index else ""
        return (f"t={self.t:.3f}{where}: {MODES[self.src]} -> {MODES[self.dst]} ({REASONS[self.reason]}: "
                f"{self.detail})")


@dataclass
class StepRecord:
    """What one :meth:`Supervisor.update` decided (arrays of the batch shape).

    ``mode`` (number, :data:`MODES`), ``reason`` (code of this step's
    transition, 0 none), ``engage`` (start the law again here),
    ``pos_margin``, ``vel_margin`` (smallest margin over the joints, fraction of width).
    """

    mode: np.ndarray
    reason: np.ndarray
    engage: np.ndarray
    pos_margin: np.ndarray
    vel_margin: np.ndarray


def margins(x, lo, hi):
    """Per-joint margin ``min(x - lo, hi - x) / (hi - lo)`` (``(..., n)``; < 0 outside, nan if not finite)."""
    x, lo, hi = (np.asarray(v, dtype=float) for v in (x, lo, hi))
    with np.errstate(all="ignore"):
        return _margins(x, lo, hi)


def _margins(x, lo, hi):
    """:func:`margins` of arrays (the caller ignores the floating-point warnings)."""
    return np.minimum(x - lo, hi - x) / (hi - lo)


def _f(sample, name):
    return np.asarray(getattr(sample, name), dtype=float)


class Supervisor:
    """The mode machine (module doc) for runs of batch shape ``shape``.

    ``update(t, q, dq, sample)`` once per state; ``sample`` carries the
    bounds at ``t`` and the tracking funnel *in use* (``trk_lo``, ``trk_hi``).
    Counters: :attr:`transitions` (per reason code), :attr:`recoveries`,
    :attr:`engagements`, per-mode step counts and time; :attr:`events` keeps
    the last ``keep_events`` transitions.
    """

    def __init__(self, config: SupervisorConfig = SupervisorConfig(), shape=(), keep_events: int = 1000):
        self.config = config
        self.shape = tuple(shape)
        self.transitions = {code: 0 for code in REASONS if code}
        self.events = deque(maxlen=keep_events)
        self.recovery_times = [deque() for _ in range(int(np.prod(self.shape, dtype=int)))]
        if not self.shape:
            # one run (the node): plain Python numbers, the float path of :meth:`update`
            nan = math.nan
            self.mode, self.t_last, self.q_last, self.dq_last = WAITING, nan, None, None
            self.inside_since, self.mode_since, self.hold_cause = nan, nan, 0
            self.recoveries, self.engagements = 0, 0
            self.steps = {m: 0 for m in MODES}
            self.time = {m: 0.0 for m in MODES}
            return
        self.mode = np.full(self.shape, WAITING, dtype=np.int64)
        self.t_last = np.full(self.shape, np.nan)
        self.q_last = np.full(self.shape + (1,), np.nan)
        self.dq_last = np.full(self.shape + (1,), np.nan)
        self.inside_since = np.full(self.shape, np.nan)   # first time of the current run of states inside
        self.mode_since = np.full(self.shape, np.nan)
        self.hold_cause = np.zeros(self.shape, dtype=np.int64)
        self.recoveries = np.zeros(self.shape, dtype=np.int64)
        self.engagements = np.zeros(self.shape, dtype=np.int64)
        self.steps = {m: np.zeros(self.shape, dtype=np.int64) for m in MODES}
        self.time = {m: np.zeros(self.shape) for m in MODES}

    # ------------------------------------------------------------------ the transition function
    def update(self, t, q, dq, sample, active=None, ready=None) -> StepRecord:
        """Decide the mode for the state ``(q, dq)`` at ``t`` (module doc); returns the :class:`StepRecord`.

        ``active`` (batch shape, default all): the runs that got a state at ``t``;
        the others are left as they are (an outage: no state, no decision).
        ``ready`` (batch shape, default all): the recovery law has settled (the
        caller's judgement, e.g. near its target); a hand-over needs it as well.
        """
        if not self.shape:
            return self._update_one(float(t), q, dq, sample, True if active is None else bool(active),
                                    True if ready is None else bool(ready))
        cfg = self.config
        act = np.ones(self.shape, dtype=bool) if active is None else np.broadcast_to(np.asarray(active, bool),
                                                                                     self.shape)
        t = float(t)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        pl, ph, vl, vh = (_f(sample, k) for k in ("pos_lo", "pos_hi", "vel_lo", "vel_hi"))
        finite = np.all(np.isfinite(q) & np.isfinite(dq), axis=-1)
        valid = np.all(np.isfinite(pl) & np.isfinite(ph) & np.isfinite(vl) & np.isfinite(vh)
                       & (pl < ph) & (vl < vh), axis=-1)
        valid = np.broadcast_to(valid, self.shape)
        # the margins now and ``lookahead`` states on, extrapolated from the last state (the law's trend)
        k = cfg.lookahead
        fresh = (np.isnan(self.t_last) | ((t - self.t_last) > cfg.gap_timeout))[..., None]
        with np.errstate(all="ignore"):
            mp = np.min(_margins(q, pl, ph), axis=-1)
            mv = np.min(_margins(dq, vl, vh), axis=-1)
            q_ahead = np.where(fresh, q, q + k * (q - self.q_last))
            dq_ahead = np.where(fresh, dq, dq + k * (dq - self.dq_last))
            mp_ahead = np.minimum(mp, np.min(_margins(q_ahead, pl, ph), axis=-1))
            mv_ahead = np.minimum(mv, np.min(_margins(dq_ahead, vl, vh), axis=-1))
        mp = np.where(finite & valid, mp, -np.inf)
        mv = np.where(finite & valid, mv, -np.inf)
        m_all = np.minimum(mp, mv)
        inside_enter = m_all >= cfg.enter_margin
        self.inside_since = np.where(act, np.where(inside_enter, np.where(np.isnan(self.inside_since), t,
                                                                            self.inside_since), np.nan),
                                     self.inside_since)
        dwelt = inside_enter & (t - self.inside_since >= cfg.dwell - 1e-12)
        gap = (t - self.t_last) > cfg.gap_timeout          # nan (first state) compares False

        if cfg.check_funnel:
            e1 = mapped_error(q, _f(sample, "yd"), pl, ph)
            tl, th = _f(sample, "trk_lo"), _f(sample, "trk_hi")
            funnel_out = np.any(~((e1 > tl) & (e1 < th)), axis=-1)
        else:
            funnel_out = np.zeros(self.shape, dtype=bool)

        mode = self.mode
        new = mode.copy()
        reason = np.zeros(self.shape, dtype=np.int64)
        engage = np.zeros(self.shape, dtype=bool)
        free = act.copy()                   # the runs no condition has decided yet

        settled = np.ones(self.shape, dtype=bool) if ready is None else np.broadcast_to(np.asarray(ready, bool),
                                                                                        self.shape)
        usable = finite & valid
        rc = (mode == RECOVERING) & usable & dwelt & settled
        over = np.zeros(self.shape, dtype=bool)
        if np.any(rc):
            for idx in zip(*np.nonzero(rc)):
                over[idx] = self._over_budget(self._flat(idx), t)
        released = np.where(self.hold_cause == _R["recovery_budget"], t - self.mode_since >= cfg.hold_time, True)
        for mask, dst, why, eng in _table(cfg, mode, finite, valid, self.hold_cause, inside_enter, gap, mp_ahead,
                                          mv_ahead, funnel_out, rc, over, released, np.logical_not):
            hit = mask & free               # the first condition that holds decides a run's step
            if hit.any():
                new[hit] = dst
                reason[hit] = _R[why]
                engage[hit] = eng
                free &= ~hit
        for idx in zip(*np.nonzero(reason == _R["hold_released"])):
            self.recovery_times[self._flat(idx)].clear()   # a hold spends the budget

        changed = reason != 0
        if np.any(changed):
            self._record(t, mode, new, reason, q, dq, pl, ph, vl, vh, mp, mv)
        # bookkeeping
        dt_last = np.where(np.isnan(self.t_last) | ~act | gap, 0.0, t - self.t_last)   # an outage counts in no mode
        for m in MODES:
            # the time since the last state is counted in the mode that was in force over it
            # (a mode no run is in gets + 0)
            was = mode == m
            if was.any():
                self.time[m] += np.where(was, dt_last, 0.0)
            now = (new == m) & act
            if now.any():
                self.steps[m] += now
        self.mode_since = np.where(changed & (new != mode) | np.isnan(self.mode_since), t, self.mode_since)
        self.hold_cause = np.where(new == HOLDING, np.where(changed, reason, self.hold_cause), 0)
        self.mode = new
        self.t_last = np.where(act, t, self.t_last)
        self.q_last = np.where(act[..., None], q, self.q_last)
        self.dq_last = np.where(act[..., None], dq, self.dq_last)
        return StepRecord(mode=new.copy(), reason=reason, engage=engage, pos_margin=mp, vel_margin=mv)


    def restart(self) -> None:
        """The next state comes after a gap (a stale input, a restarted source): decided as a ``time_gap``."""
        if not self.shape:
            if self.t_last == self.t_last:
                self.t_last = -math.inf
        else:
            self.t_last = np.where(np.isnan(self.t_last), np.nan, -np.inf)

    def _over_budget(self, flat: int, t: float) -> bool:
        """More than ``max_recoveries`` recoveries within ``recovery_window`` (the window slides to ``t``)."""
        times = self.recovery_times[flat]
        while times and t - times[0] > self.config.recovery_window:
            times.popleft()
        return len(times) > self.config.max_recoveries

    def _update_one(self, t, q, dq, sample, act, ready) -> StepRecord:
        """:meth:`update` of one run (shape ``()``) in Python floats: the node's 1 kHz path.

        The same conditions as the batch path, joint by joint, and the same
        transition table (:func:`_table`); the record holds plain numbers.
        """
        cfg = self.config
        q = q.tolist() if hasattr(q, "tolist") else list(q)
        dq = dq.tolist() if hasattr(dq, "tolist") else list(dq)
        if type(sample) is SampleRow:
            c = sample.columns
            yd, pl, ph, vl, vh, tl, th = c[0], c[2], c[3], c[6], c[7], c[10], c[11]
        else:
            yd, pl, ph, vl, vh, tl, th = (np.asarray(getattr(sample, k), dtype=float).tolist()
                                          for k in ("yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi"))
        mode = self.mode
        if not act:
            return StepRecord(mode=mode, reason=0, engage=False, pos_margin=math.nan, vel_margin=math.nan)
        t_last = self.t_last
        gap = t - t_last > cfg.gap_timeout
        fresh = not (t - t_last <= cfg.gap_timeout)                # nan (first state) is fresh
        k = cfg.lookahead
        q_last, dq_last = (q, dq) if fresh else (self.q_last, self.dq_last)
        finite = valid = True
        funnel_out = False
        mp = mv = mp_ahead = mv_ahead = math.inf
        isfinite, log = math.isfinite, math.log
        # one pass over the joints: margins now and lookahead states on, the funnel (module doc)
        for x, v, x0, v0, r, lo, hi, vlo, vhi, a, b in zip(q, dq, q_last, dq_last, yd, pl, ph, vl, vh, tl, th):
            if not (isfinite(x) and isfinite(v)):
                finite = False
            if not (isfinite(lo) and isfinite(hi) and isfinite(vlo) and isfinite(vhi) and lo < hi and vlo < vhi):
                valid = False
                continue
            # each margin min(below, above) / width; ``d1 if d1 < d0 else d0`` is min(d0, d1), without a call
            w, wv = hi - lo, vhi - vlo
            d0, d1 = x - lo, hi - x
            m = (d1 if d1 < d0 else d0) / w
            mp = m if m < mp else mp
            d0, d1 = v - vlo, vhi - v
            m = (d1 if d1 < d0 else d0) / wv
            mv = m if m < mv else mv
            xa, va = x + k * (x - x0), v + k * (v - v0)
            d0, d1 = xa - lo, hi - xa
            m = (d1 if d1 < d0 else d0) / w
            mp_ahead = m if m < mp_ahead else mp_ahead
            d0, d1 = va - vlo, vhi - va
            m = (d1 if d1 < d0 else d0) / wv
            mv_ahead = m if m < mv_ahead else mv_ahead
            if cfg.check_funnel and not funnel_out:
                if not (lo < x < hi and lo < r < hi):
                    funnel_out = True
                elif not (a < log((x - lo) / (hi - x)) - log((r - lo) / (hi - r)) < b):
                    funnel_out = True
        mp_ahead, mv_ahead = min(mp, mp_ahead), min(mv, mv_ahead)
        if not (finite and valid):
            mp = mv = -math.inf
        inside_enter = min(mp, mv) >= cfg.enter_margin
        if inside_enter:
            if self.inside_since != self.inside_since:
                self.inside_since = t
        else:
            self.inside_since = math.nan
        dwelt = inside_enter and (t - self.inside_since >= cfg.dwell - 1e-12)
        rc = mode == RECOVERING and finite and valid and dwelt and ready
        over = rc and self._over_budget(0, t)
        released = (t - self.mode_since >= cfg.hold_time) if self.hold_cause == _R["recovery_budget"] else True
        new, reason, engage = mode, 0, False
        for mask, dst, why, eng in _table(cfg, mode, finite, valid, self.hold_cause, inside_enter, gap,
                                          mp_ahead, mv_ahead, funnel_out, rc, over, released, _not):
            if mask:
                new, reason, engage = dst, _R[why], eng
                break
        if reason == _R["hold_released"]:
            self.recovery_times[0].clear()
        if reason:
            self.transitions[reason] += 1
            if new == RECOVERING and mode != RECOVERING:
                self.recoveries += 1
                self.recovery_times[0].append(t)
            if new == TRACKING:
                self.engagements += 1
            a = np.asarray
            self.events.append(Transition(t, (), mode, new, reason,
                                          _detail(reason, (), a(q), a(dq), a(pl), a(ph), a(vl), a(vh), a(mp),
                                                  a(mv))))
        dt_last = 0.0 if (self.t_last != self.t_last or gap) else t - self.t_last
        self.time[mode] += dt_last
        self.steps[new] += 1
        if (reason and new != mode) or self.mode_since != self.mode_since:
            self.mode_since = t
        self.hold_cause = (reason if reason else self.hold_cause) if new == HOLDING else 0
        self.mode = new
        self.t_last, self.q_last, self.dq_last = t, q, dq
        return StepRecord(mode=new, reason=reason, engage=engage, pos_margin=mp, vel_margin=mv)

    # ------------------------------------------------------------------ bookkeeping
    def _flat(self, idx) -> int:
        return int(np.ravel_multi_index(idx, self.shape)) if self.shape else 0

    def _record(self, t, src, dst, reason, q, dq, pl, ph, vl, vh, mp, mv):
        for idx in (zip(*np.nonzero(reason)) if self.shape else [()]):
            code = int(reason[idx])
            self.transitions[code] += 1
            if dst[idx] == RECOVERING and src[idx] != RECOVERING:
                self.recoveries[idx] += 1
                self.recovery_times[self._flat(idx)].append(t)
            if dst[idx] == TRACKING:
                self.engagements[idx] += 1
            self.events.append(Transition(t, tuple(int(i) for i in idx), int(src[idx]), int(dst[idx]), code,
                                          _detail(code, idx, q, dq, pl, ph, vl, vh, mp, mv)))

    def summary(self) -> dict:
        """Run summary: steps and time per mode, transitions per reason, recoveries, engagements.

        Totals over the batch (one run: its own numbers), JSON-ready.
        """
        return {
            "modes": {MODES[m]: {"steps": int(np.sum(self.steps[m])), "time_s": float(np.sum(self.time[m]))}
                      for m in MODES},
            "transitions": {REASONS[c]: n for c, n in self.transitions.items() if n},
            "recoveries": int(np.sum(self.recoveries)),
            "engagements": int(np.sum(self.engagements)),
            "mode": MODES[int(self.mode)] if not self.shape else None,
        }


def _detail(code, idx, q, dq, pl, ph, vl, vh, mp, mv) -> str:
    """A short text for the log: which joint and bound, the value and the margin."""
    pick = lambda a: np.broadcast_to(a, q.shape)[idx]     # noqa: E731
    if code in (_R["position_bound"], _R["start_outside"], _R["time_gap"], _R["velocity_bound"]):
        use_vel = code == _R["velocity_bound"] or (code != _R["position_bound"] and mv[idx] < mp[idx])
        x, lo, hi = (pick(dq), pick(vl), pick(vh)) if use_vel else (pick(q), pick(pl), pick(ph))
        j = int(np.argmin(margins(x, lo, hi)))
        kind = "velocity" if use_vel else "position"
        margin = float(mv[idx] if use_vel else mp[idx])
        return f"joint {j + 1} {kind} {x[j]:.4g} in ({lo[j]:.4g}, {hi[j]:.4g}), margin {margin:.3g}"
    if code in (_R["nonfinite_state"],):
        return "q or dq not finite"
    if code in (_R["bounds_invalid"],):
        return "a bound is not finite or lo >= hi"
    return f"margins: position {float(mp[idx]):.3g}, velocity {float(mv[idx]):.3g}"


assert SAMPLE_FIELDS[:4] == ("yd", "yd_dot", "pos_lo", "pos_hi") and SAMPLE_FIELDS[6:8] == ("vel_lo", "vel_hi") \
    and SAMPLE_FIELDS[10:12] == ("trk_lo", "trk_hi")    # the columns _update_one reads by index


def _not(x: bool) -> bool:
    return not x


def _table(cfg, mode, finite, valid, hold_cause, inside_enter, gap, mp_ahead, mv_ahead, funnel_out, rc, over,
           released, neg):
    """The transitions in priority order: ``(condition, destination, reason, engage)`` (module doc).

    The conditions are Python bools (one run) or boolean arrays of the batch
    shape; ``neg`` is the matching negation. The first condition that holds
    decides a run's step.
    """
    usable = finite & valid
    w = (mode == WAITING) & usable
    tr = (mode == TRACKING) & usable
    return (
        (neg(finite) & (hold_cause != _R["nonfinite_state"]), HOLDING, "nonfinite_state", False),
        (neg(valid) & finite & (hold_cause != _R["bounds_invalid"]), HOLDING, "bounds_invalid", False),
        (w & inside_enter, TRACKING, "engaged", True),
        (w, RECOVERING, "start_outside", False),
        (tr & gap & inside_enter, TRACKING, "gap_reengaged", True),
        (tr & gap, RECOVERING, "time_gap", False),
        (tr & (mp_ahead < cfg.exit_margin), RECOVERING, "position_bound", False),
        (tr & (mv_ahead < cfg.exit_margin), RECOVERING, "velocity_bound", False),
        (tr & funnel_out, TRACKING, "funnel_left", True),
        (rc & over, HOLDING, "recovery_budget", False),
        (rc, TRACKING, "back_inside", True),
        ((mode == HOLDING) & usable & released, RECOVERING, "hold_released", False),
    )
