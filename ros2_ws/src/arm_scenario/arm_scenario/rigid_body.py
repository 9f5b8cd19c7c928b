"""Rigid-body dynamics of any arm from its URDF (pinocchio): ``M(q) q'' + C(q, q') q' + G(q) = tau``.

The n-joint plant of eqs. 1-2 of [1] for a serial arm described by a URDF,
computed by pinocchio [2] (CRBA for ``M``, RNEA for ``C q' + G`` and ``G``,
ABA for the forward dynamics). :class:`RigidBodyModel` satisfies
:class:`arm_scenario.dynamics.DynamicsModel`, the protocol the two-link
closed form :class:`arm_scenario.model.ArmModel` satisfies too, so the law
and the offline plant take either.

Conventions (those of pybullet loading the same file with ``useFixedBase=True``
and ``URDF_USE_INERTIA_FROM_FILE``, system.md "pybullet facts"):

- the root link is fixed; gravity is ``-g`` along world ``z``;
- the inertias are the URDF's ``<inertial>`` blocks (never recomputed from shapes);
- joint damping and friction of ``<dynamics>`` are *not* part of the model
  (the paper's plant has none; the simulator removes them);
- the selected joints (default: every revolute and continuous joint, in the
  tree's depth-first order, which is the file's order for a serial chain) are
  ``q`` in the order given; every other joint is locked at 0 (pinocchio's
  ``buildReducedModel``). A continuous joint is one angle ``q_i`` here
  (pinocchio stores ``(cos q_i, sin q_i)``).

Every state function takes an optional leading batch axis, ``q`` of shape
``(..., n)``; a batch is a Python loop over pinocchio's C++ calls.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 1-2.
[2] Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII 2019.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from arm_scenario.robot_files import read_robot_file, urdf_root

__all__ = ["RigidBodyModel", "JointLimits", "urdf_joints", "MOVABLE_TYPES", "DEFAULT_TYPES"]

#: URDF joint types with one degree of freedom (selectable by name).
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
#: The joint types selected when no joint names are given.
DEFAULT_TYPES = ("revolute", "continuous")


@dataclass(frozen=True)
class JointLimits:
    """The URDF's ``<limit>`` of one joint; a missing value is ``inf`` (``-inf`` for ``lower``)."""

    type: str
    lower: float
    upper: float
    effort: float
    velocity: float


def _attr(elem, key: str, default: float) -> float:
    if elem is None or elem.get(key) is None:
        return default
    try:
        value = float(elem.get(key))
    except ValueError:
        raise ValueError(f"URDF limit {key}={elem.get(key)!r} is not a number") from None
    if math.isnan(value):
        raise ValueError(f"URDF limit {key} is NaN")
    return value


def urdf_joints(text: str) -> dict[str, JointLimits]:
    """Every joint of a URDF document: ``{name: JointLimits}`` in document order.

    A continuous joint has no position limits (``-inf, inf``); a revolute or
    prismatic one has the URDF's ``lower``/``upper`` (default 0, as the URDF
    specification says); ``effort``/``velocity`` are ``inf`` when absent.
    """
    root = urdf_root(text)
    out = {}
    for j in root.findall("joint"):
        name, kind = j.get("name"), j.get("type")
        if not name or not kind:
            raise ValueError(f"URDF joint without name or type: {ET.tostring(j)[:80]!r}")
        lim = j.find("limit")
        if kind == "continuous":
            lower, upper = -math.inf, math.inf
        elif kind in ("revolute", "prismatic"):
            lower, upper = _attr(lim, "lower", 0.0), _attr(lim, "upper", 0.0)
        else:
            lower, upper = 0.0, 0.0
        out[name] = JointLimits(kind, lower, upper, _attr(lim, "effort", math.inf),
                                _attr(lim, "velocity", math.inf))
    return out


