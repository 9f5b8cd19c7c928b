"""arm_scenario.kinematics: the URDF's link frames at q equal pinocchio's forward kinematics.

pinocchio (``buildModelFromXML``: every joint of the file, the root fixed at the
world) is the oracle: composing the joint transforms from the root gives each
link's placement, at seeded random states, for pybullet_data's KUKA iiwa
(7 revolute joints), the Franka Panda (fixed joints, two prismatic fingers,
rotated origins) and the paper's two-link arm (continuous joints).
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from arm_scenario.kinematics import KinematicTree, quaternion_multiply
from arm_scenario.model import ArmModel
from arm_scenario.robot_files import read_robot_file
from arm_scenario.urdf import LINK_NAMES, urdf_text


def _rotation_matrix(quat) -> np.ndarray:
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _world_placements(tree: KinematicTree, positions: dict) -> dict:
    """Each link's (R, p) in the root's frame, composed along the tree."""
    by_child = {t.child: t for t in tree.transforms(positions)}
    out = {tree.root: (np.eye(3), np.zeros(3))}

    def placement(link):
        if link not in out:
            t = by_child[link]
            R0, p0 = placement(t.parent)
            out[link] = (R0 @ _rotation_matrix(t.rotation), p0 + R0 @ np.asarray(t.translation))
        return out[link]

    for link in tree.links:
        placement(link)
    return out


def _pinocchio_config(model, positions: dict) -> np.ndarray:
    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        name, joint = model.names[jid], model.joints[jid]
        value = positions.get(name, 0.0)
        if joint.nq == 2:     # continuous: (cos q, sin q)
            q[joint.idx_q:joint.idx_q + 2] = [math.cos(value), math.sin(value)]
        else:
            q[joint.idx_q] = value
    return q


@pytest.mark.parametrize("robot", ["kuka_iiwa/model.urdf", "franka_panda/panda.urdf", "two-link"])
def test_link_frames_equal_pinocchios_forward_kinematics(robot):
    text = urdf_text(ArmModel(), joints=("joint1", "joint2")) if robot == "two-link" else read_robot_file(robot)[1]
    tree = KinematicTree(text)
    model = pin.buildModelFromXML(text)
    data = model.createData()
    rng = np.random.default_rng(19)
    for _ in range(20):
        positions = {name: float(rng.uniform(-2.0, 2.0)) for name in tree.movable}
        pin.framesForwardKinematics(model, data, _pinocchio_config(model, positions))
        ours = _world_placements(tree, positions)
        for link in tree.links:
            if not model.existFrame(link):
                continue
            oMf = data.oMf[model.getFrameId(link)]
            R, p = ours[link]
            np.testing.assert_allclose(R, oMf.rotation, atol=1e-12, err_msg=f"{robot} {link}")
            np.testing.assert_allclose(p, oMf.translation, atol=1e-12, err_msg=f"{robot} {link}")


def test_the_trees_of_the_shipped_arms():
    iiwa = KinematicTree(read_robot_file("kuka_iiwa/model.urdf")[1])
    assert iiwa.root == "lbr_iiwa_link_0"
    assert iiwa.movable == tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
    assert len(iiwa.transforms({})) == len(iiwa.links) - 1       # one transform per non-root link
    two = KinematicTree(urdf_text(ArmModel(), joints=("joint1", "joint2")))
    assert two.root == LINK_NAMES[0] and two.links == LINK_NAMES and two.movable == ("joint1", "joint2")
    # joint 2 at q: link2 turned by q about -y (the paper's arm: a positive q raises it), l1 along x
    t = two.transforms({"joint1": 0.0, "joint2": 0.3})[1]
    assert (t.parent, t.child) == ("link1", "link2") and t.translation == pytest.approx((1.0, 0.0, 0.0))
    assert t.rotation == pytest.approx((0.0, -math.sin(0.15), 0.0, math.cos(0.15)))


def test_a_missing_or_non_finite_position_is_zero_and_fixed_joints_never_move():
    panda = KinematicTree(read_robot_file("franka_panda/panda.urdf")[1])
    zero = panda.transforms({})
    assert panda.transforms({"panda_joint1": float("nan"), "not_a_joint": 1.0}) == zero
    moved = panda.transforms({name: 0.5 for name in panda.movable})
    fixed = [j.name for j in panda.joints if j.type == "fixed"]
    assert fixed
    for j, a, b in zip(panda.joints, zero, moved):
        assert (a == b) == (j.type == "fixed"), j.name


@pytest.mark.parametrize("text, match", [
    ("<robot", "not valid XML"),
    ("<model/>", "root element is <model>"),
    ('<robot><joint name="j" type="revolute"><parent link="a"/></joint></robot>', "'j': needs"),
    ('<robot><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
     '<origin xyz="0 nan 0"/></joint></robot>', "'j' origin: xyz='0 nan 0'"),
    ('<robot><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
     '<axis xyz="0 0 0"/></joint></robot>', "'j': axis xyz is zero"),
    ('<robot><joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>'
     '<joint name="k" type="fixed"><parent link="c"/><child link="b"/></joint></robot>',
     "link 'b' already has the parent 'a'"),
])
def test_a_bad_description_is_refused_naming_the_joint_and_value(text, match):
    with pytest.raises(ValueError, match=match):
        KinematicTree(text)


def test_quaternion_product_composes_rotations():
    qz = (0.0, 0.0, math.sin(0.2), math.cos(0.2))    # 0.4 rad about z
    np.testing.assert_allclose(_rotation_matrix(quaternion_multiply(qz, qz)),
                               _rotation_matrix(qz) @ _rotation_matrix(qz), atol=1e-15)
