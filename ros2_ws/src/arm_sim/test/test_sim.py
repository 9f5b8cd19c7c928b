"""Sim applies exactly the torque it is given, keeps its own client, resets."""

import numpy as np
import pytest

from arm_sim.sim import Sim
from arm_scenario.model import ArmModel, forward_dynamics, gravity


def test_gravity_torque_holds_the_arm_still():
    # tau = G(q) (core model) cancels gravity exactly: the arm must not move
    model = ArmModel()
    q0 = np.array([0.3, -0.4])
    with Sim(model) as sim:
        sim.reset(q0, (0.0, 0.0))
        tau = gravity(model, q0)
        for _ in range(500):
            q, dq = sim.step(tau)
    np.testing.assert_allclose(q, q0, atol=1e-9)
    np.testing.assert_allclose(dq, 0.0, atol=1e-9)


def test_torque_is_reapplied_every_step_not_latched():
    # TORQUE_CONTROL lasts one stepSimulation: a push then zero torque must equal
    # a free fall started from the pushed state (gravity off, so velocity stays constant)
    model = ArmModel(g=0.0)
    with Sim(model) as sim:
        sim.reset((0.0, 0.0), (0.0, 0.0))
        sim.step((1.0, 0.0))
        _, dq1 = sim.step((0.0, 0.0))
        for _ in range(100):
            _, dq = sim.step((0.0, 0.0))
    # with zero torque and no gravity the generalized momentum M dq is conserved, dq changes
    # only through M(q2); over 0.1 s of tiny motion it stays within 1e-4 of dq after the push
    np.testing.assert_allclose(dq, dq1, atol=1e-4)
    assert np.abs(dq1).max() > 1e-4  # the push itself happened


def test_joint_damping_is_a_viscous_torque_minus_b_dq():
    b = 0.5
    model = ArmModel(g=0.0)
    q0, dq0 = np.array([0.2, 0.2]), np.array([1.0, -0.5])
    with Sim(model, damping=(b, b)) as sim:
        sim.reset(q0, dq0)
        for _ in range(1000):
            q, dq = sim.step((0.0, 0.0))
    x, h = np.concatenate([q0, dq0]), 1e-4
    for _ in range(10000):  # Euler at 0.1 ms is plenty for this smooth decay (first-order 1e-4)
        x = x + h * np.concatenate([x[2:], forward_dynamics(model, x[:2], x[2:], -b * x[2:])])
    # measured difference 4e-4 rad: pybullet's own first-order step at 1 ms
    np.testing.assert_allclose(q, x[:2], atol=2e-3)
    np.testing.assert_allclose(dq, x[2:], atol=2e-3)


def test_coulomb_friction_holds_against_a_smaller_torque():
    model = ArmModel(g=0.0)
    with Sim(model, friction=(1.0, 1.0)) as sim:
        sim.reset((0.2, 0.2), (0.0, 0.0))
        for _ in range(1000):
            q, _ = sim.step((0.5, 0.2))
    # pybullet's friction motor is a soft constraint: measured creep 5e-4 rad in 1 s;
    # without friction the same torques move the joints by 0.035 and 0.18 rad
    np.testing.assert_allclose(q, (0.2, 0.2), atol=3e-3)


def test_reset_restores_state_and_clock():
    with Sim() as sim:
        sim.reset((0.2, 0.1), (0.4, 0.5))
        for _ in range(10):
            sim.step((0.0, 0.0))
        assert sim.steps == 10 and sim.t == pytest.approx(0.01)
        sim.reset((0.2, 0.1), (0.4, 0.5))
        q, dq = sim.state()
        assert sim.steps == 0 and sim.t == 0.0
    np.testing.assert_array_equal(q, (0.2, 0.1))
    np.testing.assert_array_equal(dq, (0.4, 0.5))


def test_two_sims_in_one_process_are_independent_and_identical():
    with Sim() as a, Sim() as b:
        a.reset((0.2, 0.1), (0.4, 0.5))
        b.reset((0.2, 0.1), (0.4, 0.5))
        for _ in range(200):
            qa, _ = a.step((1.0, 0.3))
        for _ in range(200):
            qb, _ = b.step((1.0, 0.3))
    np.testing.assert_array_equal(qa, qb)  # same inputs, same client-local physics: bitwise


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_sim_rejects_bad_dt(dt):
    with pytest.raises(ValueError, match="dt"):
        Sim(dt=dt)


def test_reset_rejects_non_finite_state():
    with Sim() as sim, pytest.raises(ValueError, match="dq"):
        sim.reset((0.0, 0.0), (float("nan"), 0.0))


def test_gui_without_a_display_raises_instead_of_exiting(monkeypatch):
    # pybullet's own GUI start calls exit(1) when there is no X server; Sim checks first
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="gui: .*DISPLAY is not set"):
        Sim(gui=True)


def test_a_tiny_negative_latency_sample_does_not_lift_the_percentiles():
    # found by the proof helper: 98 samples at 500 us and two at -30 us gave p99 99980 us
    from arm_sim.stats import RunStats

    s = RunStats(2, "realtime", 1000.0)
    for _ in range(98):
        s.add_latency(5e-4)
    s.add_latency(-3e-5)
    s.add_latency(-3e-5)
    lat = s.latency_us()
    assert lat["p99"] <= lat["max"] + 10.0  # one 10 us bin of resolution
