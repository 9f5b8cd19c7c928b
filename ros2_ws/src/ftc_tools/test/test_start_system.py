"""scripts/start_system.py end to end: real simulator, controller and recorder processes."""

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from _rosbag2_schema import check_metadata
from ftc_msgs_py import names
from ftc_tools import analysis, bag_reader
from ftc_tools.run_record import read_run

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[4]
START = [sys.executable, str(ROOT / "scripts" / "start_system.py")]


class _Launcher:
    """start_system.py as a child, its output collected by a thread."""

    def __init__(self, args, env):
        self.proc = subprocess.Popen(START + args, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, text, timeout=90):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if any(text in line for line in self.lines):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"{text!r} not seen; output:\n" + "".join(self.lines[-40:]))

    def finish(self, timeout=120):
        code = self.proc.wait(timeout=timeout)
        self._thread.join(timeout=5)
        return code, "".join(self.lines)


def _child_pid(launcher_pid, module):
    import psutil

    for child in psutil.Process(launcher_pid).children(recursive=True):
        if module in " ".join(child.cmdline()):
            return child.pid
    raise AssertionError(f"no child running {module}")


def _check_bag_against_run(out: Path):
    """The bag: valid metadata, every message decoded by rosbags, counts consistent with the nodes."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from test_bag_format import _rosbags_deserialize

    bag = out / "bag"
    meta = check_metadata(yaml.safe_load((bag / "metadata.yaml").read_text()))
    counts = {e["topic_metadata"]["name"]: e["message_count"] for e in meta["topics_with_message_count"]}
    rec_line = [l for l in (out / "logs" / "recorder.log").read_text().splitlines() if l.startswith('{"recorder"')]
    assert json.loads(rec_line[-1])["recorder"]["counts"] == counts
    store = get_typestore(Stores.EMPTY)
    seen = dict.fromkeys(counts, 0)
    with Reader(bag) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, _t, raw in reader.messages():
            _rosbags_deserialize(store, raw, conn.msgtype)
            seen[conn.topic] += 1
    assert seen == counts
    b = bag_reader.open_bag(bag)
    assert not b.truncated and b.counts() == counts
    # every state the simulator published is in the bag or counted as missing by the analysis
    # (states are lost only if the recorder is starved for longer than the simulator's
    # publisher keeps them: test_recorder shows none lost with qos.publisher_profile)
    sim = json.loads((out / "arm_sim_stats.json").read_text())
    js = b.topic(names.TOPIC_JOINT_STATES)
    first = round(js.fields["stamp"][0] * 1000)
    missing = analysis.loop_statistics(read_run(bag, rebuild_metadata=False))["missing_steps"]
    assert js.count + missing + first == sim["steps"] + 1, (js.count, missing, first, sim["steps"])
    clock = b.topic(names.TOPIC_CLOCK).fields["stamp"]
    assert round((clock[-1] - clock[0]) * 1000) + 1 >= counts[names.TOPIC_CLOCK]
    assert counts[names.TOPIC_SIM_STATS] >= 1 and counts[names.TOPIC_CONTROLLER_STATS] >= 1
    return counts


def _assert_engaged_on_state_0(out: Path):
    """The controller's first diagnostics answer state 0, engaged, and every state is in once.

    Fails on the start-up race (arm_sim module doc): states published before the
    simulator and the controller matched each other, or taken late by a starved
    controller, leave the arm out of its bounds at t = 43 ms, and the controller
    does not engage there (test_start_handshake shows the simulator's side alone).
    """
    import numpy as np
    from ftc_msgs_py.layouts import DIAGNOSTICS, FLAGS

    data = bag_reader.open_bag(out / "bag").read()
    diag = data[names.TOPIC_DIAGNOSTICS].fields["data"]
    t0 = float(diag[0, DIAGNOSTICS.offsets["t"][0]])
    flags0 = int(diag[0, DIAGNOSTICS.offsets["flags"][0]])
    assert t0 == 0.0 and flags0 & FLAGS["engaged"], (
        f"the controller's first diagnostics: t = {t0}, flags {flags0}\n"
        + (out / "logs" / "arm_sim.log").read_text()[-3000:]
        + (out / "logs" / "ftc_controller.log").read_text()[-3000:])
    # state 0 is published once: stamps strictly increasing on the 1 ms grid, from 0 (gaps, if
    # a starved recorder lost states, are _check_bag_against_run's missing steps)
    stamps = data[names.TOPIC_JOINT_STATES].fields["stamp"]
    steps = np.round(stamps * 1000).astype(np.int64)
    assert steps[0] == 0 and np.all(np.diff(steps) >= 1), np.unique(np.diff(steps))
    assert np.allclose(stamps, steps * 1e-3, atol=1e-9)


def _assert_same_metrics(summary, analyzed):
    for key in ("IAE", "ISE", "CE", "violations", "max_abs_tau", "steps", "completed", "bag",
                "rate_hz", "late_steps", "latency_us", "dropped"):
        assert summary[key] == analyzed[key], key


@pytest.mark.parametrize("clock", ["realtime", "lockstep"])
def test_a_short_run_records_a_bag_whose_analysis_equals_the_runs_summary(tmp_path, ros_env, clock):
    out = tmp_path / "run"
    args = ["--duration", "2", "--out", str(out), "--summary-json", str(tmp_path / "s.json")]
    if clock == "lockstep":
        args += ["--lockstep", "--no-figures"]
    code, text = _Launcher(args, ros_env).finish()
    assert code == 0, text
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary == json.loads((out / "summary.json").read_text())
    assert summary["run"]["stopped_by"] == "duration" and summary["run"]["clock"] == clock
    assert summary["run"]["exit_codes"] == {"recorder": 0, "arm_sim": 0, "ftc_controller": 0}
    assert summary["steps"] > 0 and summary["bag"] == str(out / "bag")
    assert "IAE" in text and "latency JointState->command" in text
    _check_bag_against_run(out)
    _assert_engaged_on_state_0(out)
    assert summary["run"]["start_signal"].startswith("ok"), summary["run"]["start_signal"]
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(out / "bag"),
                          "--json", str(tmp_path / "a.json"), "--no-figures"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    _assert_same_metrics(summary, json.loads((tmp_path / "a.json").read_text()))
    if clock == "realtime":
        assert sorted(p.name for p in (out / "figures").glob("*.png")) == [f"fig{i}.png" for i in range(3, 9)]


def test_ctrl_c_mid_run_stops_everything_and_finalises_the_bag(tmp_path, ros_env):
    out = tmp_path / "run"
    run = _Launcher(["--duration", "0", "--out", str(out), "--no-figures"], ros_env)
    run.wait_for("[start_system] running")
    run.wait_for("ftc_param.py set /ftc_controller")  # --duration 0 says how to retune
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "ftc_param.py"), "set", "/ftc_controller",
                          "k2", "7.0"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    time.sleep(1.0)
    run.proc.send_signal(signal.SIGINT)
    code, text = run.finish()
    assert code == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run"]["stopped_by"] == "ctrl-c"
    assert summary["run"]["exit_codes"] == {"recorder": 0, "arm_sim": 0, "ftc_controller": 0}
    counts = _check_bag_against_run(out)
    assert counts[names.TOPIC_JOINT_STATES] > 500
    # the retune is in the bag, at the sim time it took effect
    [retune] = [r for r in summary["retunes"] if r["name"] == "k2"]
    assert retune["value"] == 7.0 and retune["node"] == "/ftc_controller"
    assert 0.0 < retune["t_sim"] < counts[names.TOPIC_JOINT_STATES] * 1e-3 + 0.01


def test_a_killed_child_stops_the_others_and_the_summary_names_it(tmp_path, ros_env):
    out = tmp_path / "run"
    run = _Launcher(["--duration", "0", "--out", str(out), "--no-figures"], ros_env)
    run.wait_for("[start_system] running")
    time.sleep(1.0)
    import os

    os.kill(_child_pid(run.proc.pid, "ftc_controller.node"), signal.SIGKILL)
    code, text = run.finish()
    assert code == 1, text
    summary = json.loads((out / "summary.json").read_text())
    failed = summary["run"]["failed"]
    assert failed["node"] == "ftc_controller" and failed["exit_code"] == -signal.SIGKILL
    assert failed["last_lines"] and "ftc_controller" in "\n".join(failed["last_lines"])
    assert "FAILED: ftc_controller exited with code -9" in text
    assert summary["run"]["exit_codes"]["recorder"] == 0 and summary["run"]["exit_codes"]["arm_sim"] == 0
    bag = bag_reader.open_bag(out / "bag")
    assert not bag.truncated and bag.counts()[names.TOPIC_JOINT_STATES] > 0


def test_no_record_run_takes_metrics_from_the_live_diagnostics_and_passes_preset_and_params(tmp_path, ros_env):
    out = tmp_path / "run"
    params = ROOT / "ros2_ws" / "src" / "ftc_controller" / "config" / "ftc_controller.yaml"
    code, text = _Launcher(["--duration", "1", "--lockstep", "--no-record", "--no-figures", "--out", str(out),
                            "--preset", "robust_1khz", "--params", str(params)], ros_env).finish()
    assert code == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bag"] is None and not (out / "bag").exists()
    sim = json.loads((out / "arm_sim_stats.json").read_text())
    # lockstep: every state answered; the steps the launcher got plus those it says it missed
    # (a launcher starved of CPU loses some, the controller's stats count what it sent)
    missed = summary["diagnostics_missed"] or 0
    assert summary["steps"] + missed == sim["steps"] + 1 == 1001
    assert summary["rate_hz"] == sim["rate_hz"] and summary["latency_us"]["p50"] == sim["answer_latency_us"]["p50"]
    assert "preset robust_1khz" in (out / "logs" / "ftc_controller.log").read_text()
    assert summary["run"]["params"] == str(params) and summary["run"]["preset"] == "robust_1khz"


_FOREIGN = r"""
import sys, time
from ftc_msgs_py import dds, names
dds.ensure_local_dds()
import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("ftc_test_foreign", start_parameter_services=False)
pub = node.create_publisher(JointState, names.TOPIC_JOINT_STATES, QoSProfile(depth=10))
msg = JointState(name=list(names.JOINTS), position=[3.0, -3.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
print("publishing", flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    pub.publish(msg)
    time.sleep(0.05)
"""


def test_no_record_run_draws_figures_from_the_live_diagnostics_and_names_a_foreign_publisher(
        tmp_path, ros_env):
    """--no-record: figures from the diagnostics the launcher received; the summary's violation
    counts are its intervals' steps; a foreign JointState publisher is named, live and in the summary."""
    out = tmp_path / "run"
    foreign = subprocess.Popen([sys.executable, "-c", _FOREIGN, "120"], env=ros_env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert foreign.stdout.readline().strip() == "publishing"
        code, text = _Launcher(["--duration", "1", "--no-record", "--out", str(out)], ros_env).finish()
    finally:
        foreign.terminate()
        foreign.wait(timeout=10)
    summary = json.loads((out / "summary.json").read_text())
    assert "figures failed" not in text, text
    assert summary["figures"] and all(Path(p).is_file() for p in summary["figures"]), text
    assert all(str(out / "figures") in p for p in summary["figures"])
    for bound, count in summary["violations"].items():
        intervals = summary["violation_intervals"][bound]
        if len(intervals) < 20:   # the summary lists at most 20
            assert sum(i["steps"] for i in intervals) == count, (bound, count, intervals)
    assert summary["run"]["foreign_joint_state_publishers"] == ["/ftc_test_foreign"], summary["run"]
    assert "/ftc_test_foreign publishes on /joint_states" in text, text
    assert code in (0, 1), text


def test_a_controller_taking_its_model_from_the_simulators_robot_description_runs(tmp_path, ros_env):
    # issue 17: robot_description '' and robot_description_topic /robot_description: the controller
    # is up (waiting on the topic) before the simulator exists, configures from the URDF the
    # simulator publishes, and only then reads /joint_states (the simulator holds state 0 until then)
    out = tmp_path / "run"
    params = tmp_path / "topic.yaml"
    params.write_text("ftc_controller:\n  ros__parameters:\n    robot_description: ''\n"
                      "    robot_description_topic: /robot_description\n")
    code, text = _Launcher(["--duration", "1", "--lockstep", "--no-record", "--no-figures", "--out", str(out),
                            "--preset", "robust_1khz", "--params", str(params)], ros_env).finish()
    assert code == 0, text
    log = (out / "logs" / "ftc_controller.log").read_text()
    assert "not configured: no usable robot description received on /robot_description" in log
    ready = next(line for line in log.splitlines() if "ready: " in line)
    assert "model from /robot_description (" in ready and "joints ['joint1', 'joint2']" in ready
    summary = json.loads((out / "summary.json").read_text())
    missed = summary["diagnostics_missed"] or 0
    assert summary["steps"] + missed == 1001 and summary["completed"] is True
    assert summary["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
