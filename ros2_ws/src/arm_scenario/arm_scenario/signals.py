"""Time functions of a scenario: reference, disturbance and the constraint bounds of eq. 3.

Everything of the control law that depends on ``t`` alone lives here, so the
law (``core.law``) takes one :class:`Sample` per step (or one for a whole
time grid, offline) instead of evaluating text. Each signal is a vector of
``n`` expressions of the whitelist grammar (:mod:`.expr`), one per joint or
one for all; derivatives are analytic (control_law.md section 2: the mapping
needs ``lo'``, ``hi'`` exactly, not finite differences).

Bounds of Section 4 of [1] (eq. 3 and Remark 10)::

    position  lo1 = -0.55 + 0.1 sin 5t       hi1 = 0.45 + 0.1 sin t
    velocity  lo2 = -1 + 0.5 cos 0.5t        hi2 = 1 - 0.5 sin 0.5t
    tracking  loe = -(2.4 e^(-5t) + 0.1)     hie = 2.4 e^(-5t) + 0.1

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025.

Examples
--------
>>> s = TimeSignals.from_spec(reference="0.5*sin(t)",
...                           position=("-0.55 + 0.1*sin(5*t)", "0.45 + 0.1*sin(t)"),
...                           velocity=("-1 + 0.5*cos(0.5*t)", "1 - 0.5*sin(0.5*t)"),
...                           tracking=("-(2.4*exp(-5*t) + 0.1)", "2.4*exp(-5*t) + 0.1"), n=2)
>>> x = s.sample(0.0)
>>> x.pos_hi.tolist(), x.trk_dhi.tolist()
([0.45, 0.45], [-12.0, -12.0])
>>> grid = s.sample(np.linspace(0.0, 1.0, 11))
>>> grid.yd.shape, grid[10].yd_dot.shape
((11, 2), (2,))
"""

from __future__ import annotations

import numbers
from operator import itemgetter
import reprlib
from dataclasses import dataclass, field

import numpy as np

from .expr import Expr, ExprError, parse

__all__ = ["SignalError", "VectorSignal", "BoundPair", "TimeSignals", "Sample", "SampleRow", "SAMPLE_FIELDS"]


_repr = reprlib.Repr()  # bounded: a value may be any (even self-referencing) YAML structure
_repr.maxstring = _repr.maxother = 100
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 8
_repr.maxlevel = 3


class SignalError(ValueError):
    """A signal spec that cannot be used: ``"<key>: <reason> (got <value>)"``.

    Attributes
    ----------
    key : str
        The field, e.g. ``constraints.velocity.hi`` or ``reference[1]``.
    value : object
        The offending value as given.
    reason : str
        The message without key and value.
    """

    def __init__(self, key: str, value: object, reason: str):
        self.key, self.value, self.reason = key, value, reason
        super().__init__(f"{key}: {reason} (got {_repr.repr(value)})")


def _as_text(item: object, key: str) -> str:
    if isinstance(item, str):
        return item
    if isinstance(item, numbers.Real) and not isinstance(item, bool):
        return repr(float(item))
    raise SignalError(key, item, "expected an expression (a string) or a number")


