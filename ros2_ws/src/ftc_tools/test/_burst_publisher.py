"""Test helper process: publish on every recorded topic at a fixed rate.

``python _burst_publisher.py SECONDS RATE_HZ [--subscribers N] [--depth D] [--publisher-qos]``
waits until each
of its publishers has at least N matched subscriptions, then publishes message
``k`` on every topic of ``RECORDED_TOPICS`` every ``1/RATE_HZ`` seconds
(absolute deadlines) for ``SECONDS``, with the system's QoS (``qos.profile``;
``--publisher-qos``: ``qos.publisher_profile``; ``--depth``: that history depth).
Message ``k``
says ``k`` (stamp k ms, data k, ...), and the diagnostics carry a smooth
synthetic trajectory inside the paper's bounds, so a bag of it can be
analysed. Prints one JSON line: ``{"published": {topic: count}, "node": name}``.
"""

import json
import math
import os
import sys
import time

from ftc_msgs_py import dds, names, qos
from ftc_msgs_py.convert import fill_command, fill_joint_state, make_command, make_joint_state
from ftc_msgs_py.layouts import DIAGNOSTICS, FLAGS

NODE = "ftc_test_burst"


def diagnostics_values(t: float) -> dict:
    yd = 0.5 * math.sin(t)
    e = 0.05 * math.exp(-t)
    q = [yd + e, yd - e]
    trk = 2.4 * math.exp(-5 * t) + 0.1
    return {"t": t, "q": q, "dq": [0.5 * math.cos(t)] * 2, "yd": [yd, yd],
            "yd_dot": [0.5 * math.cos(t)] * 2,
            "pos_lo": [-0.55 + 0.1 * math.sin(5 * t)] * 2, "pos_hi": [0.45 + 0.1 * math.sin(t)] * 2,
            "vel_lo": [-1 + 0.5 * math.cos(0.5 * t)] * 2, "vel_hi": [1 - 0.5 * math.sin(0.5 * t)] * 2,
            "trk_lo": [-trk] * 2, "trk_hi": [trk] * 2, "e1": [e, -e],
            "tau": [1.0 + math.sin(t), 0.5], "tau_cmd": [1.0 + math.sin(t), 0.5],
            "flags": float(FLAGS["engaged"])}


def main(argv):
    seconds, rate = float(argv[1]), float(argv[2])
    want = int(argv[argv.index("--subscribers") + 1]) if "--subscribers" in argv else 1
    depth = int(argv[argv.index("--depth") + 1]) if "--depth" in argv else None
    dds.ensure_local_dds()
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String

    rclpy.init(args=None)
    node = rclpy.create_node(NODE, start_parameter_services=False)
    types = {"sensor_msgs/msg/JointState": JointState, "std_msgs/msg/Float64MultiArray": Float64MultiArray,
             "rosgraph_msgs/msg/Clock": Clock, "rcl_interfaces/msg/ParameterEvent": ParameterEvent,
             "std_msgs/msg/String": String}
    def profile(topic):
        p = qos.publisher_profile(topic) if "--publisher-qos" in argv else qos.profile(topic)
        if depth is not None:
            p.depth = depth
        return p

    pubs = {t: node.create_publisher(types[names.TOPIC_TYPES[t]], t, profile(t))
            for t in names.RECORDED_TOPICS}
    t0 = time.monotonic()
    while any(p.get_subscription_count() < want for p in pubs.values()):
        if time.monotonic() - t0 > 30:
            print(json.dumps({"error": "no subscriber matched in 30 s"}), flush=True)
            return 1
        time.sleep(0.01)
    time.sleep(1.0)  # let the readers finish matching too (0.2 s lost a first message under load)
    js = make_joint_state(names.JOINTS)
    cmd = make_command(2)
    diag = Float64MultiArray(layout=DIAGNOSTICS.to_msg_layout(), data=[0.0] * DIAGNOSTICS.size)
    clock = Clock()
    event = ParameterEvent(node="/" + NODE)
    event.changed_parameters = [Parameter(name="k2", value=ParameterValue(type=3))]
    text = String()
    n = int(round(seconds * rate))
    counts = dict.fromkeys(pubs, 0)
    start = time.monotonic()
    for k in range(n):
        deadline = start + k / rate
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t = k * 1e-3
        fill_joint_state(js, t, [float(k), -float(k)], [0.0, 0.0], [0.0, 0.0])
        pubs[names.TOPIC_JOINT_STATES].publish(js)
        clock.clock.sec, clock.clock.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        pubs[names.TOPIC_CLOCK].publish(clock)
        fill_command(cmd, [float(k), float(k)])
        pubs[names.TOPIC_COMMANDS].publish(cmd)
        diag.data = DIAGNOSTICS.pack(diagnostics_values(t)).tolist()
        pubs[names.TOPIC_DIAGNOSTICS].publish(diag)
        event.changed_parameters[0].value.double_value = float(k)
        pubs[names.TOPIC_PARAMETER_EVENTS].publish(event)
        text.data = json.dumps({"k": k})
        pubs[names.TOPIC_SIM_STATS].publish(text)
        pubs[names.TOPIC_CONTROLLER_STATS].publish(text)
        for tp in counts:
            counts[tp] += 1
    deadline = time.monotonic() + 5.0
    for p in pubs.values():
        p.wait_for_all_acked(Duration(seconds=max(0.1, deadline - time.monotonic())))
    print(json.dumps({"published": counts, "node": "/" + NODE,
                      "rate_hz": n / max(time.monotonic() - start, 1e-9)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main(sys.argv))
