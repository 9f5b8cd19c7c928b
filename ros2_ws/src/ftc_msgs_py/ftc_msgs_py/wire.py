"""Reading a serialised ``sensor_msgs/JointState`` (CDR) without building the Python message.

rclpy's take of a ``JointState`` deserialises it and then builds the Python
message (header, the list of name strings, three ``array.array``): 35 us in
a tight loop here (``deserialize_message``), several times that once per
millisecond with cold caches. A subscription made with ``raw=True`` hands
the callback the CDR bytes instead; :class:`JointStateReader` reads the
stamp, positions and velocities straight from them when the message is the
ordinary one (the names exactly ``joints`` in that order, ``len(joints)``
positions and velocities, all finite) and returns ``None`` for anything
else, so that the caller deserialises and takes its full path (matching by
name, error messages). It decides exactly what the controller's fast path
on the Python message decides (``ftc_controller.node.ControllerNode.compute``).

Layout read (plain CDR, little endian, as Fast DDS writes it; offsets and
alignment counted from the end of the 4-byte encapsulation header):
``header.stamp.sec`` int32, ``nanosec`` uint32, ``frame_id`` (uint32 length
with the NUL, bytes), ``name`` (uint32 count; per name: 4-aligned uint32
length, bytes with the NUL), ``position`` and ``velocity`` (4-aligned uint32
count, 8-aligned doubles), ``effort`` (the same; optional: kept in
``JointStateReader.effort`` when it holds ``len(joints)`` finite values,
``None`` otherwise, never a reason to refuse). Padding bytes may hold
anything and are never compared. Another encapsulation (big endian, XCDR2)
gives ``None``.
"""

from __future__ import annotations

import math
import struct

__all__ = ["JointStateReader", "CDR_LE"]

#: encapsulation of plain little-endian CDR (the first two bytes; the options follow)
CDR_LE = b"\x00\x01"
_ORIGIN = 4                                       # alignment is relative to the end of the header
_U32 = struct.Struct("<I").unpack_from
_STAMP = struct.Struct("<iI").unpack_from


class JointStateReader:
    """``read(raw)`` -> ``(t, position, velocity)`` (tuples of floats) or ``None``; see the module."""

    def __init__(self, joints):
        self.joints = tuple(joints)
        if not self.joints:
            raise ValueError("JointStateReader: joints is empty")
        self._n = len(self.joints)
        # each name as CDR writes it: its length (with the NUL) and its bytes (with the NUL)
        self._names = tuple((len(b), b) for b in (j.encode("utf-8") + b"\0" for j in self.joints))
        self._doubles = struct.Struct(f"<{self._n}d").unpack_from
        #: the ``effort`` of the last message :meth:`read` accepted (``n`` finite floats) or None
        self.effort = None

    def read(self, raw: bytes):
        """The stamp [s], positions and velocities of ``raw``, or ``None`` (take the full path)."""
        try:
            return self._read(raw)
        except (struct.error, IndexError):           # truncated: let the full path say why
            return None

    def _read(self, raw: bytes):
        if raw[:2] != CDR_LE:
            return None
        n = self._n
        sec, nanosec = _STAMP(raw, 4)
        p = 16 + _U32(raw, 12)[0]                     # past frame_id
        p += -p % 4
        if _U32(raw, p)[0] != n:
            return None
        p += 4
        for size, name in self._names:
            p += -p % 4
            if _U32(raw, p)[0] != size or raw[p + 4:p + 4 + size] != name:
                return None
            p += 4 + size
        pos, p = self._array(raw, p)
        if pos is None:
            return None
        vel, p = self._array(raw, p)
        if vel is None:
            return None
        # effort is optional (a robot may send none; a bad one must not drop the state)
        self.effort, _ = self._array(raw, p)
        return sec + nanosec * 1e-9, pos, vel

    def _array(self, raw: bytes, p: int):
        """The sequence of doubles after offset ``p``: ``(values, end)``.

        ``values`` is ``None`` when its count is not ``n``, the bytes end early
        or a value is not finite (never raises: the optional ``effort`` must not
        make :meth:`read` refuse a message).
        """
        n = self._n
        p += -p % 4
        if p + 4 > len(raw) or _U32(raw, p)[0] != n:
            return None, p
        p += 4
        p += -(p - _ORIGIN) % 8
        if p + 8 * n > len(raw):
            return None, p
        v = self._doubles(raw, p)
        return (v if all(map(math.isfinite, v)) else None), p + 8 * n
