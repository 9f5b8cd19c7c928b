"""Start rclpy so that bad command-line input is a message, not a traceback.

``rclpy.init`` parses ``--ros-args`` itself; a ``--params-file`` that is not
YAML (or a malformed ``-p``) makes it raise ``RCLError`` with rcl's C-source
locations in the text. :func:`init_or_exit` turns that into one line naming
the node, the file and rcl's reason (with its line number), and exit code 2,
like every other refused start-up input of the project.
"""

from __future__ import annotations

import re
import sys

__all__ = ["init_or_exit", "StartupArgumentError"]

_SOURCE_LOCATION = re.compile(r",? at /[^,]*\.c:\d+")


class StartupArgumentError(SystemExit):
    """Raised (exit code 2) after the reason has been written to stderr."""


def init_or_exit(node_name: str, args=None, **kwargs) -> None:
    """``rclpy.init(args=args, **kwargs)``; on an argument error print why and exit 2."""
    import rclpy

    try:
        rclpy.init(args=args, **kwargs)
    except Exception as exc:  # rclpy._rclpy_pybind11.RCLError is not public
        if type(exc).__name__ not in ("RCLError", "RCLInvalidROSArgsError"):
            raise
        reason = _SOURCE_LOCATION.sub("", str(exc)).replace("failed to initialize rcl: ", "")
        sys.stderr.write(f"{node_name}: cannot start: {reason}\n")
        raise StartupArgumentError(2) from None
