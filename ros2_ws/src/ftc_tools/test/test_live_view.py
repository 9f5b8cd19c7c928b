"""The live view: a Foxglove WebSocket client on loopback receives /joint_states as raw CDR,
the URDF of /robot_description, and the arm's frames on /tf (foxglove.FrameTransforms)."""

import asyncio
import json
import math
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ftc_msgs_py import names

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent
JS = names.TOPIC_JOINT_STATES

_PUBLISH = r"""
import sys, time
from ftc_msgs_py import dds, names
dds.ensure_local_dds()
import rclpy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("ftc_test_live_source", start_parameter_services=False)
pub = node.create_publisher(JointState, names.TOPIC_JOINT_STATES, 10)
msg = JointState(name=list(names.JOINTS), position=[0.25, -0.5], velocity=[1.0, 2.0], effort=[3.0, 4.0])
print(serialize_message(msg).hex(), flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    pub.publish(msg)
    time.sleep(0.01)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _receive(port: int, wants: dict, timeout: float, later=()):
    """Foxglove WebSocket protocol: serverInfo/advertise (JSON), subscribe, message data (binary:
    opcode 1, u32 subscription id, u64 log time, payload). ``wants``: topic -> messages to
    receive; a topic of ``later`` is subscribed only once every other one has delivered."""
    import websockets

    uri = f"ws://127.0.0.1:{port}"
    async with websockets.connect(uri, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  open_timeout=timeout) as ws:
        channels, payloads, topic_of = {}, {t: [] for t in wants}, {}
        deadline = time.monotonic() + timeout
        while any(len(payloads[t]) < n for t, n in wants.items()) and time.monotonic() < deadline:
            first = [t for t in wants if t not in later]
            for topic in wants:
                if topic in channels and topic not in topic_of.values() and (
                        topic not in later or all(payloads[t] for t in first)):
                    sub_id = 7 + len(topic_of)
                    topic_of[sub_id] = topic
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": sub_id, "channelId": channels[topic]["id"]}]}))
            frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(frame, str):
                doc = json.loads(frame)
                if doc.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in doc["channels"]})
            elif frame[0] == 1:
                sub_id, _t = struct.unpack_from("<IQ", frame, 1)
                got = payloads[topic_of[sub_id]]
                # the wanted count of each topic, no more: the others keep coming until every
                # topic has its count (a clean-clone run got a third /tf while waiting for states)
                if len(got) < wants[topic_of[sub_id]]:
                    got.append(bytes(frame[13:]))
        return channels, payloads


async def _receive_joint_states(port: int, want: int, timeout: float):
    channels, payloads = await _receive(port, {JS: want}, timeout)
    return channels, payloads[JS]


def _protobuf_fields(buf: bytes):
    """``(field number, value)`` of a protobuf message (wire types varint, fixed64, bytes)."""
    def varint(i):
        value = shift = 0
        while True:
            b = buf[i]
            value |= (b & 0x7F) << shift
            i, shift = i + 1, shift + 7
            if b < 0x80:
                return value, i

    i = 0
    while i < len(buf):
        key, i = varint(i)
        kind = key & 7
        if kind == 0:
            value, i = varint(i)
        elif kind == 1:
            value, i = struct.unpack_from("<d", buf, i)[0], i + 8
        elif kind == 2:
            size, i = varint(i)
            value, i = buf[i:i + size], i + size
        else:
            raise AssertionError(f"protobuf wire type {kind} not expected here")
        yield key >> 3, value


def _frame_transforms(payload: bytes) -> dict:
    """foxglove.FrameTransforms (protobuf) -> {child: (parent, translation, rotation (x, y, z, w))}:
    transforms = 1; FrameTransform: parent_frame_id = 2, child_frame_id = 3, translation = 4
    (Vector3 x y z = 1 2 3), rotation = 5 (Quaternion x y z w = 1 2 3 4); zeros are omitted."""
    out = {}
    for number, tf in _protobuf_fields(payload):
        assert number == 1
        f = dict(_protobuf_fields(tf))
        vec, rot = dict(_protobuf_fields(f.get(4, b""))), dict(_protobuf_fields(f.get(5, b"")))
        out[f[3].decode()] = (f.get(2, b"").decode(), tuple(vec.get(k, 0.0) for k in (1, 2, 3)),
                              tuple(rot.get(k, 0.0) for k in (1, 2, 3, 4)))
    return out


def test_a_client_on_loopback_receives_joint_states_as_raw_cdr(ros_env):
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    port = _free_port()
    view = subprocess.Popen([sys.executable, "-m", "ftc_tools.live_view", "--port", str(port)],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    source = subprocess.Popen([sys.executable, "-c", _PUBLISH, "60"], env=ros_env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = view.stdout.readline()
        assert f"ws://127.0.0.1:{port}" in line, line + view.stderr.read()
        sent = bytes.fromhex(source.stdout.readline().strip())
        channels, payloads = asyncio.run(_receive_joint_states(port, 5, 60.0))
    finally:
        source.terminate()
        source.wait(timeout=10)
        view.send_signal(2)
        _out, err = view.communicate(timeout=30)
    ch = channels[JS]
    assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == \
        ("cdr", names.TOPIC_TYPES[JS], "ros2msg")
    assert "float64[] position" in ch["schema"]
    assert len(payloads) == 5
    # each payload is the CDR message as published (alignment padding may differ from a local
    # serialisation): it decodes to the message that was sent
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    want = deserialize_message(sent, JointState)
    for p in payloads:
        got = deserialize_message(p, JointState)
        assert (list(got.name), list(got.position), list(got.velocity), list(got.effort)) == \
            (list(want.name), list(want.position), list(want.velocity), list(want.effort))
    assert view.returncode == 0, err[-2000:]


_ARM = r"""
import sys, time
from arm_scenario.model import ArmModel
from arm_scenario.urdf import urdf_text
from ftc_msgs_py import dds, names, qos
dds.ensure_local_dds()
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("ftc_test_live_arm", start_parameter_services=False)
desc = node.create_publisher(String, names.TOPIC_ROBOT_DESCRIPTION, qos.robot_description_profile())
desc.publish(String(data=urdf_text(ArmModel(), joints=names.JOINTS)))   # transient local, once
pub = node.create_publisher(JointState, names.TOPIC_JOINT_STATES, 10)
msg = JointState(name=list(names.JOINTS), position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
print("publishing", flush=True)
k, end = 0, time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:   # the arm moves: q1 = 0.002 k, q2 = -0.001 k at 100 Hz
    msg.position = [0.002 * k, -0.001 * k]
    pub.publish(msg)
    k += 1
    time.sleep(0.01)
"""


def test_a_client_on_loopback_receives_the_arms_frames_from_its_urdf_and_joint_states(ros_env):
    """/tf: foxglove.FrameTransforms, one per URDF joint (parent link -> child link), moving with
    the joint states; /robot_description: the URDF, sent again to a client subscribing late."""
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    from arm_scenario.kinematics import KinematicTree
    from arm_scenario.model import ArmModel
    from arm_scenario.urdf import LINK_NAMES, urdf_text
    from ftc_tools.live_frames import TF_TOPIC

    port = _free_port()
    view = subprocess.Popen([sys.executable, "-m", "ftc_tools.live_view", "--port", str(port),
                             "--tf-rate", "50"],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    arm = subprocess.Popen([sys.executable, "-c", _ARM, "60"], env=ros_env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = view.stdout.readline()
        assert f"ws://127.0.0.1:{port}" in line and f"frames on {TF_TOPIC} at 50 Hz" in line, \
            line + view.stderr.read()
        assert arm.stdout.readline().strip() == "publishing"
        # /robot_description only once the frames came: the URDF was logged before this
        # subscription, so what arrives is the copy sent to a new subscriber
        channels, payloads = asyncio.run(_receive(
            port, {TF_TOPIC: 20, names.TOPIC_ROBOT_DESCRIPTION: 1}, 60.0,
            later=(names.TOPIC_ROBOT_DESCRIPTION,)))
    finally:
        arm.terminate()
        arm.wait(timeout=10)
        view.send_signal(2)
        _out, err = view.communicate(timeout=30)
    assert view.returncode == 0, err[-2000:]
    ch = channels[TF_TOPIC]
    assert (ch["encoding"], ch["schemaName"]) == ("protobuf", "foxglove.FrameTransforms")
    urdf = urdf_text(ArmModel(), joints=names.JOINTS)
    [desc] = payloads[names.TOPIC_ROBOT_DESCRIPTION]
    assert deserialize_message(desc, String).data == urdf
    assert channels[names.TOPIC_ROBOT_DESCRIPTION]["schemaName"] == names.ROBOT_DESCRIPTION_TYPE
    frames = [_frame_transforms(p) for p in payloads[TF_TOPIC]]
    assert len(frames) == 20
    # the arm's frames: link i's parent is link i-1 (base_link, link1, link2)
    for f in frames:
        assert {child: parent for child, (parent, _, _) in f.items()} == \
            {LINK_NAMES[1]: LINK_NAMES[0], LINK_NAMES[2]: LINK_NAMES[1]}
    # each set is the tree at the joint state it came from: q1 from link1's rotation about -y
    tree = KinematicTree(urdf)
    angles = set()
    for f in frames:
        _parent, _xyz, (qx, qy, qz, qw) = f[LINK_NAMES[1]]
        q1 = -2.0 * math.atan2(qy, qw)
        k = round(q1 / 0.002)
        want = {t.child: t for t in tree.transforms({"joint1": 0.002 * k, "joint2": -0.001 * k})}
        for child, (_parent, xyz, rot) in f.items():
            assert xyz == pytest.approx(want[child].translation, abs=1e-12), child
            assert rot == pytest.approx(want[child].rotation, abs=1e-12), child
        angles.add(k)
    assert len(angles) >= 5   # the transforms change as the joints move


def test_start_system_live_serves_the_simulators_joint_states(tmp_path, ros_env):
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from arm_scenario.urdf import LINK_NAMES
    from ftc_tools.live_frames import TF_TOPIC

    port = _free_port()
    root = HERE.parents[3]
    launcher = subprocess.Popen([sys.executable, str(root / "scripts" / "start_system.py"), "--live",
                                 "--live-port", str(port), "--no-record", "--no-figures",
                                 "--duration", "3", "--out", str(tmp_path / "run")],
                                env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        log = tmp_path / "run" / "logs" / "live_view.log"
        t0 = time.monotonic()   # the server is up once live_view says so in its log
        while not (log.is_file() and f"ws://127.0.0.1:{port}" in log.read_text()):
            assert time.monotonic() - t0 < 60 and launcher.poll() is None, "live view not up"
            time.sleep(0.1)
        _channels, payloads = asyncio.run(_receive(port, {JS: 3, TF_TOPIC: 2}, 60.0))
    finally:
        out, _ = launcher.communicate(timeout=120)
    assert launcher.returncode == 0, out
    states = [deserialize_message(p, JointState) for p in payloads[JS]]
    assert len(states) == 3 and all(list(s.name) == list(names.JOINTS) for s in states)
    # the frames of the URDF the simulator loaded (its /robot_description)
    frames = [_frame_transforms(p) for p in payloads[TF_TOPIC]]
    assert len(frames) == 2 and all(sorted(f) == list(LINK_NAMES[1:]) for f in frames)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["run"]["exit_codes"]["live_view"] == 0
    # the run's own layout, for its joints, named on the launcher's live-view line
    run_layout = tmp_path / "run" / "ftc_live_layout.json"
    assert f"layout {run_layout})" in out
    from ftc_tools.live_layout import foxglove_layout
    assert json.loads(run_layout.read_text()) == foxglove_layout(names.JOINTS)


def test_the_shipped_layout_draws_the_arm_from_the_channels_the_live_view_serves():
    from ftc_tools.live_view import layout_path

    layout = json.loads(layout_path().read_text())
    panels = layout["configById"]
    [urdf] = [layer for layer in panels["3D!arm"]["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    # the URDF from the topic the live view forwards, its links placed by the /tf frames (no prefix)
    assert (urdf["sourceType"], urdf["topic"], urdf["framePrefix"]) == \
        ("topic", names.TOPIC_ROBOT_DESCRIPTION, "")

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)   # every panel is placed, once


def test_the_shipped_layout_is_the_generated_one_for_the_two_link_arm():
    from ftc_tools.live_layout import foxglove_layout
    from ftc_tools.live_view import layout_path

    assert json.loads(layout_path().read_text()) == foxglove_layout(names.JOINTS)


@pytest.mark.parametrize("n", [2, 7])
def test_the_layout_plots_each_joints_own_diagnostics_for_n_joints(n):
    import re

    import numpy as np

    from ftc_msgs_py.layouts import diagnostics_layout
    from ftc_tools.live_layout import foxglove_layout

    joints = [f"iiwa_joint_{i + 1}" for i in range(n)]
    layout = foxglove_layout(joints)
    diag = diagnostics_layout(n)
    # a diagnostics message whose every value says which field and joint it is
    fields = {name: np.arange(size) + 1000.0 * k for k, (name, size) in enumerate(diag.blocks)}
    data = diag.pack(fields)

    def values(panel):
        return {p["label"]: data[int(re.fullmatch(rf"{names.TOPIC_DIAGNOSTICS}\.data\[(\d+)\]",
                                                  p["value"]).group(1))]
                for p in layout["configById"][panel]["paths"]}

    for i, joint in enumerate(joints):
        panel = f"Plot!pos{i + 1}"
        assert joint in layout["configById"][panel]["title"]
        assert values(panel) == {f"q{i + 1}": fields["q"][i], f"yd{i + 1}": fields["yd"][i],
                                 "lower bound": fields["pos_lo"][i], "upper bound": fields["pos_hi"][i]}
    assert values("Plot!tau") == {f"tau{i + 1}": fields["tau"][i] for i in range(n)}
    assert values("Plot!mode") == {"mode": fields["mode"][0], "flags": fields["flags"][0]}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_a_layout_without_joints_is_refused_naming_the_field(tmp_path):
    from ftc_tools.live_layout import main

    assert main(["--joints", " , ", "--out", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()
