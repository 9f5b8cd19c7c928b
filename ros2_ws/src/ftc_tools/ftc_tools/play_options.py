"""The bag player's options, statistics, errors and command line (``scripts/play_bag.py``).

:class:`PlayOptions` (checked on construction: :class:`PlayError` names the
bad option and value), :class:`PlayStats` (the ``--stats-json`` document),
:func:`add_arguments` / :func:`options_from_args` (argparse), and the two
small parsers of topic-level input: :func:`parse_remaps` and
:func:`message_class`. The player itself is :mod:`ftc_tools.player`.
"""

from __future__ import annotations

import argparse
import importlib
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PlayError", "PlayOptions", "PlayStats", "message_class", "parse_remaps",
           "add_arguments", "options_from_args", "DEFAULT_CLOCK_HZ", "DEFAULT_SPIN_NS",
           "DEFAULT_REALTIME_PRIORITY"]

#: ``ros2 bag play --clock`` without a value publishes at 40 Hz (ros2bag's ``const=40``).
DEFAULT_CLOCK_HZ = 40.0

#: Sleep until this long before a deadline, then spin (ns). With the timer slack at 1 us
#: (``ftc_tools.player``) a sleep still wakes up to ~50 us late on this machine; spinning
#: the last 50 us costs little CPU (docs/replay.md has the measurements).
DEFAULT_SPIN_NS = 50_000

#: SCHED_FIFO priority of the pacing thread when permitted: the simulator's default
#: (arm_sim ``realtime_priority``, ros2_control's controller_manager uses 50 too).
DEFAULT_REALTIME_PRIORITY = 50


class PlayError(RuntimeError):
    """A bag or an option that cannot be played; the message names it."""


@dataclass
class PlayOptions:
    """What :class:`Player` does (the command-line options, see :func:`add_arguments`)."""

    rate: float = 1.0
    topics: tuple = ()
    loop: bool = False
    clock_hz: float = 0.0
    start_offset: float = 0.0
    remap: dict = field(default_factory=dict)
    delay: float = 0.0
    wait_for_subscribers: float = 0.0
    wait_acked: float = 2.0
    spin_ns: int = DEFAULT_SPIN_NS
    realtime_priority: int = 50
    progress: bool = True
    stats_json: str | None = None

    def __post_init__(self):
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise PlayError(f"--rate must be a positive number (got {self.rate})")
        if not (math.isfinite(self.clock_hz) and self.clock_hz >= 0):
            raise PlayError(f"--clock must be a positive frequency in Hz (got {self.clock_hz})")
        if not (math.isfinite(self.start_offset) and self.start_offset >= 0):
            raise PlayError(f"--start-offset must be a non-negative number of seconds "
                            f"(got {self.start_offset})")
        if not 0 <= self.realtime_priority <= 99:
            raise PlayError(f"--realtime-priority must be 0 (off) or 1-99 "
                            f"(got {self.realtime_priority})")
        for name in ("delay", "wait_for_subscribers", "wait_acked"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise PlayError(f"--{name.replace('_', '-')} must be >= 0 s (got {v})")


@dataclass
class PlayStats:
    """What a playback did; :meth:`as_dict` is the ``--stats-json`` document."""

    published: dict = field(default_factory=dict)
    clock_published: int = 0
    loops: int = 0
    stopped: bool = False
    wall_s: float = 0.0
    bag_span_s: float = 0.0
    rate: float = 1.0
    errors_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    qos: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def timing_error_us(self) -> dict:
        """Lateness of the publishes behind their deadlines [us]: p50, p99, max, mean, n."""
        e = self.errors_ns
        if e.size == 0:
            return {"p50": None, "p99": None, "max": None, "mean": None, "n": 0}
        p50, p99 = np.percentile(e, [50, 99]) * 1e-3
        return {"p50": round(float(p50), 1), "p99": round(float(p99), 1),
                "max": round(float(e.max()) * 1e-3, 1), "mean": round(float(e.mean()) * 1e-3, 1),
                "n": int(e.size)}

    def as_dict(self) -> dict:
        return {"published": dict(self.published), "messages": int(sum(self.published.values())),
                "clock_published": self.clock_published, "loops": self.loops,
                "stopped": self.stopped, "wall_s": round(self.wall_s, 4),
                "bag_span_s": round(self.bag_span_s, 6), "rate": self.rate,
                "timing_error_us": self.timing_error_us(), "qos": self.qos,
                "skipped": self.skipped, "notes": list(self.notes)}


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``); :class:`PlayError` if absent."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise PlayError(f"type name {type_name!r} is not <package>/msg/<Type>")
    pkg, ns, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise PlayError(f"message type {type_name} is not installed") from None


