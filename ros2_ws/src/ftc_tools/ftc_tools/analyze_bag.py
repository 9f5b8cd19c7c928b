"""``analyze_bag.py BAG [--out DIR] [--json FILE] [--compare BAG2] [--no-figures]``.

Prints the summary of a recorded run (metrics of the contract, violations per
bound with their times, loop statistics, parameter changes) from the bag
alone, writes Figures 3-8 of the paper next to the bag (``--out`` elsewhere)
and, with ``--json``, the summary as JSON (system.md "JSON metrics" keys,
plus ``loop`` and ``parameters``). ``--compare BAG2`` adds a side-by-side
table of both bags and overlaid figures. ``--replay-controller [--params
FILE] [--set NAME=VALUE ...]`` re-runs the controller's law on the recorded
joint states instead (``ftc_tools.replay``). Each bag is read once into a
run record (``ftc_tools.run_record``). A bag cut short (killed recorder) is
read up to its last complete chunk; a bag without ``metadata.yaml`` gets one
rebuilt. Exit codes: 0 done, 1 no controller diagnostics in a bag, 2 no
readable bag (the replay: 1 for whatever it cannot replay).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import analysis, bag_reader, replay
from .run_record import read_run

__all__ = ["main", "report_json"]


def report_json(report: dict) -> dict:
    """The ``--json`` object: the flat summary plus the loop details and parameter events."""
    out = analysis.summary(report)
    out["loop"] = report["loop"]
    out["parameters"] = report["parameters"]
    out["violation_intervals"] = {k: v["intervals"] for k, v in report["violations"].items()}
    out["metadata"] = report["metadata"]
    return out


def _write_json(path: str, obj) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(obj, indent=2, default=float) + "\n", encoding="utf-8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="analyze_bag.py", description=__doc__.split("\n\n")[1])
    parser.add_argument("bag", help="bag directory (or its .mcap file)")
    parser.add_argument("--out", help="directory for the figures (default: next to the bag)")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON to FILE")
    parser.add_argument("--compare", metavar="BAG2", help="a second bag: side-by-side table, overlaid figures")
    parser.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    replay.add_arguments(parser)
    args = parser.parse_args(argv)
    if args.replay_controller:
        if args.compare:
            parser.error("--compare does not go with --replay-controller")
        return replay.run(args)
    given = [o for o, v in (("--params", args.params), ("--set", args.set_params),
                            ("--replay-out", args.replay_out), ("--replay-json", args.replay_json)) if v]
    if given:
        parser.error(f"{', '.join(given)} only go with --replay-controller")

    try:
        reports = [analysis.analyze(read_run(args.bag))]
        if args.compare:
            reports.append(analysis.analyze(read_run(args.compare)))
    except bag_reader.BagReadError as exc:
        print(f"analyze_bag: {exc}", file=sys.stderr)
        return 2
    missing = [r["bag"] for r in reports if r["metrics"] is None]

    if not args.no_figures and not missing:
        if len(reports) == 1:
            out = Path(args.out) if args.out else analysis.figures_dir_for(args.bag)
            labels = {analysis.label_of(reports[0]): reports[0]}
        else:
            a, b = (analysis.label_of(r) for r in reports)
            if a == b:
                a, b = f"A {a}", f"B {b}"
            labels = {a: reports[0], b: reports[1]}
            out = Path(args.out) if args.out else \
                analysis.figures_dir_for(args.bag).parent / f"compare_{Path(args.compare).resolve().name}"
        paths = analysis.figures(labels, out, title=" vs ".join(labels))
        for r in reports:
            r["figures"] = [str(p) for p in paths]

    for r in reports:
        print(analysis.format_summary(r))
        print()
    if len(reports) == 2:
        print(analysis.compare_table(reports[0], reports[1],
                                     labels=(analysis.label_of(reports[0]), analysis.label_of(reports[1]))))
    if args.json:
        obj = report_json(reports[0]) if len(reports) == 1 else {
            "a": report_json(reports[0]), "b": report_json(reports[1])}
        _write_json(args.json, obj)
    if missing:
        print(f"analyze_bag: no controller diagnostics ({names_diag()}) in {', '.join(missing)}",
              file=sys.stderr)
        return 1
    return 0


def names_diag() -> str:
    from ftc_msgs_py import names

    return names.TOPIC_DIAGNOSTICS


if __name__ == "__main__":
    sys.exit(main())
