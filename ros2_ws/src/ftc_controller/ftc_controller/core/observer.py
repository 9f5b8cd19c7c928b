"""Disturbance observer of eq. 6 of [1], as decoded in control_law.md section 3.

With ``D`` the lumped disturbance (``D = delta + M^-1 d``)::

    D_hat = gamma (x2 - xi)
    xi'   = W_hat^T phi + M^-1 tau + D_hat + (k1 / gamma) sig(D_hat)^p      (decoded sign)

so that ``D_hat' = gamma (W_tilde^T phi + D_tilde) - k1 sig(D_hat)^p``, the
leakage form the proof needs (eq. 22, Lemma 1 in eq. 25). ``xi(0) = x2(0)``
gives ``D_hat(0) = 0``. No acceleration is needed.

``sig(x)^p = sign(x) |x|^p`` (the paper's ``x^p`` with ``p`` a ratio of odd
integers) lives here because eq. 6 is its first use; eqs. 13, 14 and 18
use it too.

Every function takes Python floats (single-run fast path) or numpy arrays
(element-wise, any leading batch axes).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 5-6 and 22.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["sig", "estimate", "xi_rate", "initial_xi"]


def sig(x, p):
    """``sig(x)^p = sign(x) |x|^p``, element-wise, odd in ``x`` (0 at 0).

    >>> sig(-8.0, 1.0 / 3.0)
    -2.0
    >>> sig(np.array([4.0, 0.0, -0.25]), 0.5).tolist()
    [2.0, 0.0, -0.5]
    """
    if type(x) is float:
        return math.copysign(abs(x) ** p, x)
    x = np.asarray(x, dtype=float)
    if x.size < 1024:
        return np.copysign(np.abs(x) ** p, x)
    # exp(p ln|x|) is about 3x faster than |x|**p on large arrays; ln 0 = -inf gives 0
    with np.errstate(divide="ignore"):
        return np.copysign(np.exp(p * np.log(np.abs(x))), x)


def estimate(x2, xi, gamma):
    """Eq. 6, first part: ``D_hat = gamma (x2 - xi)``.

    >>> round(estimate(0.5, initial_xi(0.5, 10.0, D_hat0=0.2), 10.0), 12)
    0.2
    """
    return gamma * (x2 - xi)


def xi_rate(Wphi, Minv_tau, D_hat, k1, gamma, p):
    """Eq. 6, second part: ``xi' = W_hat^T phi + M^-1 tau + D_hat + (k1/gamma) sig(D_hat)^p``.

    Parameters
    ----------
    Wphi : network output ``W_hat^T phi`` (eq. 4).
    Minv_tau : ``M^-1 tau`` with the controller's own ``M`` (Assumption 3);
        under eq. 17 this is the bracket that ``M`` multiplies.
    D_hat : current estimate (eq. 6, first part).
    k1, gamma, p : gains of Section 4 (``k1 = 0.1``, ``gamma = 10``, ``p = 3/5``).
    """
    return Wphi + Minv_tau + D_hat + (k1 / gamma) * sig(D_hat, p)


def initial_xi(x2, gamma, D_hat0=0.0):
    """``xi(0)`` such that ``D_hat(0) = D_hat0``: ``xi = x2 - D_hat0 / gamma`` (paper: ``D_hat0 = 0``)."""
    return x2 - D_hat0 / gamma
