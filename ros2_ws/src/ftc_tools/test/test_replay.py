"""Controller replay (ftc_tools.replay) against bags of a run made here with the node's own loop.

The test bags are what the system records: real CDR JointStates, commands,
labelled diagnostics (``ftc_controller.loop.ControlLoop``, the node's per-state
logic, on a numpy plant of the paper's arm) and ``ParameterEvent``s (one
declaration per parameter, as ``declare_parameter`` publishes them, and a
retune of ``k2`` during the run), written with the project's ``bag_writer``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_msgs_py import names, qos

ROOT = Path(__file__).resolve().parents[4]
T0_NS = 1_700_000_000_000_000_000
DT = 1e-3


def _param_msg(name, value):
    from rcl_interfaces.msg import Parameter

    from ftc_tools.param_client import python_to_parameter_value

    return Parameter(name=name, value=python_to_parameter_value(value))


def _event(stamp_s: float, *, new=None, changed=None):
    from rcl_interfaces.msg import ParameterEvent

    ev = ParameterEvent(node="/" + names.NODE_CONTROLLER)
    ns = int(round(stamp_s * 1e9))
    ev.stamp.sec, ev.stamp.nanosec = divmod(ns, 1_000_000_000)
    ev.new_parameters = [_param_msg(k, v) for k, v in (new or {}).items()]
    ev.changed_parameters = [_param_msg(k, v) for k, v in (changed or {}).items()]
    return ev


#: Gentler gains than the paper's: the paper preset at 1 kHz saturates the torque within
#: 0.1 s on this plant (issue 7), which would hide torque differences behind the limit.
GENTLE = {"k2": 2.0, "k4": 1.0, "omega": 0.05}


def make_run_bag(path: Path, *, steps: int = 600, retune_step: int | None = 300,
                 retune: dict | None = None, declare: bool = True, base: dict | None = None,
                 stamp_lag: int = 0, stats: dict | None = None) -> dict:
    """Write a bag of a closed-loop run; returns the values and what the loop commanded.

    ``base``: values on the schema defaults (default :data:`GENTLE`). The loop
    applies the retune from ``retune_step`` on; its event is stamped with the
    previous step's time (the controller's /clock when the request came), plus
    ``stamp_lag`` steps (a /clock message that overtook the JointState).
    ``stats``: one ``/ftc_controller/stats`` JSON record written at the end.
    """
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from ftc_controller import schema
    from arm_scenario.model import ArmModel, forward_dynamics
    from ftc_controller.loop import ControlLoop
    from ftc_controller.settings import build_settings
    from ftc_msgs_py.convert import (fill_command, fill_joint_state, make_command,
                                     make_joint_state, stamp_to_sec)
    from ftc_msgs_py.layouts import DIAGNOSTICS
    from ftc_tools.bag_writer import BagWriter

    retune = retune or {"k2": 3.0}
    values = {k: v for k, v in schema.defaults().items() if not schema.SPECS[k].rclpy}
    values.update(GENTLE if base is None else base)
    settings = build_settings(values)
    loop = ControlLoop(settings)
    w = BagWriter(path)
    for topic in (names.TOPIC_JOINT_STATES, names.TOPIC_COMMANDS, names.TOPIC_DIAGNOSTICS,
                  names.TOPIC_PARAMETER_EVENTS, names.TOPIC_CONTROLLER_STATS):
        w.add_topic(topic, names.TOPIC_TYPES[topic], qos.bag_qos_dicts(topic))
    log = T0_NS
    if declare:
        for name, value in values.items():   # one event per declare_parameter, stamp 0
            event = _event(0.0, new={name: value})
            w.write(names.TOPIC_PARAMETER_EVENTS, serialize_message(event), log)
            log += 1000
    model = ArmModel()
    q, dq = np.array([0.2, 0.1]), np.array([0.4, 0.5])
    js = make_joint_state(names.JOINTS)
    cmd = make_command(2)
    diag = Float64MultiArray(layout=DIAGNOSTICS.to_msg_layout())
    taus = []
    for k in range(steps):
        t_k = k * DT
        log = T0_NS + 10_000_000 + k * 1_000_000
        if retune_step is not None and k == retune_step:
            new_values = {**values, **schema.expand_request(values, retune)}
            loop.set_settings(build_settings(new_values, previous=loop.settings))
            ev = _event((k - 1 + stamp_lag) * DT, changed=retune)
            w.write(names.TOPIC_PARAMETER_EVENTS, serialize_message(ev), log - 500_000)
        # effort: the torque applied over the last step, as the simulator reports it
        applied = taus[-1] if taus else np.zeros(2)
        fill_joint_state(js, t_k, q, dq, applied)
        w.write(names.TOPIC_JOINT_STATES, serialize_message(js), log)
        t = stamp_to_sec(js.header.stamp)
        status = loop.on_state(t, np.array(js.position), np.array(js.velocity), now=t,
                               effort=list(js.effort))
        assert status == "stepped", loop.outside
        tau = loop.tau.copy()
        taus.append(tau)
        fill_command(cmd, tau)
        w.write(names.TOPIC_COMMANDS, serialize_message(cmd), log + 200_000)
        diag.data = loop.diag.tolist()
        w.write(names.TOPIC_DIAGNOSTICS, serialize_message(diag), log + 210_000)
        d = np.array([0.5 * np.sin(t_k) + 0.7 * np.cos(t_k), 0.5 * np.cos(t_k) + 0.4 * np.sin(t_k)])
        ddq = forward_dynamics(model, q, dq, tau + d)
        q, dq = q + DT * dq, dq + DT * ddq
    if stats is not None:
        from std_msgs.msg import String

        w.write(names.TOPIC_CONTROLLER_STATS, serialize_message(String(data=json.dumps(stats))),
                log + 300_000)
    w.close()
    return {"values": values, "tau": np.array(taus)}


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "bag"
    info = make_run_bag(path)
    return path, info


def test_replay_with_recorded_parameters_reproduces_the_recorded_commands(run_bag):
    from ftc_tools.replay import replay

    path, info = run_bag
    result = replay(path)
    assert result.inp.history.source == "parameter_events"
    assert result.inp.history.filled == []
    assert [r.changes for r in result.inp.history.retunes] == [{"k2": 3.0}]
    # the retune took effect at step 300, where the loop applied it
    assert result.reproduction.switches == [300]
    # same law, same inputs, same order of operations: float round-off at most (1e-12 N m)
    assert max(result.check["max_abs"]) <= 1e-12
    assert not np.any(result.inp.recorded["flags"].astype(int) & 2), "test run saturated"
    np.testing.assert_allclose(result.replayed.trace["tau"], info["tau"], rtol=0, atol=1e-12)
    m = result.comparison["metrics"]
    assert m["recorded"]["CE"] == pytest.approx(m["replayed"]["CE"], rel=1e-12)


@pytest.mark.parametrize("lag", [-1, 1])
def test_replay_finds_the_retune_step_when_the_event_stamp_is_a_step_off(tmp_path, lag):
    from ftc_tools.replay import replay

    path = tmp_path / "bag"
    make_run_bag(path, steps=330, stamp_lag=lag)
    result = replay(path)
    # the stamp alone says step 300 + lag; the recorded torque says 300
    assert result.reproduction.switches == [300]
    assert max(result.check["max_abs"]) <= 1e-12


def test_replay_ignoring_the_retune_differs_only_after_it(run_bag):
    from ftc_tools.replay import replay

    path, _ = run_bag
    # pinning k2 at its initial value removes the recorded retune's effect
    result = replay(path, sets=["k2=2"])
    assert result.replayed.ignored_retunes == ["k2"]
    d = np.abs(result.replayed.trace["tau"] - result.inp.recorded["tau"]).max(axis=1)
    assert np.all(d[:300] <= 1e-12)
    assert d[300:].max() > 1e-3


def test_replay_cli_with_other_gain_writes_report_figures_and_json(run_bag, tmp_path):
    path, _ = run_bag
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(path),
                           "--replay-controller", "--set", "k2=9.0", "--set", "eta=20.0",
                           "--replay-out", str(out)],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "replay.json").read_text())
    assert doc["parameters"]["overrides"] == {"k2": 9.0, "eta": 20.0}
    assert max(doc["reproduction"]["max_abs"]) <= 1e-12
    assert min(doc["difference"]["tau"]["max_abs"]) > 1e-3
    # open loop: the recorded motion is the same, so the tracking metrics agree
    assert doc["metrics"]["replayed"]["IAE"] == pytest.approx(doc["metrics"]["recorded"]["IAE"])
    assert doc["metrics"]["replayed"]["CE"] != doc["metrics"]["recorded"]["CE"]
    assert max(doc["signals"]["Wphi"]["max_abs"]) > 0.0
    for name in ("replay_torque.png", "replay_signals.png"):
        assert (out / name).stat().st_size > 10_000
    assert "max |d|" in proc.stdout and "replay_torque.png" in proc.stdout


def test_replay_without_declarations_falls_back_to_defaults_loudly(tmp_path):
    from ftc_tools.replay import replay

    path = tmp_path / "bag"
    make_run_bag(path, steps=200, retune_step=None, declare=False, base={})
    result = replay(path)
    assert result.inp.history.source == "defaults_file"
    assert any("defaults" in n and "recorder" in n for n in result.notes())
    # the run used the defaults, so the defaults reproduce it
    assert max(result.check["max_abs"]) <= 1e-12
    proc = subprocess.run([sys.executable, "-m", "ftc_tools.replay", str(path), "--replay-out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, MPLBACKEND="Agg"))
    assert proc.returncode == 0, proc.stderr
    assert "WARNING" in proc.stderr and "DEFAULTS FILE" in proc.stdout


def test_replay_without_declarations_takes_law_and_preset_from_the_stats(tmp_path):
    from ftc_tools.replay import recorded_parameters
    from ftc_tools.run_record import read_run

    path = tmp_path / "bag"
    make_run_bag(path, steps=20, retune_step=None, declare=False, stats={"law": "npcsc",
                                                                         "preset": "paper"})
    hist = recorded_parameters(read_run(path))
    assert hist.initial["law"] == "npcsc" and hist.initial["preset"] == "paper"
    assert any("stats" in n for n in hist.notes)


def test_replay_refuses_unknown_and_invalid_parameters(run_bag):
    from ftc_tools.replay import ReplayError, load_overrides, replay

    path, _ = run_bag
    with pytest.raises(ReplayError, match="unknown controller parameter"):
        load_overrides(sets=["k99=1.0"])
    with pytest.raises(ReplayError, match="NAME=VALUE"):
        load_overrides(sets=["k2"])
    with pytest.raises(ReplayError, match="p"):
        replay(path, sets=["p=1.5"])   # schema range 0 < p < 1
    assert load_overrides(sets=["k2=7"]) == {"k2": 7.0}   # an integer for a double is taken


def test_replay_params_file_pins_its_values(run_bag, tmp_path):
    from ftc_tools.replay import replay

    path, _ = run_bag
    f = tmp_path / "gains.yaml"
    f.write_text("ftc_controller:\n  ros__parameters:\n    k4: 3.0\n")
    result = replay(path, params_file=f)
    assert result.replayed.overrides == {"k4": 3.0}
    assert min(result.comparison["difference"]["tau"]["max_abs"]) > 1e-3


def test_replay_reads_the_bag_once_and_replays_a_run_record_without_it(run_bag, tmp_path, monkeypatch):
    import shutil

    from _reads import count_passes
    from ftc_tools.analyze_bag import main as analyze_bag_main
    from ftc_tools.replay import replay
    from ftc_tools.run_record import read_run

    path, info = run_bag
    passes = count_passes(monkeypatch)
    code = analyze_bag_main([str(path), "--replay-controller", "--set", "k2=9.0",
                             "--replay-out", str(tmp_path / "out")])
    assert code == 0 and len(passes) == 1
    from_path = replay(path, sets=["k2=9.0"])
    assert len(passes) == 2
    copy = tmp_path / "bag"
    shutil.copytree(path, copy)
    record = read_run(copy)
    shutil.rmtree(copy)   # no bag any more: the record is all the replay has
    from_record = replay(record, sets=["k2=9.0"])
    assert len(passes) == 3
    assert from_record.bag == str(copy)
    assert from_record.reproduction.switches == from_path.reproduction.switches == [300]
    np.testing.assert_array_equal(from_record.replayed.trace["tau"], from_path.replayed.trace["tau"])
    np.testing.assert_allclose(from_record.reproduction.trace["tau"], info["tau"], rtol=0, atol=1e-12)
    assert from_record.comparison["metrics"] == from_path.comparison["metrics"]
