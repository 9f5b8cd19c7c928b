"""The fault campaign of issue 15 (``scripts/fault_campaign.py``): realtime through ROS, and offline.

    python scripts/fault_campaign.py                                   # every fault, 5 runs each, and offline
    python scripts/fault_campaign.py --faults stall_300ms,foreign --runs 2 --offline-starts 200
    python scripts/fault_campaign.py --offline-only                    # no ROS: starts and outages offline

Realtime (:mod:`.realtime`): ``--runs`` runs per fault (:mod:`.faults`), each a fresh controller
and simulator, ``--duration`` sim seconds, the fault at a random phase (uniform from 1 s to
``duration - length - 6 s``, at least 1 s). Offline (:mod:`.offline`): ``--offline-starts``
random starts inside the bounds, ``--offline-outside`` states outside them and
``--outage-runs`` outages per length, ``--batch`` rows per call. Prints a markdown table per
part (:mod:`.report`), writes ``fault_campaign.json``, ``tables.md`` and the figure of one
recovery (``recovery.png``: the realtime run that went farthest past a bound and ended inside;
``offline_recovery.png``: a 3 s outage offline) to ``--out`` (default ``runs/fault_campaign/<stamp>``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from studies import ROOT

from . import offline
from .faults import RECOVERY_WINDOW_S, select_faults
from .report import markdown_table, recovery_figure, summarise, write_json

__all__ = ["main", "parser"]

#: realtime columns beside the common ones: the share of the simulator's states the probe took
#: (and judged; below 100 it lost some), the share the controller answered (stepped), the most
#: states one run's controller never received, its restarts and not-engaged states (all runs),
#: the largest 1-minute load average at a run's end
_RT_EXTRA = (("probe took min [%]", "probe_min_pct", "{:.2f}"),
             ("answered min [%]", "answered_min_pct", "{:.2f}"), ("missed max", "missed_max", "{}"),
             ("restarts", "restarts", "{}"), ("not engaged", "not_engaged", "{}"), ("failed", "failed", "{}"),
             ("load max", "load_max", "{:.1f}"))
_STARTS_EXTRA = (("viable", "viable", "{}"), ("viable with a violation", "viable_crossing", "{}"))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fault_campaign.py", description=__doc__.splitlines()[0])
    p.add_argument("--faults", default=None, help="comma-separated faults (default all): " + ", ".join(
        f.name for f in select_faults(None)))
    p.add_argument("--runs", type=int, default=5, help="realtime runs per fault (default 5)")
    p.add_argument("--duration", type=float, default=12.0, help="sim seconds per realtime run (default 12)")
    p.add_argument("--seed", type=int, default=1, help="seed of the phases and the offline starts (default 1)")
    p.add_argument("--scenario", default=None, help="scenario file (default scenarios/paper.yaml)")
    p.add_argument("--preset", default="robust_1khz", help="controller preset (default robust_1khz)")
    p.add_argument("--out", default=None, help="output folder (default runs/fault_campaign/<stamp>)")
    part = p.add_mutually_exclusive_group()
    part.add_argument("--offline-only", action="store_true", help="the offline part alone (no ROS)")
    part.add_argument("--realtime-only", action="store_true", help="the realtime part alone")
    p.add_argument("--offline-starts", type=int, default=1000, help="random starts inside the bounds (1000)")
    p.add_argument("--offline-outside", type=int, default=200, help="random states outside the bounds (200)")
    p.add_argument("--outage-runs", type=int, default=13, help="offline outages per length (13)")
    p.add_argument("--batch", type=int, default=250, help="offline runs per simulate_supervised call (250)")
    p.add_argument("--starts-duration", type=float, default=5.0, help="sim seconds per offline start (5)")
    p.add_argument("--outside-duration", type=float, default=8.0, help="sim seconds per start outside (8)")
    p.add_argument("--outage-duration", type=float, default=12.0, help="sim seconds per offline outage (12)")
    return p


def _machine_load() -> str:
    """``uptime``'s line (the load averages), or the load averages alone."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _figure_key(res: dict) -> tuple:
    """The run drawn: among those that end inside every bound, the one that went farthest out."""
    return bool(res.get("end_inside")), float(res.get("max_excursion") or 0.0)


