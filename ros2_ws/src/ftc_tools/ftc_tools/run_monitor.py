"""The launcher's own node during a run, and the report of a run without a bag.

:class:`RunMonitor` (``start_system``): graph checks for the start-up, the
recorder's status, the controller's statistics, and the controller's
diagnostics as they arrive: steps, the latest step and the violations so far,
counted with ``arm_scenario.metrics.violation_masks`` (the criterion of the
summary's counts and intervals, so the live line and the summary agree).
With ``keep_all`` (``--no-record``) it keeps every diagnostics row, and
:func:`no_record_report` makes of them a report like ``analysis.analyze``'s (CE
with the rated torques the simulator's stats file names, as the bag's analysis).

:meth:`RunMonitor.foreign_publishers` names the nodes other than the
simulator that publish JointStates: rclpy 7.1.6 does not give a subscription
callback the publisher's GID (its message info holds ``source_timestamp``,
``received_timestamp``, ``publication_sequence_number`` and
``reception_sequence_number`` only), so the launcher cannot drop such states
per message; it names their nodes, live and in the summary.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ftc_msgs_py import names, qos
from ftc_msgs_py.layouts import FLAGS

__all__ = ["RunMonitor", "no_record_report"]

_ENGAGED = FLAGS["engaged"]


class RunMonitor:
    """The launcher's own node: graph checks, live diagnostics, progress."""

    def __init__(self, *, keep_all: bool):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from std_msgs.msg import Float64MultiArray

        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("ftc_launcher", context=self.context, start_parameter_services=False)
        self._raw: list[bytes] = []
        self._sub = self.node.create_subscription(
            Float64MultiArray, names.TOPIC_DIAGNOSTICS, self._raw.append,
            qos.recorder_profile(names.TOPIC_DIAGNOSTICS), raw=True)
        from std_msgs.msg import String

        self.recorder_status: dict | None = None
        self._status_sub = self.node.create_subscription(
            String, names.TOPIC_RECORDER_STATUS, self._on_status, qos.profile(names.TOPIC_RECORDER_STATUS))
        self.controller_stats: dict | None = None
        self._ctl_sub = self.node.create_subscription(
            String, names.TOPIC_CONTROLLER_STATS, self._on_controller_stats,
            qos.profile(names.TOPIC_CONTROLLER_STATS))
        self._triggers: dict = {}
        self.trigger_client(f"/{names.NODE_SIM}/start")      # the launcher's start signal
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._future = rclpy.task.Future()
        self.keep_all = keep_all
        self.dims = None
        self.rows: list[np.ndarray] = []
        self.count = 0
        self.violations = {"position": 0, "velocity": 0, "tracking": 0}
        self.last: dict | None = None
        self.first_at: float | None = None
        self.engaged_steps = 0

    def _on_status(self, msg) -> None:
        try:
            self.recorder_status = json.loads(msg.data)
        except ValueError:
            pass

    def _on_controller_stats(self, msg) -> None:
        try:
            stats = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(stats, dict) and not (self.controller_stats or {}).get("final"):
            self.controller_stats = stats

    def diagnostics_matched(self) -> bool:
        """Our own diagnostics subscription has matched the controller (``--no-record``)."""
        return self._sub.get_publisher_count() > 0

    def recorder_matched(self, topics) -> bool:
        """The recorder reports at least one matched publisher on every topic of ``topics``."""
        st = self.recorder_status or {}
        matched = st.get("matched") or {}
        return all(matched.get(t, 0) > 0 for t in topics)

    def trigger_client(self, service: str):
        """The ``std_srvs/Trigger`` client of ``service``, made once and kept.

        Made ahead of its call (``__init__`` makes the simulator's ``~/start``): rmw_fastrtps
        drops a response to a client reader the service has not matched yet
        (ros2/rmw_fastrtps#390, #467), and a client made just before its call raced that.
        """
        from std_srvs.srv import Trigger

        client = self._triggers.get(service)
        if client is None:
            client = self._triggers[service] = self.node.create_client(Trigger, service)
        return client

    def call_trigger(self, service: str, timeout: float = 5.0) -> str | None:
        """Call a ``std_srvs/Trigger`` service if it exists: ``ok: ...``, ``refused: ...``, ``no answer
        within ... s``, or None if it is absent."""
        from std_srvs.srv import Trigger

        names_types = dict(self.node.get_service_names_and_types())
        if service not in names_types:
            return None
        client = self.trigger_client(service)
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(Trigger.Request())
        t0 = time.monotonic()
        while not future.done() and time.monotonic() - t0 < timeout:
            self.executor.spin_until_future_complete(future, timeout_sec=0.1)
        if not future.done():       # the caller may call again (~/start: "already started")
            return f"no answer within {timeout:g} s"
        res = future.result()
        return f"{'ok' if res.success else 'refused'}: {res.message}"

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            self.executor.spin_until_future_complete(self._future, timeout_sec=min(left, 0.1))
        self._digest()

    def _digest(self) -> None:
        """Decode what arrived: counts, violations so far, the latest step."""
        if not self._raw:
            return
        from arm_scenario.metrics import violation_masks

        from ftc_msgs_py import cdr

        batch, self._raw[:] = list(self._raw), []
        rows = []
        for b in batch:
            try:
                dims, _off, data = cdr.decode_float64_multiarray(b)
            except cdr.CdrError:
                continue
            if self.dims is None:
                self.dims = dims
                self.first_at = time.monotonic()
            if dims != self.dims:
                continue
            rows.append(data)
        if not rows:
            return
        block = np.vstack(rows)
        self.count += block.shape[0]
        f = {label: block[:, stride:stride + size] for label, size, stride in self.dims}
        if all(k in f for k in ("q", "dq")) and ("tau" in f or "tau_cmd" in f):
            for name, (bad, _below, _above) in violation_masks(f).items():
                self.violations[name] += int(np.sum(bad))
        if "flags" in f:
            flags = np.nan_to_num(f["flags"][:, 0]).astype(np.int64)
            self.engaged_steps += int(np.count_nonzero(flags & _ENGAGED))
        self.last = {k: v[-1] for k, v in f.items()}
        if self.keep_all:
            self.rows.append(block)

    def has(self, topic: str, node: str, kind: str) -> bool:
        infos = (self.node.get_publishers_info_by_topic(topic) if kind == "pub"
                 else self.node.get_subscriptions_info_by_topic(topic))
        return any(i.node_name == node for i in infos)

    def foreign_publishers(self, topic: str = names.TOPIC_JOINT_STATES) -> list[str]:
        """Nodes other than the simulator with a publisher on ``topic`` (from the graph)."""
        infos = self.node.get_publishers_info_by_topic(topic)
        return sorted({(i.node_namespace.rstrip("/") + "/" + i.node_name) for i in infos
                       if i.node_name != names.NODE_SIM})

    def trace(self) -> dict:
        """The trace of every diagnostics message received (``--no-record``)."""
        from . import bag_reader

        if not self.rows or self.dims is None:
            return {}
        data = bag_reader.TopicData(names.TOPIC_DIAGNOSTICS, names.TOPIC_TYPES[names.TOPIC_DIAGNOSTICS],
                                    np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                                    {"dims": self.dims, "data": np.vstack(self.rows)})
        return bag_reader.trace_from_diagnostics(data)

    def close(self) -> None:
        import rclpy

        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)


