"""pybullet's arm (arm_sim.Sim) is the paper's model (arm_scenario.model).

Reference values come from the core model itself (Section 4 of Lou, Wen,
Shavetov 2025), evaluated at the same states.
"""

import numpy as np
import pytest

from arm_sim.sim import Sim
from arm_scenario.model import (ArmModel, coriolis_matrix, forward_dynamics, gravity,
                                        mass_matrix)

LCS = (0.5, 1.0)  # lc = l/2 (default) and lc = l (the reading that gives the paper's CE)


def _rk4_free_fall(model, q0, dq0, duration, h):
    """The core model with tau = 0, RK4 at step h; states every step, (N+1, 4)."""
    zero = np.zeros(2)

    def f(x):
        return np.concatenate([x[2:], forward_dynamics(model, x[:2], x[2:], zero)])

    x = np.concatenate([q0, dq0]).astype(float)
    out = [x]
    for _ in range(int(round(duration / h))):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


def _sim_free_fall(model, q0, dq0, duration, dt):
    with Sim(model, dt=dt) as sim:
        sim.reset(q0, dq0)
        out = [np.concatenate(sim.state())]
        for _ in range(int(round(duration / dt))):
            out.append(np.concatenate(sim.step((0.0, 0.0))))
    return np.array(out)


@pytest.mark.parametrize("lc", LCS)
def test_pybullet_mass_matrix_and_bias_equal_core_model_at_random_states(lc):
    model = ArmModel(lc1=lc, lc2=lc)
    rng = np.random.default_rng(20250815)
    q = rng.uniform(-np.pi, np.pi, (100, 2))
    dq = rng.uniform(-3.0, 3.0, (100, 2))
    M_core = mass_matrix(model, q)
    bias_core = np.einsum("kij,kj->ki", coriolis_matrix(model, q, dq), dq) + gravity(model, q)
    with Sim(model) as sim:
        M_pb = np.array([sim.mass_matrix(qk) for qk in q])
        bias_pb = np.array([sim.inverse_dynamics(qk, dqk, (0.0, 0.0)) for qk, dqk in zip(q, dq)])
    # system.md measured 4e-16 relative; 1e-6 leaves room for other builds of Bullet
    np.testing.assert_allclose(M_pb, M_core, rtol=1e-6, atol=1e-6 * np.abs(M_core).max())
    np.testing.assert_allclose(bias_pb, bias_core, rtol=1e-6, atol=1e-6 * np.abs(bias_core).max())


def test_q_zero_is_horizontal_and_positive_q_raises_the_arm():
    model = ArmModel()
    with Sim(model) as sim:
        sim.reset((0.0, 0.0), (0.0, 0.0))
        np.testing.assert_allclose(sim.link_tip(2), (2.0, 0.0, 0.0), atol=1e-9)
        sim.reset((0.3, 0.2), (0.0, 0.0))
        # tip at (l1 cos q1 + l2 cos(q1+q2), 0, l1 sin q1 + l2 sin(q1+q2))
        expect = (np.cos(0.3) + np.cos(0.5), 0.0, np.sin(0.3) + np.sin(0.5))
        np.testing.assert_allclose(sim.link_tip(2), expect, atol=1e-6)


@pytest.mark.parametrize("lc", LCS)
def test_zero_torque_free_fall_follows_core_model(lc):
    model = ArmModel(lc1=lc, lc2=lc)
    q0, dq0 = np.array([0.2, 0.1]), np.array([0.4, 0.5])  # the paper's initial state
    ref = _rk4_free_fall(model, q0, dq0, 1.0, 1e-4)        # RK4 at 0.1 ms: converged to 1e-13
    err_1ms = np.abs(_sim_free_fall(model, q0, dq0, 1.0, 1e-3)[:, :2] - ref[::10, :2]).max()
    err_half = np.abs(_sim_free_fall(model, q0, dq0, 1.0, 5e-4)[:, :2] - ref[::5, :2]).max()
    # pybullet integrates semi-implicitly (first order): at 1 ms the largest position error
    # over 1 s was 0.0034 rad (lc=0.5) and 0.0025 rad (lc=1); system.md quotes 0.003 rad.
    # The bound is 0.005 rad; the default link damping left in would give 0.23 rad.
    assert err_1ms < 5e-3
    # and the error is the integrator's alone: it halves with the step (measured ratio 2.00)
    assert 1.8 < err_1ms / err_half < 2.2
