"""The controller's ROS parameters on a real node: descriptors, live retuning, atomicity, files."""

import time

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg

from ftc_controller import schema
from ftc_controller.core.law import init_state, step
from ftc_controller.settings import settings_from_defaults
from ftc_controller.testing import ControllerProcess, Probe
from ftc_tools.param_client import ParamClient, python_to_parameter_value, python_value

pytestmark = pytest.mark.ros

Q0, DQ0 = np.array([0.2, 0.1]), np.array([0.4, 0.5])   # the paper's initial state (Section 4)
NODE = "/ftc_controller"


def _p(name, value):
    return ParameterMsg(name=name, value=python_to_parameter_value(value))


@pytest.fixture
def running(ros_env, tmp_path):
    # started from the generated defaults file: rcl's YAML parser must accept it as written
    proc = ControllerProcess(ros_env, params_file=schema.config_path(),
                             params={"stale_timeout": 30.0}, log_path=tmp_path / "controller.log")
    probe = Probe(ros_env)
    client = ParamClient(timeout=20.0)
    try:
        assert probe.wait_for_controller(30.0), f"controller did not come up:\n{proc.output()}"
        client.wait_for_node(NODE)
        yield proc, probe, client
    finally:
        client.close()
        probe.close()
        proc.stop()


def _get(client, name):
    return python_value(client.get(NODE, [name])[0])


def test_parameters_declared_with_descriptors_and_file_values(running):
    proc, probe, client = running
    names = client.list(NODE)
    assert {s.name for s in schema.PARAMETERS} <= set(names)
    for s in schema.PARAMETERS:           # every value as the defaults file wrote it
        want = 30.0 if s.name == "stale_timeout" else s.default
        assert _get(client, s.name) == want, s.name
    p, grid, joints, m1, k2 = client.describe(NODE, ["p", "rbf.grid", "joints", "model.m1", "k2"])
    assert (p.floating_point_range[0].from_value, p.floating_point_range[0].to_value) == (0.0, 1.0)
    assert "0.0 < p < 1.0" in p.additional_constraints
    assert grid.type == 7 and "each" not in grid.description        # integer array
    assert joints.read_only and m1.read_only and not k2.read_only
    assert "eqs. 13, 16" in k2.description and "[1/s]" in k2.description


def test_accepted_change_takes_effect_at_the_next_step(running):
    proc, probe, client = running
    states = [(0.0, Q0, DQ0), (0.001, Q0 + 0.0004, DQ0), (0.002, Q0 + 0.0008, DQ0)]
    for t, q, dq in states[:2]:
        assert probe.send_and_wait(t, q, dq)
    r = client.set(NODE, [_p("k2", 7.0)])
    assert r[0].successful, r[0].reason
    assert probe.send_and_wait(*states[2])
    base = settings_from_defaults(stale_timeout=30.0).law
    tuned = settings_from_defaults(stale_timeout=30.0, k2=7.0).law
    st = init_state(0.0, Q0, DQ0, base)
    for (t, q, dq), cfg in zip(states, (base, base, tuned)):
        tau, st, _ = step(t, q, dq, st, cfg)
    limit = schema.SPECS["torque_limit"].default
    np.testing.assert_allclose(probe.commands[-1][1], np.clip(tau, -np.array(limit), limit),
                               rtol=1e-12, atol=1e-12)
    assert "parameters changed (k2: 5.0 -> 7.0)" in proc.output()


def test_multi_parameter_requests_apply_all_or_nothing(running):
    proc, probe, client = running
    results = client.set(NODE, [_p("k2", 6.0), _p("p", 1.5)])
    assert [r.successful for r in results] == [False, False]
    assert all("p: 1.5" in r.reason for r in results)
    assert _get(client, "k2") == 5.0
    result = client.set_atomically(NODE, [_p("k3", 4.0),
                                          _p("constraints.position.hi", ["__import__('os')"])])
    assert not result.successful and "constraints.position.hi[0]" in result.reason
    assert _get(client, "k3") == 5.0
    # values that are only valid together: hi = -1 alone crosses lo(0) = -0.55, and the
    # reference -1.5 alone is outside the bounds; the three in one request are consistent
    alone = client.set(NODE, [_p("constraints.position.hi", ["-1.0"])])[0]
    assert not alone.successful and "constraints.position" in alone.reason
    both = client.set(NODE, [_p("constraints.position.lo", ["-2.0"]),
                             _p("constraints.position.hi", ["-1.0"]),
                             _p("reference", ["-1.5"])])
    assert all(r.successful for r in both), [r.reason for r in both]
    assert _get(client, "constraints.position.hi") == ["-1.0"]
    ok = client.set(NODE, [_p("k2", 6.0), _p("k3", 4.0)])
    assert all(r.successful for r in ok)
    assert (_get(client, "k2"), _get(client, "k3")) == (6.0, 4.0)


