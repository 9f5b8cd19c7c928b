"""scenarios/iiwa7.yaml through ROS (issue 17): start_system.py's summaries of a 7-joint run.

Both summary paths, each a 1 s lockstep run of the real simulator and controller:

- ``--no-record``: the metrics of the diagnostics the launcher received
  (``run_monitor.no_record_report``); it crashed, summarising 7 joints with the
  paper's two rated torques (shapes (7,) and (2,));
- recorded: the bag's analysis (``analysis.analyze``, also ``analyze_bag.py``); its CE
  was 1790 where the offline run of the same scenario gives 0.0199 (2 s): the bag
  named no rated torque, so every joint was normalised by 1 N m instead of the
  URDF's 300.

CE's rated torques are the scenario's own (``Scenario.tau_rated``: the URDF's effort
limits), as ``simulate.py`` uses them; the simulator names them in its stats.
Lockstep keeps the ROS run close to the offline one: measured at 1 s, CE 0.0186604
through ROS against 0.0186603 offline (pybullet against pinocchio's plant, one step
more), so 1 % tells a right normalisation from one 300^2 = 90,000 times off.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from arm_scenario.metrics import summarize
from arm_scenario.scenario import load_scenario
from ftc_controller.core.offline import simulate
from ftc_tools.run_record import read_run

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent
IIWA7 = ROOT / "scenarios" / "iiwa7.yaml"
START = [sys.executable, str(ROOT / "scripts" / "start_system.py"), "--scenario", str(IIWA7),
         "--duration", "1", "--lockstep", "--no-figures"]


@pytest.fixture(scope="module")
def offline():
    sc = load_scenario(IIWA7)
    return sc, simulate(sc, duration=1.0).metrics


def _start_system(out: Path, env, *extra) -> dict:
    res = subprocess.run(START + ["--out", str(out), *extra], env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


def _assert_seven_joint_summary(summary, sc, offline_metrics):
    assert summary["completed"] is True and summary["steps"] > 0
    assert summary["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    assert summary["CE"] == pytest.approx(offline_metrics["CE"], rel=1e-2)
    assert summary["IAE"] == pytest.approx(offline_metrics["IAE"], rel=1e-2)
    assert summary["tau_rated"] == list(sc.tau_rated) == [300.0] * 7
    assert len(summary["IAE_per_joint"]) == len(summary["max_abs_tau"]) == 7


def test_iiwa7_no_record_summary_takes_the_scenarios_rated_torques(tmp_path, ros_env, offline):
    sc, metrics = offline
    summary = _start_system(tmp_path / "run", ros_env, "--no-record")
    assert summary["bag"] is None
    _assert_seven_joint_summary(summary, sc, metrics)


def test_iiwa7_recorded_summary_and_analyze_bag_take_the_scenarios_rated_torques(
        tmp_path, ros_env, offline):
    sc, metrics = offline
    out = tmp_path / "run"
    summary = _start_system(out, ros_env)
    _assert_seven_joint_summary(summary, sc, metrics)
    # the bag alone says how to normalise CE: analyze_bag.py gives the run's numbers
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(out / "bag"),
                          "--json", str(tmp_path / "a.json"), "--no-figures"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    analyzed = json.loads((tmp_path / "a.json").read_text())
    for key in ("IAE", "ISE", "CE", "violations", "max_abs_tau", "steps", "tau_rated"):
        assert analyzed[key] == summary[key], key
    # and the metrics of the recorded trace with the scenario's rated torques are those numbers
    assert summarize(read_run(out / "bag").trace, tau_rated=sc.tau_rated)["CE"] == summary["CE"]
