"""Write rosbag2 bags (metadata version 9, MCAP storage) from serialized messages.

A bag is a directory holding ``metadata.yaml`` and one ``<bag>_0.mcap``, laid
out as rosbag2 Jazzy's MCAP storage plugin writes them:

- MCAP profile ``ros2``; one schema per type, encoding ``ros2msg``, the
  complete definition text (:mod:`ftc_tools.msgdefs`); one channel per
  topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
  (the QoS list as a YAML string, rosbag2's ``serialize_rclcpp_qos_vector``)
  and ``topic_type_hash`` (``RIHS01_...``);
- messages carry ``log_time`` = receive time (wall clock, ns since the
  epoch) and ``publish_time`` (the sender's time when known, else the
  receive time);
- a ``rosbag2`` metadata record with ``serialized_metadata`` (the bag
  metadata as YAML) and ``ROS_DISTRO``, written at close;
- chunked (zstd by default), a chunk closed every ``chunk_size`` bytes and at
  least every ``flush_interval`` seconds and handed to the OS at once, so a
  killed writer leaves a file readable up to its last chunk
  (:mod:`ftc_tools.bag_reader` reads such a file and rebuilds the metadata).

``metadata.yaml`` follows rosbag2_storage's ``yaml.hpp`` for version 9: the
keys ``version``, ``storage_identifier``, ``duration: {nanoseconds}``,
``starting_time: {nanoseconds_since_epoch}``, ``message_count``,
``topics_with_message_count`` (``topic_metadata`` {``name``, ``type``,
``serialization_format``, ``offered_qos_profiles``, ``type_description_hash``}
and ``message_count``), ``compression_format``, ``compression_mode``,
``relative_file_paths``, ``files``, ``custom_data``, ``ros_distro``. In
version 9 ``offered_qos_profiles`` is a YAML *sequence* of QoS mappings in
``metadata.yaml`` (``convert<std::vector<rclcpp::QoS>>::encode``) and a YAML
*string* of that sequence in the MCAP channel metadata. As rosbag2 Jazzy
(``rosbag2_storage/qos.cpp``): one mapping per publisher, enums as the rmw
names (``keep_last``, ``reliable``, ``volatile``, ``automatic``, ``unknown``),
durations as the ``rmw_time_t`` ``{sec, nsec}``, the infinite duration as
``RMW_DURATION_INFINITE`` ``{sec: 9223372036, nsec: 854775807}``
(:data:`INFINITE_DURATION`; Foxy's ``{2147483647, 4294967295}`` is read, never
written). :func:`qos_profile_dict` turns a publisher's profile from the graph
(``node.get_publishers_info_by_topic``) into that mapping.

A topic's MCAP channel is written at its first message (or at :meth:`BagWriter.close`),
so that it carries every offer known by then (:meth:`BagWriter.add_offer`), and
``metadata.yaml`` lists the same offers (rosbags reads a topic's messages only
when the two agree). A publisher that appears after the first message is kept
in :attr:`BagWriter.late_offers`, not in the bag (rosbag2 too records the
offers of the publishers it found when it subscribed).

:class:`QueuedBagWriter` moves the writing onto a thread of its own, so that
subscription callbacks only append ``(topic, bytes, time)`` to a queue.
"""

from __future__ import annotations

import collections
import os
import threading
import time
from importlib import metadata as _pkg_metadata
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from . import msgdefs

__all__ = ["BagWriter", "QueuedBagWriter", "BagWriteError", "qos_yaml", "qos_profile_dict",
           "INFINITE_DURATION", "metadata_document",
           "write_metadata_yaml", "mcap_file_name", "METADATA_VERSION", "ROS_DISTRO"]

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
#: rosbag2's MCAP writer default chunk size (mcap C++ ``McapWriterOptions::chunkSize``).
DEFAULT_CHUNK_SIZE = 768 * 1024
DEFAULT_FLUSH_INTERVAL = 1.0

_QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
             "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")


#: rmw's ``RMW_DURATION_INFINITE`` as rosbag2 Jazzy writes it (``{sec, nsec}`` of ``rmw_time_t``).
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}


class BagWriteError(RuntimeError):
    """A bag that cannot be written as asked; the message says why."""


def _library() -> str:
    try:
        mcap_version = _pkg_metadata.version("mcap")
    except _pkg_metadata.PackageNotFoundError:  # pragma: no cover - mcap is pinned
        mcap_version = "?"
    return f"ftc_tools bag_writer; mcap python {mcap_version}"


def mcap_file_name(bag_dir: Path) -> str:
    """rosbag2's name of the first storage file of a bag: ``<dir name>_0.mcap``."""
    return f"{Path(bag_dir).name}_0.mcap"


def _check_qos(profiles) -> list[dict]:
    out = []
    for i, p in enumerate(profiles or []):
        missing = [k for k in _QOS_KEYS if k not in p]
        if missing:
            raise BagWriteError(f"offered_qos_profiles[{i}] lacks {missing}")
        out.append({k: p[k] for k in _QOS_KEYS})
    return out


