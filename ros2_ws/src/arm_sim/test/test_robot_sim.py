"""RobotSim (issue 17): any URDF in pybullet is the pinocchio model of the same file."""

import numpy as np
import pytest

from arm_scenario.rigid_body import RigidBodyModel
from arm_sim.robot_sim import RobotSim

IIWA = "kuka_iiwa/model.urdf"


def test_iiwa_mass_matrix_and_one_step_match_the_model():
    rng = np.random.default_rng(17)
    model = RigidBodyModel.from_file(IIWA)
    with RobotSim(IIWA) as sim:
        assert sim.n == 7 and sim.joints == model.joints
        assert np.all(sim.effort == 300.0)
        assert "<robot" in sim.urdf
        for _ in range(5):
            q = rng.uniform(-1.0, 1.0, 7)
            np.testing.assert_allclose(sim.mass_matrix(q), model.mass_matrix(q), atol=1e-12)
        q0, dq0 = rng.uniform(-0.5, 0.5, 7), rng.uniform(-0.3, 0.3, 7)
        tau = model.gravity(q0)                 # hold against gravity: small motion
        sim.reset(q0, dq0)
        q1, dq1 = sim.step(tau)
        # the model's acceleration over one 1 ms step (pybullet: semi-implicit Euler)
        ddq = model.forward_dynamics(q0, dq0, tau)
        np.testing.assert_allclose(dq1, dq0 + 1e-3 * ddq, atol=1e-6)
        assert sim.steps == 1 and sim.t == pytest.approx(1e-3)


def test_robot_sim_names_a_wrong_length_state():
    with RobotSim(IIWA) as sim:
        with pytest.raises(ValueError, match="q needs 7"):
            sim.reset([0.0] * 2, [0.0] * 7)


def test_make_sim_takes_joints_and_torque_limits_from_the_robot_file():
    from arm_sim.params import ConfigError, load_config
    from arm_sim.robot_sim import make_sim

    cfg = load_config({"robot_file": IIWA, "joints": [], "initial.q": [0.1] * 7, "initial.dq": [0.0] * 7,
                       "disturbance": ["0"]})
    sim, cfg = make_sim(cfg)
    try:
        assert cfg.n == 7 and cfg.joints[6] == "lbr_iiwa_joint_7"
        assert cfg.torque_limit == (300.0,) * 7          # the URDF's effort limits (default unset)
    finally:
        sim.close()
    bad = load_config({"robot_file": IIWA, "joints": [], "initial.q": [0.1] * 2, "initial.dq": [0.0] * 7})
    with pytest.raises(ConfigError, match="initial.q: needs 7 values"):
        make_sim(bad)


def test_the_stats_name_the_rated_torques_of_the_arm_simulated():
    # CE's normalisation goes into every /arm_sim/stats (and the bag): the robot file's effort
    # limits, the paper's (20, 5) for the two-link model, as Scenario.tau_rated has them
    import logging

    from arm_scenario.metrics import TAU_RATED
    from arm_sim.params import load_config
    from arm_sim.robot_sim import make_sim
    from arm_sim.stepping import Stepper

    log = logging.getLogger("test")
    for values, rated in (({"robot_file": IIWA, "joints": [], "initial.q": [0.1] * 7,
                            "initial.dq": [0.0] * 7, "disturbance": ["0"]}, [300.0] * 7),
                          ({}, list(TAU_RATED))):
        sim, cfg = make_sim(load_config(values))
        try:
            run = Stepper(cfg, sim, lambda *a: None, log)
            assert run.stats_dict()["tau_rated"] == rated
            assert run.stats_dict(final=True)["tau_rated"] == rated
        finally:
            sim.close()
