"""Gaussian RBF network of eq. 4 of [1] (control_law.md section 3).

``phi_j(Z) = exp(-|Z - c_j|^2 / b_j^2)``, ``j = 1..l``, ``Z = [q, q']`` (length
``2n``). The paper prints neither ``l`` nor the centres nor the widths; the
scenario's ``rbf:`` block fixes a grid over a box of ``Z``
(:func:`grid_layout`; the paper scenario: 3 x 3 x 3 x 3 = 81 neurons).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eq. 4 and Remark 2.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RBFLayout", "grid_layout", "features"]


@dataclass(frozen=True)
class RBFLayout:
    """Centres ``(l, 2n)`` and widths ``(l,)`` of the Gaussian basis (eq. 4).

    ``inv_b2`` caches ``1 / b_j^2``; ``_A`` ``(2n + 2, l)`` is the matrix
    with ``[Z, |Z|^2, 1] @ _A = -|Z - c_j|^2 / b_j^2`` (:func:`features`).
    """

    centres: np.ndarray
    widths: np.ndarray
    inv_b2: np.ndarray = field(init=False, repr=False, compare=False)
    _A: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        centres = np.array(self.centres, dtype=float)
        widths = np.broadcast_to(np.asarray(self.widths, dtype=float), centres.shape[:1]).copy()
        if centres.ndim != 2 or centres.shape[0] == 0:
            raise ValueError(f"rbf centres must have shape (l, 2n) with l >= 1, got {centres.shape}")
        if not np.all(np.isfinite(centres)):
            raise ValueError("rbf centres must be finite")
        if not np.all(np.isfinite(widths) & (widths > 0)):
            raise ValueError(f"rbf widths must be finite and positive, got {widths.tolist()}")
        centres.setflags(write=False)
        widths.setflags(write=False)
        inv_b2 = 1.0 / widths ** 2
        inv_b2.setflags(write=False)
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "inv_b2", inv_b2)
        # -|Z - c|^2 / b^2 = Z . (2 c / b^2) - |Z|^2 / b^2 - |c|^2 / b^2
        A = np.vstack([(2.0 * centres * inv_b2[:, None]).T, -inv_b2,
                       -np.einsum("lk,lk->l", centres, centres) * inv_b2])
        A.setflags(write=False)
        object.__setattr__(self, "_A", A)

    @property
    def size(self) -> int:
        """Number of neurons ``l``."""
        return self.centres.shape[0]

    @property
    def dim(self) -> int:
        """Input dimension ``2n``."""
        return self.centres.shape[1]


def grid_layout(grid, lo, hi, width) -> RBFLayout:
    """A full grid of centres over the box ``lo <= Z <= hi`` (the scenario's ``rbf:`` block).

    Parameters
    ----------
    grid : sequence of int
        Points per input dimension (``[3, 3, 3, 3]``: 81 neurons for ``n = 2``).
        A dimension with one point sits at the middle of its interval.
    lo, hi : sequence of float
        The box, one entry per input dimension.
    width : float
        Common width ``b`` of every Gaussian.

    >>> layout = grid_layout([3, 3, 3, 3], [-1.0] * 4, [1.0] * 4, 1.0)
    >>> layout.size, layout.dim
    (81, 4)
    >>> phi = features(layout, np.zeros(4))
    >>> phi.shape, float(phi.max())          # the centre at Z = 0
    ((81,), 1.0)
    """
    grid = [int(g) for g in grid]
    lo = [float(v) for v in lo]
    hi = [float(v) for v in hi]
    if not (len(grid) == len(lo) == len(hi)) or not grid:
        raise ValueError(f"rbf grid, lo and hi must have one entry per input dimension, "
                         f"got {len(grid)}, {len(lo)}, {len(hi)}")
    if any(g < 1 for g in grid):
        raise ValueError(f"rbf grid entries must be >= 1, got {grid}")
    axes = [np.linspace(a, b, g) if g > 1 else np.array([(a + b) / 2.0])
            for g, a, b in zip(grid, lo, hi)]
    centres = np.array(list(itertools.product(*axes)), dtype=float)
    return RBFLayout(centres, np.full(centres.shape[0], float(width)))


def features(layout: RBFLayout, Z) -> np.ndarray:
    """Eq. 4: ``phi_j(Z) = exp(-|Z - c_j|^2 / b_j^2)``.

    Parameters
    ----------
    layout : RBFLayout
    Z : array_like, shape ``(..., 2n)``
        ``[q, q']``, any leading batch axes (a list of floats: one input).

    Returns
    -------
    ndarray, shape ``(..., l)``; every entry in ``(0, 1]``.
    """
    if type(Z) is list and Z and type(Z[0]) is float:   # one input as floats (a single run's path)
        z = Z
    else:
        Z = np.asarray(Z, dtype=float)
        z = Z.tolist() if Z.ndim == 1 else None
    if z is not None:                      # one input: float arithmetic, one array
        zz = 0.0
        for v in z:                        # |Z|^2 summed in index order (as accumulate below)
            zz += v * v
        return _features_aug(layout, np.array(z + [zz, 1.0]))
    zz = np.add.accumulate(Z * Z, axis=-1)[..., -1:]
    return _features_aug(layout, np.concatenate((Z, zz, np.ones(zz.shape)), axis=-1))


def _features_aug(layout: RBFLayout, Za: np.ndarray) -> np.ndarray:
    """Eq. 4 from ``Za = [Z, |Z|^2, 1]``: the exponent is one matrix product (no ``(..., l, 2n)`` temporary)."""
    arg = Za @ layout._A
    np.minimum(arg, 0.0, out=arg)  # rounding of the expanded square never lifts phi above 1
    return np.exp(arg, out=arg)
