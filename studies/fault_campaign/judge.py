"""Judging one realtime run from the states the simulator wrote, on the simulator's clock.

Each state a probe took (``studies.bench.probe.SystemProbe.states``: ``(recv, stamp, names,
position, velocity, effort, sent)``) is judged against the scenario's bounds at its own
stamp, never at the probe's receive time: a probe starved under load took states up to
0.7 s after they were stepped (tests/test_supervised_faults.py). A wall-clock instant (when a
signal was sent) becomes a simulator time through the DDS source timestamp ``sent`` of the
last state written before it (:func:`sim_time_at`).

The numbers are those of ``ftc_controller.core.supervised.simulate_supervised`` for one run,
so that the realtime and the offline tables read alike:

- ``violations``: states on or outside a position / velocity bound (strict inside is inside);
- ``time_outside_after_end``: from the fault's end to the first state from which every
  state is strictly inside every position and velocity bound [s]; 0 when none is outside
  after the end, nan when the run ends outside;
- ``time_to_funnel``: from then until the mapped error (eq. 7 of [1],
  ``core.funnel.mapped_error``) stays strictly inside the *configured* tracking funnel
  [s], nan when it never does;
- ``max_excursion``: the largest distance past a position bound [rad] (and
  ``max_vel_excursion`` past a velocity bound [rad/s]) over the run, 0 when none.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 3 and 7, Remark 10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftc_controller.core.funnel import mapped_error

__all__ = ["Trace", "trace_of", "sim_time_at", "judge", "inside_mask"]


@dataclass
class Trace:
    """The states of one run in stamp order: ``t`` ``(T,)``, ``q``, ``dq``, ``effort`` ``(T, n)``,
    ``sent`` ``(T,)`` (DDS source timestamps, wall clock [s])."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray
    sent: np.ndarray


def trace_of(states) -> Trace:
    """The probe's state tuples as a :class:`Trace` (sorted by stamp, one state per stamp).

    Raises
    ------
    ValueError
        When there is no state.
    """
    if not states:
        raise ValueError("states: the probe received no JointState")
    rows = sorted(states, key=lambda s: s[1])
    t = np.array([s[1] for s in rows], dtype=float)
    keep = np.concatenate(([True], np.diff(t) > 0))
    rows = [r for r, k in zip(rows, keep) if k]
    return Trace(t=t[keep], q=np.array([r[3] for r in rows], dtype=float),
                 dq=np.array([r[4] for r in rows], dtype=float),
                 effort=np.array([r[5] for r in rows], dtype=float),
                 sent=np.array([r[6] for r in rows], dtype=float))


def sim_time_at(trace: Trace, wall: float, *, clock_runs: bool = True) -> float:
    """The simulator's time at the wall-clock instant ``wall`` (``time.time()`` seconds).

    From the last state written at or before ``wall``: its stamp plus the wall time since it
    was written when the simulator kept stepping (``clock_runs``), its stamp alone when the
    simulator itself was stopped (its clock stopped with it). Before the first state: the
    first stamp.
    """
    i = int(np.searchsorted(trace.sent, wall, side="right")) - 1
    if i < 0:
        return float(trace.t[0])
    return float(trace.t[i] + (wall - trace.sent[i] if clock_runs else 0.0))


def inside_mask(trace: Trace, signals) -> tuple[np.ndarray, np.ndarray, object]:
    """``(position inside, velocity inside)`` per state ``(T,)`` (strictly, every joint) and the sample."""
    s = signals.sample(trace.t)
    pos = np.all((trace.q > s.pos_lo) & (trace.q < s.pos_hi), axis=-1)
    vel = np.all((trace.dq > s.vel_lo) & (trace.dq < s.vel_hi), axis=-1)
    return pos, vel, s


def judge(trace: Trace, signals, *, t_start: float, t_end: float, dt: float) -> dict:
    """The numbers of one run (module doc) for a fault from ``t_start`` to ``t_end`` (sim time [s]).

    Parameters
    ----------
    trace : Trace
        The run's states.
    signals : arm_scenario.signals.Signals
        The scenario's time functions (bounds, reference, configured funnel).
    t_start, t_end : float
        The fault on the simulator's clock (equal for ``none``).
    dt : float
        The simulator's step [s] (a state's time covers one step).

    Returns
    -------
    dict
        JSON-ready: ``states``, ``missing_states`` (stamp gaps the probe has no state for),
        ``violations`` ``{position, velocity, any}``, ``first_violation_at``,
        ``time_outside_after_end``, ``time_to_funnel``, ``end_inside``, ``max_excursion``,
        ``max_vel_excursion``, ``max_abs_tau`` (per joint, the reported effort), ``t_start``,
        ``t_end``, ``t_last``.
    """
    t = trace.t
    pos_in, vel_in, s = inside_mask(trace, signals)
    inside = pos_in & vel_in
    e1 = mapped_error(trace.q, s.yd, s.pos_lo, s.pos_hi)
    in_funnel = np.all((e1 > s.trk_lo) & (e1 < s.trk_hi), axis=-1)

    out_after = np.nonzero(~inside & (t >= t_end))[0]
    end_inside = bool(inside[-1])
    inside_at = float(t[out_after[-1]] + dt) if out_after.size else t_end
    time_outside = max(inside_at - t_end, 0.0) if end_inside else math.nan
    off = np.nonzero(~in_funnel)[0]
    funnel_at = inside_at if not off.size or t[off[-1]] < inside_at else float(t[off[-1]] + dt)
    time_to_funnel = funnel_at - inside_at if end_inside and bool(in_funnel[-1]) else math.nan

    gaps = np.round(np.diff(t) / dt).astype(np.int64) - 1 if t.size > 1 else np.zeros(0, np.int64)
    bad = np.nonzero(~inside)[0]
    exc = np.maximum(s.pos_lo - trace.q, trace.q - s.pos_hi)
    vexc = np.maximum(s.vel_lo - trace.dq, trace.dq - s.vel_hi)
    return {
        "states": int(t.size), "missing_states": int(np.sum(gaps[gaps > 0])),
        "violations": {"position": int(np.sum(~pos_in)), "velocity": int(np.sum(~vel_in)),
                       "any": int(bad.size)},
        "first_violation_at": float(t[bad[0]]) if bad.size else None,
        "time_outside_after_end": time_outside, "time_to_funnel": time_to_funnel,
        "end_inside": end_inside,
        "max_excursion": max(float(np.max(exc)), 0.0), "max_vel_excursion": max(float(np.max(vexc)), 0.0),
        "max_abs_tau": np.max(np.abs(trace.effort), axis=0).tolist(),
        "t_start": float(t_start), "t_end": float(t_end), "t_last": float(t[-1]),
    }
