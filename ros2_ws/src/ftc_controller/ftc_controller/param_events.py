"""The full parameter set re-announced on ``/parameter_events`` whenever a new reader appears.

rclpy announces the declarations once, inside the node's constructor, before
DDS has matched any reader of ``/parameter_events``, so a recorder never
sees them. Re-announcing them (as ``new_parameters``) whenever the number of
readers grows puts the full initial set in every bag; the replay
(``ftc_tools.replay``) starts from it. (Moved as a block from the node.)
"""

from __future__ import annotations

__all__ = ["ParameterAnnouncer"]


class ParameterAnnouncer:
    """:meth:`tick` (the node's watch timer) publishes one ``ParameterEvent`` per new reader count."""

    def __init__(self, node):
        self.node = node
        self._announced_to = 0

    def tick(self) -> None:
        pub = getattr(self.node, "_parameter_event_publisher", None)
        if pub is None:
            return
        readers = pub.get_subscription_count()
        if readers <= self._announced_to:
            self._announced_to = min(self._announced_to, readers)
            return
        from rcl_interfaces.msg import ParameterEvent

        event = ParameterEvent()
        event.stamp = self.node.get_clock().now().to_msg()
        event.node = self.node.get_fully_qualified_name()
        event.new_parameters = [p.to_parameter_msg()
                                for p in self.node.get_parameters_by_prefix("").values()]
        pub.publish(event)
        self._announced_to = readers
