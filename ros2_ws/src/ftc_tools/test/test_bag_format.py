"""Bags written by ftc_tools.bag_writer open in independent readers, exactly as rosbag2's do."""

import shutil

import numpy as np
import pytest
import yaml

from _bagdata import serialized_messages, write_bag
from _rosbag2_schema import check_metadata, check_qos
from ftc_msgs_py import names, qos
from ftc_msgs_py.layouts import DIAGNOSTICS
from ftc_tools import bag_reader, msgdefs
from ftc_tools.bag_writer import BagWriteError, BagWriter, QueuedBagWriter, qos_yaml


def _rosbags_deserialize(typestore, raw, msgtype):
    """rosbags' own deserialisation of one message.

    rmw_fastrtps (Fast CDR 2) sizes a buffer with alignment for empty 8-byte
    sequences that it never serialises, so e.g. every ParameterEvent carries
    4 trailing bytes per empty int64[]/float64[] field; rosbags'
    ``deserialize_cdr`` rejects more than 3 trailing bytes. For those the
    same rosbags deserialiser is called without that final length check,
    and the message must still have been read from the start of the data.
    """
    from rosbags.serde import SerdeError

    try:
        return typestore.deserialize_cdr(raw, msgtype)
    except SerdeError as exc:
        if "size mismatch" not in str(exc):
            raise
        msgdef = typestore.get_msgdef(msgtype)
        msg, pos = msgdef.deserialize_cdr_le(raw[4:], 0, msgdef.cls, typestore)
        assert len(raw) - 4 - pos <= 16, (msgtype, pos, len(raw))
        return msg


