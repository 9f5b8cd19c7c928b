"""Proof of the system: benchmarks, soak runs and the harness the system tests use.

- :mod:`.procs`: the simulator, controller and recorder as real child
  processes (logs, signals, SIGKILL), a domain of their own, and
  :class:`~.procs.ProcessMeter`, the one CPU meter (CPU share and RSS per
  process, psutil);
- :mod:`.probe`: :class:`~.probe.SystemProbe`, an rclpy node in a context
  of its own that records every JointState, command, diagnostics and stats
  message of a running system and injects messages into it;
- :mod:`.run`: what ``scripts/bench.py`` runs (the parts, the JSON keys);
- :mod:`.measure`: its figures (controller step time, offline runs, the
  closed loop, lockstep, recorder throughput and the bare ping-pong floor)
  and :func:`~.measure.machine_info`;
- :mod:`.controller_step`: the controller node's callback timed in process;
- :mod:`.simulator`: the simulator node alone and in lockstep against an
  echo controller;
- :mod:`.thread_cpu`: CPU per thread of both nodes (``/proc``);
- :mod:`.pingpong`: the bare rclpy ping-pong between two processes (the floor);
- :mod:`.spin_cost`, :mod:`.callback_cost`: executor and callback costs;
- :mod:`.flood`: the publisher process of the recorder throughput test;
- :mod:`.report`: the table printed at the end of a bench or soak run;
- :mod:`.soak`: the long realtime run of ``python -m studies.soak``;
- :mod:`.queue_depth`: an experiment, the controller's JointState queue depth
  against the loop's latency.

Nothing under ``ros2_ws/src`` imports this (``studies/test/test_layering.py``).
"""

__all__ = ["procs", "probe", "run", "measure", "controller_step", "simulator", "thread_cpu",
           "pingpong", "spin_cost", "callback_cost", "flood", "report", "soak", "queue_depth"]
