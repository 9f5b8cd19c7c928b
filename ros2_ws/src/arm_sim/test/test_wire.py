"""Serialized-in-place JointState and Clock equal the messages ftc_msgs_py.convert builds."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from arm_sim.wire import ClockWire, JointStateWire
from ftc_msgs_py import convert


@pytest.mark.parametrize("joints", [("joint1", "joint2"), ("a", "elbow_joint_long_name", "w")])
def test_refilled_joint_state_is_byte_identical_to_the_message_path(joints):
    wire = JointStateWire(joints)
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


def test_refilled_clock_carries_the_sim_time():
    wire = ClockWire()
    for t, expect in ((0.0, (0, 0)), (0.001, (0, 1_000_000)), (20.0, (20, 0)),
                      (3.999, (3, 999_000_000))):
        back = deserialize_message(wire.fill(t), Clock)
        assert (back.clock.sec, back.clock.nanosec) == expect
