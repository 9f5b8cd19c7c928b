#!/usr/bin/env python3
"""One offline run of a scenario (numpy model plant, no ROS).

    python scripts/simulate.py --scenario scenarios/paper.yaml --json
    python scripts/simulate.py --law npcsc --lc 1.0 --rate-hz 10000

Prints the JSON metrics of system.md ("JSON metrics": ``IAE``, ``ISE``,
``CE``, ``violations``, ``max_abs_tau``, ``steps``, ``completed``, ...; plus
``settings``: what was run) with ``--json``, else a short summary. Non-finite
metrics are written as ``null`` (strict JSON; an unlimited setting as "inf"). A bad scenario or option
prints ``simulate.py: <key>: <reason> (got <value>)`` and exits with 2.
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


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from ftc_controller.core.offline import simulate
    from arm_scenario.scenario import ScenarioError, default_scenario_path, load_scenario

    path = args.scenario or str(default_scenario_path())
    try:
        scenario = load_scenario(path)
        result = simulate(scenario, substeps=args.substeps, lc=args.lc, law=args.law, preset=args.preset,
                          duration=args.duration, rate_hz=args.rate_hz)
    except ScenarioError as exc:
        sys.stderr.write(f"simulate.py: {path}: {exc}\n")
        return 2
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"simulate.py: {exc}\n")
        return 2
    m = result.metrics
    if args.json:
        out = _strict(dict(m))
        out["settings"] = _strict({**result.settings, "scenario": path}, inf="inf")
        print(json.dumps(out, allow_nan=False))
        return 0
    s = result.settings
    print(f"{s['law']} preset={s['preset']} rate={s['rate_hz']:g} Hz lc={s['lc']} neurons={s['neurons']} "
          f"substeps={s['substeps']} ({s['wall_s']:.2f} s wall)")
    print(f"IAE={m['IAE']:.6g} ISE={m['ISE']:.6g} CE={m['CE']:.6g} steps={m['steps']} completed={m['completed']}")
    print("violations (steps): " + ", ".join(f"{k}={v}" for k, v in m["violations"].items()))
    for bound, at in m["first_violation_at"].items():
        if at is not None:
            print(f"  first {bound} violation: joint {at['joint']} {at['side']} bound at t={at['t']:.4f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
