"""The recorder node: every topic of the system into a rosbag2 MCAP bag.

``python -m ftc_tools.recorder [--bag DIR] [--ros-args -p bag:=DIR ...]``
(console script ``recorder``; ``ros2 run ftc_tools recorder`` on a full ROS
install). Parameters (all read-only):

- ``bag`` (string): the bag directory to create (must not exist or be
  empty); ``--bag`` on the command line wins; default
  ``rosbag2_<YYYY_MM_DD-HH_MM_SS>`` in the working directory, as rosbag2;
- ``topics`` (string array): default ``ftc_msgs_py.names.RECORDED_TOPICS``
  (the system's topics incl. ``/parameter_events``, ``/clock`` and the
  stats topics); topics outside ``TOPIC_TYPES`` are subscribed once the
  graph shows their type;
- ``compression`` (``zstd`` | ``lz4`` | ``none``), ``chunk_size`` (bytes),
  ``flush_interval`` (s): how chunks are written (:mod:`ftc_tools.bag_writer`);
- ``drain_timeout`` (s): after SIGINT/SIGTERM keep receiving until no message
  came for 0.25 s, at most this long, so that messages in flight are written.

Each topic's ``offered_qos_profiles`` are, as rosbag2 records them, the
profiles its publishers offer, read from the graph
(``node.get_publishers_info_by_topic``): one per publisher (by endpoint
GID), publishers that join after the recorder subscribed included (the graph
is read again whenever a topic's publisher count changes, and at the topic's
first message, when its channel is written). A publisher that joins after
that first message is logged at the end (its offer cannot join the channel's,
and ``metadata.yaml`` must list the channel's).

Messages are taken serialized (``raw=True``: no deserialisation at 1 kHz),
with ``ftc_msgs_py.qos.recorder_profile`` (reliable, deep queue); each
callback only appends ``(topic, bytes, receive time)`` to the queue of a
:class:`~ftc_tools.bag_writer.QueuedBagWriter`, whose thread writes the
bag. ``log_time`` (and ``publish_time``, which an rclpy subscription does
not report) is the receive wall time in ns since the epoch, as rosbag2's
recorder; the publisher's own stamps stay inside the messages.

While it runs it publishes its status on ``/ftc_recorder/status``
(``std_msgs/String``, JSON ``{"bag", "matched": {topic: publishers matched},
"counts": {topic: messages taken}, "final"}``) twice a second and whenever
a match changes: the launcher starts the run only once every publisher is
matched here. At the end the bag is finalised (summary, ``metadata.yaml``),
a last status with ``"final": true`` is published, and one JSON line is
printed on stdout: ``{"recorder": {"bag": ..., "message_count": N,
"counts": {topic: n}}}``. Exit code 0; 2 for bad parameters; 1 if the bag
could not be written.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

from ftc_msgs_py import names, qos
from ftc_runtime.runner import NodeApp, run_node

from .bag_writer import (DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL, BagWriteError, BagWriter,
                         QueuedBagWriter, qos_profile_dict)

__all__ = ["Recorder", "main", "message_class", "default_bag_name"]

_QUIET_S = 0.25


def default_bag_name() -> str:
    """rosbag2's default output name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (``ValueError`` naming it when not importable)."""
    from .msgdefs import MessageTypeError, split_type

    try:
        pkg, ns, name = split_type(type_name)
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (MessageTypeError, ImportError, AttributeError) as exc:
        raise ValueError(f"message type {type_name!r} is not importable: {exc}") from None


