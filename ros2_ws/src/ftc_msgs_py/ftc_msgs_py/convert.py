"""Conversions between the system's messages and numpy arrays.

Reused message objects are refilled in place on the 1 kHz path (building a
JointState costs 6-7 us, refilling one under 1 us: shared/dds/README.md).
"""

from __future__ import annotations

import array
import math

import numpy as np

__all__ = [
    "stamp_to_sec", "sec_to_stamp", "make_joint_state", "fill_joint_state",
    "joint_state_arrays", "JointStateError", "make_command", "fill_command",
    "command_array",
]


class JointStateError(ValueError):
    """A JointState that cannot be used; the message says what and why."""


def stamp_to_sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float, stamp) -> None:
    """Write ``t`` seconds into a ``builtin_interfaces/Time`` in place."""
    ns = int(round(t * 1e9))
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def make_joint_state(joints):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = list(joints)
    n = len(joints)
    msg.position = [0.0] * n
    msg.velocity = [0.0] * n
    msg.effort = [0.0] * n
    return msg


def fill_joint_state(msg, t: float, q, dq, effort) -> None:
    """Refill a JointState made by :func:`make_joint_state`."""
    sec_to_stamp(t, msg.header.stamp)
    msg.position = array.array("d", q)
    msg.velocity = array.array("d", dq)
    msg.effort = array.array("d", effort)


def joint_state_arrays(msg, joints) -> tuple[float, np.ndarray, np.ndarray]:
    """``(t, q, dq)`` of ``msg`` in the order of ``joints``, matched by name.

    Raises :class:`JointStateError` naming the problem: missing, extra or
    duplicated names, lengths that do not match, non-finite values.
    """
    names = list(msg.name)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise JointStateError(f"duplicated joint names {dup}")
    missing = [j for j in joints if j not in names]
    if missing:
        raise JointStateError(f"missing joints {missing} (got {names})")
    extra = [n for n in names if n not in joints]
    if extra:
        raise JointStateError(f"unknown joints {extra} (expected {list(joints)})")
    if len(msg.position) != len(names) or len(msg.velocity) != len(names):
        raise JointStateError(f"{len(names)} names but {len(msg.position)} positions and "
                              f"{len(msg.velocity)} velocities")
    index = [names.index(j) for j in joints]
    q = np.asarray(msg.position, dtype=float)[index]
    dq = np.asarray(msg.velocity, dtype=float)[index]
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise JointStateError(f"non-finite value in position {q.tolist()} or velocity {dq.tolist()}")
    t = stamp_to_sec(msg.header.stamp)
    if not math.isfinite(t):
        raise JointStateError(f"non-finite stamp {t}")
    return t, q, dq


def make_command(n: int):
    from std_msgs.msg import Float64MultiArray

    msg = Float64MultiArray()
    msg.data = [0.0] * n
    return msg


def fill_command(msg, tau) -> None:
    msg.data = array.array("d", tau)


def command_array(msg, n: int) -> np.ndarray:
    """Torques of a command; ``ValueError`` for a wrong length or a non-finite value."""
    data = np.asarray(msg.data, dtype=float)
    if data.shape != (n,):
        raise ValueError(f"command has {data.size} values, expected {n}")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"non-finite value in command {data.tolist()}")
    return data
