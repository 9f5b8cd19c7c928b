"""One realtime run through ROS with one fault injected at a given phase, judged on the simulator's clock.

Per run, in a ROS domain of its own (``studies.bench.procs.system_env``): the controller
(``python -m ftc_controller.node``) and the simulator (``python -m arm_sim.node``, clock
``realtime``, ``duration`` sim seconds, then it ends by itself), both configured from the
scenario as ``scripts/start_system.py`` configures them, and a probe node in this process
(``studies.bench.probe.SystemProbe``: states and the nodes' stats; no commands: a probe that
also took the 1 kHz commands fell seconds behind under load; its Fast DDS threads at
``SCHED_FIFO`` :data:`PROBE_DDS_PRIORITY`, below the nodes'). Once the simulator's clock --
the newest state's stamp plus the wall time since its DDS source timestamp -- reaches
``phase``, the fault (``studies.fault_campaign.faults``) is injected; its start and end,
taken on the wall clock around the signals and messages, become simulator
times through the states' DDS source timestamps (:func:`.judge.sim_time_at`). When the
simulator has ended its run (it waits until every reliable reader has every state), the run
(and this probe has taken the last one) is judged (:func:`.judge.judge`) and the controller's counters are read from its stats topic;
its supervisor transitions come from its log (``supervisor: t=...: a -> b (reason: ...)``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import time
from pathlib import Path

from ftc_msgs_py import names
from studies.bench import procs
from studies.bench.probe import SystemProbe

from .faults import Fault
from .judge import Trace, judge, sim_time_at, trace_of

__all__ = ["run_fault", "transitions_of", "FOREIGN_STATE", "PROBE_DDS_PRIORITY"]

#: SCHED_FIFO priority of the probe's Fast DDS threads: below the nodes' (50, their
#: ``realtime_priority``), above the normal scheduling of the machine's other load
PROBE_DDS_PRIORITY = 10
#: what the foreign publisher sends: stamp 0, ``(position, velocity)`` far out of every bound
FOREIGN_STATE = ([3.0, -3.0], [9.0, -9.0])
_TRANSITION = re.compile(r"supervisor: t=(?P<t>-?[\d.]+): (?P<src>\w+) -> (?P<dst>\w+) \((?P<reason>\w+)")
#: simulator statistics copied into a run's result (``arm_sim.stats``)
_SIM_STATS = ("rate_hz", "late_pct", "resyncs", "stale_steps", "timeout_episodes", "timed_out_steps")
#: controller counters copied into a run's result (``ControlLoop.stats``)
_COUNTERS = ("received", "stepped", "foreign", "restarts", "not_engaged", "stale_events", "engagements",
             "violations", "saturations", "funnel_replans", "param_changes")


def transitions_of(log: str) -> list[dict]:
    """The supervisor transitions the controller logged: ``{t, src, dst, reason}`` in order."""
    return [{"t": float(m["t"]), "src": m["src"], "dst": m["dst"], "reason": m["reason"]}
            for m in _TRANSITION.finditer(log)]


def _inject(fault: Fault, *, ctl, sim, probe, client, rate_hz: float) -> tuple[float, float, dict]:
    """Do ``fault``; ``(wall start, wall end, details)`` (``time.time()`` seconds)."""
    info: dict = {}
    if fault.kind in ("stall", "sim_stop"):
        target = ctl if fault.kind == "stall" else sim
        length = fault.seconds(rate_hz)
        w0 = time.time()
        target.send(signal.SIGSTOP)
        time.sleep(length)
        target.send(signal.SIGCONT)
        w1 = time.time()
        info["stopped_s"] = round(w1 - w0, 4)   # the stop as it happened (a sleep overshoots under load)
        return w0, w1, info
    if fault.kind == "foreign":
        w0 = time.time()
        sent = 0
        while time.time() < w0 + fault.length:
            probe.send_state(0.0, *FOREIGN_STATE)
            sent += 1
            time.sleep(0.001)
        info["foreign_sent"] = sent
        return w0, time.time(), info
    if fault.kind == "retune":
        from rcl_interfaces.msg import Parameter

        from ftc_tools.param_client import python_to_parameter_value

        w0 = time.time()
        [res] = client.set(names.NODE_CONTROLLER, [Parameter(name="k2", value=python_to_parameter_value(
            float(fault.value)))])
        info.update(set_successful=bool(res.successful), set_reason=res.reason)
        return w0, time.time(), info
    now = time.time()
    return now, now, info


def _probe_dds_fifo() -> int:
    """This process's Fast DDS threads (the probe's reception) to ``SCHED_FIFO`` :data:`PROBE_DDS_PRIORITY`;
    how many are so now (0 where the OS refuses).

    Measured: at load average 4-7 the probe, at normal scheduling, took 16-70 % of a 12 s
    run's states -- its reception thread starved, the shared-memory port overflowed and the
    writer's 1 s history had moved on before the repair (gaps of 3-60 states from t = 1.3 s).
    The reception threads only move each sample into the reader's 5,000-deep history
    (``qos.recorder_profile``), microseconds a sample; the Python callbacks stay at normal
    scheduling and may lag up to that depth.
    """
    from ftc_runtime.realtime import dds_threads, set_threads_fifo

    done, _refused = set_threads_fifo(PROBE_DDS_PRIORITY, dds_threads())
    return len(done)


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _controller_counters(probe: SystemProbe, after: float, timeout: float) -> dict:
    """The controller's counters from a stats message received after ``after`` (monotonic), or the last."""
    try:
        docs = probe.wait_for(lambda p: [s for s in p.controller_stats if s["_recv"] > after], timeout,
                              "controller stats after the run")
    except TimeoutError:
        docs = probe.snapshot("controller_stats")
    if not docs:
        return {}
    doc = docs[-1]
    out = {k: doc[k] for k in _COUNTERS if k in doc}
    sup = doc.get("supervisor") or {}
    out["recoveries"] = sup.get("recoveries")
    return out


