#!/usr/bin/env python3
"""The paper's Table 2 and Figures 3-8, offline, for NPCSC and NPFTCSC (preset ``paper``),
and NPFTCSC with the 1 kHz preset ``robust_1khz`` beside them.

    python scripts/reproduce_paper.py --out runs/paper
    python scripts/reproduce_paper.py --out runs/paper-10k-lc1 --rate-hz 10000 --lc 1.0

Runs both controllers on ``scenarios/paper.yaml`` (numpy model plant, RK4,
torque held over each control period; ``core.offline.simulate``) and writes
``DIR/table2.md``, ``DIR/table2.json`` and ``DIR/fig3.png`` .. ``DIR/fig8.png``.
The table states the rate, ``lc``, the neurons and, for each run, whether
it completed and where it first crossed a bound (which, joint, side, when).
NPCSC is the reconstruction of control_law.md section 6.
"""

import sys

import _bootstrap

_bootstrap.ensure()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

#: Table 2 of the paper (Lou, Wen, Shavetov 2025).
PAPER_TABLE2 = {"npcsc": {"IAE": 1.571, "ISE": 0.107, "CE": 6.107},
                "npftcsc": {"IAE": 0.368, "ISE": 0.056, "CE": 6.348}}
LABELS = {"npcsc": "NPCSC", "npftcsc": "NPFTCSC"}
#: The runs of the table: key -> (label, law, preset). The paper's two laws as printed, and beside
#: them the project's 1 kHz preset of the same law (issue 7, docs/robust_preset.md).
RUNS = {"npcsc": ("NPCSC", "npcsc", "paper"), "npftcsc": ("NPFTCSC", "npftcsc", "paper"),
        "npftcsc_robust_1khz": ("NPFTCSC, preset robust_1khz", "npftcsc", "robust_1khz")}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce_paper.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="runs/paper", help="output directory (default: runs/paper)")
    p.add_argument("--rate-hz", type=float, default=None, help="control rate [Hz] (default: the scenario's)")
    p.add_argument("--lc", type=float, default=None, help="centroid offsets lc1 = lc2 [m] (default: the scenario's)")
    p.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper.yaml)")
    p.add_argument("--substeps", type=int, default=2, help="RK4 sub-steps per control period (>= 2)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's)")
    return p


