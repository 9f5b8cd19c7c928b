#!/usr/bin/env python3
"""The presets through ROS: simulator (pybullet), controller and recorder, one run per row.

    python -m studies.robust_ros                                # robust_1khz, lc 0.5 and 1.0, realtime
    python -m studies.robust_ros --presets robust_1khz,paper --clock realtime,lockstep
    python -m studies.robust_ros --option tau_limit=inf         # e.g. the preset without its torque limit

Each row is one ``scripts/start_system.py --preset P --params FILE --summary-json ...``
(20 s of the paper's scenario; ``FILE`` sets ``model.lc1 = model.lc2 = lc`` for the
simulator and the controller, and any ``--option``/``--gain`` for the controller).
Prints a markdown table of the summaries (metrics from the recorded bag, as
``scripts/analyze_bag.py`` computes them) with the loop numbers (achieved
rate, late and stale steps, latency). Runs go to ``runs/robust_ros/<stamp>/``.
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robust_ros.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--presets", default="robust_1khz", help="comma-separated presets (default robust_1khz)")
    p.add_argument("--lc", default="0.5,1.0", help="comma-separated centroid offsets [m] (default 0.5,1.0)")
    p.add_argument("--clock", default="realtime", help="realtime, lockstep or both, comma separated")
    p.add_argument("--duration", type=float, default=20.0, help="sim seconds per run (default 20)")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option override (YAML value), repeatable")
    p.add_argument("--gain", action="append", default=[], metavar="KEY=VALUE",
                   help="controller gain override, repeatable")
    p.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                   help="simulator parameter override (YAML value), e.g. 'disturbance=[\"5*sin(t)\", \"0\"]'")
    p.add_argument("--out", default=None, help="base directory (default runs/robust_ros/<stamp>)")
    p.add_argument("--json", default=None, help="also write the rows as JSON here")
    return p


def _overrides(items, what):
    import yaml

    out = {}
    for item in items:
        if "=" not in item:
            raise SystemExit(f"robust_ros.py: --{what} {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        v = yaml.safe_load(value)
        if isinstance(v, str) and v.lower() in ("inf", ".inf"):
            v = math.inf
        if isinstance(v, list):
            v = [math.inf if isinstance(x, str) and x.lower() in ("inf", ".inf") else x for x in v]
        out[key.strip()] = v
    return out


def _params_file(path: Path, lc: float, ctrl: dict, sim: dict | None = None) -> Path:
    import yaml

    def model():
        return {"model": {"lc1": float(lc), "lc2": float(lc)}}   # a fresh dict each: no YAML aliases

    def plain(v):
        if isinstance(v, float) and math.isinf(v):
            return ".inf"
        if isinstance(v, list):
            return [plain(x) for x in v]
        return v

    doc = {"arm_sim": {"ros__parameters": {**model(), **(sim or {})}},
           "ftc_controller": {"ros__parameters": {**model(), **{k: plain(v) for k, v in ctrl.items()}}}}
    text = yaml.safe_dump(doc, sort_keys=False).replace("'.inf'", ".inf")
    path.write_text(text)
    return path


def run_one(preset, lc, clock, duration, ctrl, base: Path, sim: dict | None = None) -> dict:
    tag = f"{preset}-lc{lc:g}-{clock}"
    out = base / tag
    out.mkdir(parents=True, exist_ok=True)
    params = _params_file(out / "params.yaml", lc, ctrl, sim)
    summary = out / "summary_row.json"
    cmd = [sys.executable, str(HERE / "start_system.py"), "--preset", preset, "--params", str(params),
           "--duration", f"{duration:g}", "--summary-json", str(summary), "--out", str(out / "run"),
           "--no-figures"]
    if clock == "lockstep":
        cmd.append("--lockstep")
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    row = {"preset": preset, "lc": lc, "clock": clock, "returncode": proc.returncode, "wall_s": wall,
           "cmd": " ".join(cmd[1:])}
    if summary.is_file():
        row["summary"] = json.loads(summary.read_text())
    else:
        row["stderr_tail"] = proc.stderr[-2000:] + proc.stdout[-2000:]
    return row


def _get(d, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _f(x, fmt):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def format_row(r: dict) -> str:
    s = r.get("summary")
    if s is None or not s.get("steps"):
        return f"| {r['preset']} | {r['lc']:g} | {r['clock']} | run failed (exit {r['returncode']}) | | | | | |"
    v = s.get("violations", {})
    lat = s.get("latency_us") or {}
    tau = "/".join(f"{x:.0f}" for x in (s.get("max_abs_tau") or []))
    return (f"| {r['preset']} | {r['lc']:g} | {r['clock']} | {v.get('position')} {v.get('velocity')} "
            f"{v.get('tracking')} | {_f(s.get('IAE'), '.4f')} | {_f(s.get('ISE'), '.5f')} | "
            f"{_f(s.get('CE'), '.3f')} | {tau} | {_f(s.get('rate_hz'), '.1f')} Hz, {s.get('steps')} steps, "
            f"late {s.get('late_steps')}, unanswered {s.get('unanswered')}, latency p50/p99 "
            f"{_f(lat.get('p50'), '.0f')}/{_f(lat.get('p99'), '.0f')} us |")


HEADER = ("| preset | lc [m] | clock | violations P V T [steps] | IAE | ISE | CE | max abs tau [N m] | loop |\n"
          "|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    gains = {k: float(v) for k, v in _overrides(args.gain, "gain").items()}   # ROS doubles, never integers
    ctrl = {**gains, **_overrides(args.option, "option")}
    sim = _overrides(args.sim, "sim")
    base = Path(args.out) if args.out else (HERE.parent / "runs" / "robust_ros" / time.strftime("%Y%m%d-%H%M%S"))
    base.mkdir(parents=True, exist_ok=True)
    print(f"<!-- python -m studies.robust_ros {' '.join(argv)} ; runs in {base} -->")
    print(HEADER, flush=True)
    rows = []
    for preset in args.presets.split(","):
        for lc in (float(x) for x in args.lc.split(",")):
            for clock in args.clock.split(","):
                r = run_one(preset.strip(), lc, clock.strip(), args.duration, ctrl, base, sim)
                rows.append(r)
                print(format_row(r), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=str))
    return 0 if all(r.get("summary") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
