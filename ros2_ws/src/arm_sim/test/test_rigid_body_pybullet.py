"""pinocchio's model (arm_scenario.rigid_body) against pybullet loaded by arm_sim.robot_loader.

n = 2: the project's generated two-link URDF, against pybullet AND the closed
form of arm_scenario.model (the oracle). n = 7: pybullet_data's
``kuka_iiwa/model.urdf``. At 100 seeded random states: ``M(q)`` against
``calculateMassMatrix``, ``G`` and ``C q' + G`` against
``calculateInverseDynamics``, forward dynamics against ``M^-1 (tau - h)``
from pybullet's ``M`` and ``h``; then free falls integrated by RK4 from the
model against pybullet stepping at 1 ms with damping removed.
"""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from arm_scenario.model import ArmModel, coriolis_matrix, gravity, mass_matrix
from arm_scenario.rigid_body import RigidBodyModel
from arm_scenario.urdf import urdf_text
from arm_sim.robot_loader import LOCK_FORCE, load_robot, torque_limits

JOINTS = ("joint1", "joint2")


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(physicsClientId=cid)


def _robot(client, which, g=9.81):
    if which == "two_link":
        return load_robot(client, urdf=urdf_text(ArmModel(), joints=JOINTS), g=g)
    return load_robot(client, robot_file="kuka_iiwa/model.urdf", g=g)


def _pybullet_terms(client, robot, q, dq, tau):
    """pybullet's M, G, C q' + G and M^-1 (tau - h) at one state."""
    zero = [0.0] * len(q)
    M = np.array(p.calculateMassMatrix(robot.body, robot.movable_q(q), physicsClientId=client))
    G = np.array(p.calculateInverseDynamics(robot.body, list(q), zero, zero, physicsClientId=client))
    h = np.array(p.calculateInverseDynamics(robot.body, list(q), list(dq), zero, physicsClientId=client))
    return M, G, h, np.linalg.solve(M, tau - h)


def _rel(a, b):
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


@pytest.mark.parametrize("which", ["two_link", "kuka_iiwa"])
def test_model_equals_pybullet_at_100_random_states(client, which):
    robot = _robot(client, which)
    model = RigidBodyModel(robot.urdf, robot.joints)
    assert model.joints == robot.joints
    rng = np.random.default_rng(17)
    worst = dict(M=0.0, G=0.0, h=0.0, fd=0.0)
    for _ in range(100):
        q, dq = rng.uniform(-math.pi, math.pi, model.n), rng.uniform(-3, 3, model.n)
        tau = rng.uniform(-50, 50, model.n)
        M, G, h, fd = _pybullet_terms(client, robot, q, dq, tau)
        worst["M"] = max(worst["M"], _rel(model.mass_matrix(q), M))
        worst["G"] = max(worst["G"], _rel(model.gravity(q), G))
        worst["h"] = max(worst["h"], _rel(model.nonlinear_effects(q, dq), h))
        worst["fd"] = max(worst["fd"], _rel(model.forward_dynamics(q, dq, tau), fd))
        if which == "two_link":  # pybullet also equals the closed form (system.md: 4e-16 relative)
            arm = ArmModel()
            assert _rel(mass_matrix(arm, q), M) < 1e-13
            assert _rel(coriolis_matrix(arm, q, dq) @ dq + gravity(arm, q), h) < 1e-13
    # measured relative to max(1, |pybullet|): two-link M 3.6e-16, G 0, h 7.5e-16;
    # iiwa M 7.9e-16, G 5.7e-16, h 9.9e-16 (issue 17 measured 3e-15 / 1.4e-14 absolute);
    # fd goes through pybullet's M^-1 (iiwa cond(M) up to ~1e4): a few 1e-12.
    # The tolerance is round-off with a wide margin, far below any modelling error
    # (an inertia not taken from the file, or a wrong axis, is > 1e-3).
    assert worst["M"] < 1e-13, worst
    assert worst["G"] < 1e-13, worst
    assert worst["h"] < 1e-13, worst
    assert worst["fd"] < 1e-9, worst