def _realtime(args, faults, sc, values, out: Path) -> tuple[dict, dict]:
    from ftc_tools.progress import bar

    from .realtime import run_fault

    rng = np.random.default_rng(args.seed)
    runs: dict[str, list[dict]] = {f.name: [] for f in faults}
    best = None                                     # (fault, result, trace, transitions) of the figure
    with bar(len(faults) * args.runs, "realtime runs", unit="run") as progress:
        for f in faults:
            hi = max(1.0, args.duration - f.seconds(1.0 / sc.dt) - RECOVERY_WINDOW_S)
            for i in range(args.runs):
                phase = float(rng.uniform(1.0, hi))
                try:
                    res, trace, trans = run_fault(f, phase=phase, duration=args.duration, values=values,
                                                  signals=sc.signals, dt=sc.dt, preset=args.preset,
                                                  out_dir=out / "runs" / f"{f.name}_{i}")
                except RuntimeError as exc:
                    res, trace, trans = {"fault": f.name, "phase": phase, "error": str(exc)}, None, []
                runs[f.name].append(res)
                progress.update(1)
                print(f"  {f.name} run {i}: " + (f"failed: {res['error'][:200]}" if trace is None else
                      f"phase {res['t_start']:.3f} s, end {res['t_end']:.3f} s, violations "
                      f"{res['violations']['any']}, outside after end {res['time_outside_after_end']:.3f} s, "
                      f"to funnel {res['time_to_funnel']:.3f} s, answered {res['answered_pct'] or 0:.2f} %"),
                      flush=True)
                if trace is not None and (best is None or _figure_key(res) > _figure_key(best[1])):
                    best = (f, res, trace, trans)
    table = {}
    for name, results in runs.items():
        ok = [r for r in results if "error" not in r]
        row = summarise(ok)
        ctl = [r["controller"] for r in ok if r.get("controller")]
        answered = [r["answered_pct"] for r in ok if r.get("answered_pct") is not None]
        row.update(failed=len(results) - len(ok), answered_min_pct=min(answered) if answered else None,
                   probe_min_pct=min((r["probe_pct"] for r in ok), default=None),
                   load_max=max((r["load"][0] for r in ok), default=None),
                   missed_max=max((r["missed"] for r in ok if r.get("missed") is not None), default=None),
                   restarts=sum(c.get("restarts", 0) for c in ctl),
                   not_engaged=sum(c.get("not_engaged", 0) for c in ctl))
        table[name] = row
    if best is not None:
        f, res, trace, trans = best
        mode_t = [trace.t[0]] + [x["t"] for x in trans]
        mode = ["waiting"] + [x["dst"] for x in trans]
        recovery_figure(out / "recovery.png", t=trace.t, q=trace.q, dq=trace.dq, signals=sc.signals,
                        mode_t=mode_t, mode=mode, window=(res["t_start"], res["t_end"]),
                        title=f"realtime {f.name} at t = {res['t_start']:.2f} s: back inside "
                              f"{res['time_outside_after_end']:.3f} s after the fault ends (load "
                              f"{res['load'][0]:.1f})")
    return table, runs


def _offline(args, sc, out: Path) -> tuple[dict, dict]:
    from ftc_controller.core.supervised import Faults, simulate_supervised
    from ftc_controller.supervisor import MODES

    tables, runs = offline.offline_campaign(
        sc, starts=args.offline_starts, outside=args.offline_outside, outage_runs=args.outage_runs,
        seed=args.seed, preset=args.preset, batch=args.batch, starts_duration=args.starts_duration,
        outside_duration=args.outside_duration, outage_duration=args.outage_duration)
    # the figure of one offline recovery: a 3 s outage at t = 2.5 s, recorded
    r = simulate_supervised(sc, preset=args.preset, batch=1, duration=max(args.outage_duration, 10.0),
                            faults=Faults(start=2.5, length=3.0), record=True)
    tr = r.trace
    mode = tr["mode"][:, 0]
    change = np.concatenate(([0], np.nonzero(np.diff(mode))[0] + 1))
    recovery_figure(out / "offline_recovery.png", t=tr["t"], q=tr["q"][:, 0], dq=tr["dq"][:, 0],
                    signals=sc.signals, mode_t=tr["t"][change], mode=[MODES[int(m)] for m in mode[change]],
                    window=(2.5, 5.5), title=f"offline 3 s outage at t = 2.5 s: back inside "
                                             f"{r.metrics['time_to_inside'][0]:.3f} s after it")
    return tables, runs


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        faults = select_faults(args.faults)
    except ValueError as exc:
        parser().error(str(exc))
    if args.runs < 1 or args.duration <= 0 or args.batch < 1:
        parser().error("--runs and --batch must be >= 1 and --duration > 0")
    from arm_scenario.scenario import default_scenario_path, load_scenario
    from ftc_tools.launcher import _scenario_parameters

    sc = load_scenario(Path(args.scenario) if args.scenario else default_scenario_path())
    out = Path(args.out) if args.out else ROOT / "runs" / "fault_campaign" / time.strftime("%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    doc = {"settings": dict(vars(args)), "machine": {"before": _machine_load()}}
    text = []
    started = time.monotonic()
    if not args.offline_only:
        values = _scenario_parameters(args.scenario)
        table, runs = _realtime(args, faults, sc, values, out)
        doc["realtime"] = {"table": table, "runs": runs}
        text.append(markdown_table(table, f"Realtime through ROS ({args.runs} runs per fault, "
                                          f"{args.duration:g} s, preset {args.preset})", _RT_EXTRA))
    if not args.realtime_only:
        tables, runs = _offline(args, sc, out)
        doc["offline"] = {"tables": tables, "runs": runs}
        text.append(markdown_table(tables["starts"], f"Offline starts ({args.offline_starts} inside, "
                                                     f"{args.offline_outside} outside, seed {args.seed})",
                                   _STARTS_EXTRA))
        text.append(markdown_table(tables["outages"], f"Offline outages ({args.outage_runs} phases per length)"))
    doc["machine"]["after"] = _machine_load()
    doc["wall_s"] = round(time.monotonic() - started, 1)
    body = "\n".join(text) + f"\nmachine: before: {doc['machine']['before']}; after: {doc['machine']['after']}\n"
    print("\n" + body)
    (out / "tables.md").write_text(body, encoding="utf-8")
    print(f"wrote {write_json(out / 'fault_campaign.json', doc)}, {out / 'tables.md'} and the figures in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
