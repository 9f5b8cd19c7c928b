"""Load any URDF arm into pybullet so that pybullet's plant is the model's (system.md rules).

:func:`load_robot` applies, for any robot file, what :mod:`arm_sim.sim` does
for the two-link arm (system.md "pybullet facts"):

- ``useFixedBase=True, flags=URDF_USE_INERTIA_FROM_FILE`` (otherwise pybullet
  recomputes the inertias from the collision shapes);
- every link's damping removed (``linearDamping=0, angularDamping=0``) and
  every joint's ``jointDamping=0`` (the URDF's ``<dynamics damping>`` too):
  the model (:class:`arm_scenario.rigid_body.RigidBodyModel`) has none;
- the default velocity motors of the selected joints disabled (force 0, or
  kept as Coulomb friction of force ``f``); gravity ``-g`` along ``z``;
- the other movable joints (a gripper's fingers) put at 0 and held there by
  a velocity motor with target 0 and force :data:`LOCK_FORCE`, the
  counterpart of the model's joints locked at 0;
- torque limits from the URDF's effort limits unless set
  (:func:`torque_limits`).

The robot file is a path or a path inside pybullet_data
(:func:`arm_scenario.robot_files.resolve_robot_file`), or URDF text (a
``robot_description``), written to a temporary file that is removed once
loaded (meshes named relative to the original file are then not found:
harmless for the dynamics, which come from the ``<inertial>`` blocks).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet as p

from arm_scenario.robot_files import resolve_robot_file

__all__ = ["LoadedRobot", "load_robot", "torque_limits", "LOCK_FORCE"]

#: Maximum force [N or N m] of the motor holding a joint that is not controlled at 0.
LOCK_FORCE = 1e6
_MOVABLE = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)


@dataclass(frozen=True)
class LoadedRobot:
    """A robot in one pybullet client.

    Attributes
    ----------
    body : int
        pybullet body id.
    joints : tuple of str
        The controlled joints, in the order of ``q``.
    joint_ids : tuple of int
        Their pybullet joint indices.
    locked_ids : tuple of int
        The other movable joints, held at 0.
    effort : numpy.ndarray
        The URDF's effort limit per controlled joint (``inf`` when it names none).
    path : str
        The file pybullet loaded (``''`` for URDF text).
    urdf : str
        The URDF text (for ``/robot_description``).
    """

    body: int
    joints: tuple
    joint_ids: tuple
    locked_ids: tuple
    effort: np.ndarray
    path: str
    urdf: str

    def movable_q(self, q) -> list[float]:
        """``q`` of every movable joint in pybullet's order (the locked ones 0), as
        ``calculateMassMatrix`` and ``calculateInverseDynamics`` want it."""
        ids = sorted(self.joint_ids + self.locked_ids)
        where = {j: i for i, j in enumerate(ids)}
        out = [0.0] * len(ids)
        for j, v in zip(self.joint_ids, q):
            out[where[j]] = float(v)
        return out

    def controlled(self, full) -> np.ndarray:
        """The controlled joints' entries of a vector over every movable joint."""
        ids = sorted(self.joint_ids + self.locked_ids)
        return np.asarray(full, dtype=float)[[ids.index(j) for j in self.joint_ids]]


