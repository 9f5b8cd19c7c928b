"""The one CDR codec (ftc_msgs_py.cdr) against rclpy's own serialisation.

Encoders, decoders and the refilled-in-place wires give what rclpy's
``serialize_message`` / ``deserialize_message`` give, on random messages.
JointStateReader reads exactly the states the message path would take its fast path on.

Reference: rclpy's own ``serialize_message`` / ``deserialize_message`` (Fast DDS's CDR)
for every case; the reader must give the same stamp and the same doubles bit for bit,
or ``None`` whenever the controller's fast path on the deserialised message would not
apply (``ftc_controller.node.ControllerNode.compute``: names exactly ``joints`` in
order, as many positions and velocities, all finite).
"""

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ftc_msgs_py import cdr, convert
from ftc_msgs_py.convert import sec_to_stamp, stamp_to_sec
from ftc_msgs_py.cdr import JointStateReader

JOINTS = ("joint1", "joint2")


def _raw(names, pos, vel, effort=(), t=12.345678901, frame_id=""):
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = list(pos)
    msg.velocity = list(vel)
    msg.effort = list(effort)
    sec_to_stamp(t, msg.header.stamp)
    return serialize_message(msg)


def _fast_path_on_message(raw, joints):
    """What the node's fast path on the deserialised message decides (its own condition)."""
    msg = deserialize_message(raw, JointState)
    pos, vel, name = msg.position, msg.velocity, msg.name
    if (len(name) == len(joints) and len(pos) == len(joints) and len(vel) == len(joints)
            and tuple(name) == joints and all(map(math.isfinite, pos))
            and all(map(math.isfinite, vel))):
        return stamp_to_sec(msg.header.stamp), tuple(pos), tuple(vel)
    return None


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "abcd", "world", "base_link_12"])
@pytest.mark.parametrize("effort", [(), (1.5, -2.5), (1.0,)])
def test_ordinary_state_is_read_bit_for_bit(frame_id, effort):
    raw = _raw(JOINTS, [0.1, -0.2], [1e-300, -3.25], effort, frame_id=frame_id)
    got = JointStateReader(JOINTS).read(raw)
    assert got is not None, f"frame_id {frame_id!r}, effort {effort}: not read"
    assert got == _fast_path_on_message(raw, JOINTS)


@pytest.mark.parametrize("frame_id", ["", "abc", "base_link_12"])
@pytest.mark.parametrize("effort,expected", [
    ((1.5, -2.5), (1.5, -2.5)),                # the applied torque, as the simulator reports it
    ((), None), ((1.0,), None), ((1.0, 2.0, 3.0), None),         # absent or the wrong count
    ((float("nan"), 1.0), None), ((1.0, float("inf")), None),  # non-finite
])
def test_effort_is_kept_when_it_has_one_finite_value_per_joint(frame_id, effort, expected):
    reader = JointStateReader(JOINTS)
    raw = _raw(JOINTS, [0.1, -0.2], [0.5, -3.25], effort, frame_id=frame_id)
    assert reader.read(raw) is not None          # effort never refuses the state
    assert reader.effort == expected
    assert reader.read(_raw(("joint2", "joint1"), [1.0, 2.0], [3.0, 4.0], (1.0, 2.0))) is None


@pytest.mark.parametrize("names,pos,vel", [
    (("joint2", "joint1"), [1.0, 2.0], [3.0, 4.0]),          # another order
    (("joint1",), [1.0], [3.0]),                                # missing
    (("joint1", "joint2", "joint3"), [1, 2, 3.0], [1, 2, 3.0]),  # extra
    (("joint1", "joint1"), [1.0, 2.0], [3.0, 4.0]),           # duplicated
    (("joint1", "joint22"), [1.0, 2.0], [3.0, 4.0]),          # longer name
    (("joint1", "joint"), [1.0, 2.0], [3.0, 4.0]),            # shorter name
    (("joint1", "joint3"), [1.0, 2.0], [3.0, 4.0]),           # same length, other name
    (JOINTS, [1.0], [3.0, 4.0]),                               # short position
    (JOINTS, [1.0, 2.0], [3.0, 4.0, 5.0]),                     # long velocity
    (JOINTS, [1.0, 2.0], []),                                  # no velocity
    (JOINTS, [float("nan"), 2.0], [3.0, 4.0]),                 # non-finite
    (JOINTS, [1.0, 2.0], [3.0, float("-inf")]),
])
def test_anything_else_goes_to_the_full_path(names, pos, vel):
    raw = _raw(names, pos, vel)
    assert _fast_path_on_message(raw, JOINTS) is None           # the reference agrees
    assert JointStateReader(JOINTS).read(raw) is None


