"""Play a rosbag2 MCAP bag back onto ROS: the ``ros2 bag play`` this project ships.

``python scripts/play_bag.py BAG [--rate R] [--topics T ...] [--loop] [--clock [HZ]]
[--start-offset S] [--remap FROM:=TO ...]`` publishes every recorded message

- *raw*: the recorded CDR bytes go to ``Publisher.publish(bytes)`` (rclpy 7.1
  hands ``bytes`` to ``publish_raw``), so a subscriber receives exactly what
  was recorded, whatever the type;
- with the *recorded QoS* (:mod:`ftc_tools.recorded_qos`);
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

The messages are loaded first (:mod:`ftc_tools.bag_messages`); options and
statistics are :mod:`ftc_tools.play_options`, the command line
:mod:`ftc_tools.play_cli`.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time

import numpy as np

from ftc_msgs_py import names

from .bag_messages import BagMessages, load_messages
from .play_options import (DEFAULT_CLOCK_HZ, DEFAULT_REALTIME_PRIORITY, PlayError, PlayOptions,
                           PlayStats, add_arguments, message_class, options_from_args,
                           parse_remaps)
from .recorded_qos import qos_from_offers, qos_text

__all__ = ["PlayError", "PlayOptions", "PlayStats", "BagMessages", "load_messages",
           "qos_from_offers", "message_class", "parse_remaps", "Player", "add_arguments",
           "options_from_args", "DEFAULT_CLOCK_HZ", "DEFAULT_REALTIME_PRIORITY",
           "NODE_NAME"]

NODE_NAME = "ftc_bag_player"
#: Timer slack of the playing thread [ns] (Linux default 50 us: every sleep ends up to 50 us late).
_TIMER_SLACK_NS = 1000

_PROGRESS_PERIOD_S = 0.5
_MATCH_GRACE_S = 0.5
_ERRORS_KEPT = 1 << 21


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
            qos, note = qos_from_offers(info["offered_qos_profiles"], info["name"])
            name = self.opt.remap.get(info["name"], info["name"])
            pubs.append(node.create_publisher(cls, name, qos))
            self.stats.qos[info["name"]] = {"topic": name, "qos": qos_text(qos), "note": note}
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
