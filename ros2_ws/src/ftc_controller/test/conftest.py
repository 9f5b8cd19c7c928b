"""Fixtures of the controller's tests.

``inproc_controller``: ``make(*ros_args)`` builds a real
:class:`ftc_controller.node.ControllerNode` in this process, in an rclpy
context of its own on the test's ROS domain (``ros_env``), for tests that
look inside the node (its clock, its settings); everything made is shut
down after the test. Tests of the node as a process use
``ftc_controller.testing.ControllerProcess``.
"""

from __future__ import annotations

import pytest


@pytest.fixture
def inproc_controller(ros_env, monkeypatch):
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        monkeypatch.setenv(k, ros_env[k])
    import rclpy
    from rclpy.context import Context

    from ftc_controller.node import ControllerNode

    made = []

    def make(*ros_args: str):
        ctx = Context()
        rclpy.init(context=ctx, args=[])
        try:
            node = ControllerNode(context=ctx, cli_args=["--ros-args", *ros_args] if ros_args else None)
        except Exception:
            rclpy.shutdown(context=ctx)
            raise
        made.append((node, ctx))
        return node

    yield make
    for node, ctx in reversed(made):
        node.destroy()
        rclpy.shutdown(context=ctx)