class Recorder:
    """Subscriptions of one node feeding a :class:`QueuedBagWriter` (see the module doc)."""

    def __init__(self, node, bag_dir, *, topics=names.RECORDED_TOPICS, compression="zstd",
                 chunk_size=DEFAULT_CHUNK_SIZE, flush_interval=DEFAULT_FLUSH_INTERVAL,
                 custom_data=None):
        self.node = node
        self.bag_dir = Path(bag_dir)
        writer = BagWriter(self.bag_dir, compression=compression, chunk_size=chunk_size,
                           flush_interval=flush_interval, custom_data=custom_data)
        self.queue = QueuedBagWriter(writer)
        self._subs: dict[str, object] = {}
        self._offered: dict[str, set] = {}
        self._pending: list[str] = []
        from std_msgs.msg import String

        self._status_msg = String()
        self._status_pub = node.create_publisher(String, names.TOPIC_RECORDER_STATUS,
                                                 qos.profile(names.TOPIC_RECORDER_STATUS))
        self._matched: dict[str, int] = {}
        self._status_at = 0.0
        for topic in dict.fromkeys(topics):
            type_name = names.TOPIC_TYPES.get(topic)
            if type_name is None:
                self._pending.append(topic)
            else:
                self._subscribe(topic, type_name)
        if self._pending:
            node.create_timer(0.5, self._discover)
        node.create_timer(0.1, self._watch)

    def _subscribe(self, topic: str, type_name: str) -> None:
        cls = message_class(type_name)
        self.queue.writer.add_topic(topic, type_name, [])
        self._offered[topic] = set()
        self.record_offers(topic)
        put = self.queue.put
        clock = time.time_ns
        first = [True]

        def on_message(data, _topic=topic):
            now = clock()
            if first[0]:  # the publisher of the first message is in the channel's offers
                first[0] = False
                self.record_offers(_topic)
            put(_topic, data, now, now)

        self._subs[topic] = self.node.create_subscription(
            cls, topic, on_message, qos.recorder_profile(topic), raw=True)

    def _discover(self) -> None:
        if not self._pending:
            return
        known = dict(self.node.get_topic_names_and_types())
        for topic in list(self._pending):
            types = known.get(topic)
            if types:
                try:
                    self._subscribe(topic, types[0])
                except (ValueError, BagWriteError) as exc:
                    self.node.get_logger().error(f"cannot record {topic}: {exc}")
                self._pending.remove(topic)
                self.node.get_logger().info(f"recording {topic} ({types[0]})")

    def record_offers(self, topic: str) -> int:
        """Add the offer of every publisher of ``topic`` the graph shows and the bag lacks.

        Returns how many were new. One offer per publisher endpoint (GID), as rosbag2.
        """
        seen = self._offered[topic]
        new = 0
        for info in self.node.get_publishers_info_by_topic(topic):
            gid = bytes(info.endpoint_gid)
            if gid in seen:
                continue
            seen.add(gid)
            self.queue.put_offer(topic, qos_profile_dict(info.qos_profile))
            new += 1
        return new

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.queue.writer.counts)

    def matched(self) -> dict[str, int]:
        """Publishers matched per recorded topic."""
        return {t: sub.get_publisher_count() for t, sub in self._subs.items()}

    def status(self, *, final: bool = False) -> dict:
        counts = self.counts
        return {"node": names.NODE_RECORDER, "bag": str(self.bag_dir), "matched": self._matched,
                "counts": counts, "backlog": self.queue.backlog, "final": final}

    def publish_status(self, *, final: bool = False) -> None:
        self._status_msg.data = json.dumps(self.status(final=final))
        self._status_pub.publish(self._status_msg)
        self._status_at = time.monotonic()

    def _watch(self) -> None:
        matched = self.matched()
        for topic, n in matched.items():
            if n != self._matched.get(topic):
                self.record_offers(topic)
        if matched != self._matched or time.monotonic() - self._status_at >= 0.5:
            self._matched = matched
            self.publish_status()

    def received(self) -> int:
        """Messages taken so far (written or queued)."""
        return sum(self.queue.writer.counts.values()) + self.queue.backlog

    def close(self) -> dict:
        for sub in self._subs.values():
            self.node.destroy_subscription(sub)
        self._subs.clear()
        doc = self.queue.close()
        for topic, offers in self.queue.writer.late_offers.items():
            self.node.get_logger().info(
                f"{topic}: {len(offers)} publisher(s) appeared after its first message; "
                "their QoS offers are not in the bag")
        try:
            self.publish_status(final=True)
            from rclpy.duration import Duration

            self._status_pub.wait_for_all_acked(Duration(seconds=0.5))
        except Exception:  # noqa: BLE001 - the context may be going away
            pass
        return doc


