"""The live view: the system's topics on a Foxglove WebSocket server, as raw CDR.

``python -m ftc_tools.live_view [--host 127.0.0.1] [--port 8765] [--topics T ...]``
(console script ``live_view``; ``start_system.py --live`` starts it as a child).
Each topic of ``ftc_msgs_py.names.RECORDED_TOPICS`` (or ``--topics``) is
subscribed with ``raw=True`` and each message's CDR bytes go unchanged to a
Foxglove channel of message encoding ``cdr`` whose schema is the type's
``ros2msg`` definition (:mod:`ftc_tools.msgdefs`, as in the bags): nothing
is decoded in this process, Foxglove decodes in the viewer. The subscriptions
are best effort, depth 1: a viewer that falls behind loses frames, never
slows a publisher (a best-effort reader takes no part in reliable repair).

The server listens on loopback only, unless ``--host`` says otherwise.
Open ``ws://127.0.0.1:8765`` in Foxglove and import the layout
``ftc_tools/config/ftc_live_layout.json`` (:func:`layout_path`; diagnostics offsets of the 2-joint arm): joint positions
against the reference and the bounds, the torques, and the controller's mode
(the ``flags`` of its diagnostics). foxglove-sdk is optional: without it this
command exits 2 saying so. Exit code 0 on SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
import time

from ftc_msgs_py import names
from ftc_runtime.runner import NodeApp, run_node

__all__ = ["LiveView", "main", "layout_path", "DEFAULT_PORT", "NODE_NAME"]

NODE_NAME = "ftc_live_view"
DEFAULT_PORT = 8765


def layout_path() -> Path:
    """The Foxglove layout shipped with the package (positions, bounds, torques, mode)."""
    from ftc_msgs_py.paths import share_path

    return share_path("ftc_tools", "config", "ftc_live_layout.json")


class LiveView:
    """Raw subscriptions of one node forwarded to Foxglove channels (see the module doc)."""

    def __init__(self, node, server_context, topics):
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
            self._subs.append(node.create_subscription(
                message_class(type_name), topic, self._forwarder(topic, channel), profile, raw=True))

    def _forwarder(self, topic, channel):
        log, clock, counts = channel.log, time.time_ns, self.forwarded

        def forward(data):
            log(data, log_time=clock())
            counts[topic] += 1

        return forward


class _LiveApp(NodeApp):
    def __init__(self, node, view: LiveView, server):
        self.node, self.view, self.server = node, view, server

    def finish(self) -> int:
        self.server.stop()
        total = sum(self.view.forwarded.values())
        self.node.get_logger().info(f"live view stopped: {total} messages forwarded")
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
        node = rclpy.create_node(NODE_NAME, context=context, start_parameter_services=False)
        server_context = foxglove.Context()
        try:
            server = foxglove.start_server(name="ftc", host=opts.host, port=opts.port,
                                           context=server_context)
        except Exception as exc:  # noqa: BLE001 - a port in use, a bad host: say which
            node.get_logger().error(f"live view: cannot listen on {opts.host}:{opts.port}: {exc}")
            node.destroy_node()
            return 2
        view = LiveView(node, server_context, opts.topics)
        print(f"live view: ws://{opts.host}:{server.port} ({len(view.channels)} topics); "
              f"layout {layout_path()}", flush=True)
        return _LiveApp(node, view, server)

    return run_node(NODE_NAME, build, args=argv, slice_s=0.1)


if __name__ == "__main__":
    raise SystemExit(main())
