"""The controller's model from the ``/robot_description`` topic (issue 17), with real processes.

A publisher process of the project's own robot files (``tests/_description_publisher.py``:
pybullet_data's ``kuka_iiwa/model.urdf`` of ``scenarios/iiwa7.yaml``, the paper's two-link
arm written by ``arm_scenario.urdf``) and the controller with ``robot_description: ''`` and
``robot_description_topic: /robot_description`` (``ftc_controller.description``). The pure
parts (refusals, read-only once configured) are ``ftc_controller/test/test_description.py``.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg

from arm_scenario.scenario import default_scenario_path, load_scenario
from arm_scenario.spec import parameters_file_text
from arm_scenario.urdf import write_urdf
from ftc_controller.testing import ControllerProcess, Probe
from ftc_msgs_py.layouts import diagnostics_layout
from ftc_runtime.child import ChildProcess
from ftc_tools.param_client import ParamClient, python_to_parameter_value

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent
IIWA7 = ROOT / "scenarios" / "iiwa7.yaml"
PUBLISHER = Path(__file__).resolve().parent / "_description_publisher.py"
TOPIC = "/robot_description"
WAITING = f"not configured: no usable robot description received on {TOPIC} yet"


def _publisher(env, robot_file, log_path) -> ChildProcess:
    pub = ChildProcess("description_publisher", [sys.executable, str(PUBLISHER), str(robot_file)], log_path)
    pub.start(env)
    return pub


def _iiwa7_controller_params(tmp_path) -> Path:
    """What ``start_system.py --scenario scenarios/iiwa7.yaml`` gives the controller, with the model
    to come from the topic instead of the ``robot_description`` parameter."""
    from ftc_tools.launcher import _scenario_parameters

    ctl = dict(_scenario_parameters(str(IIWA7))["ftc_controller"])
    assert ctl.pop("robot_description").lstrip().startswith("<")
    ctl.update({"robot_description_topic": TOPIC, "stale_timeout": 30.0})
    path = tmp_path / "controller.yaml"
    path.write_text(parameters_file_text({"ftc_controller": ctl}, "iiwa7, the model from the topic"))
    return path


def test_the_controller_waits_unconfigured_then_takes_the_iiwa7_from_the_topic(ros_env, tmp_path):
    sc = load_scenario(IIWA7)
    joints = list(sc.model.joints)
    ctl = ControllerProcess(ros_env, params_file=_iiwa7_controller_params(tmp_path),
                            log_path=tmp_path / "controller.log")
    probe = Probe(ros_env, joints=joints)
    pub = None
    try:
        assert ctl.wait_for_log(WAITING, 60.0), ctl.output()
        # unconfigured: no /joint_states subscription (no engagement, no command), it says so
        stats = probe.latest_stats(10.0)
        assert stats["configured"] is False, stats
        assert stats["robot_description"] == {"topic": TOPIC, "configured": False, "characters": None,
                                              "received": 0, "refused": 0, "ignored": 0, "last_refusal": None}
        assert probe.pub.get_subscription_count() == 0
        pub = _publisher(ros_env, "kuka_iiwa/model.urdf", tmp_path / "publisher.log")
        assert ctl.wait_for_log("ready: ", 60.0), ctl.output() + pub.log()
        ready = next(line for line in ctl.output().splitlines() if "ready: " in line)
        assert f"joints {joints}" in ready and "63 RBF neurons" in ready            # 7 x a 3 x 3 grid
        assert f"model from {TOPIC} (" in ready and "torque_limit [300.0, " in ready
        assert probe.wait_for_controller(30.0), ctl.output()
        assert probe.send_and_wait(0.0, sc.q0, sc.dq0, timeout=15.0), ctl.output()
        diag = probe.diag_at(0.0)
        assert sum(v.size for v in diag.values()) == diagnostics_layout(7).size
        assert diag["q"].tolist() == sc.q0.tolist() and diag["tau_cmd"].shape == (7,)
        assert probe.wait_for(lambda: probe.commands, 10.0)
        tau = np.array(probe.commands[-1][1])
        assert tau.shape == (7,) and np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= 300.0)
        stats = probe.latest_stats(10.0)
        assert stats["configured"] is True and stats["robot_description"]["configured"] is True
        assert stats["robot_description"]["received"] == 1 and stats["stepped"] >= 1
    finally:
        probe.close()
        if pub is not None:
            pub.stop()
        code, out = ctl.stop()
    assert code == 0, out
    assert "Traceback" not in out


def test_a_bad_robot_description_is_refused_and_a_good_one_after_it_configures(ros_env, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='broken'><link name='base_link'/>\n")          # never closed
    good = write_urdf(load_scenario(default_scenario_path()).model, tmp_path / "two_link.urdf",
                      joints=("joint1", "joint2"))
    ctl = ControllerProcess(ros_env, params={"robot_description_topic": TOPIC, "stale_timeout": 30.0},
                            log_path=tmp_path / "controller.log")
    pub = _publisher(ros_env, bad, tmp_path / "bad_publisher.log")
    probe = Probe(ros_env)                 # (sets this process's ROS domain for the client too)
    client = ParamClient(timeout=20.0)
    try:
        refused = f"robot_description_topic: refused the robot description received on {TOPIC} ("
        assert ctl.wait_for_log(refused, 60.0), ctl.output() + pub.log()
        assert "not valid XML" in ctl.output() and ctl.alive()
        # a request while unconfigured is refused, naming why
        client.wait_for_node("/ftc_controller")
        r = client.set("/ftc_controller", [ParameterMsg(name="k2", value=python_to_parameter_value(7.0))])[0]
        assert not r.successful and r.reason.startswith("not configured: no usable robot description"), r.reason
        assert pub.stop() == 0
        pub = _publisher(ros_env, good, tmp_path / "good_publisher.log")
        assert ctl.wait_for_log("ready: ", 60.0), ctl.output() + pub.log()
        ready = next(line for line in ctl.output().splitlines() if "ready: " in line)
        assert "joints ['joint1', 'joint2']" in ready and f"model from {TOPIC} (" in ready
        assert probe.wait_for_controller(30.0), ctl.output()
        assert probe.send_and_wait(0.0, [0.2, 0.1], [0.4, 0.5], timeout=15.0), ctl.output()
        assert sum(v.size for v in probe.diag_at(0.0).values()) == diagnostics_layout(2).size
        stats = probe.latest_stats(10.0)["robot_description"]
        assert (stats["configured"], stats["received"], stats["refused"]) == (True, 2, 1)
        assert "not valid XML" in stats["last_refusal"]
        r = client.set("/ftc_controller", [ParameterMsg(name="k2", value=python_to_parameter_value(7.0))])[0]
        assert r.successful, r.reason                                 # configured: retunes work again
    finally:
        client.close()
        probe.close()
        pub.stop()
        code, out = ctl.stop()
    assert code == 0, out
    assert "Traceback" not in out
