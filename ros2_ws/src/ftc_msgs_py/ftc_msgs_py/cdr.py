"""The CDR codec of the messages on the loop: JointState, Float64MultiArray, Clock (and String).

One place that knows the bytes (XCDR1, plain little-endian CDR as Fast DDS
writes it): a 4-byte encapsulation header (``00 01 00 00``), then each
primitive aligned to its size counted from the end of that header; a string
is a ``uint32`` length (with the NUL) and its bytes with the NUL; a sequence
a ``uint32`` count then its elements (an empty sequence of doubles adds no
padding). The tests check every encoder and decoder against rclpy's own
``serialize_message`` / ``deserialize_message`` on random messages.

What uses what:

- encoders :func:`encode_joint_state`, :func:`encode_float64_multiarray`,
  :func:`encode_clock` (ROS-free), and the *refilled in place* forms the
  1 kHz publishers use (rclpy publishes ``bytes`` as they are, sparing its
  per-call conversion of the Python message): :class:`JointStateWire` and
  :class:`ClockWire` (the simulator), :class:`Float64ArrayWire` (the
  controller's command and diagnostics: ``values`` is a float64 view of the
  ``data`` inside the serialised bytes);
- the raw-bytes fast paths of the subscribers: :class:`JointStateReader`
  (the controller's ``/joint_states`` callback; ``None`` sends the caller to
  the full message path) and :func:`read_clock` (its ``/clock`` callback);
- decoders into numpy for the bag reader (a 20 s run holds ~20,000
  messages per topic; the generic decoders take 50 us and more per
  diagnostics message): :func:`decode_joint_state`,
  :func:`decode_float64_multiarray`, :func:`decode_time_msg`,
  :func:`decode_string`. They raise :class:`CdrError` on a buffer that is
  not the CDR of the expected type.
"""

from __future__ import annotations

import math
import struct

import numpy as np

__all__ = ["CDR_LE", "CdrError", "stamp_of", "encode_joint_state", "encode_float64_multiarray",
           "encode_clock", "JointStateWire", "ClockWire", "Float64ArrayWire", "JointStateReader",
           "read_clock", "decode_joint_state", "decode_float64_multiarray", "decode_time_msg",
           "decode_string"]

#: encapsulation of plain little-endian CDR (the first two bytes; the options follow)
CDR_LE = b"\x00\x01"
_HEADER = CDR_LE + b"\x00\x00"
_ORIGIN = 4                                       # alignment is relative to the end of the header
_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")
_U32U32 = struct.Struct("<II")
_F64 = struct.Struct("<d")


class CdrError(ValueError):
    """A buffer that is not the CDR of the expected type."""


