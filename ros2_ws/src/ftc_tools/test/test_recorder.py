"""The recorder node in a real process: nothing lost at 1 kHz, clean stop, a kill leaves a readable bag."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from _rosbag2_schema import check_metadata
from ftc_msgs_py import names
from ftc_tools import analysis, bag_reader

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent
SECONDS = 3.0


def _start_recorder(bag, env, *extra):
    return subprocess.Popen([sys.executable, "-m", "ftc_tools.recorder", "--bag", str(bag), *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _burst(env, seconds=SECONDS, timeout=60):
    out = subprocess.run([sys.executable, str(HERE / "_burst_publisher.py"), str(seconds), "1000"],
                         env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _stop(proc, sig=signal.SIGINT, timeout=20):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _ours(bag, topic, data):
    """Messages of the burst publisher only (other nodes may add parameter events)."""
    if topic != names.TOPIC_PARAMETER_EVENTS:
        return data.count
    return sum(1 for m in data.fields["messages"] if m.node == "/ftc_test_burst")


def test_every_message_published_at_1khz_on_every_topic_is_in_the_bag(tmp_path, ros_env):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from test_bag_format import _rosbags_deserialize

    bag = tmp_path / "bag"
    rec = _start_recorder(bag, ros_env)
    try:
        burst = _burst(ros_env)
    finally:
        code, out, err = _stop(rec)
    assert code == 0, err[-2000:]
    printed = json.loads(out.strip().splitlines()[-1])["recorder"]
    published = burst["published"]
    assert set(published) == set(names.RECORDED_TOPICS)

    meta = check_metadata(yaml.safe_load((bag / "metadata.yaml").read_text()))
    counts = {e["topic_metadata"]["name"]: e["message_count"] for e in meta["topics_with_message_count"]}
    assert printed["counts"] == counts
    b = bag_reader.open_bag(bag)
    assert not b.truncated
    data = b.read()
    for topic, n in published.items():
        assert _ours(bag, topic, data[topic]) == n, topic
    # in order and without holes: message k of the burst says k
    js = data[names.TOPIC_JOINT_STATES]
    np.testing.assert_array_equal(js.fields["position"][:, 0], np.arange(published[names.TOPIC_JOINT_STATES]))
    assert np.all(np.diff(js.log_time) >= 0)
    stats = [json.loads(s)["k"] for s in data[names.TOPIC_SIM_STATS].fields["text"]]
    assert stats == list(range(published[names.TOPIC_SIM_STATS]))

    # an independent reader sees and decodes the same messages
    store = get_typestore(Stores.EMPTY)
    seen = dict.fromkeys(names.RECORDED_TOPICS, 0)
    with Reader(bag) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, _t, raw in reader.messages():
            _rosbags_deserialize(store, raw, conn.msgtype)
            seen[conn.topic] += 1
    assert seen == counts


def test_killed_recorder_leaves_a_bag_readable_up_to_its_last_chunk(tmp_path, ros_env):
    bag = tmp_path / "killed"
    rec = _start_recorder(bag, ros_env, "--ros-args", "-p", "flush_interval:=0.2")
    burst = None
    try:
        burst = subprocess.Popen([sys.executable, str(HERE / "_burst_publisher.py"), "4", "1000"],
                                 env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # kill mid-burst: wait for the recorder to have written some chunks first
        mcap = bag / "killed_0.mcap"
        t0 = time.monotonic()
        while (not mcap.exists() or mcap.stat().st_size < 200_000) and time.monotonic() - t0 < 30:
            time.sleep(0.05)
        rec.kill()
        rec.wait(timeout=10)
        burst.terminate()  # its publishers would wait for acks from the dead recorder
        burst.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
        if burst is not None and burst.poll() is None:
            burst.kill()
    assert not (bag / "metadata.yaml").exists()
    b = bag_reader.open_bag(bag)
    assert b.truncated
    data = b.read()
    js = data[names.TOPIC_JOINT_STATES]
    assert 0 < js.count < 4000
    # a prefix of what was published, without holes
    np.testing.assert_array_equal(js.fields["position"][:, 0], np.arange(js.count))
    # the analysis reads it as it is, rebuilding the metadata
    report = analysis.analyze(bag)
    assert report["truncated"] and report["metadata"] == "rebuilt"
    assert report["metrics"]["steps"] == data[names.TOPIC_DIAGNOSTICS].count
    meta = check_metadata(yaml.safe_load((bag / "metadata.yaml").read_text()))
    assert meta["message_count"] == sum(d.count for d in data.values())


def test_a_recorder_frozen_for_half_a_second_loses_nothing_from_publishers_with_history(tmp_path, ros_env):
    # SIGSTOP stands in for a recorder starved of CPU on a loaded machine; the publishers keep
    # qos.publisher_profile's 1 s of history, from which reliable repair re-sends what it missed
    bag = tmp_path / "frozen"
    rec = _start_recorder(bag, ros_env)
    try:
        burst = subprocess.Popen([sys.executable, str(HERE / "_burst_publisher.py"), "4", "1000",
                                  "--publisher-qos"], env=ros_env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        mcap = bag / "frozen_0.mcap"
        t0 = time.monotonic()
        while (not mcap.exists() or mcap.stat().st_size < 200_000) and time.monotonic() - t0 < 30:
            time.sleep(0.02)
        rec.send_signal(signal.SIGSTOP)
        time.sleep(0.5)
        rec.send_signal(signal.SIGCONT)
        out, err = burst.communicate(timeout=60)
        assert burst.returncode == 0, err[-2000:]
    finally:
        rec.send_signal(signal.SIGCONT)
        code, _, rerr = _stop(rec)
    assert code == 0, rerr[-2000:]
    published = json.loads(out.strip().splitlines()[-1])["published"]
    data = bag_reader.open_bag(bag).read()
    got = {t: data[t].count for t in published}
    for topic in (names.TOPIC_JOINT_STATES, names.TOPIC_COMMANDS, names.TOPIC_DIAGNOSTICS):
        assert got[topic] == published[topic], (topic, got, published)
    np.testing.assert_array_equal(data[names.TOPIC_JOINT_STATES].fields["position"][:, 0],
                                  np.arange(published[names.TOPIC_JOINT_STATES]))


def test_sigterm_finalises_an_empty_bag(tmp_path, ros_env):
    bag = tmp_path / "empty"
    rec = _start_recorder(bag, ros_env)
    time.sleep(1.5)
    code, out, err = _stop(rec, signal.SIGTERM)
    assert code == 0, err[-2000:]
    meta = check_metadata(yaml.safe_load((bag / "metadata.yaml").read_text()))
    assert meta["message_count"] == 0
    assert {e["topic_metadata"]["name"] for e in meta["topics_with_message_count"]} == set(names.RECORDED_TOPICS)
    assert json.loads(out.strip().splitlines()[-1])["recorder"]["message_count"] == 0


def test_bad_parameters_exit_2_with_the_reason(tmp_path, ros_env):
    used = tmp_path / "used"
    used.mkdir()
    (used / "file").write_text("x")
    out = subprocess.run([sys.executable, "-m", "ftc_tools.recorder", "--bag", str(used)],
                         env=ros_env, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2
    assert "not empty" in out.stderr
