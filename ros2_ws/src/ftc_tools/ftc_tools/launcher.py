"""The system launcher behind ``scripts/start_system.py``.

Starts the recorder, the simulator and the controller as child processes
(``python -m ftc_tools.recorder`` / ``arm_sim.node`` / ``ftc_controller.node``
with ``--ros-args``), each in a session of its own so that a Ctrl-C in the
terminal reaches the launcher only, and its output in
``<out>/logs/<name>.log``. Start-up, so that no first message is lost:

1. the recorder, until its subscriptions on every recorded topic are in the
   graph and its status (``/ftc_recorder/status``) comes in;
2. the controller, until its endpoints are in the graph and the recorder
   reports its publishers matched;
3. the simulator (``wait_for_start:=true``: it takes no step before the
   start signal), until its endpoints are in the graph and the recorder
   reports its publishers matched; then the start signal: a call of
   ``/arm_sim/start`` (``std_srvs/Trigger``).

What the launcher sees in *its* graph says nothing about what the simulator
and the controller have matched of each other: runs were seen where, at the
start signal, the simulator's own graph did not show the controller at all
(discovery under load can take more than a second), so the first states went
nowhere, the arm fell out of its bounds at t = 43 ms and the controller, which
engages only inside them, never stepped. No sleep here fixes that. The
simulator does, for every way of starting it (``arm_sim.node``, module doc):
it publishes state 0 only once every JointState and ``/clock`` reader and
every command writer in its graph has matched, a controller is among them
and so are at least ``wait_for_readers`` JointState readers (2 here: the
controller's and the recorder's, which the simulator's graph was seen to
show later than the controller's; 1 with ``--no-record``), at most
``wait_for_controller`` = ``--start-timeout`` s, and in
realtime starts its clock only at the controller's answer to state 0. So
the start signal goes out as soon as the recorder has the simulator, and
``~/start`` answers at once, saying whether the run began or waits for the
controller. A simulator without that service starts by itself under the
same rule (``wait_for_controller``); the analysis reports a bag that starts
late (``loop.recorded_from``).

The launcher waits for the first diagnostics before it reports the run as
started, and says so when the controller has not engaged (a state outside
its bounds: Assumption 1).

During the run it shows the elapsed sim and wall time, the live tracking
error ``|q - y_d|`` and the violations so far (from the diagnostics, with
the criterion of ``arm_scenario.metrics``). The simulator ends the run after
``--duration`` s of sim time (``duration`` parameter); ``--duration 0`` runs
until Ctrl-C. Stopping is ordered, each child by SIGINT (SIGTERM, then
SIGKILL, if it does not exit): simulator, controller, recorder (which
drains what is in flight and finalises the bag). A child that dies early
stops the others; the summary names it, its exit code and its last log lines.

The summary is :func:`ftc_tools.analysis.format_summary` of the bag, the
same code as ``scripts/analyze_bag.py``; figures go next to the bag
(``<out>/figures``), the summary JSON to ``<out>/summary.json`` and to
``--summary-json``. With ``--no-record`` the metrics come from the
diagnostics the launcher received and the loop numbers from the simulator's
statistics file.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ftc_msgs_py import dds, names, qos
from ftc_runtime.child import ChildProcess

from .run_monitor import RunMonitor, no_record_report

__all__ = ["main", "SystemRun", "parse_args"]

_LOG_TAIL = 12
_START_SLACK_S = 10.0     # the launcher waits this much longer than the simulator's own wait
# SIGINT's grace before SIGTERM: a node's end may wait the whole acknowledgement wait (a killed
# recorder stays matched for a while) and then tear down; under 3 busy loops the simulator took
# 8 s from SIGINT to the end of that wait and got SIGTERM at the old 8 s grace
_STOP_GRACE_S = qos.FINAL_ACK_TIMEOUT_S + 8.0



def parse_args(argv) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="start_system.py",
        description="Start simulator, controller and recorder for the paper's scenario, stop them "
                    "cleanly and print the summary.")
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario file configuring simulator and controller (model, initial state, "
                        "rate, reference, disturbance, bounds, RBF, law, gains; default: the paper's, "
                        "scenarios/paper.yaml). Its controller.preset is the offline runs' (simulate.py): "
                        "the system starts from the node's default preset unless --preset says")
    p.add_argument("--duration", type=float, default=None,
                   help="sim seconds to run (default: the scenario's, 20 s for the paper's); "
                        "0 = until Ctrl-C")
    p.add_argument("--params", metavar="FILE",
                   help="ROS parameter file (ftc_controller: ros__parameters: ..., arm_sim: ...); "
                        "overrides the scenario")
    p.add_argument("--preset", metavar="NAME", help="controller gain preset (e.g. paper)")
    p.add_argument("--lockstep", action="store_true",
                   help="simulator waits for each command (deterministic, may run faster than real time)")
    p.add_argument("--no-record", action="store_true", help="do not record a bag")
    p.add_argument("--summary-json", metavar="FILE", help="also write the summary JSON here")
    p.add_argument("--out", metavar="DIR", help="where the run goes (default runs/<timestamp>/)")
    p.add_argument("--no-figures", action="store_true", help="do not draw Figures 3-8")
    p.add_argument("--live", action="store_true",
                   help="also start the live view: a Foxglove WebSocket server on 127.0.0.1 "
                        "forwarding every topic's raw CDR (ftc_tools.live_view; needs foxglove-sdk)")
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="TCP port of the live view (default 8765)")
    p.add_argument("--recorder-nice", type=int, default=-5, metavar="N",
                   help="niceness change of the recorder (default -5: more CPU share on a loaded "
                        "machine, where it applies; 0 leaves it)")
    p.add_argument("--start-timeout", type=float, default=60.0,
                   help="seconds to wait for each node to come up (default 60)")
    args = p.parse_args(argv)
    try:
        args.scenario_values = _scenario_parameters(args.scenario)
    except ValueError as exc:  # ScenarioError: names the key and the value
        p.error(f"--scenario: {exc}")
    if args.duration is None:
        args.duration = args.scenario_values.pop("duration")
    args.scenario_values.pop("duration", None)
    args.scenario_notes = args.scenario_values.pop("notes", [])
    if not (args.duration >= 0 and np.isfinite(args.duration)):
        p.error(f"--duration must be >= 0 (got {args.duration})")
    if args.params and not Path(args.params).is_file():
        p.error(f"--params: no such file {args.params}")
    return args


def _scenario_parameters(path) -> dict:
    """``{"duration": s, "notes": [...], node: {name: value}}`` of a scenario file (``None``: the
    paper's), from the ``scenario:`` keys of each node's schema (``arm_scenario.spec.scenario_values``).

    ``notes``: what the loader took but says (``Scenario.notes``: a start outside the bounds
    begins in recovery, one outside the funnel gets a re-planned funnel; issue 15)."""
    from arm_scenario.scenario import default_scenario_path, load_scenario
    from arm_scenario.spec import scenario_values
    from arm_sim.params import PARAMETERS as SIM
    from ftc_controller.core.presets import PRESETS
    from ftc_controller.schema import PARAMETERS as CTL

    from ftc_controller.schema import to_param_value

    sc = load_scenario(Path(path) if path else default_scenario_path(), presets=PRESETS)
    ctl = {**scenario_values(CTL, sc.raw), **{k: float(v) for k, v in sc.controller["gains"].items()},
           **{k: to_param_value(k, v) for k, v in sc.controller["options"].items()}}
    sim = scenario_values(SIM, sc.raw)
    if "robot" in sc.raw:   # any URDF arm (issue 17): the simulator loads the file, the controller its text
        joints = list(sc.model.joints)
        limit = [min(float(x), 1e4) for x in sc.model.effort_limits]   # the URDF's effort limits
        sim.update({"robot_file": str(sc.model.path), "joints": joints, "torque_limit": limit})
        ctl.update({"robot_description": sc.model.urdf, "joints": joints, "torque_limit": limit,
                    "model.g": float(sc.raw["robot"]["g"])})
        if "layout" in sc.rbf:
            ctl["rbf.layout"] = sc.rbf["layout"]
    return {"duration": sc.duration, "notes": list(sc.notes), "arm_sim": sim, "ftc_controller": ctl}


def _default_out() -> Path:
    from ftc_msgs_py.paths import repo_root

    try:
        base = repo_root() / "runs"
    except FileNotFoundError:
        base = Path.cwd() / "runs"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = base / stamp
    k = 1
    while out.exists():
        out = base / f"{stamp}-{k}"
        k += 1
    return out


def _stop_child(child: ChildProcess, timeout: float):
    """Stop ``child`` if it runs (SIGINT, then SIGTERM, SIGKILL); its exit code."""
    if child.alive():
        child.expected_exit = True
        return child.stop(timeout=timeout, term_grace=3.0, kill_grace=3.0)
    child.close_log()
    return child.returncode


class SystemRun:
    """One run of the system (see the module doc)."""

    def __init__(self, args: argparse.Namespace, *, out: Path, env: dict, say=print):
        self.args = args
        self.out = out
        self.env = env
        self.say = say
        self.bag = None if args.no_record else out / "bag"
        self.sim_stats_file = out / "arm_sim_stats.json"
        py = sys.executable
        from arm_scenario.spec import parameters_file_text

        scenario_file = out / "scenario_params.yaml"  # the scenario as the nodes' parameters
        out.mkdir(parents=True, exist_ok=True)
        scenario_file.write_text(parameters_file_text(
            args.scenario_values, f"scenario {args.scenario or 'paper (default)'}"), encoding="utf-8")
        params = ["--params-file", str(scenario_file)]  # a later file (--params) wins
        params += ["--params-file", str(Path(args.params).resolve())] if args.params else []
        self.children: dict[str, ChildProcess] = {}
        if not args.no_record:
            self.children["recorder"] = ChildProcess("recorder", [
                py, "-m", "ftc_tools.recorder", "--bag", str(self.bag)], out / "logs" / "recorder.log",
                nice=int(args.recorder_nice), header=True)
        if getattr(args, "live", False):
            self.children["live_view"] = ChildProcess("live_view", [
                py, "-m", "ftc_tools.live_view", "--port", str(int(args.live_port))],
                out / "logs" / "live_view.log", header=True)
        self.children["arm_sim"] = ChildProcess("arm_sim", [
            py, "-m", "arm_sim.node", "--ros-args", *params,
            "-p", f"clock:={'lockstep' if args.lockstep else 'realtime'}",
            "-p", f"duration:={float(args.duration)}",
            "-p", f"stats_file:={self.sim_stats_file}",
            "-p", f"wait_for_controller:={float(args.start_timeout)}",
            # the JointState readers state 0 must reach: the controller's and the recorder's
            "-p", f"wait_for_readers:={1 if args.no_record else 2}",
            "-p", "wait_for_start:=true"], out / "logs" / "arm_sim.log", header=True)
        ctl = [py, "-m", "ftc_controller.node", "--ros-args", *params]
        if args.preset:
            ctl += ["-p", f"preset:={args.preset}"]
        self.children["ftc_controller"] = ChildProcess(
            "ftc_controller", ctl, out / "logs" / "ftc_controller.log", header=True)
        self.stop_requested: str | None = None
        self.failed: dict | None = None
        self.monitor: RunMonitor | None = None
        self.wall_start = None
        self.start_signal = None
        self.foreign: list[str] = []   # nodes other than the simulator publishing JointStates

    # -- signals ----------------------------------------------------------------------------------
    def request_stop(self, why: str) -> None:
        if self.stop_requested is None:
            self.stop_requested = why

    # -- start-up ---------------------------------------------------------------------------------
    def _died(self) -> ChildProcess | None:
        for c in self.children.values():
            if c.proc is not None and not c.alive() and not c.expected_exit:
                return c
        return None

    def _wait_for(self, what: str, ready, timeout: float) -> bool:
        t0 = time.monotonic()
        while not ready():
            if self.stop_requested:
                return False
            dead = self._died()
            if dead is not None:
                self._fail(dead)
                return False
            if time.monotonic() - t0 > timeout:
                self.failed = {"node": what, "exit_code": None,
                               "error": f"{what} not up after {timeout:g} s",
                               "last_lines": self.children[what].tail(_LOG_TAIL) if what in self.children else []}
                return False
            self.monitor.spin(0.05)
        return True

    def _sim_done(self) -> bool:
        """The simulator ended its run by itself (``--duration`` reached)."""
        sim = self.children["arm_sim"]
        if sim.proc is not None and sim.returncode == 0 and self.args.duration > 0:
            sim.expected_exit = True
            return True
        return False

    def _fail(self, child: ChildProcess) -> None:
        if self.failed is None:
            self.failed = {"node": child.name, "exit_code": child.returncode,
                           "error": f"{child.name} exited with code {child.returncode}",
                           "last_lines": child.last_errors(), "log": str(child.log_path)}

    def start(self) -> bool:
        """Recorder, controller, simulator; the run starts once every endpoint has matched."""
        m = self.monitor
        timeout = float(self.args.start_timeout)
        recording = "recorder" in self.children
        if "live_view" in self.children:  # first, so that a viewer sees the run from its start
            self.children["live_view"].start(self.env)
            from .live_layout import write_layout

            joints = self.args.scenario_values["ftc_controller"].get("joints") or names.JOINTS
            layout = write_layout(self.out / "ftc_live_layout.json", joints)  # the run's joint count
            self.say(f"[start_system] live view: ws://127.0.0.1:{int(self.args.live_port)} "
                     f"(Foxglove; layout {layout})")
        if recording:
            self.children["recorder"].start(self.env)
            if not self._wait_for("recorder", lambda: m.recorder_status is not None and all(
                    m.has(t, names.NODE_RECORDER, "sub") for t in names.RECORDED_TOPICS), timeout):
                return False
        self.children["ftc_controller"].start(self.env)
        ctl_topics = (names.TOPIC_COMMANDS, names.TOPIC_DIAGNOSTICS, names.TOPIC_CONTROLLER_STATS)
        # a controller that takes its model from the simulator's URDF (robot_description_topic)
        # reads /joint_states only once configured: up when it waits on /robot_description
        if not self._wait_for("ftc_controller", lambda: (
                (m.has(names.TOPIC_JOINT_STATES, names.NODE_CONTROLLER, "sub")
                 or m.has(names.TOPIC_ROBOT_DESCRIPTION, names.NODE_CONTROLLER, "sub"))
                and all(m.has(t, names.NODE_CONTROLLER, "pub") for t in ctl_topics)
                and (m.recorder_matched(ctl_topics) if recording else m.diagnostics_matched())), timeout):
            return False
        self.children["arm_sim"].start(self.env)
        sim_topics = (names.TOPIC_JOINT_STATES, names.TOPIC_CLOCK, names.TOPIC_SIM_STATS)
        if not self._wait_for("arm_sim", lambda: (
                all(m.has(t, names.NODE_SIM, "pub") for t in sim_topics)
                and m.has(names.TOPIC_COMMANDS, names.NODE_SIM, "sub")
                and (not recording or m.recorder_matched(sim_topics))), timeout):
            return False
        # the start signal (simulator parameter wait_for_start, service ~/start). The simulator
        # itself holds state 0 until the controller has matched (module doc); a simulator
        # without the service has started by itself under the same rule (wait_for_controller).
        answer = None
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10.0 and not self.stop_requested:
            answer = m.call_trigger(f"/{names.NODE_SIM}/start", timeout=5.0)
            if answer is None or answer.startswith("ok") or "already started" in answer:
                break
            m.spin(0.2)
        self.start_signal = answer if answer is not None else "none (the simulator starts by itself)"
        self.say(f"[start_system] start signal: {self.start_signal}")
        ok = self._wait_for("ftc_controller", lambda: m.count > 0 or self._sim_done(),
                            timeout + _START_SLACK_S)
        if ok:
            self.wall_start = m.first_at or time.monotonic()
            m.spin(0.05)
            if m.count and not m.engaged_steps:
                self.say("[start_system] warning: the controller has not engaged yet (its state is "
                         "outside the position or velocity bounds, Assumption 1); see "
                         f"{self.children['ftc_controller'].log_path}")
        return ok

    # -- the run ----------------------------------------------------------------------------------
    def _progress_line(self) -> str:
        m = self.monitor
        last = m.last or {}
        t = float(last["t"][0]) if "t" in last else 0.0
        wall = time.monotonic() - (self.wall_start or time.monotonic())
        e = ""
        if "q" in last and "yd" in last:
            e = "|q-yd| [" + ", ".join(f"{abs(a - b):.4f}" for a, b in zip(last["q"], last["yd"])) + "] rad"
        v = m.violations
        total = f"/{self.args.duration:g}" if self.args.duration > 0 else ""
        return (f"t = {t:6.2f}{total} s sim, {wall:6.2f} s wall, {m.count} steps, {e}, violations "
                f"pos {v['position']} vel {v['velocity']} trk {v['tracking']}")

    def _check_foreign(self) -> None:
        """Say once per node when a node other than the simulator publishes JointStates."""
        for node in self.monitor.foreign_publishers():
            if node not in self.foreign:
                self.foreign.append(node)
                self.say(f"[start_system] warning: {node} publishes on {names.TOPIC_JOINT_STATES} "
                         "too: those states are not the arm's")

    def run(self) -> None:
        tty = sys.stdout.isatty()
        last_print = 0.0
        if self.args.duration == 0:
            dom = self.env.get("ROS_DOMAIN_ID")
            self.say(f"running until Ctrl-C. Retune live from another terminal, e.g.\n"
                     f"  ROS_DOMAIN_ID={dom} python scripts/ftc_param.py set /ftc_controller k2 7.0\n"
                     f"  ROS_DOMAIN_ID={dom} python scripts/ftc_param.py list /ftc_controller")
        sim = self.children["arm_sim"]
        while self.stop_requested is None:
            self.monitor.spin(0.1)
            if not sim.alive():
                if self._sim_done():
                    self.request_stop("duration")
                else:
                    self._fail(sim)
                    self.request_stop("child-exit")
                break
            dead = self._died()
            if dead is not None:
                self._fail(dead)
                self.request_stop("child-exit")
                break
            now = time.monotonic()
            if now - last_print >= (0.5 if tty else 2.0):
                last_print = now
                self._check_foreign()
                line = self._progress_line()
                if tty:
                    sys.stdout.write("\r" + line[:160].ljust(160))
                    sys.stdout.flush()
                else:
                    self.say(line)
        if tty:
            sys.stdout.write("\n")
        self.monitor.spin(0.05)

    def stop(self) -> dict:
        """Stop every child in order (simulator, controller, recorder; after a failure the first
        two at once); their exit codes."""
        codes, ended = {}, {}
        if self.failed is not None:
            # a child died: the run is over, so no last answer is owed. Both end at once: each
            # waits its full acknowledgement wait for a dead reader (5 s; a killed recorder
            # made that 5 s after 5 s)
            stoppers = [threading.Thread(target=lambda n=name: ended.__setitem__(
                n, _stop_child(self.children[n], _STOP_GRACE_S))) for name in ("arm_sim", "ftc_controller")]
            for t in stoppers:
                t.start()
            for t in stoppers:
                t.join()
        for name in ("arm_sim", "ftc_controller"):
            codes[name] = ended[name] if name in ended else _stop_child(self.children[name], _STOP_GRACE_S)
            if self.monitor is not None:
                # the last answers and final stats reach the recorder (and us)
                self.monitor.spin(0.3)
        if "recorder" in self.children:
            r = self.children["recorder"]
            if self.monitor is not None:
                self.monitor.spin(0.2)
            codes["recorder"] = _stop_child(r, 20.0)
        if "live_view" in self.children:
            codes["live_view"] = _stop_child(self.children["live_view"], 5.0)
        return codes


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from . import analysis

    if args.live:
        try:
            import foxglove  # noqa: F401 - only whether it is there
        except ImportError:
            print("[start_system] --live needs foxglove-sdk (pip install foxglove-sdk==0.30.3)",
                  file=sys.stderr)
            return 2

    env = dict(os.environ)
    dds.ensure_local_dds(env)
    user_domain = bool(env.get("ROS_DOMAIN_ID", "").strip())
    domain = dds.claim_free_domain(env)
    dds.adopt(env)
    env["PYTHONUNBUFFERED"] = "1"
    out = Path(args.out).resolve() if args.out else _default_out()
    out.mkdir(parents=True, exist_ok=True)
    run = SystemRun(args, out=out, env=env)
    print(f"[start_system] run in {out} (ROS_DOMAIN_ID={domain}"
          f"{', yours' if user_domain else ', claimed'}); "
          f"{'lockstep' if args.lockstep else 'realtime'} clock, "
          f"{'until Ctrl-C' if args.duration == 0 else f'{args.duration:g} s'}", flush=True)
    for note in getattr(args, "scenario_notes", []):
        print(f"[start_system] note: {note}", flush=True)

    def on_signal(signum, _frame):
        if run.stop_requested is None:
            run.request_stop("ctrl-c" if signum == signal.SIGINT else "sigterm")
            print("\n[start_system] stopping (again to force) ...", flush=True)
        else:  # a second Ctrl-C: no more waiting for clean exits
            for c in run.children.values():
                c.send(signal.SIGKILL if c.stop_sent else signal.SIGTERM)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    codes = {}
    try:
        run.monitor = RunMonitor(keep_all=args.no_record)
        if run.start():
            print(f"[start_system] running ({run.monitor.count} steps so far)", flush=True)
            run.run()
        elif run.stop_requested is None and run.failed is None:
            run.failed = {"node": "?", "exit_code": None, "error": "start-up did not complete",
                          "last_lines": []}
    finally:
        codes = run.stop()
        for s, h in old.items():
            signal.signal(s, h)

    # -- the summary --------------------------------------------------------------------------------
    report = None
    if run.bag is not None and run.bag.exists():
        try:
            report = analysis.analyze(run.bag)
        except Exception as exc:  # noqa: BLE001 - say why, keep the run's other results
            print(f"[start_system] the bag {run.bag} could not be analysed: {exc}", file=sys.stderr)
    elif run.bag is None and run.monitor is not None:
        report = no_record_report(run.monitor, run.sim_stats_file, preset=run.args.preset)
    if run.monitor is not None:
        run.monitor.close()
    summary = analysis.summary(report) if report is not None else {
        "IAE": None, "ISE": None, "CE": None, "violations": {"position": 0, "velocity": 0, "tracking": 0},
        "max_abs_tau": [], "steps": 0, "completed": False, "bag": None, "rate_hz": None,
        "late_steps": None, "latency_us": {"p50": None, "p99": None}, "dropped": None}
    foreign = run.foreign or []
    if report is not None and not report.get("_trace") and not args.no_figures:
        print("[start_system] figures skipped: no controller diagnostics "
              + ("reached the launcher" if run.bag is None else "in the bag"), flush=True)
    if report is not None and report.get("_trace") and not args.no_figures:
        try:
            figs = analysis.figures({analysis.label_of(report): report}, out / "figures",
                                    title=f"{analysis.label_of(report)}")
            report["figures"] = summary["figures"] = [str(p) for p in figs]
        except Exception as exc:  # noqa: BLE001
            print(f"[start_system] figures failed: {exc}", file=sys.stderr)
    summary["run"] = {
        "out": str(out), "domain_id": domain, "clock": "lockstep" if args.lockstep else "realtime",
        "duration_requested": args.duration, "preset": args.preset, "params": args.params,
        "scenario": args.scenario, "scenario_notes": list(getattr(args, "scenario_notes", [])),
        "stopped_by": run.stop_requested or ("failure" if run.failed else "start-up"),
        "start_signal": run.start_signal,
        "exit_codes": codes, "logs": {n: str(c.log_path) for n, c in run.children.items()},
    }
    if foreign:
        summary["run"]["foreign_joint_state_publishers"] = foreign
    if run.failed:
        summary["run"]["failed"] = run.failed
    text = json.dumps(summary, indent=2, default=float) + "\n"
    (out / "summary.json").write_text(text, encoding="utf-8")
    if args.summary_json:
        Path(args.summary_json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.summary_json).write_text(text, encoding="utf-8")

    print()
    print("=" * 72)
    if report is not None:
        print(analysis.format_summary(report))
    m = run.monitor
    if m is not None and m.count and not m.engaged_steps:
        print(f"WARNING: the controller never engaged ({m.count} diagnostics, none engaged): "
              f"its states were outside the bounds; see {run.children['ftc_controller'].log_path}")
    if foreign:
        print(f"WARNING: JointStates not from the simulator were published on "
              f"{names.TOPIC_JOINT_STATES} by {', '.join(foreign)}: the controller may have "
              "answered them, and its diagnostics (the metrics) with it")
    if run.failed:
        f = run.failed
        print(f"FAILED: {f['error']}" + (f" (log {f['log']})" if f.get("log") else ""))
        for line in f.get("last_lines", []):
            print(f"  | {line}")
    print(f"stopped by: {summary['run']['stopped_by']}; exit codes "
          + ", ".join(f"{k} {v}" for k, v in codes.items()))
    if run.bag is not None:
        print(f"bag: {run.bag}  (python scripts/analyze_bag.py {run.bag})")
    print(f"summary: {out / 'summary.json'}" + (f" and {args.summary_json}" if args.summary_json else ""))
    print("=" * 72)
    dds.release_domain(domain)
    if run.failed:
        return 1
    bad = [n for n, c in codes.items() if c not in (0, None) and not (n != "recorder" and c in (-2, 130))]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
