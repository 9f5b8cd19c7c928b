"""play_bag.py (ftc_tools.player): a bag played back onto ROS, checked by a real subscriber.

The ROS tests start ``scripts/play_bag.py`` in a process of its own and
subscribe in this process (own ``Context``, ``raw=True``, the ``ros_env``
domain). Timing bounds are generous on purpose (shared 2-core machine): the
measured numbers are in docs/replay.md.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from _bagdata import serialized_messages, write_bag
from ftc_msgs_py import names

ROOT = Path(__file__).resolve().parents[4]
PLAY = [sys.executable, str(ROOT / "scripts" / "play_bag.py")]


def dds_messages(n: int):
    """``serialized_messages`` as a subscriber receives them: DDS pads every serialized payload
    to a multiple of 4 bytes, so a recorder's bag holds padded payloads (rclpy's
    ``serialize_message`` does not pad: a ``std_msgs/String`` arrives with up to 3 more zeros)."""
    return [(t, b + b"\0" * (-len(b) % 4), log, m) for t, b, log, m in serialized_messages(n)]


#: History depth recorded for every topic of the ROS tests' bags. The player offers the recorded
#: depth; with the system's depth 10 a reliable KEEP_LAST writer drops what a subscriber starved
#: for 10 ms (this test process on a loaded machine) has not acknowledged yet.
DEEP = 5000


def write_deep_bag(path, msgs):
    from ftc_msgs_py import qos
    from ftc_tools.bag_writer import BagWriter

    w = BagWriter(path)
    for topic in names.RECORDED_TOPICS:
        offer = dict(qos.bag_qos_dicts(topic)[0], depth=DEEP)
        w.add_topic(topic, names.TOPIC_TYPES[topic], [offer])
    for topic, data, log, _ in msgs:
        w.write(topic, data, log)
    w.close()


# --- no ROS ------------------------------------------------------------------------------------

def test_qos_from_offers_keeps_the_recorded_profile_and_depth():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from ftc_tools.player import qos_from_offers

    offer = {"history": "keep_last", "depth": 1000, "reliability": "best_effort",
             "durability": "transient_local", "deadline": {"sec": 2147483647, "nsec": 4294967295},
             "lifespan": {"sec": 2147483647, "nsec": 4294967295}, "liveliness": "automatic",
             "liveliness_lease_duration": {"sec": 2147483647, "nsec": 4294967295},
             "avoid_ros_namespace_conventions": False}
    q, note = qos_from_offers([offer, dict(offer, depth=5)])   # history does not matter
    assert note == ""
    assert (q.depth, q.reliability, q.durability) == (1000, ReliabilityPolicy.BEST_EFFORT,
                                                      DurabilityPolicy.TRANSIENT_LOCAL)
    # rosbag2 < 9 wrote the policies as numbers (reliability 2 = best effort)
    q, _ = qos_from_offers([dict(offer, history=1, reliability=2, durability=2, liveliness=1)])
    assert (q.reliability, q.durability) == (ReliabilityPolicy.BEST_EFFORT,
                                             DurabilityPolicy.VOLATILE)


def test_qos_from_offers_falls_back_to_rosbag2_default_for_mixed_or_missing_offers():
    from rclpy.qos import ReliabilityPolicy

    from ftc_tools.player import qos_from_offers

    q, note = qos_from_offers([{"reliability": "reliable"}, {"reliability": "best_effort"}])
    assert "different QoS" in note and q.reliability == ReliabilityPolicy.RELIABLE and q.depth == 10
    q, note = qos_from_offers([])
    assert "no recorded QoS" in note and q.depth == 10


def test_parse_remaps_makes_names_absolute_and_rejects_bad_rules():
    from ftc_tools.player import PlayError, parse_remaps

    assert parse_remaps(["joint_states:=/replay/joint_states", "/a:=b"]) == {
        "/joint_states": "/replay/joint_states", "/a": "/b"}
    with pytest.raises(PlayError, match="FROM:=TO"):
        parse_remaps(["/a=/b"])


def test_load_messages_sorts_by_receive_time_and_keeps_bytes(tmp_path):
    from ftc_tools.player import load_messages

    msgs = serialized_messages(50)
    shuffled = list(reversed(msgs))             # written out of order
    write_bag(tmp_path / "bag", shuffled).close()
    got = load_messages(tmp_path / "bag")
    want = sorted(msgs, key=lambda m: m[2])
    assert got.log_time.tolist() == [m[2] for m in want]
    topics = [got.topics[i]["name"] for i in got.topic_index.tolist()]
    assert topics == [m[0] for m in want]
    assert got.data == [m[1] for m in want]
    only = load_messages(tmp_path / "bag", topics=[names.TOPIC_CLOCK, "/nope"])
    assert [t["name"] for t in only.topics] == [names.TOPIC_CLOCK]
    assert only.skipped == {"/nope": "not in the bag"}


def test_load_messages_reads_a_bag_written_by_the_rosbags_library(tmp_path):
    """Any rosbag2 MCAP bag: here one written by ``rosbags`` (metadata version 8)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from ftc_tools.player import load_messages, qos_from_offers

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    payloads = [store.serialize_cdr(String(data=f"m{i}"), "std_msgs/msg/String") for i in range(20)]
    with Writer(tmp_path / "rb", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        for i, p in enumerate(payloads):
            w.write(conn, 1_000_000_000 + i * 10_000_000, p)
    got = load_messages(tmp_path / "rb")
    assert [t["name"] for t in got.topics] == ["/chatter"]
    assert got.topics[0]["type"] == "std_msgs/msg/String"
    assert got.data == [bytes(p) for p in payloads]
    qos_from_offers(got.topics[0]["offered_qos_profiles"])   # whatever rosbags wrote, it parses


# --- ROS: a subscriber in this process ---------------------------------------------------------

class Sink:
    """Raw subscriptions in a Context of this test, recording (receive ns, bytes) per topic.

    ``sent[topic]``: each message's DDS source timestamp [ns, wall clock], the time the player
    wrote it. A ``(msg, info)`` callback needs the ``SingleThreadedExecutor`` (the
    ``EventsExecutor`` of rclpy 7.1.6 fails on it, ``ftc_msgs_py.source_lock``).
    """

    def __init__(self, env: dict, topics: dict, monkeypatch):
        monkeypatch.setenv("ROS_DOMAIN_ID", env["ROS_DOMAIN_ID"])
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        from ftc_tools.player import message_class

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("play_bag_sink", context=self.context)
        profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        self.got = {t: [] for t in topics}
        self.sent = {t: [] for t in topics}
        for topic, type_name in topics.items():
            self.node.create_subscription(message_class(type_name), topic, self._cb(topic), profile,
                                          raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._future = rclpy.task.Future()

    def _cb(self, topic):
        got, sent = self.got[topic], self.sent[topic]

        def on_message(data, info):
            got.append((time.perf_counter_ns(), data))
            sent.append(info["source_timestamp"])
        return on_message

    def spin_until(self, done, timeout: float) -> None:
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            self.executor.spin_until_future_complete(self._future, timeout_sec=0.1)

    def close(self) -> None:
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


@pytest.fixture
def sink_factory(ros_env, monkeypatch):
    made = []

    def make(topics):
        s = Sink(ros_env, topics, monkeypatch)
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


def _play(ros_env, bag, *args, stats=None):
    cmd = PLAY + [str(bag), "--wait-for-subscribers", "20", "--quiet"] + list(args)
    if stats is not None:
        cmd += ["--stats-json", str(stats)]
    return subprocess.Popen(cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _finish(proc, sink, expected: dict, timeout: float = 60.0):
    def done():
        return proc.poll() is not None and all(len(sink.got[t]) >= n for t, n in expected.items())

    sink.spin_until(done, timeout)
    sink.spin_until(lambda: False, 0.2)     # anything in flight after the counts were reached
    out, err = proc.communicate(timeout=30)
    return proc.returncode, err


@pytest.mark.ros
def test_play_bag_reproduces_recorded_messages_byte_for_byte_at_recorded_timing(
        tmp_path, ros_env, sink_factory):
    msgs = dds_messages(600)                 # 0.6 s: 2,400 messages on 4 topics at 1 kHz and 3 more
    write_deep_bag(tmp_path / "bag", msgs)
    topics = {t: names.TOPIC_TYPES[t] for t in names.RECORDED_TOPICS}
    sink = sink_factory(topics)
    want = {t: [m[1] for m in msgs if m[0] == t] for t in topics}
    proc = _play(ros_env, tmp_path / "bag", stats=tmp_path / "stats.json")
    code, err = _finish(proc, sink, {t: len(v) for t, v in want.items()})
    assert code == 0, err
    for t in topics:
        assert [d for _, d in sink.got[t]] == want[t], t      # every message, in order, same bytes
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["messages"] == len(msgs)
    assert stats["qos"][names.TOPIC_JOINT_STATES]["qos"] == f"reliable, volatile, keep_last {DEEP}"
    # lateness of each publish behind its deadline: generous bounds (typical p50 ~ 10 us)
    assert stats["timing_error_us"]["p50"] < 5000
    assert abs(stats["wall_s"] - stats["bag_span_s"]) < 0.5
    # seen from the subscriber: when the player wrote each message (its DDS source timestamp)
    # against the recorded receive times, up to one offset. Not the arrival times: those add
    # this process's scheduling and DDS's repair of a reader that matched after the player's
    # writer did (CI at 5937179, loaded: the first 230 states arrived in one burst 270 ms late)
    log = np.array([m[2] for m in msgs if m[0] == names.TOPIC_JOINT_STATES], dtype=np.int64)
    sent = np.array(sink.sent[names.TOPIC_JOINT_STATES], dtype=np.int64)
    arr = np.array([r for r, _ in sink.got[names.TOPIC_JOINT_STATES]], dtype=np.int64)
    err_ms = np.abs((sent - log) - np.median(sent - log)) * 1e-6
    arr_ms = np.abs((arr - log) - np.median(arr - log)) * 1e-6
    print(f"player lateness {stats['timing_error_us']} us; write time error p50 "
          f"{np.median(err_ms):.3f} ms, p99 {np.percentile(err_ms, 99):.3f} ms; arrival "
          f"error p50 {np.median(arr_ms):.3f} ms, p99 {np.percentile(arr_ms, 99):.3f} ms")
    assert np.median(err_ms) < 20.0


@pytest.mark.ros
def test_play_bag_rate_topics_remap_and_start_offset(tmp_path, ros_env, sink_factory):
    msgs = serialized_messages(800)
    write_deep_bag(tmp_path / "bag", msgs)
    start = min(m[2] for m in msgs)
    offset_ns = 200_000_000
    want = [m[1] for m in msgs if m[0] == names.TOPIC_JOINT_STATES and m[2] >= start + offset_ns]
    want_diag = [m[1] for m in msgs
                 if m[0] == names.TOPIC_DIAGNOSTICS and m[2] >= start + offset_ns]
    sink = sink_factory({"/replayed/joint_states": names.TOPIC_TYPES[names.TOPIC_JOINT_STATES],
                         names.TOPIC_DIAGNOSTICS: names.TOPIC_TYPES[names.TOPIC_DIAGNOSTICS],
                         names.TOPIC_CLOCK: names.TOPIC_TYPES[names.TOPIC_CLOCK]})
    proc = _play(ros_env, tmp_path / "bag", "--rate", "4", "--start-offset", "0.2",
                 "--topics", names.TOPIC_JOINT_STATES, names.TOPIC_DIAGNOSTICS,
                 "--remap", "/joint_states:=/replayed/joint_states", stats=tmp_path / "s.json")
    code, err = _finish(proc, sink, {"/replayed/joint_states": len(want),
                                     names.TOPIC_DIAGNOSTICS: len(want_diag)})
    assert code == 0, err
    assert [d for _, d in sink.got["/replayed/joint_states"]] == want
    assert [d for _, d in sink.got[names.TOPIC_DIAGNOSTICS]] == want_diag
    assert sink.got[names.TOPIC_CLOCK] == []            # not selected
    stats = json.loads((tmp_path / "s.json").read_text())
    span = (max(m[2] for m in msgs) - start - offset_ns) * 1e-9      # ~0.6 s of bag
    # at rate 4 the bag's 0.6 s take 0.15 s (bounds: scheduling on a shared machine)
    assert span / 4 - 0.01 <= stats["wall_s"] < span / 4 + 0.4


@pytest.mark.ros
def test_play_bag_clock_publishes_playback_time_instead_of_the_recorded_clock(
        tmp_path, ros_env, sink_factory):
    from rosgraph_msgs.msg import Clock
    from rclpy.serialization import deserialize_message

    msgs = serialized_messages(500)
    write_deep_bag(tmp_path / "bag", msgs)
    start, end = min(m[2] for m in msgs), max(m[2] for m in msgs)
    sink = sink_factory({names.TOPIC_CLOCK: names.TOPIC_TYPES[names.TOPIC_CLOCK],
                         names.TOPIC_JOINT_STATES: names.TOPIC_TYPES[names.TOPIC_JOINT_STATES]})
    proc = _play(ros_env, tmp_path / "bag", "--clock", "200", "--rate", "2",
                 stats=tmp_path / "s.json")
    code, err = _finish(proc, sink, {names.TOPIC_JOINT_STATES: 500})
    assert code == 0, err
    stamps = [deserialize_message(d, Clock).clock for _, d in sink.got[names.TOPIC_CLOCK]]
    ns = np.array([s.sec * 1_000_000_000 + s.nanosec for s in stamps], dtype=np.int64)
    # the bag's receive-time line (epoch ns), not the recorded sim time (0 .. 0.5 s)
    assert ns.size > 0 and np.all((ns >= start) & (ns <= end)) and np.all(np.diff(ns) > 0)
    # 0.5 s of bag at rate 2 = 0.25 s of wall clock at 200 Hz: 50 ticks, 5 ms of bag time apart
    assert 40 <= ns.size <= 52
    assert np.allclose(np.diff(ns), 10_000_000, atol=2)
    stats = json.loads((tmp_path / "s.json").read_text())
    assert names.TOPIC_CLOCK not in stats["published"]


@pytest.mark.ros
def test_play_bag_loop_stops_cleanly_on_ctrl_c(tmp_path, ros_env):
    write_bag(tmp_path / "bag", serialized_messages(200)).close()
    proc = subprocess.Popen(PLAY + [str(tmp_path / "bag"), "--loop", "--stats-json",
                                    str(tmp_path / "s.json")],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = "-"
    while line and "messages on" not in line:   # the player's first line: it is set up
        line = proc.stderr.readline()
    time.sleep(1.0)                              # ~5 loops of the 0.2 s bag
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "stopped (SIGINT)" in err
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["stopped"] is True and stats["loops"] >= 2
