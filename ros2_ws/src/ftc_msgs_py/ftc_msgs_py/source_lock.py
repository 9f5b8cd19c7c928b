"""Follow one publisher of a topic: the source lock of the controller (issue 15) and the live monitor.

A subscriber that must act on one publisher only (the controller on
``/joint_states``; the launcher's live monitor on the arm's states) keeps a
:class:`SourceLock`: the first source it hears is followed; a state from any
other source is refused (counted per source, :attr:`SourceLock.dropped`)
until the followed one has been silent for ``timeout`` seconds (it is gone:
a simulator that was restarted as a new process), and then the next source
heard is followed (:attr:`SourceLock.switches`).

What identifies a source. DDS knows each writer's GID, but rclpy 7.1.6 does
not hand it to a callback: its message info holds only ``source_timestamp``,
``received_timestamp``, ``publication_sequence_number`` and
``reception_sequence_number`` (measured: a ``(msg, info)`` subscription under
the ``SingleThreadedExecutor``), and the ``EventsExecutor`` the nodes run
fails on a ``(msg, info)`` callback (``SystemError: null argument to internal
routine``). So the key is what the message carries: the simulator writes
a source id, unique per process, into the ``header.frame_id`` of its
``JointState`` (:func:`source_id`; ``ftc_msgs_py.cdr.JointStateReader.source``
reads it from the bytes). Any hashable key works (a GID once rclpy gives
it). A publisher that sends the same ``frame_id`` as the followed one (a
robot driver's empty one, say) cannot be told apart from it.

Pure Python, no ROS.
"""

from __future__ import annotations

import os
import time

__all__ = ["SourceLock", "source_id", "source_name"]


def source_id(node_name: str) -> str:
    """A source id for ``header.frame_id``: the node's name, its pid and its start time (unique per process)."""
    return f"{node_name}/{os.getpid()}/{time.time_ns() & 0xFFFFFFFF:08x}"


def source_name(key) -> str:
    """The key as text for a log line (bytes decoded; the empty id named)."""
    if isinstance(key, (bytes, bytearray)):
        key = bytes(key).decode("utf-8", "replace")
    return repr(key) if key else "'' (no source id)"


class SourceLock:
    """Follow one source (module doc): :meth:`admit` per message, True for the followed one.

    ``timeout`` [s]: the followed source is gone after this long without a
    message (wall clock, the caller's ``now``); then the next source heard is
    followed.
    """

    def __init__(self, timeout: float):
        self.timeout = float(timeout)
        self.followed = None
        self._seen = None           # wall time of the followed source's last message
        self._any = False
        self.dropped: dict = {}     # source -> messages refused
        self.switches = 0           # times a new source was followed after the old one was gone
        self.last_refused = None    # the source of the latest refused message

    def admit(self, source, now: float) -> bool:
        """Whether a message from ``source`` at wall time ``now`` [s] is from the followed source."""
        if source == self.followed and self._any:
            self._seen = now
            return True
        if not self._any or now - self._seen > self.timeout:
            if self._any:
                self.switches += 1
            self.followed, self._seen, self._any = source, now, True
            return True
        self.dropped[source] = self.dropped.get(source, 0) + 1
        self.last_refused = source
        return False

    def stats(self) -> dict:
        """JSON-ready: the followed source, the refused messages per source, the switches."""
        return {"followed": None if not self._any else source_name(self.followed),
                "dropped": {source_name(k): v for k, v in self.dropped.items()}, "switches": self.switches}
