"""Proof of the system: benchmarks, soak runs and the harness the fault tests use.

- :mod:`.procs`: the simulator, controller and recorder as real child
  processes (logs, signals, SIGKILL), a domain of their own, and
  :class:`~.procs.ProcessMeter` (CPU share and RSS per process, psutil);
- :mod:`.probe`: :class:`~.probe.SystemProbe`, an rclpy node in a context
  of its own that records every JointState, command, diagnostics and stats
  message of a running system and injects messages into it;
- :mod:`.measure`: the figures of ``scripts/bench.py`` (controller step
  time, offline runs, the closed loop, lockstep, recorder throughput and
  the bare ping-pong floor) and :func:`~.measure.machine_info`;
- :mod:`.flood`: the publisher process of the recorder throughput test;
- :mod:`.report`: the table printed at the end of a bench or soak run;
- :mod:`.soak`: the long realtime run of ``studies/soak.py``;
- :mod:`.queue_depth`: an experiment, the controller's JointState queue depth
  against the loop's latency.

Nothing here is imported by the nodes themselves.
"""

__all__ = ["procs", "probe", "measure", "flood", "report", "soak", "queue_depth"]
