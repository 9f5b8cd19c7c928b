"""A ``sensor_msgs/JointState`` message -> the control loop's inputs ``(t, q, dq, effort)``.

The message path of the controller's ``/joint_states`` callback (the raw
bytes of the ordinary state take ``ftc_msgs_py.cdr.JointStateReader``
instead, which decides exactly as the fast path here).
"""

from __future__ import annotations

import math

from ftc_msgs_py.convert import joint_state_arrays, stamp_to_sec

__all__ = ["state_from_message", "take_queued"]


def state_from_message(msg, joints: tuple) -> tuple[float, list, list, list | None]:
    """``(t, q, dq, effort)`` of ``msg`` in the order of ``joints``; ``effort`` (the applied
    torque, option applied_torque; the loop checks it) ``None`` when absent.

    Fast path: the names exactly in the order of ``joints`` (what the simulator
    and joint_state_broadcaster send), lengths right, every value finite.
    Anything else (another order, missing, extra, duplicated, non-finite)
    goes through ``ftc_msgs_py.convert.joint_state_arrays``, which raises
    ``JointStateError`` naming what is wrong.
    """
    pos, vel, name = msg.position, msg.velocity, msg.name
    if (len(name) == len(joints) and len(pos) == len(joints) and len(vel) == len(joints)
            and tuple(name) == joints and all(map(math.isfinite, pos))
            and all(map(math.isfinite, vel))):
        effort = msg.effort
        return (stamp_to_sec(msg.header.stamp), list(pos), list(vel),   # plain floats
                list(effort) if len(effort) == len(joints) else None)
    t, q, dq = joint_state_arrays(msg, joints)
    # the names are now known complete and unique: the effort follows them
    effort = ([msg.effort[list(name).index(j)] for j in joints]
              if len(msg.effort) == len(name) else None)
    return t, q, dq, effort


def take_queued(sub):
    """The next serialised message waiting in the queue of ``sub`` (a raw subscription), or None.

    The controller's callback reads its queue to the end (``qos.drained_profile``);
    an empty take costs about 1 us here.
    """
    handle = sub.handle
    with handle:
        got = handle.take_message(sub.msg_type, True)
    return None if got is None else got[0]