def test_padding_bytes_are_not_compared():
    """Fast DDS leaves padding as it finds it (the simulator's buffer holds stale bytes)."""
    raw = bytearray(_raw(JOINTS, [0.5, 0.25], [-1.0, 2.0], [0.0, 0.0], frame_id=""))
    clean = JointStateReader(JOINTS).read(bytes(raw))
    # the padding after frame_id's NUL (offsets 17-19) and after "joint1\0" (35)
    for i in (17, 18, 19, 35):
        raw[i] = 0xA5
    assert JointStateReader(JOINTS).read(bytes(raw)) == clean
    assert _fast_path_on_message(bytes(raw), JOINTS) == clean


def test_truncated_or_foreign_bytes_give_none():
    raw = _raw(JOINTS, [0.5, 0.25], [-1.0, 2.0])
    reader = JointStateReader(JOINTS)
    for cut in (0, 3, 12, 20, 40, len(raw) - 20):
        assert reader.read(raw[:cut]) is None, f"cut at {cut}"
    big_endian = b"\x00\x00" + raw[2:]
    assert reader.read(big_endian) is None


def test_other_joint_sets():
    joints = ("shoulder_pan_joint", "elbow", "w")
    raw = _raw(joints, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], frame_id="x")
    assert JointStateReader(joints).read(raw) == _fast_path_on_message(raw, joints)
    assert JointStateReader(JOINTS).read(raw) is None
    with pytest.raises(ValueError, match="joints is empty"):
        JointStateReader(())


def test_stamp_like_stamp_to_sec():
    for t in (0.0, 0.001, 19.999, 1e6 + 0.123456789):
        raw = _raw(JOINTS, [0.0, 0.0], [0.0, 0.0], t=t)
        sec, nsec = struct.unpack_from("<iI", raw, 4)
        assert JointStateReader(JOINTS).read(raw)[0] == sec + nsec * 1e-9


# -- encoders, decoders and refilled wires against rclpy, on random messages ----------------------

def _random_names(rng, n):
    return ["".join(rng.choice(list("abcdefghij_"), size=int(rng.integers(1, 14)))) + str(i)
            for i in range(n)]


def test_encode_and_decode_joint_state_round_trip_through_rclpy():
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(0, 5))
        n_eff = int(rng.choice([0, n]))
        msg = JointState()
        msg.header.frame_id = "".join(rng.choice(list("xyz_"), size=int(rng.integers(0, 9))))
        msg.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
        msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
        msg.name = _random_names(rng, n)
        msg.position = rng.normal(size=n).tolist()
        msg.velocity = rng.normal(size=n).tolist()
        msg.effort = rng.normal(size=n_eff).tolist()
        mine = cdr.encode_joint_state(msg.header.stamp.sec, msg.header.stamp.nanosec, msg.name,
                                      msg.position, msg.velocity, msg.effort,
                                      frame_id=msg.header.frame_id)
        assert deserialize_message(mine, JointState) == msg
        theirs = serialize_message(msg)
        sec, nsec, nm, p, v, e = cdr.decode_joint_state(theirs)
        assert (sec, nsec, nm) == (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name))
        np.testing.assert_array_equal(p, msg.position)
        np.testing.assert_array_equal(v, msg.velocity)
        np.testing.assert_array_equal(e, msg.effort)


