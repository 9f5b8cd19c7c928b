"""Domain ids are exclusive between processes and DDS stays on loopback."""

import os
import subprocess
import sys

from ftc_msgs_py.dds import claim_free_domain, release_domain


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
