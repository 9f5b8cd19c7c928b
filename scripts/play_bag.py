#!/usr/bin/env python3
"""Play a recorded bag back onto ROS, like ``ros2 bag play``: ``python scripts/play_bag.py BAG``.

Messages go out raw (the recorded CDR bytes), with their recorded QoS, at
their recorded timing scaled by ``--rate``. Options: ``--rate R``,
``--topics T ...``, ``--exclude-topics T ...``, ``--loop``, ``--clock [HZ]``,
``--start-offset S``, ``--remap FROM:=TO ...``, ``--delay S``,
``--wait-for-subscribers S``, ``--stats-json FILE``. Ctrl-C stops cleanly.
The logic is ``ftc_tools.play_cli`` over ``ftc_tools.player``; ``docs/replay.md`` walks through a session::

    python scripts/play_bag.py runs/<stamp>/bag --topics /joint_states --rate 0.5
    python scripts/play_bag.py runs/<stamp>/bag --clock 100 --remap /joint_states:=/replayed
"""

import sys

import _bootstrap

_bootstrap.ensure()

from ftc_tools.play_cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
