"""Issue 17: scenarios of n joints (``robot:``), the per-joint RBF layout, the offline plant of any URDF arm.

The two-link closed form is the oracle of the generic path: the paper's arm
written as a URDF and run through pinocchio's forward dynamics gives the
closed form's metrics.
"""

from pathlib import Path

import numpy as np
import pytest

from arm_scenario.model import ArmModel
from arm_scenario.rigid_body import RigidBodyModel
from arm_scenario.scenario import ScenarioError, load_scenario
from arm_scenario.urdf import write_urdf
from ftc_controller.core.offline import simulate
from ftc_controller.core.rbf import features, layout_from_spec, per_joint_layout

ROOT = Path(__file__).resolve().parent.parent
IIWA7 = ROOT / "scenarios" / "iiwa7.yaml"
PAPER = ROOT / "scenarios" / "paper.yaml"


def test_iiwa7_loads_as_a_seven_joint_robot_scenario():
    sc = load_scenario(IIWA7)
    assert sc.n == 7 and isinstance(sc.model, RigidBodyModel)
    assert sc.model.joints[0] == "lbr_iiwa_joint_1"
    assert sc.rbf["layout"] == "per_joint" and len(sc.rbf["lo"]) == 14
    assert sc.tau_rated == (300.0,) * 7          # the URDF's effort limits
    assert sc.signals.sample(0.0).pos_lo.shape == (7,)


def test_robot_scenario_refuses_a_two_entry_list_for_seven_joints():
    with pytest.raises(ScenarioError) as err:
        load_scenario(IIWA7, overrides={"reference": ["0.1*sin(t)", "0.1*sin(t)"]})
    assert err.value.key.startswith("reference")


def test_robot_scenario_names_an_unknown_joint():
    with pytest.raises(ScenarioError) as err:
        load_scenario(IIWA7, overrides={"robot": {"joints": ["lbr_iiwa_joint_1", "nope"] + ["x"] * 5}})
    assert err.value.key == "robot.joints" and "nope" in str(err.value)


def test_model_and_robot_together_are_refused():
    with pytest.raises(ScenarioError) as err:
        load_scenario(IIWA7, overrides={"model": {"m1": 1.0}})
    assert err.value.key == "model"


def test_per_joint_layout_is_eq4_on_each_joints_own_pair():
    n, grid, width = 3, [2, 3], 0.7
    lo, hi = [-1.0, -2.0], [1.0, 2.0]
    layout = per_joint_layout(n, grid, lo, hi, width)
    assert layout.size == n * 6 and layout.dim == 2 * n
    Z = np.array([0.3, -0.2, 0.9, 1.1, -0.4, 0.05])
    expected = []
    for i in range(n):
        for cq in np.linspace(lo[0], hi[0], grid[0]):
            for cdq in np.linspace(lo[1], hi[1], grid[1]):
                expected.append(np.exp(-((Z[i] - cq) ** 2 + (Z[n + i] - cdq) ** 2) / width ** 2))
    np.testing.assert_allclose(features(layout, Z), expected, rtol=1e-12)
    batch = np.stack([Z, -Z])
    np.testing.assert_allclose(features(layout, batch)[0], expected, rtol=1e-12)


def test_layout_from_spec_keeps_the_paper_grid():
    sc = load_scenario(PAPER)
    assert "layout" not in sc.rbf
    assert layout_from_spec(sc.rbf).size == 81


def test_iiwa7_offline_keeps_every_bound_over_its_first_second():
    # the whole 20 s run: 0 violations too (report of issue 17, scripts/simulate.py)
    result = simulate(load_scenario(IIWA7), duration=1.0)
    m = result.metrics
    assert m["completed"] and m["steps"] == 1000
    assert m["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    assert len(m["IAE_per_joint"]) == 7
    assert m["IAE"] == pytest.approx(sum(m["IAE_per_joint"]), rel=1e-12)


def test_the_paper_arm_as_a_urdf_gives_the_closed_form_metrics(tmp_path):
    paper = load_scenario(PAPER)
    path = write_urdf(paper.model, tmp_path / "two_link.urdf", joints=("joint1", "joint2"))
    robot = load_scenario({"robot": {"urdf": str(path), "g": paper.model.g},
                           "initial": paper.raw["initial"], "rbf": paper.raw["rbf"]})
    assert isinstance(robot.model, RigidBodyModel) and isinstance(paper.model, ArmModel)
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(robot.model.mass_matrix(q), paper.model.mass_matrix(q), rtol=1e-12)
    a = simulate(paper, duration=1.0, preset="robust_1khz").metrics
    b = simulate(robot, duration=1.0, preset="robust_1khz").metrics
    assert a["violations"] == b["violations"]
    for key in ("IAE", "ISE"):    # (CE: the URDF has no effort limits, so its rated torques differ)
        assert b[key] == pytest.approx(a[key], rel=1e-7), key
    np.testing.assert_allclose(b["max_abs_tau"], a["max_abs_tau"], rtol=1e-7)


def test_robot_description_topic_is_reliable_and_transient_local():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from ftc_msgs_py import names, qos

    p = qos.robot_description_profile()
    assert names.TOPIC_ROBOT_DESCRIPTION == "/robot_description"
    assert names.TOPIC_ROBOT_DESCRIPTION not in names.RECORDED_TOPICS
    assert p.durability == DurabilityPolicy.TRANSIENT_LOCAL and p.reliability == ReliabilityPolicy.RELIABLE
    assert p.depth == 1


def test_iiwa7_scenario_configures_both_nodes_for_seven_joints():
    # what start_system.py --scenario scenarios/iiwa7.yaml passes to the nodes
    from arm_sim.params import load_config
    from arm_sim.robot_sim import make_sim
    from ftc_controller.core.law import init_state, step
    from ftc_controller.settings import settings_from_defaults
    from ftc_tools.launcher import _scenario_parameters

    values = _scenario_parameters(str(IIWA7))
    ctl = values["ftc_controller"]
    assert ctl["robot_description"].lstrip().startswith("<") and len(ctl["joints"]) == 7
    settings = settings_from_defaults(**ctl)
    assert settings.n == 7 and isinstance(settings.law.model, RigidBodyModel)
    assert settings.law.model.joints == tuple(ctl["joints"])
    assert settings.law.rbf.size == 63 and settings.law.options["tau_limit"] == (300.0,) * 7
    sim, cfg = make_sim(load_config(values["arm_sim"]))
    try:
        assert cfg.joints == settings.joints and cfg.torque_limit == (300.0,) * 7
        q, dq = sim.state()
        sc = load_scenario(IIWA7)
        sim.reset(sc.q0, sc.dq0)
        q, dq = sim.state()
        state = init_state(0.0, q, dq, settings.law)
        tau, state, _ = step(0.0, q, dq, state, settings.law)
        assert tau.shape == (7,) and np.all(np.isfinite(tau))
    finally:
        sim.close()


def test_controller_refuses_seven_joints_without_a_robot_description():
    from ftc_controller.settings import settings_from_defaults

    with pytest.raises(ValueError, match="robot_description"):
        settings_from_defaults(joints=[f"j{i}" for i in range(7)])
