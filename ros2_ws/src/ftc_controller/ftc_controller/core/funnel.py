"""Re-planned tracking funnel (Remark 10 of [1]): a funnel that contains the error at (re-)engagement.

Remark 10 of [1] prescribes the tracking bounds ``lo_e(t) < e1(t) < hi_e(t)``
(``hi_e = (2.5 - 0.1) e^(-5t) + 0.1`` in Section 4) and needs the initial
mapped error ``e1(0)`` strictly inside them. When the law engages at ``t0``
with an error ``e0`` outside the configured funnel, or inside it but with a
funnel that shrinks faster than the velocity bounds let the arm close the
error, the law asks for velocities beyond their bounds (control_law.md
section 8). The re-planned funnel, per joint and side::

    hi(t) = hi_cfg(t) + c_hi e^(-lam (t - t0))      hi'(t) = hi_cfg'(t) - lam c_hi e^(-lam (t - t0))
    lo(t) = lo_cfg(t) - c_lo e^(-lam (t - t0))      lo'(t) = lo_cfg'(t) + lam c_lo e^(-lam (t - t0))

is the configured one plus an excess that decays at ``lam``; it is never
narrower than the configured one and tends to it.

The rate ``lam`` the velocity bounds allow. Let ``D0 = |q0 - y_d(t0)|`` be
the physical error and ``h(t)`` the speed by which the joint may move
faster than the reference toward it inside the velocity bounds shrunk by
``vel_margin`` (``y_d' - vel_lo`` when ``q > y_d``, ``vel_hi - y_d'``
otherwise). An error decaying as ``D0 e^(-lam tau)`` needs the closing
speed ``lam D0 e^(-lam tau)``, so it is feasible when
``lam D0 <= kappa min_tau h(t0 + tau) e^(lam tau)`` over the horizon; the
largest such ``lam`` (bisection, capped at ``lam_max``) is used, ``kappa``
in ``(0, 1]`` covering the non-uniform Jacobian of the map (eq. 7) and the
bounds' own motion. The mapped envelope is ``E(t) = e_bar e^(-lam (t -
t0))`` with ``e_bar = |e0| (1 + rel_margin) + abs_margin`` on the side of
``e0`` (``abs_margin`` on the other); the smallest excess with
``hi(t) >= E(t)`` on the horizon is
``c_hi = max(0, e_bar - min_tau hi_cfg(t0 + tau) e^(lam tau))``.
:func:`plan_funnel` keeps the configured funnel (``c = 0``) where it already
contains the envelope built with the full headroom (``kappa = 1``): the
paper's start keeps the paper's funnel (``lam = 4.6, 9.2`` there, ``c = 0``).
Elsewhere it uses ``kappa = 0.3`` and ``e_bar = 2 |e0| + 0.02`` (measured:
with ``kappa = 0.8`` and ``e_bar = 1.1 |e0|`` the law, re-engaged near a
position bound after an outage, left the re-planned funnel within 10 ms at
its torque limits and cycled between tracking and recovery).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 7, 9 and Remark 10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm_scenario.signals import SAMPLE_FIELDS, Sample, SampleRow

__all__ = ["FunnelPlan", "mapped_error", "plan_funnel", "replan_funnel", "with_funnel", "configured"]

_TRK = tuple(SAMPLE_FIELDS.index(f) for f in ("trk_lo", "trk_hi", "trk_dlo", "trk_dhi"))


def mapped_error(q, yd, lo, hi):
    """``e1 = Phi1^-1(q) - Phi1^-1(y_d)`` (eqs. 7, 9): ``ln((q - lo)/(hi - q)) - ln((y_d - lo)/(hi - y_d))``.

    Non-finite (nan) where ``q`` or ``y_d`` is on or outside its bounds.
    """
    with np.errstate(all="ignore"):
        q, yd, lo, hi = (np.asarray(x, dtype=float) for x in (q, yd, lo, hi))
        inside = (q > lo) & (q < hi) & (yd > lo) & (yd < hi)
        e = np.log((q - lo) / (hi - q)) - np.log((yd - lo) / (hi - yd))
    return np.where(inside, e, np.nan)


@dataclass(frozen=True)
class FunnelPlan:
    """A re-planned funnel (module doc): ``t0``, ``lam``, ``c_lo``, ``c_hi`` (``(..., n)``; ``t0`` ``(...)``).

    ``replanned``: ``(..., n)`` True where an excess is non-zero.
    """

    t0: np.ndarray
    lam: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray

    @property
    def replanned(self) -> np.ndarray:
        return (self.c_lo > 0) | (self.c_hi > 0)

    def bounds(self, t, lo, hi, dlo, dhi):
        """``(lo, hi, dlo, dhi)`` of the re-planned funnel from the configured ones at ``t``."""
        tau = np.asarray(t, dtype=float) - np.asarray(self.t0, dtype=float)
        decay = np.exp(-self.lam * np.maximum(tau, 0.0)[..., None])
        xl, xh = self.c_lo * decay, self.c_hi * decay
        return (np.asarray(lo) - xl, np.asarray(hi) + xh, np.asarray(dlo) + self.lam * xl,
                np.asarray(dhi) - self.lam * xh)

    def select(self, mask, other: "FunnelPlan") -> "FunnelPlan":
        """Rows of ``other`` where ``mask`` (``(...)``) is True, of ``self`` elsewhere (batched re-plans)."""
        m = np.asarray(mask, dtype=bool)
        pick = lambda a, b, extra: np.where(m[(...,) + (None,) * extra], b, a)   # noqa: E731
        return FunnelPlan(pick(self.t0, other.t0, 0), pick(self.lam, other.lam, 1),
                          pick(self.c_lo, other.c_lo, 1), pick(self.c_hi, other.c_hi, 1))


def configured(shape, n) -> FunnelPlan:
    """The plan with no excess (the configured funnel)."""
    z = np.zeros(tuple(shape) + (n,))
    return FunnelPlan(np.zeros(tuple(shape)), np.ones(tuple(shape) + (n,)), z, z.copy())




def plan_funnel(t0, q0, signals, *, check_kappa=1.0, check_margin=0.1, **options) -> FunnelPlan:
    """The configured funnel where it can be met, a re-planned one elsewhere (per joint).

    The configured funnel is kept (no excess) where :func:`replan_funnel` with the
    full velocity headroom (``kappa = check_kappa``, ``rel_margin = check_margin``)
    needs no excess: the funnel can be met. Elsewhere the funnel is
    :func:`replan_funnel` with ``options`` (a conservative ``kappa``, ``e0`` in the
    middle of its half of the funnel: the law is not driven at its torque limits
    by the map of a barely containing funnel).
    """
    check = replan_funnel(t0, q0, signals, **{**options, "kappa": check_kappa, "rel_margin": check_margin})
    plan = replan_funnel(t0, q0, signals, **options)
    keep = ~check.replanned
    z = np.zeros_like(plan.c_lo)
    return FunnelPlan(t0=plan.t0, lam=np.where(keep, check.lam, plan.lam), c_lo=np.where(keep, z, plan.c_lo),
                      c_hi=np.where(keep, z, plan.c_hi))


def replan_funnel(t0, q0, signals, *, vel_margin=0.05, kappa=0.3, rel_margin=1.0, abs_margin=0.02,
                  lam_max=20.0, lam_min=0.2, horizon=4.0, dt=2e-3) -> FunnelPlan:
    """Re-plan the tracking funnel at ``t0`` for the position ``q0`` (module doc).

    Parameters
    ----------
    t0 : float or array ``(...)``
        Engagement time(s) [s].
    q0 : array_like ``(..., n)``
        Positions at ``t0``, strictly inside the position bounds.
    signals : TimeSignals
        The scenario's time signals (reference, bounds, configured funnel).
    vel_margin : float
        Shrink of the velocity bounds (fraction of their width) for the rate.
    kappa : float
        Fraction of the velocity headroom the envelope may use, in ``(0, 1]``.
    rel_margin, abs_margin : float
        ``e_bar = |e0| (1 + rel_margin) + abs_margin``: ``e0`` strictly inside.
    lam_max, lam_min : float
        Range of the rate [1/s] (``lam_min`` where there is no headroom).
    horizon, dt : float
        Grid on which the minima are taken [s].
    """
    t0 = np.asarray(t0, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    if not (0.0 < kappa <= 1.0):
        raise ValueError(f"funnel.kappa: must be in (0, 1], got {kappa!r}")
    tau = np.arange(0.0, horizon + 0.5 * dt, dt)                             # (K,)
    times = (t0[..., None] + tau).reshape(-1)
    s = signals.sample(times)
    shp = t0.shape + (tau.size, q0.shape[-1])
    get = lambda name: np.asarray(getattr(s, name)).reshape(shp)            # noqa: E731
    yd, yd_dot = get("yd"), get("yd_dot")
    vlo, vhi = get("vel_lo"), get("vel_hi")
    w = vhi - vlo
    vlo, vhi = vlo + vel_margin * w, vhi - vel_margin * w
    pos_lo, pos_hi = get("pos_lo")[..., 0, :], get("pos_hi")[..., 0, :]
    e0 = mapped_error(q0, yd[..., 0, :], pos_lo, pos_hi)
    if not np.all(np.isfinite(e0)):
        raise ValueError("plan_funnel: q0 must be strictly inside the position bounds (mapped error not finite)")
    D0 = np.abs(q0 - yd[..., 0, :])
    h = np.where((q0 > yd[..., 0, :])[..., None, :], yd_dot - vlo, vhi - yd_dot)   # (..., K, n)
    h = np.moveaxis(h, -2, -1)                                                   # (..., n, K)

    def ok(lam):          # lam (..., n): feasible where lam D0 <= kappa min h e^(lam tau)
        return lam * D0 <= kappa * np.min(h * np.exp(lam[..., None] * tau), axis=-1)

    lo_l = np.full(D0.shape, lam_min)
    hi_l = np.full(D0.shape, lam_max)
    good_max = ok(hi_l)
    for _ in range(30):
        mid = 0.5 * (lo_l + hi_l)
        good = ok(mid)
        lo_l = np.where(good, mid, lo_l)
        hi_l = np.where(good, hi_l, mid)
    lam = np.where(good_max, lam_max, lo_l)
    grow = np.exp(lam[..., None] * tau)                                          # (..., n, K)
    cfg_lo = np.moveaxis(get("trk_lo"), -2, -1)
    cfg_hi = np.moveaxis(get("trk_hi"), -2, -1)
    e_hi = np.maximum(e0, 0.0) * (1.0 + rel_margin) + abs_margin
    e_lo = np.minimum(e0, 0.0) * (1.0 + rel_margin) - abs_margin
    c_hi = np.maximum(0.0, e_hi - np.min(cfg_hi * grow, axis=-1))
    c_lo = np.maximum(0.0, np.max(cfg_lo * grow, axis=-1) - e_lo)
    return FunnelPlan(t0=t0, lam=lam, c_lo=c_lo, c_hi=c_hi)


def with_funnel(sample, t, plan: FunnelPlan | None):
    """``sample`` with its tracking fields replaced by ``plan``'s funnel at ``t`` (the law unchanged).

    ``sample``: a :class:`~arm_scenario.signals.Sample` (fields ``(n,)`` or
    ``(..., n)``) or a :class:`~arm_scenario.signals.SampleRow`; returns the
    same kind (a ``Sample`` whose tracking fields have the plan's batch shape).
    ``plan`` None (or without excess) returns ``sample`` itself.
    """
    if plan is None:
        return sample
    if type(sample) is SampleRow and np.ndim(plan.t0) == 0:
        return _row_with_funnel(sample, t, plan)
    if not np.any(plan.replanned):
        return sample
    cols = [getattr(sample, f) for f in SAMPLE_FIELDS]
    new = plan.bounds(t, *(np.asarray(cols[k], dtype=float) for k in _TRK))
    if isinstance(sample, SampleRow) and np.ndim(plan.t0) == 0:
        cols = list(cols)
        for k, v in zip(_TRK, new):
            cols[k] = v.tolist()
        return SampleRow(cols)
    fields = [np.asarray(c, dtype=float) for c in cols]
    for k, v in zip(_TRK, new):
        fields[k] = v
    return Sample(*fields)


def _row_with_funnel(row: SampleRow, t, plan: FunnelPlan):
    """:func:`with_funnel` of one run's :class:`SampleRow` (the node's path): :meth:`FunnelPlan.bounds`
    in floats, the same operations per joint (the decay one numpy ``exp``, as there)."""
    c_lo, c_hi = plan.c_lo.tolist(), plan.c_hi.tolist()
    if not any(a > 0 or b > 0 for a, b in zip(c_lo, c_hi)):
        return row
    tau = float(t) - float(plan.t0)
    decay = np.exp(-plan.lam * max(tau, 0.0)).tolist()
    cols = list(row.columns)
    lo, hi, dlo, dhi = (cols[k] for k in _TRK)
    lam = plan.lam.tolist()
    xl = [c * d for c, d in zip(c_lo, decay)]
    xh = [c * d for c, d in zip(c_hi, decay)]
    new = ([a - x for a, x in zip(lo, xl)], [a + x for a, x in zip(hi, xh)],
           [a + m * x for a, m, x in zip(dlo, lam, xl)], [a - m * x for a, m, x in zip(dhi, lam, xh)])
    for k, v in zip(_TRK, new):
        cols[k] = v
    return SampleRow(cols)
