"""Analysis of a recorded run from its bag alone.

:func:`analyze` takes the run's record (``ftc_tools.run_record.read_run``:
the bag read once; a bag cut short by a killed recorder and one without
``metadata.yaml`` read too, the latter gets its metadata rebuilt), or a
bag's path, read into one, and returns a report:

- ``metrics``: the contract's metrics (system.md "JSON metrics") of the
  controller's trace, rebuilt from the diagnostics topic and computed by
  ``arm_scenario.metrics.summarize``, the one implementation of them;
- ``violations``: per bound, the intervals of sim time with the state on
  or outside the bound (the criterion of ``arm_scenario.metrics``: any joint);
- ``loop``: achieved rate (JointStates per wall second, from receive times;
  sim rate from the header stamps), gaps (missing sim steps; receive gaps),
  JointState -> command latency from receive times (each command paired with
  the JointState it answers, see :func:`_answered_states`), unanswered
  JointStates, late answers, dropped messages (JointStates received up to
  the last command less the commands, plus commands the simulator refused),
  the controller's step time
  (``compute_us``), and the simulator's own counters (``/arm_sim/stats``);
- ``parameters``: every parameter event (initial values and retunes), with
  the sim time at which it was received;
- ``topics``: messages per topic.

:func:`summary` flattens a report into the JSON object of ``--summary-json``
(system.md: metrics plus ``bag``, ``rate_hz``, ``late_steps``,
``latency_us`` ``{p50, p99}``, ``dropped``); ``scripts/analyze_bag.py`` and
``scripts/start_system.py`` both print :func:`format_summary` of the same
report, so the two always agree on a bag. :func:`figures` draws Figures 3-8
of the paper (``ftc_tools.figures.paper_figures``) from one or more bags.
Nothing here reads a bag: every function takes the record (or the report
made of it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ftc_msgs_py import names
from ftc_msgs_py.layouts import FLAGS

from .run_record import Diagnostics, JointStates, RunRecord, rated_torques_of, read_run

__all__ = ["AnalysisError", "analyze", "summary", "format_summary",
           "compare_table", "figures", "loop_statistics", "violation_intervals", "supervision",
           "parameter_events", "label_of", "figures_dir_for", "SUMMARY_KEYS"]

#: Keys of :func:`summary` beyond the metrics (system.md "JSON metrics", system summary).
SUMMARY_KEYS = ("bag", "rate_hz", "late_steps", "latency_us", "dropped")
_MAX_INTERVALS = 200


class AnalysisError(RuntimeError):
    """A bag that holds nothing to analyse; the message says what is missing."""


# --- the trace ---------------------------------------------------------------------------------

def violation_intervals(trace: dict) -> dict:
    """Per bound, the intervals ``[t_start, t_end]`` with the state on or outside it.

    The steps are those ``arm_scenario.metrics`` counts (its
    ``violation_masks``: one criterion, completed steps only), so each bound's
    ``steps`` and the steps of its intervals equal the metrics' violation
    count. Each interval: ``{"start", "end", "steps", "joints" (1-based),
    "sides" ("lo"/"hi")}``; at most 200 per bound (``truncated`` says when
    there were more).
    """
    from arm_scenario.metrics import BOUNDS, violation_masks

    out = {name: {"intervals": [], "steps": 0, "truncated": False} for name in BOUNDS}
    t = np.asarray(trace.get("t", np.zeros(0)), dtype=float)
    if not t.size or any(f not in trace for f in ("q", "dq")) or \
            ("tau" not in trace and "tau_cmd" not in trace):
        return out
    for name, (bad, below, above) in violation_masks(trace).items():
        entry = out[name]
        entry["steps"] = int(np.sum(bad))
        if not np.any(bad):
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.astype(np.int8), [0]))))
        for a, b in zip(edges[::2], edges[1::2]):
            if len(entry["intervals"]) >= _MAX_INTERVALS:
                entry["truncated"] = True
                break
            rows = bad[a:b, None]
            joints = sorted({int(j) + 1 for j in np.flatnonzero(np.any((below | above)[a:b] & rows, axis=0))})
            sides = [s for s, m in (("lo", below), ("hi", above)) if np.any(m[a:b] & rows)]
            entry["intervals"].append({"start": float(t[a]), "end": float(t[b - 1]),
                                       "steps": int(b - a), "joints": joints, "sides": sides})
    return out


def supervision(trace: dict) -> dict | None:
    """What the controller's supervisor did (issue 15), from the diagnostics' ``mode`` and ``reason``.

    ``{"modes": {name: steps}, "recoveries", "transitions": {reason: count}, "first_recovery_at",
    "tracking_in_use"}`` (the last: steps with the tracking error on or outside the funnel *in
    use*, ``trk_use_lo/hi``, beside ``violations.tracking`` against the configured one); None for
    a run without the supervisor (no ``mode`` column, or all NaN).
    """
    mode = np.asarray(trace.get("mode", np.zeros(0)), dtype=float).reshape(-1)
    ok = np.isfinite(mode)
    if not mode.size or not ok.any():
        return None
    try:
        from ftc_controller.supervisor import MODES, REASONS
    except ImportError:                                   # a reader without the controller package
        MODES, REASONS = {}, {}
    m = mode[ok].astype(np.int64)
    reason = np.nan_to_num(np.asarray(trace.get("reason", np.zeros(mode.size)), dtype=float).reshape(-1)[ok])
    t = np.asarray(trace["t"], dtype=float).reshape(-1)[ok]
    entering = (m == 2) & np.concatenate(([True], m[:-1] != 2))
    codes, counts = np.unique(reason[reason > 0].astype(np.int64), return_counts=True)
    out = {"modes": {MODES.get(int(k), str(int(k))): int(np.sum(m == k)) for k in np.unique(m)},
           "recoveries": int(np.sum(entering)),
           "first_recovery_at": float(t[entering][0]) if entering.any() else None,
           "transitions": {REASONS.get(int(c), str(int(c))): int(n) for c, n in zip(codes, counts)},
           "tracking_in_use": None}
    if all(k in trace for k in ("e1", "trk_use_lo", "trk_use_hi")):
        e1 = np.asarray(trace["e1"], dtype=float)[ok]
        with np.errstate(invalid="ignore"):
            bad = (e1 <= np.asarray(trace["trk_use_lo"])[ok]) | (e1 >= np.asarray(trace["trk_use_hi"])[ok])
        out["tracking_in_use"] = int(np.sum(np.any(bad, axis=-1) & (m == 1)))
    return out


# --- the loop ----------------------------------------------------------------------------------

def _percentiles_us(x_ns: np.ndarray) -> dict:
    if x_ns.size == 0:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    us = x_ns.astype(float) * 1e-3
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)),
            "max": float(np.max(us)), "n": int(us.size)}


def _last_stats(records: list[dict]) -> dict | None:
    if not records:
        return None
    finals = [r for r in records if r.get("final")]
    return dict((finals or records)[-1])   # a copy: the report's, the record stays as read


def loop_statistics(run: RunRecord) -> dict:
    """Rate, gaps, latency, unanswered and dropped messages of the control loop."""
    js, cmd, diag = run.joint_states, run.commands, run.diagnostics
    sim = _last_stats(run.sim_stats)
    ctl = _last_stats(run.controller_stats)
    out: dict = {"joint_states": 0, "commands": 0 if cmd is None else cmd.count,
                 "sim_stats": sim, "controller_stats": ctl}
    if js is None or js.count == 0:
        out.update(rate_hz=0.0, sim_rate_hz=0.0, realtime_factor=None, latency_us=_percentiles_us(np.zeros(0)),
                   unanswered=0, late_answers=0, dropped=0, late_steps=0, missing_steps=0,
                   max_receive_gap_ms=None, receive_gaps_over_5ms=0)
        return out
    log = js.log_time
    stamp = js.stamp
    n = js.count
    out["joint_states"] = n
    wall = (int(log[-1]) - int(log[0])) * 1e-9
    span = float(stamp[-1] - stamp[0]) if n > 1 else 0.0
    dstamp = np.diff(stamp)
    dt = float(np.median(dstamp[dstamp > 0])) if np.any(dstamp > 0) else 0.0
    out["rate_hz"] = (n - 1) / wall if wall > 0 else 0.0
    out["sim_rate_hz"] = 1.0 / dt if dt > 0 else 0.0
    out["sim_time"] = span
    out["wall_time"] = wall
    out["realtime_factor"] = span / wall if wall > 0 else None
    if dt > 0:
        fwd = dstamp[dstamp > 0]
        out["missing_steps"] = int(np.sum(np.maximum(np.rint(fwd / dt) - 1, 0)))
    else:
        out["missing_steps"] = 0
    # states before the first one recorded (a recorder that matched the simulator late)
    out["recorded_from"] = float(stamp[0])
    out["unrecorded_start_steps"] = int(round(stamp[0] / dt)) if dt > 0 else 0
    dlog = np.diff(log) * 1e-6
    out["max_receive_gap_ms"] = float(np.max(dlog)) if dlog.size else None
    out["receive_gaps_over_5ms"] = int(np.sum(dlog > 5.0))

    c = cmd.log_time if cmd is not None else np.zeros(0, dtype=np.int64)
    js_index = _answered_states(js, diag, c)
    answered = js_index >= 0
    paired = np.flatnonzero(answered)
    latency = c[js_index[paired]] - log[paired] if paired.size else np.zeros(0, dtype=np.int64)
    out["latency_us"] = _percentiles_us(latency)
    out["latency_pairing"] = _PAIRING[0]
    unanswered = ~answered
    unanswered[-1] = False  # the last state may be cut off by the stop
    out["unanswered"] = int(np.sum(unanswered))
    # answered, but only after the next state had arrived
    nxt = np.append(log[1:], np.iinfo(np.int64).max)
    out["late_answers"] = int(np.sum(c[js_index[paired]] >= nxt[paired])) if paired.size else 0
    refused = int(sim.get("dropped", 0)) if sim else 0
    # states that got no command: those received up to the last command, less the commands
    before_last = int(np.searchsorted(log, c[-1], side="right")) if c.size else 0
    out["dropped"] = max(0, before_last - int(c.size)) + refused
    out["commands_refused_by_sim"] = refused
    if sim and "late_steps" in sim:
        out["late_steps"] = int(sim["late_steps"])
        out["late_steps_source"] = "/arm_sim/stats"
    else:
        out["late_steps"] = int(np.sum(dlog > 1.5 * dt * 1e3)) if dt > 0 else 0
        out["late_steps_source"] = "JointState receive intervals > 1.5 dt"
    if sim and "steps" in sim:
        out["not_recorded"] = max(0, int(sim["steps"]) + 1 - n)
    if diag is not None and diag.count:
        trace = run.trace
        if "compute_us" in trace:
            cu = trace["compute_us"][np.isfinite(trace["compute_us"])]
            if cu.size:
                out["compute_us"] = {"p50": float(np.percentile(cu, 50)),
                                     "p99": float(np.percentile(cu, 99)), "max": float(np.max(cu))}
        out["resets"] = diag.resets
        # how far behind the newest state the controller answers: states newer than the one a
        # diagnostics message is about, already received when that message was
        t_diag = diag.t
        newest = np.searchsorted(log, diag.log_time, side="right") - 1
        ok = newest >= 0
        if dt > 0 and np.any(ok):
            lag = np.rint((stamp[newest[ok]] - t_diag[ok]) / dt)
            lag = lag[np.isfinite(lag) & (lag >= 0)]
            if lag.size:
                out["controller_lag_steps"] = {"p50": float(np.percentile(lag, 50)),
                                               "p99": float(np.percentile(lag, 99))}
    return out


_PAIRING = ["diagnostics"]


def _align(c: np.ndarray, ld: np.ndarray) -> np.ndarray:
    """For each command, the index of its diagnostics (or -1).

    The controller publishes one command and one stepped diagnostics per state,
    in the same order, so with as many of each they pair by index. With some
    lost (a recorder that fell behind) the two sequences are aligned greedily
    in receive order, a pair being at most half a step period apart.
    """
    out = np.full(c.size, -1, dtype=np.int64)
    if c.size == ld.size:
        out[:] = np.arange(c.size)
        return out
    period = float(np.median(np.diff(c))) if c.size > 1 else 1e6
    tol = max(0.5 * period, 1.0)
    i = j = 0
    cl, dl = c.tolist(), ld.tolist()
    while i < len(cl) and j < len(dl):
        dt = dl[j] - cl[i]
        if abs(dt) <= tol:
            out[i] = j
            i += 1
            j += 1
        elif dt > 0:
            i += 1
        else:
            j += 1
    return out


def _answered_states(js: JointStates, diag: Diagnostics | None, c: np.ndarray) -> np.ndarray:
    """For each JointState, the index of the command that answers it, or -1.

    Command ``i`` answers the state whose stamp is the ``t`` of its stepped
    (``engaged``) diagnostics (:func:`_align`); of the states with that stamp
    (runs may restart at t = 0) the one received closest to the command.
    Without diagnostics a state is paired with the first command received
    after it and before the next state. (Receive order across topics is not
    publication order: the recorder takes each topic's messages in turn.)
    """
    log = js.log_time
    n = js.count
    out = np.full(n, -1, dtype=np.int64)
    t = diag.t if diag is not None and diag.count else None
    if t is not None and c.size:
        ld = diag.log_time
        flags = diag.flags
        if flags is not None:
            engaged = (np.nan_to_num(flags).astype(np.int64) & FLAGS["engaged"]) != 0
            t, ld = t[engaged], ld[engaged]
        _PAIRING[0] = "diagnostics"
        j = _align(c, ld)
        by_stamp: dict[int, list[int]] = {}
        for i, key in enumerate(np.rint(js.stamp * 1e9).astype(np.int64).tolist()):
            by_stamp.setdefault(key, []).append(i)
        stamps = np.rint(t * 1e9).astype(np.int64)
        for ci in np.flatnonzero(j >= 0).tolist():
            cand = by_stamp.get(int(stamps[j[ci]]))
            if not cand:
                continue
            k = cand[0] if len(cand) == 1 else min(cand, key=lambda x: abs(int(log[x]) - int(c[ci])))
            if out[k] < 0:
                out[k] = ci
        return out
    _PAIRING[0] = "receive order"
    idx = np.searchsorted(c, log, side="right")
    nxt = np.append(log[1:], np.iinfo(np.int64).max)
    ok = idx < c.size
    first = np.where(ok, c[np.minimum(idx, max(c.size - 1, 0))], 0) if c.size else np.zeros(n, dtype=np.int64)
    ok &= first < nxt
    out[ok] = idx[ok]
    return out


def _sim_time_of(js: JointStates | None, log_times: np.ndarray) -> np.ndarray:
    if js is None or js.count < 2:
        return np.full(log_times.shape, np.nan)
    t = np.interp(log_times.astype(float), js.log_time.astype(float), js.stamp,
                  left=np.nan, right=np.nan)
    return t


def parameter_events(run: RunRecord) -> list[dict]:
    """Parameter events with the sim time (interpolated from JointStates) of their receipt.

    New dicts (``t_sim`` added): the record's events are left as read.
    """
    changes = run.parameter_events
    if not changes:
        return []
    t = _sim_time_of(run.joint_states, np.array([c["log_time"] for c in changes], dtype=np.int64))
    return [{**c, "t_sim": None if not np.isfinite(ts) else float(ts)} for c, ts in zip(changes, t)]


def _controller_setting(params: list[dict], name: str, stats: dict | None = None):
    """The controller's last value of ``name``: parameter events, else its stats."""
    value = None
    for p in params:
        if p["node"].lstrip("/") == names.NODE_CONTROLLER and p["name"] == name and p["kind"] != "deleted":
            value = p["value"]
    if value is None and stats:
        value = stats.get(name)
    return value


# --- the report --------------------------------------------------------------------------------

def analyze(run, *, rebuild_metadata: bool = True, tau_rated=None) -> dict:
    """The report of one run (see the module doc).

    ``run``: a :class:`~ftc_tools.run_record.RunRecord`, or the path of a bag,
    read once with ``read_run(path, rebuild_metadata=...)`` (``rebuild_metadata``:
    write ``metadata.yaml`` when the bag has none, the counts of what the file
    holds). The report keeps the record as ``_run``. ``tau_rated``: CE's rated torque
    per joint; default :func:`rated_torques_of` the simulator's records in the bag.
    """
    from arm_scenario.metrics import summarize

    if not isinstance(run, RunRecord):
        run = read_run(run, rebuild_metadata=rebuild_metadata)
    trace = run.trace
    report: dict = {
        "bag": run.bag,
        "truncated": run.truncated,
        "damage": list(run.damage),
        "metadata": run.metadata_source,
        "topics": dict(run.topics),
        "trace_steps": int(trace["t"].size) if trace else 0,
    }
    if trace and trace["t"].size:
        if tau_rated is None:
            tau_rated, report["tau_rated_source"] = rated_torques_of(run.sim_stats, trace["q"].shape[-1])
        else:
            report["tau_rated_source"] = "given"
        report["tau_rated"] = [float(x) for x in tau_rated]
        report["metrics"] = summarize(trace, tau_rated=tau_rated)
    else:
        report["metrics"] = None
    report["violations"] = violation_intervals(trace) if trace else {}
    report["supervisor"] = supervision(trace) if trace else None
    report["loop"] = loop_statistics(run)
    params = parameter_events(run)
    report["parameters"] = params
    report["retunes"] = [p for p in params if p["kind"] == "changed"]
    ctl = report["loop"].get("controller_stats")
    report["law"] = _controller_setting(params, "law", ctl)
    report["preset"] = _controller_setting(params, "preset", ctl)
    sim = report["loop"].get("sim_stats") or {}
    report["clock"] = sim.get("clock")
    report["_trace"] = trace
    report["_run"] = run
    return report


def summary(report: dict) -> dict:
    """The flat JSON object of the system summary (system.md "JSON metrics")."""
    m = report.get("metrics") or {
        "IAE": None, "ISE": None, "CE": None,
        "violations": {"position": 0, "velocity": 0, "tracking": 0},
        "max_abs_tau": [], "steps": 0, "completed": False}
    loop = report["loop"]
    lat = loop.get("latency_us") or {}
    out = dict(m)
    out.update({
        "bag": report["bag"],
        "rate_hz": loop.get("rate_hz"),
        "late_steps": loop.get("late_steps"),
        "latency_us": {"p50": lat.get("p50"), "p99": lat.get("p99")},
        "dropped": loop.get("dropped"),
        "sim_rate_hz": loop.get("sim_rate_hz"),
        "sim_answer_latency_us": (loop.get("sim_stats") or {}).get("answer_latency_us"),
        "realtime_factor": loop.get("realtime_factor"),
        "unanswered": loop.get("unanswered"),
        "missing_steps": loop.get("missing_steps"),
        "diagnostics_missed": loop.get("diagnostics_missed"),
        "tau_rated": report.get("tau_rated"),
        "law": report.get("law"),
        "preset": report.get("preset"),
        "clock": report.get("clock"),
        "truncated": report.get("truncated"),
        "topics": report.get("topics"),
        "violation_intervals": {k: v["intervals"][:20] for k, v in report.get("violations", {}).items()},
        "supervisor": report.get("supervisor"),
        "retunes": [{k: p[k] for k in ("t_sim", "node", "name", "value")}
                    for p in report.get("retunes", [])[:100]],
    })
    if "figures" in report:
        out["figures"] = report["figures"]
    return out


def _fmt(x, spec=".4g"):
    return "n/a" if x is None else format(x, spec)


def format_summary(report: dict) -> str:
    """The human-readable summary of a report (printed by both CLIs)."""
    s = summary(report)
    loop = report["loop"]
    lines = [f"bag: {report['bag']}" + ("  (cut short: read up to its last complete chunk)"
                                         if report["truncated"] else "")]
    who = ", ".join(x for x in (s.get("law"), f"preset {s['preset']}" if s.get("preset") else None,
                                f"{s['clock']} clock" if s.get("clock") else None) if x)
    if who:
        lines.append(f"controller: {who}")
    m = report.get("metrics")
    if m is None:
        lines.append("metrics: no controller diagnostics in the bag")
    else:
        v = m["violations"]
        lines.append(f"steps {m['steps']} ({m['duration']:.3f} s sim), completed {m['completed']}")
        lines.append(f"IAE {m['IAE']:.6g}   ISE {m['ISE']:.6g}   CE {m['CE']:.6g}   "
                     f"max|tau| {[round(x, 3) for x in m['max_abs_tau']]}")
        if report.get("tau_rated_source") == "default" and len(m["max_abs_tau"]) != 2:
            lines.append(f"warning: the simulator's stats name no rated torques: CE with "
                         f"{report['tau_rated']} N m")
        lines.append(f"violations (steps on/outside the bound): position {v['position']}, "
                     f"velocity {v['velocity']}, tracking {v['tracking']}")
        for name, entry in report["violations"].items():
            if entry["intervals"]:
                iv = entry["intervals"]
                shown = ", ".join(f"{i['start']:.3f}-{i['end']:.3f} s" for i in iv[:5])
                more = f" (+{len(iv) - 5} more)" if len(iv) > 5 else ""
                lines.append(f"  {name}: {shown}{more}")
    sup = report.get("supervisor")
    if sup:
        lines.append(f"supervisor: modes {sup['modes']}, recoveries {sup['recoveries']}"
                     + (f" (first at {sup['first_recovery_at']:.3f} s)" if sup["first_recovery_at"] is not None else "")
                     + f", transitions {sup['transitions']}, tracking outside the funnel in use "
                     f"{sup['tracking_in_use']}")
    if loop.get("diagnostics_missed"):
        lines.append(f"warning: {loop['diagnostics_missed']} of the controller's diagnostics did not "
                     "reach the launcher (no bag): the metrics miss those steps")
    if loop.get("unrecorded_start_steps"):
        lines.append(f"warning: the bag starts at t = {loop['recorded_from']:.3f} s: the first "
                     f"{loop['unrecorded_start_steps']} states were not recorded")
    diag_t0 = (report.get("_trace") or {}).get("t")
    if diag_t0 is not None and diag_t0.size and loop.get("joint_states") and \
            diag_t0[0] - loop.get("recorded_from", 0.0) > 0.0105:
        lines.append(f"warning: the controller's diagnostics start at t = {diag_t0[0]:.3f} s")
    lat = loop.get("latency_us") or {}
    lines.append(f"loop: {loop.get('joint_states', 0)} JointStates, achieved {_fmt(loop.get('rate_hz'), '.1f')} Hz "
                 f"(sim {_fmt(loop.get('sim_rate_hz'), '.1f')} Hz, realtime factor "
                 f"{_fmt(loop.get('realtime_factor'), '.3f')}), late steps {loop.get('late_steps')}, "
                 f"missing steps {loop.get('missing_steps')}")
    lines.append(f"latency JointState->command ({loop.get('latency_source', 'receive times')}): p50 {_fmt(lat.get('p50'), '.0f')} us, "
                 f"p99 {_fmt(lat.get('p99'), '.0f')} us, max {_fmt(lat.get('max'), '.0f')} us; "
                 f"unanswered {loop.get('unanswered')}, dropped {loop.get('dropped')}")
    sim_lat = (loop.get("sim_stats") or {}).get("answer_latency_us")
    if sim_lat and report.get("bag"):
        lines.append(f"  the simulator's own answer latency (state published -> next command taken): "
                     f"p50 {_fmt(sim_lat.get('p50'), '.0f')} us, p99 {_fmt(sim_lat.get('p99'), '.0f')} us")
    if "compute_us" in loop:
        cu = loop["compute_us"]
        lag = loop.get("controller_lag_steps") or {}
        lines.append(f"controller step: p50 {cu['p50']:.0f} us, p99 {cu['p99']:.0f} us; answers "
                     f"{_fmt(lag.get('p50'), '.0f')} (p99 {_fmt(lag.get('p99'), '.0f')}) states behind "
                     "the newest one received")
    if report.get("retunes"):
        lines.append("retunes: " + "; ".join(
            f"{p['name']} = {p['value']} "
            + (f"at t = {p['t_sim']:.3f} s" if p["t_sim"] is not None else "before the run")
            + f" ({p['node']})"
            for p in report["retunes"][:10])
            + (f" (+{len(report['retunes']) - 10} more)" if len(report["retunes"]) > 10 else ""))
    if report.get("figures"):
        lines.append(f"figures: {Path(report['figures'][0]).parent}/fig3.png .. fig8.png")
    return "\n".join(lines)


def compare_table(a: dict, b: dict, labels=("A", "B")) -> str:
    """A markdown table of the metrics and loop numbers of two reports, side by side."""
    sa, sb = summary(a), summary(b)

    def row(name, fa, fb):
        return f"| {name} | {fa} | {fb} |"

    lines = [f"| | {labels[0]} | {labels[1]} |", "|---|---|---|",
             row("bag", sa["bag"], sb["bag"]),
             row("law / preset", f"{sa.get('law')} / {sa.get('preset')}", f"{sb.get('law')} / {sb.get('preset')}")]
    for key in ("IAE", "ISE", "CE", "steps", "completed", "rate_hz", "late_steps", "dropped", "unanswered"):
        lines.append(row(key, _fmt(sa.get(key)) if not isinstance(sa.get(key), bool) else sa.get(key),
                         _fmt(sb.get(key)) if not isinstance(sb.get(key), bool) else sb.get(key)))
    for bound in ("position", "velocity", "tracking"):
        lines.append(row(f"violations {bound}", (sa.get("violations") or {}).get(bound),
                         (sb.get("violations") or {}).get(bound)))
    for p in ("p50", "p99"):
        lines.append(row(f"latency {p} [us]", _fmt(sa["latency_us"][p], ".0f"), _fmt(sb["latency_us"][p], ".0f")))
    lines.append(row("max abs tau", sa.get("max_abs_tau"), sb.get("max_abs_tau")))
    return "\n".join(lines)


def figures(reports: dict, out_dir, *, title: str = "") -> list[Path]:
    """Figures 3-8 (``ftc_tools.figures.paper_figures``) of one or more reports, overlaid."""
    from .figures import paper_figures

    traces = {label: r["_trace"] for label, r in reports.items() if r.get("_trace")}
    if not traces:
        raise AnalysisError("no controller diagnostics in the bag(s): nothing to draw")
    return paper_figures(traces, out_dir, title=title)


def _bag_name(bag) -> str:
    p = Path(bag)
    return p.parent.name if p.name == "bag" and p.parent.name else p.name


def label_of(report: dict) -> str:
    """A short legend label: the law (upper case) and the bag's name."""
    law = (report.get("law") or "run").upper()
    if report.get("bag") is None:  # start_system --no-record: the diagnostics it received
        return f"{law} live"
    return f"{law} {_bag_name(report['bag'])}"


def figures_dir_for(bag) -> Path:
    """Where a bag's figures go by default: next to it (``runs/<stamp>/figures`` for a run)."""
    p = Path(bag).resolve()
    if p.is_file():
        p = p.parent
    return p.parent / ("figures" if p.name == "bag" else f"{p.name}_figures")
