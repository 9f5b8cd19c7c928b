"""start_system.py --scenario: one scenario file configures simulator and controller.

No processes here: the children's command lines and the parameters file the
launcher writes for them (the end-to-end runs are test_start_system.py).
"""

import pytest
import yaml
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

from arm_scenario.scenario import default_scenario_path, load_scenario
from ftc_tools import launcher


def _run(tmp_path, argv):
    args = launcher.parse_args(argv)
    run = launcher.SystemRun(args, out=tmp_path / "run", env={})
    return args, run


def _params(run, node):
    files = [run.children[node].cmd[i + 1] for i, a in enumerate(run.children[node].cmd)
             if a == "--params-file"]
    return files, {k: parameter_value_to_python(v.value)
                   for k, v in parameter_dict_from_yaml_file(files[0], target_nodes=[node]).items()}


def test_the_default_is_the_papers_scenario_for_both_nodes(tmp_path):
    sc = load_scenario(default_scenario_path())
    args, run = _run(tmp_path, ["--lockstep"])
    assert args.duration == sc.duration
    _, sim = _params(run, "arm_sim")
    assert list(sim["initial.q"]) == sc.q0.tolist() and list(sim["disturbance"]) == sc.raw["disturbance"]
    assert sim["model.m1"] == sc.model.m1 and sim["rate_hz"] == sc.rate_hz
    _, ctl = _params(run, "ftc_controller")
    assert list(ctl["reference"]) == sc.raw["reference"] and ctl["law"] == sc.controller["law"]
    assert list(ctl["constraints.position.hi"]) == [sc.raw["constraints"]["position"]["hi"]]
    assert list(ctl["rbf.grid"]) == sc.rbf["grid"]
    assert "preset" not in ctl   # the system's preset: --preset, else the node's default


def test_a_scenario_file_configures_both_nodes_and_params_overrides_it(tmp_path):
    scenario = tmp_path / "mine.yaml"
    scenario.write_text(yaml.safe_dump({
        "model": {"lc1": 1.0, "lc2": 1.0}, "initial": {"q": [0.0, 0.05], "dq": [0.0, 0.0]},
        "duration": 2.0, "rate_hz": 500, "reference": "0.2*sin(t)",
        "controller": {"law": "npcsc", "gains": {"k2": 7.0}}}))
    user = tmp_path / "user.yaml"
    user.write_text("arm_sim:\n  ros__parameters:\n    rate_hz: 500.0\n")
    args, run = _run(tmp_path, ["--scenario", str(scenario), "--params", str(user)])
    assert args.duration == 2.0
    files, sim = _params(run, "arm_sim")
    assert files == [str(tmp_path / "run" / "scenario_params.yaml"), str(user.resolve())]  # --params last wins
    assert list(sim["initial.q"]) == [0.0, 0.05] and sim["model.lc1"] == 1.0 and sim["rate_hz"] == 500.0
    _, ctl = _params(run, "ftc_controller")
    assert ctl["law"] == "npcsc" and ctl["k2"] == 7.0 and list(ctl["reference"]) == ["0.2*sin(t)"]
    assert ctl["model.lc2"] == 1.0 and ctl["rate_hz"] == 500.0
    assert "duration:=2.0" in run.children["arm_sim"].cmd
    # --duration still wins over the scenario's
    args, run = _run(tmp_path, ["--scenario", str(scenario), "--duration", "0.5"])
    assert "duration:=0.5" in run.children["arm_sim"].cmd


def test_a_bad_scenario_is_refused_before_anything_starts_naming_key_and_value(tmp_path, capsys):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("initial: {q: [0.2, nope], dq: [0, 0]}\n")
    with pytest.raises(SystemExit):
        launcher.parse_args(["--scenario", str(scenario)])
    err = capsys.readouterr().err
    assert "--scenario" in err and "initial.q" in err and "nope" in err


def test_a_start_outside_the_bounds_or_the_funnel_is_taken_with_notes(tmp_path):
    # issue 15: the launcher no longer refuses these starts; the simulator starts there, the
    # controller's supervisor recovers (bounds) or re-plans the funnel (funnel), the notes say so
    outside = tmp_path / "outside.yaml"
    outside.write_text("initial: {q: [0.6, 0.1], dq: [0.4, 1.5]}\nduration: 2.0\n")
    args, run = _run(tmp_path, ["--scenario", str(outside)])
    _, sim = _params(run, "arm_sim")
    assert list(sim["initial.q"]) == [0.6, 0.1] and list(sim["initial.dq"]) == [0.4, 1.5]
    assert [n.split(" is ")[0] for n in args.scenario_notes] == ["initial.q: q[0] = 0.6", "initial.dq: dq[1] = 1.5"]
    assert all("begins in recovery" in n for n in args.scenario_notes)
    funnel = tmp_path / "funnel.yaml"
    funnel.write_text("constraints: {tracking: {lo: '-0.5', hi: '0.5'}}\n")
    args, _ = _run(tmp_path, ["--scenario", str(funnel)])
    assert len(args.scenario_notes) == 1 and "re-planned funnel" in args.scenario_notes[0]
    args, _ = _run(tmp_path, [])
    assert args.scenario_notes == []
