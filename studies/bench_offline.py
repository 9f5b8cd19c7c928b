#!/usr/bin/env python3
"""Wall and CPU time of the offline simulator: one 20 s run at 1 kHz and 256 batched runs.

    python -m studies.bench_offline [--repeats 3] [--batch 256] [--json FILE]

Workload: the paper scenario (``scenarios/paper.yaml``, 81 neurons, RK4 with
2 sub-steps) with the paper's gains. With the printed law at 1 kHz the run
crosses a bound at t = 0.084 s and stops when its numbers blow up
(control_law.md section 8), so the 20 s workload is NPFTCSC with the option
``tracking_map = false`` (observer, finite-time terms and weight update as
printed, identity tracking map), which keeps every bound for 20 s: the same
per-step work. The batch draws per-run initial states around ``q(0)``,
``q'(0)`` and per-run disturbance amplitudes. Medians of ``--repeats`` runs
(the machine may be shared: the load average is printed with them).
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="bench_offline.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3,
                   help="runs of each workload; the medians are printed (default %(default)s)")
    p.add_argument("--batch", type=int, default=256, help="runs in the batched workload (default %(default)s)")
    p.add_argument("--batch-repeats", type=int, default=1,
                   help="repeats of the batched workload (default %(default)s)")
    p.add_argument("--json", default=None, help="also write the numbers to this file")
    args = p.parse_args(argv)

    import numpy as np

    from ftc_controller.core.offline import Batch, simulate
    from arm_scenario.scenario import default_scenario_path, load_scenario
    from studies.bench import report

    sc = load_scenario(default_scenario_path())
    opts = {"tracking_map": False}
    out = {"load_avg_before": os.getloadavg()}

    w, c, r = _timed(lambda: simulate(sc))
    out["paper_preset_1khz"] = {"wall_s": w, "cpu_s": c, "steps": r.metrics["steps"],
                                "completed": r.metrics["completed"]}
    single = [_timed(lambda: simulate(sc, options=opts)) for _ in range(args.repeats)]
    m = single[0][2].metrics
    out["single_20s_1khz"] = {"wall_s": [s[0] for s in single], "cpu_s": [s[1] for s in single],
                              "median_wall_s": statistics.median(s[0] for s in single),
                              "median_cpu_s": statistics.median(s[1] for s in single),
                              "steps": m["steps"], "completed": m["completed"], "violations": m["violations"]}

    rng = np.random.default_rng(0)
    B = args.batch
    batch = Batch(size=B, q0=sc.q0 + rng.uniform(-0.05, 0.05, (B, 2)),
                  dq0=sc.dq0 + rng.uniform(-0.05, 0.05, (B, 2)),
                  disturbance_scale=rng.uniform(0.5, 1.5, B))
    runs = [_timed(lambda: simulate(sc, options=opts, batch=batch)) for _ in range(args.batch_repeats)]
    done = sum(mm["completed"] for mm in runs[0][2].metrics)
    out[f"batched_{B}"] = {"wall_s": [s[0] for s in runs], "cpu_s": [s[1] for s in runs],
                           "median_wall_s": statistics.median(s[0] for s in runs),
                           "median_cpu_s": statistics.median(s[1] for s in runs),
                           "runs_completed": done}
    out["load_avg_after"] = os.getloadavg()
    out["offline_run_s"] = out["single_20s_1khz"]["median_wall_s"]
    out[f"batched_{B}_s"] = out[f"batched_{B}"]["median_wall_s"]
    report.emit_json(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
