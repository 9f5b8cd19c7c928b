"""Experiment: the controller's ``/joint_states`` queue depth against the loop's latency.

    python -m studies.bench.queue_depth [--depths 1,10] [--repeats 3] [--seconds 10]
                                          [--json FILE]

Runs the recorded closed loop (:func:`.measure.closed_loop_recorded`) per
depth, ``--repeats`` times, the depths interleaved (the machine's load
drifts), the controller's JointState subscription keeping that many messages
(the project's QoS, ``ftc_msgs_py.qos.latest_profile``, keeps 1), and prints, per run, the
latency paired state by state in the bag, the age of the applied torque in
steps, the states the controller never answered and its bound violations. A
controller slower than the states for a moment keeps a standing queue with a
deep subscription and then answers old states; with depth 1 it answers the
newest. Nothing of the project is changed: the depth is set in the
controller's own process before the node is built.
"""

from __future__ import annotations

import argparse
import json
import sys

from . import measure, report

__all__ = ["main"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.queue_depth",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--depths", default="1,10",
                    help="comma-separated queue depths to compare (default %(default)s)")
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="length of each closed-loop run (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per depth, interleaved (default %(default)s)")
    ap.add_argument("--preset", default=measure.WORKLOAD["preset"], help="controller preset (default %(default)s)")
    ap.add_argument("--json", default=None, help="also write the result to this file")
    a = ap.parse_args(argv)
    say = lambda text: print(f"[queue_depth] {text}", file=sys.stderr, flush=True)  # noqa: E731
    depths = [int(x) for x in a.depths.split(",")]
    results: dict = {d: [] for d in depths}
    for k in range(a.repeats):
        for depth in depths:
            say(f"run {k + 1}/{a.repeats}, depth {depth}")
            results[depth].append(measure.closed_loop_recorded(
                a.seconds, params={"preset": a.preset}, joint_state_depth=depth, say=say))
    rows = []
    for depth, runs in results.items():
        for k, r in enumerate(runs, start=1):
            age = r["applied_command_age_steps"]
            c = r["controller"]
            rows.append((f"depth {depth}, run {k}",
                         f"p50 {r['latency_us']['p50']:.0f} / p99 {r['latency_us']['p99']:.0f} us",
                         f"p50 {age.get('p50', float('nan')):.0f} / p99 "
                         f"{age.get('p99', float('nan')):.0f} steps, fresh {age.get('fresh_pct')} %",
                         f"{r['unanswered']} of {r['steps']}",
                         f"{c.get('violations')} of {c.get('stepped')}"))
    print(report.table(rows, header=("JointState queue", "latency paired in the bag",
                                     "age of the applied torque", "unanswered states",
                                     "violations / steps")))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({str(k): v for k, v in results.items()}, f, indent=2, default=str)
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