def stamp_of(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``t`` seconds (the rounding of ``ftc_msgs_py.convert.sec_to_stamp``)."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)


# -- encoding ------------------------------------------------------------------------------------

class _Writer:
    """Appends CDR primitives to a buffer; the offsets of what it wrote are kept by the caller."""

    def __init__(self):
        self.buf = bytearray(_HEADER)

    def align(self, n: int) -> None:
        self.buf += bytes(-(len(self.buf) - _ORIGIN) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def time(self, sec: int, nanosec: int) -> int:
        self.align(4)
        at = len(self.buf)
        self.buf += _I32U32.pack(sec, nanosec)
        return at

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\0"
        self.u32(len(raw))
        self.buf += raw

    def f64_seq(self, values) -> int:
        """Write a sequence of doubles; the offset of its first double."""
        values = [float(v) for v in values]
        self.u32(len(values))
        if values:
            self.align(8)
        at = len(self.buf)
        self.buf += struct.pack(f"<{len(values)}d", *values)
        return at


def _joint_state(sec, nanosec, names, position, velocity, effort, frame_id):
    w = _Writer()
    stamp_at = w.time(sec, nanosec)
    w.string(frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    offsets = (w.f64_seq(position), w.f64_seq(velocity), w.f64_seq(effort))
    return w.buf, stamp_at, offsets


def encode_joint_state(sec: int, nanosec: int, names, position, velocity, effort=(),
                       frame_id: str = "") -> bytes:
    """The CDR of a ``sensor_msgs/JointState``."""
    return bytes(_joint_state(sec, nanosec, names, position, velocity, effort, frame_id)[0])


def _float64_multiarray(data, dims, data_offset):
    w = _Writer()
    w.u32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.u32(size)
        w.u32(stride)
    w.u32(data_offset)
    return w.buf, w.f64_seq(data)


def encode_float64_multiarray(data, dims=(), data_offset: int = 0) -> bytes:
    """The CDR of a ``std_msgs/Float64MultiArray``; ``dims`` as ``(label, size, stride)``."""
    return bytes(_float64_multiarray(data, dims, data_offset)[0])


def encode_clock(sec: int, nanosec: int) -> bytes:
    """The CDR of a ``rosgraph_msgs/Clock``."""
    w = _Writer()
    w.time(sec, nanosec)
    return bytes(w.buf)


class JointStateWire:
    """A ``sensor_msgs/JointState`` for ``joints``, refilled in place.

    With fixed names the layout is fixed: the message is encoded once and
    :meth:`fill` only overwrites the stamp and the doubles. ``frame_id``
    (default empty): the publisher's source id (``ftc_msgs_py.source_lock``).
    """

    def __init__(self, joints, frame_id: str = ""):
        self.joints = tuple(joints)
        if not self.joints:
            raise ValueError("JointStateWire: joints is empty")
        n = self._n = len(self.joints)
        zero = [0.0] * n
        self._buf, self._stamp, (p, v, e) = _joint_state(0, 0, self.joints, zero, zero, zero, frame_id)
        self._offsets = [p + 8 * j for j in range(n)] + [v + 8 * j for j in range(n)] + [
            e + 8 * j for j in range(n)]
        self._pack = _F64.pack_into

    def fill(self, t: float, q, dq, effort) -> bytes:
        """The serialised JointState at sim time ``t`` (``stamp_of`` rounding)."""
        buf = self._buf
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        _I32U32.pack_into(buf, self._stamp, sec, nsec)
        pack, offs, n = self._pack, self._offsets, self._n
        for j in range(n):
            pack(buf, offs[j], q[j])
            pack(buf, offs[n + j], dq[j])
            pack(buf, offs[2 * n + j], effort[j])
        return bytes(buf)


class ClockWire:
    """A ``rosgraph_msgs/Clock``, refilled in place; :meth:`fill` -> bytes."""

    def __init__(self):
        self._buf = bytearray(encode_clock(0, 0))

    def fill(self, t: float) -> bytes:
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        _I32U32.pack_into(self._buf, _ORIGIN, sec, nsec)
        return bytes(self._buf)


class Float64ArrayWire:
    """A ``std_msgs/Float64MultiArray`` of ``n`` doubles kept serialised, ``data`` writable in place.

    For the diagnostics rclpy's conversion of the 30 labelled layout
    dimensions costs about 20 us per publish; here the layout is encoded once
    and ``values`` (float64, initially NaN) is a view of the data inside the
    bytes: write it, then publish :meth:`wire`. ``layout``: anything with
    ``dim`` (items with ``label``, ``size``, ``stride``) and ``data_offset``
    (a ``std_msgs/MultiArrayLayout``), or ``None`` for an empty one.
    """

    def __init__(self, n: int, layout=None):
        dims = [] if layout is None else [(d.label, int(d.size), int(d.stride)) for d in layout.dim]
        offset = 0 if layout is None else int(layout.data_offset)
        raw, at = _float64_multiarray([0.0] * n, dims, offset)
        pad = (-at) % 8                                  # align the doubles in memory
        self._buf = bytearray(pad) + raw
        self._view = memoryview(self._buf)[pad:]
        self.values = np.frombuffer(self._buf, dtype=np.float64, count=n, offset=pad + at)
        self.values[:] = math.nan

    def wire(self) -> bytes:
        """The serialised message as it is now (a copy of a few hundred bytes)."""
        return bytes(self._view)


# -- raw-bytes fast paths of the subscribers ------------------------------------------------------

class JointStateReader:
    """``read(raw)`` -> ``(t, position, velocity)`` (tuples of floats) or ``None``.

    Reads the stamp, positions and velocities straight from the CDR of the
    ordinary state: the names exactly ``joints`` in that order, ``len(joints)``
    positions and velocities, all finite. Anything else (another order or
    encapsulation, missing or non-finite values, truncated bytes) gives
    ``None``, so that the caller deserialises and takes its full path
    (matching by name, error messages): it decides exactly what the
    controller's fast path on the Python message decides. ``effort`` is
    optional: kept in :attr:`effort` when it holds ``len(joints)`` finite
    values, ``None`` otherwise, never a reason to refuse. Padding bytes are
    never compared.
    """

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
        #: the ``header.frame_id`` bytes of the last message :meth:`read` accepted (its source id,
        #: ``ftc_msgs_py.source_lock``)
        self.source = b""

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
        sec, nanosec = _I32U32.unpack_from(raw, 4)
        flen = _U32.unpack_from(raw, 12)[0]
        p = 16 + flen                                 # past frame_id
        p += -p % 4
        if _U32.unpack_from(raw, p)[0] != n:
            return None
        p += 4
        for size, name in self._names:
            p += -p % 4
            if _U32.unpack_from(raw, p)[0] != size or raw[p + 4:p + 4 + size] != name:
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
        self.source = raw[16:15 + flen] if flen else b""
        return sec + nanosec * 1e-9, pos, vel

    def _array(self, raw: bytes, p: int):
        """The ``n`` doubles after offset ``p``, or ``None``: ``(values, end)``; never raises."""
        n = self._n
        p += -p % 4
        if p + 4 > len(raw) or _U32.unpack_from(raw, p)[0] != n:
            return None, p
        p += 4
        p += -(p - _ORIGIN) % 8
        if p + 8 * n > len(raw):
            return None, p
        v = self._doubles(raw, p)
        return (v if all(map(math.isfinite, v)) else None), p + 8 * n


def read_clock(raw: bytes):
    """``(sec, nanosec)`` of a serialised ``rosgraph_msgs/Clock``, or ``None`` (deserialise it)."""
    if raw[:2] == CDR_LE and len(raw) >= 12:
        return _I32U32.unpack_from(raw, 4)
    return None


# -- decoding into numpy (the bag reader) ---------------------------------------------------------

class _Cursor:
    __slots__ = ("buf", "pos")

    def __init__(self, buf):
        if len(buf) < 4:
            raise CdrError(f"buffer of {len(buf)} bytes has no CDR header")
        kind = buf[1]
        if buf[0] != 0 or kind not in (0, 1):
            raise CdrError(f"unsupported CDR encapsulation {bytes(buf[:2]).hex()}")
        if kind == 0:
            raise CdrError("big-endian CDR is not supported")
        self.buf = buf
        self.pos = _ORIGIN

    def align(self, n: int) -> None:
        self.pos += -(self.pos - _ORIGIN) % n

    def unpack(self, st: struct.Struct, align: int):
        self.align(align)
        try:
            v = st.unpack_from(self.buf, self.pos)
        except struct.error:
            raise CdrError(f"buffer ends at byte {self.pos}") from None
        self.pos += st.size
        return v

    def u32(self) -> int:
        return self.unpack(_U32, 4)[0]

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
        size, stride = c.unpack(_U32U32, 4)
        dims.append((label, size, stride))
    data_offset = c.u32()
    return dims, data_offset, c.f64_seq()


def decode_joint_state(buf) -> tuple[int, int, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``sensor_msgs/JointState`` -> (sec, nanosec, names, position, velocity, effort)."""
    c = _Cursor(buf)
    sec, nsec = c.unpack(_I32U32, 4)
    c.string()  # frame_id
    names = [c.string() for _ in range(c.u32())]
    return sec, nsec, names, c.f64_seq(), c.f64_seq(), c.f64_seq()


def decode_time_msg(buf) -> tuple[int, int]:
    """A message that starts with a ``builtin_interfaces/Time`` (``rosgraph_msgs/Clock``)."""
    return _Cursor(buf).unpack(_I32U32, 4)


def decode_string(buf) -> str:
    """``std_msgs/String`` -> its text."""
    return _Cursor(buf).string()
