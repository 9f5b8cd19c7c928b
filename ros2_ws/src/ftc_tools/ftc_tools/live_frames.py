"""The live view's frames: the arm's link transforms from its URDF and its joint states.

What robot_state_publisher does for ``/tf``, for Foxglove's 3D panel and without
tf2: :class:`LiveFrames` takes the URDF of ``/robot_description`` (the simulator's,
reliable and transient local) and the latest ``/joint_states`` message, and logs
one ``foxglove.FrameTransforms`` (parent link -> child link for every URDF joint,
:class:`arm_scenario.kinematics.KinematicTree`; fixed joints too) on the channel
``/tf``. The 3D panel draws the arm from the URDF, which the live view forwards on
``/robot_description``, placed by these frames (layout ``ftc_live_layout.json``).

Nothing of this runs on the 1 kHz loop of the nodes, nor per message here: the
JointState forwarder of :class:`ftc_tools.live_view.LiveView` only keeps a
reference to the latest raw message (:meth:`LiveFrames.on_joint_state`); a timer
of the live view's node calls :meth:`LiveFrames.tick` ``rate_hz`` times a second
(default 30), which decodes that one message and logs the frames, when it is
new, and once a second otherwise (so a viewer that connects late, or after the
run, still gets the arm). Joints the message does not name, and non-finite
positions, are at 0. The frames carry the wall-clock time they were computed at,
the live view's log time (the JointState's sim time is in ``/joint_states``).

A URDF that gives no tree is refused with its reason (logged) and the previous
tree kept; a JointState that does not decode is skipped. Foxglove channels keep
no history, so the URDF is logged again to every subscriber when a client
subscribes to ``/robot_description`` (:meth:`LiveFrames.on_subscribe`).
"""

from __future__ import annotations

import time

from arm_scenario.kinematics import KinematicTree
from ftc_msgs_py import cdr, names

__all__ = ["LiveFrames", "TF_TOPIC", "DEFAULT_RATE_HZ", "KEEPALIVE_S", "MAX_DESCRIPTION_CHARS"]

#: The Foxglove channel of the frames (a Foxglove channel of this view, not a ROS topic).
TF_TOPIC = "/tf"
DEFAULT_RATE_HZ = 30.0
#: Frames go out at least this often with no new joint state (late viewers).
KEEPALIVE_S = 1.0
#: Longest URDF text taken (pybullet_data's ``kuka_iiwa/model.urdf`` has about 10 k characters).
MAX_DESCRIPTION_CHARS = 8 << 20


class LiveFrames:
    """URDF + latest JointState -> ``foxglove.FrameTransforms`` on ``/tf`` (module doc).

    Parameters
    ----------
    context : foxglove.Context
        The server's context: the channels are made in it.
    log : callable, optional
        ``log(text)`` for a refused description (default: nothing).
    """

    def __init__(self, context, *, log=None):
        import foxglove
        from foxglove.channels import FrameTransformsChannel

        from . import msgdefs

        self._log = log or (lambda _text: None)
        self.tf_channel = FrameTransformsChannel(TF_TOPIC, context=context)
        type_name = names.ROBOT_DESCRIPTION_TYPE
        schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                 data=msgdefs.message_definition(type_name).encode("utf-8"))
        self.description_channel = foxglove.Channel(names.TOPIC_ROBOT_DESCRIPTION, schema=schema,
                                                    message_encoding="cdr", context=context)
        self.tree: KinematicTree | None = None
        self.description: bytes | None = None   # the raw std_msgs/String the tree came from
        self.latest: bytes | None = None        # the latest raw JointState
        self._used: bytes | None = None         # the JointState the last frames came from
        self._last_ns: int | None = None
        self.published = 0
        self.refused = 0

    # -- inputs -----------------------------------------------------------------------------------
    def on_description(self, raw: bytes) -> bool:
        """A ``/robot_description`` message (raw CDR): the tree from it; False when refused."""
        try:
            text = cdr.decode_string(raw)
            if len(text) > MAX_DESCRIPTION_CHARS:
                raise ValueError(f"{len(text)} characters, at most {MAX_DESCRIPTION_CHARS}")
            tree = KinematicTree(text)
        except (cdr.CdrError, ValueError) as exc:
            self.refused += 1
            self._log(f"live view: {names.TOPIC_ROBOT_DESCRIPTION} refused, no frames from it: {exc}")
            return False
        self.tree, self.description, self._used = tree, bytes(raw), None
        self.description_channel.log(self.description, log_time=time.time_ns())
        return True

    def on_joint_state(self, raw: bytes) -> None:
        """The latest ``/joint_states`` message (raw CDR): kept, not decoded."""
        self.latest = raw

    def on_subscribe(self, topic: str) -> None:
        """A client subscribed to ``topic``: the URDF again for ``/robot_description``."""
        if topic == names.TOPIC_ROBOT_DESCRIPTION and self.description is not None:
            self.description_channel.log(self.description, log_time=time.time_ns())

    # -- output -----------------------------------------------------------------------------------
    def tick(self, now_ns: int | None = None) -> bool:
        """Log the frames if a new joint state came, or ``KEEPALIVE_S`` passed; True when logged."""
        if self.tree is None:
            return False
        now_ns = time.time_ns() if now_ns is None else int(now_ns)
        raw = self.latest
        fresh = raw is not None and raw is not self._used
        if not fresh and self._last_ns is not None and now_ns - self._last_ns < KEEPALIVE_S * 1e9:
            return False
        positions = {}
        if raw is not None:
            try:
                _sec, _nsec, joint_names, position, _v, _e = cdr.decode_joint_state(raw)
                positions = dict(zip(joint_names, position.tolist()))
            except cdr.CdrError:
                positions = {}
        self._used, self._last_ns = raw, now_ns
        self.tf_channel.log(self.message(positions, now_ns), log_time=now_ns)
        self.published += 1
        return True

    def message(self, positions: dict, stamp_ns: int):
        """The ``foxglove.FrameTransforms`` of the tree at ``positions``, stamped ``stamp_ns``."""
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = Timestamp(sec=sec, nsec=nsec)
        return FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=t.parent, child_frame_id=t.child,
                           translation=Vector3(x=t.translation[0], y=t.translation[1], z=t.translation[2]),
                           rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2],
                                               w=t.rotation[3]))
            for t in self.tree.transforms(positions)])
