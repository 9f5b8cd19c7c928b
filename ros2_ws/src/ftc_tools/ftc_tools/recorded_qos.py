"""The QoS a bag player offers for a topic, from the offers recorded in the bag.

The topic's ``offered_qos_profiles`` (from ``metadata.yaml``, else the MCAP
channel metadata). As rosbag2's ``Rosbag2QoS::adapt_offer_to_recorded_offers``:
when every recorded publisher offered the same compatibility policies
(reliability, durability, deadline, liveliness and its lease) the first
offer is used, otherwise (or with no offer) rosbag2's default (reliable,
volatile, keep-last 10) with a warning. Unlike rosbag2, which resets the
history to keep-last 10, the recorded history depth is kept (history never
affects matching; keeping it keeps the original publisher's buffering).

A publisher's history is not announced by Fast DDS discovery, so a bag
recorded from the graph (rosbag2's, this project's recorder) holds
``history: unknown, depth: 0``. For such an offer on one of the system's
topics the player keeps the history that topic's publishers use
(``ftc_msgs_py.qos.publisher_profile``: keep-last 1000 for the 1 kHz topics),
else rosbag2's keep-last 10. Durations are read in Jazzy's form
(``RMW_DURATION_INFINITE`` ``{9223372036, 854775807}``) and in Foxy's
(``{2147483647, 4294967295}``), both meaning "infinite".
"""

from __future__ import annotations

from .play_options import PlayError

__all__ = ["qos_from_offers", "qos_text"]

_HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
_RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3,
                "best_available": 4}
_DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3,
               "best_available": 4}
_LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_node": 2, "manual_by_topic": 3,
               "unknown": 4, "best_available": 5}
_INFINITE = ((9223372036, 854775807), (2147483647, 4294967295))


def _policy(value, table: dict, key: str) -> int:
    if isinstance(value, bool):
        raise PlayError(f"QoS {key}: {value!r} is not a policy")
    if isinstance(value, int):
        return value
    text = str(value).strip().lower()
    if text not in table:
        raise PlayError(f"QoS {key}: unknown policy {value!r} (known: {', '.join(table)})")
    return table[text]


def _duration(value, key: str):
    """``{sec, nsec}`` -> ``(sec, nsec)`` or ``None`` for the infinite/unset value."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise PlayError(f"QoS {key}: expected {{sec, nsec}}, got {value!r}")
    sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
    if (sec, nsec) in _INFINITE or (sec, nsec) == (0, 0) or sec >= 0x7FFFFFFF:
        return None
    return sec, nsec


def _system_depth(topic: str | None) -> int:
    """The history depth the system's publishers of ``topic`` keep; 10 (rosbag2's) for others."""
    from ftc_msgs_py import names, qos

    if topic in names.TOPIC_TYPES:
        return int(qos.publisher_profile(topic).depth)
    return 10


def _compat(offer: dict) -> tuple:
    return (_policy(offer.get("reliability", "reliable"), _RELIABILITY, "reliability"),
            _policy(offer.get("durability", "volatile"), _DURABILITY, "durability"),
            _duration(offer.get("deadline"), "deadline"),
            _policy(offer.get("liveliness", "automatic"), _LIVELINESS, "liveliness"),
            _duration(offer.get("liveliness_lease_duration"), "liveliness_lease_duration"))


def qos_from_offers(offers, topic: str | None = None) -> tuple:
    """``(QoSProfile, note)`` for a topic's recorded offers (see the module doc).

    ``topic``: the topic's name, for the history of an offer whose history is unknown.

    ``note`` is empty when the recorded profile was used, else says why not.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    offers = [o for o in (offers or []) if isinstance(o, dict)]
    if not offers:
        return default, "no recorded QoS: rosbag2's default (reliable, volatile, keep_last 10)"
    compat = [_compat(o) for o in offers]
    if any(c != compat[0] for c in compat[1:]):
        return default, ("recorded publishers offered different QoS: rosbag2's default "
                         "(reliable, volatile, keep_last 10)")
    o = offers[0]
    rel, dur, deadline, live, lease = compat[0]
    history = _policy(o.get("history", "keep_last"), _HISTORY, "history")
    depth = int(o.get("depth", 10) or 10)
    if history not in (1, 2):
        history, depth = 1, _system_depth(topic)
    kw = dict(history=HistoryPolicy(history), depth=max(1, depth),
              reliability=ReliabilityPolicy(rel), durability=DurabilityPolicy(dur),
              liveliness=LivelinessPolicy(live),
              avoid_ros_namespace_conventions=bool(o.get("avoid_ros_namespace_conventions", False)))
    if deadline:
        kw["deadline"] = Duration(seconds=deadline[0], nanoseconds=deadline[1])
    if lease:
        kw["liveliness_lease_duration"] = Duration(seconds=lease[0], nanoseconds=lease[1])
    lifespan = _duration(o.get("lifespan"), "lifespan")
    if lifespan:
        kw["lifespan"] = Duration(seconds=lifespan[0], nanoseconds=lifespan[1])
    return QoSProfile(**kw), ""


def qos_text(q) -> str:
    return (f"{q.reliability.name.lower()}, {q.durability.name.lower()}, "
            f"{q.history.name.lower()} {q.depth}")
