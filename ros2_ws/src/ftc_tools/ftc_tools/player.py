"""Play a rosbag2 MCAP bag back onto ROS: the ``ros2 bag play`` this project ships.

``python scripts/play_bag.py BAG [--rate R] [--topics T ...] [--loop] [--clock [HZ]]
[--start-offset S] [--remap FROM:=TO ...]`` publishes every recorded message

- *raw*: the recorded CDR bytes go to ``Publisher.publish(bytes)`` (rclpy 7.1
  hands ``bytes`` to ``publish_raw``), so a subscriber receives exactly what
  was recorded, whatever the type;
- with the *recorded QoS*: the topic's ``offered_qos_profiles`` (from
  ``metadata.yaml``, else the MCAP channel metadata). As rosbag2's
  ``Rosbag2QoS::adapt_offer_to_recorded_offers``: when every recorded
  publisher offered the same compatibility policies (reliability,
  durability, deadline, liveliness and its lease) the first offer is used,
  otherwise (or with no offer) rosbag2's default (reliable, volatile,
  keep-last 10) with a warning. Unlike rosbag2, which resets the history to
  keep-last 10, the recorded history depth is kept (history never affects
  matching; keeping it keeps the original publisher's buffering);
- at the *recorded timing*: message ``i`` is due at
  ``wall0 + (log_time_i - log_time_0) / rate`` on the monotonic clock, an
  absolute deadline, so waiting errors never accumulate; the lateness of
  every publish is measured (``PlayStats.timing_error_us``). The pacing thread
  sleeps with a 1 us timer slack, spins the last ``--spin-us``, and runs
  SCHED_FIFO at ``--realtime-priority`` (default 50, as the simulator) when
  the OS permits.

``--clock [HZ]`` publishes ``rosgraph_msgs/Clock`` on ``/clock`` at ``HZ``
(wall clock) carrying the *playback time*: the bag's receive-time line
(``log_time``, ns since the epoch for a rosbag2 recording), as ``ros2 bag
play --clock`` does; as there, ``HZ`` defaults to 40 when the flag has no
value, and the bag's own ``/clock`` topic is then not played (rosbag2
PR #1646). This project's bags also hold the simulator's ``/clock`` (sim
time): play that one instead by leaving ``--clock`` out.

Bags are read with :mod:`ftc_tools.bag_reader` (sequential scan, tolerant of
a file cut short); all selected messages are loaded and sorted by
``log_time`` before playback starts (a 20 s run of this system is about
100,000 messages, 30 MB).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ftc_msgs_py import names

from . import bag_reader

__all__ = ["PlayError", "PlayOptions", "PlayStats", "BagMessages", "load_messages",
           "qos_from_offers", "message_class", "parse_remaps", "Player", "add_arguments",
           "options_from_args", "main", "DEFAULT_CLOCK_HZ", "DEFAULT_REALTIME_PRIORITY",
           "NODE_NAME"]

#: ``ros2 bag play --clock`` without a value publishes at 40 Hz (ros2bag's ``const=40``).
DEFAULT_CLOCK_HZ = 40.0
NODE_NAME = "ftc_bag_player"

#: Sleep until this long before a deadline, then spin (ns). With the timer slack at 1 us
#: (:func:`_precise_sleeps`) a sleep still wakes up to ~50 us late on this machine; spinning
#: the last 50 us costs little CPU (docs/replay.md has the measurements).
DEFAULT_SPIN_NS = 50_000
#: Timer slack of the playing thread [ns] (Linux default 50 us: every sleep ends up to 50 us late).
_TIMER_SLACK_NS = 1000

#: SCHED_FIFO priority of the pacing thread when permitted: the simulator's default
#: (arm_sim ``realtime_priority``, ros2_control's controller_manager uses 50 too).
DEFAULT_REALTIME_PRIORITY = 50

_PROGRESS_PERIOD_S = 0.5
_MATCH_GRACE_S = 0.5
_ERRORS_KEPT = 1 << 21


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


# --- the bag ---------------------------------------------------------------------------------

@dataclass
class BagMessages:
    """The messages to play, sorted by ``log_time``.

    ``topics``: one dict per played topic (``name``, ``type``,
    ``offered_qos_profiles`` as a list of dicts, ``serialization_format``);
    ``log_time`` int64 ns; ``topic_index`` into ``topics``; ``data`` the CDR
    bytes; ``start_ns`` the bag's first receive time (all topics).
    """

    topics: list
    log_time: np.ndarray
    topic_index: np.ndarray
    data: list
    start_ns: int
    truncated: bool = False
    skipped: dict = field(default_factory=dict)


def _as_list(offers) -> list:
    if isinstance(offers, list):
        return offers
    if isinstance(offers, str) and offers.strip():
        try:
            value = yaml.safe_load(offers)
        except yaml.YAMLError:
            return []
        return value if isinstance(value, list) else []
    return []


def _metadata_topics(bag: bag_reader.Bag) -> dict:
    out = {}
    for entry in (bag.metadata or {}).get("topics_with_message_count", []) or []:
        tm = (entry or {}).get("topic_metadata") or {}
        if tm.get("name"):
            out[tm["name"]] = tm
    return out


def load_messages(path, topics=(), *, exclude=()) -> BagMessages:
    """Every message of the bag at ``path`` on ``topics`` (all if empty), sorted by log time.

    Raises :class:`PlayError` naming the bag and the problem.
    """
    try:
        bag = bag_reader.open_bag(path)
    except bag_reader.BagReadError as exc:
        raise PlayError(str(exc)) from None
    meta_topics = _metadata_topics(bag)
    wanted = set(topics)
    excluded = set(exclude)
    index: dict[str, int] = {}
    infos: list[dict] = []
    logs: list[int] = []
    tidx: list[int] = []
    data: list[bytes] = []
    skipped: dict[str, str] = {}
    start = None
    truncated = False
    for f in bag.files:
        scan = bag_reader._Scan(f)
        chan_topic: dict[int, int | None] = {}
        try:
            for cid, t_log, _t_pub, payload in scan.messages():
                start = t_log if start is None else min(start, t_log)
                k = chan_topic.get(cid, -1)
                if k == -1:
                    k = chan_topic[cid] = _channel_topic(scan, cid, f, wanted, excluded,
                                                         meta_topics, index, infos, skipped)
                if k is None:
                    continue
                logs.append(t_log)
                tidx.append(k)
                data.append(payload)
        except bag_reader.BagReadError as exc:
            raise PlayError(str(exc)) from None
        truncated |= scan.truncated
    if wanted:
        absent = sorted(wanted - set(index) - set(skipped))
        for t in absent:
            skipped[t] = "not in the bag"
    log = np.asarray(logs, dtype=np.int64)
    order = np.argsort(log, kind="stable")
    return BagMessages(topics=infos, log_time=log[order],
                       topic_index=np.asarray(tidx, dtype=np.int32)[order],
                       data=[data[i] for i in order.tolist()], start_ns=int(start or 0),
                       truncated=truncated, skipped=skipped)


def _channel_topic(scan, cid, f, wanted, excluded, meta_topics, index, infos, skipped):
    ch = scan.channels.get(cid)
    if ch is None:
        raise PlayError(f"{f}: message on channel {cid} before its channel record")
    name = ch.topic
    if (wanted and name not in wanted) or name in excluded:
        return None
    if name in index:
        return index[name]
    if ch.message_encoding != "cdr":
        skipped[name] = f"message encoding {ch.message_encoding!r} is not cdr"
        return None
    schema = scan.schemas.get(ch.schema_id)
    tm = meta_topics.get(name, {})
    type_name = (schema.name if schema else "") or tm.get("type", "")
    offers = _as_list(tm.get("offered_qos_profiles")) or \
        _as_list(ch.metadata.get("offered_qos_profiles"))
    index[name] = len(infos)
    infos.append({"name": name, "type": type_name, "offered_qos_profiles": offers,
                  "serialization_format": "cdr"})
    return index[name]


# --- QoS and types ---------------------------------------------------------------------------

_HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
_RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3,
                "best_available": 4}
_DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3,
               "best_available": 4}
_LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_node": 2, "manual_by_topic": 3,
               "unknown": 4, "best_available": 5}
_INFINITE = (2147483647, 4294967295)


def _policy(value, table: dict, key: str) -> int:
    if isinstance(value, bool):
        raise PlayError(f"QoS {key}: {value!r} is not a policy")
    if isinstance(value, int):
        return value
    text = str(value).strip().lower()
    if text not in table:
        raise PlayError(f"QoS {key}: unknown policy {value!r} (known: {', '.join(table)})")
    return table[text]


def _duration(value, key: str):
    """``{sec, nsec}`` -> ``(sec, nsec)`` or ``None`` for the infinite/unset value."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise PlayError(f"QoS {key}: expected {{sec, nsec}}, got {value!r}")
    sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
    if (sec, nsec) == _INFINITE or (sec, nsec) == (0, 0) or sec >= 0x7FFFFFFF:
        return None
    return sec, nsec


