"""The kinematic tree of a URDF: each joint's transform, parent link to child link, at ``q``.

What robot_state_publisher computes for ``/tf`` from ``/joint_states``, in
numpy, for a viewer to draw the arm (``ftc_tools.live_frames``): a URDF
joint places its child link in its parent link's frame by

    T_parent_child(q) = T_origin * T_motion(q)

with ``T_origin`` the joint's ``<origin xyz rpy>`` (roll, pitch, yaw about the
fixed x, y, z axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, as the URDF
specification defines it) and ``T_motion`` a rotation by ``q`` about the
joint's ``<axis>`` (``revolute``, ``continuous``), a translation by ``q`` along
it (``prismatic``), or none (``fixed``, and ``floating``/``planar``, which have
no single ``q``). A joint without a position is at ``q = 0``, where
``arm_sim`` locks the joints it does not control.

Rotations are unit quaternions ``(x, y, z, w)``, the order of
``geometry_msgs/Quaternion`` and ``foxglove.Quaternion``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .robot_files import urdf_root

__all__ = ["JointFrame", "Transform", "KinematicTree", "rpy_quaternion", "quaternion_multiply"]

_MOVING = ("revolute", "continuous", "prismatic")


def quaternion_multiply(a, b) -> np.ndarray:
    """The Hamilton product ``a b`` of quaternions ``(x, y, z, w)``: rotation ``b``, then ``a``.

    >>> quaternion_multiply([0, 0, 0, 1], [1, 0, 0, 0]).tolist()
    [1.0, 0.0, 0.0, 0.0]
    """
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The quaternion ``(x, y, z, w)`` of URDF's ``rpy``: ``Rz(yaw) Ry(pitch) Rx(roll)``.

    >>> [round(float(v), 6) for v in rpy_quaternion(0.0, 0.0, math.pi / 2)]
    [0.0, 0.0, 0.707107, 0.707107]
    """
    def axis(i, angle):
        q = np.zeros(4)
        q[i], q[3] = math.sin(angle / 2), math.cos(angle / 2)
        return q

    return quaternion_multiply(axis(2, yaw), quaternion_multiply(axis(1, pitch), axis(0, roll)))


@dataclass(frozen=True)
class JointFrame:
    """One URDF joint: its links, ``<origin>`` (translation, quaternion) and unit ``<axis>``."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple
    quaternion: tuple
    axis: tuple


@dataclass(frozen=True)
class Transform:
    """The child link's frame in the parent link's: ``translation`` [m], ``rotation`` (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple
    rotation: tuple


def _vector(elem, key: str, default, where: str) -> tuple:
    text = default if elem is None or elem.get(key) is None else elem.get(key)
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise ValueError(f"{where}: {key}={text!r} is not three numbers") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{where}: {key}={text!r} is not three finite numbers")
    return values


class KinematicTree:
    """The joints of a URDF document as a tree of link frames (module doc).

    Parameters
    ----------
    urdf : str
        The URDF text (a ``robot_description``).

    Raises
    ------
    ValueError
        Not a URDF, a joint without name, type or links, an origin or axis that
        is not three finite numbers, a zero axis of a moving joint, a link with
        two parents; the message names the joint and the value.

    Examples
    --------
    >>> tree = KinematicTree('''<robot name="r"><link name="a"/><link name="b"/>
    ...   <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    ...   <origin xyz="0 0 1"/><axis xyz="0 0 1"/></joint></robot>''')
    >>> tree.root, tree.links, tree.movable
    ('a', ('a', 'b'), ('j',))
    >>> t = tree.transforms({"j": math.pi / 2})[0]
    >>> t.parent, t.child, t.translation, [round(v, 6) for v in t.rotation]
    ('a', 'b', (0.0, 0.0, 1.0), [0.0, 0.0, 0.707107, 0.707107])
    """

    def __init__(self, urdf: str):
        root = urdf_root(urdf)
        joints, parent_of = [], {}
        for j in root.findall("joint"):
            name, kind = j.get("name"), j.get("type")
            parent, child = j.find("parent"), j.find("child")
            parent = None if parent is None else parent.get("link")
            child = None if child is None else child.get("link")
            if not (name and kind and parent and child):
                raise ValueError(f"URDF joint {name!r}: needs a name, a type, a parent and a child link")
            if child in parent_of:
                raise ValueError(f"URDF joint {name!r}: link {child!r} already has the parent "
                                 f"{parent_of[child]!r}")
            parent_of[child] = parent
            where = f"URDF joint {name!r}"
            origin = j.find("origin")
            xyz = _vector(origin, "xyz", "0 0 0", where + " origin")
            rpy = _vector(origin, "rpy", "0 0 0", where + " origin")
            axis = np.array(_vector(j.find("axis"), "xyz", "1 0 0", where + " axis"))
            norm = float(np.linalg.norm(axis))
            if kind in _MOVING and norm == 0.0:
                raise ValueError(f"{where}: axis xyz is zero")
            axis = axis / norm if norm > 0.0 else axis
            joints.append(JointFrame(name, kind, parent, child, xyz, tuple(rpy_quaternion(*rpy)),
                                     tuple(float(v) for v in axis)))
        links = [ln.get("name") for ln in root.findall("link") if ln.get("name")]
        for j in joints:   # a link named by a joint only (no <link> element) is still a frame
            for ln in (j.parent, j.child):
                if ln not in links:
                    links.append(ln)
        roots = [ln for ln in links if ln not in parent_of]
        if len(roots) != 1:
            raise ValueError(f"robot description has {len(roots)} root links {roots[:5]!r}, not one")
        self.joints: tuple[JointFrame, ...] = tuple(joints)
        self.links: tuple[str, ...] = tuple(links)
        self.root: str = roots[0]
        self.movable: tuple[str, ...] = tuple(j.name for j in joints if j.type in _MOVING)

    def transforms(self, positions: dict) -> list[Transform]:
        """Every joint's :class:`Transform` at ``positions`` (joint name -> ``q``; absent: 0).

        A non-finite position is taken as 0, so a viewer never gets a broken frame.
        """
        out = []
        for j in self.joints:
            q = float(positions.get(j.name, 0.0)) if j.type in _MOVING else 0.0
            q = q if math.isfinite(q) else 0.0
            xyz, rot = j.xyz, j.quaternion
            if j.type in ("revolute", "continuous") and q != 0.0:
                s = math.sin(q / 2)
                rot = tuple(quaternion_multiply(rot, (j.axis[0] * s, j.axis[1] * s, j.axis[2] * s,
                                                      math.cos(q / 2))))
            elif j.type == "prismatic" and q != 0.0:
                xyz = tuple(np.asarray(xyz) + _rotate(rot, np.asarray(j.axis) * q))
            out.append(Transform(j.parent, j.child, tuple(float(v) for v in xyz),
                                 tuple(float(v) for v in rot)))
        return out


def _rotate(quat, v) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``quat`` (x, y, z, w)."""
    u, w = np.asarray(quat[:3], dtype=float), float(quat[3])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)
