#!/usr/bin/env python3
"""Ablation of the ``robust_1khz`` preset on the paper's scenario, offline (issue 7).

    python -m studies.ablation                      # the ablation table, lc = 0.5 and 1.0, 20 s
    python -m studies.ablation --table envelope     # where the presets hold: rates, delay, disturbance
    python -m studies.ablation --table facts        # control_law.md section 8, re-measured
    python -m studies.ablation --only robust_1khz,paper --duration 3 --json out.json

Every row is one run of ``core.offline.simulate`` (numpy model plant, RK4
with 2 sub-steps, torque held over each control period, the law once per
period; ``--delay 1`` adds one period between a measurement and its torque)
on ``scenarios/paper.yaml``, with the preset and the overrides the row
names. Columns: steps on or outside the position / velocity / tracking
bound (``P V T``), IAE, ISE, CE (control_law.md section 7; tau_rated = [20,
5] N m, Ts = the duration), the largest |tau| per joint, and the first
crossing. Prints a markdown table (``docs/robust_preset.md`` quotes it).
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

#: (key, what it shows, preset, law, gains, options, run settings).
#: "+x": the paper preset with one change; "-x": robust_1khz without one of its changes.
ABLATION = [
    ("paper", "the law as printed", "paper", "npftcsc", {}, {}, {}),
    ("paper +gamma", "observer gain 10 -> 100", "paper", "npftcsc", {"gamma": 100.0}, {}, {}),
    ("paper +omega_rate", "rate-aware filter, kappa = 0.15", "paper", "npftcsc", {},
     {"omega_rate": 0.15}, {}),
    ("paper +1/Je<=3", "bounded 1/Je", "paper", "npftcsc", {}, {"inv_je_max": 3.0}, {}),
    ("paper +gamma +omega_rate", "two changes", "paper", "npftcsc", {"gamma": 100.0}, {"omega_rate": 0.15}, {}),
    ("paper +gamma +omega_rate +1/Je<=3", "three changes", "paper", "npftcsc", {"gamma": 100.0},
     {"omega_rate": 0.15, "inv_je_max": 3.0}, {}),
    ("robust_1khz", "the preset: the above + tau_limit [60, 30] + elapsed_dt", "robust_1khz", "npftcsc",
     {}, {}, {}),
    ("robust -omega_rate", "fixed omega = 0.01", "robust_1khz", "npftcsc", {}, {"omega_rate": 0.0}, {}),
    ("robust -omega_rate, omega 0.3", "a fixed slow filter instead", "robust_1khz", "npftcsc",
     {"omega": 0.3}, {"omega_rate": 0.0}, {}),
    ("robust -1/Je<=3", "1/Je not capped", "robust_1khz", "npftcsc", {}, {"inv_je_max": math.inf}, {}),
    ("robust, 1/Je<=1", "a tighter cap", "robust_1khz", "npftcsc", {}, {"inv_je_max": 1.0}, {}),
    ("robust -gamma", "observer gain 100 -> 10", "robust_1khz", "npftcsc", {"gamma": 10.0}, {}, {}),
    ("robust, gamma 200", "a faster observer", "robust_1khz", "npftcsc", {"gamma": 200.0}, {}, {}),
    ("robust, gamma 25", "a slower observer", "robust_1khz", "npftcsc", {"gamma": 25.0}, {}, {}),
    ("robust -tau_limit", "no torque limit in the law (this plant never clips)", "robust_1khz", "npftcsc",
     {}, {"tau_limit": math.inf}, {}),
    ("robust, k4 8", "a faster velocity loop", "robust_1khz", "npftcsc", {"k4": 8.0}, {}, {}),
    ("robust, k4 8 -tau_limit", "... without the torque limit (this plant never clips)", "robust_1khz",
     "npftcsc", {"k4": 8.0}, {"tau_limit": math.inf}, {}),
    ("robust, k2 3, k4 4", "another gain pair", "robust_1khz", "npftcsc", {"k2": 3.0, "k4": 4.0}, {}, {}),
    ("robust +filter exact", "exact step of eq. 15", "robust_1khz", "npftcsc", {}, {"filter": "exact"}, {}),
    ("robust, gamma 95.16", "= the exact observer step: (1 - e^-gamma dt)/dt", "robust_1khz", "npftcsc",
     {"gamma": 95.163}, {}, {}),
    ("robust +D_hat(0) oracle", "D_hat(0) = -M^-1 G(q0) with the model's G (not fair)", "robust_1khz",
     "npftcsc", {}, {"d_hat0": "oracle"}, {}),
    ("robust, k2 8", "a larger k2", "robust_1khz", "npftcsc", {"k2": 8.0}, {}, {}),
    ("npcsc (paper)", "baseline of control_law.md section 6", "paper", "npcsc", {}, {}, {}),
    ("npcsc (robust_1khz)", "baseline with the preset's discretisation", "robust_1khz", "npcsc", {}, {}, {}),
]

#: Where each preset holds: control rate, delay, disturbance amplitude.
ENVELOPE = (
    [(f"{p} @ {int(r)} Hz", "control rate", p, "npftcsc", {}, {}, {"rate_hz": r})
     for p in ("robust_1khz", "paper") for r in (250.0, 500.0, 2000.0, 10000.0)]
    + [(f"{p}, delay {d}", "extra periods of delay", p, "npftcsc", {}, {}, {"delay": d})
       for p in ("robust_1khz",) for d in (1, 2, 3, 4, 6, 10)]
    + [(f"{p}, d(t) x{s:g}", "disturbance amplitude", p, "npftcsc", {}, {}, {"dscale": s})
       for p in ("robust_1khz",) for s in (0.0, 3.0, 10.0, 30.0)]
    + [(f"{p}, q1(0) = {q:g}", "initial position of joint 1 (paper: 0.2)", p, "npftcsc", {}, {}, {"q0": [q, 0.1]})
       for p in ("robust_1khz",) for q in (-0.2, -0.1, 0.0, 0.1, 0.25, 0.3, 0.35)]
    + [(f"{p}, q1'(0) = {v:g}", "initial velocity of joint 1 (paper: 0.4)", p, "npftcsc", {}, {}, {"dq0": [v, 0.5]})
       for p in ("robust_1khz",) for v in (-0.3, 0.0, 0.8)]
)

#: control_law.md section 8, re-measured on the repo's core.
FACTS = [
    ("paper", "crosses q1' lower bound near 0.08 s", "paper", "npftcsc", {}, {}, {}),
    ("paper @ 10 kHz", "same at 10 kHz", "paper", "npftcsc", {}, {}, {"rate_hz": 10000.0}),
    ("paper, gamma 100 @ 10 kHz", "near continuous time: keeps every bound", "paper", "npftcsc",
     {"gamma": 100.0}, {}, {"rate_hz": 10000.0}),
    ("paper, gamma 100 @ 1 kHz", "the filter mode diverges at 1 kHz", "paper", "npftcsc",
     {"gamma": 100.0}, {}, {}),
    ("npcsc (paper)", "no observer: crosses near 0.12 s", "paper", "npcsc", {}, {}, {}),
    ("paper, no tracking map", "observer, no funnel: stable at 1 kHz", "paper", "npftcsc", {},
     {"tracking_map": False}, {}),
]

TABLES = {"ablation": ABLATION, "envelope": ENVELOPE, "facts": FACTS, "poles": None}


def poles_table() -> str:
    """The sampled fast mode of the command filter, ``u_{k+1} = u_k - kappa u_{k-d}`` (core.discrete).

    Largest root modulus of ``z^(d+1) - z^d + kappa`` (stable below 1) per delay ``d``, and the
    mode's ``lambda dt = J2 dt / (J1 Je omega)`` of the paper's law at 1 kHz at a few states.
    """
    import numpy as np
    from ftc_controller.core.discrete import boundary_layer_rate

    lines = ["| kappa = lambda dt | " + " | ".join(f"delay {d}" for d in range(7)) + " |",
             "|---" * 8 + "|"]
    for kappa in (0.15, 0.25, 0.5, 1.0, 4.0):
        cells = []
        for d in range(7):
            c = np.zeros(d + 2)
            c[0], c[1] = 1.0, -1.0
            c[-1] += kappa
            cells.append(f"{max(abs(np.roots(c))):.3f}")
        lines.append(f"| {kappa:g} | " + " | ".join(cells) + " |")
    lines += ["", "| state (paper's law, omega = 0.01, 1 kHz) | J1 | J2 | Je | lambda dt |", "|---|---|---|---|---|"]
    for what, J1, J2, Je in (("t = 0 (funnel +-2.5)", 0.1875, 0.36, 1.09),
                             ("mid-range, funnel +-0.1", 0.25, 0.5, 0.05),
                             ("q1 near a position bound, funnel +-0.1", 0.04, 0.5, 0.05),
                             ("identity tracking map (Je = 1), mid-range", 0.25, 0.5, 1.0)):
        lam = boundary_layer_rate(0.01, J1, J2, 1.0 / Je) * 1e-3
        lines.append(f"| {what} | {J1:g} | {J2:g} | {Je:g} | {lam:.2f} |")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ablation.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--table", choices=sorted(TABLES), default="ablation", help="which table (default: ablation)")
    p.add_argument("--lc", default="0.5,1.0", help="centroid offsets to run, comma separated (default: 0.5,1.0)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's 20 s)")
    p.add_argument("--delay", type=int, default=0, help="extra periods of delay for every row (default 0)")
    p.add_argument("--only", default=None,
                   help="row keys to run, separated by ',' (or by ';' when a key has a comma) (default: all)")
    p.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper.yaml)")
    p.add_argument("--json", default=None, help="also write the rows as JSON to this file")
    return p


def run_row(scenario, row, lc, *, duration=None, delay=0):
    """One row at one ``lc``: the metrics dict of ``core.offline.simulate`` plus ``wall_s``."""
    import numpy as np
    from arm_scenario.model import gravity, mass_matrix
    from ftc_controller.core.offline import Batch, simulate

    key, _, preset, law, gains, options, run = row
    options = dict(options)
    if options.get("d_hat0") == "oracle":
        model = scenario.model.__class__(**{**scenario.model.as_dict(), "lc1": lc, "lc2": lc})
        q0 = np.asarray(scenario.q0, dtype=float)
        options["d_hat0"] = (-np.linalg.solve(mass_matrix(model, q0), gravity(model, q0))).tolist()
    delay = int(run.get("delay", 0)) + int(delay)
    scale = float(run.get("dscale", 1.0))
    q0, dq0 = run.get("q0"), run.get("dq0")
    batch = (Batch(size=1, delay_steps=delay, disturbance_scale=scale, q0=q0, dq0=dq0)
             if (delay or scale != 1.0 or q0 is not None or dq0 is not None) else None)
    started = time.perf_counter()
    res = simulate(scenario, lc=lc, law=law, preset=preset, gains=gains, options=options, batch=batch,
                   duration=duration, rate_hz=run.get("rate_hz"))
    m = res.metrics[0] if isinstance(res.metrics, list) else res.metrics
    out = dict(m)
    out["wall_s"] = time.perf_counter() - started
    return out


def _num(x, fmt="{:.4f}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return fmt.format(x) if abs(x) < 1e4 else f"{x:.2e}"


def _first(m: dict) -> str:
    hits = [(at["t"], b, at) for b, at in (m.get("first_violation_at") or {}).items() if at is not None]
    if not hits:
        return "none"
    t, b, at = min(hits, key=lambda h: h[0])
    return f"{b} j{at['joint']} {at['side']} @ {t:.3f} s"


def format_row(key: str, lc: float, m: dict) -> str:
    v = m["violations"]
    tau = "/".join(_num(x, "{:.0f}") for x in m["max_abs_tau"])
    return (f"| {key} | {lc:g} | {v['position']} {v['velocity']} {v['tracking']} | {_num(m['IAE'])} | "
            f"{_num(m['ISE'], '{:.5f}')} | {_num(m['CE'], '{:.3f}')} | {tau} | {_first(m)} |")


HEADER = ("| run | lc [m] | violations P V T [steps] | IAE | ISE | CE | max abs tau [N m] | first crossing |\n"
          "|---|---|---|---|---|---|---|---|")


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from arm_scenario.scenario import default_scenario_path, load_scenario

    if args.table == "poles":
        print(f"<!-- python -m studies.ablation {' '.join(argv)} -->")
        print(poles_table())
        return 0
    scenario = load_scenario(args.scenario or str(default_scenario_path()))
    rows = TABLES[args.table]
    if args.only:
        want = [k.strip() for k in (args.only.split(";") if ";" in args.only else args.only.split(","))]
        unknown = set(want) - {r[0] for r in rows}
        if unknown:
            sys.stderr.write(f"ablation.py: --only: unknown row {sorted(unknown)[0]!r} "
                             f"(known: {', '.join(r[0] for r in rows)})\n")
            return 2
        rows = [r for r in rows if r[0] in want]
    lcs = [float(x) for x in args.lc.split(",")]
    dur = args.duration if args.duration is not None else scenario.duration
    print(f"<!-- python -m studies.ablation {' '.join(argv)} : {scenario.rate_hz:g} Hz control rate unless the "
          f"row says, {dur:g} s, RK4 2 sub-steps, delay {args.delay} -->")
    print(HEADER)
    results = []
    for row in rows:
        for lc in lcs:
            m = run_row(scenario, row, lc, duration=args.duration, delay=args.delay)
            print(format_row(row[0], lc, m), flush=True)
            results.append({"row": row[0], "what": row[1], "preset": row[2], "law": row[3], "gains": row[4],
                            "options": {k: (str(v) if isinstance(v, float) and not math.isfinite(v) else v)
                                        for k, v in row[5].items()},
                            "run": row[6], "lc": lc, "metrics": _jsonable(m)})
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1, allow_nan=False)
    return 0


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):
        return _jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
