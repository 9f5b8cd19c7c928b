#!/usr/bin/env python3
"""What robust_1khz needs to keep its bounds under the realtime loop's timing (studies.timing_model).

    python -m studies.timing_study                          # the study: table + JSON + figure in runs/timing_study
    python -m studies.timing_study --seeds 4 --lc 1.0 --levels loaded
    python -m studies.timing_study --config 'g50=gamma:50'
    python -m studies.timing_study --stall-sweep 0.02,0.05,0.1 --levels loaded
    python -m studies.timing_study --calibrate              # fit the timing model to the realtime bags in runs/
    python -m studies.timing_study --replay runs/20261213-181745/bag --lc 1.0   # a bag's own timing

The study runs, for each centroid offset ``--lc``, load level (``studies.timing_model.LEVELS``) and
candidate configuration, ``--seeds`` seeded runs of the paper scenario (20 s at 1 kHz, RK4 plant,
actuator limit [60, 30] N m, command_timeout 0.1 s as arm_sim) and tabulates the runs that violated a bound,
the violating steps per run, IAE / ISE (median and worst) and CE. ``--stall-sweep`` instead forces a
stall of each given length [s] every ``--stall-every`` seconds on top of a level, to find the length
at which a configuration breaks.

``--calibrate`` reads every realtime bag under ``runs/`` (or ``--bags``): which states the controller
answered (the diagnostics) and which answer acted over each step (the JointState effort matched to
the answers' clipped torques, ``studies/replay_timing.py``), and fits the timing model's latency
distribution (lognormal p50 / p99, stall probability and mean length) to each bag's answered fraction
and delay histogram by a grid search of the timing alone. ``--replay BAG ...`` runs the configurations on
those bags' own timing instead of a drawn one (as ``studies/replay_timing.py``, with the model's
command_timeout and ``applied``).
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: Candidate configurations: name -> {gain or option: value} over robust_1khz. The preset has had
#: applied_torque (corrected over the one step the effort reports) since 38c3c11; the tables of
#: docs/timing_model.md measured before that call it "+applied(dt)" ("+applied" integrated the
#: correction over the whole interval since the last answered state, a variant no longer in the law).
CONFIGS = {
    "robust_1khz": {},
    "-applied": {"applied_torque": False},
}

_STATE = {}


def _parse_config(text):
    """``NAME=key:value,key:value`` -> (name, overrides); values are YAML."""
    import yaml

    name, sep, rest = text.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"--config: expected NAME=key:value,..., got {text!r}")
    out = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, sep, value = item.partition(":")
        if not sep:
            raise ValueError(f"--config {name}: expected key:value, got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return name.strip(), out


def _split(overrides):
    from ftc_controller.core.presets import GAIN_NAMES

    gains = {k: float(v) for k, v in overrides.items() if k in GAIN_NAMES}
    options = {k: v for k, v in overrides.items() if k not in GAIN_NAMES}
    return gains, options


def _scenario():
    if "sc" not in _STATE:
        from arm_scenario.scenario import default_scenario_path, load_scenario

        _STATE["sc"] = load_scenario(default_scenario_path())
    return _STATE["sc"]


def _one(job):
    """One seeded run: job = (config name, overrides, lc, level name, TimingParams, seed, duration)."""
    from studies import timing_model as tm

    name, overrides, lc, lvl, params, seed, duration, timeout = job
    gains, options = _split(dict(overrides))
    t0 = time.perf_counter()
    r = tm.run(_scenario(), params, seed=seed, lc=lc, preset="robust_1khz", gains=gains, options=options,
               duration=duration, torque_limit=tm.TORQUE_LIMIT, command_timeout=timeout)
    m = r["metrics"]
    v = m["violations"]
    first = [x for x in m["first_violation"].values() if x is not None]
    return {"config": name, "lc": lc, "level": lvl, "seed": seed,
            "violations": int(v["position"] + v["velocity"] + v["tracking"]),
            "violations_pvt": [v["position"], v["velocity"], v["tracking"]],
            "first_violation": min(first) if first else None, "completed": bool(m["completed"]),
            "IAE": m["IAE"], "ISE": m["ISE"], "CE": m["CE"], "timing": r["timing"],
            "wall_s": time.perf_counter() - t0}


def _finite(x):
    return x is not None and isinstance(x, float) and math.isfinite(x)


def _progress(total, unit="run"):
    """A tqdm bar of ``total`` runs or bags on a terminal, nothing in a log (``ftc_tools.progress``)."""
    from ftc_tools.progress import bar

    return bar(total, f"{unit}s", unit=unit, leave=True)


def _map(jobs, workers):
    out = []
    with _progress(len(jobs)) as shown:
        if workers <= 1:
            for j in jobs:
                out.append(_one(j))
                shown.update()
            return out
        import multiprocessing as mp

        with mp.get_context("fork").Pool(workers) as pool:
            for r in pool.imap_unordered(_one, jobs):
                out.append(r)
                shown.update()
    return out


def _summarize(rows):
    """Group the runs by (lc, level, config): the table's cells."""
    groups = {}
    for r in rows:
        groups.setdefault((r["lc"], r["level"], r["config"]), []).append(r)
    cells = []
    for (lc, lvl, name), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["seed"])
        viol = np.array([r["violations"] for r in rs])
        iae = np.array([r["IAE"] if _finite(r["IAE"]) else np.inf for r in rs])
        ise = np.array([r["ISE"] if _finite(r["ISE"]) else np.inf for r in rs])
        ce = np.array([r["CE"] if _finite(r["CE"]) else np.inf for r in rs])
        firsts = [r["first_violation"] for r in rs if r["first_violation"] is not None]
        cells.append({
            "lc": lc, "level": lvl, "config": name, "runs": len(rs),
            "violating_runs": int(np.sum(viol > 0)), "violation_rate": float(np.mean(viol > 0)),
            "violations_per_run": float(np.mean(viol)),
            "IAE_median": float(np.median(iae)), "IAE_worst": float(np.max(iae)),
            "ISE_median": float(np.median(ise)), "ISE_worst": float(np.max(ise)),
            "CE_median": float(np.median(ce)),
            "earliest_violation": min(firsts) if firsts else None,
            "answered": float(np.mean([r["timing"]["answered"] for r in rs])),
            "delay_gt10": float(np.mean([r["timing"]["delay_gt10"] for r in rs])),
            "timed_out_steps": int(sum(r["timing"]["timed_out_steps"] for r in rs)),
        })
    return cells