def no_record_report(monitor: RunMonitor, sim_stats_file, *, preset=None) -> dict:
    """A report like ``analysis.analyze`` from the live diagnostics and the simulator's stats file."""
    from arm_scenario.metrics import summarize

    from . import analysis
    from .run_record import rated_torques_of

    trace = monitor.trace()
    try:
        sim = json.loads(Path(sim_stats_file).read_text())
    except (OSError, ValueError):
        sim = {}
    if not isinstance(sim, dict):
        sim = {}
    rated, rated_source = (rated_torques_of(sim, trace["q"].shape[-1]) if trace else (None, None))
    lat = sim.get("answer_latency_us") or {}
    loop = {"rate_hz": sim.get("rate_hz"), "sim_rate_hz": sim.get("target_rate_hz"),
            "realtime_factor": sim.get("realtime_factor"), "late_steps": sim.get("late_steps"),
            "latency_us": {"p50": lat.get("p50"), "p99": lat.get("p99"), "max": lat.get("max")},
            "latency_source": "the simulator's answer latency, no bag",
            "dropped": sim.get("dropped"), "unanswered": sim.get("stale_steps"),
            "joint_states": sim.get("steps"), "sim_stats": sim or None, "missing_steps": None,
            "controller_stats": monitor.controller_stats}
    ctl = monitor.controller_stats or {}
    if "stepped" in ctl:
        # the controller sends diagnostics for every state it steps or waits on
        sent = int(ctl.get("stepped", 0)) + int(ctl.get("not_engaged", 0))
        loop["diagnostics_missed"] = max(0, sent - monitor.count)
    return {"bag": None, "truncated": False, "damage": [], "metadata": "none", "topics": {},
            "metrics": summarize(trace, tau_rated=rated) if trace else None,
            "tau_rated": None if rated is None else list(rated), "tau_rated_source": rated_source,
            "violations": analysis.violation_intervals(trace) if trace else {},
            "loop": loop, "parameters": [], "retunes": [], "law": None, "preset": preset,
            "clock": sim.get("clock"), "_trace": trace, "trace_steps": int(trace["t"].size) if trace else 0}
