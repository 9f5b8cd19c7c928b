"""Benchmarks of the system, each beside its baseline, in one run.

    python scripts/bench.py [--json FILE] [--seconds S] [--parts step,offline,pingpong,loop,...]
                            [--load N]

In order: the controller step (the node's real per-message path in process,
the paper's 81-neuron layout, beside ``core.law.step`` alone), the same for the
7-joint KUKA iiwa of ``scenarios/iiwa7.yaml`` (part ``step_7dof``, run after
``step`` whenever ``step`` runs: 63 neurons of the per-joint layout), the offline
run of the 20 s scenario (single and 256 batched), the bare rclpy ping-pong
between two processes (the physical floor), the closed loop (simulator and
controller processes in realtime for S s: rate, late steps, JointState ->
command latency as the simulator measures it, CPU per node), the same loop
recorded (the latency paired state by state in the bag, as a cross-check,
and the recorder's CPU), lockstep
against the real controller (beside an echo controller) and the recorder's
throughput without loss. With ``--load N`` the closed loop runs a second
time, with N busy loops (``python3 -c 'while 1: pass'``, normal priority)
beside it, in the same run: ``loop_loaded`` (the ``loop`` keys plus
``unanswered_pct`` and ``busy_loops``) and ``loaded_ratios`` (loaded over
quiet). The optional part ``loop_7dof`` (only when ``--parts`` names it) is the
closed loop of the 7-joint arm, both nodes configured from ``scenarios/iiwa7.yaml``
(key ``loop_7dof``). Progress goes to stderr; every figure is printed as
a table at the end; ``--json`` writes system.md's keys (``controller_step_us``,
``controller_step_7dof_us``,
``offline_run_s``, ``batched_256_s``, ``loop``, ``lockstep_realtime_factor``,
``bare_pingpong_us``, ``latency_ratio_p50``) plus ``machine``,
``recorder_msgs_per_s``, ``latency_ratio_p50_paired`` (the bag-paired latency
over the floor) and every detail. The ping-pong runs before and after the
loops (the machine's load drifts); the lower p50 of the two is the floor.

``python scripts/bench.py`` (system.md's command) is a thin CLI over this
module; the figures themselves are :mod:`studies.bench.measure`.
"""

import argparse
import json
import sys
import time

__all__ = ["PARTS", "OPTIONAL_PARTS", "main"]

PARTS = ("step", "step_7dof", "offline", "pingpong", "loop", "loop_recorded", "lockstep", "recorder")
#: Parts run only when ``--parts`` names them.
OPTIONAL_PARTS = ("loop_7dof",)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bench.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--json", metavar="FILE", help="write the results as JSON to FILE")
    p.add_argument("--seconds", type=float, default=10.0,
                   help="length of the ping-pong, closed-loop and lockstep runs (default 10)")
    p.add_argument("--steps", type=int, default=20000, help="controller steps timed in process")
    p.add_argument("--batch", type=int, default=256, help="offline runs batched (default 256)")
    p.add_argument("--parts", default=",".join(PARTS),
                   help=f"comma-separated subset of {','.join(PARTS)} (default: all), or the "
                        f"optional {','.join(OPTIONAL_PARTS)}")
    p.add_argument("--preset", default=None, help="controller preset (default robust_1khz)")
    p.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE",
                   help="controller parameter for every part, e.g. -p tracking_map:=false")
    p.add_argument("--load", type=int, default=0, metavar="N",
                   help="also run the closed loop with N busy loops beside it (default 0: not)")
    p.add_argument("--recorder-rates", default="1000,2000,4000,8000",
                   help="ticks/s of the recorder phases (4 messages per tick)")
    return p


