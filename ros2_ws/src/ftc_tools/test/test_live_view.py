"""The live view: a Foxglove WebSocket client on loopback receives /joint_states as raw CDR."""

import asyncio
import json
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


async def _receive_joint_states(port: int, want: int, timeout: float):
    """Foxglove WebSocket protocol: serverInfo/advertise (JSON), subscribe, message data (binary:
    opcode 1, u32 subscription id, u64 log time, payload)."""
    import websockets

    uri = f"ws://127.0.0.1:{port}"
    async with websockets.connect(uri, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  open_timeout=timeout) as ws:
        channels, payloads = {}, []
        deadline = time.monotonic() + timeout
        subscribed = False
        while len(payloads) < want and time.monotonic() < deadline:
            frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(frame, str):
                doc = json.loads(frame)
                if doc.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in doc["channels"]})
                if JS in channels and not subscribed:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": 7, "channelId": channels[JS]["id"]}]}))
                    subscribed = True
            elif frame[0] == 1:
                sub_id, _t = struct.unpack_from("<IQ", frame, 1)
                assert sub_id == 7
                payloads.append(bytes(frame[13:]))
        return channels, payloads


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


def test_start_system_live_serves_the_simulators_joint_states(tmp_path, ros_env):
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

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
        _channels, payloads = asyncio.run(_receive_joint_states(port, 3, 60.0))
    finally:
        out, _ = launcher.communicate(timeout=120)
    assert launcher.returncode == 0, out
    states = [deserialize_message(p, JointState) for p in payloads]
    assert len(states) == 3 and all(list(s.name) == list(names.JOINTS) for s in states)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["run"]["exit_codes"]["live_view"] == 0
