"""Benchmark of the controller step: the node's whole callback minus DDS, in process.

``python -m studies.bench.controller_step [--steps N] [--json FILE] [--profile] [--paced] [--scenario FILE]``

Times the node's ``/joint_states`` callback on the serialised message, as
the running node takes it (``ControllerNode._on_joint_state_raw``: read the
state from the CDR bytes, sample the time signals, engagement checks, the
law step, saturation, filling the pre-serialised command and diagnostics
messages and handing them to ``publish``, with nothing subscribed) on
a real node in its own context, driven by states
along the paper's reference (inside every bound, so every step runs the
whole law), with the paper's 81-neuron layout. It also times the parts on
the same inputs, so the core law's share is visible:

- ``law_step_us``: ``core.law.step`` alone (the core-law helper's part);
- ``sample_us``: ``TimeSignals.sample_row`` (the time signals as floats);
- ``convert_us``: ``ftc_msgs_py.convert.joint_state_arrays`` (the full
  by-name matching; the node takes a checked fast path when the names come
  in the order of ``joints``, as here).

``--scenario FILE`` (e.g. ``scenarios/iiwa7.yaml``, issue 17): the controller configured
from that scenario file as ``start_system.py --scenario`` configures it
(``ftc_tools.launcher``'s parameters of the ``ftc_controller`` node, in a
parameters file: a robot's URDF text, its joints, the ``rbf:`` layout), driven
by states 1 mrad above the scenario's reference with its velocity (inside
every bound and the configured tracking funnel); without it, the paper's arm
as above.

Prints JSON: ``controller_step_us`` (``{"p50", "p99"}``), the parts, and
the machine's load average (the numbers are only as quiet as the machine).

``--paced``: one step per 1 ms deadline, as in the running system, instead of
back to back. The same code then costs about three times as much on this
machine (caches and the CPU go cold in the idle time between messages: the
measurement of ``studies.bench.callback_cost``); the goal of issue 5 is on
the back-to-back figure.
:func:`controller_step_us` is the function ``scripts/bench.py`` can call.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time

from studies._entry import enter_venv

if __name__ == "__main__":  # before numpy and the packages: inside .venv
    enter_venv()

import numpy as np  # noqa: E402

__all__ = ["controller_step_us", "main"]


def _states(steps: int, dt: float):
    """(t, q, dq) along y_d = 0.5 sin t with a small offset: inside every paper bound."""
    for k in range(steps):
        t = k * dt
        q = [0.5 * np.sin(t) + 0.01, 0.5 * np.sin(t) - 0.01]
        dq = [0.5 * np.cos(t), 0.5 * np.cos(t)]
        yield t, q, dq


def _scenario_states(signals, steps: int, dt: float):
    """(t, q, dq) 1 mrad above a scenario's reference, at its velocity: inside every bound and funnel."""
    for k in range(steps):
        t = k * dt
        cols = signals.sample_row(t).columns
        yield t, [y + 1e-3 for y in cols[0]], list(cols[1])


def _scenario_args(path: str) -> list[str]:
    """``--params-file`` of the controller's parameters from the scenario file ``path`` (as the launcher's)."""
    import tempfile

    from arm_scenario.spec import parameters_file_text
    from ftc_tools.launcher import _scenario_parameters

    values = _scenario_parameters(path)["ftc_controller"]
    with tempfile.NamedTemporaryFile("w", prefix="ftc_bench_step_", suffix=".yaml", delete=False) as f:
        f.write(parameters_file_text({"ftc_controller": values}, f"scenario {path}"))
    return ["--params-file", f.name]


