"""The live view: the system's topics on a Foxglove WebSocket server, as raw CDR.

``python -m ftc_tools.live_view [--host 127.0.0.1] [--port 8765] [--topics T ...] [--tf-rate HZ]``
(console script ``live_view``; ``start_system.py --live`` starts it as a child).
Each topic of ``ftc_msgs_py.names.RECORDED_TOPICS`` (or ``--topics``) is
subscribed with ``raw=True`` and each message's CDR bytes go unchanged to a
Foxglove channel of message encoding ``cdr`` whose schema is the type's
``ros2msg`` definition (:mod:`ftc_tools.msgdefs`, as in the bags): no forwarded
message is decoded in this process, Foxglove decodes in the viewer. The
subscriptions are best effort, depth 1: a viewer that falls behind loses frames,
never slows a publisher (a best-effort reader takes no part in reliable repair).

The arm's frames (:mod:`ftc_tools.live_frames`, ``--tf-rate``, default 30 Hz, 0:
none): the URDF of ``/robot_description`` (subscribed reliable, transient local, as
it is offered) is forwarded on a channel of that name, and the link transforms of
the latest ``/joint_states`` go out as ``foxglove.FrameTransforms`` on ``/tf`` at
that rate: the one message decoded per tick, by a timer, never per message.

The server listens on loopback only, unless ``--host`` says otherwise.
Open ``ws://127.0.0.1:8765`` in Foxglove and import the layout
(``ftc_tools.live_layout``): ``start_system.py --live`` writes the run's own, for
its joints, to ``<out>/ftc_live_layout.json``; :func:`layout_path` is the one of the
two-link arm. It plots each joint's position against the reference and the bounds,
the torques, the supervisor's mode and flags, and a 3D panel of the arm (its URDF
from ``/robot_description``, placed by ``/tf``). foxglove-sdk is optional: without it this
command exits 2 saying so. Exit code 0 on SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from ftc_msgs_py import names
from ftc_runtime.runner import NodeApp, run_node

from .live_frames import DEFAULT_RATE_HZ

__all__ = ["LiveView", "main", "layout_path", "DEFAULT_PORT", "NODE_NAME"]

NODE_NAME = "ftc_live_view"
DEFAULT_PORT = 8765


def layout_path() -> Path:
    """The Foxglove layout shipped with the package (positions, bounds, torques, mode)."""
    from ftc_msgs_py.paths import share_path

    return share_path("ftc_tools", "config", "ftc_live_layout.json")


class LiveView:
    """Raw subscriptions of one node forwarded to Foxglove channels (see the module doc)."""

    def __init__(self, node, server_context, topics, frames=None):
        import foxglove

        from . import msgdefs
        from .recorder import message_class

        self.node = node
        self.context = server_context   # the channels live as long as their context is referenced
        self.channels: dict[str, object] = {}
        self.forwarded: dict[str, int] = {}
        self._subs = []
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        profile = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic in dict.fromkeys(topics):
            type_name = names.TOPIC_TYPES.get(topic)
            if type_name is None:
                node.get_logger().warning(f"live view: {topic} has no known type; not forwarded")
                continue
            schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                     data=msgdefs.message_definition(type_name).encode("utf-8"))
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                       context=server_context)
            self.channels[topic] = channel
            self.forwarded[topic] = 0
            keep = frames.on_joint_state if frames is not None and topic == names.TOPIC_JOINT_STATES \
                else None
            self._subs.append(node.create_subscription(
                message_class(type_name), topic, self._forwarder(topic, channel, keep), profile, raw=True))
        self.frames = frames
        if frames is not None:
            from ftc_msgs_py import qos

            self._subs.append(node.create_subscription(
                message_class(names.ROBOT_DESCRIPTION_TYPE), names.TOPIC_ROBOT_DESCRIPTION,
                frames.on_description, qos.robot_description_profile(), raw=True))

    def _forwarder(self, topic, channel, keep=None):
        log, clock, counts = channel.log, time.time_ns, self.forwarded

        def forward(data):
            log(data, log_time=clock())
            counts[topic] += 1

        def forward_and_keep(data):   # the latest JointState for the frames: a reference, no decoding
            log(data, log_time=clock())
            counts[topic] += 1
            keep(data)

        return forward if keep is None else forward_and_keep


class _Listener:
    """The server's callbacks: a subscription to ``/robot_description`` gets the URDF again."""

    def __init__(self, frames):
        self.frames = frames

    def on_subscribe(self, _client, channel) -> None:
        self.frames.on_subscribe(channel.topic)


class _LiveApp(NodeApp):
    def __init__(self, node, view: LiveView, server):
        self.node, self.view, self.server = node, view, server

    def finish(self) -> int:
        self.server.stop()
        total = sum(self.view.forwarded.values())
        frames = self.view.frames
        self.node.get_logger().info(f"live view stopped: {total} messages forwarded" + (
            f", {frames.published} frame sets on {frames.tf_channel.topic()}" if frames else ""))
        return 0


def main(argv=None) -> int:
    """Entry point (``live_view`` console script, ``python -m ftc_tools.live_view``)."""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(prog="live_view", description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the WebSocket server listens on (default loopback only)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"TCP port of the WebSocket server (default {DEFAULT_PORT}; 0 = any free)")
    parser.add_argument("--topics", nargs="+", default=list(names.RECORDED_TOPICS), metavar="TOPIC",
                        help="topics to forward (default: every recorded topic)")
    parser.add_argument("--tf-rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                        help=f"how often the arm's frames go out on /tf, from the URDF on "
                             f"/robot_description and the latest /joint_states (default "
                             f"{DEFAULT_RATE_HZ:g} Hz; 0: no frames)")

    def build(context, _stop):
        import rclpy
        from rclpy.utilities import remove_ros_args

        opts = parser.parse_args(remove_ros_args(argv)[1:])
        try:
            import foxglove
        except ImportError:
            print("live_view: foxglove-sdk is not installed (pip install foxglove-sdk==0.30.3)",
                  file=sys.stderr)
            return 2
        if not (opts.tf_rate >= 0 and math.isfinite(opts.tf_rate)):
            print(f"live_view: --tf-rate must be >= 0 Hz (got {opts.tf_rate})", file=sys.stderr)
            return 2
        node = rclpy.create_node(NODE_NAME, context=context, start_parameter_services=False)
        server_context = foxglove.Context()
        frames = None
        if opts.tf_rate > 0:
            from .live_frames import LiveFrames

            frames = LiveFrames(server_context, log=node.get_logger().warning)
        try:
            server = foxglove.start_server(name="ftc", host=opts.host, port=opts.port,
                                           context=server_context,
                                           server_listener=_Listener(frames) if frames else None)
        except Exception as exc:  # noqa: BLE001 - a port in use, a bad host: say which
            node.get_logger().error(f"live view: cannot listen on {opts.host}:{opts.port}: {exc}")
            node.destroy_node()
            return 2
        view = LiveView(node, server_context, opts.topics, frames)
        if frames is not None:
            node.create_timer(1.0 / opts.tf_rate, frames.tick)
        print(f"live view: ws://{opts.host}:{server.port} ({len(view.channels)} topics"
              + (f", frames on {frames.tf_channel.topic()} at {opts.tf_rate:g} Hz" if frames else "")
              + f"); layout {layout_path()}", flush=True)
        return _LiveApp(node, view, server)

    return run_node(NODE_NAME, build, args=argv, slice_s=0.1)


if __name__ == "__main__":
    raise SystemExit(main())
