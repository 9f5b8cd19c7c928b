"""An offline model of the realtime ROS loop's timing (``arm_sim`` clock ``realtime``).

What the realtime simulator does (``arm_sim/node.py``, module doc) and what
this model reproduces, state ``k`` published at wall time ``k dt``::

    controller: takes the newest published state when it is free (depth-1 queue: states
                published while it is busy are skipped), answers it L later; busy for
                busy_share * L after taking it
    plant:      step k (state k -> k+1, integrated at wall time (k+1) dt) holds the command
                received last before then: the answer to state j acts from step
                floor(arrival / dt) on; zero torque once that command is older than
                command_timeout, counted in sim steps as arm_sim counts it:
                (k - k_received) dt > command_timeout
    effort:     state k+1 reports the torque applied over step k (after the plant's
                torque limit or the timeout, without d(t)); the law gets it as ``applied``

The latency ``L`` of an answer (the state's publication, or the moment the
busy controller takes it, to the command's arrival at the plant) is drawn,
seeded, from :class:`TimingParams`: a lognormal body given by its median and
99th percentile, plus with probability ``stall_prob`` a stall of exponential
length (mean ``stall_mean``, at most ``stall_max``): a descheduled process.
State 0 is always answered in time (the realtime clock starts at that
answer, ``arm_sim`` step 3). The simulator's own stalls are not modelled:
since it re-anchors after a 2 ms stall (``arm_sim.pacing``) a stall of its
own pauses sim time and gives the controller time, it does not burst.

The timing does not depend on the arm's state (the law's step takes the same
time whatever it computes), so a run is a :func:`schedule` (which states are
answered and from which step each answer acts) followed by the closed loop
(:func:`run`) on the plant of :mod:`.offline`: the RK4 model of eq. 2 with
``substeps`` sub-steps, the torque held over each step, ``d(t)`` at every
RK4 stage time (:func:`.offline.plant_period_floats`, :func:`.offline.plant_params`).
With no latency (``fixed_delay_steps=0``) it computes what
``offline.simulate`` computes; with ``fixed_delay_steps=d`` what
``offline.Batch(delay_steps=d)`` does (tests check both).

Named load levels (:data:`LEVELS`) are calibrated on the realtime bags in
``runs/`` (``studies/timing_study.py --calibrate``; ``docs/timing_model.md``).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4 (plant, eq. 2).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from arm_scenario import metrics as _metrics
from ftc_controller.core.law import DIAG_JOINT_FIELDS, SampleRow, init_state, make_config, step
from ftc_controller.core.mapping import phi_inv
from ftc_controller.core.offline import _sample_block, plant_params, plant_period_floats
from ftc_controller.core.rbf import grid_layout

__all__ = ["TimingParams", "Schedule", "LEVELS", "level", "schedule", "acting", "timing_stats", "run", "run_config",
           "Z99"]

_N = 2

#: Standard normal quantile of 0.99: a lognormal with median m and 99th percentile p has sigma = ln(p/m)/Z99.
Z99 = 2.3263478740408408

#: ``arm_sim``'s default ``command_timeout`` [s] (0.05 until this study showed 50-80 ms
#: controller stalls turning into zero torque; 0.1 since) and actuator limit [N m].
COMMAND_TIMEOUT_S = 0.1
TORQUE_LIMIT = (60.0, 30.0)


@dataclass(frozen=True)
class TimingParams:
    """The controller's answer timing (module doc). Times in seconds.

    Attributes
    ----------
    lat_p50, lat_p99 : float
        Median and 99th percentile of the lognormal body of the answer latency.
    stall_prob : float
        Probability that an answer carries a stall on top (a descheduled controller).
    stall_mean, stall_max : float
        Mean of the stall's exponential length, and its cap.
    busy_share : float
        Part of each latency the controller is busy for (takes no new state), in (0, 1];
        1: the whole latency (a starved process does not read its queue either).
    fixed_delay_steps : int or None
        Deterministic timing instead: every state answered, its command acting from
        ``fixed_delay_steps`` steps later (0: in time, the lockstep/offline loop).
    """

    lat_p50: float = 5e-4
    lat_p99: float = 9e-4
    stall_prob: float = 0.0
    stall_mean: float = 0.0
    stall_max: float = 0.2
    busy_share: float = 1.0
    fixed_delay_steps: int | None = None

    def __post_init__(self):
        for name in ("lat_p50", "lat_p99", "stall_mean", "stall_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"timing.{name}: must be a finite number >= 0 [s], got {v!r}")
        if self.lat_p50 > 0 and self.lat_p99 < self.lat_p50:
            raise ValueError(f"timing.lat_p99: must be >= lat_p50 ({self.lat_p50!r}), got {self.lat_p99!r}")
        if not (0.0 <= self.stall_prob <= 1.0):
            raise ValueError(f"timing.stall_prob: must be in [0, 1], got {self.stall_prob!r}")
        if not (0.0 < self.busy_share <= 1.0):
            raise ValueError(f"timing.busy_share: must be in (0, 1], got {self.busy_share!r}")
        d = self.fixed_delay_steps
        if d is not None and (not isinstance(d, int) or d < 0):
            raise ValueError(f"timing.fixed_delay_steps: must be None or an int >= 0, got {d!r}")

    def sigma(self) -> float:
        """Log standard deviation of the lognormal body."""
        if self.lat_p50 <= 0 or self.lat_p99 == self.lat_p50:
            return 0.0
        return math.log(self.lat_p99 / self.lat_p50) / Z99


#: Load levels, fitted to the realtime bags (``studies/timing_study.py --calibrate``; docs/timing_model.md):
#: each matches a bag's answered fraction and delay histogram at the acting step.
#: quiet: the quietest realtime run (runs/20261213-172118: 94 % answered, 89 % in time);
#: loaded: the 18:17 run that diverged once (runs/20261213-181745: 72 % answered, 38 / 34 / 15 % delay 0 / 1 / 2);
#: late: the runs that met the bounds through ROS (runs/robust_ros/realtime-late: 75 % answered, half the
#: commands one step late);
#: stressed: the runs with many long delays (runs/robust_ros/realtime-b lc 1, runs/20261213-170851:
#: 63-75 % answered, 9-10 % of the steps on a command more than 10 steps old).
LEVELS = {
    "quiet": TimingParams(lat_p50=3e-4, lat_p99=1.3e-3, stall_prob=0.01, stall_mean=0.01),
    "loaded": TimingParams(lat_p50=7e-4, lat_p99=4.9e-3, stall_prob=0.04, stall_mean=0.004),
    "late": TimingParams(lat_p50=1.1e-3, lat_p99=3.3e-3, stall_prob=0.003, stall_mean=0.01),
    "stressed": TimingParams(lat_p50=5e-4, lat_p99=3.5e-3, stall_prob=0.04, stall_mean=0.01),
}


def level(name: str) -> TimingParams:
    """The named load level (``ValueError`` naming the known ones)."""
    try:
        return LEVELS[name]
    except KeyError:
        raise ValueError(f"timing level: unknown level {name!r} (known: {', '.join(LEVELS)})") from None


@dataclass
class Schedule:
    """Which states the controller answers and from which step each answer acts.

    ``answered``: ``(T,)`` bool, state ``k`` taken by the controller. ``act_step``:
    ``(T,)`` int, the first plant step its answer acts over (``floor(arrival / dt)``;
    -1 where unanswered). ``latency``: ``(T,)`` s, publication to arrival (nan where
    unanswered).
    """

    answered: np.ndarray
    act_step: np.ndarray
    latency: np.ndarray


def schedule(T: int, dt: float, params: TimingParams, seed: int = 0) -> Schedule:
    """Draw the controller's timing over ``T`` states (module doc)."""
    answered = np.zeros(T, dtype=bool)
    act = np.full(T, -1, dtype=np.int64)
    lat = np.full(T, np.nan)
    if T <= 0:
        return Schedule(answered, act, lat)
    d = params.fixed_delay_steps
    if d is not None:
        answered[:] = True
        act[:] = np.arange(T) + d
        lat[:] = (d + 0.5) * dt
        lat[0] = 0.0
        act[0] = d
        return Schedule(answered, act, lat)
    rng = np.random.default_rng(seed)
    mu = math.log(params.lat_p50) if params.lat_p50 > 0 else -math.inf
    sig = params.sigma()
    # state 0: the realtime clock starts at its answer (acts from step 0, controller free at 0)
    answered[0] = True
    act[0] = 0
    lat[0] = 0.0
    free = 0.0
    last = 0
    # draws in blocks (one normal, one uniform, one exponential per answer): reproducible per seed
    block = 4096
    z = u = e = None
    i = block
    while True:
        j = max(last + 1, int(math.floor(free / dt + 1e-9)))   # newest state published by `free`
        if j >= T:
            break
        if i == block:
            z, u, e = rng.standard_normal(block), rng.random(block), rng.standard_exponential(block)
            i = 0
        L = math.exp(mu + sig * z[i]) if mu != -math.inf else 0.0
        if u[i] < params.stall_prob:
            L += min(params.stall_mean * e[i], params.stall_max)
        i += 1
        take = max(free, j * dt)
        arrive = take + L
        answered[j] = True
        lat[j] = arrive - j * dt
        act[j] = int(math.floor(arrive / dt + 1e-9))
        free = take + params.busy_share * L
        last = j
    return Schedule(answered, act, lat)