def _g(x, fmt):
    return "inf" if not math.isfinite(x) else format(x, fmt)


def _markdown(cells, configs, title_extra=""):
    head = ("| lc | level | config | violating runs | violating steps / run | IAE median / worst | "
            "ISE median / worst | CE median | earliest violation [s] |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    order = {n: i for i, n in enumerate(configs)}
    for c in sorted(cells, key=lambda c: (c["lc"], str(c["level"]), order.get(c["config"], 99))):
        ev = "-" if c["earliest_violation"] is None else f"{c['earliest_violation']:.3f}"
        lines.append(f"| {c['lc']:g} | {c['level']} | {c['config']} | {c['violating_runs']}/{c['runs']} | "
                     f"{c['violations_per_run']:.0f} | {_g(c['IAE_median'], '.4f')} / {_g(c['IAE_worst'], '.4g')} | "
                     f"{_g(c['ISE_median'], '.5f')} / {_g(c['ISE_worst'], '.4g')} | {_g(c['CE_median'], '.3f')} | {ev} |")
    return "\n".join(lines)


def _figure(cells, configs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lcs = sorted({c["lc"] for c in cells})
    levels = list(dict.fromkeys(c["level"] for c in cells))
    fig, axes = plt.subplots(1, len(lcs), figsize=(6 * len(lcs), 4), squeeze=False)
    w = 0.8 / max(1, len(configs))
    for ax, lc in zip(axes[0], lcs):
        for i, name in enumerate(configs):
            ys = []
            for lvl in levels:
                c = [c for c in cells if c["lc"] == lc and c["level"] == lvl and c["config"] == name]
                ys.append(c[0]["violation_rate"] if c else np.nan)
            ax.bar(np.arange(len(levels)) + (i - (len(configs) - 1) / 2) * w, ys, w, label=name)
        ax.set_xticks(range(len(levels)))
        ax.set_xticklabels([str(v) for v in levels])
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("runs with a violation")
        ax.set_title(f"lc = {lc:g} m")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ calibration

def _default_bags():
    bags = []
    for b in sorted(ROOT.glob("runs/**/bag")):
        for s in (b.parent / "summary.json", b.parent.parent / "summary_row.json"):
            if s.exists():
                try:
                    if json.loads(s.read_text()).get("clock") == "realtime":
                        bags.append(b)
                except ValueError:
                    pass
                break
    return bags


def _bag_timing(bag):
    """Measured: answered fraction, delay histogram at the acting step, the controller's compute time."""
    import replay_timing
    from ftc_msgs_py import names
    from ftc_tools import bag_reader

    ans, applied = replay_timing.timing(str(bag))
    N = len(applied)
    ok = applied >= 0
    dly = np.arange(N)[ok] - ans[applied[ok]]
    d = bag_reader.open_bag(str(bag)).read()
    tr = bag_reader.trace_from_diagnostics(d[names.TOPIC_DIAGNOSTICS])
    comp = np.asarray(tr.get("compute_us", []), dtype=float)
    return {"answered": len(ans) / (N + 1), "unmatched_steps": float(np.mean(~ok)),
            "delay_hist": {str(v): float(np.mean(dly == v)) for v in range(4)},
            "delay_gt10": float(np.mean(dly > 10)), "delay_max": int(dly.max()),
            "compute_us": {q: float(np.percentile(comp, q)) for q in (50, 90, 99)} if comp.size else None}


def _bag_schedule(bag):
    """The bag's own timing as a ``studies.timing_model.Schedule``: the states answered and the step from
    which each answer acted (``replay_timing.timing``); an answer that never acted (superseded in the
    same step) gets the step of the next one that did."""
    import replay_timing
    from studies import timing_model as tm

    ans, applied = replay_timing.timing(str(bag))
    N = len(applied)
    first = np.full(len(ans), -1, dtype=np.int64)
    for k in range(N - 1, -1, -1):
        if applied[k] >= 0:
            first[applied[k]] = k
    nxt = N
    for i in range(len(ans) - 1, -1, -1):
        if first[i] < 0 or first[i] > nxt:
            first[i] = nxt
        nxt = first[i]
    answered = np.zeros(N, dtype=bool)
    act = np.full(N, -1, dtype=np.int64)
    keep = ans < N
    answered[ans[keep]] = True
    act[ans[keep]] = first[keep]
    return tm.Schedule(answered, act, np.where(answered, np.nan, np.nan))


def replay(args) -> int:
    """Each configuration on each bag's own timing (deterministic: one run per bag, config and lc)."""
    configs = _configs(args)
    lcs = [float(x) for x in args.lc.split(",")]
    jobs = []
    for bag in args.replay:
        sch = _bag_schedule(bag)
        tag = str(Path(bag).resolve().relative_to(ROOT)).removeprefix("runs/").removesuffix("/bag")
        for lc in lcs:
            for name, ov in configs.items():
                jobs.append((name, ov, lc, tag, sch, 0, min(args.duration, sch.answered.shape[0] * 1e-3),
                             args.command_timeout))
    rows = _map(jobs, args.workers)
    cells = _summarize(rows)
    md = _markdown(cells, list(configs))
    print(md)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.name}.md").write_text(f"<!-- python -m studies.timing_study {' '.join(sys.argv[1:])} -->\n{md}\n")
    print(f"wrote {out / f'{args.name}.md'}")
    return 0


def _vec(st):
    h = st["delay_hist"]
    return np.array([st["answered"], h["0"], h["1"], h["2"], h["3"], st["delay_gt10"]])


_WEIGHTS = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 4.0])
_GRID = {
    "lat_p50": [3e-4, 5e-4, 7e-4, 9e-4, 1.1e-3, 1.3e-3],
    "ratio": [1.5, 2.0, 3.0, 4.5, 7.0],
    "stall_prob": [0.0, 0.003, 0.01, 0.02, 0.04],
    "stall_mean": [0.004, 0.01, 0.02, 0.04],
}