def _write_temp(text: str) -> str:
    fd, path = tempfile.mkstemp(prefix="arm_sim_", suffix=".urdf")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def load_robot(client: int, *, robot_file=None, urdf: str | None = None, joints=None,
               g: float = 9.81, friction=None, search_path=None) -> LoadedRobot:
    """Load a robot file or URDF text into pybullet client ``client`` by the rules above.

    Parameters
    ----------
    client : int
        pybullet physics client id.
    robot_file : str or os.PathLike, optional
        A path, or a path inside pybullet_data (``kuka_iiwa/model.urdf``).
    urdf : str, optional
        URDF text instead of ``robot_file`` (exactly one of the two).
    joints : sequence of str, optional
        The controlled joints by name; default every revolute (and
        continuous) joint in pybullet's order.
    g : float
        Gravity [m/s^2] along ``-z``.
    friction : sequence of float, optional
        Coulomb friction [N m] per controlled joint (default none).
    search_path : sequence of path, optional
        Directories for a relative ``robot_file`` (default pybullet_data's).

    Raises
    ------
    ValueError
        Naming the field: no or both sources, a missing file, an unknown,
        repeated or fixed joint, a friction list of the wrong length.
    RuntimeError
        pybullet cannot load the file.
    """
    if (robot_file is None) == (urdf is None):
        raise ValueError("load_robot needs exactly one of robot_file and urdf")
    if urdf is not None:
        path, text, temp = _write_temp(urdf), urdf, True
    else:
        resolved = resolve_robot_file(robot_file, search_path)
        path, text, temp = str(resolved), resolved.read_text(encoding="utf-8"), False
    try:
        body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=client)
    except p.error as exc:
        raise RuntimeError(f"pybullet could not load {path!r}: {exc}") from None
    finally:
        if temp:
            os.unlink(path)
    info = [p.getJointInfo(body, j, physicsClientId=client)
            for j in range(p.getNumJoints(body, physicsClientId=client))]
    by_name = {i[1].decode(): i for i in info}
    movable = [i[0] for i in info if i[2] in _MOVABLE]
    if joints is None:
        names = tuple(i[1].decode() for i in info if i[2] == p.JOINT_REVOLUTE)
    else:
        names = tuple(str(n) for n in joints)
        for n in names:
            if n not in by_name:
                raise ValueError(f"joints: no joint {n!r} in {path!r} (it has {sorted(by_name)!r})")
            if by_name[n][2] not in _MOVABLE:
                raise ValueError(f"joints: {n!r} is a fixed joint")
        if len(set(names)) != len(names):
            raise ValueError(f"joints: a name is repeated in {list(names)!r}")
    if not names:
        raise ValueError(f"{path!r} has no revolute joint to control")
    ids = tuple(by_name[n][0] for n in names)
    locked = tuple(j for j in movable if j not in ids)
    forces = [0.0] * len(ids) if friction is None else [float(f) for f in friction]
    if len(forces) != len(ids) or not all(math.isfinite(f) and f >= 0 for f in forces):
        raise ValueError(f"friction needs {len(ids)} finite values >= 0, got {friction!r}")
    for link in range(-1, len(info)):
        p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
    for j in range(len(info)):
        p.changeDynamics(body, j, jointDamping=0.0, physicsClientId=client)
    p.setJointMotorControlArray(body, ids, p.VELOCITY_CONTROL, targetVelocities=[0.0] * len(ids),
                                forces=forces, physicsClientId=client)
    for j in locked:
        p.resetJointState(body, j, 0.0, 0.0, physicsClientId=client)
    if locked:
        p.setJointMotorControlArray(body, locked, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(locked),
                                    forces=[LOCK_FORCE] * len(locked), physicsClientId=client)
    p.setGravity(0.0, 0.0, -float(g), physicsClientId=client)
    # pybullet reports a missing effort limit as 0 (URDF default): no limit
    effort = np.array([by_name[n][10] if by_name[n][10] > 0 else math.inf for n in names])
    return LoadedRobot(body, names, ids, locked, effort, "" if temp else path, text)


def torque_limits(configured, effort) -> np.ndarray:
    """The torque limit per joint: ``configured`` where set (a number for all joints or one
    per joint; ``None`` or ``nan`` entries unset), else the URDF's effort limit.

    Raises
    ------
    ValueError
        A configured value that is not positive, or a list of the wrong length.
    """
    effort = np.asarray(effort, dtype=float)
    if configured is None:
        return effort.copy()
    vals = np.broadcast_to(np.asarray(configured, dtype=float), effort.shape).copy() \
        if np.ndim(configured) == 0 else np.asarray(configured, dtype=float)
    if vals.shape != effort.shape:
        raise ValueError(f"torque_limit needs 1 or {effort.size} values, got {configured!r}")
    unset = np.isnan(vals)
    if np.any(vals[~unset] <= 0):
        raise ValueError(f"torque_limit must be > 0, got {configured!r}")
    return np.where(unset, effort, vals)
