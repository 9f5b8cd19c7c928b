"""Micro-benchmark: the controller node's whole per-message CPU, DDS included, in one process.

    python -m studies.bench.callback_cost [--cycles N] [--repeats R] [--spin until|once]
                                            [--diag-reader] [--json FILE]

The real :class:`ftc_controller.node.ControllerNode` (``use_sim_time``, the
project's preset, QoS and messages) and a stand-in simulator node share one
``EventsExecutor`` in one thread. The stand-in publishes a serialised
``/joint_states`` and ``/clock`` (``ftc_msgs_py.cdr``, as the simulator does,
states along the paper's reference, inside every bound) and, when the
controller's command arrives, the next pair: a closed loop that runs as fast
as the CPU allows, with warm caches. The CPU time per cycle (every thread of
the process: ``time.process_time``) is then mostly instructions, far less
sensitive to the machine's load than a realtime run on a shared 2-core
machine. Beside it, the same loop with an *echo* controller (a bare
subscription that answers each state with a two-double command) is the
floor; ``controller_us`` = the difference = what the controller node costs
per message (take, convert, ``/clock``, step, two publishes, executor).

``--spin``: ``until`` runs the whole loop in one
``spin_until_future_complete`` call (the node's ``main`` since the spin
change); ``once`` calls ``spin_once(timeout_sec=0.25)`` per event plus
``context.ok()`` (the node's ``main`` before it). To compare node versions,
run it once per version (e.g. ``PYTHONPATH`` pointing at another checkout of
``ftc_controller``). ``--diag-reader`` adds a raw subscriber of the
diagnostics (the recorder's place): each diagnostics publish then delivers.
Prints JSON (medians over ``--repeats``, and every repeat).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

__all__ = ["measure", "main"]


def _run(executor, ctx, start, done, spin: str, timeout: float = 60.0) -> None:
    from rclpy.task import Future

    if spin == "until":
        fut = Future()
        done["future"] = fut
        start()
        executor.spin_until_future_complete(fut, timeout_sec=timeout)
    else:
        done["future"] = None
        start()
        t_end = time.monotonic() + timeout
        while not done["flag"] and ctx.ok() and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.25)


def measure(cycles: int = 5000, repeats: int = 5, spin: str = "until",
            diag_reader: bool = False, overrides: dict | None = None) -> dict:
    """CPU per closed-loop cycle [us] with the real controller and with the echo floor."""
    from ftc_msgs_py.dds import claim_free_domain

    claim_free_domain()
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_msgs_py.cdr import ClockWire, JointStateWire
    from ftc_msgs_py import names, qos

    from ftc_controller.node import ControllerNode

    ctx = Context()
    # the controller's own arguments: use_sim_time for it alone (the stand-ins use wall time)
    args = ["--ros-args", "-p", "use_sim_time:=true", "-p", "preset:=robust_1khz"]
    for k, v in (overrides or {}).items():
        args += ["-p", f"{k}:={v}"]
    rclpy.init(context=ctx, args=[])
    out: dict = {"cycles": cycles, "repeats": repeats, "spin": spin, "diag_reader": diag_reader,
                 "controller_module": sys.modules[ControllerNode.__module__].__file__}
    try:
        controller = ControllerNode(context=ctx, cli_args=args)
        joints = controller.loop.settings.joints
        dt = controller.loop.settings.law.dt
        sim = Node("ftc_callback_cost_sim", context=ctx, start_parameter_services=False)
        echo = Node("ftc_callback_cost_echo", context=ctx, start_parameter_services=False)
        js_wire, clock_wire = JointStateWire(joints), ClockWire()
        pub_js = sim.create_publisher(JointState, names.TOPIC_JOINT_STATES,
                                      qos.publisher_profile(names.TOPIC_JOINT_STATES))
        pub_clock = sim.create_publisher(Clock, names.TOPIC_CLOCK,
                                         qos.publisher_profile(names.TOPIC_CLOCK))
        state = {"k": 0, "n": cycles, "t0": 0.0, "flag": False, "future": None, "send": None}

        def send():
            k = state["k"]
            t = state["t0"] + k * dt
            q = [0.5 * np.sin(t) + 0.01, 0.5 * np.sin(t) - 0.01]
            dq = [0.5 * np.cos(t), 0.5 * np.cos(t)]
            pub_js.publish(js_wire.fill(t, q, dq, [0.0, 0.0]))
            pub_clock.publish(clock_wire.fill(t))

        def on_cmd(_raw):
            state["k"] += 1
            if state["k"] < state["n"]:
                state["send"]()
            else:
                state["flag"] = True
                if state["future"] is not None and not state["future"].done():
                    state["future"].set_result(True)

        sim.create_subscription(Float64MultiArray, names.TOPIC_COMMANDS, on_cmd,
                                qos.profile(names.TOPIC_COMMANDS), raw=True)
        if diag_reader:
            sim.create_subscription(Float64MultiArray, names.TOPIC_DIAGNOSTICS, lambda _raw: None,
                                    qos.recorder_profile(names.TOPIC_DIAGNOSTICS), raw=True)
        # the echo controller (floor): its own topics, so that it never meets the real one
        echo_cmd = echo.create_publisher(Float64MultiArray, "/ftc_callback_cost/commands",
                                         qos.publisher_profile(names.TOPIC_COMMANDS))
        cmd_raw = __import__("rclpy.serialization", fromlist=["x"]).serialize_message(
            Float64MultiArray(data=[0.0, 0.0]))
        echo.create_subscription(JointState, "/ftc_callback_cost/joint_states",
                                 lambda _m: echo_cmd.publish(cmd_raw),
                                 qos.latest_profile(names.TOPIC_JOINT_STATES))
        echo_js = sim.create_publisher(JointState, "/ftc_callback_cost/joint_states",
                                       qos.publisher_profile(names.TOPIC_JOINT_STATES))
        echo_clock = sim.create_publisher(Clock, "/ftc_callback_cost/clock",
                                          qos.publisher_profile(names.TOPIC_CLOCK))
        echo.create_subscription(Clock, "/ftc_callback_cost/clock", lambda _m: None,
                                 qos.latest_profile(names.TOPIC_CLOCK))
        sim.create_subscription(Float64MultiArray, "/ftc_callback_cost/commands", on_cmd,
                                qos.profile(names.TOPIC_COMMANDS), raw=True)

        def send_echo():
            k = state["k"]
            t = state["t0"] + k * dt
            echo_js.publish(js_wire.fill(t, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]))
            echo_clock.publish(clock_wire.fill(t))

        executor = EventsExecutor(context=ctx)
        for n in (controller.node, sim, echo):
            executor.add_node(n)
        t_end = time.monotonic() + 10.0
        while time.monotonic() < t_end and not (
                pub_js.get_subscription_count() and pub_clock.get_subscription_count()
                and echo_js.get_subscription_count() and echo_cmd.get_subscription_count()
                and controller.pub_cmd.get_subscription_count()
                and (not diag_reader or controller.pub_diag.get_subscription_count())):
            executor.spin_once(timeout_sec=0.02)
        results = {"controller": [], "echo": []}
        for r in range(repeats + 1):                      # the first pair warms up
            for kind, starter in (("controller", send), ("echo", send_echo)):
                state.update(k=0, n=cycles, flag=False, t0=state["t0"] + 60.0, send=starter)
                c0 = time.process_time()
                _run(executor, ctx, starter, state, spin)
                cpu = time.process_time() - c0
                if state["k"] < cycles:
                    raise RuntimeError(f"{kind}: the loop stalled after {state['k']} cycles")
                if r:
                    results[kind].append(cpu / cycles * 1e6)
        stepped = controller.loop.counters["stepped"]
        step_us = controller.loop.step_time_stats()
        executor.shutdown()
        controller.destroy()
        sim.destroy_node()
        echo.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    ctl, floor = results["controller"], results["echo"]
    diff = [a - b for a, b in zip(ctl, floor)]
    out.update({
        "cycle_us": round(statistics.median(ctl), 2),
        "echo_cycle_us": round(statistics.median(floor), 2),
        "controller_us": round(statistics.median(diff), 2),
        "every_cycle_us": [round(x, 2) for x in ctl],
        "every_echo_us": [round(x, 2) for x in floor],
        "stepped": stepped,
        "step_us": step_us,
        "loadavg_1min": round(os.getloadavg()[0], 2),
    })
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.callback_cost",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=5000, help="closed-loop cycles per repeat (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats; medians are printed (default %(default)s)")
    ap.add_argument("--spin", choices=("until", "once"), default="until",
                    help="until: one spin_until_future_complete; once: spin_once per event (default %(default)s)")
    ap.add_argument("--diag-reader", action="store_true",
                    help="add a raw subscriber of the diagnostics (the recorder's place)")
    ap.add_argument("--json", default=None, help="also write the result to this file")
    a = ap.parse_args(argv)
    from ftc_msgs_py.dds import ensure_local_dds

    ensure_local_dds()
    from . import report

    res = measure(a.cycles, a.repeats, a.spin, a.diag_reader)
    report.emit_json(res, a.json)
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
