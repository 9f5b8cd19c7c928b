"""RigidBodyModel (pinocchio) against the two-link closed form of model.py, the test oracle.

pybullet cross-checks (n = 2 and n = 7) are in arm_sim/test/test_rigid_body_pybullet.py:
arm_scenario does not depend on pybullet. The kuka_iiwa file comes from
pybullet_data, found without importing pybullet.
"""

import math

import numpy as np
import pytest

from arm_scenario.dynamics import DynamicsModel
from arm_scenario.model import ArmModel, coriolis_matrix, forward_dynamics, gravity, mass_matrix
from arm_scenario.rigid_body import RigidBodyModel, urdf_joints
from arm_scenario.robot_files import pybullet_data_dir, resolve_robot_file
from arm_scenario.urdf import urdf_text

JOINTS = ("joint1", "joint2")
IIWA = "kuka_iiwa/model.urdf"


def _states(n, count=100, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-math.pi, math.pi, (count, n)), rng.uniform(-3, 3, (count, n)),
            rng.uniform(-20, 20, (count, n)))


@pytest.mark.parametrize("arm", [ArmModel(), ArmModel(lc1=1.0, lc2=1.0), ArmModel(m1=1.7, I2=0.3, g=3.0)])
def test_two_link_urdf_model_equals_the_closed_form_at_100_random_states(arm):
    model = RigidBodyModel(urdf_text(arm, joints=JOINTS), g=arm.g)
    assert model.joints == JOINTS and model.n == 2
    q, dq, tau = _states(2)
    # per state and batched; measured max |diff| 3.6e-15 (M, G, C q' + G, q''): round-off
    for i in range(len(q)):
        np.testing.assert_allclose(model.mass_matrix(q[i]), mass_matrix(arm, q[i]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.mass_matrix(q), mass_matrix(arm, q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.gravity(q), gravity(arm, q), rtol=0, atol=1e-12)
    h = np.einsum("kij,kj->ki", coriolis_matrix(arm, q, dq), dq) + gravity(arm, q)
    np.testing.assert_allclose(model.nonlinear_effects(q, dq), h, rtol=0, atol=1e-11)
    np.testing.assert_allclose(arm.nonlinear_effects(q, dq), h, rtol=0, atol=0)
    np.testing.assert_allclose(model.forward_dynamics(q, dq, tau), forward_dynamics(arm, q, dq, tau),
                               rtol=0, atol=1e-10)
    ddq = forward_dynamics(arm, q, dq, tau)
    np.testing.assert_allclose(model.inverse_dynamics(q, dq, ddq), tau, rtol=0, atol=1e-10)
    # pinocchio's C makes M' - 2C skew; both C give the same C q'
    Cq = np.einsum("kij,kj->ki", model.coriolis_matrix(q, dq), dq)
    np.testing.assert_allclose(Cq, h - gravity(arm, q), rtol=0, atol=1e-11)


def test_both_models_satisfy_the_protocol_and_keep_the_function_numbers():
    arm = ArmModel()
    model = RigidBodyModel(urdf_text(arm, joints=JOINTS))
    assert isinstance(arm, DynamicsModel) and isinstance(model, DynamicsModel)
    assert arm.n == 2 and arm.joints == JOINTS
    q, dq, tau = _states(2, 5, seed=3)
    # the methods are the module functions, bit for bit
    assert np.array_equal(arm.mass_matrix(q), mass_matrix(arm, q))
    assert np.array_equal(arm.gravity(q), gravity(arm, q))
    assert np.array_equal(arm.forward_dynamics(q, dq, tau), forward_dynamics(arm, q, dq, tau))


def test_batch_axes_broadcast_and_a_wrong_width_names_the_argument():
    model = RigidBodyModel(urdf_text(ArmModel(), joints=JOINTS))
    q = np.zeros((3, 4, 2))
    assert model.mass_matrix(q).shape == (3, 4, 2, 2)
    assert model.forward_dynamics(q, np.zeros(2), np.zeros((4, 2))).shape == (3, 4, 2)
    with pytest.raises(ValueError, match="q needs a last axis of 2"):
        model.gravity(np.zeros(3))
    with pytest.raises(ValueError, match="dq needs a last axis of 2"):
        model.nonlinear_effects(np.zeros(2), np.zeros((2, 3)))


def test_iiwa_default_joints_limits_and_selection_by_name():
    model = RigidBodyModel.from_file(IIWA)
    assert model.joints == tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
    assert model.path == resolve_robot_file(IIWA)
    np.testing.assert_array_equal(model.effort_limits, [300.0] * 7)   # pybullet_data's file
    np.testing.assert_array_equal(model.velocity_limits, [10.0] * 7)
    lo, hi = model.position_limits
    np.testing.assert_allclose(hi, [2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433], atol=1e-5)
    np.testing.assert_array_equal(lo, -hi)
    # a permuted selection is the same arm with q, M, h permuted
    perm = [3, 0, 6, 1, 5, 2, 4]
    permuted = RigidBodyModel.from_file(IIWA, [model.joints[i] for i in perm])
    q, dq, tau = _states(7, 10, seed=5)
    np.testing.assert_allclose(permuted.mass_matrix(q[:, perm]),
                               model.mass_matrix(q)[:, perm][:, :, perm], rtol=0, atol=1e-13)
    np.testing.assert_allclose(permuted.forward_dynamics(q[:, perm], dq[:, perm], tau[:, perm]),
                               model.forward_dynamics(q, dq, tau)[:, perm], rtol=1e-10, atol=1e-9)


def test_unselected_joints_are_locked_at_zero():
    full = RigidBodyModel.from_file(IIWA)
    sub = RigidBodyModel.from_file(IIWA, ["lbr_iiwa_joint_2", "lbr_iiwa_joint_4"])
    q, dq, _ = _states(2, 20, seed=7)
    qf = np.zeros((20, 7))
    qf[:, [1, 3]] = q
    dqf = np.zeros((20, 7))
    dqf[:, [1, 3]] = dq
    np.testing.assert_allclose(sub.mass_matrix(q), full.mass_matrix(qf)[:, [1, 3]][:, :, [1, 3]],
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(sub.nonlinear_effects(q, dq), full.nonlinear_effects(qf, dqf)[:, [1, 3]],
                               rtol=0, atol=1e-11)


def test_panda_fingers_are_locked_by_default():
    model = RigidBodyModel.from_file("franka_panda/panda.urdf")
    assert model.joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_array_equal(model.effort_limits, [87, 87, 87, 87, 12, 12, 12])
    M = model.mass_matrix(np.zeros(7))
    assert M.shape == (7, 7) and np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("joints, match", [
    (["nope"], "no joint 'nope'"),
    (["lbr_iiwa_joint_1", "lbr_iiwa_joint_1"], "repeated"),
    ("lbr_iiwa_joint_1", "list of joint names"),
])
def test_bad_joint_selection_names_the_joint(joints, match):
    with pytest.raises(ValueError, match=match):
        RigidBodyModel.from_file(IIWA, joints)


def test_fixed_joint_cannot_be_selected():
    text = resolve_robot_file("franka_panda/panda.urdf").read_text()
    fixed = [n for n, j in urdf_joints(text).items() if j.type == "fixed"]
    with pytest.raises(ValueError, match="fixed joint"):
        RigidBodyModel(text, [fixed[0]])


@pytest.mark.parametrize("text, match", [
    ("not xml", "not valid XML"),
    ("<robit/>", "not <robot>"),
    ('<robot name="r"><link name="a"/></robot>', "no revolute or continuous joint"),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="continuous">'
     '<parent link="a"/><child link="b"/></joint></robot>', "singular mass matrix"),
])
def test_bad_documents_are_refused_with_a_reason(text, match):
    with pytest.raises(ValueError, match=match):
        RigidBodyModel(text)


def test_robot_files_resolve_a_path_or_inside_pybullet_data(tmp_path):
    data = pybullet_data_dir()
    assert data is not None and (data / IIWA).is_file()
    assert resolve_robot_file(IIWA) == (data / IIWA).resolve()
    own = tmp_path / "arm.urdf"
    own.write_text(urdf_text(ArmModel(), joints=JOINTS))
    assert resolve_robot_file(str(own)) == own.resolve()
    assert resolve_robot_file("arm.urdf", search_path=[tmp_path]) == own.resolve()
    with pytest.raises(ValueError, match="no file 'missing/arm.urdf'"):
        resolve_robot_file("missing/arm.urdf")
    with pytest.raises(ValueError, match="robot.urdf must be a non-empty path"):
        resolve_robot_file("")
