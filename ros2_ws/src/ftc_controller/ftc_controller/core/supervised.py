"""Offline supervised simulation: supervisor + the paper's law + recovery law on the model plant, with faults.

Per control period ``dt`` and run (batched over ``B`` runs)::

    controller running?   outage: t_f <= t < t_f + L  -> no state, no decision, no new torque
    sample   = signals(t) with the funnel in use (core.funnel.with_funnel)
    record   = Supervisor.update(t, q, q', sample)          mode, reason, engage
    engage   -> funnel re-planned at t (core.funnel.plan_funnel), law state restarted (init_state)
    tau      = law.step (tracking) | recovery_torque (recovering, holding) | 0 (state unusable)
    actuator = clip(tau, -torque_limit, torque_limit); during an outage the last torque is held for
               ``hold`` seconds (the simulator's command timeout), then zero
    plant    = core.offline.plant_period (RK4 model of Section 4 of [1]; for a robot: scenario the
               model's forward dynamics, core.offline.plant_period_model), the scenario's d(t)

Estimates at a re-engagement (``estimates``): ``"restart"`` (``init_state``:
``W_hat = 0``, ``D_hat = 0``) or ``"keep"`` (the weights ``W_hat`` learned
before are kept, the observer, filters and compensators restart) or ``"seed"`` (restart,
with the observer started at ``D_hat(t0) = -M^-1 G(q0)``: the gravity the recovery law was
compensating, so the hand-over is bumpless; the model's ``G`` enters only this initial value,
the observer of eq. 6 then runs as printed). The first engagement from ``waiting`` always
uses ``init_state`` as it is (the paper's start is unchanged).

Evaluation. One run (``B = 1``, float gains) is stepped as the controller node steps it
(``ftc_controller.loop.ControlLoop``): the supervisor, the law and the recovery law on their
single-run paths in plain floats, the plant by ``core.offline.plant_period_floats`` (about ten
times cheaper than numpy on ``(1, n)`` arrays); a batch on ``(B, n)`` arrays. Both take the time
signals as rows of one vectorised evaluation on the time grid and call the same functions, which
give the same numbers on floats and on arrays; one run also carries ``W_hat`` in the C order that
:func:`_select_state` gives a batch's (the order of the sum in ``W_hat^T phi``, eq. 4, follows the
memory layout), so a run gives the same numbers alone and in a batch
(``test_core_supervised_paths``). The metrics are evaluated a block of steps at a time
(:class:`_Measures`), element by element as at each step, the IAE added in step order.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from arm_scenario import metrics as _metrics
from .funnel import FunnelPlan, configured, mapped_error, plan_funnel, with_funnel
from .law import init_state, make_config, step
from .offline import (plant_params, plant_period, plant_period_floats, plant_period_model,
                      scenario_model)
from .rbf import layout_from_spec
from .recovery import RecoveryGains, braking_decel, recovery_torque
from arm_scenario.model import ArmModel, gravity, mass_matrix
from arm_scenario.signals import SAMPLE_FIELDS, SampleRow
from ..supervisor import HOLDING, REASONS, RECOVERING, TRACKING, Supervisor, SupervisorConfig

REASON_CODES = {name: code for code, name in REASONS.items()}

__all__ = ["Faults", "SupervisedResult", "simulate_supervised", "json_metrics", "ESTIMATES"]

#: Policies for the law's estimates at a re-engagement.
ESTIMATES = ("restart", "keep", "seed")


@dataclass
class Faults:
    """Controller outages per run: starts ``start`` [s] (nan: none) and lengths ``length`` [s] (``(B,)`` or float).

    ``hold``: how long the actuator keeps the last torque before it goes to zero [s].
    """

    start: object = math.nan
    length: object = 0.0
    hold: float = 0.1


@dataclass
class SupervisedResult:
    """``metrics``: per-run arrays (see :func:`simulate_supervised`); ``summary``: the supervisor's
    summary; ``trace``: per-step arrays ``(T, B, ...)`` when recorded; ``events``: the transitions."""

    metrics: dict
    summary: dict
    trace: dict
    events: list
    settings: dict


#: Steps whose metrics are evaluated at once (:class:`_Measures`).
_CHUNK = 1000

_ENGAGED = REASON_CODES["engaged"]


@dataclass(frozen=True)
class _Run:
    """What every step reads, set up once by :func:`simulate_supervised`."""

    config: object              # core.law.LawConfig
    signals: object             # the scenario's TimeSignals (re-planned funnels)
    grid: object                # Sample of the time signals on t_grid (fields (T, n))
    t_grid: np.ndarray          # (T,) [s]
    d: np.ndarray               # the disturbance at the half sub-steps, (2 substeps T + 1, n)
    P: tuple | None             # core.offline.plant_params of the two-link plant (None: a robot's)
    h: float                    # RK4 sub-step [s]
    substeps: int
    L: np.ndarray               # actuator limit (n,) [N m]
    f_start: np.ndarray         # outages (B,) [s]
    f_end: np.ndarray
    hold: float
    supervisor: SupervisorConfig
    recovery: RecoveryGains
    estimates: str
    funnel: dict

    def disturbance(self, k):
        """The rows of :attr:`d` over control period ``k`` (``2 substeps + 1``)."""
        S2 = 2 * self.substeps
        return self.d[S2 * k:S2 * (k + 1) + 1]


def _select_state(mask, new, old):
    """The law state of ``new`` on the runs of ``mask`` (``(B,)``), of ``old`` elsewhere.

    A fresh state (``init_state``) has no ``xi_rate``: its runs get a zero rate (no
    elapsed-time correction of the observer at its first step).
    """
    out = {}
    for f in ("W_hat", "xi", "zeta1", "zeta2", "a_d", "xi_rate", "tau_prev", "m_prev"):
        a, b = getattr(old, f), getattr(new, f)
        if a is None and b is None:
            out[f] = None
            continue
        ref = np.asarray(a if a is not None else b, dtype=float)
        a = np.zeros_like(ref) if a is None else np.asarray(a, dtype=float)
        b = np.zeros_like(ref) if b is None else np.asarray(b, dtype=float)
        m = mask.reshape(mask.shape + (1,) * (ref.ndim - 1))
        out[f] = np.where(m, b, a)
    return dataclasses.replace(old, t=new.t if new.t is not None else old.t, **out)


def _plan_rows(plan: FunnelPlan, rows, t, q, signals, options) -> tuple:
    """``plan`` with the runs ``rows`` re-planned at ``t`` from ``q[rows]``; and which of them got an excess."""
    sub = plan_funnel(np.full(rows.size, t), q[rows], signals, **options)
    fields = {}
    for f in ("t0", "lam", "c_lo", "c_hi"):
        arr = np.array(getattr(plan, f), dtype=float)
        arr[rows] = getattr(sub, f)
        fields[f] = arr
    return FunnelPlan(**fields), np.any(sub.replanned, axis=-1)


def _engaged_state(t, q, dq, sample, reengaged, old, run: _Run):
    """The law's state at an engagement at ``t`` (module doc, ``estimates``).

    ``init_state``; where ``reengaged`` (not the first engagement from ``waiting``) under
    ``"seed"`` the observer starts at ``D_hat = -M^-1 G(q)``; under ``"keep"`` the weights of
    ``old`` (the state before) are kept. One run (lists, a bool) or a batch (``(B, n)``, ``(B,)``).
    """
    config = run.config
    fresh = init_state(t, q, dq, config, sample=sample)
    if run.estimates == "seed" and np.any(reengaged) and config.ftc:
        # D_hat = gamma (dq - xi) (eq. 6): xi = dq - D_hat0 / gamma
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        d0 = -np.linalg.solve(mass_matrix(config.model, q), gravity(config.model, q)[..., None])[..., 0]
        xi_seed = dq - d0 / np.asarray(config.gains["gamma"], dtype=float)
        fresh.xi = np.where(np.asarray(reengaged)[..., None], xi_seed, fresh.xi)
    if run.estimates == "keep" and old is not None:
        fresh.W_hat = np.asarray(old.W_hat).copy()
    return fresh


def _last_time(hit, t, last):
    """Per run, ``t`` of the last step (row of ``hit`` ``(c, B)``) where ``hit`` holds; ``last`` where none does."""
    k = hit.shape[0] - 1 - np.argmax(hit[::-1], axis=0)
    return np.where(np.any(hit, axis=0), t[k], last)


class _Measures:
    """The metrics of :func:`simulate_supervised` (and its trace) from each step's state and applied torque.

    :meth:`add` keeps the state at ``t_k`` and the torque applied over the period after it; each
    block of ``chunk`` steps (the whole run when the trace is kept) is evaluated at once against
    the configured bounds of its steps, element by element as at each step; the IAE is added up
    in step order.
    """

    _BOUNDS = ("yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")

    def __init__(self, run: _Run, B, n, inside_margin, record, chunk=_CHUNK):
        T = run.t_grid.size
        self.run, self.T, self.wm = run, T, inside_margin
        self.bounds = [np.asarray(getattr(run.grid, f)) for f in self._BOUNDS]
        self.size = T if record else min(T, chunk)
        self.q, self.dq, self.tau = (np.empty((self.size, B, n)) for _ in range(3))
        self.trace = {}
        if record:
            self.trace = {"q": self.q, "dq": self.dq, "tau": self.tau, "mode": np.empty((T, B), dtype=np.int64),
                          "reason": np.empty((T, B), dtype=np.int64), "e1": np.empty((T, B, n)),
                          "trk_lo": np.empty((T, B, n)), "trk_hi": np.empty((T, B, n)),
                          "trk_cfg_lo": np.array(run.grid.trk_lo), "trk_cfg_hi": np.array(run.grid.trk_hi)}
        self.k0 = 0                                      # the first step not evaluated yet
        self.iae = np.zeros(B)
        self.viol = {k: np.zeros(B, dtype=np.int64) for k in ("position", "velocity", "tracking")}
        self.max_tau = np.zeros((B, n))
        self.last_out = np.full(B, np.nan)               # last time outside (after the fault's end)
        self.last_off_funnel = np.full(B, np.nan)        # last time outside the configured funnel
        self.max_exc = np.zeros(B)

    def add(self, k, q, dq, applied, mode, reason, use):
        """Step ``k``: the state ``(q, dq)`` at ``t_k``, the torque applied after it; mode, reason, the sample in use."""
        i = k % self.size
        self.q[i] = q
        self.dq[i] = dq
        self.tau[i] = applied
        if self.trace:
            tr = self.trace
            tr["mode"][k] = mode
            tr["reason"][k] = reason
            tr["trk_lo"][k] = use.trk_lo
            tr["trk_hi"][k] = use.trk_hi
        if i == self.size - 1 or k == self.T - 1:
            self._evaluate(k + 1)

    def _evaluate(self, k1):
        """The metrics of the steps ``k0 .. k1 - 1`` (module doc of :func:`simulate_supervised`)."""
        k0, run = self.k0, self.run
        i0 = k0 % self.size
        q, dq, tau = (a[i0:i0 + k1 - k0] for a in (self.q, self.dq, self.tau))
        yd, pl, ph, vl, vh, tl, th = (b[k0:k1, None] for b in self.bounds)     # (c, 1, n)
        t = run.t_grid[k0:k1, None]                                            # (c, 1)
        out_p = np.any((q <= pl) | (q >= ph), axis=-1)
        out_v = np.any((dq <= vl) | (dq >= vh), axis=-1)
        e1 = mapped_error(q, yd, pl, ph)
        out_f = np.any(~((e1 > tl) & (e1 < th)), axis=-1)
        self.viol["position"] += np.sum(out_p, axis=0)
        self.viol["velocity"] += np.sum(out_v, axis=0)
        self.viol["tracking"] += np.sum(out_f, axis=0)
        wm = self.wm
        wp, wv = ph - pl, vh - vl
        not_in = np.any((q <= pl + wm * wp) | (q >= ph - wm * wp) | (dq <= vl + wm * wv)
                        | (dq >= vh - wm * wv), axis=-1)
        self.last_out = _last_time(not_in & (t >= run.f_end) | not_in & np.isnan(run.f_start), t[:, 0],
                                   self.last_out)
        self.last_off_funnel = _last_time(out_f, t[:, 0], self.last_off_funnel)
        self.max_exc = np.maximum(self.max_exc, np.max(np.maximum(pl - q, q - ph), axis=(0, 2)))
        step_iae = np.sum(np.abs(q - yd), axis=-1) * run.config.dt
        self.iae = np.add.accumulate(np.concatenate((self.iae[None], step_iae)), axis=0)[-1]
        self.max_tau = np.maximum(self.max_tau, np.max(np.abs(tau), axis=0))
        if self.trace:
            self.trace["e1"][k0:k1] = e1
        self.k0 = k1


def _run_batch(run: _Run, q, dq, measures: _Measures):
    """``B`` runs on ``(B, n)`` arrays (module doc); returns the supervisor and the re-plans per run."""
    B, n = q.shape
    config, grid, L, f_start = run.config, run.grid, run.L, run.f_start
    sup = Supervisor(run.supervisor, shape=(B,))
    plan = configured((B,), n)
    excess = False                          # the plan in use has an excess on some run
    state = None
    last_tau = np.zeros((B, n))
    settled = np.zeros(B, dtype=bool)       # the recovery law settled at the last step it ran
    replans = np.zeros(B, dtype=np.int64)
    for k, t in enumerate(run.t_grid):
        s_cfg = grid[k]
        running = ~((f_start <= t) & (t < run.f_end))
        s_use = with_funnel(s_cfg, t, plan) if excess else s_cfg
        rec = sup.update(t, q, dq, s_use, active=running, ready=settled)
        eng = rec.engage
        if np.any(eng):
            rows = np.nonzero(eng)[0]
            plan, got = _plan_rows(plan, rows, t, q, run.signals, run.funnel)
            replans[rows] += got
            excess = bool(np.any(plan.replanned))
            s_use = with_funnel(s_cfg, t, plan)
            fresh = _engaged_state(t, q, dq, s_use, eng & (rec.reason != _ENGAGED), state, run)
            state = fresh if state is None else _select_state(eng, fresh, state)
        mode = rec.mode
        tau = np.zeros((B, n))
        tracking = (mode == TRACKING) & running      # an outage freezes the law
        if state is not None and np.any(tracking):
            tau_law, nxt, _ = step(t, q, dq, state, config, sample=s_use)
            state = _select_state(tracking, nxt, state)
            tau = np.where(tracking[:, None], tau_law, tau)
        rec_rows = (mode == RECOVERING) | (mode == HOLDING)
        if np.any(rec_rows):
            out = recovery_torque(q, dq, s_cfg, config.model, L, run.recovery)
            ok = np.all(np.isfinite(q) & np.isfinite(dq), axis=-1)
            tau = np.where((rec_rows & ok)[:, None], out.tau, tau)
            settled = np.where(running, out.settled, settled)
        tau = np.clip(np.nan_to_num(tau), -L, L)
        held = ~running & (t < f_start + run.hold)
        applied = np.where(running[:, None], tau, np.where(held[:, None], last_tau, 0.0))
        last_tau = np.where(running[:, None], tau, last_tau)
        measures.add(k, q, dq, applied, mode, rec.reason, s_use)
        d_k = run.disturbance(k)[:, None]
        q, dq = (plant_period(run.P, q, dq, applied, d_k, run.h) if run.P is not None
                 else plant_period_model(config.model, q, dq, applied, d_k, run.h))
    return sup, replans


def _run_one(run: _Run, q, dq, measures: _Measures):
    """One run in plain floats, as ``ControlLoop`` steps it (module doc): :func:`_run_batch` for ``B = 1``."""
    config, L = run.config, run.L
    limit = L.tolist()
    block = np.stack([np.asarray(getattr(run.grid, f)) for f in SAMPLE_FIELDS], axis=1)   # (T, 14, n)
    d = run.d.tolist()
    S2 = 2 * run.substeps
    f_start, f_end = float(run.f_start[0]), float(run.f_end[0])
    hold_end = f_start + run.hold
    q, dq = q[0].tolist(), dq[0].tolist()
    sup = Supervisor(run.supervisor)
    plan = None                             # the configured funnel, or the re-planned one with its excess
    state = None
    zero = [0.0] * len(q)
    last_tau = zero
    settled = False                         # the recovery law settled at the last step it ran
    replans = 0
    for k, t in enumerate(run.t_grid.tolist()):
        s_cfg = SampleRow(block[k].tolist())
        running = not (f_start <= t < f_end)
        s_use = s_cfg if plan is None else with_funnel(s_cfg, t, plan)
        rec = sup.update(t, q, dq, s_use, active=running, ready=settled)
        if rec.engage:
            plan = plan_funnel(t, np.array(q), run.signals, **run.funnel)
            if np.any(plan.replanned):
                replans += 1
            else:
                plan = None
            s_use = with_funnel(s_cfg, t, plan)
            state = _engaged_state(t, q, dq, s_use, rec.reason != _ENGAGED, state, run)
        mode = rec.mode
        tau = zero
        if mode == TRACKING and running and state is not None:    # an outage freezes the law
            tau_law, state, _ = step(t, q, dq, state, config, sample=s_use)
            # W_hat in the C order _select_state gives a batch's: the same order of the sum in
            # W_hat^T phi (eq. 4), so that one run is the batch of one to the bit (module doc)
            state.W_hat = np.ascontiguousarray(state.W_hat)
            tau = tau_law.tolist()
        elif mode == RECOVERING or mode == HOLDING:
            out = recovery_torque(q, dq, s_cfg, config.model, L, run.recovery)
            if all(map(math.isfinite, q + dq)):
                tau = out.tau if type(out.tau) is list else out.tau.tolist()
            if running:
                settled = bool(out.settled)
        # np.clip(np.nan_to_num(tau), -L, L) in floats
        tau = [min(max(0.0 if x != x else x, -lim), lim) for x, lim in zip(tau, limit)]
        if running:
            applied = last_tau = tau
        else:
            applied = last_tau if t < hold_end else zero
        measures.add(k, q, dq, applied, mode, rec.reason, s_use)
        x, finite = plant_period_floats(run.P, (*q, *dq), *applied, d[S2 * k:S2 * (k + 1) + 1], run.h)
        if finite:
            q, dq = [x[0], x[1]], [x[2], x[3]]
        else:                               # inf/nan as the arrays carry them
            qa, dqa = plant_period(run.P, np.array([q]), np.array([dq]), np.array([applied]),
                                   run.disturbance(k)[:, None], run.h)
            q, dq = qa[0].tolist(), dqa[0].tolist()
    return sup, np.array([replans], dtype=np.int64)


def simulate_supervised(scenario, *, q0=None, dq0=None, batch: int | None = None, preset=None, law=None,
                        gains=None, options=None, lc=None, duration=None, faults: Faults | None = None,
                        torque_limit=None, supervisor: SupervisorConfig = SupervisorConfig(),
                        recovery: RecoveryGains | None = None, estimates: str = "seed",
                        funnel: dict | None = None, substeps: int = 2, record=False,
                        inside_margin: float = 0.0) -> SupervisedResult:
    """Run ``B`` supervised runs of ``scenario`` offline (module doc).

    Parameters
    ----------
    q0, dq0 : array_like ``(B, n)`` or ``(n,)``
        Initial states (default the scenario's); any values, inside the bounds or not.
    batch : int, optional
        ``B`` (default from ``q0``/``dq0``, else 1).
    faults : Faults, optional
        Controller outages.
    recovery : RecoveryGains, optional
        Default: ``alpha`` per joint from :func:`core.recovery.braking_decel` (the scenario's
        disturbance bound over ten periods of ``2 pi``).
    torque_limit : array_like ``(n,)``
        Actuator limit [N m] (default: the preset's ``tau_limit`` if finite, else [60, 30], for a
        robot: scenario its URDF's effort limits).
    estimates : {"restart", "keep"}
    funnel : dict
        Keyword arguments of :func:`core.funnel.plan_funnel`.
    record : bool
        Keep the per-step trace (``q, dq, tau, mode, reason, e1, trk_lo/hi`` in use and configured).
    inside_margin : float
        Margin (fraction of width) for "back inside" in the fault metrics (0: strictly inside).

    Returns
    -------
    SupervisedResult
        ``metrics``: ``IAE`` ``(B,)``; ``violations`` ``{position, velocity, tracking}`` step counts
        ``(B,)`` (tracking against the configured funnel); ``max_abs_tau`` ``(B, n)``;
        ``end_inside`` ``(B,)``; with faults ``time_to_inside`` (after the controller runs
        again) and ``time_to_funnel`` (after that, into the configured funnel) ``(B,)`` [s], nan
        when never; ``max_excursion`` ``(B,)`` [rad]; ``replans`` ``(B,)``.
    """
    if estimates not in ESTIMATES:
        raise ValueError(f"estimates: must be one of {', '.join(ESTIMATES)}, got {estimates!r}")
    duration = float(scenario.duration if duration is None else duration)
    dt = scenario.dt
    T = max(1, int(round(duration / dt)))
    model = scenario_model(scenario, lc)
    two_link = isinstance(model, ArmModel)
    ctrl = dict(scenario.controller)
    config = make_config(law=law or ctrl.get("law", "npftcsc"), preset=preset or ctrl.get("preset", "paper"),
                         gains={**(ctrl.get("gains") or {}), **(gains or {})}, model=model,
                         rbf=layout_from_spec(scenario.rbf, model.n), signals=scenario.signals, dt=dt,
                         options={**(ctrl.get("options") or {}), **(options or {})})
    n = scenario.n
    q_in = np.asarray(scenario.q0 if q0 is None else q0, dtype=float)
    dq_in = np.asarray(scenario.dq0 if dq0 is None else dq0, dtype=float)
    B = int(batch or max(q_in.reshape(-1, n).shape[0], dq_in.reshape(-1, n).shape[0]))
    q = np.broadcast_to(q_in, (B, n)).copy()
    dq = np.broadcast_to(dq_in, (B, n)).copy()
    if torque_limit is None:
        lim = np.asarray(config.options["tau_limit"], dtype=float)
        torque_limit = lim if np.all(np.isfinite(lim)) else [60.0, 30.0] if two_link else model.effort_limits
    L = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)).copy()
    faults = faults or Faults()
    f_start = np.broadcast_to(np.asarray(faults.start, dtype=float), (B,))
    f_len = np.broadcast_to(np.asarray(faults.length, dtype=float), (B,))
    if recovery is None:
        # the braking curve from the torque the limits leave after gravity and the disturbance bound
        d_max = np.max(np.abs(scenario.disturbance.value(np.linspace(0.0, 2.0 * np.pi * 10.0, 4001))), axis=0)
        recovery = RecoveryGains(alpha=tuple(float(a) for a in braking_decel(model, L, d_max)))

    P = plant_params(model) if two_link else None
    h = dt / substeps
    t_grid = np.arange(T) * dt
    d = np.asarray(scenario.disturbance.value(np.arange(2 * substeps * T + 1) * (0.5 * h)), dtype=float)
    run = _Run(config=config, signals=scenario.signals, grid=scenario.signals.sample(t_grid), t_grid=t_grid, d=d,
               P=P, h=h, substeps=substeps, L=L, f_start=f_start, f_end=f_start + f_len, hold=faults.hold,
               supervisor=supervisor, recovery=recovery, estimates=estimates, funnel=dict(funnel or {}))
    measures = _Measures(run, B, n, inside_margin, record)
    # one run of the two-link arm on the single-run float paths (a robot's plant is on arrays)
    one = B == 1 and two_link and all(np.ndim(v) == 0 for v in config.gains.values())
    with np.errstate(all="ignore"):
        sup, replans = (_run_one if one else _run_batch)(run, q, dq, measures)
    summary = sup.summary()
    events = list(sup.events)
    if one:     # as a batch of one reports them: no one mode, the run's index (0,)
        summary["mode"] = None
        events = [dataclasses.replace(e, index=(0,)) for e in events]

    f_end = run.f_end
    t_end = t_grid[-1]
    base = np.where(np.isnan(f_start), 0.0, f_end)
    last_out, last_off_funnel = measures.last_out, measures.last_off_funnel
    inside_at = np.where(np.isnan(last_out), base, last_out + dt)
    end_inside = ~(last_out >= t_end)
    time_to_inside = np.where(end_inside, np.maximum(inside_at - base, 0.0), np.nan)
    funnel_at = np.where(np.isnan(last_off_funnel) | (last_off_funnel < inside_at), inside_at, last_off_funnel + dt)
    time_to_funnel = np.where(end_inside & ~(last_off_funnel >= t_end), funnel_at - inside_at, np.nan)
    metrics = {"IAE": measures.iae, "violations": measures.viol, "max_abs_tau": measures.max_tau,
               "end_inside": end_inside, "time_to_inside": time_to_inside, "time_to_funnel": time_to_funnel,
               "max_excursion": np.maximum(measures.max_exc, 0.0), "replans": replans, "torque_limit": L}
    trace = measures.trace
    if record:
        trace["t"] = t_grid
    settings = {"law": config.law, "preset": config.preset, "dt": dt, "duration": duration, "runs": B,
                "estimates": estimates, "supervisor": dataclasses.asdict(supervisor),
                "recovery": dataclasses.asdict(recovery), "torque_limit": L.tolist(),
                "lc": [model.lc1, model.lc2] if two_link else None}
    return SupervisedResult(metrics=metrics, summary=summary, trace=trace, events=events, settings=settings)


def json_metrics(scenario, result: SupervisedResult) -> list:
    """The JSON metrics of system.md ("JSON metrics") of each run of a recorded result (``record=True``).

    ``IAE``, ``ISE``, ``CE``, ``violations``, ``max_abs_tau``, ``steps``, ``completed``,
    ``first_violation_at``, ... by :func:`arm_scenario.metrics.summarize_batch` on the applied
    torque and the *configured* bounds (the criterion of ``simulate.py --json`` for a plain
    run and of the system summary), one dict per run.
    """
    tr = result.trace
    if not tr:
        raise ValueError("json_metrics: needs a result recorded with record=True")
    t = tr["t"]
    grid = scenario.signals.sample(t)
    trace = {"t": t, "q": tr["q"], "dq": tr["dq"], "tau": tr["tau"], "e1": tr["e1"], "yd": grid.yd,
             "pos_lo": grid.pos_lo, "pos_hi": grid.pos_hi, "vel_lo": grid.vel_lo, "vel_hi": grid.vel_hi,
             "trk_lo": tr["trk_cfg_lo"], "trk_hi": tr["trk_cfg_hi"]}
    return _metrics.summarize_batch(trace, tau_rated=scenario.tau_rated, duration=result.settings["duration"],
                                    dt=result.settings["dt"])
