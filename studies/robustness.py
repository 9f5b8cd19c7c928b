#!/usr/bin/env python3
"""Monte-Carlo robustness of the presets on the paper's scenario, offline (issue 7).

    python -m studies.robustness                          # 240 runs per controller, 20 s, lc = 0.5
    python -m studies.robustness --runs 400 --lc 1.0 --figure docs/figures/robustness_lc1.png

Every controller sees the same draws (common random numbers, ``--seed``). Per run:

- initial state: half the runs *near* the paper's (q0 + U(-0.05, 0.05) rad, q0' + U(-0.1, 0.1)
  rad/s), half *anywhere* inside the bounds at t = 0 (10 % in from each side, and e1(0) within
  80 % of the tracking bound, so that Assumption 1 and the theorem's premise hold);
- disturbance d(t) of the scenario times U(0, 3);
- plant masses and lengths m1, m2, l1, l2 each times U(0.8, 1.2) (centroid offsets scale with
  their link, inertias m l^2 / 4): the controller keeps the nominal model (20 % mismatch);
- measurement noise: white, 1e-4 rad on q and 1e-4 rad/s on q';
- half the runs one extra control period of delay.

Controllers (:data:`RUNS`): every one of Table 2 (``scripts/reproduce_paper.py``): NPFTCSC
``robust_1khz``, ``paper`` (as printed) and ``npftcsc_tuned``; NPCSC (control_law.md section 6)
with the gains of ``paper``, ``npcsc_1khz`` and ``npcsc_tuned``, through ``core.offline.simulate``
(batched); and the computed-torque PD (``studies.baselines``: nominal M, C and G; more model than
Assumption 3 allows, and no knowledge of the bounds) with its default gains (Kp = 400, Kd = 40)
and its ``TUNED_GAINS`` (``studies/tuning.py``). Prints a markdown table (violation rate
with a 95 % Wilson interval, per bound; IAE quantiles) and draws a figure.
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

#: Every controller of Table 2 (scripts/reproduce_paper.py): name -> (label, law, preset). ``law`` "pd" is
#: the computed-torque PD of studies/baselines.py (preset None: its default gains, Kp 400, Kd 40; "tuned":
#: its TUNED_GAINS from studies/tuning.py).
RUNS = {"robust_1khz": ("NPFTCSC robust_1khz", "npftcsc", "robust_1khz"),
        "paper": ("NPFTCSC paper", "npftcsc", "paper"),
        "npftcsc_tuned": ("NPFTCSC npftcsc_tuned", "npftcsc", "npftcsc_tuned"),
        "npcsc": ("NPCSC (paper gains)", "npcsc", "paper"),
        "npcsc_1khz": ("NPCSC npcsc_1khz", "npcsc", "npcsc_1khz"),
        "npcsc_tuned": ("NPCSC npcsc_tuned", "npcsc", "npcsc_tuned"),
        "pd": ("computed-torque PD, Kp 400, Kd 40", "pd", None),
        "pd_tuned": ("computed-torque PD, tuned", "pd", "tuned")}
CONTROLLERS = tuple(RUNS)
LABELS = {name: label for name, (label, _, _) in RUNS.items()}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robustness.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=240, help="runs per controller (default 240)")
    p.add_argument("--duration", type=float, default=None, help="sim seconds per run (default: the scenario's 20)")
    p.add_argument("--lc", type=float, default=0.5, help="nominal centroid offsets lc1 = lc2 [m] (default 0.5)")
    p.add_argument("--seed", type=int, default=7, help="seed of the draws and the noise (default 7)")
    p.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma separated subset")
    p.add_argument("--gains", nargs="*", default=[], metavar="K=V",
                   help="gain overrides for the law's controllers (not the PD), e.g. k4=8")
    p.add_argument("--figure", default=None, help="PNG to draw (default: none)")
    p.add_argument("--json", default=None, help="per-run results as JSON")
    p.add_argument("--summary", default=None,
                   help="per-controller summary as JSON (what scripts/reproduce_paper.py --robustness reads)")
    p.add_argument("--scenario", default=None, help="scenario YAML (default scenarios/paper.yaml)")
    return p


def draws(scenario, n: int, lc: float, seed: int) -> dict:
    """The per-run draws (see the module doc), ``n`` of them."""
    from arm_scenario.model import ArmModel

    rng = np.random.default_rng(seed)
    s0 = scenario.signals.sample(0.0)
    plo, phi_, vlo, vhi = (np.asarray(getattr(s0, f), float) for f in ("pos_lo", "pos_hi", "vel_lo", "vel_hi"))
    trk = np.asarray(s0.trk_hi, float)
    yd0 = np.asarray(s0.yd, float)
    q0p, dq0p = np.asarray(scenario.q0, float), np.asarray(scenario.dq0, float)

    def e1(q):
        return np.log((q - plo) / (phi_ - q)) - np.log((yd0 - plo) / (phi_ - yd0))

    near = np.arange(n) < n // 2
    q0 = np.empty((n, 2))
    dq0 = np.empty((n, 2))
    for i in range(n):
        while True:
            if near[i]:
                q = q0p + rng.uniform(-0.05, 0.05, 2)
                dq = dq0p + rng.uniform(-0.1, 0.1, 2)
            else:
                q = plo + (phi_ - plo) * rng.uniform(0.1, 0.9, 2)
                dq = vlo + (vhi - vlo) * rng.uniform(0.1, 0.9, 2)
            if np.all((q > plo) & (q < phi_) & (dq > vlo) & (dq < vhi)) and np.all(np.abs(e1(q)) < 0.8 * trk):
                break
        q0[i], dq0[i] = q, dq
    f = rng.uniform(0.8, 1.2, (n, 4))          # m1, m2, l1, l2
    base = scenario.model
    models = []
    for m1, m2, l1, l2 in f:
        models.append(ArmModel(m1=base.m1 * m1, m2=base.m2 * m2, l1=base.l1 * l1, l2=base.l2 * l2,
                               lc1=lc * l1, lc2=lc * l2, g=base.g))
    return {"q0": q0, "dq0": dq0, "near": near, "dscale": rng.uniform(0.0, 3.0, n), "factors": f,
            "models": models, "delay": rng.permutation(np.arange(n) % 2)}


def _progress(label):
    """``progress(k, T)``: a tqdm bar on a terminal, nothing in a log (``ftc_tools.progress``)."""
    from ftc_tools.progress import step_reporter

    return step_reporter(f"{label:34s}")


def run_controller(name, scenario, D, *, lc, duration, seed, gains=None):
    """Metrics (list of dicts, in draw order) of one controller over every draw."""
    from studies.baselines import TUNED_GAINS, simulate_pd
    from ftc_controller.core.offline import Batch, simulate

    n = len(D["q0"])
    out = [None] * n
    for delay in (0, 1):
        idx = np.where(D["delay"] == delay)[0]
        if idx.size == 0:
            continue
        batch = Batch(size=int(idx.size), q0=D["q0"][idx], dq0=D["dq0"][idx],
                      plant_models=[D["models"][i] for i in idx], disturbance_scale=D["dscale"][idx],
                      noise_q=1e-4, noise_dq=1e-4, delay_steps=delay, seed=seed + delay)
        label = f"{name}, delay {delay} ({idx.size} runs)"
        _, law, preset = RUNS[name]
        if law == "pd":
            prog = _progress(label)
            ms = simulate_pd(scenario, batch, lc=lc, duration=duration, **(TUNED_GAINS if preset == "tuned" else {}))
            prog(1, 1)
        else:
            ms = simulate(scenario, lc=lc, law=law, preset=preset, gains=gains or {}, batch=batch,
                          duration=duration, progress=_progress(label)).metrics
        for j, i in enumerate(idx):
            out[i] = ms[j]
    return out


def wilson(k: int, n: int, z: float = 1.96) -> tuple:
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - h), min(1.0, c + h))


def _violated(m) -> dict:
    v = m["violations"]
    any_ = sum(v.values()) > 0 or not m["completed"]
    return {"any": any_, **{k: v[k] > 0 for k in v}}


def _own(name: str, m) -> bool:
    """A bound the controller imposes crossed (or the run not completed): position and velocity, and for
    NPFTCSC also the funnel; NPCSC and the PD impose no funnel (scripts/reproduce_paper.py ``_kept``)."""
    v = m["violations"]
    own = v["position"] + v["velocity"] + (v["tracking"] if RUNS[name][1] == "npftcsc" else 0)
    return own > 0 or not m["completed"]


def table(results: dict, D: dict) -> str:
    lines = ["| controller | runs | violating runs (95 % CI) | position | velocity | tracking | "
             "near paper's start | anywhere inside | violating its own bounds | IAE median [p90] all runs | "
             "IAE median [p90] clean runs |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    near = D["near"]
    for name, ms in results.items():
        vio = [_violated(m) for m in ms]
        n = len(ms)
        k = sum(v["any"] for v in vio)
        lo, hi = wilson(k, n)
        per = {b: sum(v[b] for v in vio) for b in ("position", "velocity", "tracking")}
        kn = sum(v["any"] for v, f in zip(vio, near) if f)
        ka = sum(v["any"] for v, f in zip(vio, near) if not f)
        own = sum(_own(name, m) for m in ms)
        iae = np.array([m["IAE"] if m["completed"] and math.isfinite(m["IAE"]) else np.inf for m in ms])
        clean = np.array([m["IAE"] for m, v in zip(ms, vio) if not v["any"]])

        def q(a):
            if a.size == 0:
                return "n/a"
            med, p90 = np.percentile(a, [50, 90])
            f = (lambda x: f"{x:.3f}" if math.isfinite(x) and x < 1e3 else ("inf" if not math.isfinite(x) else f"{x:.1e}"))
            return f"{f(med)} [{f(p90)}]"
        lines.append(f"| {LABELS[name]} | {n} | {k} = {100 * k / n:.1f} % ({100 * lo:.1f}-{100 * hi:.1f} %) | "
                     f"{per['position']} | {per['velocity']} | {per['tracking']} | {kn}/{int(near.sum())} | "
                     f"{ka}/{int((~near).sum())} | {own} | {q(iae)} | {q(clean)} |")
    return "\n".join(lines)


def summary(rows: list, **meta) -> dict:
    """Per controller, from the per-run rows that ``--json`` writes: the counts and IAE quantiles of :func:`table`.

    ``{**meta, "controllers": {name: {"label", "runs", "violating", "near", "near_violating", "anywhere",
    "anywhere_violating", "own_violating" (:func:`_own`), "position", "velocity", "tracking",
    "iae_median", "iae_p90", "clean_iae_median", "clean_iae_p90"}}}``; a run that did not complete or
    has no finite IAE counts as IAE inf (``None`` in the JSON); a quantile of no runs is ``None``.
    """
    def q(values):
        a = np.asarray(values, dtype=float)
        if a.size == 0:
            return None, None
        return tuple(float(x) if math.isfinite(x) else None for x in np.percentile(a, [50, 90]))

    out = {}
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == name]
        bad = [sum(r["violations"].values()) > 0 or not r["completed"] for r in mine]
        iae = [r["IAE"] if r["completed"] and r["IAE"] is not None else math.inf for r in mine]
        med, p90 = q(iae)
        cmed, cp90 = q([x for x, b in zip(iae, bad) if not b])
        out[name] = {"label": LABELS[name], "runs": len(mine), "violating": sum(bad),
                     "near": sum(r["near"] for r in mine),
                     "near_violating": sum(b for r, b in zip(mine, bad) if r["near"]),
                     "anywhere": sum(not r["near"] for r in mine),
                     "anywhere_violating": sum(b for r, b in zip(mine, bad) if not r["near"]),
                     "own_violating": sum(_own(name, r) for r in mine),
                     **{k: sum(r["violations"][k] > 0 for r in mine) for k in ("position", "velocity", "tracking")},
                     "iae_median": med, "iae_p90": p90, "clean_iae_median": cmed, "clean_iae_p90": cp90}
    return {**meta, "controllers": out}


def figure(results: dict, D: dict, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.5))
    names = list(results)
    near = D["near"]
    width = 0.38
    x = np.arange(len(names))
    for off, (sel, lab) in zip((-width / 2, width / 2), ((near, "near the paper's start"), (~near, "anywhere inside"))):
        rates = [100 * np.mean([_violated(m)["any"] for m, f in zip(results[nm], sel) if f]) for nm in names]
        ax1.bar(x + off, rates, width, label=lab)
    ax1.set_xticks(x, [LABELS[n].replace(" (paper gains)", "") for n in names], rotation=30, ha="right", fontsize=8)
    ax1.set_ylabel("runs violating a bound [%]")
    ax1.set_ylim(0, 100)
    ax1.legend()
    ax1.set_title("constraint violations")
    for nm in names:
        iae = np.sort([m["IAE"] if m["completed"] and math.isfinite(m["IAE"]) else np.inf for m in results[nm]])
        y = np.arange(1, iae.size + 1) / iae.size
        ax2.step(np.clip(iae, 1e-3, 1e3), y, where="post", label=LABELS[nm])
    ax2.set_xscale("log")
    ax2.set_xlabel("IAE (diverged runs drawn at 1e3)")
    ax2.set_ylabel("fraction of runs with IAE <= x")
    ax2.axvline(0.368, color="grey", ls=":", lw=1)
    ax2.text(0.39, 0.5, "IAE of the paper's NPFTCSC", color="grey", fontsize=8, rotation=90)
    ax2.legend(fontsize=8)
    ax2.set_title("IAE distribution")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from arm_scenario.scenario import default_scenario_path, load_scenario

    scenario = load_scenario(args.scenario or str(default_scenario_path()))
    names = [c.strip() for c in args.controllers.split(",")]
    bad = [c for c in names if c not in CONTROLLERS]
    if bad or args.runs < 2:
        sys.stderr.write(f"robustness.py: --controllers: unknown {bad} (known: {', '.join(CONTROLLERS)})\n"
                         if bad else "robustness.py: --runs must be >= 2\n")
        return 2
    D = draws(scenario, args.runs, args.lc, args.seed)
    gains = {}
    for item in args.gains:
        key, _, value = item.partition("=")
        gains[key.strip()] = float(value)
    started = time.perf_counter()
    results = {nm: run_controller(nm, scenario, D, lc=args.lc, duration=args.duration, seed=args.seed, gains=gains)
               for nm in names}
    dur = args.duration if args.duration is not None else scenario.duration
    head = (f"<!-- python -m studies.robustness {' '.join(argv)} : {args.runs} runs per controller, {dur:g} s, "
            f"nominal lc = {args.lc:g} m, seed {args.seed}, {time.perf_counter() - started:.0f} s wall -->")
    print(head)
    print(table(results, D))
    if args.figure:
        figure(results, D, args.figure, f"{args.runs} runs per controller, {dur:g} s, nominal lc = {args.lc:g} m: "
                                        "start, d(t) x U(0,3), 20 % mass/length mismatch, noise 1e-4, 0-1 step delay")
        print(f"\nfigure: {args.figure}")
    if args.json or args.summary:
        rows = [{"controller": nm, "run": i, "near": bool(D["near"][i]), "q0": D["q0"][i].tolist(),
                 "dq0": D["dq0"][i].tolist(), "dscale": float(D["dscale"][i]), "factors": D["factors"][i].tolist(),
                 "delay": int(D["delay"][i]), "IAE": m["IAE"] if math.isfinite(m["IAE"]) else None,
                 "violations": m["violations"], "completed": m["completed"]}
                for nm, ms in results.items() for i, m in enumerate(ms)]
        if args.json:
            Path(args.json).write_text(json.dumps(rows, allow_nan=False))
        if args.summary:
            doc = summary(rows, command=f"python -m studies.robustness {' '.join(argv)}", runs=args.runs,
                          duration=dur, lc=args.lc, seed=args.seed)
            Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
            Path(args.summary).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