def acting(sched: Schedule, T: int, dt: float, command_timeout: float = COMMAND_TIMEOUT_S):
    """For every plant step ``k < T``: the state whose answer acts over it (-1: zero torque,
    before the first answer acts or after ``command_timeout``), as :func:`run` applies them.

    Returns ``(src, timed_out)``, ``(T,)`` int and bool.
    """
    js = np.flatnonzero(sched.answered)
    a = sched.act_step[js]
    order = np.argsort(a, kind="stable")              # arrival order (the simulator keeps the last received)
    js, a = js[order], a[order]
    k = np.arange(T)
    idx = np.searchsorted(a, k, side="right") - 1
    has = idx >= 0
    held_k = np.where(has, a[np.maximum(idx, 0)], 0)
    src = np.where(has, js[np.maximum(idx, 0)], -1)
    timed_out = (k - held_k) * dt > command_timeout if command_timeout > 0 else np.zeros(T, dtype=bool)
    src = np.where(timed_out, -1, src)
    return src, timed_out


def timing_stats(src, answered, timed_out) -> dict:
    """Answered fraction, delay histogram at the acting step (steps from the state answered to the
    step its torque acts over: 0 ... 3, more than 10, max) and timed-out steps of one run."""
    n = src.shape[0]
    ok = src >= 0
    delay = np.arange(n)[ok] - src[ok]
    return {
        "answered": float(np.mean(answered[:n])),
        "delay_hist": {str(v): float(np.mean(delay == v)) if delay.size else 0.0 for v in range(4)},
        "delay_gt10": float(np.mean(delay > 10)) if delay.size else 0.0,
        "delay_max": int(delay.max()) if delay.size else 0,
        "timed_out_steps": int(timed_out[:n].sum()),
    }


