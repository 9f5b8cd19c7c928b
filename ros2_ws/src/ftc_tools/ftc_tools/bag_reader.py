"""Read rosbag2 MCAP bags: this project's and any other rosbag2 (Jazzy) MCAP bag.

:func:`open_bag` takes a bag directory (or one ``.mcap`` file) and reads its
files *sequentially*, record by record, so that it needs neither the summary
section nor ``metadata.yaml``:

- a file cut short (a recorder killed with SIGKILL, a full disk) is read up
  to its last complete record; the chunk being written is lost, nothing
  before it (``Bag.truncated`` says so);
- a bag without ``metadata.yaml`` gets one rebuilt from what the files hold
  (:func:`rebuild_metadata`, the equivalent of ``ros2 bag reindex``).

:meth:`Bag.read` gives per-topic data: receive (``log_time``) and publish
times in ns, and per type what the analysis needs as numpy arrays
(``sensor_msgs/JointState``, ``std_msgs/Float64MultiArray`` with its
labelled layout, ``rosgraph_msgs/Clock``, ``std_msgs/String``); every other
type is decoded generically from the schema stored in the bag (``mcap_ros2``).
:func:`trace_from_diagnostics` rebuilds the controller's *trace* (the
common currency of metrics and figures, ``docs/architecture.md``) from the
diagnostics topic's labels alone (``ftc_msgs_py.layouts.unpack_labelled``).
"""

from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import yaml

from ftc_msgs_py import cdr
from ftc_msgs_py.layouts import unpack_labelled

from .bag_writer import metadata_document, write_metadata_yaml

__all__ = ["BagReadError", "Bag", "TopicData", "open_bag", "rebuild_metadata",
           "trace_from_diagnostics", "diagnostics_resets", "parameter_changes", "stats_records"]

_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc


class BagReadError(RuntimeError):
    """A bag that cannot be read; the message names the file and the problem."""


@dataclass
class _Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


@dataclass
class TopicData:
    """Everything read of one topic. Arrays are in file (= receive) order.

    ``log_time``/``publish_time``: int64 ns. Per type, ``fields`` holds:
    JointState: ``stamp`` (s), ``names``, ``position``, ``velocity``,
    ``effort`` (``(N, n)``); Float64MultiArray: ``dims`` (label, size,
    stride) of the first message, ``data`` ``(N, m)``, ``layout_changes``;
    Clock: ``stamp``; String: ``text`` (list); others: ``messages``
    (decoded objects).
    """

    name: str
    type: str
    log_time: np.ndarray
    publish_time: np.ndarray
    fields: dict = field(default_factory=dict)

    @property
    def count(self) -> int:
        return int(self.log_time.size)


# --- sequential MCAP scanning ------------------------------------------------------------------

