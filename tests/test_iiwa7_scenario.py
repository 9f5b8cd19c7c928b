"""scenarios/iiwa7.yaml (issue 17): it parses, names joints of its URDF, and its task is feasible.

This checks the file itself; tests/test_n_joints.py loads and runs it.
"""

from pathlib import Path

import numpy as np
import yaml

from arm_scenario.rigid_body import RigidBodyModel, urdf_joints
from arm_scenario.robot_files import read_robot_file
from arm_scenario.signals import VectorSignal

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "iiwa7.yaml"


def _load():
    return yaml.safe_load(SCENARIO.read_text())


def _signal(spec, n, key):
    return VectorSignal.from_spec(spec, n, key=key)


def test_iiwa7_parses_and_its_joints_are_revolute_joints_of_the_urdf():
    s = _load()
    _, text = read_robot_file(s["robot"]["urdf"])
    table = urdf_joints(text)
    joints = s["robot"]["joints"]
    assert len(joints) == 7 == len(set(joints))
    for name in joints:
        assert table[name].type == "revolute", name
    assert len(s["initial"]["q"]) == len(s["initial"]["dq"]) == 7


def test_iiwa7_initial_state_and_reference_lie_inside_every_bound_and_the_urdf_limits():
    s = _load()
    n = 7
    c = s["constraints"]
    ref = _signal(s["reference"], n, "reference")
    bounds = {k: (_signal(c[k]["lo"], n, f"constraints.{k}.lo"),
                  _signal(c[k]["hi"], n, f"constraints.{k}.hi")) for k in ("position", "velocity", "tracking")}
    t = np.arange(0.0, s["duration"] + 1e-9, 1e-3)
    yd, dyd = ref.value(t), ref.deriv(t)
    (plo, phi), (vlo, vhi), (elo, ehi) = (bounds[k] for k in ("position", "velocity", "tracking"))
    # the reference keeps a margin inside the position and velocity bounds at every t
    assert np.min(yd - plo.value(t)) > 0.01 and np.min(phi.value(t) - yd) > 0.01
    assert np.min(dyd - vlo.value(t)) > 0.1 and np.min(vhi.value(t) - dyd) > 0.1
    # the initial state inside every bound at t = 0 (Assumption 1 of the paper)
    q0, dq0 = np.array(s["initial"]["q"]), np.array(s["initial"]["dq"])
    assert np.all(plo.value(0.0) < q0) and np.all(q0 < phi.value(0.0))
    assert np.all(vlo.value(0.0) < dq0) and np.all(dq0 < vhi.value(0.0))
    e0 = q0 - ref.value(0.0)
    assert np.all(elo.value(0.0) < e0) and np.all(e0 < ehi.value(0.0))
    # the position bounds inside the URDF's limits
    model = RigidBodyModel.from_file(s["robot"]["urdf"], s["robot"]["joints"])
    lo, hi = model.position_limits
    assert np.all(plo.value(t) > lo) and np.all(phi.value(t) < hi)


def test_iiwa7_reference_needs_a_small_part_of_the_urdf_effort_limits():
    s = _load()
    model = RigidBodyModel.from_file(s["robot"]["urdf"], s["robot"]["joints"], g=s["robot"]["g"])
    ref = _signal(s["reference"], 7, "reference")
    t = np.arange(0.0, s["duration"] + 1e-9, 1e-2)
    h = 1e-5  # central difference of the analytic velocity for the acceleration
    ddq = (ref.deriv(t + h) - ref.deriv(t - h)) / (2 * h)
    tau = model.inverse_dynamics(ref.value(t), ref.deriv(t), ddq)
    # measured: at most [0.8, 41, 1.9, 14.5, 0.4, 0.2, 0.0] N m against 300 N m limits
    assert np.all(np.abs(tau).max(axis=0) < 0.25 * model.effort_limits)