def _model_vec(params, seeds=(0, 1), T=20000):
    from studies import timing_model as tm

    vs = []
    for s in seeds:
        sch = tm.schedule(T, 1e-3, params, s)
        src, to = tm.acting(sch, T, 1e-3)
        vs.append(_vec(tm.timing_stats(src, sch.answered, to)))
    return np.mean(vs, axis=0)


def _fit_one(target):
    from studies.timing_model import TimingParams

    best = None
    for p50 in _GRID["lat_p50"]:
        for ratio in _GRID["ratio"]:
            for sp in _GRID["stall_prob"]:
                for sm in (_GRID["stall_mean"] if sp > 0 else [0.0]):
                    p = TimingParams(lat_p50=p50, lat_p99=p50 * ratio, stall_prob=sp, stall_mean=sm, stall_max=0.2)
                    v = _model_vec(p, seeds=(0,), T=10000)
                    loss = float(np.sum(_WEIGHTS * (v - target) ** 2))
                    if best is None or loss < best[0]:
                        best = (loss, p)
    return best


def _fit_job(bag):
    try:
        st = _bag_timing(bag)
    except (ValueError, IndexError, KeyError) as exc:     # a bag with no answer at all
        return {"bag": str(Path(bag).relative_to(ROOT)), "error": f"{type(exc).__name__}: {exc}"}
    loss, p = _fit_one(_vec(st))
    fitted = _model_vec(p)
    return {"bag": str(Path(bag).relative_to(ROOT)), "measured": st,
            "fit": {"lat_p50": p.lat_p50, "lat_p99": p.lat_p99, "stall_prob": p.stall_prob,
                    "stall_mean": p.stall_mean, "stall_max": p.stall_max, "loss": loss},
            "model": dict(zip(("answered", "d0", "d1", "d2", "d3", "gt10"), fitted.tolist()))}


