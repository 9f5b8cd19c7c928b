"""Bags as rosbag2 writes them: the recorder stores what each publisher offers, the player offers it.

Real processes: the recorder subscribes first, then a helper publishes with
chosen QoS (one profile with finite durations; a publisher joining after the
first messages), and both an independent reader (rosbags) and the project's
reader must find, per topic, exactly the offers the graph showed for the
publishers there at the topic's first message, durations included (and every
message: rosbags reads a topic only when metadata.yaml and the channel agree).
The player then replays the bag, and its publishers (seen in the graph from
another process) offer the recorded profile.
"""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ftc_msgs_py import names
from ftc_tools import bag_reader
from ftc_tools.bag_writer import INFINITE_DURATION

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent
JS, DIAG = names.TOPIC_JOINT_STATES, names.TOPIC_DIAGNOSTICS


def _key(offer: dict) -> str:
    return json.dumps(offer, sort_keys=True)


def _same(a, b) -> bool:
    return sorted(map(_key, a)) == sorted(map(_key, b))


def _rosbags_offer(q) -> dict:
    """A rosbags ``Qos`` as the rosbag2 mapping (enum names lower case)."""
    def t(x):
        return {"sec": int(x.sec), "nsec": int(x.nsec)}

    return {"history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": t(q.deadline), "lifespan": t(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": t(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}




def _record(tmp_path, env):
    bag = tmp_path / "bag"
    rec = subprocess.Popen([sys.executable, "-m", "ftc_tools.recorder", "--bag", str(bag),
                            "--ros-args", "-p", f"topics:=[{JS},{DIAG}]"],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pub = subprocess.run([sys.executable, str(HERE / "_qos_publishers.py"), "publish", "3"],
                             env=env, capture_output=True, text=True, timeout=90)
    finally:
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=30)
    assert pub.returncode == 0, pub.stdout + pub.stderr[-2000:]
    assert rec.returncode == 0, err[-2000:]
    return bag, json.loads(pub.stdout.strip().splitlines()[-1])


def test_recorded_offers_are_the_publishers_offers_and_the_player_offers_them(tmp_path, ros_env):
    from rosbags.rosbag2 import Reader

    bag, graph = _record(tmp_path, ros_env)
    early = graph["early"]
    assert (len(early[JS]), len(graph["all"][JS])) == (1, 2)          # the late publisher joined
    diag_offer = early[DIAG][0]
    assert diag_offer["deadline"] == {"sec": 2, "nsec": 500_000_000}
    assert diag_offer["liveliness_lease_duration"] == {"sec": 4, "nsec": 0}
    assert early[JS][0]["deadline"] == INFINITE_DURATION            # Jazzy's RMW_DURATION_INFINITE

    # rosbags (independent): one offer per publisher there at the first message
    with Reader(bag) as reader:
        got = {}
        for conn in reader.connections:
            got.setdefault(conn.topic, []).extend(
                _rosbags_offer(q) for q in conn.ext.offered_qos_profiles)
        read = {JS: 0, DIAG: 0}
        for conn, _t, _raw in reader.messages():
            read[conn.topic] += 1
    assert set(got) == {JS, DIAG}
    for topic in (JS, DIAG):
        assert _same(got[topic], early[topic]), (topic, got[topic], early[topic])

    # the project's reader: metadata.yaml, and the MCAP channels (written at the first
    # message: the offers of the publishers there by then)
    b = bag_reader.open_bag(bag)
    meta = {e["topic_metadata"]["name"]: e["topic_metadata"]["offered_qos_profiles"]
            for e in b.metadata["topics_with_message_count"]}
    channels = {t["name"]: t["offered_qos_profiles"]
                for t in b.rebuilt_metadata()["topics_with_message_count"] for t in [t["topic_metadata"]]}
    for topic in (JS, DIAG):
        assert _same(meta[topic], early[topic]), (topic, meta[topic])
        assert _same(channels[topic], early[topic]), (topic, channels[topic])
    assert b.counts()[JS] >= 300 and read == b.counts(), (read, b.counts())

    # the player offers the recorded profile
    play = subprocess.Popen([sys.executable, str(HERE.parents[3] / "scripts" / "play_bag.py"), str(bag),
                             "--wait-for-subscribers", "30", "--quiet",
                             "--stats-json", str(tmp_path / "play.json")],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = subprocess.run([sys.executable, str(HERE / "_qos_publishers.py"), "offers",
                               "ftc_bag_player", JS, DIAG],
                              env=ros_env, capture_output=True, text=True, timeout=90)
    finally:
        out, err = play.communicate(timeout=60)
    assert seen.returncode == 0, seen.stdout + seen.stderr[-2000:]
    offered = json.loads(seen.stdout.strip().splitlines()[-1])
    # the graph does not show history (Fast DDS does not announce it): every other policy
    # is the recorded one
    history_free = ("history", "depth")
    for topic, recorded in ((JS, early[JS][0]), (DIAG, diag_offer)):
        [o] = offered[topic]
        assert {k: v for k, v in o.items() if k not in history_free} == \
            {k: v for k, v in recorded.items() if k not in history_free}, (topic, o, recorded)
    assert play.returncode == 0, err[-2000:]
    # and the history the system's publishers keep, which the graph cannot show
    stats = json.loads((tmp_path / "play.json").read_text())
    assert "keep_last 1000" in json.dumps(stats["qos"][JS]), stats["qos"]
