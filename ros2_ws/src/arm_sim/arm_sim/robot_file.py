"""arm_sim's static copy of the two-link URDF, ``urdf/two_link.urdf``, for users.

``python -m arm_sim.robot_file [--out FILE] [--m1 ...]`` rewrites it from the
default (paper) model or one with changed parameters; the node always builds
its own from its ``model.*`` parameters (:func:`arm_scenario.urdf.urdf_text`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arm_scenario.model import ArmModel
from arm_scenario.urdf import write_urdf
from ftc_msgs_py import names

__all__ = ["default_urdf_path", "main"]


def default_urdf_path() -> Path:
    """The static copy for users: ``share/arm_sim/urdf/two_link.urdf``."""
    from ftc_msgs_py.paths import share_path

    return share_path("arm_sim", "urdf", "two_link.urdf")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Write the two-link arm URDF of the default "
                                     "(paper) model, or of one with changed parameters.")
    parser.add_argument("--out", type=Path, default=None,
                        help="output file (default: the package's urdf/two_link.urdf)")
    for key, what in (("m1", "mass of link 1 [kg]"), ("m2", "mass of link 2 [kg]"),
                      ("l1", "length of link 1 [m]"), ("l2", "length of link 2 [m]"),
                      ("lc1", "centroid offset of link 1 [m]"), ("lc2", "centroid offset of link 2 [m]"),
                      ("I1", "inertia of link 1 about its centroid [kg m^2]"),
                      ("I2", "inertia of link 2 about its centroid [kg m^2]"),
                      ("g", "gravity [m/s^2]")):
        parser.add_argument(f"--{key}", type=float, default=None, help=f"{what} (default: the paper's)")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if k != "out" and v is not None}
    try:
        model = ArmModel(**overrides)
    except ValueError as exc:
        parser.error(str(exc))
    out = write_urdf(model, args.out or default_urdf_path(), joints=names.JOINTS)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
