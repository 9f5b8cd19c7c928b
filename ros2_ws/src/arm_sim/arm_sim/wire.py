"""JointState and Clock kept serialized (CDR) and refilled in place, for the 1 kHz path.

rclpy's ``publish(msg)`` converts the Python message to its C form on every call
(the ``name`` strings included); ``publish(bytes)`` hands serialized bytes to the
middleware as they are. With fixed joint names the JointState's CDR layout is
fixed, so the message is serialized once (from
:func:`ftc_msgs_py.convert.make_joint_state`) and each step only overwrites
the stamp and the doubles. Offsets are found by serializing sentinel values,
and the constructor checks a refilled buffer against
:func:`ftc_msgs_py.convert.fill_joint_state` through ``deserialize_message``,
so a layout it does not understand raises rather than publishing garbage.
"""

from __future__ import annotations

import struct

from rclpy.serialization import deserialize_message, serialize_message

from ftc_msgs_py import convert

__all__ = ["JointStateWire", "ClockWire", "WireError"]

_SEC, _NSEC = 1_234_567_891, 987_654_321   # sentinel stamp (distinct byte patterns)


class WireError(RuntimeError):
    """The serialized layout is not the one expected (the sentinels were not found once)."""


def _find_once(buf: bytes, pattern: bytes, what: str) -> int:
    i = buf.find(pattern)
    if i < 0 or buf.find(pattern, i + 1) >= 0:
        raise WireError(f"cannot locate {what} in the serialized message")
    return i


def _stamp_offsets(buf: bytes) -> tuple[int, int]:
    return (_find_once(buf, struct.pack("<i", _SEC), "stamp.sec"),
            _find_once(buf, struct.pack("<I", _NSEC), "stamp.nanosec"))


class JointStateWire:
    """A ``sensor_msgs/JointState`` for ``joints``, serialized once; :meth:`fill` -> bytes."""

    def __init__(self, joints):
        from sensor_msgs.msg import JointState

        self.joints = tuple(joints)
        n = len(self.joints)
        msg = convert.make_joint_state(self.joints)
        # sentinels: 1000 + 3 * joint + field, all distinct doubles
        sentinel = [[1000.0 + 3 * j + f for j in range(n)] for f in range(3)]
        convert.fill_joint_state(msg, 0.0, *sentinel)
        msg.header.stamp.sec, msg.header.stamp.nanosec = _SEC, _NSEC
        raw = serialize_message(msg)
        self._sec, self._nsec = _stamp_offsets(raw)
        self._offsets = [_find_once(raw, struct.pack("<d", v), f"value {v}")
                         for f in range(3) for v in sentinel[f]]
        self._buf = bytearray(raw)
        self._n = n
        self._pack = struct.Struct("<d").pack_into
        # check against the message path on a state that is not the sentinel
        q = [0.1 * (j + 1) for j in range(n)]
        dq = [-0.2 * (j + 1) for j in range(n)]
        eff = [3.0 * (j + 1) for j in range(n)]
        ref = convert.make_joint_state(self.joints)
        convert.fill_joint_state(ref, 12.345678901, q, dq, eff)
        back = deserialize_message(self.fill(12.345678901, q, dq, eff), JointState)
        if (back.header.stamp.sec, back.header.stamp.nanosec) != (
                ref.header.stamp.sec, ref.header.stamp.nanosec) or list(back.name) != list(
                ref.name) or [list(back.position), list(back.velocity), list(back.effort)] != [
                list(ref.position), list(ref.velocity), list(ref.effort)]:
            raise WireError("a refilled JointState does not deserialize to the same message")

    def fill(self, t: float, q, dq, effort) -> bytes:
        """The serialized JointState at sim time ``t`` (same rounding as ``sec_to_stamp``)."""
        buf = self._buf
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        struct.pack_into("<i", buf, self._sec, sec)
        struct.pack_into("<I", buf, self._nsec, nsec)
        pack, offs, n = self._pack, self._offsets, self._n
        for j in range(n):
            pack(buf, offs[j], q[j])
            pack(buf, offs[n + j], dq[j])
            pack(buf, offs[2 * n + j], effort[j])
        return bytes(buf)


class ClockWire:
    """A ``rosgraph_msgs/Clock``, serialized once; :meth:`fill` -> bytes."""

    def __init__(self):
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = _SEC, _NSEC
        raw = serialize_message(msg)
        self._sec, self._nsec = _stamp_offsets(raw)
        self._buf = bytearray(raw)
        back = deserialize_message(self.fill(7.000000123), Clock)
        if (back.clock.sec, back.clock.nanosec) != (7, 123):
            raise WireError("a refilled Clock does not deserialize to the same message")

    def fill(self, t: float) -> bytes:
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        struct.pack_into("<i", self._buf, self._sec, sec)
        struct.pack_into("<I", self._buf, self._nsec, nsec)
        return bytes(self._buf)