def _compat(offer: dict) -> tuple:
    return (_policy(offer.get("reliability", "reliable"), _RELIABILITY, "reliability"),
            _policy(offer.get("durability", "volatile"), _DURABILITY, "durability"),
            _duration(offer.get("deadline"), "deadline"),
            _policy(offer.get("liveliness", "automatic"), _LIVELINESS, "liveliness"),
            _duration(offer.get("liveliness_lease_duration"), "liveliness_lease_duration"))


def qos_from_offers(offers) -> tuple:
    """``(QoSProfile, note)`` for a topic's recorded offers (see the module doc).

    ``note`` is empty when the recorded profile was used, else says why not.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    offers = [o for o in (offers or []) if isinstance(o, dict)]
    if not offers:
        return default, "no recorded QoS: rosbag2's default (reliable, volatile, keep_last 10)"
    compat = [_compat(o) for o in offers]
    if any(c != compat[0] for c in compat[1:]):
        return default, ("recorded publishers offered different QoS: rosbag2's default "
                         "(reliable, volatile, keep_last 10)")
    o = offers[0]
    rel, dur, deadline, live, lease = compat[0]
    history = _policy(o.get("history", "keep_last"), _HISTORY, "history")
    depth = int(o.get("depth", 10) or 10)
    if history not in (1, 2):
        history, depth = 1, 10
    kw = dict(history=HistoryPolicy(history), depth=max(1, depth),
              reliability=ReliabilityPolicy(rel), durability=DurabilityPolicy(dur),
              liveliness=LivelinessPolicy(live),
              avoid_ros_namespace_conventions=bool(o.get("avoid_ros_namespace_conventions", False)))
    if deadline:
        kw["deadline"] = Duration(seconds=deadline[0], nanoseconds=deadline[1])
    if lease:
        kw["liveliness_lease_duration"] = Duration(seconds=lease[0], nanoseconds=lease[1])
    lifespan = _duration(o.get("lifespan"), "lifespan")
    if lifespan:
        kw["lifespan"] = Duration(seconds=lifespan[0], nanoseconds=lifespan[1])
    return QoSProfile(**kw), ""


def _qos_text(q) -> str:
    return (f"{q.reliability.name.lower()}, {q.durability.name.lower()}, "
            f"{q.history.name.lower()} {q.depth}")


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


# --- playback --------------------------------------------------------------------------------

class Player:
    """Publishes :class:`BagMessages` in time (see the module doc). One use: :meth:`run`."""

    def __init__(self, messages: BagMessages, options: PlayOptions, *, out=sys.stderr):
        self.msgs = messages
        self.opt = options
        self.out = out
        self.stop = threading.Event()
        self.stats = PlayStats(rate=options.rate)
        self._stop_reason = ""

    # -- signals ---------------------------------------------------------------------------
    def request_stop(self, reason: str = "") -> None:
        self._stop_reason = reason or self._stop_reason
        self.stop.set()

    # -- the run ---------------------------------------------------------------------------
    def run(self, context) -> PlayStats:
        """Create the node and publishers in ``context``, play, and tear down."""
        from rclpy.node import Node

        opt = self.opt
        node = Node(NODE_NAME, context=context, start_parameter_services=False)
        try:
            pubs = self._publishers(node)
            clock_pub = None
            if opt.clock_hz > 0:
                from rosgraph_msgs.msg import Clock

                clock_name = opt.remap.get(names.TOPIC_CLOCK, names.TOPIC_CLOCK)
                from rclpy.qos import QoSProfile, ReliabilityPolicy

                clock_pub = node.create_publisher(
                    Clock, clock_name, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
                self._clock_msg = Clock()
            if opt.wait_for_subscribers > 0:
                self._wait_matched(pubs + ([clock_pub] if clock_pub else []))
            self._play(pubs, clock_pub)
            if opt.wait_acked > 0 and not self.stop.is_set():
                self._wait_acked(pubs)
        finally:
            node.destroy_node()
        return self.stats

    def _publishers(self, node) -> list:
        pubs = []
        for info in self.msgs.topics:
            cls = message_class(info["type"])
            qos, note = qos_from_offers(info["offered_qos_profiles"])
            name = self.opt.remap.get(info["name"], info["name"])
            pubs.append(node.create_publisher(cls, name, qos))
            self.stats.qos[info["name"]] = {"topic": name, "qos": _qos_text(qos), "note": note}
            if note:
                self._say(f"warning: {info['name']}: {note}")
            self.stats.published[info["name"]] = 0
        return pubs

    def _wait_matched(self, pubs) -> None:
        """Wait until every topic has a subscriber, or until one has and the others had
        :data:`_MATCH_GRACE_S` more (endpoints of one participant match within
        milliseconds of each other: the rest are topics nobody subscribes to)."""
        deadline = time.monotonic() + self.opt.wait_for_subscribers
        first = None
        while not self.stop.is_set():
            matched = [p.get_subscription_count() > 0 for p in pubs]
            now = time.monotonic()
            if all(matched):
                return
            if any(matched):
                first = now if first is None else first
                if now - first >= _MATCH_GRACE_S:
                    return
            if now > deadline:
                self._say(f"warning: no subscriber after {self.opt.wait_for_subscribers:g} s; "
                          "playing anyway")
                return
            self.stop.wait(0.02)

    def _wait_acked(self, pubs) -> None:
        from rclpy.duration import Duration

        end = time.monotonic() + self.opt.wait_acked
        for p in pubs:
            left = max(0.0, end - time.monotonic())
            if not p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self._say(f"warning: {p.topic_name}: not every message acknowledged within "
                          f"{self.opt.wait_acked:g} s")

    def _wait_until(self, deadline_ns: int) -> bool:
        """Wait for ``deadline_ns`` (perf_counter_ns); False when asked to stop."""
        spin = self.opt.spin_ns
        now = time.perf_counter_ns()
        left = deadline_ns - now
        if left > spin:
            if self.stop.wait((left - spin) * 1e-9):
                return False
        elif self.stop.is_set():
            return False
        while time.perf_counter_ns() < deadline_ns:
            pass
        return True

    def _play(self, pubs, clock_pub) -> None:
        m, opt, st = self.msgs, self.opt, self.stats
        gc.collect()
        gc.freeze()   # the loaded messages never move through the collector's generations again
        if not _precise_sleeps():
            st.notes.append("timer slack not settable: sleeps may end up to 50 us late")
        if opt.realtime_priority:
            # this thread only, after the DDS threads exist (they would inherit the policy)
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(opt.realtime_priority))
            except (OSError, AttributeError) as exc:
                st.notes.append(f"SCHED_FIFO {opt.realtime_priority} not permitted ({exc})")
                self._say(f"note: SCHED_FIFO {opt.realtime_priority} not permitted ({exc}): "
                          "normal scheduling, less precise timing (--realtime-priority 0 to "
                          "not ask)")
        start_ns = m.start_ns + int(round(opt.start_offset * 1e9))
        first = int(np.searchsorted(m.log_time, start_ns, side="left"))
        n = m.log_time.size - first
        if n <= 0:
            self._say("nothing to play (no message at or after the start offset)")
            return
        rel = (m.log_time[first:] - start_ns).astype(np.float64) / opt.rate
        rel_ns = np.round(rel).astype(np.int64).tolist()
        st.bag_span_s = float(m.log_time[-1] - start_ns) * 1e-9
        tidx = m.topic_index[first:].tolist()
        data = m.data[first:]
        topic_names = [t["name"] for t in m.topics]
        counts = [0] * len(pubs)
        errors = np.zeros(min(n if not opt.loop else _ERRORS_KEPT, _ERRORS_KEPT), dtype=np.int64)
        n_err = 0
        clock_period = int(round(1e9 / opt.clock_hz)) if clock_pub else 0
        total_s = rel_ns[-1] * 1e-9 if rel_ns else 0.0
        t_begin = time.perf_counter_ns()
        if opt.delay > 0 and self.stop.wait(opt.delay):
            st.stopped = True
            return
        tty = hasattr(self.out, "isatty") and self.out.isatty()
        next_progress = time.monotonic() + (_PROGRESS_PERIOD_S if tty else 4 * _PROGRESS_PERIOD_S)
        while True:
            wall0 = time.perf_counter_ns()
            next_clock = wall0
            for i in range(n):
                deadline = wall0 + rel_ns[i]
                if clock_pub is not None:
                    while next_clock <= deadline:
                        if not self._wait_until(next_clock):
                            break
                        bag_ns = start_ns + int((next_clock - wall0) * opt.rate)
                        self._publish_clock(clock_pub, bag_ns)
                        next_clock += clock_period
                    if self.stop.is_set():
                        break
                if not self._wait_until(deadline):
                    break
                late = time.perf_counter_ns() - deadline
                k = tidx[i]
                pubs[k].publish(data[i])
                counts[k] += 1
                errors[n_err % errors.size] = late
                n_err += 1
                if self.opt.progress and time.monotonic() >= next_progress:
                    next_progress = time.monotonic() + (_PROGRESS_PERIOD_S if tty
                                                        else 4 * _PROGRESS_PERIOD_S)
                    self._progress(rel_ns[i] * 1e-9, total_s, n_err,
                                   errors[:min(n_err, errors.size)], tty)
            st.loops += 1
            if self.stop.is_set() or not opt.loop:
                break
        st.stopped = self.stop.is_set()
        st.wall_s = (time.perf_counter_ns() - t_begin) * 1e-9
        st.errors_ns = errors[:min(n_err, errors.size)].copy()
        for k, c in enumerate(counts):
            st.published[topic_names[k]] = c
        if self.opt.progress and tty:
            self.out.write("\n")

    def _publish_clock(self, pub, t_ns: int) -> None:
        msg = self._clock_msg
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        pub.publish(msg)
        self.stats.clock_published += 1

    def _progress(self, at_s: float, total_s: float, n: int, errors: np.ndarray, tty: bool) -> None:
        tail = errors[-20000:]
        p50, p99 = (np.percentile(tail, [50, 99]) * 1e-3) if tail.size else (0.0, 0.0)
        line = (f"[play_bag] {at_s * self.opt.rate:8.2f} / {total_s * self.opt.rate:.2f} s bag time"
                f"  {n} msgs  rate {self.opt.rate:g}  late p50 {p50:.0f} us p99 {p99:.0f} us")
        self.out.write(("\r" + line) if tty else (line + "\n"))
        self.out.flush()

    def _say(self, text: str) -> None:
        self.out.write(f"[play_bag] {text}\n")
        self.out.flush()


def _precise_sleeps() -> bool:
    """Set this thread's timer slack to 1 us (Linux ``prctl(PR_SET_TIMERSLACK)``); False if not."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(29, _TIMER_SLACK_NS, 0, 0, 0) == 0   # 29 = PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        return False


# --- command line ----------------------------------------------------------------------------

def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def _non_negative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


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
