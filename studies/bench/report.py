"""The tables printed at the end of ``scripts/bench.py`` and ``studies/soak.py``, and the JSON of the benchmarks."""

from __future__ import annotations

import json

__all__ = ["table", "bench_rows", "format_bench", "emit_json"]


def emit_json(result, path=None) -> str:
    """Print ``result`` as indented JSON and, when ``path`` is given, write it there too."""
    text = json.dumps(result, indent=2)
    print(text)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    return text


def _fmt(x, spec: str = ".1f") -> str:
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return format(x, spec) if isinstance(x, float) else str(x)
    return str(x)


def table(rows: list[tuple], header=("figure", "value", "baseline / note")) -> str:
    """A plain-text table (also valid markdown) of ``rows`` of strings."""
    rows = [tuple(str(c) for c in r) for r in rows]
    widths = [max(len(header[i]), *(len(r[i]) for r in rows)) for i in range(len(header))]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join([line, sep, *body])


def _pq(d: dict | None, unit: str = "us") -> str:
    if not d:
        return "n/a"
    return f"p50 {_fmt(d.get('p50'))} / p99 {_fmt(d.get('p99'))} {unit}"


def bench_rows(r: dict) -> list[tuple]:
    """Every figure of a bench result, one row each."""
    rows = []
    step = r.get("controller_step")
    if step:
        rows.append(("controller step (node path, in process)", _pq(step.get("controller_step_us")),
                     f"core.law.step {_pq(step.get('law_step_us'))}; signals "
                     f"{_pq(step.get('sample_us'))}; {step.get('neurons')} neurons, "
                     f"preset {step.get('preset')}"))
    step7 = r.get("controller_step_7dof")
    if step7:
        rows.append((f"controller step, {step7.get('joints')} joints (node path, in process)",
                     _pq(step7.get("controller_step_us")),
                     f"core.law.step {_pq(step7.get('law_step_us'))}; signals "
                     f"{_pq(step7.get('sample_us'))}; {step7.get('neurons')} neurons, "
                     f"preset {step7.get('preset')}, {step7.get('scenario')}"))
    off = r.get("offline")
    if off:
        rows.append((f"offline run, {off['scenario_s']:g} s scenario", f"{_fmt(off['offline_run_s'], '.2f')} s",
                     f"{_fmt(off['single_realtime_factor'])}x real time; completed "
                     f"{_fmt(off['completed'])}, violations {off['violations']}"))
        rows.append((f"offline, {off['batch']} runs batched", f"{_fmt(off['batched_s'], '.2f')} s",
                     f"{off['batch_completed']}/{off['batch']} completed; "
                     f"{_fmt(off['batch_sim_seconds_per_s'])} sim-s per s"))
    loop = r.get("loop")
    if loop:
        rows.append(("closed loop: achieved rate", f"{_fmt(loop['rate_hz'], '.2f')} Hz",
                     f"target 1000 Hz, {loop['steps']} steps in {loop['seconds']:g} s"))
        rows.append(("closed loop: late steps", f"{_fmt(loop['late_pct'], '.2f')} %",
                     f"{loop['late_steps']} steps > 0.5 ms past their deadline; worst "
                     f"{_fmt(loop.get('max_late_us'), '.0f')} us"))
        if loop.get("unanswered_pct") is not None:
            rows.append(("closed loop: unanswered states", f"{_fmt(loop['unanswered_pct'], '.2f')} %",
                         f"{loop.get('unanswered')} of {loop['steps']} states got no command"))
        rows.append(("closed loop: JointState -> command latency", _pq(loop["latency_us"]),
                     f"bare ping-pong {_pq(r.get('bare_pingpong_us'))}; max "
                     f"{_fmt(loop['latency_us'].get('max'), '.0f')} us"))
        rows.append(("latency ratio p50 (system / bare)", _fmt(r.get("latency_ratio_p50"), ".2f"),
                     "goal <= 1.3; the simulator's latency over the lower ping-pong p50"))
        for node, pct in (loop.get("cpu_pct") or {}).items():
            rows.append((f"closed loop: CPU {node}", f"{_fmt(pct)} %",
                         f"RSS {_fmt((loop.get('rss_mb') or {}).get(node))} MB (100 % = one core)"))
        c = loop.get("controller") or {}
        rows.append(("closed loop: controller step in the loop", _pq(c.get("step_us")),
                     f"stepped {c.get('stepped')}, dropped {c.get('dropped_total')}, "
                     f"violations {c.get('violations')}; unanswered steps {loop.get('stale_steps')}"))
    l7 = r.get("loop_7dof")
    if l7:
        c7 = l7.get("controller") or {}
        rows.append(("closed loop, 7 joints: rate", f"{_fmt(l7['rate_hz'])} Hz",
                     f"{l7['steps']} steps in {l7['seconds']:g} s; late {_fmt(l7['late_pct'], '.2f')} %, "
                     f"unanswered {_fmt(l7.get('unanswered_pct'), '.2f')} %; {l7.get('scenario')}"))
        rows.append(("closed loop, 7 joints: latency", _pq(l7.get("latency_us")),
                     f"controller step in the loop {_pq(c7.get('step_us'))}; violations {c7.get('violations')}"))
    ll = r.get("loop_loaded")
    if ll:
        tag = f"closed loop, {ll['busy_loops']} busy loops"
        q = loop or {}
        rows.append((f"{tag}: achieved rate", f"{_fmt(ll['rate_hz'], '.2f')} Hz",
                     f"quiet {_fmt(q.get('rate_hz'), '.2f')} Hz"))
        rows.append((f"{tag}: late steps", f"{_fmt(ll['late_pct'], '.2f')} %",
                     f"quiet {_fmt(q.get('late_pct'), '.2f')} %"))
        rows.append((f"{tag}: unanswered states", f"{_fmt(ll['unanswered_pct'], '.2f')} %",
                     f"quiet {_fmt(q.get('unanswered_pct'), '.2f')} %"))
        rows.append((f"{tag}: JointState -> command latency", _pq(ll["latency_us"]),
                     f"quiet {_pq(q.get('latency_us'))}"))
    lr = r.get("loop_recorded")
    if lr:
        rows.append(("closed loop + recorder: latency paired in the bag", _pq(lr["latency_us"]),
                     f"simulator's own {_pq(lr.get('sim_latency_us'))}; answers after the next "
                     f"state {lr.get('late_answers')}, unanswered {lr.get('unanswered')}"))
        if r.get("latency_ratio_p50_paired") is not None:
            rows.append(("latency ratio p50, paired (recorded / bare)",
                         _fmt(r.get("latency_ratio_p50_paired"), ".2f"), "goal <= 1.3"))
        age = lr.get("applied_command_age_steps") or {}
        if age.get("identified"):
            rows.append(("closed loop + recorder: age of the applied torque",
                         f"p50 {_fmt(age['p50'], '.0f')} / p99 {_fmt(age['p99'], '.0f')} steps",
                         f"answer to the latest state applied in {_fmt(age['fresh_pct'])} % of "
                         f"{age['identified']} identified steps (0 = fresh)"))
        cpu = lr.get("cpu_pct") or {}
        rows.append(("closed loop + recorder: CPU", ", ".join(f"{k} {_fmt(v)} %" for k, v in cpu.items()),
                     f"rate {_fmt(lr.get('rate_hz'), '.2f')} Hz, late {_fmt(lr.get('late_pct'), '.2f')} %"))
    ls = r.get("lockstep")
    if ls:
        base = ls.get("echo_baseline") or {}
        rows.append(("lockstep real-time factor (real controller)", f"{_fmt(ls['realtime_factor'], '.2f')}x",
                     f"echo controller {_fmt(base.get('realtime_factor'), '.2f')}x"
                     + (f" ({base['error']})" if base.get("error") else "")
                     + f"; {_fmt(ls['steps_per_s'], '.0f')} steps/s"))
    rec = r.get("recorder")
    if rec:
        rows.append(("recorder throughput without loss", f"{_fmt(rec['recorder_msgs_per_s'], '.0f')} msg/s",
                     f"system load {rec['system_msgs_per_s']} msg/s; recorder CPU "
                     f"{_fmt(rec.get('recorder_cpu_pct'))} %"))
        for ph in rec["phases"]:
            rows.append((f"  recorder at {ph['target_msgs_per_s']:g} msg/s offered",
                         f"{ph['recorded']}/{ph['published']} recorded",
                         f"offered {_fmt(ph['achieved_msgs_per_s'], '.0f')} msg/s"
                         + ("; the publisher could not go faster" if ph["publisher_limited"] else "")))
    for key, when in (("pingpong", "before the loops"), ("pingpong_after", "after the loops")):
        pp = r.get(key)
        if pp:
            rows.append((f"bare rclpy ping-pong round trip, {when}", _pq(pp),
                         f"{pp.get('answered')}/{pp.get('sent')} answered; max "
                         f"{_fmt(pp.get('max'), '.0f')} us"))
    m = r.get("machine") or {}
    if m:
        rows.append(("machine", f"{m.get('cpu_model')}", f"{m.get('cores_logical')} cores, Python "
                     f"{m.get('python')}, load at start {m.get('load_average_at_start')}"))
    return rows


def format_bench(r: dict) -> str:
    text = table(bench_rows(r))
    notes = [n for part in r.values() if isinstance(part, dict) for n in part.get("notes", [])]
    if notes:
        text += "\n" + "\n".join(f"note: {n}" for n in notes)
    return text