def test_wrong_type_and_read_only_are_refused_clearly(running):
    proc, probe, client = running
    r = client.set(NODE, [_p("k2", 7)])[0]
    assert not r.successful and "k2" in r.reason and "write 7.0" in r.reason
    r = client.set(NODE, [_p("model.m1", 3.0)])[0]
    assert not r.successful and "read-only" in r.reason
    same = client.set_atomically(NODE, [_p("model.m1", 2.3), _p("joints", ["joint1", "joint2"])])
    assert same.successful, same.reason              # a dump loads back: same value is a no-op


def test_rbf_layout_change_resets_the_weights(running):
    proc, probe, client = running
    for k in range(5):
        assert probe.send_and_wait(k * 0.001, Q0, DQ0)
    assert probe.diag_at(0.004)["w_norm"][0] > 0
    r = client.set(NODE, [_p("rbf.width", 0.8)])[0]
    assert r.successful and "W_hat are reset to zero" in r.reason, r.reason
    assert probe.send_and_wait(0.005, Q0, DQ0)
    assert probe.diag_at(0.005)["w_norm"][0] == 0.0     # W_hat used in this step: reset
    assert probe.send_and_wait(0.006, Q0, DQ0)
    assert probe.diag_at(0.006)["w_norm"][0] > 0.0      # and learning again
    stats = probe.latest_stats(timeout=3.0)
    assert stats["rbf_resets"] == 1 and stats["last_param_change"]["rbf_reset"] is True
    assert "W_hat are reset to zero" in proc.output()


def test_bounds_change_refused_when_the_current_state_would_be_outside(running):
    proc, probe, client = running
    assert probe.send_and_wait(0.0, Q0, DQ0)
    r = client.set_atomically(NODE, [_p("constraints.position.hi", ["0.15"]),
                                     _p("reference", ["0.0"])])
    assert not r.successful and "joint1" in r.reason and "outside" in r.reason
    assert _get(client, "constraints.position.hi") == ["0.45 + 0.1*sin(t)"]
    r = client.set_atomically(NODE, [_p("constraints.position.hi", ["0.6"])])
    assert r.successful, r.reason


def test_signals_failing_within_the_check_horizon_are_refused_with_the_reason(
        running, ros_env, monkeypatch, capsys):
    from ftc_tools.param_client import main as ftc_param

    proc, probe, client = running
    # the command line (scripts/ftc_param.py set) says why, the ros2 param way, and exits 1
    monkeypatch.setenv("ROS_DOMAIN_ID", ros_env["ROS_DOMAIN_ID"])
    capsys.readouterr()
    assert ftc_param(["--timeout", "20", "set", NODE, "constraints.tracking.hi",
                      "['2 + 0.001/(t - 5.0005)']"]) == 1
    assert capsys.readouterr().err.startswith(
        "Setting parameter failed: constraints.tracking.hi: a pole or a change faster than the "
        "0.001 s check grid between t = 5 s and 5.001 s")
    # ftc_param.py set (set_parameters): d/dt exp(1000 t) overflows at t = 0.703 s
    results = client.set(NODE, [_p("constraints.position.hi", ["0.45 + 0.1*sin(t)", "exp(1000*t)"])])
    assert not results[0].successful
    assert results[0].reason.startswith(
        "constraints.position.hi[1]: time derivative not finite at t = 0.703 s (inf, joint 2)"), \
        results[0].reason
    assert _get(client, "constraints.position.hi") == ["0.45 + 0.1*sin(t)"]
    # lo = t - 2.8 reaches hi = 1 at t = 3.8 s
    r = client.set_atomically(NODE, [_p("constraints.velocity.lo", ["-1", "t - 2.8"]),
                                     _p("constraints.velocity.hi", ["1"])])
    assert not r.successful
    assert r.reason.startswith("constraints.velocity: lo >= hi for joint 2 at t = 3.8 s (1 >= 1)"), r.reason
    # 0.3 + 0.1 t leaves 0.45 + 0.1 sin t at t = 2.268 s
    r = client.set_atomically(NODE, [_p("reference", ["0.5*sin(t)", "0.3 + 0.1*t"])])
    assert not r.successful and r.reason.startswith("reference[1]: leaves the position bounds at "
                                                    "t = 2.268 s"), r.reason
    # a pole at t = 5 s: beyond a 4 s horizon it is accepted; raising the horizon over it is refused
    assert client.set_atomically(NODE, [_p("check_horizon", 4.0)]).successful
    pole = _p("constraints.tracking.hi", ["0.1 + 1/(t - 5)**2"])
    assert client.set_atomically(NODE, [pole]).successful
    r = client.set_atomically(NODE, [_p("check_horizon", 60.0)])
    assert not r.successful and r.reason.startswith(
        "constraints.tracking.hi: not finite at t = 5 s (inf, joint 1)"), r.reason
    assert _get(client, "check_horizon") == 4.0


