#!/usr/bin/env python3
"""Start simulator, controller and recorder for the paper's scenario; stop cleanly; print the summary.

``python scripts/start_system.py [--scenario FILE] [--duration S] [--params FILE] [--preset NAME]
[--lockstep] [--no-record] [--summary-json FILE] [--out DIR]``: simulator and controller are
configured from one scenario file (default the paper's; ``--params`` overrides it);
``--duration`` defaults to the scenario's, ``--duration 0`` runs until Ctrl-C.
The first run sets up ``.venv`` (scripts/_bootstrap.py). A run goes to
``runs/<timestamp>/`` (``bag/``, ``figures/``, ``summary.json``, ``logs/``);
Ctrl-C at any moment stops everything cleanly and finalises the bag. The
logic is ``ftc_tools.launcher``.
"""

import sys

import _bootstrap

_bootstrap.ensure()

from ftc_tools.launcher import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
