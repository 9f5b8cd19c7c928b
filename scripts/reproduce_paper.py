#!/usr/bin/env python3
"""The paper's Table 2 and Figures 3-8, offline, side by side with every controller at 1 kHz (issue 18).

    python scripts/reproduce_paper.py --out docs/table2 --robustness docs/table2   # the committed table
    python scripts/reproduce_paper.py --out runs/paper-10k-lc1 --rate-hz 10000 --lc 1.0

Runs on ``scenarios/paper.yaml`` (numpy model plant, RK4, torque held over each
control period; ``core.offline.simulate``): the paper's printed rows; the printed
law (NPCSC and NPFTCSC, preset ``paper``: where it fails, and why, in the notes);
each controller at 1 kHz with its preset gains (NPCSC ``npcsc_1khz``, NPFTCSC
``robust_1khz``, the computed-torque PD of ``studies/baselines.py``) and with its
tuned gains (``npcsc_tuned``, ``npftcsc_tuned``, ``studies.baselines.TUNED_GAINS``:
``studies/tuning.py``); the NPFTCSC / NPCSC ratios of IAE and ISE beside the
paper's; with ``--robustness DIR`` the Monte-Carlo of every one of them (the summaries
``python -m studies.robustness --summary DIR/robustness_lc<lc>.json`` wrote; docs/robustness.md).
Writes ``DIR/table2.md``, ``DIR/table2.json`` and ``DIR/fig3.png`` ..
``DIR/fig8.png`` (per ``lc`` in ``DIR/lc<value>/`` when several are given).
The table states the rate, ``lc``, the neurons and, for each run, whether it
completed and where it first crossed a bound (which, joint, side, when).
NPCSC is the reconstruction of control_law.md section 6 (docs/npcsc.md).
"""

import sys

import _bootstrap

_bootstrap.ensure()
sys.path.insert(0, str(_bootstrap.ROOT))  # the studies package (the PD baseline): not installed

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

#: Table 2 of the paper (Lou, Wen, Shavetov 2025).
PAPER_TABLE2 = {"npcsc": {"IAE": 1.571, "ISE": 0.107, "CE": 6.107},
                "npftcsc": {"IAE": 0.368, "ISE": 0.056, "CE": 6.348}}
LABELS = {"npcsc": "NPCSC", "npftcsc": "NPFTCSC"}
#: The runs of the table: key -> (label, group, law, preset). ``law`` "pd" is the computed-torque PD of
#: studies/baselines.py (preset: None, its default gains; or a key of its TUNED_GAINS). Groups: the printed
#: law ("printed"), each controller at 1 kHz with its preset gains ("preset") and with its tuned gains
#: ("tuned", only the presets that exist). docs/npcsc.md, docs/robust_preset.md.
RUNS = {"npcsc": ("NPCSC, printed law (preset paper)", "printed", "npcsc", "paper"),
        "npftcsc": ("NPFTCSC, printed law (preset paper)", "printed", "npftcsc", "paper"),
        "npcsc_1khz": ("NPCSC, preset npcsc_1khz", "preset", "npcsc", "npcsc_1khz"),
        "npftcsc_robust_1khz": ("NPFTCSC, preset robust_1khz", "preset", "npftcsc", "robust_1khz"),
        "pd": ("computed-torque PD, Kp 400, Kd 40 (studies/baselines.py)", "preset", "pd", None),
        "npcsc_tuned": ("NPCSC, tuned (preset npcsc_tuned)", "tuned", "npcsc", "npcsc_tuned"),
        "npftcsc_tuned": ("NPFTCSC, tuned (preset npftcsc_tuned)", "tuned", "npftcsc", "npftcsc_tuned"),
        "pd_tuned": ("computed-torque PD, tuned (studies/baselines.py TUNED_GAINS)", "tuned", "pd", "tuned")}
#: The pairs whose NPFTCSC / NPCSC ratios stand beside the paper's: (group, NPCSC key, NPFTCSC key).
RATIO_PAIRS = (("printed law", "npcsc", "npftcsc"), ("1 kHz presets", "npcsc_1khz", "npftcsc_robust_1khz"),
               ("tuned", "npcsc_tuned", "npftcsc_tuned"))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce_paper.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="runs/paper", help="output directory (default: runs/paper)")
    p.add_argument("--rate-hz", type=float, default=None, help="control rate [Hz] (default: the scenario's)")
    p.add_argument("--lc", type=float, nargs="+", default=[0.5, 1.0],
                   help="centroid offsets lc1 = lc2 [m], one table each (default: 0.5 1.0); with one "
                        "value the outputs go straight into --out, with several into --out/lc<value>/")
    p.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper.yaml)")
    p.add_argument("--substeps", type=int, default=2, help="RK4 sub-steps per control period (>= 2)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scenario's)")
    p.add_argument("--robustness", default=None, metavar="DIR",
                   help="a directory with the summaries of python -m studies.robustness --summary "
                        "DIR/robustness_lc<lc>.json: their rows are added under each lc (docs/table2 holds them)")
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


