"""Performance metrics of Section 4 / Table 2 of [1] (control_law.md section 7), on a trace.

A *trace* is a dict of arrays keyed by ``ftc_msgs_py.layouts.DIAGNOSTIC_FIELDS``
names, time axis first: ``t`` ``(T,)``; per-joint fields ``(T, ..., n)``
(any batch axes between time and joint). Used here: ``t``, ``q``, ``dq``,
``yd``, ``e1``, the bounds ``pos_lo/hi``, ``vel_lo/hi``, ``trk_lo/hi`` and
the torque (``tau`` if present, the torque applied, else ``tau_cmd``)::

    E1  = q - y_d                                     (actual tracking error)
    IAE = sum_i  integral |E1_i| dt
    ISE = integral |E1|^2 dt
    CE  = sum_i  1 / (tau_rated_i^2 Ts) integral tau_i^2 dt,   tau_rated = [20, 5] N m, Ts = duration

Integrals are left Riemann sums over the control steps: each sample holds
until the next one (exact for the zero-order-held torque). ``dt`` fixes the
step; without it the steps come from ``diff(t)`` (the last one repeats the
median step).

Violations are counted in control steps with a state *on or outside* its
bound (any joint): position ``q``, velocity ``dq``, tracking ``e1`` (the
mapped tracking error of eq. 9 against ``trk_lo/hi``; NPCSC does not impose
that bound, it is still measured). A step with a non-finite ``q``, ``dq`` or
torque is not a completed step: it is left out of every sum, and the run is
``completed = False``.

The sums are accumulated by :func:`accumulate` and can be merged over
consecutive chunks of a trace (:func:`merge`), so long batched runs need
not keep the whole trace; :func:`finish` turns them into the JSON metrics.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4, Table 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BOUNDS", "TAU_RATED", "METRIC_FIELDS", "Totals", "accumulate", "merge", "finish",
           "summarize", "summarize_batch", "completed_steps", "violation_masks", "rated_torques"]

#: Bound name -> (state field, lower bound field, upper bound field).
BOUNDS = {
    "position": ("q", "pos_lo", "pos_hi"),
    "velocity": ("dq", "vel_lo", "vel_hi"),
    "tracking": ("e1", "trk_lo", "trk_hi"),
}

#: Rated torques of Section 4 of [1] [N m].
TAU_RATED = (20.0, 5.0)


def rated_torques(effort_limits=None) -> tuple:
    """The rated torque per joint of CE [N m]: the one rule for every arm.

    Parameters
    ----------
    effort_limits : sequence of float, optional
        The URDF's effort limit per joint of a robot (``inf``, ``0`` or
        ``nan`` where it names none). ``None``: the paper's two-link arm of
        the ``model:`` block.

    Returns
    -------
    tuple of float
        ``TAU_RATED`` = ``(20, 5)`` (Section 4 of [1]) for the two-link arm;
        else the effort limits, 1 N m where a joint has none.

    Examples
    --------
    >>> rated_torques()
    (20.0, 5.0)
    >>> rated_torques([300.0, float("inf"), 0.0])
    (300.0, 1.0, 1.0)
    """
    if effort_limits is None:
        return TAU_RATED
    return tuple(float(v) if np.isfinite(v) and v > 0 else 1.0
                 for v in np.asarray(effort_limits, dtype=float).reshape(-1))

#: Trace fields the metrics read (besides ``t``).
METRIC_FIELDS = ("q", "dq", "yd", "e1", "tau", "tau_cmd", "floored",
                 "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")


@dataclass
class Totals:
    """Running sums of a trace (one entry per run of a batch; ``...`` = batch shape)."""

    iae: np.ndarray          #: (..., n) integral |E1_i|
    ise: np.ndarray          #: (...)    integral |E1|^2
    energy: np.ndarray       #: (..., n) integral tau_i^2
    max_abs_tau: np.ndarray  #: (..., n)
    steps: np.ndarray        #: (...)    completed (finite) steps
    nonfinite: np.ndarray    #: (...)    any non-finite step
    floored: np.ndarray      #: (...)    steps with a floored map margin
    violations: dict         #: bound -> (...) steps on/outside it
    first: dict              #: bound -> (...) time of the first such step (nan: none)
    first_joint: dict        #: bound -> (...) 0-based joint of the first such step (-1: none)
    first_side: dict         #: bound -> (...) -1 lower, +1 upper, 0 none
    time: float              #: duration covered [s] (sum of the step weights)


def accumulate(trace: dict, *, dt: float | None = None) -> Totals:
    """The sums of one trace (or one chunk of it)."""
    t = np.asarray(trace["t"], dtype=float).reshape(-1)
    T = t.shape[0]
    q = np.asarray(trace["q"], dtype=float)
    batch = q.shape[1:-1]
    wt = _weights(t, dt)
    w = wt.reshape((T,) + (1,) * (len(batch) + 1))
    tau = _torque(trace)
    with np.errstate(all="ignore"):
        ok = completed_steps(trace)
        okj = ok[..., None]
        absE = np.abs(q - _field(trace, "yd", q.shape))
        absE[~np.broadcast_to(okj, absE.shape)] = 0.0
        tau_ok = np.where(okj, tau, 0.0)
        totals = Totals(
            iae=np.einsum("t...,t->...", absE, wt),
            ise=np.einsum("t...,t->...", np.einsum("...n,...n->...", absE, absE), wt),
            energy=np.einsum("t...,t->...", tau_ok * tau_ok, wt),
            max_abs_tau=np.max(np.abs(tau_ok), axis=0) if T else np.zeros(q.shape[1:]),
            steps=np.sum(ok, axis=0),
            nonfinite=~np.all(ok, axis=0),
            floored=np.sum(ok & _floored(trace, ok.shape), axis=0),
            violations={}, first={}, first_joint={}, first_side={},
            time=float(np.sum(wt)),
        )
        for name, (bad, below, above) in violation_masks(trace, ok=ok).items():
            totals.violations[name] = np.sum(bad, axis=0)
            hit = np.any(bad, axis=0)
            totals.first[name] = np.full(batch, np.nan)
            totals.first_joint[name] = np.full(batch, -1)
            totals.first_side[name] = np.zeros(batch, dtype=int)
            if np.any(hit):
                k = np.argmax(bad, axis=0)                                    # first bad step
                row_lo = np.take_along_axis(below, k[None, ..., None], axis=0)[0]
                row_hi = np.take_along_axis(above, k[None, ..., None], axis=0)[0]
                j = np.argmax(row_lo | row_hi, axis=-1)
                side = np.where(np.take_along_axis(row_lo, j[..., None], axis=-1)[..., 0], -1, 1)
                totals.first[name] = np.where(hit, t[k], np.nan)
                totals.first_joint[name] = np.where(hit, j, -1)
                totals.first_side[name] = np.where(hit, side, 0)
    return totals


def _torque(trace: dict) -> np.ndarray:
    return np.asarray(trace["tau"] if "tau" in trace else trace["tau_cmd"], dtype=float)


def completed_steps(trace: dict) -> np.ndarray:
    """``(T, ...)``: the steps with finite ``q``, ``dq`` and torque (the steps every metric counts)."""
    q = np.asarray(trace["q"], dtype=float)
    with np.errstate(all="ignore"):
        return np.all(np.isfinite(q + np.asarray(trace["dq"], dtype=float) + _torque(trace)), axis=-1)


def violation_masks(trace: dict, *, ok: np.ndarray | None = None) -> dict:
    """Per bound of :data:`BOUNDS`: ``(bad, below, above)``, the one violation criterion.

    ``below``/``above`` ``(T, ..., n)``: the joint's state on or below its lower
    bound / on or above its upper bound (NaN never is); ``bad`` ``(T, ...)``:
    a completed step (``ok``, default :func:`completed_steps`) whose smallest
    bound margin over the joints is <= 0 (a NaN margin makes it not bad). :func:`accumulate` counts ``bad``; interval lists and live
    counts use the same masks, so their numbers agree with the metrics'.
    A missing state or bound field gives no violation.
    """
    q = np.asarray(trace["q"], dtype=float)
    if ok is None:
        ok = completed_steps(trace)
    out = {}
    with np.errstate(invalid="ignore"):
        for name, (state, lo_name, hi_name) in BOUNDS.items():
            if lo_name not in trace or hi_name not in trace:
                none = np.zeros(q.shape, dtype=bool)
                out[name] = (np.zeros(q.shape[:-1], dtype=bool), none, none)
                continue
            x = np.asarray(trace[state], dtype=float) if state in trace else np.full(q.shape, np.nan)
            d_lo = x - _field(trace, lo_name, q.shape)     # <= 0: on or below the lower bound
            d_hi = _field(trace, hi_name, q.shape) - x     # <= 0: on or above the upper bound
            bad = (np.min(np.minimum(d_lo, d_hi), axis=-1) <= 0.0) & ok
            below, above = d_lo <= 0.0, d_hi <= 0.0
            out[name] = (bad, below, above)
    return out


def merge(a: Totals, b: Totals) -> Totals:
    """The sums of two consecutive chunks (``a`` first)."""
    out = Totals(iae=a.iae + b.iae, ise=a.ise + b.ise, energy=a.energy + b.energy,
                 max_abs_tau=np.maximum(a.max_abs_tau, b.max_abs_tau), steps=a.steps + b.steps,
                 nonfinite=a.nonfinite | b.nonfinite, floored=a.floored + b.floored,
                 violations={}, first={}, first_joint={}, first_side={}, time=a.time + b.time)
    for name in BOUNDS:
        out.violations[name] = a.violations[name] + b.violations[name]
        take_a = ~np.isnan(a.first[name])
        out.first[name] = np.where(take_a, a.first[name], b.first[name])
        out.first_joint[name] = np.where(take_a, a.first_joint[name], b.first_joint[name])
        out.first_side[name] = np.where(take_a, a.first_side[name], b.first_side[name])
    return out


def finish(totals: Totals, *, tau_rated=TAU_RATED, duration: float | None = None):
    """The JSON metrics (system.md "JSON metrics") of :class:`Totals`.

    Returns one dict for a single run, a list of dicts (one per run, in
    C order of the batch axes) for a batch. Keys: ``IAE``, ``ISE``, ``CE``,
    ``violations`` ``{position, velocity, tracking}`` (steps), ``max_abs_tau``,
    ``steps`` (completed steps), ``completed``, ``first_violation`` (time or
    ``None`` per bound), ``first_violation_at`` (per bound ``None`` or
    ``{"t", "joint" (1-based, as x_{k,i} of the paper), "side": "lo"|"hi"}``),
    ``floored_steps``, ``duration`` (Ts of CE) and ``IAE_per_joint`` (``IAE`` is their sum).
    ``tau_rated``: one rated torque per joint (the paper's ``(20, 5)`` for its two-link arm).
    """
    Ts = float(duration) if duration is not None else totals.time
    rated = np.asarray(tau_rated, dtype=float)
    ce = np.sum(totals.energy / (rated ** 2 * Ts), axis=-1) if Ts > 0 else np.zeros(totals.ise.shape)
    iae = np.sum(totals.iae, axis=-1)
    batch = totals.ise.shape
    runs = []
    for idx in np.ndindex(*batch):
        first, first_at = {}, {}
        for name in BOUNDS:
            tv = float(f"{float(totals.first[name][idx]):.12g}")   # k dt without its rounding tail
            first[name] = None if np.isnan(tv) else tv
            first_at[name] = None if np.isnan(tv) else {
                "t": tv, "joint": int(totals.first_joint[name][idx]) + 1,
                "side": "lo" if int(totals.first_side[name][idx]) < 0 else "hi"}
        runs.append({
            "IAE": float(iae[idx]),
            "IAE_per_joint": [float(v) for v in totals.iae[idx]],
            "ISE": float(totals.ise[idx]),
            "CE": float(ce[idx]),
            "violations": {name: int(totals.violations[name][idx]) for name in BOUNDS},
            "max_abs_tau": [float(v) for v in totals.max_abs_tau[idx]],
            "steps": int(totals.steps[idx]),
            "completed": not bool(totals.nonfinite[idx]),
            "first_violation": first,
            "first_violation_at": first_at,
            "floored_steps": int(totals.floored[idx]),
            "duration": Ts,
        })
    return runs[0] if batch == () else runs


def summarize(trace: dict, *, tau_rated=TAU_RATED, duration: float | None = None,
              dt: float | None = None) -> dict:
    """Metrics of a single-run trace (``q`` of shape ``(T, n)``), see the module doc.

    ``duration`` is ``Ts`` of CE (default: the time the trace covers).
    """
    if np.ndim(trace["q"]) != 2:
        raise ValueError(f"summarize: expected a single run with q of shape (T, n), got "
                         f"{np.shape(trace['q'])}; use summarize_batch")
    return finish(accumulate(trace, dt=dt), tau_rated=tau_rated, duration=duration)


def summarize_batch(trace: dict, *, tau_rated=TAU_RATED, duration: float | None = None,
                    dt: float | None = None) -> list[dict]:
    """Metrics of each run of a batched trace (``q`` of shape ``(T, ..., n)``)."""
    out = finish(accumulate(trace, dt=dt), tau_rated=tau_rated, duration=duration)
    return [out] if isinstance(out, dict) else out


def _weights(t: np.ndarray, dt: float | None) -> np.ndarray:
    if dt is not None:
        return np.full(t.shape, float(dt))
    if t.shape[0] < 2:
        return np.zeros(t.shape)
    step = np.diff(t)
    return np.append(step, np.median(step))


def _field(trace: dict, name: str, shape) -> np.ndarray:
    """A per-joint field broadcast to ``shape`` ``(T, ..., n)`` (shared fields may lack the batch axes)."""
    x = np.asarray(trace[name], dtype=float)
    if x.ndim < len(shape):
        x = x.reshape(x.shape[:1] + (1,) * (len(shape) - x.ndim) + x.shape[1:])
    return np.broadcast_to(x, shape)


def _floored(trace: dict, shape) -> np.ndarray:
    if "floored" not in trace:
        return np.zeros(shape, dtype=bool)
    f = np.asarray(trace["floored"])
    f = f.reshape(f.shape + (1,) * (len(shape) - f.ndim))
    return np.broadcast_to(f != 0, shape)
