"""One tuning procedure for every controller of Table 2 (issue 18; ``docs/npcsc.md``).

The same search, the same objective, for NPFTCSC, NPCSC and the computed-torque PD::

    minimise  the worse IAE over lc = 0.5 and 1 m on the paper's scenario at 1 kHz (offline, 20 s)
    subject to  0 violations of the controller's own bounds (position, velocity; NPFTCSC also
                its tracking funnel) and  CE <= the paper's CE (Table 2: 6.348 NPFTCSC, 6.107
                NPCSC; the PD, which the paper does not have, against 6.348)

with optuna's TPE sampler (seeded) over each law's gains (:data:`SPACES`). A trial that breaks a
constraint scores ``1e3 + violating steps + 10 (CE - CE_paper)^+`` so the sampler still learns
from it. Trials run in batches: ``--batch`` trials are asked at once and simulated as one
``core.offline.Batch`` with per-run gains (the PD: one ``studies.baselines.simulate_pd`` batch), so
a round costs about one run's Python overhead. The discretisation options are the controller's
1 kHz preset's (NPFTCSC: ``robust_1khz`` without ``inv_je_max``, the cap of eq. 16 that issue 18
removes; NPCSC: ``npcsc_1khz``); only gains are searched.

    python -m studies.tuning --controllers npftcsc,npcsc,pd --rounds 8 --batch 6

(the defaults: 48 trials per controller, the search of the shipped ``npftcsc_tuned``,
``npcsc_tuned`` and ``studies.baselines.TUNED_GAINS``; docs/npcsc.md) prints the best gains per
controller and their IAE / ISE / CE / violations (a markdown table), and logs every round (trials,
best score and gains, wall time) to stderr. With the same seed and ``--batch`` a longer search
repeats a shorter one's trials first.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

__all__ = ["SPACES", "BASES", "PAPER_CE", "score", "tune", "main"]

#: controller -> {gain: (low, high, log scale)} searched.
SPACES = {
    "npftcsc": {"k2": (2.0, 12.0, False), "k4": (1.0, 8.0, False), "eta": (1.0, 100.0, True)},
    "npcsc": {"k2": (0.5, 8.0, False), "k4": (1.0, 20.0, False), "eta": (1.0, 1000.0, True)},
    "pd": {"kp": (10.0, 2000.0, True), "kd": (2.0, 100.0, True)},
}
#: controller -> (law, preset, option overrides) of the runs (the PD: None).
BASES = {
    "npftcsc": ("npftcsc", "robust_1khz", {"inv_je_max": math.inf}),
    "npcsc": ("npcsc", "npcsc_1khz", {}),
    "pd": None,
}
#: The CE each controller may not exceed (the paper's Table 2; the PD against NPFTCSC's).
PAPER_CE = {"npftcsc": 6.348, "npcsc": 6.107, "pd": 6.348}


def score(controller: str, m: dict) -> float:
    """The objective of one run's metrics: IAE if feasible, else ``1e3 +`` the size of the breach."""
    v = m["violations"]
    bad = v["position"] + v["velocity"] + (v["tracking"] if controller == "npftcsc" else 0)
    over = max(0.0, m["CE"] - PAPER_CE[controller]) if math.isfinite(m["CE"]) else 1e3
    if not m["completed"] or not math.isfinite(m["IAE"]):
        return 1e6
    if bad or over > 0.0:
        return 1e3 + bad + 10.0 * over
    return float(m["IAE"])


def _run_batch(controller, scenario, gains: dict, lc, duration):
    """Metrics of one batch: ``gains`` maps each searched gain to a ``(B,)`` array."""
    from ftc_controller.core.offline import Batch, simulate

    size = len(next(iter(gains.values())))
    if controller == "pd":
        from studies.baselines import simulate_pd

        return simulate_pd(scenario, Batch(size=size), lc=lc, duration=duration,
                           kp=np.asarray(gains["kp"])[:, None], kd=np.asarray(gains["kd"])[:, None])
    law, preset, options = BASES[controller]
    return simulate(scenario, lc=lc, law=law, preset=preset, options=options, duration=duration,
                    batch=Batch(size=size, gains={k: np.asarray(v, dtype=float) for k, v in gains.items()})).metrics


def tune(controller: str, scenario, *, rounds: int, batch: int, lc: float, duration, seed: int):
    """Run the search over the centroid readings ``lc``; returns ``(best gains, worst-lc metrics, trials)``."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    space = SPACES[controller]
    best = (math.inf, None, None)
    started = time.monotonic()
    for r in range(rounds):
        trials = [study.ask() for _ in range(batch)]
        values = [{g: t.suggest_float(g, lo, hi, log=log) for g, (lo, hi, log) in space.items()} for t in trials]
        per_lc = [_run_batch(controller, scenario, {g: [v[g] for v in values] for g in space}, c, duration)
                  for c in lc]
        for j, (t, v) in enumerate(zip(trials, values)):
            runs = [ms[j] for ms in per_lc]
            m = max(runs, key=lambda r: score(controller, r))       # the worse centroid reading counts
            s = score(controller, m)
            study.tell(t, s)
            if s < best[0]:
                best = (s, v, m)
        sys.stderr.write(f"[tuning] {controller} round {r + 1}/{rounds}: {(r + 1) * batch} trials, best score "
                         f"{best[0]:.6g} at {best[1]}, {time.monotonic() - started:.0f} s\n")
        sys.stderr.flush()
    return best[1], best[2], rounds * batch


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m studies.tuning", description=__doc__.split("\n\n")[0])
    p.add_argument("--controllers", default="npftcsc,npcsc,pd",
                   help="comma-separated, of npftcsc, npcsc, pd (default: all three)")
    p.add_argument("--rounds", type=int, default=8, help="batches of trials per controller (default 8)")
    p.add_argument("--batch", type=int, default=6, help="trials per batch, run as one offline batch (default 6)")
    p.add_argument("--lc", type=float, nargs="+", default=[0.5, 1.0],
                   help="centroid offsets lc1 = lc2 [m], every trial runs at each (default: 0.5 1.0)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's 20)")
    p.add_argument("--seed", type=int, default=18, help="seed of the TPE sampler (default 18)")
    return p


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from arm_scenario.scenario import default_scenario_path, load_scenario

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = [c for c in names if c not in SPACES]
    if unknown:
        sys.stderr.write(f"tuning: unknown controller(s) {', '.join(unknown)} (known: {', '.join(SPACES)})\n")
        return 2
    scenario = load_scenario(default_scenario_path())
    print(f"<!-- python -m studies.tuning --controllers {','.join(names)} --rounds {args.rounds} --batch "
          f"{args.batch} --lc {' '.join(f'{c:g}' for c in args.lc)} --seed {args.seed} -->")
    print("| controller | trials | wall [s] | best gains | IAE | ISE | CE | violations P V T (the worse lc) |")
    print("|---|---|---|---|---|---|---|---|")
    for c in names:
        started = time.monotonic()
        gains, m, n = tune(c, scenario, rounds=args.rounds, batch=args.batch, lc=args.lc,
                           duration=args.duration, seed=args.seed)
        v = m["violations"]
        text = ", ".join(f"{k} = {val:.4g}" for k, val in gains.items())
        print(f"| {c} | {n} | {time.monotonic() - started:.0f} | {text} | {m['IAE']:.4g} | {m['ISE']:.4g} | "
              f"{m['CE']:.4g} | {v['position']} {v['velocity']} {v['tracking']} |", flush=True)
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main(sys.argv[1:]))
