"""Test helper process: publishers with chosen QoS, and the graph's view of them.

``python _qos_publishers.py publish SECONDS`` starts, in node ``ftc_test_qos``,

- ``/joint_states``: ``qos.publisher_profile`` (reliable, keep-last 1000), from the start;
- ``/ftc_controller/diagnostics``: reliable, transient local, keep-last 7, deadline 2.5 s, lifespan
  1.5 s, liveliness lease 4 s (finite durations), from the start;
- ``/joint_states`` again (a second publisher, same compatibility policies, keep-last 5)
  that joins once the first messages are out.

It waits for a subscriber on the first two, publishes at 100 Hz for SECONDS, then
prints one JSON line ``{"early": {topic: [offer]}, "all": {"/joint_states": [offer]}}``:
the offers of its own publishers before the late one joined and at the end as the graph shows them (``get_publishers_info_by_topic``,
``ftc_tools.bag_writer.qos_profile_dict``).

``python _qos_publishers.py offers NODE TOPIC...`` subscribes (best effort) to the
topics until node NODE publishes on each of them, then prints
``{topic: [offer of NODE's publishers]}`` from the graph and exits.
"""

import json
import sys
import time

from ftc_msgs_py import dds, names, qos

JS, DIAG = names.TOPIC_JOINT_STATES, names.TOPIC_DIAGNOSTICS


def _offers(node, topic, node_name):
    from ftc_tools.bag_writer import qos_profile_dict

    return [qos_profile_dict(i.qos_profile) for i in node.get_publishers_info_by_topic(topic)
            if i.node_name == node_name]


def publish(seconds: float) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("ftc_test_qos", start_parameter_services=False)
    odd = QoSProfile(depth=7, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     deadline=Duration(seconds=2, nanoseconds=500_000_000),
                     lifespan=Duration(seconds=1, nanoseconds=500_000_000),
                     liveliness_lease_duration=Duration(seconds=4))
    js = node.create_publisher(JointState, JS, qos.publisher_profile(JS))
    diag = node.create_publisher(Float64MultiArray, DIAG, odd)
    t0 = time.monotonic()
    while js.get_subscription_count() < 1 or diag.get_subscription_count() < 1:
        if time.monotonic() - t0 > 30:
            print(json.dumps({"error": "no subscriber matched in 30 s"}), flush=True)
            return 1
        time.sleep(0.01)
    time.sleep(0.5)
    early = {JS: _offers(node, JS, "ftc_test_qos"), DIAG: _offers(node, DIAG, "ftc_test_qos")}
    msg, arr = JointState(name=list(names.JOINTS)), Float64MultiArray(data=[0.0])
    late = None
    k, n = 0, int(seconds * 100)
    start = time.monotonic()
    while k < n:
        js.publish(msg)
        diag.publish(arr)
        if late is not None:
            late.publish(msg)
        k += 1
        if k == n // 3:
            late = node.create_publisher(JointState, JS, QoSProfile(depth=5))
        time.sleep(max(0.0, start + k * 0.01 - time.monotonic()))
    ours = _offers(node, JS, "ftc_test_qos")
    qos.wait_for_acks({JS: js, JS + " (late)": late}, 2.0)
    print(json.dumps({"early": early, "all": {JS: ours}}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def offers(node_name: str, topics) -> int:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("ftc_test_qos_watch", start_parameter_services=False)
    from ftc_tools.recorder import message_class

    for t in topics:
        node.create_subscription(message_class(names.TOPIC_TYPES[t]), t, lambda _m: None,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30:
        got = {t: _offers(node, t, node_name) for t in topics}
        if all(got.values()):
            print(json.dumps(got), flush=True)
            return 0
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"error": f"{node_name} did not publish on {topics} in 30 s"}), flush=True)
    return 1


if __name__ == "__main__":
    dds.ensure_local_dds()
    if sys.argv[1] == "publish":
        raise SystemExit(publish(float(sys.argv[2])))
    raise SystemExit(offers(sys.argv[2], sys.argv[3:]))