def test_encode_and_decode_float64_multiarray_round_trip_through_rclpy():
    rng = np.random.default_rng(12)
    for _ in range(200):
        dims = [(name, int(rng.integers(0, 50)), int(rng.integers(0, 50)))
                for name in _random_names(rng, int(rng.integers(0, 6)))]
        data = rng.normal(size=int(rng.integers(0, 40))).tolist()
        offset = int(rng.integers(0, 9))
        msg = Float64MultiArray(data=data)
        msg.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
        msg.layout.data_offset = offset
        mine = cdr.encode_float64_multiarray(data, dims, offset)
        assert deserialize_message(mine, Float64MultiArray) == msg
        got_dims, got_offset, got = cdr.decode_float64_multiarray(serialize_message(msg))
        assert (got_dims, got_offset) == (dims, offset)
        np.testing.assert_array_equal(got, data)


def test_encode_and_read_clock_round_trip_through_rclpy():
    rng = np.random.default_rng(13)
    for _ in range(100):
        sec, nsec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nsec
        assert cdr.encode_clock(sec, nsec) == serialize_message(msg)
        assert cdr.read_clock(serialize_message(msg)) == (sec, nsec)
        assert cdr.decode_time_msg(serialize_message(msg)) == (sec, nsec)
    assert cdr.read_clock(b"\x00\x00" + serialize_message(msg)[2:]) is None


def test_decoders_name_a_truncated_or_foreign_buffer():
    raw = cdr.encode_joint_state(1, 2, ["a"], [1.0], [2.0])
    for bad in (raw[:9], b"", b"\x00\x00\x00\x00" + raw[4:]):
        with pytest.raises(cdr.CdrError):
            cdr.decode_joint_state(bad)


@pytest.mark.parametrize("joints", [("joint1", "joint2"), ("a", "elbow_joint_long_name", "w")])
def test_refilled_joint_state_is_the_message_convert_builds(joints):
    wire = cdr.JointStateWire(joints)
    ref = convert.make_joint_state(joints)
    rng = np.random.default_rng(7)
    n = len(joints)
    for k in (0, 1, 999, 20000, 123456789):
        t = k * 1e-3
        q, dq, eff = (rng.normal(size=n) * 10 for _ in range(3))
        raw = wire.fill(t, q, dq, eff)
        convert.fill_joint_state(ref, t, q, dq, eff)
        back = deserialize_message(raw, JointState)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (
            ref.header.stamp.sec, ref.header.stamp.nanosec)
        assert list(back.name) == list(joints) and back.header.frame_id == ""
        np.testing.assert_array_equal(back.position, q)
        np.testing.assert_array_equal(back.velocity, dq)
        np.testing.assert_array_equal(back.effort, eff)
        # and the bytes are those rclpy itself would send, padding aside
        assert len(raw) == len(serialize_message(ref))
        # and the controller's fast path reads them back
        assert JointStateReader(joints).read(raw) == (
            stamp_to_sec(ref.header.stamp), tuple(q), tuple(dq))


def test_refilled_clock_carries_the_sim_time():
    wire = cdr.ClockWire()
    for t, expect in ((0.0, (0, 0)), (0.001, (0, 1_000_000)), (20.0, (20, 0)),
                      (3.999, (3, 999_000_000))):
        back = deserialize_message(wire.fill(t), Clock)
        assert (back.clock.sec, back.clock.nanosec) == expect


def test_float64_array_wire_publishes_what_its_values_hold():
    from ftc_msgs_py.layouts import DIAGNOSTICS

    layout = DIAGNOSTICS.to_msg_layout()
    wire = cdr.Float64ArrayWire(DIAGNOSTICS.size, layout)
    assert np.isnan(deserialize_message(wire.wire(), Float64MultiArray).data).all()
    rng = np.random.default_rng(5)
    values = rng.normal(size=DIAGNOSTICS.size)
    wire.values[:] = values
    back = deserialize_message(wire.wire(), Float64MultiArray)
    assert back.layout == layout
    np.testing.assert_array_equal(back.data, values)
    plain = cdr.Float64ArrayWire(3)
    plain.values[:] = [1.0, -2.0, 3.5]
    assert list(deserialize_message(plain.wire(), Float64MultiArray).data) == [1.0, -2.0, 3.5]
