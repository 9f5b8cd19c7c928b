"""With use_sim_time and sim_time_source: clock the controller's ROS clock follows /clock, read
from the serialised message (the default, joint_states: test_node_sim_time_source.py).

The node replaces rclpy's typed /clock subscription by a raw one
(``ControllerNode._take_over_clock_topic``); the reference is what rclpy's
own ``TimeSource.clock_callback`` does: every attached ROS clock reports the
stamp of the last /clock message exactly (integer nanoseconds).
"""

import time

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def controller(inproc_controller):
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    node = inproc_controller("-p", "use_sim_time:=true", "-p", "sim_time_source:=clock")
    ctx = node.node.context
    sim = Node("test_clock_sim", context=ctx, start_parameter_services=False)
    pub = sim.create_publisher(Clock, "/clock", 10)
    executor = EventsExecutor(context=ctx)
    executor.add_node(node.node)
    executor.add_node(sim)
    yield node, pub, executor
    executor.shutdown()
    sim.destroy_node()


def _publish_and_wait(node, pub, executor, sec, nanosec, timeout=10.0):
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    want = sec * 1_000_000_000 + nanosec
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pub.publish(msg)
        executor.spin_once(timeout_sec=0.05)
        if node.node.get_clock().now().nanoseconds == want:
            return True
    return False


def test_ros_clock_follows_clock_topic_through_the_raw_subscription(controller):
    node, pub, executor = controller
    ts = node.node._time_source
    assert ts._clock_sub is not None and ts._clock_sub.raw, "the /clock subscription is not raw"
    assert _publish_and_wait(node, pub, executor, 12, 345_678_901), "ROS clock did not follow /clock"
    assert ts._last_time_set.nanoseconds == 12_345_678_901
    assert _publish_and_wait(node, pub, executor, 13, 1), "ROS clock did not follow /clock"


def test_use_sim_time_toggle_keeps_a_raw_subscription(controller):
    from rclpy.parameter import Parameter

    node, pub, executor = controller
    ts = node.node._time_source
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
    assert ts._clock_sub is None
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    assert ts._clock_sub is not None and ts._clock_sub.raw
    assert _publish_and_wait(node, pub, executor, 20, 5), "ROS clock did not follow /clock"
