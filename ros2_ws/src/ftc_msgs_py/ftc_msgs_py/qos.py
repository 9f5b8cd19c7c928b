"""QoS of every topic, as rclpy profiles and as rosbag2 writes them in bags.

Choices (measured in shared/dds/README.md and by scripts/bench.py):

- joint states and commands are RELIABLE, KEEP_LAST 10, VOLATILE: over shared
  memory reliability costs little latency, lockstep needs every command, and
  the recorder must see every message. A BEST_EFFORT subscriber (as
  ros2_control's own tools use) still matches a RELIABLE publisher.
- ``/clock`` is published RELIABLE depth 1 and so matches rclpy's
  ``use_sim_time`` subscription (BEST_EFFORT depth 1).
- diagnostics and stats: RELIABLE, KEEP_LAST 100.
- the recorder subscribes everything RELIABLE with a deep queue.
- a node that ends waits, bounded, until its reliable readers have acknowledged
  what it published (:func:`wait_for_acks`): a writer's history dies with its
  process, and with it what a starved recorder had not received yet.
"""

from __future__ import annotations

import time

from . import names

__all__ = ["CONTROL_DEPTH", "profile", "publisher_profile", "recorder_profile", "bag_qos_dicts",
           "PUBLISHER_HISTORY_DEPTH", "latest_profile", "drained_profile", "DRAINED_DEPTH",
           "FINAL_ACK_TIMEOUT_S", "wait_for_acks", "unacked_text", "robot_description_profile"]

CONTROL_DEPTH = 10
_DEPTHS = {
    names.TOPIC_JOINT_STATES: CONTROL_DEPTH,
    names.TOPIC_COMMANDS: CONTROL_DEPTH,
    names.TOPIC_CLOCK: 1,
    names.TOPIC_DIAGNOSTICS: 100,
    names.TOPIC_PARAMETER_EVENTS: 1000,
    names.TOPIC_SIM_STATS: 100,
    names.TOPIC_CONTROLLER_STATS: 100,
}
RECORDER_DEPTH = 5000


def profile(topic: str):
    """The rclpy ``QoSProfile`` publishers and subscribers of ``topic`` use."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=_DEPTHS.get(topic, 10),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def robot_description_profile():
    """The profile of ``/robot_description`` (publisher and subscriber): reliable, transient
    local, depth 1, as robot_state_publisher offers it (a late joiner gets the URDF)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: History a publisher of a 1 kHz topic keeps for reliable repair: 1 s. A subscriber that
#: stalls (a recorder starved of CPU on a loaded machine) gets every message it missed
#: re-sent from this history; with ``profile``'s depth of 10 a 0.5 s stall of the
#: recorder lost 422 of 5000 messages per topic, with 1000 none (ftc_tools
#: test_recorder: a frozen recorder loses nothing).
PUBLISHER_HISTORY_DEPTH = 1000
_HIGH_RATE = (names.TOPIC_JOINT_STATES, names.TOPIC_COMMANDS, names.TOPIC_CLOCK,
              names.TOPIC_DIAGNOSTICS)


def publisher_profile(topic: str):
    """The profile for a *publisher* of ``topic``: ``profile(topic)`` with a deep history.

    Subscribers keep ``profile``'s shallow queue (a late controller answers the
    newest state, it does not work through a backlog); a KEEP_LAST writer never
    blocks, so the deep history costs only memory and lets every reliable
    reader that fell behind catch up.
    """
    p = profile(topic)
    if topic in _HIGH_RATE:
        p.depth = max(p.depth, PUBLISHER_HISTORY_DEPTH)
    return p


def latest_profile(topic: str):
    """A *control input* subscription: ``profile(topic)`` with depth 1, the newest sample wins.

    A controller starved for a few milliseconds must answer the newest
    JointState, not work through a backlog of old ones. Measured with
    ``python -m studies.bench.queue_depth --repeats 3`` (docs/benchmarks.md):
    depth 10 gave a standing backlog, paired latency p99 11-14 ms and bounds
    violated in 57-89 % of the steps; depth 1 gave p99 2-4 ms.
    """
    p = profile(topic)
    p.depth = 1
    return p


