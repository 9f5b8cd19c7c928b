"""Gaussian RBF network of eq. 4 of [1] (control_law.md section 3).

``phi_j(Z) = exp(-|Z - c_j|^2 / b_j^2)``, ``j = 1..l``, ``Z = [q, q']`` (length
``2n``). The paper prints neither ``l`` nor the centres nor the widths; the
scenario's ``rbf:`` block fixes them (:func:`layout_from_spec`), in one of two
layouts:

- ``grid`` (:func:`grid_layout`): a full grid over a box of ``Z``; the paper
  scenario: 3 x 3 x 3 x 3 = 81 neurons for ``n = 2``. Its size is the product
  of the points per dimension: ``3^(2n)`` grows to 4.8 million for ``n = 7``.
- ``per_joint`` (:func:`per_joint_layout`): each neuron is a Gaussian of
  eq. 4 on one joint's own ``(q_i, q_i')`` (the distance taken over those two
  coordinates of ``Z``), a ``g_q x g_dq`` grid per joint: ``n g_q g_dq``
  neurons (175 for ``n = 7`` and 5 x 5). ``W_hat^T phi`` keeps the form of
  eq. 4 and the update of eq. 18 unchanged: every output ``i`` weights the
  neurons of every joint, so ``f_i(Z)`` is approximated by a sum of per-joint
  networks (an additive model). It stays small, linear in ``n``, and needs no
  change to the law; what an additive model cannot represent (products of
  different joints' states) is left to the disturbance observer (eq. 6), as
  any approximation residual is (Remark 2 of [1]).

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eq. 4 and Remark 2.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RBFLayout", "LAYOUTS", "grid_layout", "per_joint_layout", "layout_from_spec", "features"]

#: The layouts of the scenario's ``rbf.layout`` (and the controller's ``rbf.layout`` parameter).
LAYOUTS = ("grid", "per_joint")


@dataclass(frozen=True)
class RBFLayout:
    """Centres ``(l, 2n)`` and widths ``(l,)`` of the Gaussian basis (eq. 4).

    ``inv_b2`` caches ``1 / b_j^2``; ``_A`` ``(2n + 2, l)`` is the matrix
    with ``[Z, |Z|^2, 1] @ _A = -|Z - c_j|^2 / b_j^2`` (:func:`features`).
    ``mask`` ``(l, 2n)`` of 0/1, optional: the coordinates of ``Z`` each
    neuron's distance is taken over (``None``: all, the paper's eq. 4); with
    it ``_A`` is ``(4n + 1, l)`` and multiplies ``[Z, Z * Z, 1]``.
    """

    centres: np.ndarray
    widths: np.ndarray
    mask: np.ndarray | None = None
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
        if self.mask is None:
            # -|Z - c|^2 / b^2 = Z . (2 c / b^2) - |Z|^2 / b^2 - |c|^2 / b^2
            A = np.vstack([(2.0 * centres * inv_b2[:, None]).T, -inv_b2,
                           -np.einsum("lk,lk->l", centres, centres) * inv_b2])
        else:
            mask = np.array(self.mask, dtype=float)
            if mask.shape != centres.shape or not np.all((mask == 0.0) | (mask == 1.0)) \
                    or not np.all(mask.any(axis=1)):
                raise ValueError(f"rbf mask must be 0/1 of the centres' shape {centres.shape} with "
                                 f"a 1 in every row, got shape {mask.shape}")
            mask.setflags(write=False)
            object.__setattr__(self, "mask", mask)
            cm = centres * mask
            # -sum_k m_k (Z_k - c_k)^2 / b^2 = Z . (2 m c / b^2) - (Z * Z) . (m / b^2) - |m c|^2 / b^2
            A = np.vstack([(2.0 * cm * inv_b2[:, None]).T, -(mask * inv_b2[:, None]).T,
                           -np.einsum("lk,lk->l", cm, cm) * inv_b2])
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


def per_joint_layout(n, grid, lo, hi, width) -> RBFLayout:
    """One ``g_q x g_dq`` grid per joint on its own ``(q_i, q_i')`` (the ``per_joint`` layout).

    Parameters
    ----------
    n : int
        Joints; ``Z = [q, q']`` has ``2n`` entries.
    grid : sequence of 2 int
        Points along ``q_i`` and along ``q_i'`` (the same for every joint).
    lo, hi : sequence of 2 or 2n float
        The box of ``(q_i, q_i')``: two numbers for every joint, or one per
        entry of ``Z`` (``[q_1 .. q_n, q_1' .. q_n']``).
    width : float
        Common width ``b``.

    >>> layout = per_joint_layout(7, [5, 5], [-1.0, -1.5], [1.0, 1.5], 1.0)
    >>> layout.size, layout.dim
    (175, 14)
    >>> float(features(layout, np.zeros(14)).max())
    1.0
    """
    n = int(n)
    grid = [int(g) for g in grid]
    if n < 1 or len(grid) != 2 or any(g < 1 for g in grid):
        raise ValueError(f"rbf per_joint layout: need n >= 1 and a grid of 2 integers >= 1, got n = {n}, "
                         f"grid {grid}")
    box = []
    for name, v in (("lo", lo), ("hi", hi)):
        v = [float(x) for x in v]
        if len(v) == 2:
            v = [v[0]] * n + [v[1]] * n
        if len(v) != 2 * n:
            raise ValueError(f"rbf {name}: expected 2 or {2 * n} numbers, got {len(v)}")
        box.append(v)
    lo, hi = box
    centres, mask = [], []
    for i in range(n):
        axes = [np.linspace(lo[k], hi[k], g) if g > 1 else np.array([(lo[k] + hi[k]) / 2.0])
                for g, k in zip(grid, (i, n + i))]
        for cq, cdq in itertools.product(*axes):
            c = np.zeros(2 * n)
            c[i], c[n + i] = cq, cdq
            m = np.zeros(2 * n)
            m[i] = m[n + i] = 1.0
            centres.append(c)
            mask.append(m)
    centres = np.array(centres)
    return RBFLayout(centres, np.full(centres.shape[0], float(width)), np.array(mask))


def layout_from_spec(spec: dict, n: int | None = None) -> RBFLayout:
    """The layout of a scenario's ``rbf:`` block (``Scenario.rbf``).

    ``{"grid", "lo", "hi", "width"}`` (optionally ``"layout": "grid"``):
    :func:`grid_layout`; ``{"layout": "per_joint", "grid", "lo", "hi",
    "width"}``: :func:`per_joint_layout` for ``n`` joints.
    """
    kind = spec.get("layout", "grid")
    args = {k: spec[k] for k in ("grid", "lo", "hi", "width")}
    if kind == "grid":
        return grid_layout(**args)
    if kind == "per_joint":
        if n is None:
            raise ValueError("rbf per_joint layout: the number of joints is needed")
        return per_joint_layout(n, **args)
    raise ValueError(f"rbf.layout: must be one of {', '.join(LAYOUTS)}, got {kind!r}")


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
    one = type(Z) is list and Z and type(Z[0]) is float     # one input as floats (a single run's path)
    if layout.mask is not None:            # per-joint distances: [Z, Z * Z, 1] @ _A
        if one:                            # the same squares in float arithmetic, one array
            return _features_aug(layout, np.array(Z + [v * v for v in Z] + [1.0]))
        Z = np.asarray(Z, dtype=float)
        return _features_aug(layout, np.concatenate((Z, Z * Z, np.ones(Z.shape[:-1] + (1,))), axis=-1))
    if one:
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
