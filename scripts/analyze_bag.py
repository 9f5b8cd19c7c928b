#!/usr/bin/env python3
"""Metrics, violations, loop statistics, parameter changes and Figures 3-8 from a recorded bag.

``python scripts/analyze_bag.py BAG [--out DIR] [--json FILE] [--compare BAG2] [--no-figures]``;
the logic is ``ftc_tools.analyze_bag`` (see its ``--help``). Examples::

    python scripts/analyze_bag.py runs/20250101-120000/bag
    python scripts/analyze_bag.py runs/A/bag --compare runs/B/bag --json out/ab.json
"""

import sys

import _bootstrap

_bootstrap.ensure()

from ftc_tools.analyze_bag import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
