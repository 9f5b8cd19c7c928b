"""The start of every study's command line: the project's ``.venv``, DDS on this machine.

``python -m studies.<name>`` calls :func:`enter_venv` first; it hands over to
``scripts/_bootstrap.py`` like every script does: a Python 3.11 check, the
``.venv`` created or re-entered (re-executing ``-m studies.<name>``), and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (with Fast DDS's profile) set
before anything imports rclpy.
"""

from __future__ import annotations

import sys

from studies import ROOT

__all__ = ["enter_venv"]


def enter_venv() -> None:
    """Re-run the calling study inside the ready ``.venv`` (``scripts/_bootstrap.ensure``)."""
    scripts = str(ROOT / "scripts")
    if scripts not in sys.path:
        sys.path.insert(0, scripts)
    import _bootstrap

    _bootstrap.ensure()
