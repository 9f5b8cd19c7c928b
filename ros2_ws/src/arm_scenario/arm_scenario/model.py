"""Two-link arm model of Section 4 of [1]: ``M(q) q'' + C(q, q') q' + G(q) = tau + d``.

Shared by the controller (which may use ``M``, Assumption 3), the offline
simulator and the pybullet robot file (arm_sim builds its URDF from the same
:class:`ArmModel`). Every function takes an optional leading batch axis:
``q`` of shape ``(..., 2)``. :class:`ArmModel` also has them as methods
(``model.mass_matrix(q)`` ...): the :class:`arm_scenario.dynamics.DynamicsModel`
protocol that :class:`arm_scenario.rigid_body.RigidBodyModel` shares.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 1-2 and Section 4.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from .spec import load_specs

__all__ = ["ArmModel", "JOINTS", "MODEL_SPECS", "mass_matrix", "mass_times", "mass_solve",
           "coriolis_matrix", "gravity", "forward_dynamics"]

#: The model's parameter specs (``schemas/model.yaml``): unit, range, description per field;
#: the scenario loader checks its ``model:`` section against them.
MODEL_SPECS = {s.name: s for s in load_specs(Path(__file__).resolve().parent / "schemas"
                                              / "model.yaml", scenario={})}

#: The two joints' default names (those of ``ftc_msgs_py.names.JOINTS``).
JOINTS = ("joint1", "joint2")


@dataclass(frozen=True)
class ArmModel:
    """Masses [kg], lengths [m], centroid offsets [m], inertias [kg m^2], g [m/s^2].

    Defaults are Table 1 / Section 4 of [1]. ``lc1, lc2`` are not printed
    there (control_law.md section 1): ``l/2`` is the default here; ``lc = l``
    is the reading that reproduces the paper's control energy. ``I1, I2``
    default to ``m l^2 / 4`` as printed (``None`` means that default).
    """

    m1: float = 2.3
    m2: float = 0.8
    l1: float = 1.0
    l2: float = 1.0
    lc1: float = 0.5
    lc2: float = 0.5
    I1: float | None = None
    I2: float | None = None
    g: float = 9.81
    _p: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for f in fields(self):
            if f.name.startswith("_"):
                continue
            v = getattr(self, f.name)
            if v is None:
                continue
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
                raise ValueError(f"model.{f.name} must be a finite number, got {v!r}")
            if MODEL_SPECS[f.name].lo_open and v <= 0:  # masses, lengths, inertias
                raise ValueError(f"model.{f.name} must be positive, got {v!r}")
        try:
            if self.I1 is None:
                object.__setattr__(self, "I1", self.m1 * self.l1 ** 2 / 4.0)
            if self.I2 is None:
                object.__setattr__(self, "I2", self.m2 * self.l2 ** 2 / 4.0)
            p = self._compute_p()
        except OverflowError:
            p = (math.inf,)
        if not all(math.isfinite(v) for v in p):
            raise ValueError(f"model parameters overflow the model terms p1..p5 ({self!r}); "
                             "use physical magnitudes")
        object.__setattr__(self, "_p", p)

    def _compute_p(self) -> tuple[float, float, float, float, float]:
        m1, m2, l1, lc1, lc2 = self.m1, self.m2, self.l1, self.lc1, self.lc2
        p1 = m1 * lc1 ** 2 + m2 * l1 ** 2 + self.I1
        p2 = m2 * lc2 ** 2 + self.I2
        p3 = m2 * l1 * lc2
        p4 = m1 * lc1 + m2 * l1
        p5 = m2 * lc2
        return p1, p2, p3, p4, p5

    @property
    def p(self) -> tuple[float, float, float, float, float]:
        """``(p1, ..., p5)`` of Section 4 of [1]."""
        return self._p

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("_p", None)
        return d

    # -- the DynamicsModel protocol (arm_scenario.dynamics): the functions below as methods --

    @property
    def n(self) -> int:
        """Number of joints: 2."""
        return 2

    @property
    def joints(self) -> tuple[str, str]:
        """Joint names of the generated URDF's default: :data:`JOINTS`."""
        return JOINTS

    def mass_matrix(self, q) -> np.ndarray:
        """:func:`mass_matrix` of this model."""
        return mass_matrix(self, np.asarray(q, dtype=float))

    def gravity(self, q) -> np.ndarray:
        """:func:`gravity` of this model."""
        return gravity(self, np.asarray(q, dtype=float))

    def nonlinear_effects(self, q, dq) -> np.ndarray:
        """``C(q, q') q' + G(q)`` (:func:`coriolis_matrix`, :func:`gravity`)."""
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        return np.einsum("...ij,...j->...i", coriolis_matrix(self, q, dq), dq) + gravity(self, q)

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """:func:`forward_dynamics` of this model."""
        return forward_dynamics(self, np.asarray(q, dtype=float), np.asarray(dq, dtype=float),
                                np.asarray(tau, dtype=float))

    def scaled(self, **factors: float) -> "ArmModel":
        """A copy with parameters multiplied, e.g. ``scaled(m1=1.2)`` (model mismatch)."""
        d = self.as_dict()
        for k, f in factors.items():
            d[k] = d[k] * f
        return ArmModel(**d)