def run_config(scenario, *, lc=None, preset="robust_1khz", law="npftcsc", gains=None, options=None,
               dt=None):
    """The ``LawConfig`` and plant model of a run of ``scenario`` (as ``offline.simulate`` builds them)."""
    model = scenario.model if lc is None else dataclasses.replace(scenario.model, lc1=float(lc), lc2=float(lc))
    ctrl = dict(scenario.controller)
    all_gains = dict(ctrl.get("gains") or {})
    all_gains.update(gains or {})
    all_options = dict(ctrl.get("options") or {})
    all_options.update(options or {})
    dt = 1.0 / float(scenario.rate_hz) if dt is None else float(dt)
    config = make_config(law=law or ctrl.get("law", "npftcsc"), preset=preset or ctrl.get("preset", "paper"),
                         gains=all_gains, model=model, rbf=grid_layout(**scenario.rbf),
                         signals=scenario.signals, dt=dt, options=all_options)
    return config, model


def run(scenario, timing: TimingParams | Schedule, *, seed: int = 0, lc=None, preset="robust_1khz",
        law="npftcsc", gains=None, options=None, duration=None, substeps: int = 2,
        torque_limit=None, command_timeout: float = COMMAND_TIMEOUT_S, record: bool = False):
    """One closed-loop run of ``scenario`` under the realtime timing model.

    Parameters
    ----------
    timing : TimingParams or Schedule
        The timing to draw (with ``seed``) or an already drawn schedule.
    lc, preset, law, gains, options :
        As in ``offline.simulate`` (the scenario's controller section, then these).
    duration : float, optional
        Override the scenario's duration [s]; the rate is the scenario's.
    torque_limit : pair of floats, optional
        The plant's actuator limit [N m] (``arm_sim``'s ``torque_limit``: :data:`TORQUE_LIMIT`);
        None: no limit (as ``offline.simulate``).
    command_timeout : float
        Zero torque once the held command is older than this [s] (in sim steps); 0 disables.
    record : bool
        Keep the whole trace in the result (else only what the metrics and the timing
        statistics need).

    Returns
    -------
    dict
        ``metrics`` (``arm_scenario.metrics.summarize``), ``timing`` (answered fraction, delay
        histogram at the acting step, timed-out steps), and ``trace`` when ``record``.
    """
    substeps = int(substeps)
    if substeps < 2:
        raise ValueError(f"substeps: need at least 2 RK4 sub-steps per control period, got {substeps}")
    config, model = run_config(scenario, lc=lc, preset=preset, law=law, gains=gains, options=options)
    dt = config.dt
    duration = float(scenario.duration if duration is None else duration)
    T = max(1, int(round(duration / dt)))
    sched = timing if isinstance(timing, Schedule) else schedule(T, dt, timing, seed)
    if sched.answered.shape[0] < T:
        raise ValueError(f"timing: the schedule covers {sched.answered.shape[0]} states, the run needs {T}")
    lim = (math.inf, math.inf) if torque_limit is None else (float(torque_limit[0]), float(torque_limit[1]))
    h = dt / substeps
    S2 = 2 * substeps
    P = plant_params(model)
    t = np.arange(T) * dt
    block = _sample_block(scenario.signals.sample(t))                          # (T, 14, n)
    d = np.asarray(scenario.disturbance.value(np.arange(T * S2 + 1) * (0.5 * h)), dtype=float)
    joint = np.full((T + 1, len(DIAG_JOINT_FIELDS), _N), np.nan)
    q_tr = np.full((T + 1, _N), np.nan)
    dq_tr = np.full((T + 1, _N), np.nan)
    tau_tr = np.full((T + 1, _N), np.nan)
    floored = np.zeros(T + 1, dtype=bool)
    src = np.full(T, -1, dtype=np.int64)       # state whose answer acted over step k (-1: zero torque)
    timed_out = np.zeros(T, dtype=bool)
    answered, act_step = sched.answered, sched.act_step
    q1, q2 = (float(v) for v in scenario.q0)
    w1, w2 = (float(v) for v in scenario.dq0)
    state = init_state(0.0, np.array([q1, q2]), np.array([w1, w2]), config)
    pending = []                  # (act_step, state index, torque) of answers not acting yet, in order
    held, held_k, held_src = (0.0, 0.0), 0, -1
    applied_last = [0.0, 0.0]     # effort of state k: the torque applied over step k - 1
    n = T
    with np.errstate(all="ignore"):
        for k in range(T):
            q_tr[k] = (q1, q2)
            dq_tr[k] = (w1, w2)
            if answered[k]:
                tau, state, diag = step(k * dt, [q1, q2], [w1, w2], state, config,
                                        sample=SampleRow(block[k].tolist()), out=joint[k],
                                        applied=applied_last)
                floored[k] = diag["floored"]
                t1, t2 = tau.tolist()
                pending.append((int(act_step[k]), k, (t1, t2)))
            while pending and pending[0][0] <= k:       # received before step k was integrated
                a, j, cmd = pending.pop(0)
                held, held_k, held_src = cmd, a, j
            u1, u2 = held
            u1 = -lim[0] if u1 < -lim[0] else (lim[0] if u1 > lim[0] else u1)
            u2 = -lim[1] if u2 < -lim[1] else (lim[1] if u2 > lim[1] else u2)
            if command_timeout > 0 and (k - held_k) * dt > command_timeout:
                u1 = u2 = 0.0
                timed_out[k] = True
            else:
                src[k] = held_src
            tau_tr[k] = (u1, u2)
            applied_last = [u1, u2]
            x, finite = plant_period_floats(P, (q1, q2, w1, w2), u1, u2, d[k * S2:(k + 1) * S2 + 1].tolist(), h)
            if not finite:
                # as offline: the trace ends with the state that is no longer finite, at t_k+1
                q_tr[k + 1] = x[:2] if all(map(math.isfinite, x[:2])) else np.nan
                n = k + 2
                break
            q1, q2, w1, w2 = x
    n = min(n, T)
    trace = _trace(joint, q_tr, dq_tr, tau_tr, floored, block, answered, n, dt, config)
    stats = timing_stats(src[:n], answered[:n], timed_out[:n])
    out = {"metrics": _metrics.summarize(trace, duration=duration, dt=dt), "timing": stats}
    if record:
        trace["src"] = src[:n]
        trace["timed_out"] = timed_out[:n]
        out["trace"] = trace
    return out


