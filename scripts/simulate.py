#!/usr/bin/env python3
"""One offline run of a scenario (numpy model plant, no ROS).

    python scripts/simulate.py --scenario scenarios/paper.yaml --json
    python scripts/simulate.py --law npcsc --lc 1.0 --rate-hz 10000

Prints the JSON metrics of system.md ("JSON metrics": ``IAE``, ``ISE``,
``CE``, ``violations``, ``max_abs_tau``, ``steps``, ``completed``, ...; plus
``settings``: what was run) with ``--json``, else a short summary. Non-finite
metrics are written as ``null`` (strict JSON; an unlimited setting as "inf"). A bad scenario or option
prints ``simulate.py: <key>: <reason> (got <value>)`` and exits with 2.

A start outside the paper's domain (issue 15; ``arm_scenario.start_check``: a position or
velocity outside its bounds, or the mapped tracking error outside the tracking bounds) runs
the supervised path instead of the bare law, as the controller node does: supervisor,
recovery law and re-planned funnel (``ftc_controller.core.supervised``). It says so on
stderr (``simulate.py: note: ...``, one line per joint and bound, then which path runs);
``settings.path`` is ``"supervised"`` (else ``"law"``), and the JSON adds ``start``
(``kind``, ``notes``), ``supervisor`` (time per mode, transitions), ``replans``,
``end_inside`` and ``time_to_funnel`` [s]. The metrics are the same functions on the
configured bounds.
"""

import sys

import _bootstrap

_bootstrap.ensure()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="simulate.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper.yaml)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--lc", type=float, default=None, help="centroid offsets lc1 = lc2 [m] (paper: unprinted)")
    p.add_argument("--preset", default=None, help="gain preset (default: the scenario's)")
    p.add_argument("--law", choices=("npftcsc", "npcsc"), default=None, help="control law (default: the scenario's)")
    p.add_argument("--substeps", type=int, default=2, help="RK4 sub-steps per control period (>= 2)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's)")
    p.add_argument("--rate-hz", type=float, default=None, help="control rate [Hz] (default: the scenario's)")
    return p


def _strict(value, inf=None):
    """JSON-safe copy: NaN becomes None, +-inf becomes ``inf`` (None, or the strings "inf"/"-inf")."""
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        if math.isnan(value) or inf is None:
            return None
        return inf if value > 0 else "-" + inf
    if isinstance(value, dict):
        return {k: _strict(v, inf) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v, inf) for v in value]
    return value


def _supervised(scenario, args) -> tuple:
    """One supervised run (module doc): ``(metrics, extra JSON keys, settings)``."""
    import time

    from ftc_controller.core.rbf import layout_from_spec
    from ftc_controller.core.supervised import json_metrics, simulate_supervised

    started = time.perf_counter()
    r = simulate_supervised(scenario, substeps=args.substeps, lc=args.lc, law=args.law, preset=args.preset,
                            duration=args.duration, record=True)
    metrics = json_metrics(scenario, r)[0]
    rm = r.metrics
    extra = {"start": {"kind": scenario.start.kind, "notes": list(scenario.notes)}, "supervisor": r.summary,
             "replans": int(rm["replans"][0]), "end_inside": bool(rm["end_inside"][0]),
             "time_to_funnel": float(rm["time_to_funnel"][0])}
    st = r.settings
    settings = {**st, "path": "supervised", "rate_hz": scenario.rate_hz, "substeps": args.substeps,
                "steps": metrics["steps"],
                "neurons": layout_from_spec(scenario.rbf, scenario.n).size, "wall_s": time.perf_counter() - started}
    return metrics, extra, settings


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from ftc_controller.core.offline import simulate
    from arm_scenario.scenario import ScenarioError, default_scenario_path, load_scenario

    path = args.scenario or str(default_scenario_path())
    try:
        scenario = load_scenario(path)
        if scenario.start.inside:
            result = simulate(scenario, substeps=args.substeps, lc=args.lc, law=args.law, preset=args.preset,
                              duration=args.duration, rate_hz=args.rate_hz)
            m, extra, s = result.metrics, {}, {**result.settings, "path": "law"}
        else:
            for note in scenario.notes:
                sys.stderr.write(f"simulate.py: note: {note}\n")
            sys.stderr.write("simulate.py: note: the start is outside the paper's domain: running the supervised "
                             "path (supervisor, recovery law, re-planned funnel: ftc_controller.core.supervised), "
                             "as the controller node does\n")
            if args.rate_hz is not None:
                scenario = load_scenario(path, overrides={"rate_hz": args.rate_hz})
            m, extra, s = _supervised(scenario, args)
    except ScenarioError as exc:
        sys.stderr.write(f"simulate.py: {path}: {exc}\n")
        return 2
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"simulate.py: {exc}\n")
        return 2
    if args.json:
        out = _strict({**m, **extra})
        out["settings"] = _strict({**s, "scenario": path}, inf="inf")
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"{s['law']} preset={s['preset']} rate={s['rate_hz']:g} Hz lc={s['lc']} neurons={s['neurons']} "
          f"substeps={s['substeps']} path={s['path']} ({s['wall_s']:.2f} s wall)")
    if extra:
        sup = extra["supervisor"]
        modes = ", ".join(f"{k} {v['time_s']:.3f} s" for k, v in sup["modes"].items())
        print(f"supervisor: {modes}; "
              f"transitions {sup['transitions']}; funnel re-planned {extra['replans']}x; "
              f"end inside the bounds: {extra['end_inside']}")
    print(f"IAE={m['IAE']:.6g} ISE={m['ISE']:.6g} CE={m['CE']:.6g} steps={m['steps']} completed={m['completed']}")
    print("violations (steps): " + ", ".join(f"{k}={v}" for k, v in m["violations"].items()))
    for bound, at in m["first_violation_at"].items():
        if at is not None:
            print(f"  first {bound} violation: joint {at['joint']} {at['side']} bound at t={at['t']:.4f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
