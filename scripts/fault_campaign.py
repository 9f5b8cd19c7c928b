#!/usr/bin/env python3
"""The fault campaign of issue 15 (not in CI): faults injected into the running system, and offline batches.

    python scripts/fault_campaign.py [--faults F,...] [--runs N] [--duration S] [--out DIR]
                                     [--offline-only | --realtime-only] [--offline-starts N] ...

A thin CLI over ``studies.fault_campaign.cli`` (the faults, the tables, ``--help``); the
studies are not installed, so the repository root goes on ``sys.path``.
"""

import sys

import _bootstrap

_bootstrap.ensure()
sys.path.insert(0, str(_bootstrap.ROOT))  # the studies package: not installed

from studies.fault_campaign.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