def mass_matrix(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """Inertia matrix ``M(q)`` of Section 4 of [1], shape ``(..., 2, 2)``.

    ``q`` a list of floats (one configuration, a controller's single-run
    path): ``M`` as a list of rows of floats, for :func:`mass_times` and
    :func:`mass_solve` on lists.
    """
    if not isinstance(model, ArmModel):      # any other DynamicsModel (a URDF arm): its own M(q)
        return model.mass_matrix(q)
    p1, p2, p3, _, _ = model.p
    if type(q) is list or np.ndim(q) == 1:   # one configuration: float arithmetic
        q2 = float(q[1])
        c2 = math.cos(q2) if abs(q2) != math.inf else math.nan
        m12 = p2 + p3 * c2
        rows = [[p1 + p2 + 2.0 * p3 * c2, m12], [m12, p2]]
        return rows if type(q) is list else np.array(rows)
    c2 = np.cos(q[..., 1])
    m11 = p1 + p2 + 2.0 * p3 * c2
    m12 = p2 + p3 * c2
    out = np.empty(q.shape[:-1] + (2, 2))
    out[..., 0, 0] = m11
    out[..., 0, 1] = m12
    out[..., 1, 0] = m12
    out[..., 1, 1] = p2
    return out


def mass_times(M, x):
    """``M x`` for ``M`` ``(..., n, n)`` and ``x`` ``(..., n)`` (eq. 17's ``tau = M(q) u``).

    Row ``i`` is ``M_i0 x_0 + M_i1 x_1 + ...`` summed in index order; two
    joints in closed form (cheaper than a reduction on small arrays). ``M``
    a list of rows and ``x`` a list or tuple of floats (one run): a list of
    floats, the same sums in float arithmetic.

    >>> M = mass_matrix(ArmModel(), np.array([0.0, 0.0]))
    >>> np.allclose(mass_times(M, np.array([1.0, 0.0])), M[:, 0])
    True
    """
    if type(M) is list:                      # one run (M's rows, x a sequence of floats): a list
        if len(x) == 2:
            x1, x2 = x
            (m11, m12), (m21, m22) = M
            return [m11 * x1 + m12 * x2, m21 * x1 + m22 * x2]
        return [_row_dot(row, x) for row in M]
    x = np.asarray(x, dtype=float)
    if M.shape[-1] != 2:
        return np.add.reduce(M * x[..., None, :], axis=-1)
    if M.ndim == 2 and x.ndim == 1:          # one run: scalar arithmetic, one array
        return np.array(mass_times(M.tolist(), x.tolist()))
    return M[..., :, 0] * x[..., 0, None] + M[..., :, 1] * x[..., 1, None]


def mass_solve(M, x):
    """``M^-1 x`` for the symmetric ``M`` ``(..., n, n)`` and ``x`` ``(..., n)``.

    Two joints in closed form (``det = m11 m22 - m12^2``; cheaper than a
    LAPACK call on small arrays), any other ``n`` by ``numpy.linalg.solve``.
    ``M`` a list of rows and ``x`` a list or tuple of floats (one run): a
    list of floats (two joints in float arithmetic); an ndarray ``M`` with
    ``x`` a list: a list too.

    >>> M = mass_matrix(ArmModel(), np.array([0.3, -0.2]))
    >>> np.allclose(mass_solve(M, mass_times(M, np.array([1.0, 2.0]))), [1.0, 2.0])
    True
    """
    if type(M) is list:                      # one run (M's rows, x a sequence of floats): a list
        if len(x) == 2:
            (m11, m12), (_, m22) = M
            t1, t2 = x
            det = m11 * m22 - m12 * m12
            if det != 0.0:                    # (a singular M: numpy's inf/nan below)
                return [(m22 * t1 - m12 * t2) / det, (m11 * t2 - m12 * t1) / det]
            with np.errstate(all="ignore"):
                return mass_solve(np.array(M, dtype=float)[None], np.array(x, dtype=float)[None])[0].tolist()
        return np.linalg.solve(np.array(M, dtype=float), np.array(x, dtype=float)).tolist()   # n != 2: one gesv
    one = type(x) is list                    # one run's floats with an ndarray M (a URDF arm): a list
    x = np.asarray(x, dtype=float)
    if M.shape[-1] != 2:
        if M.ndim == 2 and x.ndim == 1:      # one system: LAPACK's gesv with one right-hand side as below
            return np.linalg.solve(M, x).tolist() if one else np.linalg.solve(M, x)
        return np.linalg.solve(M, x[..., None])[..., 0]
    if M.ndim == 2 and x.ndim == 1:          # one run: scalar arithmetic, one array
        return np.array(mass_solve(M.tolist(), x.tolist()))
    m11, m12, m22 = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
    t1, t2 = x[..., 0], x[..., 1]
    det = m11 * m22 - m12 * m12
    r1 = (m22 * t1 - m12 * t2) / det
    out = np.empty(np.shape(r1) + (2,))
    out[..., 0] = r1
    out[..., 1] = (m11 * t2 - m12 * t1) / det
    return out


def _row_dot(row, x):
    """``sum_j row_j x_j`` in index order (floats)."""
    acc = row[0] * x[0]
    for j in range(1, len(x)):
        acc = acc + row[j] * x[j]
    return acc


def coriolis_matrix(model: ArmModel, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Coriolis matrix ``C(q, q')`` (the paper's ``cos`` is read ``sin q2``), ``(..., 2, 2)``."""
    p3 = model.p[2]
    s2 = np.sin(q[..., 1])
    out = np.empty(q.shape[:-1] + (2, 2))
    out[..., 0, 0] = -p3 * dq[..., 1] * s2
    out[..., 0, 1] = -p3 * (dq[..., 0] + dq[..., 1]) * s2
    out[..., 1, 0] = p3 * dq[..., 0] * s2
    out[..., 1, 1] = 0.0
    return out


def gravity(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """Gravity vector ``G(q)``; ``q = 0`` is the arm horizontal, ``(..., 2)``."""
    if not isinstance(model, ArmModel):      # any other DynamicsModel (a URDF arm): its own G(q)
        return model.gravity(q)
    _, _, _, p4, p5 = model.p
    c1 = np.cos(q[..., 0])
    c12 = np.cos(q[..., 0] + q[..., 1])
    out = np.empty(q.shape)
    out[..., 0] = p4 * model.g * c1 + p5 * model.g * c12
    out[..., 1] = p5 * model.g * c12
    return out


def forward_dynamics(model: ArmModel, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``q'' = M^-1 (tau - C q' - G)`` (eq. 2; ``tau`` includes any disturbance)."""
    M = mass_matrix(model, q)
    rhs = tau - np.einsum("...ij,...j->...i", coriolis_matrix(model, q, dq), dq) - gravity(model, q)
    # closed-form 2x2 solve: faster than np.linalg.solve on small batches
    a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
    det = a * d - b * c
    out = np.empty(rhs.shape)
    out[..., 0] = (d * rhs[..., 0] - b * rhs[..., 1]) / det
    out[..., 1] = (-c * rhs[..., 0] + a * rhs[..., 1]) / det
    return out
