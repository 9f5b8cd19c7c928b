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
from .offline import plant_params, plant_period, plant_period_model
from .rbf import layout_from_spec
from .recovery import RecoveryGains, braking_decel, recovery_torque
from arm_scenario.model import ArmModel, gravity, mass_matrix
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
    two_link = isinstance(scenario.model, ArmModel)
    if lc is not None and not two_link:
        raise ValueError(f"lc: the centroid offsets are parameters of the two-link model, not of "
                         f"{scenario.model!r}")
    model = scenario.model if lc is None else dataclasses.replace(scenario.model, lc1=float(lc), lc2=float(lc))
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
    f_end = f_start + f_len
    funnel = dict(funnel or {})
    if recovery is None:
        # the braking curve from the torque the limits leave after gravity and the disturbance bound
        d_max = np.max(np.abs(scenario.disturbance.value(np.linspace(0.0, 2.0 * np.pi * 10.0, 4001))), axis=0)
        recovery = RecoveryGains(alpha=tuple(float(a) for a in braking_decel(model, L, d_max)))

    P = plant_params(model) if two_link else None
    h = dt / substeps
    t_grid = np.arange(T) * dt
    grid = scenario.signals.sample(t_grid)
    d = np.asarray(scenario.disturbance.value(np.arange(2 * substeps * T + 1) * (0.5 * h)), dtype=float)

    sup = Supervisor(supervisor, shape=(B,))
    plan = configured((B,), n)
    state = None
    last_tau = np.zeros((B, n))
    settled = np.zeros(B, dtype=bool)      # the recovery law settled at the last step it ran
    replans = np.zeros(B, dtype=np.int64)
    iae = np.zeros(B)
    viol = {k: np.zeros(B, dtype=np.int64) for k in ("position", "velocity", "tracking")}
    max_tau = np.zeros((B, n))
    last_out = np.full(B, np.nan)          # last time outside (after the fault's end)
    last_off_funnel = np.full(B, np.nan)   # last time outside the configured funnel
    max_exc = np.zeros(B)
    trace = {k: [] for k in ("q", "dq", "tau", "mode", "reason", "e1", "trk_lo", "trk_hi", "trk_cfg_lo",
                             "trk_cfg_hi")} if record else {}
    with np.errstate(all="ignore"):
        for k in range(T):
            t = t_grid[k]
            s_cfg = grid[k]
            running = ~((f_start <= t) & (t < f_end))
            s_use = with_funnel(s_cfg, t, plan)
            rec = sup.update(t, q, dq, s_use, active=running, ready=settled)
            eng = rec.engage
            if np.any(eng):
                rows = np.nonzero(eng)[0]
                plan, got = _plan_rows(plan, rows, t, q, scenario.signals, funnel)
                replans[rows] += got
                s_use = with_funnel(s_cfg, t, plan)
                fresh = init_state(t, q, dq, config, sample=s_use)
                reengaged = eng & (rec.reason != REASON_CODES["engaged"])
                if estimates == "seed" and np.any(reengaged) and config.ftc:
                    # D_hat = gamma (dq - xi) (eq. 6): xi = dq - D_hat0 / gamma
                    d0 = -np.linalg.solve(mass_matrix(config.model, q), gravity(config.model, q)[..., None])[..., 0]
                    xi_seed = dq - d0 / np.asarray(config.gains["gamma"], dtype=float)
                    fresh.xi = np.where(reengaged[:, None], xi_seed, fresh.xi)
                if state is None:
                    state = fresh
                else:
                    if estimates == "keep":
                        fresh.W_hat = np.asarray(state.W_hat).copy()
                    state = _select_state(eng, fresh, state)
            mode = rec.mode
            tau = np.zeros((B, n))
            tracking = (mode == TRACKING) & running      # an outage freezes the law
            if state is not None and np.any(tracking):
                tau_law, nxt, diag = step(t, q, dq, state, config, sample=s_use)
                state = _select_state(tracking, nxt, state)
                tau = np.where(tracking[:, None], tau_law, tau)
            rec_rows = (mode == RECOVERING) | (mode == HOLDING)
            if np.any(rec_rows):
                out = recovery_torque(q, dq, s_cfg, config.model, L, recovery)
                ok = np.all(np.isfinite(q) & np.isfinite(dq), axis=-1)
                tau = np.where((rec_rows & ok)[:, None], out.tau, tau)
                settled = np.where(running, out.settled, settled)
            tau = np.clip(np.nan_to_num(tau), -L, L)
            held = ~running & (t < f_start + faults.hold)
            applied = np.where(running[:, None], tau, np.where(held[:, None], last_tau, 0.0))
            last_tau = np.where(running[:, None], tau, last_tau)

            # metrics of this step (the state at t)
            pl, ph, vl, vh = s_cfg.pos_lo, s_cfg.pos_hi, s_cfg.vel_lo, s_cfg.vel_hi
            out_p = np.any((q <= pl) | (q >= ph), axis=-1)
            out_v = np.any((dq <= vl) | (dq >= vh), axis=-1)
            e1 = mapped_error(q, s_cfg.yd, pl, ph)
            out_f = np.any(~((e1 > s_cfg.trk_lo) & (e1 < s_cfg.trk_hi)), axis=-1)
            viol["position"] += out_p
            viol["velocity"] += out_v
            viol["tracking"] += out_f
            wm = inside_margin
            wp, wv = ph - pl, vh - vl
            not_in = np.any((q <= pl + wm * wp) | (q >= ph - wm * wp) | (dq <= vl + wm * wv)
                            | (dq >= vh - wm * wv), axis=-1)
            last_out = np.where(not_in & (t >= f_end) | not_in & np.isnan(f_start), t, last_out)
            last_off_funnel = np.where(out_f, t, last_off_funnel)
            max_exc = np.maximum(max_exc, np.max(np.maximum(pl - q, q - ph), axis=-1))
            iae += np.sum(np.abs(q - s_cfg.yd), axis=-1) * dt
            max_tau = np.maximum(max_tau, np.abs(applied))
            if record:
                for key, val in (("q", q), ("dq", dq), ("tau", applied), ("mode", mode), ("reason", rec.reason),
                                 ("e1", e1), ("trk_lo", np.broadcast_to(s_use.trk_lo, (B, n))),
                                 ("trk_hi", np.broadcast_to(s_use.trk_hi, (B, n))),
                                 ("trk_cfg_lo", s_cfg.trk_lo), ("trk_cfg_hi", s_cfg.trk_hi)):
                    trace[key].append(np.array(val))
            d_k = d[2 * substeps * k:2 * substeps * (k + 1) + 1, None]
            q, dq = (plant_period(P, q, dq, applied, d_k, h) if two_link
                     else plant_period_model(model, q, dq, applied, d_k, h))

    t_end = t_grid[-1]
    base = np.where(np.isnan(f_start), 0.0, f_end)
    inside_at = np.where(np.isnan(last_out), base, last_out + dt)
    end_inside = ~(last_out >= t_end)
    time_to_inside = np.where(end_inside, np.maximum(inside_at - base, 0.0), np.nan)
    funnel_at = np.where(np.isnan(last_off_funnel) | (last_off_funnel < inside_at), inside_at, last_off_funnel + dt)
    time_to_funnel = np.where(end_inside & ~(last_off_funnel >= t_end), funnel_at - inside_at, np.nan)
    metrics = {"IAE": iae, "violations": viol, "max_abs_tau": max_tau, "end_inside": end_inside,
               "time_to_inside": time_to_inside, "time_to_funnel": time_to_funnel,
               "max_excursion": np.maximum(max_exc, 0.0), "replans": replans, "torque_limit": L}
    if record:
        trace = {k: np.stack(v) for k, v in trace.items()}
        trace["t"] = t_grid
    settings = {"law": config.law, "preset": config.preset, "dt": dt, "duration": duration, "runs": B,
                "estimates": estimates, "supervisor": dataclasses.asdict(supervisor),
                "recovery": dataclasses.asdict(recovery), "torque_limit": L.tolist(),
                "lc": [model.lc1, model.lc2] if two_link else None}
    return SupervisedResult(metrics=metrics, summary=sup.summary(), trace=trace, events=list(sup.events),
                            settings=settings)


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
