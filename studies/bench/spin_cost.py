"""Micro-benchmark: what each way of spinning rclpy 7.1's ``EventsExecutor`` costs per message.

    python -m studies.bench.spin_cost [--modes once_0.25,until_1.0] [--seconds 5] [--json FILE]

The measured side is a child process shaped like the controller node with no
law: a ``/joint_states``-like subscription (depth 1, ``qos.latest_profile``)
whose callback publishes two pre-serialised ``Float64MultiArray`` messages
(2 and 70 doubles, the command and the diagnostics), and a 10 Hz
steady-clock timer (the controller's watch timer). The driver is
``studies.bench.pingpong.run_ping`` in this process (1 kHz on absolute
deadlines, round trip timed). Per mode the child reports its own CPU time
(every thread: ``time.process_time``) between its first and last message,
the messages handled, the timer ticks (must be ~10 per second: a mode that
starves the timer is wrong, not fast) and, after the parent's SIGTERM, how
long until the spin loop returned (the stop must be prompt), the child idle
for 0.3 s by then (only its timers wake it).

Modes (the spin loop of the child's main thread):

- ``once_T``: ``while not stop: executor.spin_once(timeout_sec=T)`` (one
  C++ call per event; the node's loop before this benchmark, T = 0.25);
- ``until_T``: ``executor.spin_until_future_complete(future, timeout_sec=T)``
  in a loop, a new future per call, completed by a 20 Hz timer once the
  signal handler has set the stop flag (one C++ call per T seconds; the
  node's loop since this benchmark, T = 1);
- ``once_none``: ``spin_once()`` without a timeout. In rclpy 7.1.6 the wait
  without a deadline never fires timers and busy-waits: a full core with
  nothing to do (measured here: ticks 0). Listed to show it, not to use.

Prints a table and JSON (``cpu_us_per_msg``: CPU of the whole child process,
DDS threads included, per message handled).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

__all__ = ["run_pong", "measure_mode", "main"]

_MODES = ("once_0.25", "until_1.0")


def run_pong(mode: str, seconds: float, out_path: str) -> None:
    """The measured side (child process): answer each state, spin as ``mode``, report to JSON."""
    import array
    import math

    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_msgs_py import names, qos
    from ftc_msgs_py.layouts import DIAGNOSTICS

    from . import pingpong

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("ftc_spin_cost")
    cmd = Float64MultiArray()
    cmd.data = array.array("d", [0.0] * len(names.JOINTS))
    diag = Float64MultiArray()
    diag.layout = DIAGNOSTICS.to_msg_layout()
    diag.data = array.array("d", [math.nan] * DIAGNOSTICS.size)
    cmd_raw, diag_raw = serialize_message(cmd), serialize_message(diag)
    pub_cmd = node.create_publisher(Float64MultiArray, pingpong._PONG_TOPIC,
                                    qos.publisher_profile(names.TOPIC_COMMANDS))
    pub_diag = node.create_publisher(Float64MultiArray, "/ftc_spin_cost/diagnostics",
                                     qos.publisher_profile(names.TOPIC_DIAGNOSTICS))
    st = {"n": 0, "first": None, "last": None, "ticks": 0, "signal_at": None, "stop": False,
          "future": None}

    def on_state(msg):
        if st["first"] is None:
            st["first"] = (time.monotonic(), time.process_time())
        # the answer carries the ping's key (data[0]) so that the round trip can be paired
        key = msg.position[0]
        pub_cmd.publish(cmd_raw[:-16] + array.array("d", [key, 0.0]).tobytes())
        pub_diag.publish(diag_raw)
        st["n"] += 1
        st["last"] = (time.monotonic(), time.process_time())

    def on_timer():
        st["ticks"] += 1

    def poll_stop():
        if st["stop"] and st["future"] is not None and not st["future"].done():
            st["future"].set_result(True)

    def on_signal(signum, _frame):
        st["signal_at"] = time.monotonic()
        st["stop"] = True

    node.create_subscription(JointState, pingpong._PING_TOPIC, on_state,
                             qos.latest_profile(names.TOPIC_JOINT_STATES))
    wall = Clock(clock_type=ClockType.STEADY_TIME)
    node.create_timer(0.1, on_timer, clock=wall)
    if mode.startswith("until"):
        node.create_timer(0.05, poll_stop, clock=wall)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    executor = EventsExecutor()
    executor.add_node(node)
    kind, _, arg = mode.partition("_")
    timeout = None if arg == "none" else float(arg)
    t_start = time.monotonic()
    deadline = t_start + seconds
    try:
        while not st["stop"] and rclpy.ok() and time.monotonic() < deadline:
            if kind == "once":
                executor.spin_once(timeout_sec=timeout)
            elif kind == "until":
                st["future"] = Future()
                executor.spin_until_future_complete(st["future"], timeout_sec=timeout)
            else:
                raise ValueError(f"--mode: unknown kind {kind!r} in {mode!r}")
    finally:
        stopped_at = time.monotonic()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    first, last = st["first"], st["last"]
    out = {"mode": mode, "messages": st["n"], "ticks": st["ticks"],
           "ticks_per_s": round(st["ticks"] / max(stopped_at - t_start, 1e-9), 2),
           "stopped_at": stopped_at}
    if first and last and st["n"] > 1:
        wall, cpu = last[0] - first[0], last[1] - first[1]
        out.update({"window_s": round(wall, 3), "cpu_pct": round(100 * cpu / wall, 1),
                    "cpu_us_per_msg": round(cpu / (st["n"] - 1) * 1e6, 1)})
    with open(out_path, "w") as f:
        json.dump(out, f)


def measure_mode(mode: str, seconds: float, env: dict) -> dict:
    """Start the measured child in ``mode``, drive it for ``seconds`` at 1 kHz, stop it by SIGTERM."""
    from . import pingpong

    with tempfile.TemporaryDirectory(prefix="ftc_spin_cost_") as d:
        out = os.path.join(d, "pong.json")
        child = subprocess.Popen([sys.executable, "-m", "studies.bench.spin_cost", "--role", "pong",
                                  "--mode", mode, "--seconds", str(seconds + 30), "--out", out],
                                 env=env)
        try:
            rtt = pingpong.run_ping(seconds)
            time.sleep(0.3)           # let the child sit idle: only its timer wakes it
            sent_at = time.monotonic()
            child.send_signal(signal.SIGTERM)
            child.wait(10)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait(5)
        with open(out) as f:
            res = json.load(f)
    res["stop_latency_ms"] = round((res.pop("stopped_at") - sent_at) * 1e3, 1)
    res["rtt_us"] = {k: round(rtt[k], 1) for k in ("p50", "p99", "max")}
    res["answered"] = f"{rtt['answered']}/{rtt['sent']}"
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.spin_cost",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=("driver", "pong"), default="driver",
                    help="driver (default) measures; pong is the child process it starts")
    ap.add_argument("--modes", default=",".join(_MODES),
                    help=f"comma-separated modes (default {','.join(_MODES)})")
    ap.add_argument("--mode", help="(pong role) the one mode")
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each run (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per mode, interleaved")
    ap.add_argument("--out", help="(pong role) where to write its JSON")
    ap.add_argument("--json", help="write the results here too")
    a = ap.parse_args(argv)
    from ftc_msgs_py.dds import claim_free_domain, ensure_local_dds

    ensure_local_dds()
    if a.role == "pong":
        run_pong(a.mode, a.seconds, a.out)
        return 0
    claim_free_domain()
    from . import report

    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    results = []
    for k in range(a.repeats):
        for mode in modes:
            load = os.getloadavg()[0]
            print(f"[spin_cost] run {k + 1}/{a.repeats}: {mode}, {a.seconds:g} s, load {load:.2f}",
                  file=sys.stderr, flush=True)
            r = measure_mode(mode, a.seconds, dict(os.environ))
            r["loadavg_1min"] = round(load, 2)
            results.append(r)
    rows = [(r["mode"], f"{r.get('cpu_us_per_msg')} us", f"{r.get('cpu_pct')} %",
             f"{r['ticks_per_s']} /s", f"{r['stop_latency_ms']} ms",
             f"p50 {r['rtt_us']['p50']:.0f} / p99 {r['rtt_us']['p99']:.0f} us", r["answered"],
             f"{r['loadavg_1min']}") for r in results]
    print(report.table(rows, header=("mode", "CPU per message", "CPU", "timer ticks",
                                     "stop after SIGTERM", "round trip", "answered", "load")))
    report.emit_json(results, a.json)
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
