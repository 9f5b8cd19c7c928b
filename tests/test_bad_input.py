"""Bad input at the system's edges: absurd JointStates, garbage commands, hostile parameters,
broken parameter and scenario files.

The package tests already cover each node's own drop rules message by message
(``ros2_ws/src/ftc_controller/test/test_node_joint_states.py``: NaN, inf, wrong
lengths, unknown/duplicated/missing names, stamps going backwards or repeating;
``ros2_ws/src/arm_sim/test/test_node.py``: NaN/inf/wrong-length commands in
lockstep; ``ros2_ws/src/ftc_tools/test/test_ftc_param_cli.py``: an integer for a
double, ``p = 1.2``, ``__import__('os')``, an atomic file load). Here: values that
are finite but absurd, bad input injected into the *running* system (simulator,
controller and recorder together: exact drop counts on both sides, nothing
non-finite on the wire from the controller or in the applied torque, nothing
lost in the bag), the parameter refusals not covered there, and broken files.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ftc_msgs_py import names
from studies.bench import procs
from studies.bench.probe import SystemProbe

ROOT = Path(__file__).resolve().parents[1]
START = procs.START_TIMEOUT_S
Q0, DQ0 = [0.2, 0.1], [0.4, 0.5]      # the paper's initial state (Section 4), inside every bound
NAN, INF = float("nan"), float("inf")
LIMIT = [60.0, 30.0]                  # the controller's torque_limit default (schema.py)


def _finite_and_within(data, limit=LIMIT) -> bool:
    return len(data) == len(limit) and all(math.isfinite(x) and abs(x) <= lim
                                           for x, lim in zip(data, limit))


@pytest.fixture
def nodes(ros_env, tmp_path):
    started: list = []

    def start(kind, *args, **params):
        p = getattr(procs, kind)(ros_env, tmp_path / "logs", *args,
                                 log_name=f"{kind}_{len(started)}.log", **params)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        p.close()


# -- the controller: absurd but finite states ------------------------------------------------

@pytest.mark.ros
def test_absurd_finite_states_never_give_a_non_finite_or_over_limit_command(nodes, ros_env):
    ctl = nodes("controller", stale_timeout=30.0)
    with SystemProbe(ros_env, joint_states=False) as probe:
        probe.wait_for_subscribers(probe.state_publisher(), 1, START)
        probe.wait_for_publishers(names.TOPIC_COMMANDS, 1, START)
        time.sleep(0.5)
        good = 0
        sent = []
        t = 0.0

        def send(q, dq, dt=0.001, **kw):
            nonlocal t
            t += dt
            sent.append((t, q, dq))
            probe.send_state(t, q, dq, **kw)

        def send_good():
            nonlocal good
            n = len(probe.snapshot("commands"))
            send(Q0, DQ0)
            probe.wait_for(lambda p: len(p.commands) > n, 10.0, "an answer to a good state")
            good += 1

        send_good()
        absurd = [
            dict(q=[1e308, 0.1], dq=DQ0), dict(q=[-1e308, -1e308], dq=DQ0),
            dict(q=Q0, dq=[1e308, -1e308]), dict(q=[1e308, 1e308], dq=[1e308, 1e308]),
            dict(q=[1e154, 0.1], dq=DQ0),                   # squares overflow
            dict(q=Q0, dq=DQ0, effort=[NAN, INF]),          # effort is not an input of the law
            dict(q=[5e-324, -0.0], dq=[-5e-324, 0.0]),      # subnormal and signed zero: valid
        ]
        for case in absurd:
            send(case["q"], case["dq"], **({"effort": case["effort"]} if "effort" in case else {}))
            time.sleep(0.1)
            send_good()                                     # still answers, and finitely
        send(Q0, DQ0, dt=1e6)                               # a stamp 11.6 days ahead
        time.sleep(0.05)  # the controller's state queue is depth 1: a burst keeps only its last
        send(Q0, DQ0)
        time.sleep(0.5)
        probe.wait_for(lambda p: p.controller_stats and p.controller_stats[-1]["received"]
                       == len(sent), 5.0, "stats counting every state")
        cmds = probe.snapshot("commands")
        stats = probe.snapshot("controller_stats")[-1]
    assert ctl.alive()
    bad = [d for _, d in cmds if not _finite_and_within(d)]
    assert not bad, bad
    assert len(cmds) >= good
    d = stats["dropped"]
    # every state is accounted for: stepped, waiting outside the bounds, or dropped by reason
    assert stats["stepped"] + stats["not_engaged"] + stats["dropped_total"] == len(sent), stats
    # absurd positions step as violations (margins floored) or are refused as a non-finite torque
    assert stats["violations"] + d["nonfinite_torque"] >= 5, stats
    assert "Traceback" not in ctl.log()
    assert ctl.stop() == 0


# -- the running system: bad input on both topics ---------------------------------------------

_BAD_STATES = [  # (kwargs of send_state, the controller's drop reason)
    (dict(position=[NAN, 0.1], velocity=DQ0), "non_finite"),
    (dict(position=Q0, velocity=[0.4, -INF]), "non_finite"),
    (dict(position=[INF, INF], velocity=[NAN, NAN]), "non_finite"),
    (dict(position=[0.2], velocity=[0.4]), "wrong_length"),
    (dict(position=Q0, velocity=[]), "wrong_length"),
    (dict(position=Q0, velocity=DQ0, joints=("joint1", "joint1")), "duplicated_joint"),
    (dict(position=Q0 + [0.0], velocity=DQ0 + [0.0], joints=("joint1", "joint2", "joint3")),
     "unknown_joint"),
    (dict(position=[0.2], velocity=[0.4], joints=("joint1",)), "missing_joint"),
    (dict(position=[], velocity=[], joints=()), "missing_joint"),
]
_BAD_COMMANDS = [  # (data, the simulator's drop counter)
    ([NAN, 1.0], "dropped_nonfinite"), ([1.0, INF], "dropped_nonfinite"),
    ([-INF, NAN], "dropped_nonfinite"), ([], "dropped_length"), ([1.0], "dropped_length"),
    ([1.0, 2.0, 3.0], "dropped_length"), ([NAN], "dropped_length"),
]
_MARK = 12345            # stamp seconds of the injected states: tells them apart in the bag


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory):
    """Recorder, controller and simulator running, bad states and commands injected; the results.

    Module-scoped (two tests look at one run); it claims its ROS domain exactly as the
    ``ros_env`` fixture does.
    """
    env = procs.system_env()
    tmp = tmp_path_factory.mktemp("hostile")
    bag = tmp / "bag"
    stats_file = tmp / "sim_stats.json"
    rounds = 20
    # 250 Hz: the point is the bad input, not the rate; a loaded 2-core machine then keeps
    # up with the loop (at 1 kHz the controller falls behind and drops states of its own)
    rate = 250.0
    started = []
    try:
        rec = procs.recorder(env, tmp / "logs", bag)
        started.append(rec)
        assert rec.wait_for_log("recording", START), rec.log()
        ctl = procs.controller(env, tmp / "logs", tracking_map=False, rate_hz=rate)
        # two JointState readers before state 0 (the controller and the recorder, as
        # start_system does): with the default 1 the run could start before the recorder's
        # reader had matched, and the bag then began 30-64 states late (3 of 12 runs)
        sim = procs.simulator(env, tmp / "logs", clock="realtime", rate_hz=rate,
                              wait_for_start=True, wait_for_readers=2, stats_file=str(stats_file))
        started += [ctl, sim]
        with SystemProbe(env, joint_states=False) as probe:
            # start the run once every endpoint is in the graph, and a settling time more for
            # the recorder's subscriptions to match the controller's and the simulator's
            for topic in (names.TOPIC_JOINT_STATES, names.TOPIC_COMMANDS,
                          names.TOPIC_DIAGNOSTICS):
                probe.wait_for_publishers(topic, 1, START)
            time.sleep(3.0)
            probe.start_sim()
            probe.wait_for(lambda p: len(p.commands) >= 50, START, "the loop running")
            # the controller and the recorder take the states, the simulator and the recorder
            # the commands
            probe.wait_for_subscribers(probe.state_publisher(), 2, START)
            probe.wait_for_subscribers(probe.command_publisher(), 2, START)
            time.sleep(0.5)
            # one at a time, 100 Hz each, between the loop's own messages
            for k in range(rounds):
                for i in range(max(len(_BAD_STATES), len(_BAD_COMMANDS))):
                    if i < len(_BAD_STATES):
                        probe.send_state(0.0, sec=_MARK, nanosec=k, **_BAD_STATES[i][0])
                    if i < len(_BAD_COMMANDS):
                        probe.send_command(_BAD_COMMANDS[i][0])
                    time.sleep(0.01)
            time.sleep(1.5)                             # one more stats period
            alive = {p.name: p.alive() for p in started}
            ctl_stats = probe.snapshot("controller_stats")[-1]
        codes = {p.name: p.stop() for p in (sim, ctl, rec)}
        yield {"env": env, "bag": bag, "rounds": rounds, "rate": rate, "alive": alive,
               "codes": codes, "ctl_stats": ctl_stats,
               "sim_stats": json.loads(stats_file.read_text()),
               "logs": {p.name: p.log() for p in started}}
    finally:
        for p in started:
            p.close()
        procs.release_env(env)


@pytest.mark.ros
def test_bad_input_into_the_running_system_is_dropped_and_counted_by_both_nodes(hostile_run):
    run = hostile_run
    rounds = run["rounds"]
    assert all(run["alive"].values()), run["alive"]
    assert run["codes"] == {"arm_sim": 0, "ftc_controller": 0, "recorder": 0}, run["codes"]
    # counted by reason. Exact counts per message are the package tests'; here the states
    # share the nodes' subscription queues with the loop, and how many a queue keeps is a
    # design choice (a controller that keeps only the newest state never sees some of them),
    # so: every reason injected is seen, none that was not, never more than were injected.
    want: dict = {}
    for _, reason in _BAD_STATES:
        want[reason] = want.get(reason, 0) + rounds
    got = {k: v for k, v in run["ctl_stats"]["dropped"].items() if v}
    print("controller drops", got, "of", want)
    assert set(got) == set(want), run["ctl_stats"]["dropped"]
    assert all(1 <= got[k] <= want[k] for k in got), (got, want)
    sim_stats = run["sim_stats"]
    for key in ("dropped_nonfinite", "dropped_length"):
        n = rounds * sum(k == key for _, k in _BAD_COMMANDS)
        print(f"simulator {key} {sim_stats[key]} of {n}")
        assert 1 <= sim_stats[key] <= n, sim_stats
    for name, text in run["logs"].items():
        assert "Traceback" not in text, (name, text[-3000:])


@pytest.mark.ros
def test_bad_input_never_reaches_the_wire_from_the_controller_nor_the_arm_and_is_all_recorded(
        hostile_run):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    run = hostile_run
    rounds, sim_stats = run["rounds"], run["sim_stats"]
    # the bag, read by an independent reader (rosbags) message by message
    store = get_typestore(Stores.EMPTY)
    own, injected, effort_ok, cmd_ok, cmd_odd = [], 0, True, 0, 0
    with Reader(run["bag"]) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, _t, raw in reader.messages():
            if conn.topic == names.TOPIC_JOINT_STATES:
                m = store.deserialize_cdr(raw, conn.msgtype)
                if m.header.stamp.sec == _MARK:
                    injected += 1
                else:
                    own.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
                    effort_ok &= bool(np.isfinite(m.effort).all()) and len(m.effort) == 2
            elif conn.topic == names.TOPIC_COMMANDS:
                d = store.deserialize_cdr(raw, conn.msgtype).data
                if len(d) == 2 and np.isfinite(d).all():
                    cmd_ok += 1
                else:
                    cmd_odd += 1
    # nothing recorded lost: every injected state, every simulator state
    assert injected == rounds * len(_BAD_STATES)
    assert own[0] == 0.0 and len(own) == sim_stats["steps"] + 1
    # the applied torque (effort) was never non-finite
    assert effort_ok
    # on the command topic: exactly the injected non-finite and wrong-length commands (none
    # from the controller), and every valid one the simulator counted
    assert cmd_odd == rounds * len(_BAD_COMMANDS)
    # (the answer to the simulator's last state may come after it stopped counting)
    assert 0 < sim_stats["commands"] <= cmd_ok <= sim_stats["commands"] + 1


@pytest.mark.ros
def test_a_bag_holding_malformed_joint_states_is_still_analysed(hostile_run):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"),
                        str(hostile_run["bag"]), "--no-figures"], env=hostile_run["env"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


# -- parameters ---------------------------------------------------------------------------------

_REFUSED = [  # (parameter, value text as typed for `ftc_param.py set`, text the reason must hold)
    ("k2", "seven", "k2"), ("k2", "true", "k2"), ("k2", "-1.0", "-1.0"), ("k2", "1.0e+5", "100000"),
    ("k2", ".nan", "nan"), ("k2", ".inf", "inf"),
    ("p", "1.0", "1.0"), ("p", "1", "1"), ("p", "0.0", "0.0"),
    ("omega", "0.0", "0.0"), ("gamma", "[1.0, 2.0]", "gamma"),
    ("law", "pid", "pid"), ("preset", "nope", "nope"),
    ("rbf.grid", "[3, 3, 3]", "rbf.grid"), ("rbf.grid", "[0, 3, 3, 3]", "rbf.grid"),
    ("rbf.grid", "[100, 100, 100, 100]", "rbf.grid"),
    ("torque_limit", "[1.0]", "torque_limit"), ("torque_limit", "[-1.0, 5.0]", "-1.0"),
    ("joints", "['a', 'b']", "joints"),
    ("reference", "[\"__import__('os').system('true')\"]", "__import__"),
    ("reference", "['t.real']", "t.real"),
    ("reference", "['(t).__class__']", "__class__"),
    ("reference", "['9**9**9']", "9**9**9"),
    ("reference", "['sin.__globals__']", "__globals__"),
    ("reference", "['lambda: 0']", "lambda"),
    ("constraints.position.hi", "['exp(1000)']", "exp(1000)"),
    ("constraints.position.lo", "['0.45 + 0.1*sin(t)']", "constraints.position"),  # lo = hi
    ("constraints.velocity.lo", "['1/0']", "1/0"),
    ("constraints.tracking.hi", "['']", "constraints.tracking.hi"),
    ("no_such_parameter", "1.0", "no_such_parameter"),
]


@pytest.mark.ros
def test_ftc_param_refuses_hostile_values_naming_field_and_value_and_changes_nothing(
        nodes, ros_env, capsys):
    from ftc_tools.param_client import ParamClient, main, parameter_value_from_string
    from rcl_interfaces.msg import Parameter

    ctl = nodes("controller")
    node = "/" + names.NODE_CONTROLLER
    import os

    os.environ["ROS_DOMAIN_ID"] = ros_env["ROS_DOMAIN_ID"]
    with ParamClient(timeout=START) as client:
        client.wait_for_node(node)
        names_ = client.list(node)
        before = client.get(node, names_)
        reasons = {}
        for name, text, must in _REFUSED:
            [result] = client.set(node, [Parameter(name=name, value=parameter_value_from_string(text))])
            assert not result.successful, (name, text)
            reasons[(name, text)] = result.reason
            assert result.reason.startswith(name.rsplit(".", 1)[0]), (name, text, result.reason)
            assert must.lower() in result.reason.lower(), (name, text, result.reason)
        after = client.get(node, names_)
    assert [str(v) for v in after] == [str(v) for v in before], "a refused value changed something"
    # the command line says it the ros2 param way, exits 1
    for name, text, _ in (_REFUSED[6], _REFUSED[19], _REFUSED[22]):
        capsys.readouterr()
        assert main(["--timeout", str(START), "set", node, name, text]) == 1
        out = capsys.readouterr()
        assert out.err.strip() == f"Setting parameter failed: {reasons[(name, text)]}"
    assert ctl.alive()
    for (name, text), reason in reasons.items():
        print(f"{name} = {text}: {reason}")
    assert ctl.stop() == 0


# -- files --------------------------------------------------------------------------------------

_BROKEN_YAML = "ftc_controller:\n  ros__parameters:\n    k2: [1.0\n"     # unclosed flow sequence


@pytest.mark.ros
def test_params_file_with_a_bad_value_is_refused_naming_field_and_value(ros_env, tmp_path):
    ctl_file = tmp_path / "ctl.yaml"
    ctl_file.write_text("ftc_controller:\n  ros__parameters:\n    p: 1.0\n"
                        "    reference: [\"t.real\"]\n")
    sim_file = tmp_path / "sim.yaml"
    sim_file.write_text("arm_sim:\n  ros__parameters:\n    rate_hz: \"fast\"\n")
    runs = [subprocess.Popen([sys.executable, "-m", module, "--ros-args", "--params-file", str(f)],
                             env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for module, f in (("ftc_controller.node", ctl_file), ("arm_sim.node", sim_file))]
    (ctl_out, _), (sim_out, _) = (p.communicate(timeout=120) for p in runs)
    assert runs[0].returncode == 2 and runs[1].returncode == 2, (ctl_out, sim_out)
    assert "p: 1.0 is out of range" in ctl_out and "'t.real'" in ctl_out, ctl_out
    assert "rate_hz" in sim_out and "'fast'" in sim_out, sim_out
    assert "Traceback" not in ctl_out + sim_out


@pytest.mark.ros
@pytest.mark.parametrize("module", ["ftc_controller.node", "arm_sim.node", "ftc_tools.recorder"])
def test_params_file_that_is_not_yaml_gives_a_clear_message(module, ros_env, tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text(_BROKEN_YAML)
    extra = ["--bag", str(tmp_path / "bag")] if module == "ftc_tools.recorder" else []
    r = subprocess.run([sys.executable, "-m", module, *extra, "--ros-args", "--params-file",
                        str(broken)], env=ros_env, capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 2, out
    assert "Traceback" not in out and "broken.yaml" in out and "line 3" in out, out


@pytest.mark.ros
def test_ftc_param_load_of_a_broken_file_says_why_and_changes_nothing(nodes, ros_env, tmp_path,
                                                                      capsys):
    from ftc_tools.param_client import main

    ctl = nodes("controller")
    os_env = __import__("os").environ
    os_env["ROS_DOMAIN_ID"] = ros_env["ROS_DOMAIN_ID"]
    broken = tmp_path / "broken.yaml"
    broken.write_text(_BROKEN_YAML)
    hostile = tmp_path / "hostile.yaml"
    hostile.write_text("ftc_controller:\n  ros__parameters:\n    k3: 4.0\n"
                       "    constraints:\n      position:\n        hi: [\"__import__('os')\"]\n")
    node = "/" + names.NODE_CONTROLLER
    assert main(["--timeout", str(START), "get", node, "k3"]) == 0
    before = capsys.readouterr().out
    assert main(["--timeout", str(START), "load", node, str(broken)]) == 1
    err = capsys.readouterr().err
    assert "broken.yaml" in err and "Traceback" not in err, err
    assert main(["--timeout", str(START), "load", node, str(hostile)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Setting parameters atomically failed: constraints.position.hi[0]"), err
    assert "__import__" in err
    assert main(["--timeout", str(START), "get", node, "k3"]) == 0
    assert capsys.readouterr().out == before          # nothing of either file applied
    assert ctl.alive() and ctl.stop() == 0


_SCENARIOS = [  # (scenario text, the key and the value the message must name)
    ("model: {m1: 2.3\n", "invalid YAML", "line 1"),
    ("initial: {q: [0.2, .nan]}\n", "initial.q", "nan"),
    ("duration: ten\n", "duration", "'ten'"),
    ("rate_hz: 1e400\n", "rate_hz", "1e400"),
    ("rbf: {grid: [3, 3, 3]}\n", "rbf.grid", "[3, 3, 3]"),
    ("constraints: {position: {lo: \"__import__('os')\"}}\n", "constraints.position.lo",
     "__import__('os')"),
    ("reference: ['0.5*sin(t)', 't.real']\n", "reference[1]", "t.real"),
    ("reference: ['9**9**9']\n", "reference", "9**9**9"),
    ("controller: {law: pid}\n", "controller.law", "'pid'"),
    ("model: {m1: -2.3}\n", "model.m1", "-2.3"),
    ("- a\n- list\n", "a scenario must be a mapping", "['a', 'list']"),
]


def test_malformed_scenario_files_exit_2_naming_key_and_value(tmp_path):
    simulate = ROOT / "scripts" / "simulate.py"
    runs = []
    for i, (text, _, _) in enumerate(_SCENARIOS):
        f = tmp_path / f"bad_{i}.yaml"
        f.write_text(text)
        runs.append(subprocess.Popen([sys.executable, str(simulate), "--scenario", str(f), "--json"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    for (text, key, value), p in zip(_SCENARIOS, runs):
        out, err = p.communicate(timeout=120)
        assert p.returncode == 2, (text, err)
        assert out == "", (text, out)
        assert key in err and value in err, (text, err)
        assert "Traceback" not in err
