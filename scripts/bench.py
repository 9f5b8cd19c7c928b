#!/usr/bin/env python3
"""Benchmarks of the system, each beside its baseline, in one run (system.md's command).

    python scripts/bench.py [--json FILE] [--seconds S] [--parts step,offline,pingpong,loop,...]

A thin CLI over ``studies.bench.run`` (the parts, the JSON keys, ``--help``);
the studies are not installed, so the repository root goes on ``sys.path``.
"""

import sys

import _bootstrap

_bootstrap.ensure()
sys.path.insert(0, str(_bootstrap.ROOT))  # the studies package: not installed

from studies.bench.run import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
