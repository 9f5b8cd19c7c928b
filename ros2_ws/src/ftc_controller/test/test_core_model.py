"""Two-link model of Section 4 (arm_scenario.model) against hand-worked values, and its structure."""

import math

import numpy as np
import pytest

from arm_scenario import model as mdl
from ftc_controller.core.offline import accel, plant_params

# m1 = 2.3, m2 = 0.8, l1 = l2 = 1, lc1 = lc2 = 0.5, I1 = m1 l1^2 / 4 = 0.575, I2 = 0.2:
#   p1 = m1 lc1^2 + m2 l1^2 + I1 = 0.575 + 0.8 + 0.575 = 1.95
#   p2 = m2 lc2^2 + I2 = 0.2 + 0.2 = 0.4,  p3 = m2 l1 lc2 = 0.4
#   p4 = m1 lc1 + m2 l1 = 1.15 + 0.8 = 1.95,  p5 = m2 lc2 = 0.4
ARM = mdl.ArmModel()


def test_parameters_match_hand_values():
    assert ARM.p == pytest.approx((1.95, 0.4, 0.4, 1.95, 0.4), abs=1e-12)


def test_mass_matrix_by_hand():
    # q2 = 0: [[p1 + p2 + 2 p3, p2 + p3], [p2 + p3, p2]] = [[3.15, 0.8], [0.8, 0.4]]
    assert mdl.mass_matrix(ARM, np.array([0.3, 0.0])) == pytest.approx(np.array([[3.15, 0.8], [0.8, 0.4]]))
    # q2 = pi/2: cos = 0: [[2.35, 0.4], [0.4, 0.4]]
    assert mdl.mass_matrix(ARM, np.array([0.0, math.pi / 2])) == pytest.approx(np.array([[2.35, 0.4], [0.4, 0.4]]))


def test_coriolis_matrix_by_hand():
    # q2 = pi/2 (sin = 1), dq = (1, 2): [[-p3 dq2, -p3 (dq1 + dq2)], [p3 dq1, 0]] = [[-0.8, -1.2], [0.4, 0]]
    C = mdl.coriolis_matrix(ARM, np.array([0.0, math.pi / 2]), np.array([1.0, 2.0]))
    assert C == pytest.approx(np.array([[-0.8, -1.2], [0.4, 0.0]]))


def test_gravity_by_hand():
    # q = 0 (horizontal): [(p4 + p5) g, p5 g] = [2.35 * 9.81, 0.4 * 9.81] = [23.0535, 3.924]
    assert mdl.gravity(ARM, np.zeros(2)) == pytest.approx([23.0535, 3.924])
    # q1 = 0, q1 + q2 = pi/2: [p4 g, 0] = [19.1295, 0]
    assert mdl.gravity(ARM, np.array([0.0, math.pi / 2])) == pytest.approx([19.1295, 0.0], abs=1e-12)


def test_dM_dt_minus_2C_is_skew_symmetric():
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (100, 2))
    dq = rng.uniform(-3, 3, (100, 2))
    p3 = ARM.p[2]
    # dM/dt = -p3 sin(q2) q2' [[2, 1], [1, 0]]
    s = -p3 * np.sin(q[:, 1]) * dq[:, 1]
    dM = s[:, None, None] * np.array([[2.0, 1.0], [1.0, 0.0]])
    N = dM - 2 * mdl.coriolis_matrix(ARM, q, dq)
    assert np.max(np.abs(N + np.swapaxes(N, -1, -2))) < 1e-12
    # and dM/dt itself matches a central difference of M along the motion
    h = 1e-6
    fd = (mdl.mass_matrix(ARM, q + h * dq) - mdl.mass_matrix(ARM, q - h * dq)) / (2 * h)
    assert np.max(np.abs(fd - dM)) < 1e-7


def test_plant_accel_of_the_simulator_equals_forward_dynamics():
    rng = np.random.default_rng(1)
    q, dq, u = rng.normal(size=(3, 50, 2))
    for arm in (ARM, mdl.ArmModel(lc1=1.0, lc2=1.0)):
        ref = mdl.forward_dynamics(arm, q, dq, u)
        a1, a2 = accel(plant_params(arm), q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], u[:, 0], u[:, 1], np)
        assert np.max(np.abs(np.stack([a1, a2], -1) - ref)) < 1e-12
        f = accel(plant_params(arm), *(float(v) for v in (q[0, 0], q[0, 1], dq[0, 0], dq[0, 1], u[0, 0], u[0, 1])))
        assert f == pytest.approx(tuple(ref[0]), rel=1e-12)
