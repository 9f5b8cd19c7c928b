"""Nonlinear mapping of a bounded state, eq. 7 of [1] (control_law.md section 2).

A state ``x`` kept in ``lo(t) < x < hi(t)`` is written ``x = Phi(eps, t)``::

    Phi(eps)    = (hi e^eps + lo) / (e^eps + 1) = lo + (hi - lo) s,   s = 1 / (1 + e^-eps)
    Phi^-1(x)   = ln((x - lo) / (hi - x))
    J           = dPhi/deps = (hi - lo) s (1 - s)        (the paper's mu_k^1 is 1/J)
    Phi_t       = dPhi/dt   = lo' + (hi' - lo') s        (the paper's mu_k^2)

``eps`` is finite only while ``x`` is strictly inside its bounds. The inverse
is computed from the two margins ``x - lo`` and ``hi - x``, each floored at
``floor * (hi - lo)`` (a tiny fraction of the width), so ``ln`` never sees a
non-positive number; every floored element is reported, because a state on
or outside its bound is a constraint violation the caller must count.

Every function accepts Python floats (fast path of a single run: ``math``)
or numpy arrays of any shape (element-wise, broadcasting).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eq. 7 and Section 4.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["DEFAULT_FLOOR", "MapPoint", "phi", "phi_inv", "jac", "phi_t", "invert", "logistic"]

#: Margin floor as a fraction of the bound width: ``|eps| <= ln(1/floor) ~ 20.7``.
DEFAULT_FLOOR = 1e-9


def _is_float(x) -> bool:
    return type(x) is float


def logistic(eps):
    """``s = 1 / (1 + e^-eps)`` in a form that never overflows.

    ``exp`` is only ever taken of ``-|eps|`` (<= 0), for floats and arrays.
    """
    if _is_float(eps):
        if eps >= 0.0:
            return 1.0 / (1.0 + math.exp(-eps))
        z = math.exp(eps)
        return z / (1.0 + z)
    eps = np.asarray(eps, dtype=float)
    z = np.exp(-np.abs(eps))
    return np.where(eps >= 0.0, 1.0 / (1.0 + z), z / (1.0 + z))


def phi(eps, lo, hi):
    """Eq. 7: ``x = Phi(eps, t) = lo + (hi - lo) s(eps)``, strictly inside ``(lo, hi)``.

    Parameters
    ----------
    eps : float or array_like
        Mapped (unconstrained) coordinate.
    lo, hi : float or array_like
        Bounds at the same time instant, ``lo < hi``.
    """
    return lo + (hi - lo) * logistic(eps)


def phi_inv(x, lo, hi, floor: float = DEFAULT_FLOOR):
    """Inverse of eq. 7, ``eps = ln((x - lo) / (hi - x))``, from floored margins.

    Returns
    -------
    eps : float or ndarray
        ``ln(max(x - lo, f) / max(hi - x, f))`` with ``f = floor * (hi - lo)``.
    floored : bool or ndarray of bool
        True where a margin was below ``f`` (the state at, outside or within
        ``f`` of a bound): ``eps`` there is the value at the floor, not the
        true inverse (which does not exist outside the bounds).
    """
    eps, _, _, floored = _invert(x, lo, hi, 0.0, 0.0, floor)
    return eps, floored


def jac(eps, lo, hi):
    """``J = dPhi/deps = (hi - lo) s (1 - s)`` (eq. 7; the paper's ``mu_k^1 = J^-1``).

    ``s (1 - s)`` is formed as ``s(eps) s(-eps)``, accurate for large ``|eps|``.
    """
    return (hi - lo) * logistic(eps) * logistic(-eps)


def phi_t(eps, dlo, dhi):
    """``Phi_t = dPhi/dt = lo' + (hi' - lo') s(eps)`` (eq. 7; the paper's ``mu_k^2``)."""
    return dlo + (dhi - dlo) * logistic(eps)


class MapPoint(NamedTuple):
    """A state expressed in mapped coordinates: everything the law needs of eq. 7."""

    eps: object       #: ``Phi^-1(x)`` from floored margins
    J: object         #: ``dPhi/deps`` at ``eps``
    Phi_t: object     #: ``dPhi/dt`` at ``eps``
    floored: object   #: True where a margin was floored


def invert(x, lo, hi, dlo, dhi, floor: float = DEFAULT_FLOOR) -> MapPoint:
    """``eps = Phi^-1(x)``, ``J`` and ``Phi_t`` at it, all from the margins (eq. 7).

    With floored margins ``a = max(x - lo, f)``, ``b = max(hi - x, f)``,
    ``f = floor * (hi - lo)``: ``s = a / (a + b)`` is exactly ``logistic(eps)``
    for ``eps = ln(a / b)``, so ``J = (hi - lo) s b / (a + b)`` and
    ``Phi_t = lo' + (hi' - lo') s`` agree with :func:`jac` and :func:`phi_t`
    at that ``eps``, and no exponential is evaluated. Floats in, floats out
    (the single-run fast path); arrays broadcast. NaN input stays NaN (it is
    never clamped into a finite state).

    >>> m = invert(0.25, -1.0, 1.0, 0.0, 0.0)
    >>> round(phi(m.eps, -1.0, 1.0), 12), round(m.J - jac(m.eps, -1.0, 1.0), 12), m.floored
    (0.25, 0.0, False)
    >>> invert(1.5, -1.0, 1.0, 0.0, 0.0).floored          # outside the bounds: the margin is floored
    True
    """
    return MapPoint(*_invert(x, lo, hi, dlo, dhi, floor))


def _invert(x, lo, hi, dlo, dhi, floor):
    """:func:`invert` as a plain tuple ``(eps, J, Phi_t, floored)`` (the law's inner loop)."""
    if type(x) is float and type(lo) is float and type(hi) is float:
        width = hi - lo
        a = x - lo
        b = hi - x
        f = floor * width if width > 0.0 else floor
        floored = False
        if a < f:
            a = f
            floored = True
        if b < f:
            b = f
            floored = True
        total = a + b
        s = a / total
        return math.log(a / b), width * s * (b / total), dlo + (dhi - dlo) * s, floored
    width = np.asarray(hi - lo, dtype=float)
    a = x - lo
    b = hi - x
    f = np.where(width > 0.0, floor * width, floor)
    low = a < f
    high = b < f
    a = np.where(low, f, a)
    b = np.where(high, f, b)
    total = a + b
    s = a / total
    return np.log(a / b), width * s * (b / total), dlo + (dhi - dlo) * s, low | high