def run_fault(fault: Fault, *, phase: float, duration: float, values: dict, signals, dt: float,
              preset: str, out_dir, start_timeout: float = procs.START_TIMEOUT_S) -> tuple[dict, Trace, list]:
    """Run the system once with ``fault`` injected at sim time ``phase`` (module doc).

    Parameters
    ----------
    fault : Fault
        What to inject.
    phase : float
        Sim time [s] at which the fault starts (once the probe has a state stamped there).
    duration : float
        Sim seconds of the run.
    values : dict
        ``{"arm_sim": {...}, "ftc_controller": {...}}``: the scenario as the nodes' parameters
        (``ftc_tools.launcher._scenario_parameters``, what ``start_system.py`` passes).
    signals : arm_scenario.signals.Signals
        The scenario's bounds and funnel, to judge by.
    dt : float
        The simulator's step [s].
    preset : str
        The controller's preset.
    out_dir : path
        Where the nodes' logs go.

    Returns
    -------
    (dict, Trace, list)
        The run's numbers (:func:`.judge.judge`, plus ``fault``, ``phase``, ``controller``
        counters, ``missed`` / ``answered_pct``, the injection's details and the logs' place),
        its states and its supervisor transitions.

    Raises
    ------
    RuntimeError
        When a node died or the run did not complete, with the last lines of the logs.
    """
    out_dir = Path(out_dir)
    env = procs.system_env()
    probe = ctl = sim = client = None
    try:
        probe = SystemProbe(env, commands=False, source_times=True)
        dds_fifo = _probe_dds_fifo()
        pub = probe.state_publisher() if fault.kind == "foreign" else None
        ctl = procs.controller(env, out_dir, preset=preset, **values["ftc_controller"])
        # state 0 waits for the probe's reader too (as the launcher's for its recorder's): a probe
        # matched later missed the run's first 1.8 s
        sim = procs.simulator(env, out_dir, clock="realtime", duration=float(duration), wait_for_readers=2,
                              wait_for_controller=start_timeout, stats_file=str(out_dir / "arm_sim_stats.json"),
                              **values["arm_sim"])
        if fault.kind == "retune":
            from ftc_tools.param_client import ParamClient

            client = ParamClient(timeout=start_timeout)
            client.wait_for_node(names.NODE_CONTROLLER)
        if pub is not None:
            # matched with the controller's reader (and the probe's own) before it sends: a message
            # written before the match is lost (tests/test_supervised_faults.py)
            probe.wait_for_subscribers(pub, count=2, timeout=start_timeout)
        try:
            # the simulator's clock now, from the newest state's stamp and source timestamp: a probe
            # that falls behind under load still injects at the phase (it took states seconds late)
            probe.wait_for(lambda p: p.states and p.states[-1][1] + time.time() - p.states[-1][6] >= phase,
                           start_timeout + phase + 10.0, f"sim t = {phase:.3f} s")
        except TimeoutError as exc:
            raise RuntimeError(f"{exc}; controller: {ctl.tail(6)}; simulator: {sim.tail(6)}") from exc
        w0, w1, info = _inject(fault, ctl=ctl, sim=sim, probe=probe, client=client,
                               rate_hz=1.0 / dt)
        if sim.wait(duration + start_timeout) is None or sim.returncode != 0:
            raise RuntimeError(f"the simulator did not end its run cleanly (rc {sim.returncode}): "
                               f"{sim.last_errors()}; controller: {ctl.last_errors()}")
        counters = _controller_counters(probe, time.monotonic() + 1.2, 10.0)
        sim_doc = _read_json(out_dir / "arm_sim_stats.json")
        # the simulator ended once every reader's DDS layer had every state; this probe's callbacks
        # may still be working through them (under load it ran seconds behind): wait for the last
        last = float(sim_doc.get("sim_time", duration)) - 0.5 * dt
        try:
            probe.wait_for(lambda p: p.states and p.states[-1][1] >= last, 120.0, "the probe's last state")
        except TimeoutError:
            pass   # judged on what came; probe_pct says how much
        ctl_rc = ctl.stop()
        states = probe.snapshot("states")
        if fault.kind == "foreign":   # the probe's own foreign messages (stamp 0) are no simulator state
            states = [s for s in states if not (s[1] == 0.0 and w0 - 0.01 <= s[6] <= w1 + 0.5)]
        trace = trace_of(states)
        runs = fault.sim_clock_runs
        result = judge(trace, signals, t_start=sim_time_at(trace, w0, clock_runs=runs),
                       t_end=sim_time_at(trace, w1, clock_runs=runs), dt=dt)
        # states written: one per step and state 0 (the simulator's count; the probe may have lost
        # some, were it more than the writer's 1 s history behind)
        published = int(sim_doc["steps"]) + 1 if "steps" in sim_doc else int(round(trace.t[-1] / dt)) + 1
        from_sim = counters.get("received", 0) - counters.get("foreign", 0)
        transitions = transitions_of(ctl.log())
        result.update(fault=fault.name, phase=float(phase), controller=counters, controller_rc=ctl_rc,
                      published=published, probe_pct=100.0 * trace.t.size / published,
                      missed=published - from_sim if counters else None,
                      answered_pct=100.0 * counters["stepped"] / published if "stepped" in counters else None,
                      sim={k: sim_doc[k] for k in _SIM_STATS if k in sim_doc},
                      transitions=len(transitions), probe_dds_fifo=dds_fifo, load=list(os.getloadavg()),
                      logs=str(out_dir), **info)
        return result, trace, transitions
    finally:
        for closer in (client, probe):
            if closer is not None:
                closer.close()
        for p in (sim, ctl):
            if p is not None:
                p.close()
        procs.release_env(env)
