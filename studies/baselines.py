"""A computed-torque PD baseline for the robustness study (issue 7; ``studies/robustness.py``).

Not the paper's: a textbook controller to compare the constrained laws with::

    tau = M(q) (y_d'' + Kd (y_d' - q') + Kp (y_d - q)) + C(q, q') q' + G(q)

with the controller's nominal model for ``M``, ``C`` and ``G`` (so it knows
more than the paper's law, which may use ``M`` only, Assumption 3) and no
knowledge of the bounds. :func:`simulate_pd` runs it on the same plant as
:func:`ftc_controller.core.offline.simulate` (RK4 with sub-steps, the torque
held over each control period, per-run plant models, disturbance scale,
measurement noise and delay as in :class:`~.offline.Batch`) and returns the
same JSON metrics (:func:`~.metrics.finish`).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4 (plant, scenario).
[2] Spong, Hutchinson, Vidyasagar, Robot Modeling and Control, 2006, section 8.3 (computed torque).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from arm_scenario import metrics as _metrics
from ftc_controller.core.mapping import invert
from arm_scenario.model import ArmModel, coriolis_matrix, gravity, mass_matrix
from ftc_controller.core.offline import DelayLine, plant_params, plant_period
from arm_scenario.signals import VectorSignal

__all__ = ["computed_torque_pd", "simulate_pd", "TUNED_GAINS"]

#: ``{"kp": ..., "kd": ...}`` found by the common tuning procedure (``python -m studies.tuning --rounds 8
#: --batch 6``, 48 trials, seed 18; issue 18, docs/npcsc.md): IAE subject to 0 violations and CE <= 6.348 at
#: lc 0.5 and 1 (4 significant digits).
TUNED_GAINS: dict = {"kp": 444.6, "kd": 90.61}


def computed_torque_pd(q, dq, yd, yd_dot, yd_ddot, model: ArmModel, kp, kd):
    """``M (y_d'' + Kd (y_d' - q') + Kp (y_d - q)) + C q' + G`` with ``model`` ([2], eq. 8.3.x).

    All arrays ``(..., 2)``; ``kp``, ``kd`` scalars or ``(2,)`` [1/s^2, 1/s].
    """
    v = yd_ddot + kd * (yd_dot - dq) + kp * (yd - q)
    M = mass_matrix(model, q)
    Cdq = np.einsum("...ij,...j->...i", coriolis_matrix(model, q, dq), dq)
    return np.einsum("...ij,...j->...i", M, v) + Cdq + gravity(model, q)


def simulate_pd(scenario, batch, *, lc=None, kp=400.0, kd=40.0, duration=None, substeps=2):
    """Run the PD baseline on ``scenario`` for every run of ``batch`` (an ``offline.Batch``).

    The controller's model is the scenario's (with ``lc``); each run's plant is
    ``batch.plant_models[i]`` if given. Returns a list of metric dicts (one per run).
    """
    dt = scenario.dt
    duration = float(scenario.duration if duration is None else duration)
    T = max(1, int(round(duration / dt)))
    model = scenario.model if lc is None else dataclasses.replace(scenario.model, lc1=float(lc), lc2=float(lc))
    B = int(batch.size)
    P = plant_params(models=list(batch.plant_models)) if batch.plant_models is not None else plant_params(
        models=[model] * B)
    t = np.arange(T) * dt
    h = dt / substeps
    grid = scenario.signals.sample(t)
    ref = scenario.reference
    acc = VectorSignal(tuple(e.diff() for e in ref.exprs)).deriv(t)            # y_d''
    d = np.asarray(scenario.disturbance.value(np.arange(2 * substeps * T + 1) * (0.5 * h)), dtype=float)

    def per_run(value, shape):
        return np.broadcast_to(np.asarray(value, dtype=float), shape).copy()

    q = per_run(scenario.q0 if batch.q0 is None else batch.q0, (B, 2))
    dq = per_run(scenario.dq0 if batch.dq0 is None else batch.dq0, (B, 2))
    scale = per_run(batch.disturbance_scale, (B,))[:, None]
    nq = per_run(batch.noise_q, (B,))[:, None]
    ndq = per_run(batch.noise_dq, (B,))[:, None]
    rng = np.random.default_rng(batch.seed)
    delayed = DelayLine(batch.delay_steps, np.zeros((B, 2)))
    chunk = min(T, 2000)
    buf = {f: np.full((chunk, B, 2), np.nan) for f in ("q", "dq", "e1", "tau")}
    totals = None
    shared = {f: np.asarray(getattr(grid, f)) for f in ("yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi",
                                                          "trk_lo", "trk_hi")}
    with np.errstate(all="ignore"):
        for k in range(T):
            g = grid[k]
            qm = q + nq * rng.standard_normal((B, 2))
            dqm = dq + ndq * rng.standard_normal((B, 2))
            tau = computed_torque_pd(qm, dqm, g.yd, g.yd_dot, acc[k], model, kp, kd)
            applied = delayed(tau)
            # the mapped tracking error e1 of eq. 9 (the bound the paper's law imposes), measured
            e1 = (invert(qm, g.pos_lo, g.pos_hi, 0.0, 0.0).eps - invert(np.broadcast_to(g.yd, (B, 2)), g.pos_lo,
                                                                        g.pos_hi, 0.0, 0.0).eps)
            c = k % chunk
            buf["q"][c], buf["dq"][c], buf["e1"][c], buf["tau"][c] = q, dq, e1, applied
            q, dq = plant_period(P, q, dq, applied, d[2 * substeps * k:2 * substeps * (k + 1) + 1, None] * scale, h)
            if c == chunk - 1 or k == T - 1:
                lo = k - c
                part = {"t": t[lo:k + 1], **{f: v[lo:k + 1] for f, v in shared.items()},
                        **{f: v[:c + 1] for f, v in buf.items()}}
                a = _metrics.accumulate(part, dt=dt)
                totals = a if totals is None else _metrics.merge(totals, a)
    out = _metrics.finish(totals, duration=duration)
    return [out] if isinstance(out, dict) else out
