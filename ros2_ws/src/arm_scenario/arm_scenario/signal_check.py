"""Up-front check of the reference and the bounds over a time horizon (pure numpy).

A bound such as ``exp(1000*t)``, ``1/(t - 5)``, a ``lo`` that later crosses
``hi`` or a reference that leaves the position bounds parses fine and is
valid at ``t = 0``, but mid-run makes the law's torque non-finite (the node
then drops the command). :func:`check_signals` finds such a set before it
is used: it samples every signal of a :class:`~.signals.TimeSignals` and its
analytic derivative on a grid over ``[t0, t1]`` and returns the earliest
:class:`SignalFault`, or ``None``.

What the law needs of each signal (``shared/spec/control_law.md``):

* every value and every derivative finite: the mapping of section 2 needs
  ``lo, hi, lo', hi'`` (``J``, ``Phi_t``), section 4 needs ``y_d`` and
  ``y_d'`` (``eps_r``, ``eps_r'``);
* ``lo(t) < hi(t)`` for all three pairs: section 2, ``J = (hi - lo) s (1 - s)
  > 0`` (eq. 7; otherwise ``Phi`` is no map onto ``(lo, hi)``);
* the reference strictly inside the position bounds: section 4, ``eps_r =
  Phi1^-1(y_d, t) = ln((y_d - lo1) / (hi1 - y_d))`` exists only there.

Nothing else is required of a bound. In particular the tracking funnel
need not contain 0: section 2 asks ``loe < e1 < hie`` of the *state* ``e1``
(checked at ``t = 0`` for a scenario's initial state, Theorem 1 of [1]),
and the law's target ``eps_e = 0`` is the funnel's midpoint ``e1 = (loe +
hie) / 2`` (eq. 7), not ``e1 = 0``; a funnel away from 0 is a (strange) but
well-defined tracking requirement, and it is not refused. Nor is the
reference's velocity required to lie inside the velocity bounds (no
equation maps ``y_d'`` through ``Phi2``).

The grid
    Points ``t0 + k step`` (and ``t1``), at most ``max_points`` of them (a
    longer horizon gets a coarser step, and then no pole test). Evaluation is vectorised and in
    chunks, so memory stays bounded and a failure early in the horizon
    stops the work. A pole between two grid points (``1/(t - 5.0005)``) is
    finite at both; it is caught because the value then changes against
    the sign of its derivative at both ends (a smooth function can do that
    only by turning twice inside one step, i.e. by changing faster than
    the grid resolves, which is refused too, with that said: a sinusoid is
    refused only above the grid's Nyquist rate, ``omega step > pi``, e.g.
    ``sin(3200*t)`` on the 1 ms grid; ``sin(3000*t)`` passes). A pole of
    even order (``1/(t - a)**2``) between grid points keeps the sign rule
    (the value is about the same at both ends) but turns its derivative
    round: wherever the derivative changes sign inside a step, the turning
    point is found by bisection on that sign, and the value there must be
    finite and within ``_TURN_FACTOR`` x step x the larger end derivative
    of the nearer end value (a smooth turn whose derivative the grid
    resolves stays within 1 x; at a pole the value there is ~1e30 or inf).
    What no sampling finds is a pole whose part of the value is small at
    both ends next to a faster term's (``2 + 0.1*sin(3000*t) +
    1e-9/(t - 5.0005)**2``: 0.004 of 2 at the ends, and the sinusoid's
    derivative keeps its sign across the step); such a signal is as
    expected at every grid point, and the law, stepped on the grid, sees
    nothing else.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025.

Examples
--------
>>> from arm_scenario.signals import TimeSignals
>>> s = TimeSignals.from_spec(reference="0.5*sin(t)",
...                           position=("-0.55 + 0.1*sin(5*t)", "0.45 + 0.1*sin(t)"),
...                           velocity=("-1 + 0.5*cos(0.5*t)", "1 - 0.5*sin(0.5*t)"),
...                           tracking=("-(2.4*exp(-5*t) + 0.1)", "exp(1000*t)"), n=2)
>>> print(check_signals(s, 0.0, 60.0).message(per_joint=()))
constraints.tracking.hi: time derivative not finite at t = 0.703 s (inf, joint 1)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SignalFault", "check_signals", "check_grid", "DEFAULT_STEP", "MAX_POINTS",
           "NOT_FINITE", "UNRESOLVED", "ORDER", "OUTSIDE"]

DEFAULT_STEP = 1e-3
"""Grid step [s]: the 1 kHz control period."""
MAX_POINTS = 600_001
"""Most grid points of one check (600 s at 1 ms); a longer horizon gets a coarser step."""
_CHUNK = 32_768
"""Grid points evaluated at once (bounds the memory of a long horizon)."""
_REL_TOL = 1e-6
"""A change against the derivative's sign counts only above this fraction of the values
(rounding of a nearly flat signal must not count)."""

_TURN_FACTOR = 4.0
"""How far past an end value a turning point inside a step may go, in steps x the larger
end derivative (module doc; a smooth turn with a monotone derivative goes at most 1 x)."""
_BISECTIONS = 64
"""Most halvings of a step to find a turning point (it stops once the brackets are adjacent
doubles: 34 from 1 ms near t = 600 s)."""
_SCALAR_TURNS = 32
"""Up to this many turning steps in a chunk are bisected one by one in floats (faster)."""

NOT_FINITE, UNRESOLVED, ORDER, OUTSIDE = "not_finite", "unresolved", "order", "outside"
_PRIORITY = {NOT_FINITE: 0, UNRESOLVED: 1, ORDER: 2, OUTSIDE: 3}

#: (Sample field prefix, TimeSignals attribute) of the three bound pairs.
_PAIRS = (("pos", "position"), ("vel", "velocity"), ("trk", "tracking"))
_DEFAULT_KEYS = {"reference": "reference", "position": "constraints.position",
                 "velocity": "constraints.velocity", "tracking": "constraints.tracking"}


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _fmt_t(t: float) -> str:
    """Time in seconds to the microsecond, without trailing zeros (``0.71``, ``5``)."""
    text = f"{t:.6f}".rstrip("0").rstrip(".")
    return text if text not in ("", "-0") else "0"


@dataclass(frozen=True)
class SignalFault:
    """The earliest reason a set of signals cannot run the law (see the module doc).

    ``kind``: :data:`NOT_FINITE`, :data:`UNRESOLVED` (a pole or a change the
    grid cannot resolve between ``t`` and ``t_end``), :data:`ORDER` (``lo >=
    hi``) or :data:`OUTSIDE` (the reference on or outside the position
    bounds). ``key``: the signal (``reference``, ``constraints.position.hi``)
    or, for ``ORDER``, the pair (``constraints.velocity``). ``joint``:
    0-based. ``values``: the value (``NOT_FINITE``), the values at both ends
    then the derivatives at both ends, and for a turning point inside the step
    its time and value (``UNRESOLVED``), ``(lo, hi)``
    (``ORDER``) or ``(y_d, lo, hi)`` (``OUTSIDE``). ``derivative``: the fault
    is in the time derivative.
    """

    kind: str
    key: str
    joint: int
    t: float
    values: tuple
    derivative: bool = False
    t_end: float = math.nan
    step: float = DEFAULT_STEP

    def where(self, per_joint=None) -> str:
        """``key[joint]`` when ``key`` is in ``per_joint`` (one expression per joint;
        default: always), else ``key``; the pair key of ``ORDER`` never has an index."""
        if self.kind == ORDER or (per_joint is not None and self.key not in per_joint):
            return self.key
        return f"{self.key}[{self.joint}]"

    def reason(self) -> str:
        """What is wrong, naming the joint, the time and the value(s) (no key)."""
        j = self.joint + 1
        t = _fmt_t(self.t)
        if self.kind == NOT_FINITE:
            what = "time derivative not finite" if self.derivative else "not finite"
            return f"{what} at t = {t} s ({self.values[0]}, joint {j})"
        if self.kind == UNRESOLVED:
            v0, v1, d0, d1 = self.values[:4]
            head = (f"a pole or a change faster than the {_fmt(self.step)} s check grid between "
                    f"t = {t} s and {_fmt_t(self.t_end)} s")
            if len(self.values) == 6:               # a turning point inside the step
                t_turn, v_turn = self.values[4:]
                return (f"{head} (its derivative {_fmt(d0)}, {_fmt(d1)} turns at "
                        f"t = {t_turn:.9g} s, where the value is {_fmt(v_turn)}, from "
                        f"{_fmt(v0)} and {_fmt(v1)} at the ends; joint {j})")
            return (f"{head} (the value goes {_fmt(v0)} -> {_fmt(v1)} "
                    f"against its derivative {_fmt(d0)}, {_fmt(d1)}; joint {j})")
        if self.kind == ORDER:
            lo, hi = self.values
            return f"lo >= hi for joint {j} at t = {t} s ({_fmt(lo)} >= {_fmt(hi)})"
        yd, lo, hi = self.values
        return (f"leaves the position bounds at t = {t} s (y_d = {_fmt(yd)} not strictly inside "
                f"({_fmt(lo)}, {_fmt(hi)}), joint {j})")

    def message(self, per_joint=None) -> str:
        """One line, ``"<key>: <reason>"`` (``per_joint`` as for :meth:`where`)."""
        return f"{self.where(per_joint)}: {self.reason()}"


def check_grid(t0: float, t1: float, step: float = DEFAULT_STEP, max_points: int = MAX_POINTS):
    """``(t, step)``: the points ``t0 + k step`` in ``[t0, t1]`` and ``t1`` itself, at most
    ``max_points`` (the step grows to fit). ``ValueError`` for a non-finite or reversed span."""
    t0, t1, step = float(t0), float(t1), float(step)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
        raise ValueError(f"check span must be finite with t1 >= t0, got [{t0}, {t1}]")
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"check step must be a positive number, got {step}")
    if max_points < 2:
        raise ValueError(f"max_points must be at least 2, got {max_points}")
    span = t1 - t0
    if not math.isfinite(span):
        raise ValueError(f"check span [{t0}, {t1}] is too long")
    steps = span / step * (1 + 1e-12)        # may be inf for a tiny step: then coarsen
    if not steps < max_points - 1:
        step = span / (max_points - 1)
        count = max_points - 1
    else:
        count = math.floor(steps) + 1
    t = t0 + step * np.arange(count, dtype=float)
    if t[-1] < t1:
        t = np.append(t, t1)
    return t, step


def check_signals(signals, t0: float, t1: float, *, step: float = DEFAULT_STEP,
                  max_points: int = MAX_POINTS, keys: dict | None = None,
                  extra: tuple = (), only=None) -> SignalFault | None:
    """The earliest fault of ``signals`` (a ``TimeSignals``) on ``[t0, t1]``, or ``None``.

    Checks (module doc): values and analytic derivatives finite, no pole
    between grid points, ``lo < hi`` for position, velocity and tracking,
    and ``lo1 < y_d < hi1``. At one time a non-finite value is reported
    before a pole, before ``lo >= hi``, before the reference leaving.
    ``keys`` may rename the four key prefixes (as ``TimeSignals.from_spec``).
    ``extra``: ``(key, VectorSignal)`` pairs whose values need only be finite
    (a scenario's disturbance). ``only``: the keys (``reference``,
    ``constraints.position.lo``, ...) of the signals to check, the others
    taken as checked already (a live change of one bound: its values, its
    pair's order and, for the reference or a position bound, the reference
    inside the position bounds; the rest is not evaluated); ``None``: all.
    Results are cached per argument set.
    """
    k = dict(_DEFAULT_KEYS)
    k.update(keys or {})
    return _cached(signals, float(t0), float(t1), float(step), int(max_points),
                   tuple(sorted(k.items())), tuple(extra), None if only is None else frozenset(only))


@functools.lru_cache(maxsize=64)
def _cached(signals, t0, t1, step, max_points, keys, extra, only=None):
    t, used = check_grid(t0, t1, step, max_points)
    poles = used <= step  # on a coarsened grid a smooth signal may turn inside a step: no pole test
    k = dict(keys)
    start = 0
    while True:
        stop = min(len(t), start + _CHUNK)
        fault = _check_chunk(signals, t[start:stop], used, k, extra, poles, only)
        if fault is not None or stop >= len(t):
            return fault
        start = stop - 1  # chunks share a point: a pole across their border is seen


def _first(mask: np.ndarray):
    """Index of the first ``True`` of a 1-d mask, or ``None``."""
    i = int(mask.argmax())
    return i if mask[i] else None


def _first_against(v: np.ndarray, d: np.ndarray):
    """First ``k`` where ``v`` changes from ``t_k`` to ``t_k+1`` against the sign of its
    derivative at both ends, by more than rounding (``_REL_TOL`` of the values), or ``None``."""
    dv = v[1:] - v[:-1]
    cand = np.flatnonzero((dv * d[:-1] < 0) & (dv * d[1:] < 0))  # few or none: cheap to refine
    if cand.size:
        size = np.maximum(np.abs(v[cand]), np.abs(v[cand + 1]))
        real = cand[np.abs(dv[cand]) > _REL_TOL * size]
        if real.size:
            return int(real[0])
    return None


def _turn_brackets(d, lo: np.ndarray, hi: np.ndarray, rising: np.ndarray):
    """Bisect each ``[lo, hi]`` on the sign of ``d`` (``rising``: positive at ``lo``) until
    its ends are adjacent doubles (or :data:`_BISECTIONS` halvings): ``(lo, hi)``.

    A few brackets go one by one in floats (the scalar path of ``Expr`` costs ~0.2 us, an
    array call ~7 us plus numpy's own per-call cost), many at once in arrays.
    """
    if lo.size <= _SCALAR_TURNS:
        fd = d.float_fn
        los, his = lo.tolist(), hi.tolist()
        for i, up in enumerate(rising.tolist()):
            a, b = los[i], his[i]
            for _ in range(_BISECTIONS):
                m = 0.5 * (a + b)
                if not a < m < b:
                    break
                if (fd(m) > 0) == up:         # nan (a pole at m) moves one end onto it
                    a = m
                else:
                    b = m
            los[i], his[i] = a, b
        return np.array(los), np.array(his)
    lo, hi = lo.copy(), hi.copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if not ((mid > lo) & (mid < hi)).any():
            break
        same = (d(mid) > 0) == rising
        np.copyto(lo, mid, where=same)
        np.copyto(hi, mid, where=~same)
    return lo, hi


def _first_bad_turn(e, d, t: np.ndarray, v: np.ndarray, dd: np.ndarray):
    """First ``(k, t_turn, v_turn)`` where the derivative changes sign between ``t_k`` and
    ``t_k+1`` and the value at the turn is not finite or too far from the ends (module doc:
    an even-order pole), or ``None``."""
    k = np.flatnonzero(dd[:-1] * dd[1:] < 0)
    if not k.size:
        return None
    lo, hi = _turn_brackets(d, t[k], t[k + 1], dd[k] > 0)
    v0, v1 = v[k], v[k + 1]
    slope = np.maximum(np.abs(dd[k]), np.abs(dd[k + 1]))
    allowed = (_TURN_FACTOR * (t[k + 1] - t[k]) * slope
               + _REL_TOL * np.maximum(np.abs(v0), np.abs(v1)))
    ends = []
    for tt in (lo, hi):                      # one end is as near the turn as doubles go
        vt = e(tt)
        away = np.where(np.isfinite(vt), np.minimum(np.abs(vt - v0), np.abs(vt - v1)), np.inf)
        ends.append((tt, vt, away))
    (t_lo, v_lo, a_lo), (t_hi, v_hi, a_hi) = ends
    i = _first(np.maximum(a_lo, a_hi) > allowed)
    if i is None:
        return None
    tt, vt = (t_hi, v_hi) if a_hi[i] > a_lo[i] else (t_lo, v_lo)
    return int(k[i]), float(tt[i]), float(vt[i])


def _series(signals, keys: dict) -> list:
    """``(key, joint, value Expr, derivative Expr)`` of the reference and the six bounds."""
    out = [(keys["reference"], j, e, d)
           for j, (e, d) in enumerate(zip(signals.reference.exprs, signals.reference.derivs))]
    for _, name in _PAIRS:
        pair = getattr(signals, name)
        for side in ("lo", "hi"):
            sig = getattr(pair, side)
            out += [(f"{keys[name]}.{side}", j, e, d)
                    for j, (e, d) in enumerate(zip(sig.exprs, sig.derivs))]
    return out


def _check_chunk(signals, t: np.ndarray, step: float, keys: dict, extra=(),
                 poles: bool = True, only=None) -> SignalFault | None:
    # every distinct expression once (Expr compares structurally); 1-d arrays over t
    memo: dict = {}

    def ev(e):
        a = memo.get(e)
        if a is None:
            a = memo[e] = e(t)
        return a

    series = _series(signals, keys)
    if only is not None:
        series = [item for item in series if item[0] in only]
    found = []  # (index, priority, fault)
    bad_seen: dict = {}
    for key, j, e, d in series:
        for expr, is_d in ((e, False), (d, True)):
            if expr not in bad_seen:
                a = ev(expr)
                bad_seen[expr] = None if np.isfinite(a).all() else _first(~np.isfinite(a))
            i = bad_seen[expr]
            if i is not None:
                found.append((i, _PRIORITY[NOT_FINITE],
                              SignalFault(NOT_FINITE, key, j, float(t[i]), (float(ev(expr)[i]),),
                                          derivative=is_d, step=step)))
    for key, sig in extra:
        for j, e in enumerate(sig.exprs):
            a = ev(e)
            if not np.isfinite(a).all():
                i = _first(~np.isfinite(a))
                found.append((i, _PRIORITY[NOT_FINITE],
                              SignalFault(NOT_FINITE, key, j, float(t[i]), (float(a[i]),), step=step)))
    if poles and len(t) > 1:
        pole_seen: dict = {}
        with np.errstate(all="ignore"):
            for key, j, e, d in series:
                if (e, d) not in pole_seen:
                    against = _first_against(ev(e), ev(d))
                    turn = _first_bad_turn(e, d, t, ev(e), ev(d))
                    if turn is not None and (against is None or turn[0] < against):
                        pole_seen[(e, d)] = (turn[0], turn[1:])
                    else:
                        pole_seen[(e, d)] = (against, ())
                i, turn = pole_seen[(e, d)]
                if i is not None:
                    v, dd = ev(e), ev(d)
                    found.append((i, _PRIORITY[UNRESOLVED],
                                  SignalFault(UNRESOLVED, key, j, float(t[i]),
                                              (float(v[i]), float(v[i + 1]), float(dd[i]),
                                               float(dd[i + 1])) + turn, t_end=float(t[i + 1]),
                                              step=step)))
    for _, name in _PAIRS:
        if only is not None and not {f"{keys[name]}.lo", f"{keys[name]}.hi"} & only:
            continue
        pair = getattr(signals, name)
        seen: dict = {}
        for j, (lo_e, hi_e) in enumerate(zip(pair.lo.exprs, pair.hi.exprs)):
            if (lo_e, hi_e) not in seen:
                seen[(lo_e, hi_e)] = _first(ev(lo_e) >= ev(hi_e))  # False where nan: NOT_FINITE's
            i = seen[(lo_e, hi_e)]
            if i is not None:
                found.append((i, _PRIORITY[ORDER],
                              SignalFault(ORDER, keys[name], j, float(t[i]),
                                          (float(ev(lo_e)[i]), float(ev(hi_e)[i])), step=step)))
    pos = signals.position
    inside = only is None or bool({keys["reference"], f"{keys['position']}.lo",
                                   f"{keys['position']}.hi"} & only)
    for j, (y_e, lo_e, hi_e) in enumerate(zip(signals.reference.exprs, pos.lo.exprs, pos.hi.exprs)
                                          if inside else ()):
        y, lo, hi = ev(y_e), ev(lo_e), ev(hi_e)
        i = _first((y <= lo) | (y >= hi))
        if i is not None:
            found.append((i, _PRIORITY[OUTSIDE],
                          SignalFault(OUTSIDE, keys["reference"], j, float(t[i]),
                                      (float(y[i]), float(lo[i]), float(hi[i])), step=step)))
    if not found:
        return None
    return min(found, key=lambda f: (f[0], f[1]))[2]
