"""``python scripts/play_bag.py BAG [options]``: the bag player's command line.

Reads the options (:mod:`ftc_tools.play_options`) and the bag
(:mod:`ftc_tools.bag_messages`) before ROS starts, then runs
:class:`ftc_tools.player.Player` under ``ftc_runtime.runner.run_node``
(SIGINT/SIGTERM stop the playback) and reports what it did.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ftc_msgs_py import names

from .bag_messages import load_messages
from .play_options import PlayError, add_arguments, message_class, options_from_args
from .player import NODE_NAME, Player

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``python scripts/play_bag.py BAG [options]``: 0 done or stopped, 1 error, 2 bad usage."""
    try:
        return _main(argv)
    except KeyboardInterrupt:   # Ctrl-C before playback started (reading the bag)
        sys.stderr.write("[play_bag] stopped (Ctrl-C) before playing\n")
        return 0


def _main(argv: list[str] | None) -> int:
    ap = argparse.ArgumentParser(prog="play_bag.py", description=(
        "Play a rosbag2 MCAP bag back onto ROS: raw CDR, recorded QoS, recorded timing."))
    add_arguments(ap)
    args = ap.parse_args(argv)
    err = sys.stderr
    try:
        opt = options_from_args(args)
    except PlayError as exc:
        ap.error(str(exc))
    exclude = list(args.exclude_topics)
    if opt.clock_hz > 0:
        exclude.append(names.TOPIC_CLOCK)  # as ros2 bag play --clock (rosbag2 PR #1646)
    try:
        msgs = load_messages(args.bag, opt.topics, exclude=exclude)
    except PlayError as exc:
        err.write(f"[play_bag] error: {exc}\n")
        return 1
    for topic, why in sorted(msgs.skipped.items()):
        err.write(f"[play_bag] warning: not playing {topic}: {why}\n")
    if msgs.truncated:
        err.write("[play_bag] warning: the bag ends early (cut short); playing what it holds\n")
    if not msgs.topics:
        err.write(f"[play_bag] error: nothing to play in {args.bag}"
                  f"{' on ' + ', '.join(opt.topics) if opt.topics else ''}\n")
        return 1
    for info in msgs.topics:
        try:
            message_class(info["type"])
        except PlayError as exc:
            err.write(f"[play_bag] error: {info['name']}: {exc}\n")
            return 1

    from ftc_runtime.runner import NodeApp, run_node

    player = Player(msgs, opt, out=err)
    span = (msgs.log_time[-1] - msgs.start_ns) * 1e-9

    class _PlayerApp(NodeApp):
        """No executor: :meth:`Player.run` publishes from this thread until done or stopped."""

        def __init__(self, context):
            self.context = context

        def run(self) -> int:
            player.run(self.context)
            return 0

    def build(context, stop):
        player.stop = stop                 # SIGINT/SIGTERM (run_node) stop the playback
        err.write(f"[play_bag] {args.bag}: {msgs.log_time.size} messages on {len(msgs.topics)} "
                  f"topics, {span:.3f} s, rate {opt.rate:g}"
                  f"{', /clock at %g Hz' % opt.clock_hz if opt.clock_hz else ''}"
                  f"{', looping' if opt.loop else ''}\n")
        return _PlayerApp(context)

    run_node(NODE_NAME, build)
    stats = player.stats
    player._stop_reason = player._stop_reason or (getattr(player.stop, "reason", None) or "")
    te = stats.timing_error_us()
    how = f"stopped ({player._stop_reason})" if stats.stopped else "done"
    err.write(f"[play_bag] {how}: {sum(stats.published.values())} messages"
              f"{', %d clock' % stats.clock_published if stats.clock_published else ''} in "
              f"{stats.wall_s:.3f} s; lateness p50 {te['p50']} us, p99 {te['p99']} us, "
              f"max {te['max']} us\n")
    if opt.stats_json:
        Path(opt.stats_json).write_text(json.dumps(stats.as_dict(), indent=2) + "\n")
    return 0