def main(argv: list[str]) -> int:
    a = _parser().parse_args(argv)
    parts = [x.strip() for x in a.parts.split(",") if x.strip()]
    bad = [x for x in parts if x not in PARTS + OPTIONAL_PARTS]
    if bad:
        sys.stderr.write(f"bench.py: --parts: unknown {bad} (known: {', '.join(PARTS + OPTIONAL_PARTS)})\n")
        return 2
    if a.load < 0:
        sys.stderr.write(f"bench.py: --load must be >= 0 (got {a.load})\n")
        return 2
    if not a.seconds > 0:
        sys.stderr.write(f"bench.py: --seconds must be > 0 (got {a.seconds})\n")
        return 2
    from studies.bench import measure, report

    try:
        params = measure.workload_params(a.preset, a.p)
    except ValueError as exc:
        sys.stderr.write(f"bench.py: {exc}\n")
        return 2

    t_start = time.monotonic()

    def say(text: str) -> None:
        sys.stderr.write(f"[bench {time.monotonic() - t_start:6.1f} s] {text}\n")
        sys.stderr.flush()

    res: dict = {"machine": measure.machine_info()}
    say(f"machine: {res['machine']['cpu_model']}, {res['machine']['cores_logical']} cores, load "
        f"{res['machine']['load_average_at_start']}; parts {', '.join(parts)}; workload {params}")
    steps = {
        "step": lambda: measure.controller_step(a.steps, params=params, say=say),
        "step_7dof": lambda: measure.controller_step_7dof(a.steps, params=params, say=say),
        "offline": lambda: measure.offline_runs(a.batch, params=params, say=say),
        "pingpong": lambda: measure.bare_pingpong(a.seconds, say=say),
        "loop": lambda: measure.closed_loop(a.seconds, params=params, say=say),
        "loop_7dof": lambda: measure.closed_loop(a.seconds, params=params, say=say,
                                                 scenario=measure.SCENARIO_7DOF),
        "loop_loaded": lambda: measure.closed_loop_loaded(a.seconds, a.load, params=params, say=say),
        "loop_recorded": lambda: measure.closed_loop_recorded(a.seconds, params=params, say=say),
        "lockstep": lambda: measure.lockstep(a.seconds, params=params, say=say),
        "recorder": lambda: measure.recorder_throughput(
            tuple(float(r) for r in a.recorder_rates.split(",")), say=say),
    }
    names = {"step": "controller_step", "step_7dof": "controller_step_7dof", "offline": "offline", "pingpong": "pingpong",
             "loop": "loop", "loop_recorded": "loop_recorded", "lockstep": "lockstep",
             "recorder": "recorder", "loop_loaded": "loop_loaded", "loop_7dof": "loop_7dof"}
    if "step" in parts and "step_7dof" not in parts:     # the 7-joint figures beside the two-joint ones
        parts.insert(parts.index("step") + 1, "step_7dof")
    if "pingpong" in parts and "loop" in parts:
        # the floor once more after the loops: the machine's load drifts (it is shared), so
        # the loop is bracketed and the lower (faster) of the two floors is the one used
        last = max(parts.index("loop"), parts.index("loop_recorded") if "loop_recorded" in parts else 0)
        parts.insert(last + 1, "pingpong_after")
        steps["pingpong_after"] = steps["pingpong"]
        names["pingpong_after"] = "pingpong_after"
    if a.load and "loop" in parts:
        at = parts.index("pingpong_after") if "pingpong_after" in parts else parts.index("loop")
        parts.insert(at + 1, "loop_loaded")
    failures = {}
    for i, part in enumerate(parts, start=1):
        say(f"({i}/{len(parts)}) {part}")
        try:
            res[names[part]] = steps[part]()
        except Exception as exc:  # noqa: BLE001 - one failing part must not lose the others
            failures[part] = f"{type(exc).__name__}: {exc}"
            say(f"{part} FAILED: {failures[part]}")
        res.setdefault("load_average_after", {})[part] = [round(x, 2) for x in __import__("os").getloadavg()]

    out = _contract(res, a)
    out["failures"] = failures
    out["elapsed_s"] = round(time.monotonic() - t_start, 1)
    out["command"] = "python scripts/bench.py " + " ".join(argv)
    out["workload"] = params
    print(report.format_bench({**res, **{k: out.get(k) for k in (
        "bare_pingpong_us", "bare_pingpong_runs_us", "latency_ratio_p50",
        "latency_ratio_p50_paired")}}))
    if failures:
        print("FAILED parts: " + "; ".join(f"{k}: {v}" for k, v in failures.items()))
    if a.json:
        from pathlib import Path

        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=2, default=str) + "\n", encoding="utf-8")
        say(f"wrote {a.json}")
    return 1 if failures else 0


