"""JointStateReader reads exactly the states the message path would take its fast path on.

Reference: rclpy's own ``serialize_message`` / ``deserialize_message`` (Fast DDS's CDR)
for every case; the reader must give the same stamp and the same doubles bit for bit,
or ``None`` whenever the controller's fast path on the deserialised message would not
apply (``ftc_controller.node.ControllerNode.compute``: names exactly ``joints`` in
order, as many positions and velocities, all finite).
"""

import math
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from ftc_msgs_py.convert import sec_to_stamp, stamp_to_sec
from ftc_msgs_py.wire import JointStateReader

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
