"""Domain ids are exclusive between processes, DDS stays on loopback, Fast DDS reads the
project's profile."""

import os
import subprocess
import sys

from ftc_msgs_py.dds import PROFILES_FILE, claim_free_domain, ensure_local_dds, release_domain


def test_localhost_discovery_is_set_unless_the_user_chose():
    env = {}
    claim_free_domain(env, respect_user=False)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    release_domain(int(env["ROS_DOMAIN_ID"]))
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "7"}
    assert claim_free_domain(env) == 7
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_a_claimed_domain_is_not_given_to_another_process():
    env = {}
    mine = claim_free_domain(env, respect_user=False)
    try:
        code = ("from ftc_msgs_py.dds import claim_free_domain\n"
                "ids = []\n"
                "try:\n"
                "    while True:\n"
                "        ids.append(claim_free_domain({}, respect_user=False))\n"
                "except RuntimeError:\n"
                "    pass\n"
                "print(' '.join(map(str, ids)))\n")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=dict(os.environ), timeout=60, check=True)
        # the child claims every id still free (until it runs out), never ours
        ids = [int(x) for x in out.stdout.split()]
        assert len(ids) >= 50, out.stdout  # others on this machine may hold a few
        assert len(set(ids)) == len(ids)
        assert mine not in ids
    finally:
        release_domain(mine)


def test_fast_dds_profile_is_set_unless_the_user_chose():
    env = {}
    ensure_local_dds(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILES_FILE) and PROFILES_FILE.is_file()
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}
    ensure_local_dds(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/etc/mine.xml"


# Five rounds of: publish one message to a matched reliable reader in another process,
# wait until it is acknowledged. A reader acknowledges on the writer's heartbeat, so with
# Fast DDS's 3 s heartbeat rounds 2-5 wait about 3 s each (>= 9 s in all); with the
# project's 100 ms profile the five take well under a second (the numbers: see the test).
_ACK_ROUNDS = """
import sys, time
import rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
from ftc_msgs_py import names, qos
rclpy.init()
node = rclpy.create_node('ack_' + sys.argv[1])
if sys.argv[1] == 'reader':
    node.create_subscription(String, 'ack_rounds', lambda m: None,
                             qos.profile(names.TOPIC_SIM_STATS))
    print('ready', flush=True)
    rclpy.spin(node)
pub = node.create_publisher(String, 'ack_rounds', qos.profile(names.TOPIC_SIM_STATS))
deadline = time.monotonic() + 20
while pub.get_subscription_count() < 1:
    assert time.monotonic() < deadline, 'no reader matched in 20 s'
    time.sleep(0.01)
t0 = time.monotonic()
for i in range(5):
    pub.publish(String(data=str(i)))
    assert pub.wait_for_all_acked(Duration(seconds=5)), f'round {i}: no acknowledgement in 5 s'
print(f'{time.monotonic() - t0:.3f}', flush=True)
node.destroy_node()
rclpy.shutdown()
"""


def _ack_rounds_s(env) -> float:
    reader = subprocess.Popen([sys.executable, "-c", _ACK_ROUNDS, "reader"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert reader.stdout.readline().strip() == "ready", reader.stderr.read()
        out = subprocess.run([sys.executable, "-c", _ACK_ROUNDS, "writer"], capture_output=True,
                             text=True, env=env, timeout=120)
    finally:
        reader.kill()
        reader.wait()
    assert out.returncode == 0, out.stderr
    assert "XMLPARSER" not in out.stderr, out.stderr  # Fast DDS says so when the file is bad
    return float(out.stdout.split()[-1])


def test_the_profile_reaches_fast_dds_and_acknowledgements_come_in_a_fraction_of_a_second(ros_env):
    """Measured (2026-12-20, idle machine): 5 rounds 0.41-0.51 s with the profile, 12-15 s
    without it (FASTRTPS_DEFAULT_PROFILES_FILE naming a file that changes nothing)."""
    env = dict(ros_env)
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    ensure_local_dds(env)
    assert _ack_rounds_s(env) < 4.0