def test_preset_sets_its_gains_unless_overridden_in_the_same_request(running):
    proc, probe, client = running
    assert all(r.successful for r in client.set(NODE, [_p("k2", 9.0), _p("k4", 9.0)]))
    r = client.set_atomically(NODE, [_p("preset", "paper"), _p("k4", 3.0)])
    assert r.successful, r.reason
    assert _get(client, "k2") == 5.0 and _get(client, "k4") == 3.0


def test_bad_parameters_file_stops_the_node_with_the_reason(ros_env, tmp_path):
    for body, words in (({"k2": 7, "p": 0.5}, ["k2", "7.0"]),
                        ({"p": 1.5}, ["p", "1.5"]),
                        ({"constraints": {"position": {"hi": ["exec(t)"]}}},
                         ["constraints.position.hi[0]", "exec"]),
                        # parses, holds at t = 0, but its derivative overflows at t = 0.703 s
                        ({"constraints": {"position": {"hi": ["0.45 + 0.1*sin(t)", "exp(1000*t)"]}}},
                         ["constraints.position.hi[1]: time derivative not finite at t = 0.703 s "
                          "(inf, joint 2)", "check_horizon = 60 s"])):
        f = tmp_path / "bad.yaml"
        f.write_text(yaml.safe_dump({"ftc_controller": {"ros__parameters": body}}))
        proc = ControllerProcess(ros_env, params_file=f)
        code, out = proc.wait(timeout=30.0)
        assert code == 2, out
        assert "invalid parameters" in out
        for w in words:
            assert w in out, (w, out)
        lines = [line for line in out.splitlines() if "invalid parameters" in line]
        assert len(lines) == 1 and all(w in lines[0] for w in words), out   # one line says it all


def test_a_late_parameter_events_reader_is_sent_every_parameter(running):
    # rclpy announces declarations before any reader has matched; the node
    # re-announces all of them to a reader that joins later (the recorder), so
    # bags hold the controller's initial parameters (ftc_tools.replay needs them)
    from rcl_interfaces.msg import ParameterEvent

    _proc, probe, _client = running
    events = []
    probe.node.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    deadline = time.monotonic() + 20.0
    announced = []
    while time.monotonic() < deadline and not announced:
        probe.executor.spin_once(timeout_sec=0.1)
        announced = [e for e in events if e.node == NODE and e.new_parameters]
    assert announced, f"no ParameterEvent with new_parameters from {NODE} in 20 s"
    names_sent = {p.name for p in announced[0].new_parameters}
    assert {"k2", "preset", "law", "constraints.position.lo", "torque_limit"} <= names_sent
    k2 = next(p for p in announced[0].new_parameters if p.name == "k2")
    from_file = yaml.safe_load(schema.config_path().read_text())["ftc_controller"]["ros__parameters"]
    assert k2.value.double_value == from_file["k2"]  # the node was started from that file


def test_a_gain_change_reuses_the_running_signals_and_a_bound_change_builds_new_ones(
        inproc_controller):
    # in process (the identity of the TimeSignals is the point): parsing the reference and
    # the bounds again is most of a gain change's cost, milliseconds in which the executor
    # answers no state; a change of anything the signals are built from must build them anew
    from rclpy.parameter import Parameter

    node = inproc_controller()
    before = node.loop.settings.law.signals
    r = node.node.set_parameters([Parameter("k2", value=7.0)])[0]
    assert r.successful, r.reason
    assert node.loop.settings.law.gains["k2"] == 7.0
    assert node.loop.settings.law.signals is before
    hi = list(node.gate.values["constraints.position.hi"])
    new_hi = ["0.46 + 0.1*sin(t)"] + hi[1:]
    r = node.node.set_parameters([Parameter("constraints.position.hi", value=new_hi)])[0]
    assert r.successful, r.reason
    after = node.loop.settings.law.signals
    assert after is not before and after.position.hi != before.position.hi
    # a refused bound is still refused by the rules that need the signals
    r = node.node.set_parameters([Parameter("constraints.position.hi", value=["-2.0"] + hi[1:])])[0]
    assert not r.successful and "constraints.position" in r.reason
    assert node.loop.settings.law.signals is after
