"""pybullet plant of any URDF arm (issue 17): the interface of :class:`arm_sim.sim.Sim` for n joints.

:class:`RobotSim` loads a robot file (a path, or a path inside pybullet_data
such as ``kuka_iiwa/model.urdf``) or URDF text through
:func:`arm_sim.robot_loader.load_robot`, which applies the inertia and
damping rules of system.md ("pybullet facts") to every link and joint, so
that pybullet's plant is :class:`arm_scenario.rigid_body.RigidBodyModel` of
the same file. ``state``, ``reset``, ``step``, ``mass_matrix``,
``inverse_dynamics``, ``t``, ``steps``, ``dt``, ``joints`` behave as the
two-link :class:`~arm_sim.sim.Sim`'s (which stays the paper's plant,
unchanged); ``urdf`` is the text loaded (for ``/robot_description``) and
``effort`` the URDF's effort limit per joint (``inf`` when it names none).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from .params import SimConfig, robot_config
from .robot_loader import load_robot
from .sim import DEFAULT_DT, ClientOwner, Sim

__all__ = ["RobotSim", "make_sim"]


class RobotSim(ClientOwner):
    """An n-joint URDF arm in its own pybullet client (``DIRECT``), stepped with joint torques.

    Parameters
    ----------
    robot_file : str or os.PathLike, optional
        A path or a path inside pybullet_data.
    urdf : str, optional
        URDF text instead of ``robot_file`` (exactly one of the two).
    joints : sequence of str, optional
        The controlled joints by name (default every revolute joint in order).
    dt : float
        Physics step [s].
    g : float
        Gravity [m/s^2] along ``-z``.
    """

    def __init__(self, robot_file=None, *, urdf: str | None = None, joints=None, dt: float = DEFAULT_DT,
                 g: float = 9.81):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        self.dt = float(dt)
        cid = p.connect(p.DIRECT)
        if cid < 0:
            raise RuntimeError("pybullet could not connect (DIRECT)")
        self._cid = cid
        try:
            self.robot = load_robot(cid, robot_file=robot_file, urdf=urdf, joints=joints, g=g)
        except Exception:
            self.close()
            raise
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=cid)
        self.joints = self.robot.joints
        self.n = len(self.joints)
        self._ids = list(self.robot.joint_ids)
        self.steps = 0
        self.reset([0.0] * self.n, [0.0] * self.n)

    @property
    def urdf(self) -> str:
        """The URDF text loaded (what ``/robot_description`` carries)."""
        return self.robot.urdf

    @property
    def effort(self) -> np.ndarray:
        """The URDF's effort limit per controlled joint [N m] (``inf``: none named)."""
        return self.robot.effort

    @property
    def t(self) -> float:
        """Sim time of the current state, ``steps * dt`` [s]."""
        return self.steps * self.dt

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(q, dq)``, each ``(n,)``."""
        states = p.getJointStates(self.robot.body, self._ids, physicsClientId=self._cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def reset(self, q, dq) -> None:
        """Put the arm at ``(q, dq)`` and the clock at 0."""
        q, dq = self._vector(q, "q"), self._vector(dq, "dq")
        for j, a, b in zip(self._ids, q, dq):
            p.resetJointState(self.robot.body, j, a, b, physicsClientId=self._cid)
        self.steps = 0

    def step(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """Hold joint torques ``tau`` for one ``dt`` (nothing clipped); the new ``(q, dq)``."""
        cid = self._cid
        p.setJointMotorControlArray(self.robot.body, self._ids, p.TORQUE_CONTROL,
                                    forces=[float(v) for v in tau], physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self.steps += 1
        return self.state()

    def mass_matrix(self, q) -> np.ndarray:
        """pybullet's ``calculateMassMatrix`` at ``q`` (the controlled joints), ``(n, n)``."""
        full = np.array(p.calculateMassMatrix(self.robot.body, self.robot.movable_q(self._vector(q, "q")),
                                              physicsClientId=self._cid))
        ids = sorted(self.robot.joint_ids + self.robot.locked_ids)
        k = [ids.index(j) for j in self.robot.joint_ids]
        return full[np.ix_(k, k)]

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """pybullet's ``calculateInverseDynamics`` of the controlled joints, ``(n,)``."""
        r = self.robot
        out = p.calculateInverseDynamics(r.body, r.movable_q(self._vector(q, "q")),
                                         r.movable_q(self._vector(dq, "dq")),
                                         r.movable_q(self._vector(ddq, "ddq")), physicsClientId=self._cid)
        return r.controlled(out)

    def _vector(self, value, what: str) -> list[float]:
        vals = [float(v) for v in np.asarray(value, dtype=float).reshape(-1)]
        if len(vals) != self.n or not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{what} needs {self.n} finite values, got {np.asarray(value).tolist()!r}")
        return vals


def make_sim(cfg: SimConfig):
    """The plant of ``cfg`` and the config it fixes: ``(sim, cfg)``.

    No ``robot_file``: the two-link :class:`~arm_sim.sim.Sim` of the ``model.*``
    parameters and ``cfg`` as it is; else :class:`RobotSim` of that file and
    :func:`arm_sim.params.robot_config` (joints as loaded, per-joint counts,
    torque limits from the URDF unless set). ``ValueError``/``RuntimeError``
    and :class:`~arm_sim.params.ConfigError` name what is wrong.
    """
    if not cfg.robot_file:
        return Sim(cfg.model, dt=cfg.dt, gui=cfg.gui, joints=cfg.joints, damping=cfg.joint_damping,
                   friction=cfg.joint_friction), cfg
    sim = RobotSim(cfg.robot_file, joints=cfg.joints or None, dt=cfg.dt, g=cfg.model.g)
    try:
        return sim, robot_config(cfg, sim.joints, sim.effort)
    except Exception:
        sim.close()
        raise