def _kept(m: dict, law: str) -> bool:
    """Every bound the controller imposes kept: position and velocity; NPFTCSC also the funnel."""
    v = m["violations"]
    return m["completed"] and v["position"] == 0 and v["velocity"] == 0 and (law != "npftcsc" or v["tracking"] == 0)


def _ratio(a, b) -> str:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return "n/a"
    return _num(a / b)


def _table(results: dict, settings: dict) -> str:
    s = settings
    lines = [
        f"## lc1 = lc2 = {s['lc'][0]:g} m",
        "",
        f"- control rate **{s['rate_hz']:g} Hz** (dt = {s['dt'] * 1e3:g} ms), plant: RK4 with {s['substeps']} "
        f"sub-steps per period, torque held over the period",
        f"- **lc1 = lc2 = {s['lc'][0]:g} m** (not printed in the paper; control_law.md section 1)",
        f"- RBF network: **{s['neurons']} neurons** (grid {s['rbf']['grid']} over Z in "
        f"[{s['rbf']['lo']}, {s['rbf']['hi']}], width {s['rbf']['width']:g})",
        f"- preset **{s['preset']}**: {s['preset_description']}",
        f"- duration {s['duration']:g} s, scenario `{s['scenario']}`",
        "",
        "| controller | IAE | ISE | CE | completed | ran to t [s] | violations, steps (position / velocity / tracking) "
        "| keeps its bounds | first crossing of a bound |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for law, label in LABELS.items():
        p = PAPER_TABLE2[law]
        lines.append(f"| {label} (paper, Table 2) | {p['IAE']} | {p['ISE']} | {p['CE']} | | 20 | | | |")
    for key, (label, _, law, _) in RUNS.items():
        m = results.get(key)
        if m is None:
            continue
        v = m["violations"]
        ran = m["steps"] * s["dt"]
        lines.append(f"| {label} | {_num(m['IAE'])} | {_num(m['ISE'])} | {_num(m['CE'])} | "
                     f"{'yes' if m['completed'] else '**no** (non-finite numbers)'} | {ran:.4g} | "
                     f"{v['position']} / {v['velocity']} / {v['tracking']} | {'yes' if _kept(m, law) else '**no**'} "
                     f"| {_crossing(m)} |")
    paper = PAPER_TABLE2
    lines += ["", "NPFTCSC / NPCSC ratios (the paper's claim: NPFTCSC has the lower IAE and ISE), each with "
              "(NPFTCSC / NPCSC) beside it", "",
              "| pair | IAE ratio | ISE ratio | CE ratio | both keep their bounds |", "|---|---|---|---|---|",
              f"| paper, Table 2 | {_ratio(paper['npftcsc']['IAE'], paper['npcsc']['IAE'])} (0.368 / 1.571) | "
              f"{_ratio(paper['npftcsc']['ISE'], paper['npcsc']['ISE'])} (0.056 / 0.107) | "
              f"{_ratio(paper['npftcsc']['CE'], paper['npcsc']['CE'])} | |"]
    for name, k_cs, k_ft in RATIO_PAIRS:
        a, b = results.get(k_ft), results.get(k_cs)
        if a is None or b is None:
            continue
        both = _kept(a, "npftcsc") and _kept(b, "npcsc")
        lines.append(f"| {name} | {_ratio(a['IAE'], b['IAE'])} ({_num(a['IAE'])} / {_num(b['IAE'])}) | "
                     f"{_ratio(a['ISE'], b['ISE'])} ({_num(a['ISE'])} / {_num(b['ISE'])}) | "
                     f"{_ratio(a['CE'], b['CE'])} | {'yes' if both else '**no**: the ratio compares a failed run'} |")
    lines.append("")
    return "\n".join(lines)


#: RUNS key -> the controller's name in studies/robustness.py (its RUNS).
MONTE_CARLO = {"npcsc": "npcsc", "npftcsc": "paper", "npcsc_1khz": "npcsc_1khz", "npftcsc_robust_1khz": "robust_1khz",
               "pd": "pd", "npcsc_tuned": "npcsc_tuned", "npftcsc_tuned": "npftcsc_tuned", "pd_tuned": "pd_tuned"}


def _robustness(directory, lc):
    """The summary ``studies.robustness --summary`` wrote for ``lc`` in ``directory`` (None: none there)."""
    for f in sorted(Path(directory).glob("robustness_lc*.json")):
        doc = json.loads(f.read_text())
        if math.isclose(float(doc["lc"]), float(lc)):
            return f, doc
    return None, None


#: Where a table links docs/robustness.md: replaced by the path relative to the file written (``_linked``).
ROBUSTNESS_LINK = "{robustness.md}"


def _linked(text: str, out: Path) -> str:
    """``text`` with :data:`ROBUSTNESS_LINK` as docs/robustness.md relative to the directory ``out``."""
    import os

    doc_md = Path(__file__).resolve().parent.parent / "docs" / "robustness.md"
    return text.replace(ROBUSTNESS_LINK, os.path.relpath(doc_md, Path(out).resolve()))


def _monte_carlo_table(path, doc) -> str:
    """The Monte-Carlo rows of every run of the table (docs/robustness.md), from a ``--summary`` file."""
    def q(a, b):
        f = (lambda x: "inf" if x is None else (f"{x:.3f}" if x < 1e3 else f"{x:.1e}"))
        return f"{f(a)} [{f(b)}]"

    lines = [f"Monte-Carlo of every controller ([docs/robustness.md]({ROBUSTNESS_LINK}), `{_shown(path)}`: "
             f"`{doc['command']}`): {doc['runs']} runs each, {doc['duration']:g} s, seed {doc['seed']}; random start "
             "(half near the paper's, half anywhere inside the bounds), d(t) x U(0, 3), 20 % mass and length "
             "mismatch, noise 1e-4, half the runs one period of delay", "",
             "| controller | violating runs, any bound | violating its own bounds | near the paper's start "
             "| anywhere inside | IAE median [p90] all runs | IAE median [p90] clean runs |",
             "|---|---|---|---|---|---|---|"]
    for key, (label, _, _, _) in RUNS.items():
        c = doc["controllers"].get(MONTE_CARLO[key])
        if c is None:
            continue
        clean = ("n/a" if c["runs"] == c["violating"] else q(c["clean_iae_median"], c["clean_iae_p90"]))
        lines.append(f"| {label} | {c['violating']} / {c['runs']} | {c['own_violating']} / {c['runs']} | "
                     f"{c['near_violating']} / {c['near']} | {c['anywhere_violating']} / {c['anywhere']} | "
                     f"{q(c['iae_median'], c['iae_p90'])} | {clean} |")
    return "\n".join(lines + [""])


NOTES = [
    "Notes",
    "",
    "- IAE, ISE, CE integrate over the control steps that ran with finite numbers (left sums, "
    "CE with tau_rated = [20, 5] N m and Ts = the duration). A run that did not complete covers "
    "only [0, ran to t]: its numbers are not comparable with the paper's, and the last steps "
    "before the blow-up dominate them.",
    "- A violation step is a control step with a state on or outside its bound; the law's maps "
    "floor their margins there (counted as floored steps in table2.json) and the run continues "
    "until its numbers leave the floats.",
    "- NPCSC is the reconstruction of control_law.md section 6 (k1 = k3 = k5 = k7 = 0, no observer, "
    "identity tracking map): it does not impose the tracking bound, and neither does the PD; their tracking "
    "count measures e1 against the NPFTCSC bounds, and 'keeps its bounds' means position and velocity for them.",
    "- The printed law fails at 1 kHz (control_law.md section 8, docs/robust_preset.md): NPFTCSC crosses "
    "the lower bound of q1' near t = 0.08 s (gravity uncompensated at the start while the shrinking funnel "
    "asks for a joint-1 velocity beyond -0.5; then the sampled command-filter mode). NPCSC crosses it "
    "near 0.12-0.14 s: its start asks for q1' ~ -k2 e1(0) J1 = -0.84 rad/s with gravity uncompensated, "
    "held at 2-10 kHz only by the velocity barrier (over 200 N m), and at 1 kHz the forward-Euler step "
    "of its weight loop (eqs. 17-18) is unstable near the bound (docs/npcsc.md).",
    "- Preset rows: NPFTCSC robust_1khz (docs/robust_preset.md); NPCSC npcsc_1khz = the printed gains with "
    "robust_1khz's discretisation where it applies (omega_rate, tau_limit): with the actuator's limit the "
    "start crosses q1' even at 10 and 50 kHz, so no discretisation option makes it hold (docs/npcsc.md); "
    "the PD is studies/baselines.py with its default gains (nominal M, C, G: more model than Assumption 3).",
    "- Tuned rows (where present): the gains of the common tuning procedure (studies/tuning.py: IAE subject "
    "to 0 violations of the controller's bounds and CE no higher than the paper's; its search is recorded in "
    "docs/npcsc.md).",
    "- Monte-Carlo rows (with --robustness): the summaries python -m studies.robustness --summary wrote "
    "(docs/robustness.md); a run violates when any control step has a state on or outside any bound, "
    "'its own bounds' counts only those the controller imposes (as 'keeps its bounds' above); clean runs are "
    "those with no violation of any bound; IAE of a run that did not complete counts as inf.",
    "",
]


def _pd_tuned() -> dict:
    from studies.baselines import TUNED_GAINS

    return TUNED_GAINS


def _shown(path) -> str:
    """``path`` as the tables print it: relative to the repository when inside it (no machine's paths)."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    p = Path(path).absolute()
    for base in (root, root.resolve()):
        try:
            return str(p.relative_to(base))
        except ValueError:
            continue
    return str(path)


def _run_pd(scenario, key, lc, duration, substeps):
    from ftc_controller.core.offline import Batch
    from studies.baselines import TUNED_GAINS, simulate_pd

    gains = TUNED_GAINS if key == "tuned" else {}
    return simulate_pd(scenario, Batch(size=1), lc=lc, duration=duration, substeps=substeps, **gains)[0]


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
    missing = [lc for lc in args.lc if args.robustness and _robustness(args.robustness, lc)[1] is None]
    if missing:
        sys.stderr.write(f"reproduce_paper.py: --robustness: no summary for lc {missing[0]:g} in {args.robustness} "
                         "(python -m studies.robustness --lc L --summary DIR/robustness_lcL.json)\n")
        return 2
    root = Path(args.out)
    tables, docs = [], {}
    for lc in args.lc:
        out = root if len(args.lc) == 1 else root / f"lc{lc:g}"
        results, traces, settings = {}, {}, None
        for key, (label, _, law, preset) in RUNS.items():
            if (law != "pd" and preset not in presets.PRESETS) or (law == "pd" and preset and not _pd_tuned()):
                continue                                   # a tuned preset not (yet) shipped
            started = time.monotonic()
            progress = step_reporter(f"[reproduce_paper] lc {lc:g} {label}")  # a bar on a terminal only
            try:
                if law == "pd":
                    m = _run_pd(scenario, preset, lc, args.duration, args.substeps)
                    run = None
                else:
                    run = simulate(scenario, substeps=args.substeps, lc=lc, law=law, preset=preset,
                                   duration=args.duration, rate_hz=args.rate_hz, progress=progress)
                    m = run.metrics
            except ValueError as exc:
                progress(1, 1)
                sys.stderr.write(f"reproduce_paper.py: {exc}\n")
                return 2
            state = "completed" if m["completed"] else "ended early (non-finite)"
            sys.stderr.write(f"[reproduce_paper] lc {lc:g} {label}: {state}, IAE={_num(m['IAE'])} "
                             f"ISE={_num(m['ISE'])} CE={_num(m['CE'])}, first crossing: {_crossing(m)} "
                             f"({time.monotonic() - started:.1f} s)\n")
            results[key] = m
            if run is None:
                continue
            traces[label] = run.trace
            s = run.settings
            if settings is None:
                settings = {k: s[k] for k in ("rate_hz", "dt", "substeps", "duration", "lc", "neurons", "preset")}
                settings.update(scenario=_shown(path), rbf=dict(scenario.rbf),
                                preset_description=presets.PRESETS["paper"]["description"],
                                plant=s["plant"], gains={}, options=s["options"],
                                npcsc="reconstructed per control_law.md section 6: k1 = k3 = k5 = k7 = 0, "
                                      "D_hat = 0, eps_e = e1 (Je = 1, Phie_t = 0)")
            settings["gains"][key] = s["gains"]
            settings.setdefault("options_by_run", {})[key] = s["options"]
        out.mkdir(parents=True, exist_ok=True)
        table = _table(results, settings)
        if args.robustness:
            table += "\n" + _monte_carlo_table(*_robustness(args.robustness, lc))
        tables.append(table)
        doc = {**results, "paper": PAPER_TABLE2, "settings": settings}
        docs[f"{lc:g}"] = doc
        (out / "table2.md").write_text(_linked("# Table 2 of the paper, reproduced offline\n\n" + table + "\n" +
                                               "\n".join(NOTES), out))
        (out / "table2.json").write_text(json.dumps(_strict(doc), indent=2, allow_nan=False) + "\n")
        title = f"{settings['rate_hz']:g} Hz, lc = {settings['lc'][0]:g} m"
        figs = paper_figures(traces, out, title=title)
        sys.stderr.write(f"[reproduce_paper] wrote {out / 'table2.md'}, {out / 'table2.json'}, "
                         f"{', '.join(p.name for p in figs)}\n")
    text = "# Table 2 of the paper, reproduced offline\n\n" + "\n".join(tables) + "\n" + "\n".join(NOTES)
    if len(args.lc) > 1:
        root.mkdir(parents=True, exist_ok=True)
        (root / "table2.md").write_text(_linked(text, root))
        (root / "table2.json").write_text(json.dumps(_strict(docs), indent=2, allow_nan=False) + "\n")
    print(_linked(text, root))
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
