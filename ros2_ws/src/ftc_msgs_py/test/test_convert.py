"""JointState and command conversions match by name and refuse bad input."""

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_msgs_py.convert import (JointStateError, command_array, fill_joint_state,
                                 joint_state_arrays, make_joint_state, sec_to_stamp, stamp_to_sec)

JOINTS = ("joint1", "joint2")


def _state(names, pos, vel, t=0.25):
    msg = JointState()
    msg.name = list(names)
    msg.position = list(pos)
    msg.velocity = list(vel)
    sec_to_stamp(t, msg.header.stamp)
    return msg


def test_joint_state_is_reordered_by_name():
    t, q, dq = joint_state_arrays(_state(["joint2", "joint1"], [2.0, 1.0], [20.0, 10.0]), JOINTS)
    assert t == pytest.approx(0.25, abs=1e-9)
    np.testing.assert_array_equal(q, [1.0, 2.0])
    np.testing.assert_array_equal(dq, [10.0, 20.0])


@pytest.mark.parametrize("names,pos,vel,match", [
    (["joint1"], [0.0], [0.0], "missing joints"),
    (["joint1", "joint2", "joint3"], [0.0] * 3, [0.0] * 3, "unknown joints"),
    (["joint1", "joint1"], [0.0] * 2, [0.0] * 2, "duplicated"),
    (["joint1", "joint2"], [0.0], [0.0, 0.0], "1 positions"),
    (["joint1", "joint2"], [math.nan, 0.0], [0.0, 0.0], "non-finite"),
    (["joint1", "joint2"], [0.0, 0.0], [math.inf, 0.0], "non-finite"),
])
def test_bad_joint_states_are_refused_with_the_reason(names, pos, vel, match):
    with pytest.raises(JointStateError, match=match):
        joint_state_arrays(_state(names, pos, vel), JOINTS)


def test_stamp_round_trip_keeps_nanoseconds():
    msg = make_joint_state(JOINTS)
    fill_joint_state(msg, 12.345678901, [0.1, 0.2], [0.3, 0.4], [5.0, 6.0])
    assert stamp_to_sec(msg.header.stamp) == pytest.approx(12.345678901, abs=1e-9)
    assert list(msg.effort) == [5.0, 6.0]


def test_command_of_wrong_length_or_non_finite_is_refused():
    msg = Float64MultiArray()
    msg.data = [1.0, 2.0]
    np.testing.assert_array_equal(command_array(msg, 2), [1.0, 2.0])
    msg.data = [1.0]
    with pytest.raises(ValueError, match="1 values, expected 2"):
        command_array(msg, 2)
    msg.data = [1.0, math.nan]
    with pytest.raises(ValueError, match="non-finite"):
        command_array(msg, 2)