def calibrate(args) -> int:
    bags = [Path(b) for b in args.bags] if args.bags else _default_bags()
    if not bags:
        sys.stderr.write("timing_study.py: --calibrate: no realtime bag found under runs/\n")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with _progress(len(bags), "bag") as shown:
        if args.workers > 1:
            import multiprocessing as mp

            with mp.get_context("fork").Pool(args.workers) as pool:
                for r in pool.imap_unordered(_fit_job, [str(b) for b in bags]):
                    rows.append(r)
                    shown.update()
        else:
            for b in bags:
                rows.append(_fit_job(str(b)))
                shown.update()
    rows.sort(key=lambda r: r["bag"])
    for r in rows:
        if "error" in r:
            sys.stderr.write(f"timing_study.py: {r['bag']}: skipped ({r['error']})\n")
    rows = [r for r in rows if "error" not in r]
    lines = ["| bag | answered | delay 0 / 1 / 2 / 3 / >10 (max) | compute p50/p99 [us] | fit: p50 / p99 [ms], "
             "stall prob, mean [ms] | model: answered, delay 0 / 1 / 2 / 3 / >10 |", "|---|---|---|---|---|---|"]
    for r in rows:
        m, f, mo = r["measured"], r["fit"], r["model"]
        h = m["delay_hist"]
        cu = m["compute_us"] or {}
        lines.append(f"| {r['bag'].removeprefix('runs/').removesuffix('/bag')} | {m['answered']:.3f} | "
                     f"{h['0']:.2f} / {h['1']:.2f} / {h['2']:.2f} / {h['3']:.2f} / {m['delay_gt10']:.3f} ({m['delay_max']}) | "
                     f"{cu.get(50, float('nan')):.0f} / {cu.get(99, float('nan')):.0f} | "
                     f"{f['lat_p50'] * 1e3:.2g} / {f['lat_p99'] * 1e3:.2g}, {f['stall_prob']:g}, {f['stall_mean'] * 1e3:g} | "
                     f"{mo['answered']:.3f}, {mo['d0']:.2f} / {mo['d1']:.2f} / {mo['d2']:.2f} / {mo['d3']:.2f} / {mo['gt10']:.3f} |")
    md = "\n".join(lines)
    print(md)
    (out / "calibration.md").write_text(md + "\n")
    (out / "calibration.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out / 'calibration.md'}, {out / 'calibration.json'}")
    return 0


# ------------------------------------------------------------------ study

def _configs(args):
    configs = dict(CONFIGS)
    for text in args.config:
        name, ov = _parse_config(text)
        configs[name] = ov
    if args.only:
        keep = [s.strip() for s in args.only.split(",")]
        unknown = [k for k in keep if k not in configs]
        if unknown:
            raise ValueError(f"--only: unknown configuration {unknown[0]!r} (known: {', '.join(configs)})")
        configs = {k: configs[k] for k in keep}
    return configs


