#!/usr/bin/env python3
"""Metrics, violations, loop statistics, parameter changes and Figures 3-8 from a recorded bag.

``python scripts/analyze_bag.py BAG [--out DIR] [--json FILE] [--compare BAG2] [--no-figures]``;
the logic is ``ftc_tools.analyze_bag`` (see its ``--help``). Examples::

    python scripts/analyze_bag.py runs/20250101-120000/bag
    python scripts/analyze_bag.py runs/A/bag --compare runs/B/bag --json out/ab.json

``--replay-controller [--params FILE] [--set NAME=VALUE ...] [--replay-out DIR]`` re-runs
the law on the recorded joint states instead (``ftc_tools.replay``, docs/replay.md)::

    python scripts/analyze_bag.py runs/A/bag --replay-controller --set k2=7.0
"""

import sys

import _bootstrap

_bootstrap.ensure()

from ftc_tools.analyze_bag import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
