#!/usr/bin/env python3
"""The ``ros2 param`` verbs against any running node: ``python scripts/ftc_param.py VERB ...``.

``list [NODE]``, ``get NODE NAME``, ``set NODE NAME VALUE [NAME VALUE ...]``,
``describe NODE NAME``, ``dump NODE [--output-dir DIR]``, ``load NODE FILE``,
with ros2param's output; ``--timeout S`` bounds the wait for the node.
The logic is ``ftc_tools.param_client``. Examples::

    python scripts/ftc_param.py set /ftc_controller k2 7.0
    python scripts/ftc_param.py describe /ftc_controller p
    python scripts/ftc_param.py load /ftc_controller my_gains.yaml
"""

import sys

import _bootstrap

_bootstrap.ensure()

from ftc_tools.param_client import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
