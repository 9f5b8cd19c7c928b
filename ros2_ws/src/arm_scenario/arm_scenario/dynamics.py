"""What the law and the offline plant need of an arm model: the :class:`DynamicsModel` protocol.

Satisfied by the two-link closed form :class:`arm_scenario.model.ArmModel`
(Section 4 of [1]; the test oracle, and the faster one for n = 2) and by
:class:`arm_scenario.rigid_body.RigidBodyModel` (any URDF arm, pinocchio).
Every state function takes an optional leading batch axis: ``q`` of shape
``(..., n)``.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 1-2.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["DynamicsModel"]


@runtime_checkable
class DynamicsModel(Protocol):
    """An n-joint arm ``M(q) q'' + C(q, q') q' + G(q) = tau + d`` (eq. 1 of [1]).

    Attributes
    ----------
    n : int
        Number of joints.
    joints : tuple of str
        Joint names, in the order of ``q`` (matched by name with joint states).
    """

    @property
    def n(self) -> int: ...

    @property
    def joints(self) -> tuple[str, ...]: ...

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)``, ``(..., n, n)`` (the controller may use it, Assumption 3 of [1])."""

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``G(q)``, ``(..., n)``."""

    def nonlinear_effects(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``C(q, q') q' + G(q)``, ``(..., n)``."""

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q'' = M^-1 (tau - C q' - G)`` (eq. 2 of [1]), ``(..., n)``."""