def test_every_message_deserialises_in_rosbags_from_the_bags_own_definitions(tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    msgs = serialized_messages(1200)
    write_bag(tmp_path / "bag", msgs, chunk_size=16 * 1024).close()
    store = get_typestore(Stores.EMPTY)  # nothing known but what the bag carries
    decoded = {t: [] for t in names.RECORDED_TOPICS}
    with Reader(tmp_path / "bag") as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        assert {c.topic: c.msgtype for c in reader.connections} == names.TOPIC_TYPES
        for conn, _t, raw in reader.messages():
            decoded[conn.topic].append(_rosbags_deserialize(store, raw, conn.msgtype))
        for conn in reader.connections:
            assert conn.digest == msgdefs.type_hash(conn.msgtype)
            assert conn.ext.offered_qos_profiles[0].depth == qos.bag_qos_dicts(conn.topic)[0]["depth"]
    expected = {t: [m for m in msgs if m[0] == t] for t in names.RECORDED_TOPICS}
    assert {t: len(v) for t, v in decoded.items()} == {t: len(v) for t, v in expected.items()}
    for got, (_, _, _, (_, t, q, dq, tau)) in zip(decoded[names.TOPIC_JOINT_STATES],
                                                  expected[names.TOPIC_JOINT_STATES]):
        assert got.header.stamp.sec + got.header.stamp.nanosec * 1e-9 == pytest.approx(t, abs=1e-9)
        np.testing.assert_array_equal(got.position, q)
        np.testing.assert_array_equal(got.velocity, dq)
        np.testing.assert_array_equal(got.effort, tau)
    last = decoded[names.TOPIC_DIAGNOSTICS][-1]
    assert [d.label for d in last.layout.dim] == [b for b, _ in DIAGNOSTICS.blocks]
    assert decoded[names.TOPIC_PARAMETER_EVENTS][-1].changed_parameters[0].value.double_value == 500.0


def test_metadata_yaml_has_every_key_rosbag2_requires_in_its_v9_form(tmp_path):
    msgs = serialized_messages(300)
    doc = write_bag(tmp_path / "run", msgs, custom_data={"ftc.scenario": "paper"}).close()
    text = (tmp_path / "run" / "metadata.yaml").read_text()
    m = check_metadata(yaml.safe_load(text))
    assert m == doc
    assert m["relative_file_paths"] == ["run_0.mcap"] and (tmp_path / "run" / "run_0.mcap").is_file()
    assert m["ros_distro"] == "jazzy"
    assert m["custom_data"] == {"ftc.scenario": "paper"}
    logs = [log for _, _, log, _ in msgs]
    assert m["starting_time"]["nanoseconds_since_epoch"] == min(logs)
    assert m["duration"]["nanoseconds"] == max(logs) - min(logs)
    counts = {e["topic_metadata"]["name"]: e["message_count"] for e in m["topics_with_message_count"]}
    assert counts == {t: sum(1 for x in msgs if x[0] == t) for t in names.RECORDED_TOPICS}


def test_mcap_file_is_the_ros2_profile_with_qos_string_and_type_hash_per_channel(tmp_path):
    from mcap.reader import make_reader

    write_bag(tmp_path / "bag", serialized_messages(50)).close()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    assert header.profile == "ros2"
    assert summary.statistics.message_count == meta["message_count"]
    by_topic = {e["topic_metadata"]["name"]: e["topic_metadata"] for e in meta["topics_with_message_count"]}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr"
        assert schema.encoding == "ros2msg" and schema.name == names.TOPIC_TYPES[ch.topic]
        assert schema.data.decode() == msgdefs.message_definition(schema.name)
        assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert isinstance(ch.metadata["offered_qos_profiles"], str)
        profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert profiles == by_topic[ch.topic]["offered_qos_profiles"]
        for p in profiles:
            check_qos(p, ch.topic)
        assert ch.metadata["topic_type_hash"] == by_topic[ch.topic]["type_description_hash"]
    [record] = [r for r in records if r.name == "rosbag2"]
    assert record.metadata["ROS_DISTRO"] == "jazzy"
    assert yaml.safe_load(record.metadata["serialized_metadata"]) == meta


def test_type_hashes_equal_rclpy_and_rosbags_computations():
    # three independent sources: the installed .json, rosbags' RIHS01 implementation,
    # and the hash rclpy reports for String (seen in a live publisher's endpoint info)
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for t in set(names.TOPIC_TYPES.values()):
        assert msgdefs.type_hash(t) == store.hash_rihs01(t), t
    assert msgdefs.type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_message_definition_lists_dependencies_after_rosbag2_delimiters():
    text = msgdefs.message_definition("sensor_msgs/msg/JointState")
    parts = text.split("\n" + "=" * 80 + "\n")
    assert parts[0] == (msgdefs.share_dir("sensor_msgs") / "msg" / "JointState.msg").read_text()
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    event = msgdefs.message_definition("rcl_interfaces/msg/ParameterEvent")
    assert [l for l in event.splitlines() if l.startswith("MSG: ")] == [
        "MSG: builtin_interfaces/Time", "MSG: rcl_interfaces/Parameter", "MSG: rcl_interfaces/ParameterValue"]
    with pytest.raises(msgdefs.MessageTypeError, match="nosuch_msgs"):
        msgdefs.message_definition("nosuch_msgs/msg/Thing")


def test_truncated_file_reads_up_to_its_last_complete_chunk_and_metadata_is_rebuilt(tmp_path):
    msgs = serialized_messages(2000)
    w = write_bag(tmp_path / "full", msgs, chunk_size=32 * 1024)
    w.close()
    data = (tmp_path / "full" / "full_0.mcap").read_bytes()
    complete = bag_reader.open_bag(tmp_path / "full").counts()
    for cut in (len(data) // 3, len(data) // 2 + 17, len(data) - 100):
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / f"cut{cut}_0.mcap").write_bytes(data[:cut])  # no metadata.yaml, no summary
        b = bag_reader.open_bag(bag)
        counts = b.counts()
        assert b.truncated == (cut != len(data) - 100)  # the last cut falls in the summary
        n = sum(counts.values())
        assert 0 < n <= len(msgs)
        # every message read is the one written at that position, in order
        js = b.topic(names.TOPIC_JOINT_STATES)
        expect = [m for m in msgs if m[0] == names.TOPIC_JOINT_STATES][:js.count]
        np.testing.assert_array_equal(js.log_time, [m[2] for m in expect])
        np.testing.assert_allclose(js.fields["position"], [m[3][2] for m in expect])
        path = bag_reader.rebuild_metadata(bag)
        m = check_metadata(yaml.safe_load(path.read_text()))
        assert {e["topic_metadata"]["name"]: e["message_count"]
                for e in m["topics_with_message_count"]} == counts
        assert m["relative_file_paths"] == [f"cut{cut}_0.mcap"]
    # a cut in the summary section loses nothing
    assert sum(counts.values()) == sum(complete.values())


def test_cdr_readers_agree_with_mcap_ros2_on_rclpy_bytes():
    from mcap_ros2._dynamic import generate_dynamic
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from ftc_msgs_py import cdr

    dec_js = generate_dynamic("sensor_msgs/msg/JointState",
                              msgdefs.message_definition("sensor_msgs/msg/JointState"))["sensor_msgs/msg/JointState"]
    rng = np.random.default_rng(1)
    for names_, n_pos, n_eff, frame in ((["a"], 1, 0, ""), ([], 0, 0, "base"),
                                        (["j1", "joint_two", "x"], 3, 3, "w"), (["q"], 1, 1, "abc")):
        m = JointState(name=names_, position=rng.normal(size=n_pos).tolist(),
                       velocity=rng.normal(size=n_pos).tolist(), effort=rng.normal(size=n_eff).tolist())
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = 12, 345_678_901
        raw = serialize_message(m)
        sec, nsec, nm, p, v, e = cdr.decode_joint_state(raw)
        ref = dec_js(raw)
        assert (sec, nsec, nm) == (ref.header.stamp.sec, ref.header.stamp.nanosec, list(ref.name))
        np.testing.assert_array_equal(p, ref.position)
        np.testing.assert_array_equal(v, ref.velocity)
        np.testing.assert_array_equal(e, ref.effort)
    for labels, size in ((["a", "bb", "ccc"], 7), ([], 0), (["only"], 1)):
        dims = [MultiArrayDimension(label=lab, size=i + 1, stride=2 * i) for i, lab in enumerate(labels)]
        m = Float64MultiArray(data=rng.normal(size=size).tolist())
        m.layout.dim, m.layout.data_offset = dims, 3
        got_dims, off, data = cdr.decode_float64_multiarray(serialize_message(m))
        assert got_dims == [(d.label, d.size, d.stride) for d in dims] and off == 3
        np.testing.assert_array_equal(data, m.data)
    with pytest.raises(cdr.CdrError):
        cdr.decode_joint_state(serialize_message(m)[:9])


def test_trace_is_rebuilt_from_the_labels_and_keeps_the_run_after_the_last_reset(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    # a controller that writes its blocks in another order must read the same
    order = [("q", 2), ("t", 1), ("tau", 2)]
    dims, at = [], 0
    for label, size in order:
        dims.append(MultiArrayDimension(label=label, size=size, stride=at))
        at += size
    w = BagWriter(tmp_path / "b")
    w.add_topic(names.TOPIC_DIAGNOSTICS, names.TOPIC_TYPES[names.TOPIC_DIAGNOSTICS])
    for k in (5, 6, 0, 1, 1, 2):  # a reset after step 6, then a duplicated step
        m = Float64MultiArray(data=[10.0 * k, 10.0 * k + 1, 0.001 * k, -k, -2.0 * k])
        m.layout.dim = dims
        w.write(names.TOPIC_DIAGNOSTICS, serialize_message(m), 1000 + k)
    w.close()
    data = bag_reader.open_bag(tmp_path / "b").topic(names.TOPIC_DIAGNOSTICS)
    trace = bag_reader.trace_from_diagnostics(data)
    assert bag_reader.diagnostics_resets(data) == 1
    np.testing.assert_allclose(trace["t"], [0.0, 0.001, 0.002])
    np.testing.assert_allclose(trace["q"], [[0, 1], [10, 11], [20, 21]])
    np.testing.assert_allclose(trace["tau"], [[0, 0], [-1, -2], [-2, -4]])


def test_queued_writer_writes_everything_put_from_many_threads(tmp_path):
    import threading
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    w = BagWriter(tmp_path / "q", chunk_size=4096, flush_interval=0.01)
    topics = [f"/t{i}" for i in range(4)]
    for t in topics:
        w.add_topic(t, "std_msgs/msg/String", qos.bag_qos_dicts(t))
    qw = QueuedBagWriter(w, poll=0.001)

    def produce(topic):
        for k in range(2500):
            qw.put(topic, serialize_message(String(data=f"{topic}:{k}")), 10**18 + k)

    threads = [threading.Thread(target=produce, args=(t,)) for t in topics]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    doc = qw.close()
    assert doc["message_count"] == 10000
    b = bag_reader.open_bag(tmp_path / "q")
    for t in topics:
        assert b.topic(t).fields["text"] == [f"{t}:{k}" for k in range(2500)]


def test_writer_refuses_what_rosbag2_could_not_read(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    with pytest.raises(BagWriteError, match="not empty"):
        BagWriter(tmp_path / "used")
    w = BagWriter(tmp_path / "ok")
    with pytest.raises(BagWriteError, match="unknown topic '/nope'"):
        w.write("/nope", b"\0\1\0\0", 1)
    with pytest.raises(BagWriteError, match=r"offered_qos_profiles\[0\] lacks"):
        w.add_topic("/x", "std_msgs/msg/String", [{"history": "keep_last"}])
    w.add_topic("/x", "std_msgs/msg/String")
    with pytest.raises(BagWriteError, match="added twice"):
        w.add_topic("/x", "std_msgs/msg/String")
    with pytest.raises(BagWriteError, match="custom_data"):
        BagWriter(tmp_path / "c", custom_data={"n": 1}).close()
    assert qos_yaml([]) == ""
    w.close()
    shutil.rmtree(tmp_path / "ok")


def test_reader_reads_a_bag_written_by_another_rosbag2_writer(tmp_path):
    # rosbags' own rosbag2 writer (v9, mcap), definitions from its Jazzy type store
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    msgs = serialized_messages(300)
    with Writer(tmp_path / "other", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, names.TOPIC_TYPES[t], typestore=store) for t in names.RECORDED_TOPICS}
        for topic, data, log, _ in msgs:
            w.write(conns[topic], log, data)
    b = bag_reader.open_bag(tmp_path / "other")
    assert b.metadata_source == "metadata.yaml" and not b.truncated
    assert b.counts() == {t: sum(1 for m in msgs if m[0] == t) for t in names.RECORDED_TOPICS}
    js = b.topic(names.TOPIC_JOINT_STATES)
    np.testing.assert_array_equal(js.fields["position"], [m[3][2] for m in msgs if m[0] == names.TOPIC_JOINT_STATES])
    events = bag_reader.parameter_changes(b.topic(names.TOPIC_PARAMETER_EVENTS))
    assert [(e["name"], e["value"]) for e in events] == [("k2", 0.0)]  # one event per 500 steps
    assert len(bag_reader.trace_from_diagnostics(b.topic(names.TOPIC_DIAGNOSTICS))["t"]) == 300


def test_reader_reads_an_unchunked_mcap_file(tmp_path):
    from mcap.writer import Writer

    msgs = [m for m in serialized_messages(50) if m[0] == names.TOPIC_JOINT_STATES]
    path = tmp_path / "plain.mcap"
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                                msgdefs.message_definition("sensor_msgs/msg/JointState").encode())
        cid = w.register_channel(names.TOPIC_JOINT_STATES, "cdr", sid)
        for _, data, log, _ in msgs:
            w.add_message(cid, log, data, log)
        w.finish()
    b = bag_reader.open_bag(path)
    assert b.counts() == {names.TOPIC_JOINT_STATES: 50} and not b.truncated