def _rk4(f, q, dq, h):
    k1q, k1v = dq, f(q, dq)
    k2q, k2v = dq + h / 2 * k1v, f(q + h / 2 * k1q, dq + h / 2 * k1v)
    k3q, k3v = dq + h / 2 * k2v, f(q + h / 2 * k2q, dq + h / 2 * k2v)
    k4q, k4v = dq + h * k3v, f(q + h * k3q, dq + h * k3v)
    return (q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
            dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


def _free_fall_gap(client, robot, model, q0, dq0, dt, duration=1.0, h=2.5e-4):
    """max |q_pybullet - q_RK4| over ``duration`` of zero torque; and the RK4 trajectory."""
    zero = np.zeros(model.n)
    f = lambda q, dq: model.forward_dynamics(q, dq, zero)  # noqa: E731
    sub = int(round(dt / h))
    p.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=0, physicsClientId=client)
    for j, a, b in zip(robot.joint_ids, q0, dq0):
        p.resetJointState(robot.body, j, a, b, physicsClientId=client)
    q, dq = np.array(q0, dtype=float), np.array(dq0, dtype=float)
    gap, path = 0.0, [q]
    for _ in range(int(round(duration / dt))):
        p.setJointMotorControlArray(robot.body, robot.joint_ids, p.TORQUE_CONTROL, forces=list(zero),
                                    physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
        for _ in range(sub):
            q, dq = _rk4(f, q, dq, h)
        path.append(q)
        qb = np.array([s[0] for s in p.getJointStates(robot.body, robot.joint_ids, physicsClientId=client)])
        gap = max(gap, np.abs(qb - q).max())
    return gap, np.array(path)


def test_two_link_free_fall_follows_the_model(client):
    robot = _robot(client, "two_link")
    model = RigidBodyModel(robot.urdf, robot.joints)
    gap, _ = _free_fall_gap(client, robot, model, [0.2, 0.1], [0.4, 0.5], 1e-3)
    # measured 0.0034 rad, as test_sim_model.py measures with the closed form (system.md: 0.003)
    assert gap < 0.005


def test_iiwa_free_fall_follows_the_model_and_the_gap_is_pybullets_first_order_step(client):
    # Hung from the ceiling (gravity +z on both sides): the iiwa stood upright falls onto its
    # joint limits within 0.4 s from any state tried, and pybullet enforces URDF position
    # limits while the model has none; hanging, it swings about q = 0 inside its limits.
    robot = _robot(client, "kuka_iiwa", g=-9.81)
    model = RigidBodyModel(robot.urdf, robot.joints, g=-9.81)
    q0 = [0.2, 0.4, 0.1, 0.5, -0.2, 0.4, 0.1]
    dq0 = [0.3, -0.3, 0.2, 0.3, 0.0, 0.2, 0.0]
    gap_1ms, path = _free_fall_gap(client, robot, model, q0, dq0, 1e-3)
    lo, hi = model.position_limits
    assert np.min(np.minimum(path - lo, hi - path)) > 0.5  # premise: no limit is touched
    gap_half, _ = _free_fall_gap(client, robot, model, q0, dq0, 5e-4)
    # measured 0.0644 rad at 1 ms and 0.0326 rad at 0.5 ms (0.0164 at 0.25 ms): the gap
    # halves with pybullet's step, i.e. it is pybullet's first-order (semi-implicit Euler)
    # integration error converging to the model, not a model error. The iiwa's light
    # distal links (M's smallest eigenvalue ~1e-3 kg m^2) make it 20x the two-link gap.
    # Bound: 1.5x the measured 1 ms gap; the ratio within 0.40..0.60 of first order's 0.5.
    assert gap_1ms < 0.1
    assert 0.40 < gap_half / gap_1ms < 0.60


def test_loader_removes_joint_damping_and_uses_the_urdf_inertia(client):
    # (pybullet has no getter for link damping, and getJointInfo reports the file's joint damping)
    robot = _robot(client, "kuka_iiwa")
    root = ET.fromstring(robot.urdf)
    links = [li.get("name") for li in root.findall("link")]
    for j in robot.joint_ids:
        info = p.getJointInfo(robot.body, j, physicsClientId=client)
        inertia = root.find(f"link[@name='{info[12].decode()}']/inertial/inertia")
        diag = [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")]
        local = p.getDynamicsInfo(robot.body, j, physicsClientId=client)[2]
        np.testing.assert_allclose(sorted(local), sorted(diag), rtol=1e-12)  # the file's, not the shapes'
    assert len(links) == 8
    # no damping anywhere: without gravity and torque the kinetic energy 1/2 q'^T M q' stays;
    # measured change 2.2e-4 over 1 s at 1 ms; it drops 42 % with the URDF's joint damping
    # (0.5 N m s) and 10 % with pybullet's default link damping (0.04) left in place
    p.setGravity(0, 0, 0, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=1e-3, numSubSteps=0, physicsClientId=client)
    model = RigidBodyModel(robot.urdf, robot.joints)
    q0, dq0 = np.array([0.2, 0.4, 0.1, 0.5, -0.2, 0.4, 0.1]), np.full(7, 0.5)
    for j, a, b in zip(robot.joint_ids, q0, dq0):
        p.resetJointState(robot.body, j, a, b, physicsClientId=client)
    for _ in range(1000):
        p.setJointMotorControlArray(robot.body, robot.joint_ids, p.TORQUE_CONTROL, forces=[0.0] * 7,
                                    physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
    states = p.getJointStates(robot.body, robot.joint_ids, physicsClientId=client)
    q, dq = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    e0, e1 = (0.5 * v @ model.mass_matrix(x) @ v for x, v in ((q0, dq0), (q, dq)))
    assert abs(e1 / e0 - 1) < 0.05
    np.testing.assert_array_equal(robot.effort, [300.0] * 7)
    assert robot.path.endswith("kuka_iiwa/model.urdf") and "lbr_iiwa_joint_7" in robot.urdf


def test_panda_fingers_are_held_at_zero_and_the_arm_matches_the_model(client):
    robot = load_robot(client, robot_file="franka_panda/panda.urdf")
    model = RigidBodyModel(robot.urdf, robot.joints)
    assert robot.joints == model.joints and len(robot.locked_ids) == 2
    q = np.array([0.3, -0.4, 0.2, -1.5, 0.1, 1.2, 0.4])
    M = np.array(p.calculateMassMatrix(robot.body, robot.movable_q(q), physicsClientId=client))
    ids = sorted(robot.joint_ids + robot.locked_ids)
    sel = [ids.index(j) for j in robot.joint_ids]
    np.testing.assert_allclose(model.mass_matrix(q), M[np.ix_(sel, sel)], rtol=0, atol=1e-12)
    for j, v in zip(robot.joint_ids, q):
        p.resetJointState(robot.body, j, v, 0.0, physicsClientId=client)
    for _ in range(200):
        p.setJointMotorControlArray(robot.body, robot.joint_ids, p.TORQUE_CONTROL,
                                    forces=list(model.gravity(q)), physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
    fingers = [p.getJointState(robot.body, j, physicsClientId=client)[0] for j in robot.locked_ids]
    arm = np.array([s[0] for s in p.getJointStates(robot.body, robot.joint_ids, physicsClientId=client)])
    # the fingers held (LOCK_FORCE motors) and the arm at rest under gravity compensation
    assert LOCK_FORCE >= 1e6 and max(abs(f) for f in fingers) < 1e-6
    assert np.abs(arm - q).max() < 1e-6


def test_torque_limits_come_from_the_urdf_unless_set():
    effort = np.array([300.0, 300.0, 176.0])
    np.testing.assert_array_equal(torque_limits(None, effort), effort)
    np.testing.assert_array_equal(torque_limits(50.0, effort), [50.0] * 3)
    np.testing.assert_array_equal(torque_limits([10.0, None, 20.0], effort), [10.0, 300.0, 20.0])
    with pytest.raises(ValueError, match="torque_limit needs 1 or 3 values"):
        torque_limits([1.0, 2.0], effort)
    with pytest.raises(ValueError, match="torque_limit must be > 0"):
        torque_limits(-1.0, effort)


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "exactly one of robot_file and urdf"),
    (dict(robot_file="nowhere/arm.urdf"), "no file 'nowhere/arm.urdf'"),
    (dict(robot_file="kuka_iiwa/model.urdf", joints=["elbow"]), "no joint 'elbow'"),
    (dict(robot_file="kuka_iiwa/model.urdf", friction=[0.1]), "friction needs 7 finite values"),
])
def test_loader_refuses_bad_input_naming_the_field(client, kwargs, match):
    with pytest.raises(ValueError, match=match):
        load_robot(client, **kwargs)