def _contract(res: dict, a) -> dict:
    """system.md's keys first, then every detail."""
    out: dict = {}
    step = res.get("controller_step")
    if step:
        out["controller_step_us"] = step["controller_step_us"]
    step7 = res.get("controller_step_7dof")
    if step7:
        out["controller_step_7dof_us"] = step7["controller_step_us"]
    off = res.get("offline")
    if off:
        out["offline_run_s"] = off["offline_run_s"]
        out[f"batched_{off['batch']}_s"] = off["batched_s"]
    loop = res.get("loop")
    if loop:
        out["loop"] = {"rate_hz": loop["rate_hz"], "late_pct": loop["late_pct"],
                       "latency_us": {"p50": loop["latency_us"]["p50"],
                                      "p99": loop["latency_us"]["p99"]},
                       "cpu_pct": loop["cpu_pct"]}
    l7 = res.get("loop_7dof")
    if l7:
        out["loop_7dof"] = {"rate_hz": l7["rate_hz"], "late_pct": l7["late_pct"],
                            "unanswered_pct": l7["unanswered_pct"],
                            "latency_us": {"p50": l7["latency_us"]["p50"], "p99": l7["latency_us"]["p99"]},
                            "cpu_pct": l7["cpu_pct"], "violations": l7["controller"]["violations"],
                            "controller_step_us": l7["controller"]["step_us"]}
    ll = res.get("loop_loaded")
    if ll:
        out["loop_loaded"] = {"busy_loops": ll["busy_loops"], "rate_hz": ll["rate_hz"],
                              "late_pct": ll["late_pct"], "unanswered_pct": ll["unanswered_pct"],
                              "latency_us": {"p50": ll["latency_us"]["p50"],
                                             "p99": ll["latency_us"]["p99"]},
                              "cpu_pct": ll["cpu_pct"]}
        if loop:
            out["loop_unanswered_pct"] = loop["unanswered_pct"]
            out["loaded_ratios"] = _ratios(loop, ll)
    ls = res.get("lockstep")
    if ls:
        out["lockstep_realtime_factor"] = ls["realtime_factor"]
    runs = [r for r in (res.get("pingpong"), res.get("pingpong_after")) if r and r.get("p50")]
    pp = min(runs, key=lambda r: r["p50"]) if runs else None
    if pp:
        out["bare_pingpong_us"] = {"p50": pp.get("p50"), "p99": pp.get("p99")}
        out["bare_pingpong_runs_us"] = [{"p50": r["p50"], "p99": r["p99"]} for r in runs]
    if loop and pp and loop["latency_us"]["p50"]:
        out["latency_ratio_p50"] = round(loop["latency_us"]["p50"] / pp["p50"], 3)
    lr = res.get("loop_recorded")
    if lr and pp and (lr.get("latency_us") or {}).get("p50"):
        out["latency_ratio_p50_paired"] = round(lr["latency_us"]["p50"] / pp["p50"], 3)
    out["machine"] = res["machine"]
    rec = res.get("recorder")
    if rec:
        out["recorder_msgs_per_s"] = rec["recorder_msgs_per_s"]
    out["details"] = {k: v for k, v in res.items() if k != "machine"}
    return out


def _ratios(quiet: dict, loaded: dict) -> dict:
    """Loaded over quiet, per figure (``None`` where the quiet figure is 0 or missing)."""
    def r(a, b):
        return round(b / a, 3) if a and b is not None else None

    return {"rate_hz": r(quiet["rate_hz"], loaded["rate_hz"]),
            "late_pct": r(quiet["late_pct"], loaded["late_pct"]),
            "unanswered_pct": r(quiet["unanswered_pct"], loaded["unanswered_pct"]),
            "latency_p50": r(quiet["latency_us"]["p50"], loaded["latency_us"]["p50"]),
            "latency_p99": r(quiet["latency_us"]["p99"], loaded["latency_us"]["p99"])}


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main(sys.argv[1:]))