class VectorSignal:
    """``n`` expressions of ``t``, one per joint: ``value(t)`` and analytic ``deriv(t)``.

    Identical expressions (structurally, after folding) are evaluated once.
    ``t`` a float gives arrays ``(n,)``; ``t`` an array of shape ``S`` gives
    ``S + (n,)`` (so ``(T,)`` gives ``(T, n)``).
    """

    __slots__ = ("exprs", "derivs", "n", "_uniq_v", "_uniq_d", "_idx_v", "_idx_d")

    def __init__(self, exprs):
        exprs = tuple(exprs)
        if not exprs or not all(isinstance(e, Expr) for e in exprs):
            raise TypeError("VectorSignal needs a non-empty sequence of Expr")
        derivs = tuple(e.diff() for e in exprs)
        set_ = object.__setattr__
        set_(self, "exprs", exprs)
        set_(self, "derivs", derivs)
        set_(self, "n", len(exprs))
        for name, seq in (("v", exprs), ("d", derivs)):
            uniq, idx = _dedupe(seq)
            set_(self, f"_uniq_{name}", uniq)
            set_(self, f"_idx_{name}", idx)

    def __setattr__(self, name, value):
        raise AttributeError("VectorSignal is immutable")

    @classmethod
    def from_spec(cls, spec, n: int, *, key: str) -> "VectorSignal":
        """From one expression for all joints or a list of 1 or ``n`` (strings or numbers).

        Raises
        ------
        SignalError
            Naming ``key`` (``key[i]`` for a list item) and the bad value:
            ``constraints.velocity.hi: unknown function 'foo' at position 3 (got 'foo(t)')``.
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        if isinstance(spec, (list, tuple)):
            if len(spec) not in (1, n):
                want = "1 expression" if n == 1 else f"1 or {n} expressions (one for all joints or one per joint)"
                raise SignalError(key, list(spec), f"expected {want}, got {len(spec)}")
            keyed = [(f"{key}[{i}]" if len(spec) > 1 else key, item) for i, item in enumerate(spec)]
        else:
            keyed = [(key, spec)]
        exprs = []
        for k, item in keyed:
            text = _as_text(item, k)
            try:
                e = parse(text)
            except ExprError as exc:
                raise SignalError(k, item, exc.describe(with_text=False)) from None
            try:
                e.diff()
            except ExprError as exc:
                raise SignalError(k, item, exc.describe(with_text=False)) from None
            exprs.append(e)
        if len(exprs) == 1:
            exprs = exprs * n
        return cls(exprs)

    @property
    def texts(self) -> tuple[str, ...]:
        """The source text of each joint's expression."""
        return tuple(e.text for e in self.exprs)

    def value(self, t):
        """``(n,)`` for a float ``t``, ``t.shape + (n,)`` for an array."""
        return _evaluate(self._uniq_v, self._idx_v, t)

    def deriv(self, t):
        """The analytic time derivative, same shapes as :meth:`value`."""
        return _evaluate(self._uniq_d, self._idx_d, t)

    def __eq__(self, other):
        return isinstance(other, VectorSignal) and self.exprs == other.exprs

    def __hash__(self):
        return hash(self.exprs)

    def __repr__(self):
        return f"VectorSignal({list(self.texts)!r})"

    def __reduce__(self):
        return (VectorSignal, (self.exprs,))


def _dedupe(seq):
    index: dict[Expr, int] = {}
    uniq: list[Expr] = []
    idx = []
    for e in seq:
        i = index.get(e)
        if i is None:
            i = index[e] = len(uniq)
            uniq.append(e)
        idx.append(i)
    return tuple(uniq), np.array(idx, dtype=np.intp)


def _is_scalar(t) -> bool:
    return type(t) is float or isinstance(t, (numbers.Real, np.floating, np.integer)) and not isinstance(t, np.ndarray)


def _evaluate(uniq, idx, t):
    if _is_scalar(t):
        t = float(t)
        return np.array([e.float_fn(t) for e in uniq])[idx]
    t = np.asarray(t, dtype=float)
    cols = np.stack([e(t) for e in uniq], axis=-1)
    return cols[..., idx]


@dataclass(frozen=True)
class BoundPair:
    """Time-varying bounds ``lo(t) < x(t) < hi(t)`` of eq. 3 of [1], per joint."""

    lo: VectorSignal
    hi: VectorSignal

    def __post_init__(self):
        if self.lo.n != self.hi.n:
            raise ValueError(f"lo has {self.lo.n} joints but hi has {self.hi.n}")

    @property
    def n(self) -> int:
        return self.lo.n

    @classmethod
    def from_spec(cls, lo, hi, n: int, *, key: str) -> "BoundPair":
        """From two specs (see :meth:`VectorSignal.from_spec`); errors name ``key.lo`` / ``key.hi``."""
        return cls(VectorSignal.from_spec(lo, n, key=f"{key}.lo"), VectorSignal.from_spec(hi, n, key=f"{key}.hi"))

    def at(self, t) -> tuple:
        """``(lo, hi, dlo, dhi)``, each ``(n,)`` for a float ``t`` or ``(T, n)`` for ``(T,)``."""
        return self.lo.value(t), self.hi.value(t), self.lo.deriv(t), self.hi.deriv(t)