def _duration_dict(d) -> dict:
    ns = int(d.nanoseconds)
    if ns >= 9223372036854775807:
        return dict(INFINITE_DURATION)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile_dict(profile) -> dict:
    """An rclpy ``QoSProfile`` (a publisher's offer from the graph) as rosbag2 Jazzy writes it.

    Fast DDS does not announce a writer's history in discovery: the graph
    reports ``history: unknown, depth: 0`` for another process's publisher,
    and so does rosbag2's bag.
    """
    def name(policy) -> str:
        return policy.name.lower()

    return {"history": name(profile.history), "depth": int(profile.depth),
            "reliability": name(profile.reliability), "durability": name(profile.durability),
            "deadline": _duration_dict(profile.deadline), "lifespan": _duration_dict(profile.lifespan),
            "liveliness": name(profile.liveliness),
            "liveliness_lease_duration": _duration_dict(profile.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions)}


def qos_yaml(profiles) -> str:
    """The QoS list as the YAML string rosbag2 puts into MCAP channel metadata."""
    profiles = _check_qos(profiles)
    if not profiles:
        return ""
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False).rstrip("\n")


def metadata_document(*, file_name: str, topics: list[dict], counts: dict[str, int],
                      start_ns: int, end_ns: int, custom_data: dict | None = None,
                      ros_distro: str = ROS_DISTRO) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (without the top-level key).

    ``topics``: dicts with ``name``, ``type``, ``offered_qos_profiles`` (list of
    QoS dicts), ``type_description_hash``; ``counts``: topic -> messages.
    """
    total = int(sum(counts.get(t["name"], 0) for t in topics))
    start = int(start_ns) if total else 0
    duration = max(0, int(end_ns) - int(start_ns)) if total else 0
    custom = None
    if custom_data:
        bad = {k: v for k, v in custom_data.items() if not isinstance(k, str) or not isinstance(v, str)}
        if bad:
            raise BagWriteError(f"custom_data keys and values must be strings (got {bad!r})")
        custom = dict(custom_data)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": t.get("serialization_format", "cdr"),
                    "offered_qos_profiles": _check_qos(t.get("offered_qos_profiles")),
                    "type_description_hash": t["type_description_hash"],
                },
                "message_count": int(counts.get(t["name"], 0)),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{
            "path": file_name,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": duration},
            "message_count": total,
        }],
        "custom_data": custom,
        "ros_distro": ros_distro,
    }


def _dump(doc) -> str:
    return yaml.safe_dump(doc, default_flow_style=False, sort_keys=False, width=1 << 16)


def write_metadata_yaml(bag_dir, document: dict) -> Path:
    """Write ``metadata.yaml`` of ``bag_dir`` atomically (temp file, then rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_name("metadata.yaml.tmp")
    tmp.write_text(_dump({"rosbag2_bagfile_information": document}), encoding="utf-8")
    os.replace(tmp, path)
    return path


class BagWriter:
    """A rosbag2 bag being written (see the module doc). Not thread safe.

    >>> w = BagWriter("/tmp/x")                                         # doctest: +SKIP
    >>> w.add_topic("/chatter", "std_msgs/msg/String", qos)             # doctest: +SKIP
    >>> w.write("/chatter", cdr_bytes, time.time_ns()); w.close()       # doctest: +SKIP
    """

    def __init__(self, bag_dir, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", flush_interval: float = DEFAULT_FLUSH_INTERVAL,
                 custom_data: dict | None = None, ros_distro: str = ROS_DISTRO):
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise BagWriteError(f"bag directory {self.bag_dir} exists and is not empty")
        if compression not in ("zstd", "lz4", "none"):
            raise BagWriteError(f"compression must be zstd, lz4 or none (got {compression!r})")
        if chunk_size < 1024:
            raise BagWriteError(f"chunk_size must be at least 1024 bytes (got {chunk_size})")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.file_name = mcap_file_name(self.bag_dir)
        self.path = self.bag_dir / self.file_name
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro
        self._chunk_size = int(chunk_size)
        self._flush_interval = float(flush_interval)
        self._stream = open(self.path, "wb")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[compression]
        # The chunk is closed here (size or age), never by the mcap writer itself.
        self._mcap = Writer(self._stream, chunk_size=1 << 62, compression=comp)
        self._mcap.start(profile="ros2", library=_library())
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: list[dict] = []
        self._topic_index: dict[str, int] = {}
        #: topic -> offers of publishers that appeared after the topic's channel was written
        self.late_offers: dict[str, list[dict]] = {}
        self._sequence: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._pending_bytes = 0
        self._last_flush = time.monotonic()
        self.closed = False

    # -- topics -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles=None, *,
                  type_description_hash: str | None = None,
                  message_definition: str | None = None) -> None:
        """Register a topic (its schema at once, its channel at the first message) before its first message."""
        if self.closed:
            raise BagWriteError("bag is closed")
        if name in self._channels:
            raise BagWriteError(f"topic {name!r} added twice")
        qos = _check_qos(offered_qos_profiles)
        if type_description_hash is None:
            type_description_hash = msgdefs.type_hash(type_name)
        if type_name not in self._schemas:
            text = message_definition if message_definition is not None else \
                msgdefs.message_definition(type_name)
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding="ros2msg", data=text.encode("utf-8"))
        self._channels[name] = None
        self._topics.append({"name": name, "type": type_name, "serialization_format": "cdr",
                             "offered_qos_profiles": qos,
                             "type_description_hash": type_description_hash})
        self._topic_index[name] = len(self._topics) - 1
        self.counts[name] = 0
        self._sequence[name] = 0

    def add_offer(self, name: str, profile: dict) -> bool:
        """One more publisher's offer (a rosbag2 QoS mapping) for the registered topic ``name``.

        Taken (``True``) until the topic's channel is written (its first
        message); after that the offer goes to :attr:`late_offers` only
        (``False``): ``metadata.yaml`` must list the channel's offers, readers
        such as rosbags match the two.
        """
        if name not in self._channels:
            raise BagWriteError(f"offer for unknown topic {name!r} (add_topic first)")
        checked = _check_qos([profile])
        if self._channels[name] is not None:
            self.late_offers.setdefault(name, []).extend(checked)
            return False
        self._topics[self._topic_index[name]]["offered_qos_profiles"].extend(checked)
        return True

    def _channel(self, name: str) -> int:
        t = self._topics[self._topic_index[name]]
        self._channels[name] = self._mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[t["type"]],
            metadata={"offered_qos_profiles": qos_yaml(t["offered_qos_profiles"]),
                      "topic_type_hash": t["type_description_hash"]})
        return self._channels[name]

    @property
    def topics(self) -> list[dict]:
        return [dict(t) for t in self._topics]

    # -- messages -----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of ``topic``."""
        if topic not in self._channels:
            raise BagWriteError(f"message on unknown topic {topic!r} (add_topic first)")
        channel = self._channels[topic]
        if channel is None:
            channel = self._channel(topic)
        log_time_ns = int(log_time_ns)
        self._sequence[topic] += 1
        self._mcap.add_message(channel_id=channel, log_time=log_time_ns, data=bytes(data),
                               publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                               sequence=self._sequence[topic] & 0xFFFFFFFF)
        self.counts[topic] += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        self._end_ns = max(self._end_ns, log_time_ns)
        self._pending_bytes += len(data) + 40
        if self._pending_bytes >= self._chunk_size:
            self.flush()

    def maybe_flush(self) -> None:
        """Close the open chunk if it is older than ``flush_interval``."""
        if self._pending_bytes and time.monotonic() - self._last_flush >= self._flush_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        self._mcap.flush()
        self._pending_bytes = 0
        self._last_flush = time.monotonic()

    # -- end ----------------------------------------------------------------------------------
    def metadata(self) -> dict:
        """The bag metadata as it stands (what :meth:`close` writes)."""
        return metadata_document(file_name=self.file_name, topics=self._topics, counts=self.counts,
                                 start_ns=self._start_ns or 0, end_ns=self._end_ns,
                                 custom_data=self.custom_data, ros_distro=self.ros_distro)

    def close(self) -> dict:
        """Finish the MCAP file (metadata record, summary) and write ``metadata.yaml``."""
        if self.closed:
            return self.metadata()
        for name, channel in self._channels.items():
            if channel is None:
                self._channel(name)
        doc = self.metadata()
        self._mcap.flush()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": _dump(doc),
                                            "ROS_DISTRO": self.ros_distro})
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        write_metadata_yaml(self.bag_dir, doc)
        self.closed = True
        return doc


