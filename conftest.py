"""Suite-wide fixtures.

``ros_env``: an environment for child processes with a ROS domain of the
test's own (claimed with a lock so parallel suites never share it) and DDS
kept on loopback. Tests that start nodes pass it to ``subprocess``.
"""

import os

import pytest


@pytest.fixture
def ros_env():
    from ftc_msgs_py.dds import claim_free_domain, release_domain

    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)
    domain = claim_free_domain(env, respect_user=False)
    env["PYTHONUNBUFFERED"] = "1"
    yield env
    release_domain(domain)