SAMPLE_FIELDS = ("yd", "yd_dot", "pos_lo", "pos_hi", "pos_dlo", "pos_dhi", "vel_lo", "vel_hi", "vel_dlo",
                 "vel_dhi", "trk_lo", "trk_hi", "trk_dlo", "trk_dhi")
"""The fields of :class:`Sample`, in order."""


@dataclass(eq=False)
class Sample:
    """The time functions of the law at one ``t`` (fields ``(n,)``) or on a grid (fields ``(T, n)``).

    ``sample[k]`` is the ``k``-th row of a grid sample (fields ``(n,)``): views
    into one block, no copies. The arrays of a grid sample, and so of its
    rows, are read-only; those of a single-``t`` sample are fresh and writable.
    """

    yd: np.ndarray
    yd_dot: np.ndarray
    pos_lo: np.ndarray
    pos_hi: np.ndarray
    pos_dlo: np.ndarray
    pos_dhi: np.ndarray
    vel_lo: np.ndarray
    vel_hi: np.ndarray
    vel_dlo: np.ndarray
    vel_dhi: np.ndarray
    trk_lo: np.ndarray
    trk_hi: np.ndarray
    trk_dlo: np.ndarray
    trk_dhi: np.ndarray
    _block: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_block(cls, block: np.ndarray) -> "Sample":
        """From an array ``(14, ...)`` whose rows are :data:`SAMPLE_FIELDS` in order."""
        return cls(*block, _block=block)

    def __getitem__(self, k) -> "Sample":
        b = self._block
        if b is not None:
            if b.ndim < 3:
                raise IndexError("a single-time Sample has no rows")
            row = b[:, k]
            return Sample(*row, _block=row)
        return Sample(*(getattr(self, f)[k] for f in SAMPLE_FIELDS))

    def __len__(self) -> int:
        if self.yd.ndim < 2:
            raise TypeError("a single-time Sample has no length")
        return self.yd.shape[0]

    def as_dict(self) -> dict:
        """``{field: array}`` for the 14 fields."""
        return {f: getattr(self, f) for f in SAMPLE_FIELDS}


class SampleRow:
    """One instant of the time signals as plain floats: the single-run fast path's input.

    ``columns[k]`` is the sequence of ``n`` floats of ``SAMPLE_FIELDS[k]`` (e.g. a
    row of a ``(T, 14, n)`` block, ``.tolist()``); ``joints[i]`` the 14 values
    of joint ``i`` in :data:`SAMPLE_FIELDS` order (built from the columns when
    not given). The fields are also attributes (``row.yd``, a sequence).
    """

    __slots__ = ("columns", "joints")

    def __init__(self, columns, joints=None):
        self.columns = columns
        self.joints = joints if joints is not None else list(zip(*columns))

    def __getattr__(self, name):
        try:
            return self.columns[SAMPLE_FIELDS.index(name)]
        except ValueError:
            raise AttributeError(name) from None


def _getters(index) -> tuple:
    """One ``itemgetter`` per row of ``index`` that returns the row's values as a tuple (even of one)."""
    out = []
    for row in index:
        row = [int(j) for j in row]
        out.append(itemgetter(*row) if len(row) > 1 else (lambda v, j=row[0]: (v[j],)))
    return tuple(out)


def _check_n(*signals) -> int:
    ns = {s.n for s in signals}
    if len(ns) != 1:
        raise ValueError(f"all signals need the same number of joints, got {sorted(ns)}")
    return ns.pop()