def _num(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if abs(x) >= 1e4:
        return f"{x:.3e}"
    return f"{x:.3f}" if abs(x) >= 0.1 else f"{x:.3g}"    # 0.0747, 0.00715: 3 significant digits


def _crossing(m: dict) -> str:
    hits = [(at["t"], bound, at) for bound, at in m["first_violation_at"].items() if at is not None]
    if not hits:
        return "none"
    parts = [f"{bound} (joint {at['joint']}, {at['side']} bound) at t = {t:.4f} s"
             for t, bound, at in sorted(hits, key=lambda h: h[0])]
    return "; ".join(parts)


def _table(results: dict, settings: dict) -> str:
    s = settings
    lines = [
        "# Table 2 of the paper, reproduced offline",
        "",
        f"- control rate **{s['rate_hz']:g} Hz** (dt = {s['dt'] * 1e3:g} ms), plant: RK4 with {s['substeps']} "
        f"sub-steps per period, torque held over the period",
        f"- **lc1 = lc2 = {s['lc'][0]:g} m** (not printed in the paper; control_law.md section 1)",
        f"- RBF network: **{s['neurons']} neurons** (grid {s['rbf']['grid']} over Z in "
        f"[{s['rbf']['lo']}, {s['rbf']['hi']}], width {s['rbf']['width']:g})",
        f"- preset **{s['preset']}**: {s['preset_description']}",
        f"- duration {s['duration']:g} s, scenario `{s['scenario']}`",
        "",
        "| controller | IAE | ISE | CE | completed | ran to t [s] | violations, steps (position / velocity / tracking) | first crossing of a bound |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, (label, _, _) in RUNS.items():
        m = results[key]
        v = m["violations"]
        ran = m["steps"] * s["dt"]
        lines.append(f"| {label} (this run) | {_num(m['IAE'])} | {_num(m['ISE'])} | {_num(m['CE'])} | "
                     f"{'yes' if m['completed'] else '**no** (non-finite numbers)'} | {ran:.4g} | "
                     f"{v['position']} / {v['velocity']} / {v['tracking']} | {_crossing(m)} |")
    for law, label in LABELS.items():
        p = PAPER_TABLE2[law]
        lines.append(f"| {label} (paper, Table 2) | {p['IAE']} | {p['ISE']} | {p['CE']} | | 20 | | |")
    lines += [
        "",
        "Notes",
        "",
        "- IAE, ISE, CE integrate over the control steps that ran with finite numbers (left sums, "
        "CE with tau_rated = [20, 5] N m and Ts = the duration). A run that did not complete covers "
        "only [0, ran to t]: its numbers are not comparable with the paper's, and the last steps "
        "before the blow-up dominate them.",
        "- A violation step is a control step with a state on or outside its bound; the law's maps "
        "floor their margins there (counted as floored steps in table2.json) and the run continues "
        "until its numbers leave the floats.",
        "- The preset line above is the paper's (NPCSC, NPFTCSC); the row 'preset robust_1khz' is the "
        "same NPFTCSC law with the project's 1 kHz changes (docs/robust_preset.md).",
        "- NPCSC is the reconstruction of control_law.md section 6 (k1 = k3 = k5 = k7 = 0, no observer, "
        "identity tracking map): it does not impose the tracking bound; its tracking count measures e1 "
        "against the NPFTCSC bounds.",
        "- control_law.md section 8: with the printed gains the law is expected to cross the velocity "
        "bound near t = 0.08 s (NPCSC near 0.12 s) and to be unstable at 1 kHz with the tracking map.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    from ftc_controller.core import presets
    from ftc_controller.core.offline import simulate
    from arm_scenario.scenario import ScenarioError, default_scenario_path, load_scenario
    from ftc_tools.figures import paper_figures
    from ftc_tools.progress import step_reporter

    path = args.scenario or str(default_scenario_path())
    try:
        scenario = load_scenario(path)
    except (ScenarioError, OSError) as exc:
        sys.stderr.write(f"reproduce_paper.py: {path}: {exc}\n")
        return 2
    out = Path(args.out)
    results, traces, settings = {}, {}, None
    for key, (label, law, preset) in RUNS.items():
        started = time.monotonic()
        progress = step_reporter(f"[reproduce_paper] {label}")  # a bar on a terminal only
        try:
            run = simulate(scenario, substeps=args.substeps, lc=args.lc, law=law, preset=preset,
                           duration=args.duration, rate_hz=args.rate_hz, progress=progress)
        except ValueError as exc:
            progress(1, 1)
            sys.stderr.write(f"reproduce_paper.py: {exc}\n")
            return 2
        m = run.metrics
        state = "completed" if m["completed"] else f"ended at t = {m['steps'] * run.settings['dt']:.4g} s (non-finite)"
        sys.stderr.write(f"[reproduce_paper] {label}: {state}, IAE={_num(m['IAE'])} ISE={_num(m['ISE'])} "
                         f"CE={_num(m['CE'])}, first crossing: {_crossing(m)} "
                         f"({time.monotonic() - started:.1f} s)\n")
        results[key] = m
        traces[label] = run.trace
        s = run.settings
        if settings is None:
            settings = {k: s[k] for k in ("rate_hz", "dt", "substeps", "duration", "lc", "neurons", "preset")}
            settings.update(scenario=path, rbf=dict(scenario.rbf),
                            preset_description=presets.PRESETS["paper"]["description"],
                            plant=s["plant"], gains={}, options=s["options"],
                            npcsc="reconstructed per control_law.md section 6: k1 = k3 = k5 = k7 = 0, "
                                  "D_hat = 0, eps_e = e1 (Je = 1, Phie_t = 0)")
        settings["gains"][key] = s["gains"]
        settings.setdefault("options_by_run", {})[key] = s["options"]

    out.mkdir(parents=True, exist_ok=True)
    (out / "table2.md").write_text(_table(results, settings))
    doc = {**results, "paper": PAPER_TABLE2, "settings": settings}
    (out / "table2.json").write_text(json.dumps(_strict(doc), indent=2, allow_nan=False) + "\n")
    title = f"{settings['rate_hz']:g} Hz, lc = {settings['lc'][0]:g} m"
    figs = paper_figures(traces, out, title=title)
    sys.stderr.write(f"[reproduce_paper] wrote {out / 'table2.md'}, {out / 'table2.json'}, "
                     f"{', '.join(p.name for p in figs)}\n")
    print((out / "table2.md").read_text())
    return 0


def _strict(value):
    """JSON-safe copy: NaN -> None, +-inf -> "inf" / "-inf"."""
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
