#!/usr/bin/env python3
"""Offline supervised runs (issue 15): random starts inside the bounds, and controller outages.

    python scripts/supervised_check.py starts --runs 1000 --duration 5 --seed 1
    python scripts/supervised_check.py outages --lengths 0.15 0.3 1 3 --phases 1 2.5 4 5.5

Paper scenario, preset robust_1khz, [60, 30] N m (core.supervised.simulate_supervised).
"""

import sys

import _bootstrap

_bootstrap.ensure()

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from arm_scenario.scenario import load_scenario  # noqa: E402
from ftc_controller.core.recovery import braking_decel, viable  # noqa: E402
from ftc_controller.core.supervised import Faults, simulate_supervised  # noqa: E402


def starts(sc, args):
    rng = np.random.default_rng(args.seed)
    x = sc.signals.sample(0.0)
    q0 = rng.uniform(x.pos_lo, x.pos_hi, (args.runs, sc.n))
    dq0 = rng.uniform(x.vel_lo, x.vel_hi, (args.runs, sc.n))
    d_max = np.max(np.abs(sc.disturbance.value(np.linspace(0.0, 20.0 * np.pi, 4001))), axis=0)
    ok = viable(q0, dq0, x, braking_decel(sc.model, [60.0, 30.0], d_max, kappa=1.0))
    t = time.perf_counter()
    r = simulate_supervised(sc, preset=args.preset, q0=q0, dq0=dq0, duration=args.duration)
    m = r.metrics
    print(f"{args.runs} starts, {args.duration} s, seed {args.seed}: {int(ok.sum())} viable "
          f"({time.perf_counter() - t:.0f} s wall)")
    for k in ("position", "velocity"):
        bad = m["violations"][k] > 0
        print(f"  {k}: {int(bad.sum())} runs cross a bound, {int((bad & ok).sum())} of them viable")
    print(f"  end inside: {int(m['end_inside'].sum())}, funnel re-planned: {int((m['replans'] > 0).sum())}, "
          f"max |tau|: {m['max_abs_tau'].max(axis=0).tolist()}")
    print(f"  supervisor: {r.summary}")


def outages(sc, args):
    L, P = (a.ravel() for a in np.meshgrid(args.lengths, args.phases, indexing="ij"))
    r = simulate_supervised(sc, preset=args.preset, batch=L.size, faults=Faults(start=P, length=L),
                            duration=args.duration)
    m = r.metrics
    print("| outage [s] | starts at [s] | back inside after [s] | in configured funnel after that [s] | "
          "largest excursion [rad] | max abs tau [N m] |")
    print("|---|---|---|---|---|---|")
    for i in range(L.size):
        print(f"| {L[i]:g} | {P[i]:g} | {m['time_to_inside'][i]:.3f} | {m['time_to_funnel'][i]:.3f} | "
              f"{m['max_excursion'][i]:.2f} | {m['max_abs_tau'][i].round(1).tolist()} |")
    print(f"supervisor: {r.summary}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("starts", "outages"),
                   help="starts: random starts inside the bounds; outages: controller outages at phases")
    p.add_argument("--scenario", default="scenarios/paper.yaml", help="scenario YAML (default: the paper's)")
    p.add_argument("--preset", default="robust_1khz", help="controller preset (default robust_1khz)")
    p.add_argument("--runs", type=int, default=1000, help="random starts to run (starts; default 1000)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random starts (default 1)")
    p.add_argument("--duration", type=float, default=None, help="simulated time per run [s] (default: per check)")
    p.add_argument("--lengths", type=float, nargs="+", default=[0.15, 0.3, 1.0, 3.0],
                   help="outage lengths [s] (outages)")
    p.add_argument("--phases", type=float, nargs="+", default=[1.0, 2.5, 4.0, 5.5],
                   help="times the outages start at [s] (outages)")
    args = p.parse_args(argv)
    if args.duration is None:
        args.duration = 5.0 if args.what == "starts" else 12.0
    sc = load_scenario(args.scenario)
    (starts if args.what == "starts" else outages)(sc, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