def _pct(samples_ns) -> dict:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {"p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2)}


def controller_step_us(steps: int = 20000, warmup: int = 1000, *, profile: bool = False,
                       overrides: dict | None = None, paced: bool = False,
                       scenario: str | None = None) -> dict:
    """Time ``steps`` controller steps (after ``warmup``); see the module doc for the keys.

    ``scenario``: a scenario file to configure the controller from (module doc; the
    ``overrides`` still apply on top), default the paper's arm.
    """
    from ftc_msgs_py.dds import ensure_local_dds

    ensure_local_dds()
    import rclpy
    from rclpy.context import Context

    from rclpy.serialization import serialize_message

    from ftc_msgs_py.convert import joint_state_arrays, make_joint_state, sec_to_stamp

    from ftc_controller.core.law import init_state, step
    from ftc_controller.loop import STEPPED
    from ftc_controller.node import ControllerNode

    ctx = Context()
    args = ["--ros-args"]
    params_file = None
    if scenario is not None:
        args += _scenario_args(scenario)
        params_file = args[-1]
    for k, v in (overrides or {}).items():
        args += ["-p", f"{k}:={v}"]
    rclpy.init(context=ctx, args=args)
    try:
        controller = ControllerNode(context=ctx)
        loop = controller.loop
        law = loop.settings.law
        joints = controller.loop.settings.joints
        msg = make_joint_state(joints)
        if scenario is None:
            states = lambda count: _states(count, law.dt)          # noqa: E731
        else:
            states = lambda count: _scenario_states(law.signals, count, law.dt)   # noqa: E731
        total = []
        statuses = {}
        profiler = None
        if profile:
            import cProfile

            profiler = cProfile.Profile()
        gc.collect()
        callback = controller._on_joint_state_raw
        deadline = time.monotonic()
        for k, (t, q, dq) in enumerate(states(warmup + steps)):
            sec_to_stamp(t, msg.header.stamp)
            msg.position = q
            msg.velocity = dq
            msg.effort = controller._cmd.values.tolist()      # the last torque, as applied
            raw = serialize_message(msg)
            if profiler is not None and k == warmup:
                profiler.enable()
            if paced:
                deadline += 1e-3
                pause = deadline - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            stepped = loop.counters["stepped"]
            t0 = time.perf_counter_ns()
            callback(raw)
            t1 = time.perf_counter_ns()
            if k >= warmup:
                total.append(t1 - t0)
                status = STEPPED if loop.counters["stepped"] > stepped else "other"
                statuses[status] = statuses.get(status, 0) + 1
        if profiler is not None:
            profiler.disable()
        # the parts, on the same inputs
        law_ns, sample_ns, validate_ns = [], [], []
        state = None
        for t, q, dq in states(steps):
            sec_to_stamp(t, msg.header.stamp)
            msg.position = q
            msg.velocity = dq
            a = time.perf_counter_ns()
            _, qa, dqa = joint_state_arrays(msg, joints)
            b = time.perf_counter_ns()
            sample = law.signals.sample_row(t)      # what the node's loop feeds the law
            c = time.perf_counter_ns()
            if state is None:
                state = init_state(t, qa, dqa, law, sample)
            d = time.perf_counter_ns()
            _, state, _ = step(t, qa.tolist(), dqa.tolist(), state, law, sample)
            e = time.perf_counter_ns()
            validate_ns.append(b - a)
            sample_ns.append(c - b)
            law_ns.append(e - d)
        out = {
            "controller_step_us": _pct(total),
            "law_step_us": _pct(law_ns),
            "sample_us": _pct(sample_ns),
            "convert_us": _pct(validate_ns),
            "steps": steps,
            "stepped": statuses.get(STEPPED, 0),
            "funnel_replans": loop.counters["funnel_replans"],
            "neurons": law.rbf.size,
            "joints": len(joints),
            "scenario": scenario or "paper (the two-link arm)",
            "preset": controller.gate.values["preset"],
            "law": law.law,
            "paced_1khz": paced,
            "loadavg_1min": round(os.getloadavg()[0], 2),
            "cpus": os.cpu_count(),
        }
        if profiler is not None:
            import io
            import pstats

            buf = io.StringIO()
            pstats.Stats(profiler, stream=buf).sort_stats("tottime").print_stats(20)
            out["profile"] = buf.getvalue()
        controller.destroy()
        return out
    finally:
        rclpy.shutdown(context=ctx)
        if params_file is not None:
            os.unlink(params_file)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.controller_step", description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="timed steps (default %(default)s)")
    ap.add_argument("--warmup", type=int, default=1000, help="untimed steps first (default %(default)s)")
    ap.add_argument("--json", default=None, help="also write the result to this file")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of the timed steps")
    ap.add_argument("--paced", action="store_true",
                    help="one step per 1 ms deadline (as in the running system) instead of back to back")
    ap.add_argument("--scenario", default=None, metavar="FILE",
                    help="configure the controller from this scenario file (e.g. scenarios/iiwa7.yaml)")
    ap.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE",
                    help="parameter override, e.g. -p preset:=paper")
    a = ap.parse_args(argv)
    overrides = dict(item.split(":=", 1) for item in a.p)
    result = controller_step_us(a.steps, a.warmup, profile=a.profile, overrides=overrides, paced=a.paced,
                                 scenario=a.scenario)
    profile = result.pop("profile", None)
    text = json.dumps(result, indent=2)
    print(text)
    if profile:
        print(profile, file=sys.stderr)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
