#!/usr/bin/env python3
"""Per-call cost of the arm models: pinocchio (any URDF) and the two-link closed form.

    python scripts/bench_model.py [--urdf kuka_iiwa/model.urdf] [--calls 20000] [--json]

Reports microseconds per call (the best of 15 repeats of CPU time, so other
processes on a shared machine disturb it less): pinocchio's raw ``crba``,
``computeGeneralizedGravity``, ``aba`` and the :class:`RigidBodyModel`
methods around them for the URDF arm; then ``mass_matrix``, ``gravity`` and
``forward_dynamics`` of the two-link arm, closed form
(:mod:`arm_scenario.model`) against pinocchio on the generated URDF, per state
and per state of a batch of 100. A report, never a test.
"""

import sys

import _bootstrap

_bootstrap.ensure()

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402


def _us(fn, calls: int, per: int = 1) -> float:
    best = min(timeit.repeat(fn, number=calls, repeat=15, timer=time.process_time))
    return best / calls / per * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bench_model.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--urdf", default="kuka_iiwa/model.urdf", help="a path or a path inside pybullet_data")
    parser.add_argument("--calls", type=int, default=20000, help="calls per repeat (default 20000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    import pinocchio as pin

    from arm_scenario.model import ArmModel, forward_dynamics, gravity, mass_matrix
    from arm_scenario.rigid_body import RigidBodyModel
    from arm_scenario.urdf import urdf_text

    try:
        arm = RigidBodyModel.from_file(args.urdf)
    except ValueError as exc:
        parser.error(str(exc))
    n, calls, batch = arm.n, args.calls, 100
    q, dq, tau = np.full(n, 0.3), np.full(n, 0.2), np.ones(n)
    Q = np.tile(q, (batch, 1))
    pm, pd = arm._model, arm._data
    out = {"urdf": args.urdf, "n": n, "us_per_call": {
        "pin.crba": _us(lambda: pin.crba(pm, pd, q), calls),
        "pin.computeGeneralizedGravity": _us(lambda: pin.computeGeneralizedGravity(pm, pd, q), calls),
        "pin.aba": _us(lambda: pin.aba(pm, pd, q, dq, tau), calls),
        "mass_matrix": _us(lambda: arm.mass_matrix(q), calls),
        "gravity": _us(lambda: arm.gravity(q), calls),
        "nonlinear_effects": _us(lambda: arm.nonlinear_effects(q, dq), calls),
        "forward_dynamics": _us(lambda: arm.forward_dynamics(q, dq, tau), calls),
        f"forward_dynamics_batch{batch}_per_state": _us(lambda: arm.forward_dynamics(Q, Q, Q), calls // 40,
                                                        batch),
    }}
    two = ArmModel()
    pin2 = RigidBodyModel(urdf_text(two, joints=("joint1", "joint2")))
    q2, dq2, tau2 = np.array([0.3, 0.2]), np.array([0.1, 0.2]), np.ones(2)
    Q2 = np.tile(q2, (batch, 1))
    out["two_link_us_per_call"] = {
        "mass_matrix": {"closed_form": _us(lambda: mass_matrix(two, q2), calls),
                        "pinocchio": _us(lambda: pin2.mass_matrix(q2), calls)},
        "gravity": {"closed_form": _us(lambda: gravity(two, q2), calls),
                    "pinocchio": _us(lambda: pin2.gravity(q2), calls)},
        "forward_dynamics": {"closed_form": _us(lambda: forward_dynamics(two, q2, dq2, tau2), calls),
                             "pinocchio": _us(lambda: pin2.forward_dynamics(q2, dq2, tau2), calls)},
        f"forward_dynamics_batch{batch}_per_state": {
            "closed_form": _us(lambda: forward_dynamics(two, Q2, Q2, Q2), calls // 40, batch),
            "pinocchio": _us(lambda: pin2.forward_dynamics(Q2, Q2, Q2), calls // 40, batch)},
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{args.urdf} (n = {n}), us per call (best of 15, CPU time)")
    for k, v in out["us_per_call"].items():
        print(f"  {k:38s} {v:8.2f}")
    print("two-link arm: closed form vs pinocchio, us per call")
    for k, v in out["two_link_us_per_call"].items():
        print(f"  {k:38s} {v['closed_form']:8.2f} {v['pinocchio']:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
