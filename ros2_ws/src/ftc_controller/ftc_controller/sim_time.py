"""The controller's ROS clock under ``use_sim_time``: where it reads sim time from.

``sim_time_source`` (a parameter of the controller):

- ``joint_states`` (the default): the clock is set to the stamp of the
  latest state (:meth:`SimTimeSource.sync`, called by the node's 10 Hz watch
  timer and before each parameter request), with no ``/clock`` subscription;
- ``clock``: ``/clock`` is subscribed, serialised, and its stamp read from
  the CDR bytes (``ftc_msgs_py.cdr.read_clock``).

It owns rclpy's ``TimeSource`` subscription of ``/clock`` (rclpy 7.1.6
internals; without them rclpy's own subscription stays: the ``clock``
behaviour).
"""

from __future__ import annotations

from ftc_msgs_py.cdr import read_clock

__all__ = ["SimTimeSource"]


class SimTimeSource:
    """The sim-time handling of one controller node (see the module doc).

    ``node``: the rclpy node (before its parameters are declared);
    ``source()``: the accepted ``sim_time_source`` (``None`` while the
    parameters are being declared); ``last_t()``: the stamp [s] of the
    latest state stepped on, or ``None``.
    """

    def __init__(self, node, source, last_t):
        self._node = node
        self._source = source
        self._last_t = last_t
        self._ros_time = None
        self._take_over_clock_topic()

    def _take_over_clock_topic(self) -> None:
        """Own rclpy's ``TimeSource`` subscription of ``/clock`` (see :meth:`apply`).

        With ``use_sim_time`` rclpy subscribes ``/clock`` (1 kHz from the
        simulator) with a callback that builds the Python ``Clock`` message,
        then a ``Time``, then sets every attached clock: about 12 % of the
        node's per-cycle CPU in ``ftc_tools.bench.callback_cost``, and a second
        wake-up of the node per step. Here the time source's subscribe method
        is replaced on this instance by one that subscribes only when
        ``sim_time_source`` is ``clock``, and then ``raw=True``, reading the
        stamp from the CDR bytes (:meth:`_on_clock_raw`; same topic, QoS and
        effect as rclpy's). Toggling ``use_sim_time`` keeps working through
        rclpy's own setter, which calls it. rclpy internals (7.1.6): if they
        are not there, rclpy's subscription stays (the ``clock`` behaviour).
        """
        ts = getattr(self._node, "_time_source", None)
        if ts is None or not all(hasattr(ts, a) for a in (
                "_clock_sub", "_associated_clocks", "_last_time_set", "_subscribe_to_clock_topic",
                "ros_time_is_active")):
            return
        from rclpy.clock import ClockType
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.time import Time
        from rclpy.time_source import CLOCK_TOPIC
        from rosgraph_msgs.msg import Clock as ClockMsg

        self._ros_time = (Time, ClockType.ROS_TIME, ClockMsg, ts)

        def subscribe_raw():
            if ts._clock_sub is None and self._source() == "clock":
                ts._clock_sub = self._node.create_subscription(
                    ClockMsg, CLOCK_TOPIC, self._on_clock_raw,
                    QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)

        ts._subscribe_to_clock_topic = subscribe_raw
        if ts._clock_sub is not None:                   # use_sim_time already: drop rclpy's
            self._node.destroy_subscription(ts._clock_sub)
            ts._clock_sub = None
            subscribe_raw()

    def apply(self) -> None:
        """Subscribe ``/clock`` or not, as ``use_sim_time`` and ``sim_time_source`` say."""
        if self._ros_time is None:
            return
        ts = self._ros_time[3]
        if self._source() == "clock":
            if ts.ros_time_is_active:
                ts._subscribe_to_clock_topic()
            return
        if ts._clock_sub is not None:
            self._node.destroy_subscription(ts._clock_sub)
            ts._clock_sub = None
        self.sync()

    def sync(self) -> None:
        """``sim_time_source: joint_states``: set the ROS clock to the latest state's stamp.

        Called by the 10 Hz watch timer and by the parameter gate before every
        request (not per step: a ``Time`` and the override cost microseconds
        of the 50 us step budget), so the clock lags the states by at most
        0.1 s between those and a ``ParameterEvent`` (stamped by rclpy from
        this clock) carries the sim time of the last state the node stepped
        on. Set whether or not ``use_sim_time`` is on (without it the clock
        reads the system time and ignores the override), so turning it on
        reads the last state's time at once. Before the first state the
        clock reads 0, rclpy's "not set yet".
        """
        if self._ros_time is None or self._source() != "joint_states":
            return
        t = self._last_t()
        if t is None:
            return
        self._set_ros_time(0, round(t * 1e9))

    def _on_clock_raw(self, raw: bytes) -> None:
        """``TimeSource.clock_callback`` on the serialised ``rosgraph_msgs/Clock``."""
        stamp = read_clock(raw)
        if stamp is None:                               # another encoding: let rclpy read it
            from rclpy.serialization import deserialize_message

            clock = deserialize_message(raw, self._ros_time[2]).clock
            stamp = clock.sec, clock.nanosec
        sec, nanosec = stamp
        self._set_ros_time(sec, nanosec)

    def _set_ros_time(self, sec: int, nanosec: int) -> None:
        """What rclpy's ``TimeSource.clock_callback`` does with a time: every attached clock reads it."""
        Time, ros_time, _msg_type, ts = self._ros_time
        t = Time(seconds=sec, nanoseconds=nanosec, clock_type=ros_time)
        ts._last_time_set = t
        for clock in ts._associated_clocks:
            clock.set_ros_time_override(t)
