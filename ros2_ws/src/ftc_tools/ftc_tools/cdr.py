"""Fast CDR decoding of the system's high-rate message types into numpy.

A 20 s run holds about 20,000 messages on each of ``/joint_states``, ``/clock``,
the commands and the diagnostics. The generic decoder (``mcap_ros2``, built
from the schema in the bag) or ``rclpy.serialization`` take 50 us and more per
diagnostics message, because they build one Python object per layout
dimension; these readers take the few fields the analysis needs straight
out of the buffer. They follow the OMG CDR (XCDR1) rules that ROS 2 uses:
a 4-byte encapsulation header (``00 01`` = little endian), then each
primitive aligned to its size, counted from the end of the header;
strings as ``uint32`` length (with the NUL) and bytes; sequences as
``uint32`` count and elements. Tests compare every reader with
``mcap_ros2``'s decoder on messages serialised by rclpy.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["CdrError", "decode_float64_multiarray", "decode_joint_state", "decode_time_msg",
           "decode_string"]

_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")
_U32U32 = struct.Struct("<II")


class CdrError(ValueError):
    """A buffer that is not the CDR of the expected type."""


class _Cursor:
    __slots__ = ("buf", "pos", "big")

    def __init__(self, buf):
        if len(buf) < 4:
            raise CdrError(f"buffer of {len(buf)} bytes has no CDR header")
        kind = buf[1]
        if buf[0] != 0 or kind not in (0, 1):
            raise CdrError(f"unsupported CDR encapsulation {bytes(buf[:2]).hex()}")
        if kind == 0:
            raise CdrError("big-endian CDR is not supported")
        self.buf = buf
        self.pos = 4

    def align(self, n: int) -> None:
        off = (self.pos - 4) % n
        if off:
            self.pos += n - off

    def u32(self) -> int:
        self.align(4)
        try:
            (v,) = _U32.unpack_from(self.buf, self.pos)
        except struct.error:
            raise CdrError(f"buffer ends at byte {self.pos}") from None
        self.pos += 4
        return v

    def time(self) -> tuple[int, int]:
        self.align(4)
        try:
            sec, nsec = _I32U32.unpack_from(self.buf, self.pos)
        except struct.error:
            raise CdrError(f"buffer ends at byte {self.pos}") from None
        self.pos += 8
        return sec, nsec

    def string(self) -> str:
        n = self.u32()
        end = self.pos + n
        if end > len(self.buf):
            raise CdrError(f"string of {n} bytes runs past the buffer end")
        raw = bytes(self.buf[self.pos:end])
        self.pos = end
        return raw[:-1].decode("utf-8") if n else ""

    def f64_seq(self) -> np.ndarray:
        n = self.u32()
        if n == 0:
            return np.zeros(0)
        self.align(8)
        end = self.pos + 8 * n
        if end > len(self.buf):
            raise CdrError(f"float64 sequence of {n} runs past the buffer end")
        out = np.frombuffer(self.buf, dtype="<f8", count=n, offset=self.pos)
        self.pos = end
        return out


def decode_float64_multiarray(buf) -> tuple[list[tuple[str, int, int]], int, np.ndarray]:
    """``std_msgs/Float64MultiArray`` -> (dims as (label, size, stride), data_offset, data)."""
    c = _Cursor(buf)
    dims = []
    for _ in range(c.u32()):
        label = c.string()
        c.align(4)
        try:
            size, stride = _U32U32.unpack_from(c.buf, c.pos)
        except struct.error:
            raise CdrError(f"buffer ends at byte {c.pos}") from None
        c.pos += 8
        dims.append((label, size, stride))
    data_offset = c.u32()
    return dims, data_offset, c.f64_seq()


def decode_joint_state(buf) -> tuple[int, int, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``sensor_msgs/JointState`` -> (sec, nanosec, names, position, velocity, effort)."""
    c = _Cursor(buf)
    sec, nsec = c.time()
    c.string()  # frame_id
    names = [c.string() for _ in range(c.u32())]
    return sec, nsec, names, c.f64_seq(), c.f64_seq(), c.f64_seq()


def decode_time_msg(buf) -> tuple[int, int]:
    """A message that starts with a ``builtin_interfaces/Time`` (``rosgraph_msgs/Clock``)."""
    return _Cursor(buf).time()


def decode_string(buf) -> str:
    """``std_msgs/String`` -> its text."""
    return _Cursor(buf).string()