class TimeSignals:
    """Everything of the law that depends on ``t`` only: ``sample(t)`` -> :class:`Sample`.

    The 14 fields of a sample draw on at most ``14 n`` expressions; identical
    ones (e.g. one bound for all joints, ``lo = -hi`` derivatives differ, the
    reference's) are evaluated once per call.
    """

    __slots__ = ("reference", "position", "velocity", "tracking", "n", "_uniq", "_fns", "_idx",
                 "_row_idx", "_joint_idx")

    def __init__(self, reference: VectorSignal, position: BoundPair, velocity: BoundPair, tracking: BoundPair):
        n = _check_n(reference, position, velocity, tracking)
        rows = [reference.exprs, reference.derivs]
        for pair in (position, velocity, tracking):
            rows += [pair.lo.exprs, pair.hi.exprs, pair.lo.derivs, pair.hi.derivs]
        uniq, flat = _dedupe([e for row in rows for e in row])
        set_ = object.__setattr__
        for name, v in (("reference", reference), ("position", position), ("velocity", velocity),
                        ("tracking", tracking), ("n", n), ("_uniq", uniq),
                        ("_fns", tuple(e.float_fn for e in uniq)), ("_idx", flat.reshape(len(rows), n))):
            set_(self, name, v)
        # sample_row: which unique value goes to each field (rows) and each joint (columns)
        set_(self, "_row_idx", _getters(self._idx))
        set_(self, "_joint_idx", _getters(self._idx.T))

    def __setattr__(self, name, value):
        raise AttributeError("TimeSignals is immutable")

    @classmethod
    def from_spec(cls, *, reference, position, velocity, tracking, n: int,
                  keys: dict | None = None) -> "TimeSignals":
        """From specs: ``reference`` an expression spec, the others ``(lo, hi)`` pairs.

        Error keys default to the controller's parameter names (``reference``,
        ``constraints.position.lo``, ...); ``keys`` may rename the four prefixes.
        """
        k = {"reference": "reference", "position": "constraints.position",
             "velocity": "constraints.velocity", "tracking": "constraints.tracking"}
        k.update(keys or {})
        pairs = {}
        for name, spec in (("position", position), ("velocity", velocity), ("tracking", tracking)):
            if not isinstance(spec, (tuple, list)) or len(spec) != 2:
                raise SignalError(k[name], spec, "expected a (lo, hi) pair")
            pairs[name] = BoundPair.from_spec(spec[0], spec[1], n, key=k[name])
        return cls(VectorSignal.from_spec(reference, n, key=k["reference"]), **pairs)

    @property
    def unique_count(self) -> int:
        """How many distinct expressions one :meth:`sample` evaluates."""
        return len(self._uniq)

    def sample(self, t) -> Sample:
        """All 14 time functions at ``t`` (float: fields ``(n,)``; array ``(T,)``: ``(T, n)``)."""
        if _is_scalar(t):
            t = float(t)
            vals = np.array([f(t) for f in self._fns])
            return Sample.from_block(vals[self._idx])
        t = np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"sample() takes a float or a 1-d time grid, got shape {t.shape}")
        cols = np.stack([e(t) for e in self._uniq])  # (u, T)
        block = np.ascontiguousarray(cols[self._idx].transpose(0, 2, 1))  # (14, T, n)
        block.setflags(write=False)
        return Sample.from_block(block)

    def sample_row(self, t: float) -> SampleRow:
        """All 14 time functions at one time ``t``, as plain floats (:class:`SampleRow`).

        The same numbers as ``sample(t)`` (the same float functions), without
        building arrays: the controller's per-state input.
        """
        t = float(t)
        vals = [f(t) for f in self._fns]
        return SampleRow([get(vals) for get in self._row_idx], [get(vals) for get in self._joint_idx])

    def __eq__(self, other):
        return isinstance(other, TimeSignals) and all(
            getattr(self, a) == getattr(other, a) for a in ("reference", "position", "velocity", "tracking"))

    def __hash__(self):
        return hash((self.reference, self.position, self.velocity, self.tracking))

    def __repr__(self):
        return (f"TimeSignals(reference={self.reference!r}, position={self.position!r}, "
                f"velocity={self.velocity!r}, tracking={self.tracking!r})")

    def __reduce__(self):
        return (TimeSignals, (self.reference, self.position, self.velocity, self.tracking))

