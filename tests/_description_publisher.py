"""Test helper process: publish one robot description on ``/robot_description``, then stay.

``python tests/_description_publisher.py FILE`` reads ``FILE`` (a path, or a path inside
pybullet_data such as ``kuka_iiwa/model.urdf``: ``arm_scenario.robot_files``), publishes it once as ``std_msgs/String`` with the project's profile
(``ftc_msgs_py.qos.robot_description_profile``: reliable, transient local, depth 1, so a
subscriber that joins later gets it, as from robot_state_publisher), prints ``published N
characters`` and spins until SIGINT/SIGTERM.
"""

import signal
import sys

from ftc_msgs_py import dds, names, qos


def main(argv) -> int:
    from arm_scenario.robot_files import read_robot_file

    _, text = read_robot_file(argv[1])
    dds.ensure_local_dds()
    import rclpy
    from std_msgs.msg import String

    rclpy.init(args=None)
    node = rclpy.create_node("ftc_test_description_publisher", start_parameter_services=False)
    pub = node.create_publisher(String, names.TOPIC_ROBOT_DESCRIPTION, qos.robot_description_profile())
    pub.publish(String(data=text))
    print(f"published {len(text)} characters", flush=True)
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(True))
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