def study(args) -> int:
    from studies import timing_model as tm

    configs = _configs(args)
    lcs = [float(x) for x in args.lc.split(",")]
    levels = [s.strip() for s in args.levels.split(",")]
    for lvl in levels:
        tm.level(lvl)
    jobs = []
    if args.stall_sweep:
        import dataclasses

        lengths = [float(x) for x in args.stall_sweep.split(",")]
        for lvl in levels:
            base = tm.level(lvl)
            for L in lengths:
                # a stall of exactly L about every --stall-every s: probability per answer ~ dt / stall_every
                p = dataclasses.replace(base, stall_prob=min(1.0, 1e-3 / args.stall_every), stall_mean=1e9, stall_max=L)
                for lc in lcs:
                    for name, ov in configs.items():
                        for s in range(args.seeds):
                            jobs.append((name, ov, lc, f"{lvl}+stall{L * 1e3:g}ms", p, s, args.duration,
                                         args.command_timeout))
    else:
        for lc in lcs:
            for lvl in levels:
                for name, ov in configs.items():
                    for s in range(args.seeds):
                        jobs.append((name, ov, lc, lvl, tm.level(lvl), s, args.duration, args.command_timeout))
    sys.stderr.write(f"timing_study: {len(jobs)} runs of {args.duration:g} s on {args.workers} worker(s)\n")
    rows = _map(jobs, args.workers)
    cells = _summarize(rows)
    md = _markdown(cells, list(configs))
    cmd = "python -m studies.timing_study " + " ".join(sys.argv[1:])
    print(md)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = args.name
    (out / f"{stem}.md").write_text(f"<!-- {cmd} -->\n{md}\n")
    levels_json = {lvl: vars(tm.level(lvl)) for lvl in levels}
    (out / f"{stem}.json").write_text(json.dumps({"command": cmd, "configs": configs, "levels": levels_json,
                                                   "cells": cells, "runs": rows}, indent=1, default=str) + "\n")
    try:
        _figure(cells, list(configs), out / f"{stem}.png")
        fig = f", {out / f'{stem}.png'}"
    except ImportError:
        fig = " (no matplotlib: no figure)"
    print(f"wrote {out / f'{stem}.md'}, {out / f'{stem}.json'}{fig}")
    return 0


def _parser():
    p = argparse.ArgumentParser(prog="timing_study.py", description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--calibrate", action="store_true", help="fit the timing model to the realtime bags instead")
    p.add_argument("--bags", nargs="*", default=None, help="bag directories for --calibrate (default: realtime ones in runs/)")
    p.add_argument("--replay", nargs="*", default=None, metavar="BAG",
                   help="instead: run the configurations on these bags' own timing (answered states, acting steps)")
    p.add_argument("--seeds", type=int, default=10, help="seeded runs per cell (default 10)")
    p.add_argument("--lc", default="0.5,1.0", help="centroid offsets lc1 = lc2 [m], comma-separated")
    p.add_argument("--levels", default="quiet,loaded,late,stressed", help="load levels of studies.timing_model.LEVELS")
    p.add_argument("--config", action="append", default=[], metavar="NAME=k:v,...",
                   help="an extra candidate over robust_1khz (gains and options by name; repeatable)")
    p.add_argument("--only", default=None, help="comma-separated configurations to run (default: all)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    p.add_argument("--stall-sweep", default=None, metavar="S,S,...",
                   help="instead: forced stalls of these lengths [s] on top of each level")
    p.add_argument("--stall-every", type=float, default=2.0, help="mean seconds between forced stalls (default 2)")
    p.add_argument("--command-timeout", type=float, default=None,
                   help="the simulator's command_timeout [s] (default: arm_sim's, "
                        "studies.timing_model.COMMAND_TIMEOUT_S; 0 holds the last command)")
    p.add_argument("--workers", type=int, default=2, help="processes (at most 2; default 2)")
    p.add_argument("--out", default=str(ROOT / "runs" / "timing_study"), help="output directory")
    p.add_argument("--name", default="study", help="file stem of the outputs (default 'study')")
    return p


def main(argv) -> int:
    args = _parser().parse_args(argv)
    if args.command_timeout is None:
        from studies.timing_model import COMMAND_TIMEOUT_S

        args.command_timeout = COMMAND_TIMEOUT_S
    if not 1 <= args.workers <= 2:
        sys.stderr.write(f"timing_study.py: --workers: 1 or 2 (the machine is shared), got {args.workers}\n")
        return 2
    if args.seeds < 1:
        sys.stderr.write(f"timing_study.py: --seeds: must be >= 1, got {args.seeds}\n")
        return 2
    try:
        if args.calibrate:
            return calibrate(args)
        return replay(args) if args.replay else study(args)
    except ValueError as exc:
        sys.stderr.write(f"timing_study.py: {exc}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
