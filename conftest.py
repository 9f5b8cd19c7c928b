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


def _hypothesis_profile():
    """Derandomised hypothesis in CI: the same examples every run, no flaky surprises.

    Locally (no ``CI``) the usual random search goes on finding new cases.
    """
    try:
        from hypothesis import settings
    except ImportError:
        return
    settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
    if os.environ.get("CI"):
        settings.load_profile("ci")


_hypothesis_profile()
