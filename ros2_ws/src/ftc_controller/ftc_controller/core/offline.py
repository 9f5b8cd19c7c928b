"""Offline simulation of a scenario: the model plant of eqs. 1-2 and the law at the control period.

One control period ``dt = 1 / rate_hz``::

    t_k = k dt:  tau_k = law(t_k, q(t_k), q'(t_k))           (one step of core.law)
    [t_k, t_k+1]: M q'' + C q' + G = tau_k + d(t)             (RK4, `substeps` >= 2 sub-steps,
                                                              tau held: zero-order hold)

The plant is the scenario's model: the two-link closed form of Section 4
(:func:`accel`, in plain floats for one run) or, for a ``robot:`` scenario,
any :class:`arm_scenario.dynamics.DynamicsModel` through its
``forward_dynamics`` (pinocchio's ABA for a URDF arm) under the same RK4
rule (:func:`rk4_model_step`; a batch is one call per run and stage).

The run continues past a violated bound (the state is what it is: the
violation is counted, the maps floor their margins and count that too). It
stops early only when a number becomes non-finite (``completed = False``);
the trace then ends with the non-finite state.

Batched runs (:class:`Batch`): many runs at once, with per-run initial states,
gains, plant models (mismatch between the controller's ``M`` and the plant),
disturbance amplitude, extra measurement noise and extra delay. The
controller's model is the scenario's for every run.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from arm_scenario import metrics as _metrics
from .law import DIAG_JOINT_FIELDS, SAMPLE_FIELDS, LawConfig, SampleRow, init_state, make_config, step
from arm_scenario.model import ArmModel
from .rbf import layout_from_spec

__all__ = ["Batch", "SimResult", "simulate", "plant_params", "accel", "rk4_step", "plant_period", "plant_period_floats",
           "rk4_model_step", "plant_period_model", "scenario_model", "DelayLine"]


@dataclass
class Batch:
    """Many runs of one scenario at once (leading batch axis of size ``size``).

    Every per-run entry is optional; omitted ones take the scenario's value.

    Attributes
    ----------
    size : int
        Number of runs ``B``.
    q0, dq0 : array_like ``(B, n)`` or ``(n,)``
        Initial plant state per run.
    gains : dict
        ``{gain name: float or (B,) array}`` over the preset and the scenario.
    plant_models : sequence of ArmModel, length B
        The plant of each run (the controller keeps the scenario's model:
        this is the model mismatch).
    disturbance_scale : float or ``(B,)``
        Factor on the scenario's ``d(t)`` per run.
    noise_q, noise_dq : float or ``(B,)``
        Standard deviation of white Gaussian noise added to the ``q``, ``q'``
        the controller sees (not to the plant) [rad, rad/s].
    delay_steps : int
        Extra control periods between a measurement and its torque being
        applied (0: the torque of ``t_k`` acts over ``[t_k, t_k+1]``); until
        the first torque arrives the plant gets zero torque.
    seed : int
        Seed of the noise generator.
    record : sequence of str or None
        Per-run trace fields to keep (default: what the metrics need);
        ``"all"`` keeps every field (memory: ``T * B * 60`` floats).
    """

    size: int
    q0: object = None
    dq0: object = None
    gains: dict = field(default_factory=dict)
    plant_models: object = None
    disturbance_scale: object = 1.0
    noise_q: object = 0.0
    noise_dq: object = 0.0
    delay_steps: int = 0
    seed: int = 0
    record: object = None


@dataclass
class SimResult:
    """A finished offline run (or batch of runs).

    ``trace``: dict of arrays keyed like ``DIAGNOSTIC_FIELDS`` (plus ``floored``),
    time axis first (``(T,)``, ``(T, n)``; batched per-run fields ``(T, B, n)``,
    shared ones ``(T, n)``). ``metrics``: the JSON metrics (a list of them for
    a batch). ``settings``: what was run (law, preset, gains, rate, ...).
    """

    trace: dict
    metrics: object
    settings: dict
    config: LawConfig


def scenario_model(scenario, lc=None):
    """The scenario's plant model, with both centroid offsets set to ``lc`` when given.

    ``lc`` is a parameter of the two-link model only (Section 4 of [1]); for a robot's model
    it is refused, naming it.
    """
    if lc is None:
        return scenario.model
    if not isinstance(scenario.model, ArmModel):
        raise ValueError(f"lc: the centroid offsets are parameters of the two-link model, not of "
                         f"{scenario.model!r}")
    return dataclasses.replace(scenario.model, lc1=float(lc), lc2=float(lc))


def plant_params(model: ArmModel | None = None, models=None) -> tuple:
    """Constants of :func:`accel`: ``(p2, p3, p1 - p2, p4 g, p5 g)`` of one model (floats) or many (``(B,)``)."""
    if models is None:
        models = [model]
    arr = np.array([[m.p[1], m.p[2], m.p[0] - m.p[1], m.p[3] * m.g, m.p[4] * m.g] for m in models], dtype=float)
    if model is not None and len(models) == 1:
        return tuple(float(v) for v in arr[0])
    return tuple(arr[:, j] for j in range(arr.shape[1]))


def accel(P, q1, q2, w1, w2, u1, u2, xp=math):
    """``q'' = M^-1 (u - C q' - G)`` of Section 4 (eq. 2) in closed form, per joint.

    ``P`` from :func:`plant_params`; arguments are floats (``xp=math``) or
    arrays (``xp=numpy``); ``u`` is the torque plus the disturbance.
    """
    p2, p3, p12, p4g, p5g = P
    c2 = xp.cos(q2)
    h = p3 * xp.sin(q2)
    g12 = p5g * xp.cos(q1 + q2)
    m12 = p2 + p3 * c2                     # M = [[p1 + p2 + 2 p3 c2, p2 + p3 c2], [p2 + p3 c2, p2]]
    m11 = p12 + 2.0 * m12
    # C q' = [-h w2 w1 - h (w1 + w2) w2,  h w1^2],  G = [p4 g cos q1 + g12, g12]
    r1 = u1 + h * w2 * (w1 + w1 + w2) - p4g * xp.cos(q1) - g12
    r2 = u2 - h * w1 * w1 - g12
    inv = 1.0 / (m11 * p2 - m12 * m12)
    return (p2 * r1 - m12 * r2) * inv, (m11 * r2 - m12 * r1) * inv


def rk4_step(P, x, u0, um, u1, h, xp=math):
    """One classical RK4 step of length ``h`` of ``x = (q1, q2, w1, w2)``.

    ``u0, um, u1``: (torque + disturbance) per joint at the start, middle
    and end of the step.
    """
    q1, q2, w1, w2 = x
    a1, a2 = accel(P, q1, q2, w1, w2, u0[0], u0[1], xp)
    hh = 0.5 * h
    b1, b2 = accel(P, q1 + hh * w1, q2 + hh * w2, w1 + hh * a1, w2 + hh * a2, um[0], um[1], xp)
    v1, v2 = w1 + hh * a1, w2 + hh * a2
    c1, c2 = accel(P, q1 + hh * v1, q2 + hh * v2, w1 + hh * b1, w2 + hh * b2, um[0], um[1], xp)
    s1, s2 = w1 + hh * b1, w2 + hh * b2
    e1, e2 = w1 + h * c1, w2 + h * c2
    d1, d2 = accel(P, q1 + h * s1, q2 + h * s2, e1, e2, u1[0], u1[1], xp)
    h6 = h / 6.0
    return (q1 + h6 * (w1 + 2.0 * v1 + 2.0 * s1 + e1),
            q2 + h6 * (w2 + 2.0 * v2 + 2.0 * s2 + e2),
            w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2))


#: Batches of up to this many runs of one model are stepped run by run in floats (:func:`plant_period`).
_FLOAT_RUNS = 16


def plant_period(P, q, dq, tau, d, h):
    """The plant over one control period, batched: ``tau`` held, ``d`` sampled at half sub-steps.

    ``q``, ``dq``, ``tau``: ``(B, 2)``; ``d``: ``(2 S + 1, B or 1, 2)`` the disturbance at
    ``t_k + j h / 2`` for the ``S`` RK4 sub-steps of length ``h`` (already scaled;
    broadcast against ``tau``). Returns ``(q, dq)`` at the end of the period.

    Up to :data:`_FLOAT_RUNS` runs of one model (``P`` of floats) are stepped run by run by
    :func:`plant_period_floats`, the same operations on the same doubles (about 9 us a run
    against 300 us for the arrays, whatever ``B``); the arrays take over when a state
    leaves the finite floats.
    """
    if q.shape[0] <= _FLOAT_RUNS and type(P[0]) is float:
        runs = _plant_runs(P, q, dq, tau, d, h)
        if runs is not None:
            return runs
    x = (q[:, 0], q[:, 1], dq[:, 0], dq[:, 1])
    for m in range(0, d.shape[0] - 1, 2):
        u0, um, u1 = tau + d[m], tau + d[m + 1], tau + d[m + 2]
        x = rk4_step(P, x, (u0[:, 0], u0[:, 1]), (um[:, 0], um[:, 1]), (u1[:, 0], u1[:, 1]), h, np)
    return np.stack(x[:2], axis=-1), np.stack(x[2:], axis=-1)


def _plant_runs(P, q, dq, tau, d, h):
    """:func:`plant_period` run by run in floats; None when a run's state is not finite at the end."""
    d = np.broadcast_to(d, (d.shape[0],) + tau.shape).transpose(1, 0, 2).tolist()     # (B, 2 S + 1, 2)
    qs, dqs = [], []
    for (q1, q2), (w1, w2), (u1, u2), d_run in zip(q.tolist(), dq.tolist(), tau.tolist(), d):
        x, finite = plant_period_floats(P, (q1, q2, w1, w2), u1, u2, d_run, h)
        if not finite:
            return None
        qs.append(x[:2])
        dqs.append(x[2:])
    return np.array(qs), np.array(dqs)


def plant_period_floats(P, x, u1, u2, d, h):
    """:func:`plant_period` for one run in plain floats: ``(x, finite)``.

    ``x = (q1, q2, w1, w2)``; ``(u1, u2)`` held; ``d``: rows ``[d1, d2]`` of the
    disturbance at the half sub-steps (``2 S + 1`` of them). ``finite`` is False
    when the state left the floats (``math.cos(inf)``, overflow); ``x`` is then
    the last state computed.
    """
    try:
        for j in range(0, len(d) - 1, 2):
            d0, dm, de = d[j], d[j + 1], d[j + 2]
            x = rk4_step(P, x, (u1 + d0[0], u2 + d0[1]), (u1 + dm[0], u2 + dm[1]), (u1 + de[0], u2 + de[1]), h)
        return x, math.isfinite(x[0] + x[1] + x[2] + x[3])
    except (ArithmeticError, ValueError):
        return x, False


def rk4_model_step(model, q, dq, u0, um, u1, h):
    """One classical RK4 step of length ``h`` of ``(q, q')`` under ``model.forward_dynamics`` (eq. 2).

    ``q``, ``dq`` ``(..., n)``; ``u0, um, u1``: torque plus disturbance at the
    start, middle and end of the step. The same stages as :func:`rk4_step`.
    """
    fd = model.forward_dynamics
    hh = 0.5 * h
    a = fd(q, dq, u0)
    v = dq + hh * a
    b = fd(q + hh * dq, v, um)
    s = dq + hh * b
    c = fd(q + hh * v, s, um)
    e = dq + h * c
    d = fd(q + h * s, e, u1)
    h6 = h / 6.0
    return q + h6 * (dq + 2.0 * v + 2.0 * s + e), dq + h6 * (a + 2.0 * b + 2.0 * c + d)


def plant_period_model(model, q, dq, tau, d, h):
    """:func:`plant_period` for any model: ``tau`` held, ``d`` ``(2 S + 1, ..., n)`` at half sub-steps."""
    for m in range(0, d.shape[0] - 1, 2):
        q, dq = rk4_model_step(model, q, dq, tau + d[m], tau + d[m + 1], tau + d[m + 2], h)
    return q, dq


class DelayLine:
    """``delay`` control periods of extra delay: call with the computed torque, get the acting one.

    The first ``delay`` calls return ``zero`` (nothing has arrived yet); ``delay = 0``
    passes the torque through.
    """

    def __init__(self, delay: int, zero):
        if int(delay) < 0:
            raise ValueError(f"delay_steps: must be >= 0, got {delay!r}")
        self.delay = int(delay)
        self.zero = zero
        self._pending = []

    def __call__(self, tau):
        if not self.delay:
            return tau
        self._pending.append(tau)
        return self._pending.pop(0) if len(self._pending) > self.delay else self.zero


def simulate(scenario, *, substeps: int = 2, lc: float | None = None, law: str | None = None,
             preset: str | None = None, gains: dict | None = None, options: dict | None = None,
             batch: Batch | None = None, duration: float | None = None, rate_hz: float | None = None,
             progress=None) -> SimResult:
    """Run ``scenario`` (a ``arm_scenario.scenario.Scenario``) offline.

    Parameters
    ----------
    substeps : int
        RK4 sub-steps per control period (>= 2).
    lc : float, optional
        Centroid offset ``lc1 = lc2`` [m] for plant and controller (the paper
        does not print it; control_law.md section 1).
    law, preset : str, optional
        Override the scenario's ``controller.law`` / ``controller.preset``.
    gains, options : dict, optional
        Override gains / law options (after preset and scenario).
    batch : Batch, optional
        Many runs at once (see :class:`Batch`).
    duration, rate_hz : float, optional
        Override the scenario's duration [s] and control rate [Hz].
    progress : callable, optional
        ``progress(k, T)`` called now and then with the step reached.
    """
    substeps = int(substeps)
    if substeps < 2:
        raise ValueError(f"substeps: need at least 2 RK4 sub-steps per control period, got {substeps}")
    duration = float(scenario.duration if duration is None else duration)
    rate_hz = float(scenario.rate_hz if rate_hz is None else rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: must be a positive number, got {rate_hz!r}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be a positive number, got {duration!r}")
    dt = 1.0 / rate_hz
    T = max(1, int(round(duration * rate_hz)))
    model = scenario_model(scenario, lc)
    two_link = isinstance(model, ArmModel)
    ctrl = dict(scenario.controller)
    all_gains = dict(ctrl.get("gains") or {})
    all_gains.update(gains or {})
    if batch is not None:
        all_gains.update(batch.gains or {})
    size = None if batch is None else int(batch.size)
    for name, value in all_gains.items():
        if np.ndim(value) and np.shape(value) != (size,):
            where = "batch.gains" if batch is not None else "gains"
            want = f"a number or shape ({size},)" if size else "a number (per-run arrays need batch=Batch(...))"
            raise ValueError(f"{where}.{name}: expected {want}, got shape {np.shape(value)}")
    all_options = dict(ctrl.get("options") or {})
    all_options.update(options or {})
    config = make_config(law=law or ctrl.get("law", "npftcsc"), preset=preset or ctrl.get("preset", "paper"),
                         gains=all_gains, model=model, rbf=layout_from_spec(scenario.rbf, model.n),
                         signals=scenario.signals, dt=dt, options=all_options)

    t = np.arange(T) * dt

    settings = {
        "law": config.law, "preset": config.preset,
        "gains": {k: (v if type(v) is float else np.asarray(v).tolist()) for k, v in config.gains.items()},
        "options": dict(config.options), "rate_hz": rate_hz, "dt": dt, "substeps": substeps,
        "duration": duration, "steps": T, "neurons": config.rbf.size,
        "lc": [model.lc1, model.lc2] if two_link else None,
        "plant": ("RK4 model of Section 4" if two_link else f"RK4 of the forward dynamics of {model!r}")
        + ", torque held over each control period",
    }
    started = time.perf_counter()
    if batch is None:
        run = _run_single if two_link else _run_single_model
        trace = run(config, model, scenario, t, substeps, progress)
        result_metrics = _metrics.summarize(trace, tau_rated=scenario.tau_rated, duration=duration, dt=dt)
    else:
        trace, totals = _run_batch(config, model, scenario, t, substeps, batch, progress)
        result_metrics = _metrics.finish(totals, tau_rated=scenario.tau_rated, duration=duration)
        settings["batch"] = batch.size
    settings["wall_s"] = time.perf_counter() - started
    return SimResult(trace=trace, metrics=result_metrics, settings=settings, config=config)


_CHUNK = 4096  # control steps whose time signals are evaluated at once


def _run_single(config, model, scenario, t, substeps, progress):
    """One run in plain float arithmetic (the fast path of ``core.law.step``).

    The time signals and ``d(t)`` are evaluated vectorised, a chunk of
    steps at a time (a run that ends early does not pay for the rest).
    """
    T = t.shape[0]
    dt = config.dt
    h = dt / substeps
    S2 = 2 * substeps
    P = plant_params(model)
    joint = np.full((T + 1, len(DIAG_JOINT_FIELDS), 2), np.nan)
    w_norm = np.full(T + 1, np.nan)
    floored = np.zeros(T + 1, dtype=bool)
    q1, q2 = (float(v) for v in scenario.q0)
    w1, w2 = (float(v) for v in scenario.dq0)
    state = init_state(0.0, np.array([q1, q2]), np.array([w1, w2]), config)
    every = max(1, T // 100)
    n = T
    finite = True
    with np.errstate(all="ignore"):   # overflow on the way to a blow-up is reported, not warned
        for c0 in range(0, T, _CHUNK):
            c1 = min(T, c0 + _CHUNK)
            block = _sample_block(scenario.signals.sample(t[c0:c1]))        # (steps, 14, n)
            d = np.asarray(scenario.disturbance.value((np.arange(c0 * S2, c1 * S2 + 1)) * (0.5 * h)),
                           dtype=float)
            for k in range(c0, c1):
                tau, state, diag = step(k * dt, [q1, q2], [w1, w2], state, config,
                                        sample=SampleRow(block[k - c0].tolist()), out=joint[k])
                w_norm[k] = diag["w_norm"]
                floored[k] = diag["floored"]
                t1, t2 = tau.tolist()
                x, finite = plant_period_floats(P, (q1, q2, w1, w2), t1, t2,
                                                d[(k - c0) * S2:(k - c0 + 1) * S2 + 1].tolist(), h)
                if not finite:
                    # the trace ends with the state that is no longer finite, at t_k+1
                    joint[k + 1, 0] = x[:2] if all(map(math.isfinite, x[:2])) else np.nan
                    n = k + 2
                    break
                q1, q2, w1, w2 = x
                if progress is not None and k % every == 0:
                    progress(k, T)
            if not finite:
                break
    if progress is not None:
        progress(min(n, T), T)
    return _single_trace(joint, w_norm, floored, n, dt)


def _run_single_model(config, model, scenario, t, substeps, progress):
    """One run of any :class:`~arm_scenario.dynamics.DynamicsModel` plant (:func:`plant_period_model`)."""
    T = t.shape[0]
    dt = config.dt
    h = dt / substeps
    S2 = 2 * substeps
    nj = model.n
    joint = np.full((T + 1, len(DIAG_JOINT_FIELDS), nj), np.nan)
    w_norm = np.full(T + 1, np.nan)
    floored = np.zeros(T + 1, dtype=bool)
    q = np.array(scenario.q0, dtype=float)
    dq = np.array(scenario.dq0, dtype=float)
    state = init_state(0.0, q, dq, config)
    every = max(1, T // 100)
    n = T
    finite = True
    with np.errstate(all="ignore"):
        for c0 in range(0, T, _CHUNK):
            c1 = min(T, c0 + _CHUNK)
            block = _sample_block(scenario.signals.sample(t[c0:c1]))
            d = np.asarray(scenario.disturbance.value((np.arange(c0 * S2, c1 * S2 + 1)) * (0.5 * h)),
                           dtype=float)
            for k in range(c0, c1):
                tau, state, diag = step(k * dt, q, dq, state, config,
                                        sample=SampleRow(block[k - c0].tolist()), out=joint[k])
                w_norm[k] = diag["w_norm"]
                floored[k] = diag["floored"]
                try:
                    q, dq = plant_period_model(model, q, dq, tau, d[(k - c0) * S2:(k - c0 + 1) * S2 + 1], h)
                    finite = bool(np.all(np.isfinite(q)) and np.all(np.isfinite(dq)))
                except (ArithmeticError, ValueError, RuntimeError):
                    finite = False
                if not finite:
                    joint[k + 1, 0] = q if np.all(np.isfinite(q)) else np.nan
                    n = k + 2
                    break
                if progress is not None and k % every == 0:
                    progress(k, T)
            if not finite:
                break
    if progress is not None:
        progress(min(n, T), T)
    return _single_trace(joint, w_norm, floored, n, dt)


def _single_trace(joint, w_norm, floored, n, dt):
    """The trace of one run from its ``(T + 1, 25, n)`` diagnostics block (the first ``n`` steps)."""
    trace = {"t": np.arange(n) * dt}
    for j, name in enumerate(DIAG_JOINT_FIELDS):
        trace[name] = joint[:n, j, :]
    trace["tau"] = trace["tau_cmd"]
    trace["w_norm"] = w_norm[:n]
    trace["floored"] = floored[:n]
    trace["flags"] = _flags(trace["floored"])
    return trace


def _sample_block(sample) -> np.ndarray:
    """A grid ``Sample`` as one ``(T, 14, n)`` array in ``SAMPLE_FIELDS`` order."""
    return np.stack([np.asarray(getattr(sample, name), dtype=float) for name in SAMPLE_FIELDS], axis=1)


def _run_batch(config, model, scenario, t, substeps, batch, progress):
    """Many runs at once: every array has the batch axis ``(B, ...)`` (see :class:`Batch`)."""
    B = int(batch.size)
    nj = model.n
    two_link = isinstance(model, ArmModel)
    if B < 1:
        raise ValueError(f"batch.size: must be >= 1, got {batch.size!r}")
    T = t.shape[0]
    dt = config.dt
    h = dt / substeps
    grid = scenario.signals.sample(t)
    # d(t) at every RK4 stage time: t_k + j h / 2, j = 0 .. 2 substeps, shared ends
    d = np.asarray(scenario.disturbance.value(np.arange(2 * substeps * T + 1) * (0.5 * h)), dtype=float)

    def per_run(value, name, shape):
        arr = np.asarray(value, dtype=float)
        try:
            return np.broadcast_to(arr, shape).copy()
        except ValueError:
            raise ValueError(f"batch.{name}: expected shape {shape} or broadcastable, got {arr.shape}") from None

    q = per_run(scenario.q0 if batch.q0 is None else batch.q0, "q0", (B, nj))
    dq = per_run(scenario.dq0 if batch.dq0 is None else batch.dq0, "dq0", (B, nj))
    if batch.plant_models is not None:
        models = list(batch.plant_models)
        if len(models) != B:
            raise ValueError(f"batch.plant_models: expected {B} models, got {len(models)}")
        P = plant_params(models=models) if two_link else None
    else:
        P = plant_params(model) if two_link else None
        models = None
    scale = per_run(batch.disturbance_scale, "disturbance_scale", (B,))[:, None]
    noise_q = per_run(batch.noise_q, "noise_q", (B,))[:, None]
    noise_dq = per_run(batch.noise_dq, "noise_dq", (B,))[:, None]
    noisy = bool(np.any(noise_q != 0.0) or np.any(noise_dq != 0.0))
    delay = int(batch.delay_steps)
    if delay < 0:
        raise ValueError(f"batch.delay_steps: must be >= 0, got {batch.delay_steps!r}")
    rng = np.random.default_rng(batch.seed)

    if batch.record == "all":
        keep = tuple(DIAG_JOINT_FIELDS) + ("tau", "w_norm", "floored")
    else:
        keep = tuple(batch.record or ())
        unknown = set(keep) - set(DIAG_JOINT_FIELDS) - {"tau", "w_norm", "floored"}
        if unknown:
            raise ValueError(f"batch.record: unknown field {sorted(unknown)[0]!r}")
    shared = {name: np.asarray(getattr(grid, name)) for name in
              ("yd", "yd_dot", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")}
    per_run_fields = [f for f in keep if f not in shared]
    full = {f: np.full((T, B) if f in ("w_norm", "floored") else (T, B, nj), np.nan) for f in per_run_fields}
    if "floored" in full:
        full["floored"] = np.zeros((T, B), dtype=bool)
    # metrics in chunks: the per-run fields they need, kept only for the chunk
    chunk = min(T, 500)
    mbuf = {f: np.full((chunk, B, nj), np.nan) for f in ("q", "dq", "e1", "tau")}
    mbuf["floored"] = np.zeros((chunk, B), dtype=bool)
    totals = None

    def measure():
        if not noisy:
            return q, dq
        return (q + noise_q * rng.standard_normal((B, nj)), dq + noise_dq * rng.standard_normal((B, nj)))

    delayed = DelayLine(delay, np.zeros((B, nj)))
    every = max(1, T // 100)
    qm, dqm = measure()
    with np.errstate(all="ignore"):
        state = init_state(0.0, qm, dqm, config, sample=grid[0])
        for k in range(T):
            tau, state, diag = step(t[k], qm, dqm, state, config, sample=grid[k])
            applied = delayed(tau)
            values = {"q": q, "dq": dq, "tau": applied, "e1": diag["e1"], "floored": diag["floored"]}
            c = k % chunk
            for f, buf in mbuf.items():
                buf[c] = values[f]
            for f, buf in full.items():
                buf[k] = values[f] if f in values else diag[f]
            dk = d[2 * substeps * k:2 * substeps * (k + 1) + 1, None] * scale
            if two_link:
                q, dq = plant_period(P, q, dq, applied, dk, h)
            elif models is None:
                q, dq = plant_period_model(model, q, dq, applied, dk, h)
            else:                                   # per-run plants: one run at a time
                for b, plant in enumerate(models):
                    q[b], dq[b] = plant_period_model(plant, q[b], dq[b], applied[b], dk[:, b], h)
            qm, dqm = measure()
            if c == chunk - 1 or k == T - 1:
                lo = k - c
                part = {"t": t[lo:k + 1], **{f: v[lo:k + 1] for f, v in shared.items()},
                        **{f: v[:c + 1] for f, v in mbuf.items()}}
                acc = _metrics.accumulate(part, dt=dt)
                totals = acc if totals is None else _metrics.merge(totals, acc)
            if progress is not None and k % every == 0:
                progress(k, T)
    if progress is not None:
        progress(T, T)
    trace = {"t": t, **shared, **full}
    if "floored" in trace:
        trace["flags"] = _flags(trace["floored"])
    return trace, totals


#: Bits of ``ftc_msgs_py.layouts.FLAGS`` the offline run sets (core imports no ROS package).
_ENGAGED, _MARGIN_FLOORED = 1 << 0, 1 << 2


def _flags(floored):
    return np.where(floored, _ENGAGED | _MARGIN_FLOORED, _ENGAGED).astype(np.int64)
