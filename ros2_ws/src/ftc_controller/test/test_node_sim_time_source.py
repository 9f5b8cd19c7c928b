"""``sim_time_source``: where the controller's ROS clock takes sim time from (use_sim_time true).

- ``joint_states`` (the default): no ``/clock`` subscription (seen in the DDS
  graph by another process's node), and the ROS clock set from the latest
  state's stamp before a parameter request, so the request's
  ``ParameterEvent`` (rclpy stamps it from the node's clock) carries exactly
  the stamp of the last JointState the controller stepped on;
- ``clock``: the old behaviour, a (raw) ``/clock`` subscription;
- the parameter can be switched live, and toggling ``use_sim_time`` keeps
  working (in-process node, rclpy's own setter).

The reference for the stamp is the JointState this test sent itself: the
node converts the float seconds of ``loop.last_t`` back to integer
nanoseconds, exact for these stamps (a double holds 12.345 s to 1e-15 s).
"""

import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg

from ftc_controller.testing import ControllerProcess, Probe
from ftc_tools.param_client import ParamClient, python_to_parameter_value

pytestmark = pytest.mark.ros

NODE = "/ftc_controller"
T0 = 12.345                # a start time that is neither 0 nor anywhere near the wall clock
DT = 0.001


def _q(t):
    """A state near the default reference 0.5 sin(t) (inside every default bound at T0)."""
    return [0.5 * np.sin(t) + 0.01] * 2, [0.5 * np.cos(t)] * 2


def _p(name, value):
    return ParameterMsg(name=name, value=python_to_parameter_value(value))


def _clock_readers(probe) -> list:
    """The controller's subscriptions of /clock in the probe's graph."""
    return [i for i in probe.node.get_subscriptions_info_by_topic("/clock")
            if i.node_name == "ftc_controller"]


@pytest.fixture
def start(ros_env, tmp_path):
    made = []

    def _start(**params):
        proc = ControllerProcess(ros_env, params={"stale_timeout": 30.0, **params},
                                 log_path=tmp_path / "controller.log")
        probe = Probe(ros_env)
        client = ParamClient(timeout=20.0)
        made.append((proc, probe, client))
        assert probe.wait_for_controller(30.0), f"controller did not come up:\n{proc.output()}"
        client.wait_for_node(NODE)
        return proc, probe, client

    yield _start
    for proc, probe, client in made:
        client.close()
        probe.close()
        proc.stop()


def _events_of(probe):
    from rcl_interfaces.msg import ParameterEvent

    events = []
    probe.node.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    return events


def _changed(events, name):
    return [e for e in events if e.node == NODE and any(p.name == name for p in e.changed_parameters)]


def test_default_has_no_clock_subscription_and_stamps_events_with_the_last_state(start):
    proc, probe, client = start()
    events = _events_of(probe)
    probe.spin_for(1.0)        # the graph has the controller's endpoints (wait_for_controller)
    assert _clock_readers(probe) == [], "the controller subscribes /clock by default"
    assert "sim time from joint_states" in proc.output()
    for k in range(5):
        assert probe.send_and_wait(T0 + k * DT, *_q(T0 + k * DT)), proc.output()
    last_ns = round((T0 + 4 * DT) * 1e9)
    r = client.set(NODE, [_p("k2", 7.0)])[0]
    assert r.successful, r.reason
    assert probe.wait_for(lambda: _changed(events, "k2"), 10.0), "no ParameterEvent for k2"
    stamp = _changed(events, "k2")[0].stamp
    got_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    assert abs(got_ns - last_ns) <= 1_000_000, (got_ns, last_ns)    # within one step ...
    assert got_ns == last_ns                                         # ... and in fact exact
    assert _clock_readers(probe) == []


def test_clock_source_subscribes_clock_and_switches_live(start):
    proc, probe, client = start(sim_time_source="clock")
    assert probe.wait_for(lambda: len(_clock_readers(probe)) == 1, 10.0), \
        f"no /clock subscription with sim_time_source: clock:\n{proc.output()}"
    r = client.set(NODE, [_p("sim_time_source", "joint_states")])[0]
    assert r.successful, r.reason
    assert probe.wait_for(lambda: _clock_readers(probe) == [], 10.0), "/clock subscription stayed"
    r = client.set(NODE, [_p("sim_time_source", "clock")])[0]
    assert r.successful, r.reason
    assert probe.wait_for(lambda: len(_clock_readers(probe)) == 1, 10.0), "no /clock subscription"
    r = client.set(NODE, [_p("sim_time_source", "wall")])[0]
    assert not r.successful and "sim_time_source" in r.reason and "wall" in r.reason


# -- in-process: rclpy's use_sim_time setter ----------------------------------------------------

@pytest.fixture
def inproc(inproc_controller):
    return inproc_controller("-p", "use_sim_time:=true", "-p", "stale_timeout:=30.0")


def _state(node, t):
    from ftc_msgs_py.convert import make_joint_state, sec_to_stamp

    msg = make_joint_state(node.loop.settings.joints)
    sec_to_stamp(t, msg.header.stamp)
    msg.position, msg.velocity = _q(t)
    msg.effort = [0.0, 0.0]
    node._on_joint_state(msg)


def test_use_sim_time_toggle_without_clock_subscription(inproc):
    from rclpy.parameter import Parameter

    node = inproc
    ts = node.node._time_source
    assert ts._clock_sub is None
    clock = node.node.get_clock()
    assert clock.now().nanoseconds == 0            # no state yet: rclpy's "not set"
    _state(node, T0)
    assert clock.now().nanoseconds == 0            # not set per step ...
    node._on_watch()                               # ... but on the watch timer
    assert clock.now().nanoseconds == round(T0 * 1e9)
    _state(node, T0 + DT)
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
    assert ts._clock_sub is None
    assert abs(clock.now().nanoseconds * 1e-9 - time.time()) < 60.0     # the system clock
    _state(node, T0 + 2 * DT)
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    assert ts._clock_sub is None
    assert clock.now().nanoseconds == round((T0 + 2 * DT) * 1e9)       # set before the request
    node.node.set_parameters([Parameter("sim_time_source", Parameter.Type.STRING, "clock")])
    assert ts._clock_sub is not None and ts._clock_sub.raw
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
    assert ts._clock_sub is None
    node.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    assert ts._clock_sub is not None and ts._clock_sub.raw
    node.node.set_parameters([Parameter("sim_time_source", Parameter.Type.STRING, "joint_states")])
    assert ts._clock_sub is None