def _str(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n


def _map(buf, pos: int) -> tuple[dict, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = _str(buf, pos)
        v, pos = _str(buf, pos)
        out[k] = v
    return out, end


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BagReadError(f"unsupported chunk compression {kind!r}")


class _Scan:
    """Records of one MCAP file, read in order, tolerant of a cut-off end."""

    def __init__(self, path: Path):
        self.path = path
        self.schemas: dict[int, _Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.metadata: dict[str, dict] = {}
        self.truncated = False
        self.damage = ""
        self.ended = False
        self.profile = ""

    def _records(self, buf, pos: int, end: int, top: bool) -> Iterator[tuple]:
        """(channel id, log, pub, payload) of the messages from ``pos``; fills schemas/channels."""
        while pos + 9 <= end:
            op, length = _REC.unpack_from(buf, pos)
            body = pos + 9
            if body + length > end:
                if top:
                    self.truncated = True
                    return
                raise BagReadError(f"{self.path}: record at {pos} runs past its chunk")
            nxt = body + length
            if op == _OP_MESSAGE:
                cid, _seq, t_log, t_pub = _MSG.unpack_from(buf, body)
                yield cid, t_log, t_pub, bytes(buf[body + _MSG.size:nxt])
            elif op == _OP_CHUNK and top:
                try:
                    _s, _e, usize, _crc = _CHUNK_HEAD.unpack_from(buf, body)
                    kind, p = _str(buf, body + _CHUNK_HEAD.size)
                    (n,) = _U64.unpack_from(buf, p)
                    inner = _decompress(kind, bytes(buf[p + 8:p + 8 + n]), usize)
                except BagReadError:
                    raise
                except Exception as exc:  # a damaged last chunk: keep what came before
                    self.truncated = True
                    self.damage = f"chunk at byte {pos}: {exc}"
                    return
                yield from self._records(inner, 0, len(inner), False)
            elif op == _OP_SCHEMA:
                (sid,) = _U16.unpack_from(buf, body)
                name, p = _str(buf, body + 2)
                enc, p = _str(buf, p)
                (n,) = _U32.unpack_from(buf, p)
                self.schemas.setdefault(sid, _Schema(sid, name, enc, bytes(buf[p + 4:p + 4 + n])))
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", buf, body)
                topic, p = _str(buf, body + 4)
                enc, p = _str(buf, p)
                meta, p = _map(buf, p)
                self.channels.setdefault(cid, _Channel(cid, sid, topic, enc, meta))
            elif op == _OP_METADATA and top:
                name, p = _str(buf, body)
                meta, p = _map(buf, p)
                self.metadata[name] = meta
            elif op == _OP_HEADER and top:
                self.profile, _ = _str(buf, body)
            elif op in (_OP_DATA_END, _OP_FOOTER) and top:
                self.ended = True
                return
            pos = nxt

    def messages(self) -> Iterator[tuple]:
        with open(self.path, "rb") as f:
            size = f.seek(0, 2)
            if size < len(_MAGIC):
                self.truncated = True
                return
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                if buf[:8] != _MAGIC:
                    raise BagReadError(f"{self.path} is not an MCAP file (bad magic)")
                yield from self._records(buf, 8, size, True)
        if not self.ended:  # no DataEnd record: the file was cut short
            self.truncated = True


# --- decoding ---------------------------------------------------------------------------------

class _Accumulator:
    def __init__(self, name: str, type_name: str, schema: _Schema | None):
        self.name, self.type, self.schema = name, type_name, schema
        self.log: list[int] = []
        self.pub: list[int] = []
        self.items: list = []
        self.errors = 0

    def add(self, t_log: int, t_pub: int, payload: bytes) -> None:
        self.log.append(t_log)
        self.pub.append(t_pub)
        self.items.append(payload)

    def finish(self, decoders: dict) -> TopicData:
        log = np.asarray(self.log, dtype=np.int64)
        pub = np.asarray(self.pub, dtype=np.int64)
        fields: dict = {}
        kind = self.type.replace("/msg/", "/")
        if kind == "sensor_msgs/JointState":
            fields = _joint_states(self.items)
        elif kind == "std_msgs/Float64MultiArray":
            fields = _multiarrays(self.items)
        elif kind == "rosgraph_msgs/Clock":
            st = [cdr.decode_time_msg(b) for b in self.items]
            fields = {"stamp": np.array([s + n * 1e-9 for s, n in st], dtype=float)}
        elif kind == "std_msgs/String":
            fields = {"text": [cdr.decode_string(b) for b in self.items]}
        else:
            fields = {"messages": _decode_generic(self.schema, self.items, decoders)}
        return TopicData(self.name, self.type, log, pub, fields)


def _joint_states(items) -> dict:
    """Arrays of every JointState, in the joint order of the first one.

    A message that cannot be put in that order (other or missing names, a
    position/velocity count that is not its name count: what a faulty or
    hostile publisher sends, and what the controller drops) keeps its row,
    filled with NaN, so that every array stays aligned with ``log_time``;
    ``malformed`` counts them.
    """
    stamps, pos, vel, eff = [], [], [], []
    first_names: list[str] | None = None
    reordered = malformed = 0
    for b in items:
        sec, nsec, nm, p, v, e = cdr.decode_joint_state(b)
        if first_names is None:
            first_names = nm
        n = len(first_names)
        idx = None
        if nm == first_names:
            idx = list(range(n))
        else:
            try:
                idx = [nm.index(j) for j in first_names]
                reordered += 1
            except ValueError:
                idx = None
        if idx is None or p.size != len(nm) or v.size != len(nm):
            malformed += 1
            p = v = e = np.full(n, np.nan)
        else:
            p, v = p[idx], v[idx]
            e = e[idx] if e.size == len(nm) else np.full(n, np.nan)
        stamps.append(sec + nsec * 1e-9)
        pos.append(p)
        vel.append(v)
        eff.append(e)
    n = len(first_names or [])
    shape = (0, n)
    return {
        "stamp": np.asarray(stamps, dtype=float),
        "names": list(first_names or []),
        "position": np.vstack(pos) if pos else np.zeros(shape),
        "velocity": np.vstack(vel) if vel else np.zeros(shape),
        "effort": np.vstack(eff) if eff else np.zeros(shape),
        "reordered": reordered,
        "malformed": malformed,
    }


def _multiarrays(items) -> dict:
    dims0 = None
    rows, changes = [], 0
    width = None
    for b in items:
        dims, _off, data = cdr.decode_float64_multiarray(b)
        if dims0 is None:
            dims0, width = dims, data.size
        elif dims != dims0 or data.size != width:
            changes += 1
            continue
        rows.append(data)
    return {"dims": dims0 or [], "data": np.vstack(rows) if rows else np.zeros((0, width or 0)),
            "layout_changes": changes}


def _decode_generic(schema: _Schema | None, items, decoders: dict) -> list:
    if schema is None or schema.encoding != "ros2msg":
        return [None] * len(items)
    dec = decoders.get(schema.id)
    if dec is None:
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        dec = DecoderFactory().decoder_for("cdr", Schema(id=schema.id, name=schema.name,
                                                         encoding=schema.encoding, data=schema.data))
        decoders[schema.id] = dec
    out = []
    for b in items:
        try:
            out.append(dec(b))
        except Exception:  # noqa: BLE001 - a damaged message: count it, keep the rest
            out.append(None)
    return out


# --- the bag ----------------------------------------------------------------------------------

def _load_yaml(path: Path) -> dict:
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        return doc["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagReadError(f"cannot read {path}: {exc}") from None


def _parse_qos(text) -> list[dict]:
    if isinstance(text, list):
        return text
    if not text:
        return []
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


class Bag:
    """A rosbag2 MCAP bag opened for reading (see the module doc)."""

    def __init__(self, path):
        path = Path(path)
        if not path.exists():
            raise BagReadError(f"no bag at {path}")
        if path.is_file():
            self.dir = path.parent
            self.files = [path]
            meta_path = None
        else:
            self.dir = path
            meta_path = path / "metadata.yaml"
            self.files = []
        self.metadata: dict | None = None
        self.metadata_source = "none"
        if meta_path is not None and meta_path.is_file():
            self.metadata = _load_yaml(meta_path)
            if self.metadata.get("storage_identifier") != "mcap":
                raise BagReadError(f"{meta_path}: storage_identifier is "
                                   f"{self.metadata.get('storage_identifier')!r}, only mcap is read")
            self.files = [self.dir / Path(p).name for p in self.metadata.get("relative_file_paths", [])]
            self.metadata_source = "metadata.yaml"
        elif not self.files:
            self.files = sorted(self.dir.glob("*.mcap"))
        if not self.files:
            raise BagReadError(f"{path}: no .mcap file")
        missing = [str(f) for f in self.files if not f.is_file()]
        if missing:
            raise BagReadError(f"{path}: files listed in metadata.yaml are missing: {missing}")
        self._truncated = False
        self.damage: list[str] = []
        self._data: dict[str, TopicData] | None = None
        self._topics: dict[str, dict] = {}
        self._mcap_metadata: dict[str, dict] = {}

    # -- reading ---------------------------------------------------------------------------------
    def read(self) -> dict[str, TopicData]:
        """Every topic's data (read once, then cached)."""
        if self._data is not None:
            return self._data
        acc: dict[str, _Accumulator] = {}
        by_channel: dict[tuple[int, int], _Accumulator] = {}
        decoders: dict = {}
        for i, f in enumerate(self.files):
            scan = _Scan(f)
            for cid, t_log, t_pub, payload in scan.messages():
                a = by_channel.get((i, cid))
                if a is None:
                    ch = scan.channels.get(cid)
                    if ch is None:
                        raise BagReadError(f"{f}: message on channel {cid} before its channel record")
                    schema = scan.schemas.get(ch.schema_id)
                    type_name = schema.name if schema else ""
                    a = acc.get(ch.topic)
                    if a is None:
                        a = acc[ch.topic] = _Accumulator(ch.topic, type_name, schema)
                    by_channel[(i, cid)] = a
                a.add(t_log, t_pub, payload)
            for ch in scan.channels.values():
                schema = scan.schemas.get(ch.schema_id)
                self._topics.setdefault(ch.topic, {
                    "name": ch.topic, "type": schema.name if schema else "",
                    "serialization_format": ch.message_encoding,
                    "offered_qos_profiles": _parse_qos(ch.metadata.get("offered_qos_profiles")),
                    "type_description_hash": ch.metadata.get("topic_type_hash", ""),
                })
                if ch.topic not in acc:
                    acc[ch.topic] = _Accumulator(ch.topic, schema.name if schema else "", schema)
            self._mcap_metadata.update(scan.metadata)
            if scan.truncated:
                self._truncated = True
                self.damage.append(f"{f.name}: {scan.damage or 'ends before its summary'}")
        self._data = {name: a.finish(decoders) for name, a in acc.items()}
        return self._data

    @property
    def truncated(self) -> bool:
        """True when a file ends before its data section does (reads the bag)."""
        self.read()
        return self._truncated

    def topic(self, name: str) -> TopicData | None:
        return self.read().get(name)

    def counts(self) -> dict[str, int]:
        """Messages per topic actually in the files."""
        return {k: v.count for k, v in self.read().items()}

    def rebuilt_metadata(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping of what the files hold."""
        data = self.read()
        counts = self.counts()
        times = [d.log_time for d in data.values() if d.count]
        start = int(min(t.min() for t in times)) if times else 0
        end = int(max(t.max() for t in times)) if times else 0
        topics = [self._topics[name] for name in self._topics]
        if len(self.files) != 1:
            raise BagReadError(f"{self.dir}: rebuilding metadata of {len(self.files)} files is not supported")
        distro = self._mcap_metadata.get("rosbag2", {}).get("ROS_DISTRO", "jazzy")
        return metadata_document(file_name=self.files[0].name, topics=topics, counts=counts,
                                 start_ns=start, end_ns=end, ros_distro=distro)

    @property
    def duration_s(self) -> float:
        times = [d.log_time for d in self.read().values() if d.count]
        if not times:
            return 0.0
        return (max(int(t.max()) for t in times) - min(int(t.min()) for t in times)) * 1e-9


def open_bag(path) -> Bag:
    """Open a bag directory or ``.mcap`` file (see :class:`Bag`)."""
    return Bag(path)


def rebuild_metadata(bag_dir, *, force: bool = False) -> Path | None:
    """Write ``metadata.yaml`` for a bag that lacks one (or always, with ``force``).

    Returns its path, or ``None`` when the bag already had one and ``force``
    is false. The counts are those of the messages actually in the file.
    """
    bag_dir = Path(bag_dir)
    if (bag_dir / "metadata.yaml").is_file() and not force:
        return None
    files = sorted(bag_dir.glob("*.mcap"))
    if len(files) != 1:
        raise BagReadError(f"{bag_dir}: rebuilding metadata needs exactly one .mcap file "
                           f"(found {len(files)})")
    return write_metadata_yaml(bag_dir, Bag(files[0]).rebuilt_metadata())


def _diag_times(data: TopicData) -> np.ndarray | None:
    dims = data.fields.get("dims") or []
    values = data.fields.get("data")
    for label, size, stride in dims:
        if label == "t" and size == 1 and values is not None:
            return values[:, stride]
    return None


def diagnostics_resets(data: TopicData) -> int:
    """How often the diagnostics' sim time ``t`` went back (a ``~/reset`` of the simulator)."""
    t = _diag_times(data)
    return 0 if t is None or t.size < 2 else int(np.sum(np.diff(t) < 0))


def trace_from_diagnostics(data: TopicData) -> dict[str, np.ndarray]:
    """The controller's trace from its diagnostics topic, by the layout's labels.

    Blocks of length 1 (``t``, ``w_norm``, ``compute_us``, ``flags``) become
    ``(T,)`` arrays, per-joint blocks ``(T, n)``. One publisher's messages
    arrive in order, so a step back in ``t`` is a reset of the run: only the
    run after the last reset is kept, duplicates of a step keep the first.
    Nothing but the labels in the messages is used, so a bag from a
    controller with other fields reads too.
    """
    dims = data.fields.get("dims") or []
    values = data.fields.get("data")
    if values is None or not dims:
        return {}

    class _D:
        __slots__ = ("label", "size", "stride")

        def __init__(self, label, size, stride):
            self.label, self.size, self.stride = label, size, stride

    t = _diag_times(data)
    if t is not None and t.size:
        back = np.flatnonzero(np.diff(t) < 0)
        start = int(back[-1]) + 1 if back.size else 0
        tt = t[start:]
        keep = np.ones(tt.size, dtype=bool)
        keep[1:] = np.diff(tt) > 0
        values = values[start:][keep]
    fields = unpack_labelled([_D(*d) for d in dims], values)
    return {k: (v[:, 0] if v.shape[-1] == 1 else v) for k, v in fields.items()}


_PARAM_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                 5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
                 8: "double_array_value", 9: "string_array_value"}


def _param_value(value):
    f = _PARAM_FIELDS.get(int(getattr(value, "type", 0)))
    if f is None:
        return None
    v = getattr(value, f)
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        return list(v.tolist() if hasattr(v, "tolist") else v)
    return v


def parameter_changes(data: TopicData | None) -> list[dict]:
    """``/parameter_events`` as a list of changes in receive order.

    Each: ``{"log_time": ns, "stamp": s, "node": "/ftc_controller",
    "kind": "new"|"changed"|"deleted", "name": "k2", "value": 7.0}``.
    """
    out: list[dict] = []
    if data is None:
        return out
    for t_log, msg in zip(data.log_time.tolist(), data.fields.get("messages", [])):
        if msg is None:
            continue
        stamp = msg.stamp.sec + msg.stamp.nanosec * 1e-9
        for kind, plist in (("new", msg.new_parameters), ("changed", msg.changed_parameters),
                            ("deleted", msg.deleted_parameters)):
            for p in plist:
                out.append({"log_time": int(t_log), "stamp": stamp, "node": msg.node, "kind": kind,
                            "name": p.name, "value": _param_value(p.value)})
    return out


def stats_records(data: TopicData | None) -> list[dict]:
    """The JSON objects of a stats topic (``/arm_sim/stats``, ``/ftc_controller/stats``)."""
    import json

    out = []
    if data is None:
        return out
    for t_log, text in zip(data.log_time.tolist(), data.fields.get("text", [])):
        try:
            obj = json.loads(text)
        except ValueError:
            continue
        if isinstance(obj, dict):
            obj = dict(obj)
            obj["_log_time"] = int(t_log)
            out.append(obj)
    return out