def _declare(node, name, default, description):
    from rcl_interfaces.msg import ParameterDescriptor

    return node.declare_parameter(
        name, default, ParameterDescriptor(description=description, read_only=True)).value


class _RecorderApp(NodeApp):
    """The recorder process for ``run_node``: drain after the stop, then finalise the bag."""

    def __init__(self, node, recorder: Recorder, drain_timeout: float):
        self.node, self.recorder, self.drain_timeout = node, recorder, drain_timeout

    def drain(self, spin) -> None:
        """Receive until no message came for ``_QUIET_S`` (at most ``drain_timeout``)."""
        recorder = self.recorder
        t_stop = time.monotonic()
        seen, quiet_since = recorder.received(), time.monotonic()
        while time.monotonic() - t_stop < self.drain_timeout:
            spin(0.05)
            now_seen = recorder.received()
            if now_seen != seen:
                seen, quiet_since = now_seen, time.monotonic()
            elif time.monotonic() - quiet_since >= _QUIET_S:
                break

    def finish(self) -> int:
        recorder = self.recorder
        try:
            doc = recorder.close()
        except (BagWriteError, OSError) as exc:
            self.node.get_logger().error(f"finalising the bag {recorder.bag_dir}: {exc}")
            return 1
        print(json.dumps({"recorder": {
            "bag": str(recorder.bag_dir), "message_count": doc["message_count"],
            "counts": {e["topic_metadata"]["name"]: e["message_count"]
                       for e in doc["topics_with_message_count"]}}}), flush=True)
        return 0


def main(argv=None) -> int:
    """Entry point (``recorder`` console script, ``python -m ftc_tools.recorder``)."""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(prog="recorder", description=__doc__.split("\n\n")[0])
    parser.add_argument("--bag", help="bag directory to create (overrides the 'bag' parameter)")

    def build(context, _stop):
        import rclpy
        from rclpy.utilities import remove_ros_args

        # after rclpy.init (run_node): it reports a bad --ros-args (a params file that is
        # not YAML) clearly
        opts = parser.parse_args(remove_ros_args(argv)[1:])
        node = rclpy.create_node(names.NODE_RECORDER, context=context)
        bag_param = _declare(node, "bag", "", "bag directory to create ('' = rosbag2_<time>)")
        bag = opts.bag or bag_param or default_bag_name()
        topics = _declare(node, "topics", list(names.RECORDED_TOPICS), "topics to record")
        compression = _declare(node, "compression", "zstd", "chunk compression: zstd, lz4, none")
        chunk_size = _declare(node, "chunk_size", DEFAULT_CHUNK_SIZE, "chunk size [bytes]")
        flush_interval = _declare(node, "flush_interval", DEFAULT_FLUSH_INTERVAL,
                                  "a chunk is written at least this often [s]")
        drain_timeout = _declare(node, "drain_timeout", 2.0,
                                 "after a stop signal, receive for at most this long [s]")
        try:
            recorder = Recorder(node, bag, topics=topics, compression=compression,
                                chunk_size=int(chunk_size), flush_interval=float(flush_interval),
                                custom_data={"ftc.recorder.topics": ",".join(topics)})
        except (BagWriteError, ValueError) as exc:
            node.get_logger().error(f"bad parameter: {exc}")
            node.destroy_node()
            return 2
        node.get_logger().info(f"recording {len(topics)} topics into {recorder.bag_dir}")
        return _RecorderApp(node, recorder, float(drain_timeout))

    return run_node(names.NODE_RECORDER, build, args=argv, slice_s=0.1)


if __name__ == "__main__":
    raise SystemExit(main())