#: Depth of the controller's ``/joint_states`` queue, drained at each callback
#: (:func:`drained_profile`)
DRAINED_DEPTH = 4


def drained_profile(topic: str, depth: int = DRAINED_DEPTH):
    """A *control input* subscription read to its end at each callback: ``profile(topic)``, ``depth`` deep.

    The newest sample still wins (:func:`latest_profile`): the callback takes
    every sample queued behind the one it was given and answers the newest from
    the source it follows (``ftc_controller.node``). The queue is deeper than 1
    because KEEP_LAST counts samples per *instance*, and ``JointState`` has no
    key: every writer of the topic shares the same slots. At depth 1 a foreign
    publisher's message that arrived between a state of the followed simulator
    and its take evicted that state (issue 15: 98.94 % of the simulator's
    states answered beside a foreign publisher, ``scripts/fault_campaign.py
    --faults foreign``); at depth ``n`` a followed state survives ``n - 1``
    foreign messages that arrive before its take.
    """
    p = profile(topic)
    p.depth = int(depth)
    return p


def recorder_profile(topic: str):
    """The recorder's subscription profile: reliable, deep, never dropping at 1 kHz."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORDER_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def bag_qos_dicts(topic: str) -> list[dict]:
    """One ``offered_qos_profiles`` entry for ``topic`` made from ``profile(topic)``, in rosbag2 Jazzy's form.

    For bags written without a graph (tests, synthetic bags); the recorder
    records what each publisher offers, from the graph. The keys and value
    forms are those of rosbag2's YAML QoS encoding: enums as lower-case
    names, durations as ``{sec, nsec}`` with Jazzy's infinite value
    ``RMW_DURATION_INFINITE`` (9223372036, 854775807).
    """
    infinite = {"sec": 9223372036, "nsec": 854775807}
    return [{
        "history": "keep_last",
        "depth": _DEPTHS.get(topic, 10),
        "reliability": "reliable",
        "durability": "volatile",
        "deadline": dict(infinite),
        "lifespan": dict(infinite),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite),
        "avoid_ros_namespace_conventions": False,
    }]


#: How long a node that is ending waits for its reliable readers to acknowledge what it
#: published (:func:`wait_for_acks`). A recorder starved on a loaded machine was seen 0.7 s
#: (699 states) behind a lockstep simulator when it ended; a reader acknowledges, or asks
#: for what it lacks, at the writer's next heartbeat: every 100 ms under the project's
#: Fast DDS profile (ftc_msgs_py.dds), every 3 s without it (then this wait took ~2.9 s at
#: every normal end). A reader that is gone but not yet dropped by discovery costs the
#: whole wait.
FINAL_ACK_TIMEOUT_S = 5.0


def wait_for_acks(publishers: dict, timeout: float = FINAL_ACK_TIMEOUT_S) -> list[str]:
    """Before a node ends: wait until every matched reliable reader has acknowledged every
    sample of ``publishers`` (``{topic: rclpy Publisher}``), all within one ``timeout`` [s].

    A writer's history lives in its process: what a reader that fell behind (a starved
    recorder) has not yet received is lost once the publishing process exits, reliable or
    not. Returns the topics not acknowledged in time (a reader starved for longer, or one
    that is gone but not yet noticed by discovery), for the caller to say.
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout
    late = []
    for topic, pub in publishers.items():
        try:
            ok = pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
        except Exception:  # noqa: BLE001 - the context may be going away: nothing to wait for
            ok = True
        if not ok:
            late.append(topic)
    return late


def unacked_text(late: list[str], timeout: float = FINAL_ACK_TIMEOUT_S) -> str:
    """The warning a node logs when :func:`wait_for_acks` returned ``late`` topics."""
    return (f"not every reader acknowledged the last messages on {', '.join(late)} within "
            f"{timeout:g} s: a reader starved that long, or gone, may lack the end of the run")
