"""CPU of the controller and the simulator per thread, in a realtime closed loop.

    python -m studies.bench.thread_cpu [--runs N] [--seconds S] [--json FILE]
                                         [-p NAME:=VALUE ...] [--alternate NAME:=VALUE]

Starts ``arm_sim`` (realtime, 1 kHz) and ``ftc_controller`` (preset
``robust_1khz`` unless ``-p`` says otherwise) as real processes in a ROS
domain of their own, lets them settle for 2 s, then reads every thread's
CPU time (``/proc/PID/task/TID/stat``, user + system) over ``--seconds``
of wall clock: the Python main thread and Fast DDS's own threads
(``dds.shm.*`` delivers shared-memory samples, ``dds.ev.*`` runs its timed
events) show separately, which ``scripts/bench.py``'s per-process figure
does not. 100 % is one core. ``--alternate NAME:=VALUE`` runs A (the
``-p`` parameters) and B (the same plus this one) in turn, ``--runs``
each, and prints the medians side by side: on this shared 2-core machine
the same configuration spreads by several CPU points from run to run, so
only alternating runs compare.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["thread_ticks", "measure_once", "main"]

_SETTLE_S = 2.0


def thread_ticks(pid: int) -> dict[int, tuple[str, int]]:
    """``{tid: (thread name, user + system clock ticks)}`` of every thread of ``pid``."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            text = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
        except OSError:                      # the thread ended in between
            continue
        name = text[text.index("(") + 1:text.rindex(")")]
        fields = text[text.rindex(")") + 2:].split()
        out[int(tid)] = (name, int(fields[11]) + int(fields[12]))
    return out


def _shares(before: dict, after: dict, wall: float) -> dict:
    tick = os.sysconf("SC_CLK_TCK")
    threads: dict[str, float] = {}
    for tid, (name, ticks) in after.items():
        pct = 100.0 * (ticks - before.get(tid, (name, 0))[1]) / tick / wall
        # one row per kind of thread: the main thread, then Fast DDS's by prefix
        kind = "main" if tid == min(after) else name.rsplit(".", 1)[0] if name.startswith("dds.") else name
        threads[kind] = threads.get(kind, 0.0) + pct
    return {"total": round(sum(threads.values()), 1),
            "threads": {k: round(v, 1) for k, v in sorted(threads.items(), key=lambda kv: -kv[1])}}


def measure_once(params: dict, seconds: float = 10.0, *, env=None) -> dict:
    """One closed loop: per-thread CPU of both nodes and the simulator's answer latency."""
    from . import procs

    own = env is None
    env = procs.system_env() if own else env
    try:
        with tempfile.TemporaryDirectory(prefix="ftc_thread_cpu_") as d:
            d = Path(d)
            ctl = procs.controller(env, d, **params)
            sim = procs.simulator(env, d, clock="realtime", duration=seconds + _SETTLE_S + 2.0,
                                  wait_for_controller=procs.START_TIMEOUT_S,
                                  stats_file=str(d / "sim_stats.json"))
            try:
                if not sim.wait_for_log("controller found", procs.START_TIMEOUT_S + 5):
                    raise RuntimeError(f"the simulator did not see the controller:\n{sim.log()[-2000:]}")
                time.sleep(_SETTLE_S)
                pids = {"ftc_controller": ctl.pid, "arm_sim": sim.pid}
                before = {k: thread_ticks(p) for k, p in pids.items()}
                t0 = time.monotonic()
                time.sleep(seconds)
                wall = time.monotonic() - t0
                after = {k: thread_ticks(p) for k, p in pids.items()}
                out = {k: _shares(before[k], after[k], wall) for k in pids}
                sim.wait(seconds + 30)
                sim.stop()
                ctl.stop()
                stats = json.loads((d / "sim_stats.json").read_text())
                lat = stats.get("answer_latency_us") or {}
                out["latency_us"] = {"p50": lat.get("p50"), "p99": lat.get("p99")}
                out["rate_hz"] = stats.get("rate_hz")
                out["loadavg_1min"] = round(os.getloadavg()[0], 2)
                return out
            finally:
                sim.close()
                ctl.close()
    finally:
        if own:
            procs.release_env(env)


def _line(label: str, r: dict) -> str:
    c = r["ftc_controller"]
    parts = ", ".join(f"{k} {v:.1f}" for k, v in c["threads"].items() if v >= 0.2)
    return (f"[thread_cpu] {label}: controller {c['total']:.1f} % ({parts}); simulator "
            f"{r['arm_sim']['total']:.1f} %; latency p50 {r['latency_us']['p50']} us; "
            f"load {r['loadavg_1min']}")


def main(argv: list[str] | None = None) -> int:
    from ftc_msgs_py.dds import ensure_local_dds

    ensure_local_dds()
    from . import measure
    from .report import emit_json

    ap = argparse.ArgumentParser(prog="python -m studies.bench.thread_cpu",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs (of each arm with --alternate)")
    ap.add_argument("--seconds", type=float, default=10.0, help="measured wall time per run")
    ap.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE",
                    help="controller parameter (default preset robust_1khz)")
    ap.add_argument("--alternate", default=None, metavar="NAME:=VALUE",
                    help="also run B = the parameters plus this one, alternating with A")
    ap.add_argument("--json", default=None, help="also write the result to this file")
    a = ap.parse_args(argv)
    try:
        arms = {"A": measure.workload_params(None, a.p)}
        if a.alternate:
            arms["B"] = measure.workload_params(None, [*a.p, a.alternate])
    except ValueError as exc:
        ap.error(str(exc))
    runs: dict[str, list] = {k: [] for k in arms}
    for i in range(a.runs):
        for label, params in arms.items():
            r = measure_once(params, a.seconds)
            runs[label].append(r)
            print(_line(f"{label} run {i + 1}/{a.runs}", r), file=sys.stderr, flush=True)
    result = {"params": arms, "seconds": a.seconds, "runs": runs, "median_controller_pct": {
        k: statistics.median(r["ftc_controller"]["total"] for r in v) for k, v in runs.items()}}
    emit_json(result, a.json)
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