class RigidBodyModel:
    """An n-joint arm from its URDF: ``M(q)``, ``G(q)``, ``C q' + G``, inverse and forward dynamics.

    Parameters
    ----------
    urdf : str
        The URDF document (text, e.g. a ``robot_description``).
    joints : sequence of str, optional
        The joints that are ``q``, in this order; default every revolute and
        continuous joint in tree order. Others are locked at 0.
    g : float
        Gravity [m/s^2], acting along ``-z`` (9.81 as in Section 4 of [1]).

    Raises
    ------
    ValueError
        A document that is not a URDF, an unknown, repeated or fixed joint
        name, no joint to move (the message names the joint), or inertias
        that make ``M(0)`` singular.
    """

    def __init__(self, urdf: str, joints=None, *, g: float = 9.81):
        if not isinstance(urdf, str):
            raise ValueError(f"robot description must be URDF text, got {type(urdf).__name__}")
        if not (isinstance(g, (int, float)) and math.isfinite(g)):
            raise ValueError(f"g must be a finite number, got {g!r}")
        table = urdf_joints(urdf)
        try:
            full = pin.buildModelFromXML(urdf)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"pinocchio cannot build a model from the robot description: {exc}") \
                from None
        tree_order = [name for name in full.names[1:]]
        if joints is None:
            joints = tuple(n for n in tree_order if table.get(n) and table[n].type in DEFAULT_TYPES)
        else:
            if isinstance(joints, str):
                raise ValueError(f"joints must be a list of joint names, got {joints!r}")
            joints = tuple(joints)
            for name in joints:
                if name not in table:
                    raise ValueError(f"joints: no joint {name!r} in the URDF "
                                     f"(it has {sorted(table)!r})")
                if table[name].type not in MOVABLE_TYPES or name not in tree_order:
                    raise ValueError(f"joints: {name!r} is a {table[name].type} joint; "
                                     f"only {'/'.join(MOVABLE_TYPES)} joints can be selected")
            if len(set(joints)) != len(joints):
                raise ValueError(f"joints: a name is repeated in {list(joints)!r}")
        if not joints:
            raise ValueError("the URDF has no revolute or continuous joint to move")
        lock = [full.getJointId(n) for n in tree_order if n not in joints]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        model.gravity.linear = np.array([0.0, 0.0, -float(g)])
        self._model, self._data = model, model.createData()
        self._urdf, self._g = urdf, float(g)
        self._joints = tuple(str(n) for n in joints)
        self._n = len(joints)
        jids = [model.getJointId(n) for n in joints]
        self._iv = np.array([model.joints[i].idx_v for i in jids])
        iq = np.array([model.joints[i].idx_q for i in jids])
        nq = np.array([model.joints[i].nq for i in jids])
        self._identity = bool(np.array_equal(self._iv, np.arange(self._n))
                              and model.nv == self._n)
        self._plain_q = bool(model.nq == self._n and np.all(nq == 1)
                             and np.array_equal(iq, np.arange(self._n)))
        # angle joints (nq 1) and continuous ones stored as (cos, sin) (nq 2)
        self._q_one = (iq[nq == 1], np.flatnonzero(nq == 1))
        self._q_two = (iq[nq == 2], np.flatnonzero(nq == 2))
        # every joint continuous, in order: the configuration is (cos q1, sin q1, cos q2, ...)
        self._all_continuous = bool(self._identity and model.nq == 2 * self._n and np.all(nq == 2)
                                    and np.array_equal(iq, 2 * np.arange(self._n)))
        self._neutral = pin.neutral(model)
        self._limits = tuple(table[n] for n in self._joints)
        self._lower = np.tri(self._n, self._n, -1, dtype=bool)
        self._shape1 = (self._n,)
        eig = np.linalg.eigvalsh(self._m1(np.zeros(self._n)))
        if not (np.all(np.isfinite(eig)) and eig[0] > 1e-12 * max(1.0, eig[-1])):
            raise ValueError(f"the URDF's inertias give a singular mass matrix at q = 0 (eigenvalues "
                             f"{eig.tolist()!r}): a moved link without mass or inertia?")

    @classmethod
    def from_file(cls, spec, joints=None, *, g: float = 9.81, search_path=None) -> "RigidBodyModel":
        """The model of a robot file: a path or a path inside pybullet_data
        (:func:`arm_scenario.robot_files.resolve_robot_file`)."""
        path, text = read_robot_file(spec, search_path)
        model = cls(text, joints, g=g)
        model.path = path
        return model

    path = None  #: the file the model was read from (``from_file``), else None

    # -- description ---------------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names, in the order of ``q``."""
        return self._joints

    @property
    def urdf(self) -> str:
        """The URDF document the model was built from."""
        return self._urdf

    @property
    def g(self) -> float:
        """Gravity [m/s^2] along ``-z``."""
        return self._g

    @property
    def limits(self) -> tuple[JointLimits, ...]:
        """The URDF's limits of each joint, in the order of ``q``."""
        return self._limits

    @property
    def effort_limits(self) -> np.ndarray:
        """URDF ``effort`` per joint [N m] (``inf`` when absent)."""
        return np.array([lim.effort for lim in self._limits])

    @property
    def velocity_limits(self) -> np.ndarray:
        """URDF ``velocity`` per joint [rad/s] (``inf`` when absent)."""
        return np.array([lim.velocity for lim in self._limits])

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` per joint [rad]; ``(-inf, inf)`` for a continuous joint."""
        return (np.array([lim.lower for lim in self._limits]),
                np.array([lim.upper for lim in self._limits]))

    def __repr__(self) -> str:
        return f"RigidBodyModel(n={self._n}, joints={list(self._joints)!r}, g={self._g})"

    # -- one state -----------------------------------------------------------------------------

    def _config(self, q: np.ndarray) -> np.ndarray:
        if self._plain_q and self._identity:
            return q
        if self._all_continuous:
            c = np.empty(2 * self._n)
            c[0::2] = np.cos(q)
            c[1::2] = np.sin(q)
            return c
        c = self._neutral.copy()
        iq, k = self._q_one
        c[iq] = q[k]
        iq, k = self._q_two
        c[iq] = np.cos(q[k])
        c[iq + 1] = np.sin(q[k])
        return c

    def _vel(self, v: np.ndarray) -> np.ndarray:
        if self._identity:
            return v
        out = np.zeros(self._model.nv)
        out[self._iv] = v
        return out

    def _out(self, v: np.ndarray) -> np.ndarray:
        return v.copy() if self._identity else v[self._iv]

    def _m1(self, q):
        M = pin.crba(self._model, self._data, self._config(q))  # upper triangle filled
        M = M.copy() if self._identity else M[np.ix_(self._iv, self._iv)]
        np.copyto(M, M.T, where=self._lower)
        return M

    def _g1(self, q):
        return self._out(pin.computeGeneralizedGravity(self._model, self._data, self._config(q)))

    def _h1(self, q, dq):
        return self._out(pin.nonLinearEffects(self._model, self._data, self._config(q),
                                              self._vel(dq)))

    def _id1(self, q, dq, ddq):
        return self._out(pin.rnea(self._model, self._data, self._config(q), self._vel(dq),
                                  self._vel(ddq)))

    def _fd1(self, q, dq, tau):
        return self._out(pin.aba(self._model, self._data, self._config(q), self._vel(dq),
                                 self._vel(tau)))

    def _c1(self, q, dq):
        C = pin.computeCoriolisMatrix(self._model, self._data, self._config(q), self._vel(dq))
        return C.copy() if self._identity else C[np.ix_(self._iv, self._iv)]

    def _batch(self, fn, trailing, *arrays):
        # one state given as float64 arrays of shape (n,): straight to pinocchio
        shape1 = self._shape1
        if all(type(a) is np.ndarray and a.shape == shape1 and a.dtype == np.float64
               and a.flags.c_contiguous for a in arrays):
            return fn(*arrays)
        arrays = [np.asarray(a, dtype=float) for a in arrays]
        for name, a in zip(("q", "dq", "third"), arrays):
            if a.ndim == 0 or a.shape[-1] != self._n:
                raise ValueError(f"{name} needs a last axis of {self._n} values, got shape {a.shape}")
        if arrays[0].ndim == 1 and all(a.ndim == 1 for a in arrays):
            return fn(*[np.ascontiguousarray(a) for a in arrays])
        shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        flat = [np.broadcast_to(a, shape + (self._n,)).reshape(-1, self._n) for a in arrays]
        out = np.empty((flat[0].shape[0],) + trailing)
        for i in range(out.shape[0]):
            out[i] = fn(*[np.ascontiguousarray(f[i]) for f in flat])
        return out.reshape(shape + trailing)

    # -- the DynamicsModel protocol (arm_scenario.dynamics) ------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` of eq. 1 of [1] (CRBA), ``(..., n, n)``."""
        return self._batch(self._m1, (self._n, self._n), q)

    def gravity(self, q) -> np.ndarray:
        """Gravity torques ``G(q)`` of eq. 1 of [1], ``(..., n)``."""
        return self._batch(self._g1, (self._n,), q)

    def nonlinear_effects(self, q, dq) -> np.ndarray:
        """``C(q, q') q' + G(q)`` of eq. 1 of [1] (RNEA with ``q'' = 0``), ``(..., n)``."""
        return self._batch(self._h1, (self._n,), q, dq)

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """A Coriolis matrix ``C(q, q')`` with ``M' - 2C`` skew (pinocchio's), ``(..., n, n)``."""
        return self._batch(self._c1, (self._n, self._n), q, dq)

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """``tau = M(q) q'' + C(q, q') q' + G(q)`` (RNEA), ``(..., n)``."""
        return self._batch(self._id1, (self._n,), q, dq, ddq)

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """``q'' = M^-1 (tau - C q' - G)`` of eq. 2 of [1] (ABA; ``tau`` includes any
        disturbance), ``(..., n)``."""
        return self._batch(self._fd1, (self._n,), q, dq, tau)
