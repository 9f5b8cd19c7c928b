"""The generated URDF carries the model's numbers with the paper's conventions."""

import xml.etree.ElementTree as ET

import pytest

from arm_scenario.urdf import urdf_text
from arm_scenario.model import ArmModel


JOINTS = ("joint1", "joint2")   # any two names: the simulator passes ftc_msgs_py.names.JOINTS


def _parse(model, **kw):
    return ET.fromstring(urdf_text(model, **{"joints": JOINTS, **kw}))


def test_urdf_links_carry_mass_centroid_and_centroidal_inertia():
    model = ArmModel(m1=2.0, m2=0.7, l1=1.1, l2=0.9, lc1=0.4, lc2=0.6, I1=0.3, I2=0.1)
    root = _parse(model)
    for name, m, lc, inertia in (("link1", 2.0, 0.4, 0.3), ("link2", 0.7, 0.6, 0.1)):
        link = root.find(f"link[@name='{name}']")
        inertial = link.find("inertial")
        assert float(inertial.find("mass").get("value")) == m
        assert inertial.find("origin").get("xyz") == f"{lc!r} 0 0"
        # I about the centroidal axis parallel to the joint axis (y): the paper's p1, p2
        # add the parallel-axis terms m lc^2 themselves (Section 4 of the paper)
        assert float(inertial.find("inertia").get("iyy")) == inertia


def test_urdf_joints_turn_about_minus_y_and_chain_at_l1():
    root = _parse(ArmModel(l1=1.3), joints=("shoulder", "elbow"))
    shoulder = root.find("joint[@name='shoulder']")
    elbow = root.find("joint[@name='elbow']")
    assert shoulder.find("axis").get("xyz") == "0 -1 0"
    assert elbow.find("axis").get("xyz") == "0 -1 0"
    assert elbow.find("origin").get("xyz") == "1.3 0 0"
    assert (shoulder.find("parent").get("link"), elbow.find("parent").get("link")) == (
        "base_link", "link1")


def test_urdf_has_zero_damping_and_friction_unless_configured():
    root = _parse(ArmModel())
    for j in root.findall("joint"):
        assert float(j.find("dynamics").get("damping")) == 0.0
        assert float(j.find("dynamics").get("friction")) == 0.0
    root = _parse(ArmModel(), damping=(0.5, 0.25), friction=(0.1, 0.0))
    dyn = [j.find("dynamics") for j in root.findall("joint")]
    assert [float(d.get("damping")) for d in dyn] == [0.5, 0.25]
    assert [float(d.get("friction")) for d in dyn] == [0.1, 0.0]


@pytest.mark.parametrize("kw, field", [
    ({"joints": ("a",)}, "joints"),
    ({"joints": ("a", "a")}, "joints"),
    ({"damping": (-1.0, 0.0)}, "damping"),
    ({"friction": (float("nan"), 0.0)}, "friction"),
])
def test_urdf_rejects_bad_options_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        urdf_text(ArmModel(), **{"joints": JOINTS, **kw})
