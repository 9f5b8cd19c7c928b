#!/usr/bin/env python3
"""Run the whole test suite: ``python scripts/run_tests.py [pytest args...]``.

Sets up ``.venv`` on first use (scripts/_bootstrap.py), claims a ROS domain
id of its own for this run (so two suites on one machine never see each
other; tests that start processes claim a fresh one each), keeps DDS on
loopback, and exits with pytest's result. Extra arguments go to pytest,
e.g. ``-k mapping`` or ``-x -q``.
"""

import sys

import _bootstrap

_bootstrap.ensure()

import os  # noqa: E402

from ftc_msgs_py.dds import claim_free_domain  # noqa: E402


def main(argv: list[str]) -> int:
    domain = claim_free_domain(respect_user=False)
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.stderr.write(f"[run_tests] ROS_DOMAIN_ID={domain} "
                     f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}\n")
    import pytest

    os.chdir(_bootstrap.ROOT)
    return int(pytest.main(argv))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