def parse_remaps(rules) -> dict:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}`` (names made absolute); PlayError on a bad rule."""
    out = {}
    for rule in rules or []:
        src, sep, dst = str(rule).partition(":=")
        src, dst = src.strip(), dst.strip()
        if not sep or not src or not dst:
            raise PlayError(f"--remap {rule!r}: expected FROM:=TO")
        out["/" + src.lstrip("/")] = "/" + dst.lstrip("/")
    return out


# --- command line ----------------------------------------------------------------------------

def _number(text: str, ok, must: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and ok(v)):
        raise argparse.ArgumentTypeError(f"{text!r} must be {must}")
    return v


def _positive(text: str) -> float:
    return _number(text, lambda v: v > 0, "a positive number")


def _non_negative(text: str) -> float:
    return _number(text, lambda v: v >= 0, ">= 0")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``play_bag.py`` (``ros2 bag play``'s names where it has them)."""
    parser.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or one .mcap file")
    parser.add_argument("-r", "--rate", type=_positive, default=1.0,
                        help="playback rate (> 0; 2 = twice as fast). Default 1")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="play only these topics (default: all)")
    parser.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC",
                        help="do not play these topics")
    parser.add_argument("-l", "--loop", action="store_true",
                        help="start again at the beginning at the end, until Ctrl-C")
    parser.add_argument("--clock", type=_positive, nargs="?", const=DEFAULT_CLOCK_HZ, default=0.0,
                        metavar="HZ",
                        help="publish /clock at HZ (wall clock; default 40 as ros2 bag play) "
                             "with the playback time (the bag's receive times); the bag's own "
                             "/clock topic is then not played")
    parser.add_argument("--start-offset", type=_non_negative, default=0.0, metavar="S",
                        help="start this many seconds into the bag")
    parser.add_argument("-m", "--remap", nargs="+", default=[], metavar="FROM:=TO",
                        help="publish topic FROM as TO (several allowed)")
    parser.add_argument("-d", "--delay", type=_non_negative, default=0.0, metavar="S",
                        help="sleep S seconds before playing")
    parser.add_argument("--wait-for-subscribers", type=_non_negative, default=0.0, metavar="S",
                        help="before playing, wait up to S seconds for subscribers: until every "
                             "topic has one, or 0.5 s after the first match (messages published "
                             "before a match are lost)")
    parser.add_argument("--wait-for-all-acked", type=_non_negative, default=2.0, metavar="S",
                        dest="wait_acked",
                        help="at the end, wait up to S seconds until reliable subscribers "
                             "acknowledged everything (default 2)")
    parser.add_argument("--spin-us", type=_non_negative, default=DEFAULT_SPIN_NS / 1e3,
                        help="busy-wait this long before each deadline for precise timing "
                             f"(default {DEFAULT_SPIN_NS / 1e3:g}; 0 = sleep only)")
    parser.add_argument("--realtime-priority", type=int, default=DEFAULT_REALTIME_PRIORITY,
                        metavar="P",
                        help="run the pacing thread SCHED_FIFO at priority P (1-99) when the OS "
                             "permits: p99 lateness ~0.3 ms instead of 3-400 ms on a busy "
                             f"machine (docs/replay.md). Default {DEFAULT_REALTIME_PRIORITY}; "
                             "0 = normal scheduling")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--stats-json", metavar="FILE",
                        help="write the playback statistics (counts, timing error) as JSON")


def options_from_args(args) -> PlayOptions:
    return PlayOptions(rate=args.rate, topics=tuple(args.topics), loop=args.loop,
                       clock_hz=float(args.clock or 0.0), start_offset=args.start_offset,
                       remap=parse_remaps(args.remap), delay=args.delay,
                       wait_for_subscribers=args.wait_for_subscribers, wait_acked=args.wait_acked,
                       spin_ns=int(args.spin_us * 1e3), realtime_priority=args.realtime_priority,
                       progress=not args.quiet,
                       stats_json=args.stats_json)
