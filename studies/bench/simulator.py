"""Benchmarks of the simulator node: ``python -m studies.bench.simulator {realtime,lockstep} ...``.

``realtime``: the node (alone, or with ``--echo`` the echo controller below attached)
for ``--duration`` s at 1 kHz; prints the achieved rate, late steps (> 0.5 ms past the
deadline) and the CPU of each process (psutil, sampled over the run, start-up
excluded) as JSON. ``--priority`` is the node's ``realtime_priority`` (default 50).

``lockstep``: the node in lockstep against a minimal echo controller process
(``python -m studies.bench.simulator echo``: answers every JointState with a PD torque from
its callback), or with ``--controller ftc`` the real ``ftc_controller`` node
(preset ``robust_1khz``), for
``--duration`` s of sim time; prints steps per wall second and the real-time
factor, and both processes' CPU.

Each run claims a free ROS domain (``ftc_msgs_py.dds``) and keeps DDS on loopback.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from ftc_runtime.child import ChildProcess

from .procs import ProcessMeter

__all__ = ["main", "run_realtime", "run_lockstep", "echo_main"]

_READY_MARK = "clock at"  # the node's first log line: parameters loaded, Sim built


def _start(args, env, log_path):
    """``args`` in a child process (``ftc_runtime.child``): ``(its Popen, the ChildProcess)``."""
    child = ChildProcess(Path(log_path).stem, args, log_path).start(env)
    return child.proc, child


def _wait_for_text(path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in path.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise TimeoutError(f"{text!r} not in {path} after {timeout} s")


def _env() -> dict:
    from ftc_msgs_py.dds import claim_free_domain

    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)
    claim_free_domain(env, respect_user=False)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _sim_args(params: dict) -> list[str]:
    args = [sys.executable, "-m", "arm_sim.node", "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={json.dumps(v) if not isinstance(v, bool) else str(v).lower()}"]
    return args


def _run_measured(procs: dict, tmp: Path, stats_path: Path, duration: float) -> dict:
    meters = {name: ProcessMeter(p.pid) for name, (p, _) in procs.items()}
    sim = procs["arm_sim"][0]
    deadline = time.monotonic() + duration + 60.0
    while sim.poll() is None and time.monotonic() < deadline:
        for m in meters.values():
            m.sample()
        time.sleep(0.25)
    if sim.poll() is None:
        sim.terminate()
    sim.wait(timeout=15)
    stats = json.loads(stats_path.read_text())
    cpu = {name: m.cpu_pct() for name, m in meters.items()}
    return {"stats": stats, "cpu_pct": {name: None if v is None else round(v, 1) for name, v in cpu.items()}}


def run_realtime(duration: float = 20.0, *, priority: int = 50, echo: bool = False) -> dict:
    """The node in realtime for ``duration`` s, alone or with the echo controller."""
    env = _env()
    with tempfile.TemporaryDirectory(prefix="arm_sim_bench_") as d:
        tmp = Path(d)
        stats_path = tmp / "stats.json"
        log_path = tmp / "sim.log"
        procs = {}
        if echo:
            procs["echo"] = _start([sys.executable, "-m", "studies.bench.simulator", "echo"], env,
                                   tmp / "echo.log")
        params = {"clock": "realtime", "duration": float(duration),
                  "wait_for_controller": 30.0 if echo else 0.0,
                  "stats_file": str(stats_path), "realtime_priority": int(priority)}
        procs["arm_sim"] = _start(_sim_args(params), env, log_path)
        try:
            _wait_for_text(log_path, "controller found" if echo else _READY_MARK, 60.0)
            time.sleep(0.3)
            out = _run_measured(procs, tmp, stats_path, duration)
        finally:
            _stop_all(procs)
    s = out["stats"]
    return {"mode": "realtime", "duration_s": duration, "priority": priority, "echo": echo,
            "rate_hz": s["rate_hz"], "steps": s["steps"], "late_steps": s["late_steps"],
            "late_pct": s["late_pct"], "max_late_us": s["max_late_us"],
            "resyncs": s["resyncs"], "stale_steps": s["stale_steps"],
            "answer_latency_us": s["answer_latency_us"], "cpu_pct": out["cpu_pct"]}


def _stop_all(procs: dict) -> None:
    for _popen, child in procs.values():
        child.stop(signal.SIGTERM, 10.0)


#: Controllers the lockstep benchmark can run against.
CONTROLLERS = {
    "echo": ["-m", "studies.bench.simulator", "echo"],
    # the real controller node with the preset that tracks at 1 kHz: under the printed
    # 'paper' preset the arm leaves its bounds, the controller stops answering and every
    # step then waits lockstep_timeout
    "ftc": ["-m", "ftc_controller.node", "--ros-args", "-p", "preset:=robust_1khz"],
}


def run_lockstep(duration: float = 20.0, *, controller: str = "echo") -> dict:
    """The node in lockstep against ``controller`` for ``duration`` sim seconds."""
    env = _env()
    with tempfile.TemporaryDirectory(prefix="arm_sim_bench_") as d:
        tmp = Path(d)
        stats_path = tmp / "stats.json"
        procs = {controller: _start([sys.executable, *CONTROLLERS[controller]], env,
                                    tmp / f"{controller}.log")}
        params = {"clock": "lockstep", "duration": float(duration), "wait_for_controller": 30.0,
                  "stats_file": str(stats_path)}
        procs["arm_sim"] = _start(_sim_args(params), env, tmp / "sim.log")
        try:
            _wait_for_text(tmp / "sim.log", "controller found", 60.0)
            out = _run_measured(procs, tmp, stats_path, duration)
        finally:
            _stop_all(procs)
    s = out["stats"]
    return {"mode": "lockstep", "controller": controller, "duration_s": duration,
            "steps": s["steps"],
            "steps_per_s": s["rate_hz"], "realtime_factor": s["realtime_factor"],
            "lockstep_timeouts": s["lockstep_timeouts"],
            "answer_latency_us": s["answer_latency_us"],
            "cpu_pct": out["cpu_pct"]}


def echo_main() -> int:
    """A minimal controller: one PD command per JointState, published from the callback."""
    import threading

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_msgs_py import convert, dds, names, qos

    dds.ensure_local_dds()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    import signal

    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    node = rclpy.create_node("arm_sim_bench_echo")
    pub = node.create_publisher(Float64MultiArray, names.TOPIC_COMMANDS,
                                qos.profile(names.TOPIC_COMMANDS))
    cmd = convert.make_command(2)

    def on_state(msg):
        q, dq = msg.position, msg.velocity
        convert.fill_command(cmd, (20.0 * (0.3 - q[0]) - 4.0 * dq[0] + 15.0,
                                   10.0 * (0.2 - q[1]) - 2.0 * dq[1] + 3.0))
        pub.publish(cmd)

    node.create_subscription(JointState, names.TOPIC_JOINT_STATES, on_state,
                             qos.profile(names.TOPIC_JOINT_STATES))
    ex = EventsExecutor()
    ex.add_node(node)
    never = Future()
    try:
        while not stop.is_set():
            ex.spin_until_future_complete(never, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    rt = sub.add_parser("realtime", help="the node alone at 1 kHz")
    rt.add_argument("--duration", type=float, default=20.0, help="wall seconds to run (default %(default)s)")
    rt.add_argument("--priority", type=int, default=50, help="realtime_priority parameter")
    rt.add_argument("--echo", action="store_true", help="with the echo controller attached")
    rt.add_argument("--json", type=Path, default=None, help="also write the result to this file")
    ls = sub.add_parser("lockstep", help="the node against the echo controller")
    ls.add_argument("--duration", type=float, default=20.0, help="sim seconds to run (default %(default)s)")
    ls.add_argument("--controller", choices=sorted(CONTROLLERS), default="echo",
                    help="echo (minimal PD answerer) or ftc (python -m ftc_controller.node, "
                         "preset robust_1khz)")
    ls.add_argument("--json", type=Path, default=None, help="also write the result to this file")
    sub.add_parser("echo", help="(internal) the echo controller process")
    args = parser.parse_args(argv)
    if args.mode == "echo":
        return echo_main()
    if args.mode == "realtime":
        result = run_realtime(args.duration, priority=args.priority, echo=args.echo)
    else:
        result = run_lockstep(args.duration, controller=args.controller)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
