#!/usr/bin/env python3
"""Soak run: simulator, controller and recorder in realtime for minutes; memory and rate each second.

    python -m studies.soak [--minutes 10] [--out DIR] [--warmup 30] [--preset NAME] [-p NAME:=VALUE]

A fallen arm (the controller disengaged for ``--reset-after`` s) is reset, as
an operator would, and counted. Pass: after the warm-up every process's
resident memory grows by at most
20 MB, and the loop's mean rate over the last minute is within 0.5 % of the
first minute's. Prints progress every 30 s and the verdict at the end;
writes ``soak.csv`` (one row per second), ``soak.png`` (memory and rate
against time), ``soak.json`` (verdict and final statistics) and the bag into
``--out`` (default ``runs/soak-<timestamp>/``). Exit 0 on pass, 1 on fail,
2 on bad arguments. Not part of CI. The logic is ``studies.bench.soak``.
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="soak.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=10.0, help="length of the run in minutes (default 10)")
    p.add_argument("--warmup", type=float, default=30.0, help="seconds not judged (default 30)")
    p.add_argument("--out", default=None, help="output directory (default runs/soak-<timestamp>)")
    p.add_argument("--preset", default=None, help="controller preset (default robust_1khz)")
    p.add_argument("--reset-after", type=float, default=2.0,
                   help="reset the arm once the controller has been disengaged this long (the arm "
                        "fell out of its bounds); 0 never (default 2 s)")
    p.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE",
                   help="controller parameter, e.g. -p tracking_map:=false")
    a = p.parse_args(argv)
    if not a.minutes * 60.0 >= a.warmup + 130.0:
        sys.stderr.write(f"soak.py: --minutes {a.minutes:g} leaves under 130 s after the "
                         f"{a.warmup:g} s warm-up\n")
        return 2
    from ftc_msgs_py.paths import repo_root
    from studies.bench import measure, report, soak

    try:
        params = measure.workload_params(a.preset, a.p)
    except ValueError as exc:
        sys.stderr.write(f"soak.py: {exc}\n")
        return 2
    out = Path(a.out) if a.out else repo_root() / "runs" / time.strftime("soak-%Y%m%d-%H%M%S")
    machine = measure.machine_info()

    def say(text: str) -> None:
        sys.stderr.write(f"[soak] {text}\n")
        sys.stderr.flush()

    say(f"{machine['cpu_model']}, {machine['cores_logical']} cores, load "
        f"{machine['load_average_at_start']}; controller {params}")
    result = soak.run_soak(a.minutes, out, params=params, warmup_s=a.warmup,
                           reset_after=a.reset_after, say=say)
    rows = result.pop("rows")
    csv_path = soak.write_csv(rows, out / "soak.csv")
    v = result["verdict"]
    png = soak.write_png(rows, out / "soak.png", warmup_s=a.warmup,
                         title=f"soak {a.minutes:g} min: {'PASS' if v['passed'] else 'FAIL'}")
    result["machine"] = machine
    result["load_average_at_end"] = [round(x, 2) for x in __import__("os").getloadavg()]
    result["command"] = "python -m studies.soak " + " ".join(argv)
    (out / "soak.json").write_text(json.dumps(result, indent=2, default=str) + "\n")

    table = []
    for name, c in v["checks"].items():
        if not isinstance(c, dict):
            table.append((name, str(c), "FAIL"))
        elif "growth_mb" in c:
            table.append((name, f"{c['first_mb']} -> {c['last_mb']} MB ({c['growth_mb']:+.2f} MB)",
                          f"limit +{c['limit_mb']:g} MB: {'pass' if c['passed'] else 'FAIL'}"))
        elif "change_pct" in c:
            judged = "pass" if c["passed"] else ("FAIL" if c["passed"] is False else "not judged")
            table.append((name, f"{c['first_minute']} -> {c['last_minute']} Hz ({c['change_pct']:+.3f} %)",
                          f"limit +-{c['limit_pct']:g} %: {judged}"))
        else:
            table.append((name, c.get("reason", ""), "FAIL" if c.get("passed") is False else ""))
    fs = result.get("final_sim_stats") or {}
    table.append(("simulator over the run", f"{fs.get('steps')} steps, {fs.get('rate_hz')} Hz",
                  f"late {fs.get('late_pct')} %, commands {fs.get('commands')}, dropped {fs.get('dropped')}"))
    table.append(("controller engaged", f"{result.get('engaged_pct')} % of the samples",
                  f"{len(result['resets'])} resets of a fallen arm (after {a.reset_after:g} s "
                  "disengaged)"))
    print(report.table(table, header=("check", "measured", "verdict")))
    print(f"SOAK {'PASS' if v['passed'] else 'FAIL'} ({a.minutes:g} min, warm-up {a.warmup:g} s); "
          f"{csv_path}, {png}, {out / 'soak.json'}")
    return 0 if v["passed"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