def _trace(joint, q_tr, dq_tr, tau_tr, floored, block, answered, n, dt, config):
    """The metrics' trace: the law's diagnostics where a state was answered, else ``q``, ``dq``, the
    signals and ``e1`` (eq. 9, the position map of eq. 7) computed from the state."""
    names = {name: j for j, name in enumerate(DIAG_JOINT_FIELDS)}
    trace = {"t": np.arange(n) * dt, "q": q_tr[:n], "dq": dq_tr[:n], "tau": tau_tr[:n],
             "tau_cmd": joint[:n, names["tau_cmd"]], "floored": floored[:n]}
    fields = ("yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")
    sf = {"yd": 0, "pos_lo": 2, "pos_hi": 3, "vel_lo": 6, "vel_hi": 7, "trk_lo": 10, "trk_hi": 11}
    for f in fields:
        trace[f] = block[:n, sf[f]]
    e1 = joint[:n, names["e1"]].copy()
    miss = ~answered[:n]
    if np.any(miss):
        floor = config.options["margin_floor"]
        q, yd, lo, hi = trace["q"][miss], trace["yd"][miss], trace["pos_lo"][miss], trace["pos_hi"][miss]
        with np.errstate(all="ignore"):
            e1[miss] = phi_inv(q, lo, hi, floor)[0] - phi_inv(yd, lo, hi, floor)[0]
    trace["e1"] = e1
    return trace
