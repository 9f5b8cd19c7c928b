"""pybullet plant of the two-link arm: ``reset``, ``step(tau) -> (q, dq)``.

:class:`Sim` owns one pybullet physics client (``DIRECT`` by default, ``GUI``
on request) and passes its id to every call: no pybullet global state, so
several simulators live in one process. The robot is built from an
:class:`~arm_scenario.model.ArmModel` (:mod:`arm_scenario.urdf`, written to a
temporary file that is removed once loaded).

What pybullet needs for the paper's plant ``M q'' + C q' + G = tau``
(checked in ``test/test_sim_model.py``; system.md "pybullet facts"):

- ``useFixedBase=True, flags=URDF_USE_INERTIA_FROM_FILE``;
- the default link damping (linear and angular 0.04) removed with
  ``changeDynamics(linearDamping=0, angularDamping=0, jointDamping=0)``;
- the default velocity motors disabled (``VELOCITY_CONTROL``, force 0) before
  torque control, and ``TORQUE_CONTROL`` re-applied before every
  ``stepSimulation()`` (it lasts one step);
- pybullet enforces no joint or effort limit in torque mode: saturation is
  the caller's job (the node), and ``appliedJointMotorTorque`` reads 0 in
  torque mode, so the caller reports the torque it applied.

Optional joint losses (zero by default, as in the paper): viscous damping
``b`` through pybullet's ``jointDamping`` (a torque ``-b q'``, checked against
the model), Coulomb friction ``f`` through pybullet's usual idiom, a velocity
motor with target 0 and maximum force ``f`` that stays active under the
torque command.
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np
import pybullet as p

from arm_scenario.model import ArmModel
from ftc_msgs_py import names

from arm_scenario.urdf import urdf_text

__all__ = ["Sim", "ClientOwner", "DEFAULT_DT"]

#: Default physics step [s] (1 kHz, the paper's control rate).
DEFAULT_DT = 1e-3
_JOINT_IDS = (0, 1)


class ClientOwner:
    """The lifetime of one pybullet physics client ``self._cid``: :meth:`close`, a context manager."""

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        cid, self._cid = getattr(self, "_cid", -1), -1
        if cid >= 0:
            try:
                p.disconnect(physicsClientId=cid)
            except p.error:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        self.close()


class Sim(ClientOwner):
    """The two-link arm in pybullet, stepped with joint torques.

    Parameters
    ----------
    model : ArmModel
        The plant (masses, lengths, centroids, inertias, g).
    dt : float
        Physics step [s]; one :meth:`step` advances time by ``dt``.
    gui : bool
        Open pybullet's GUI instead of ``DIRECT`` (needs a display; one GUI
        per process).
    joints : sequence of 2 str
        Joint names written into the URDF.
    damping, friction : sequence of 2 float
        Viscous damping [N m s/rad] and Coulomb friction [N m] per joint.

    Notes
    -----
    :meth:`step` applies the torque it is given and nothing else: the caller
    adds any disturbance and saturates. State ``k`` is at time ``t = k dt``;
    ``step(tau)`` holds ``tau`` over ``[t, t + dt)`` (zero-order hold).
    """

    def __init__(self, model: ArmModel | None = None, *, dt: float = DEFAULT_DT, gui: bool = False,
                 joints=names.JOINTS, damping=(0.0, 0.0), friction=(0.0, 0.0)):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        self.model = model if model is not None else ArmModel()
        self.dt = float(dt)
        self.joints = tuple(joints)
        text = urdf_text(self.model, joints=self.joints, damping=damping, friction=friction)
        self.urdf = text  #: the URDF loaded (what /robot_description carries)
        self._friction = [float(f) for f in friction]
        self._braked = False
        self._damping = [float(b) for b in damping]
        if gui:
            problem = _display_problem()
            if problem:  # pybullet's GUI calls exit(1) itself when it finds no X server
                raise RuntimeError(f"gui: pybullet's GUI needs an X display: {problem}")
        cid = p.connect(p.GUI if gui else p.DIRECT)
        if cid < 0:
            raise RuntimeError(f"pybullet could not connect ({'GUI' if gui else 'DIRECT'})")
        self._cid = cid
        try:
            self._robot = self._load(text)
            if gui:
                self._setup_gui()
        except Exception:
            self.close()
            raise
        self._forces = [0.0, 0.0]
        self.steps = 0
        self.reset((0.0, 0.0), (0.0, 0.0))

    # -- set-up -------------------------------------------------------------------------------

    def _load(self, text: str) -> int:
        cid = self._cid
        fd, path = tempfile.mkstemp(prefix="arm_sim_", suffix=".urdf")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            robot = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                               physicsClientId=cid)
        finally:
            os.unlink(path)
        if robot < 0:
            raise RuntimeError("pybullet could not load the generated URDF")
        for link in (-1, *_JOINT_IDS):
            p.changeDynamics(robot, link, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=cid)
        for j in _JOINT_IDS:
            p.changeDynamics(robot, j, jointDamping=self._damping[j], physicsClientId=cid)
        # the default velocity motors off (force 0), or kept as Coulomb friction (force f)
        p.setJointMotorControlArray(robot, _JOINT_IDS, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0, 0.0], forces=self._friction,
                                    physicsClientId=cid)
        p.setGravity(0.0, 0.0, -self.model.g, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=cid)
        return robot

    def _setup_gui(self) -> None:
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self._cid)
        reach = self.model.l1 + self.model.l2
        p.resetDebugVisualizerCamera(cameraDistance=2.2 * reach, cameraYaw=0.0, cameraPitch=0.0,
                                     cameraTargetPosition=(0.0, 0.0, 0.0),
                                     physicsClientId=self._cid)

    # -- state --------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Sim time of the current state, ``steps * dt`` [s]."""
        return self.steps * self.dt

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(q, dq)``, each ``(2,)`` [rad, rad/s]."""
        s0, s1 = p.getJointStates(self._robot, _JOINT_IDS, physicsClientId=self._cid)
        return np.array((s0[0], s1[0])), np.array((s0[1], s1[1]))

    def reset(self, q, dq) -> None:
        """Put the arm at ``(q, dq)`` and the clock at 0 (``steps = 0``)."""
        q = _pair(q, "q")
        dq = _pair(dq, "dq")
        for j in _JOINT_IDS:
            p.resetJointState(self._robot, j, q[j], dq[j], physicsClientId=self._cid)
        self.steps = 0

    def step(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """Hold joint torques ``tau`` [N m] for one ``dt``; return the new ``(q, dq)``.

        ``tau`` is the total torque on each joint (command plus disturbance);
        nothing is clipped here.
        """
        forces = self._forces
        forces[0] = float(tau[0])
        forces[1] = float(tau[1])
        cid = self._cid
        if self._braked:    # release the brake: the velocity motors back to off (or Coulomb friction)
            self._braked = False
            p.setJointMotorControlArray(self._robot, _JOINT_IDS, p.VELOCITY_CONTROL, targetVelocities=[0.0, 0.0],
                                        forces=self._friction, physicsClientId=cid)
        p.setJointMotorControlArray(self._robot, _JOINT_IDS, p.TORQUE_CONTROL, forces=forces,
                                    physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self.steps += 1
        s0, s1 = p.getJointStates(self._robot, _JOINT_IDS, physicsClientId=cid)
        return np.array((s0[0], s1[0])), np.array((s0[1], s1[1]))

    def step_braked(self, force) -> tuple[np.ndarray, np.ndarray]:
        """One ``dt`` with the holding brake: each joint's velocity motor at target 0, force <= ``force``.

        The next :meth:`step` puts the joints back under torque control (the brake released).
        """
        cid = self._cid
        self._braked = True
        p.setJointMotorControlArray(self._robot, _JOINT_IDS, p.VELOCITY_CONTROL, targetVelocities=[0.0, 0.0],
                                    forces=[float(f) for f in force], physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self.steps += 1
        s0, s1 = p.getJointStates(self._robot, _JOINT_IDS, physicsClientId=cid)
        return np.array((s0[0], s1[0])), np.array((s0[1], s1[1]))

    # -- what pybullet's own dynamics say (for the model cross-check) --------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """pybullet's ``calculateMassMatrix`` at ``q``, ``(2, 2)``."""
        q = _pair(q, "q")
        return np.array(p.calculateMassMatrix(self._robot, list(q), physicsClientId=self._cid))

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """pybullet's ``calculateInverseDynamics``: ``M q'' + C q' + G``, ``(2,)``."""
        return np.array(p.calculateInverseDynamics(
            self._robot, list(_pair(q, "q")), list(_pair(dq, "dq")), list(_pair(ddq, "ddq")),
            physicsClientId=self._cid))

    def link_tip(self, link: int) -> np.ndarray:
        """World position of the far end of link ``link`` (1 or 2) at the current state."""
        if link not in (1, 2):
            raise ValueError(f"link must be 1 or 2, got {link!r}")
        length = self.model.l1 if link == 1 else self.model.l2
        ls = p.getLinkState(self._robot, link - 1, computeForwardKinematics=True,
                            physicsClientId=self._cid)
        pos, orn = ls[4], ls[5]
        tip, _ = p.multiplyTransforms(pos, orn, (length, 0.0, 0.0), (0, 0, 0, 1))
        return np.array(tip)



def _display_problem() -> str:
    """Why no X display can be opened ('' if one can): checked before pybullet tries."""
    if not os.environ.get("DISPLAY"):
        return "DISPLAY is not set"
    try:
        import ctypes
        import ctypes.util

        name = ctypes.util.find_library("X11")
        if name is None:
            return "libX11 is not installed"
        x11 = ctypes.CDLL(name)
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        display = x11.XOpenDisplay(None)
        if not display:
            return f"cannot open display {os.environ['DISPLAY']!r}"
        x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        x11.XCloseDisplay(display)
    except OSError as exc:
        return f"libX11: {exc}"
    return ""


def _pair(value, what: str) -> tuple[float, float]:
    vals = tuple(float(v) for v in np.asarray(value, dtype=float).reshape(-1))
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what} needs 2 finite values, got {np.asarray(value).tolist()!r}")
    return vals