class QueuedBagWriter:
    """A :class:`BagWriter` fed through a queue and written by a thread of its own.

    :meth:`put` only appends to a ``collections.deque`` (atomic under the GIL,
    well under a microsecond), so it is safe and cheap to call from
    subscription callbacks at kilohertz rates. The thread drains the queue
    every ``poll`` seconds, writes, and closes chunks by size and age.
    """

    def __init__(self, writer: BagWriter, *, poll: float = 0.005):
        self.writer = writer
        self._queue: collections.deque = collections.deque()
        self._poll = float(poll)
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    def put(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        self._queue.append((topic, data, log_time_ns, publish_time_ns))

    def put_offer(self, topic: str, profile: dict) -> None:
        """Queue :meth:`BagWriter.add_offer` (in order with the messages put before and after)."""
        self._queue.append((topic, None, profile, None))

    @property
    def backlog(self) -> int:
        """Messages queued and not yet written."""
        return len(self._queue)

    def _drain(self) -> None:
        q, w = self._queue, self.writer
        while q:
            topic, data, t_log, t_pub = q.popleft()
            if data is None:
                w.add_offer(topic, t_log)
            else:
                w.write(topic, data, t_log, t_pub)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._drain()
                self.writer.maybe_flush()
                self._stop.wait(self._poll)
            self._drain()
        except BaseException as exc:  # noqa: BLE001 - reported by close()
            self.error = exc

    def close(self) -> dict:
        """Write what is queued, finish the bag, and return its metadata."""
        self._stop.set()
        self._thread.join()
        if self.error is None:
            self._drain()  # anything put after the thread's last pass
        doc = self.writer.close()
        if self.error is not None:
            raise BagWriteError(f"bag writer thread failed: {self.error!r}") from self.error
        return doc
