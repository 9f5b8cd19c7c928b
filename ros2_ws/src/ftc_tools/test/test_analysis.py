"""Analysis from a bag alone: the same metrics as the trace that went in, loop numbers, the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_msgs_py import names, qos
from ftc_msgs_py.convert import fill_command, fill_joint_state, make_command, make_joint_state
from ftc_msgs_py.layouts import DIAGNOSTICS
from ftc_tools import analysis
from ftc_tools.bag_writer import BagWriter

ROOT = Path(__file__).resolve().parents[4]
T0 = 1_750_000_000_000_000_000


def _write_run(path, trace, *, latency_ns, skip=(), late=(), retune_at=None, sim_stats=None,
               lose_diag=(), diag_first=()):
    """A bag of one run: JointState k at T0 + k ms, its command ``latency_ns[k]`` later.

    ``skip``: steps whose command never comes; ``late``: steps answered only after the
    next JointState. The diagnostics carry ``trace`` row by row, 1 us after the command
    (``diag_first``: 100 us before it; ``lose_diag``: not in the bag).
    """
    from rclpy.serialization import serialize_message
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from std_msgs.msg import Float64MultiArray, String

    w = BagWriter(path)
    for topic in names.RECORDED_TOPICS:
        w.add_topic(topic, names.TOPIC_TYPES[topic], qos.bag_qos_dicts(topic))
    js, cmd = make_joint_state(names.JOINTS), make_command(2)
    layout = DIAGNOSTICS.to_msg_layout()
    fields = [b for b, _ in DIAGNOSTICS.blocks]
    T = trace["t"].size
    events = []

    def event(kind, name, value, log):
        e = ParameterEvent(node="/" + names.NODE_CONTROLLER)
        p = Parameter(name=name, value=ParameterValue(type=4 if isinstance(value, str) else 3))
        if isinstance(value, str):
            p.value.string_value = value
        else:
            p.value.double_value = value
        getattr(e, f"{kind}_parameters").append(p)
        events.append((log, serialize_message(e)))

    event("new", "law", "npftcsc", T0 - 5_000_000)
    event("new", "preset", "paper", T0 - 5_000_000)
    if retune_at is not None:
        event("changed", "k2", 7.0, T0 + int(retune_at * 1e9))
    msgs = list(events)
    for k in range(T):
        log = T0 + k * 1_000_000
        q, dq = trace["q"][k], trace["dq"][k]
        fill_joint_state(js, float(trace["t"][k]), np.nan_to_num(q), np.nan_to_num(dq), [0.0, 0.0])
        msgs.append((log, names.TOPIC_JOINT_STATES, serialize_message(js)))
        if k in skip:
            continue
        t_cmd = log + (1_500_000 if k in late else int(latency_ns[k]))
        fill_command(cmd, np.nan_to_num(trace["tau"][k]))
        msgs.append((t_cmd, names.TOPIC_COMMANDS, serialize_message(cmd)))
        row = {f: trace[f][k] for f in fields if f in trace}
        diag = Float64MultiArray(layout=layout, data=DIAGNOSTICS.pack(row).tolist())
        if k not in lose_diag:
            t_diag = t_cmd - 100_000 if k in diag_first else t_cmd + 1000
            msgs.append((t_diag, names.TOPIC_DIAGNOSTICS, serialize_message(diag)))
    if sim_stats is not None:
        msgs.append((T0 + T * 1_000_000, names.TOPIC_SIM_STATS, serialize_message(String(data=json.dumps(sim_stats)))))
    msgs = [(m[0], names.TOPIC_PARAMETER_EVENTS, m[1]) if len(m) == 2 else m for m in msgs]
    for log, topic, data in sorted(msgs, key=lambda m: m[0]):
        w.write(topic, data, log)
    w.close()


def _smooth_trace(T, violate=()):
    import importlib.util

    spec = importlib.util.spec_from_file_location("_burst", Path(__file__).with_name("_burst_publisher.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = [mod.diagnostics_values(k * 1e-3) for k in range(T)]
    trace = {key: np.array([r[key] for r in rows], dtype=float) for key in rows[0]}
    for a, b in violate:  # push joint 2 onto the upper position bound
        trace["q"][a:b, 1] = trace["pos_hi"][a:b, 1] + 0.01
    trace["floored"] = np.zeros(T, dtype=bool)
    return trace


def test_bag_metrics_equal_the_metrics_of_the_trace_that_was_recorded(tmp_path):
    from arm_scenario.metrics import summarize
    from ftc_controller.core.offline import simulate
    from arm_scenario.scenario import default_scenario_path, load_scenario

    # the paper preset at 1 kHz ends non-finite within 0.2 s: NaN/inf cross the bag as they are
    sim = simulate(load_scenario(default_scenario_path()), duration=0.3)
    tr = sim.trace
    T = tr["t"].size
    _write_run(tmp_path / "offline", tr, latency_ns=np.full(T, 250_000))
    report = analysis.analyze(tmp_path / "offline")
    for key in ("IAE", "ISE", "CE", "violations", "steps", "completed", "first_violation", "floored_steps"):
        assert report["metrics"][key] == summarize(tr)[key], key
    assert report["metrics"]["completed"] is False
    assert report["law"] == "npftcsc" and report["preset"] == "paper"

    smooth = _smooth_trace(2000, violate=[(500, 520), (1500, 1503)])
    _write_run(tmp_path / "smooth", smooth, latency_ns=np.full(2000, 250_000))
    report = analysis.analyze(tmp_path / "smooth")
    expect = summarize(smooth)
    for key in ("IAE", "ISE", "CE"):
        assert report["metrics"][key] == pytest.approx(expect[key], rel=1e-12), key
    assert report["metrics"]["violations"] == {"position": 23, "velocity": 0, "tracking": 0}
    iv = report["violations"]["position"]["intervals"]
    assert [(i["start"], i["end"], i["steps"], i["joints"], i["sides"]) for i in iv] == [
        (0.5, 0.519, 20, [2], ["hi"]), (1.5, 1.502, 3, [2], ["hi"])]


def test_loop_statistics_count_latency_unanswered_and_dropped_from_receive_times(tmp_path):
    T = 1000
    rng = np.random.default_rng(3)
    lat = rng.integers(100_000, 600_000, size=T)
    skip, late = {100, 200, 300}, {400, 401}
    _write_run(tmp_path / "b", _smooth_trace(T), latency_ns=lat, skip=skip, late=late, retune_at=0.5,
               sim_stats={"steps": T - 1, "late_steps": 4, "dropped": 2, "final": True, "clock": "realtime"})
    r = analysis.analyze(tmp_path / "b")
    loop = r["loop"]
    # late answers pair with their own state (through the diagnostics' t), 1.5 ms after it
    expect = np.array([1500.0 if k in late else lat[k] * 1e-3 for k in range(T) if k not in skip])
    assert loop["latency_us"]["p50"] == pytest.approx(np.percentile(expect, 50))
    assert loop["latency_us"]["p99"] == pytest.approx(np.percentile(expect, 99))
    assert loop["latency_us"]["n"] == T - 3 and loop["latency_pairing"] == "diagnostics"
    assert loop["unanswered"] == 3
    assert loop["late_answers"] == 2        # answered after the next state arrived
    assert loop["dropped"] == 3 + 2         # commands missing + commands the sim refused
    assert loop["late_steps"] == 4 and loop["not_recorded"] == 0
    assert loop["controller_lag_steps"]["p50"] == 0  # answers come before the next state
    assert loop["rate_hz"] == pytest.approx(1000.0, rel=1e-9)
    assert loop["sim_rate_hz"] == pytest.approx(1000.0, rel=1e-6) and loop["missing_steps"] == 0
    assert r["clock"] == "realtime"
    [retune] = r["retunes"]
    assert (retune["name"], retune["value"], retune["node"]) == ("k2", 7.0, "/ftc_controller")
    assert retune["t_sim"] == pytest.approx(0.5, abs=1e-9)
    s = analysis.summary(r)
    for key in ("IAE", "ISE", "CE", "violations", "max_abs_tau", "steps", "completed", "bag", "rate_hz",
                "late_steps", "latency_us", "dropped"):
        assert key in s, key
    assert set(s["latency_us"]) == {"p50", "p99"}


def test_commands_pair_with_their_states_when_diagnostics_are_lost_or_taken_first(tmp_path):
    T = 600
    lat = np.full(T, 400_000)
    lat[::7] = 900_000
    _write_run(tmp_path / "b", _smooth_trace(T), latency_ns=lat, lose_diag={50, 51, 52, 300},
               diag_first=set(range(100, 200, 3)))
    loop = analysis.analyze(tmp_path / "b")["loop"]
    # 4 steps lose their pairing (their diagnostics are gone), none is mispaired
    keep = np.array([k not in {50, 51, 52, 300} for k in range(T)])
    assert loop["latency_us"]["n"] == T - 4 and loop["unanswered"] == 4
    assert loop["dropped"] == 0  # every state got its command
    assert loop["latency_us"]["max"] == pytest.approx(900.0)
    assert loop["latency_us"]["p50"] == pytest.approx(np.percentile(lat[keep] * 1e-3, 50))


def test_controller_lag_counts_the_states_newer_than_the_one_answered(tmp_path):
    # every answer 3.5 ms after its state: 3 newer states are in when it comes
    _write_run(tmp_path / "b", _smooth_trace(400), latency_ns=np.full(400, 3_500_000))
    loop = analysis.analyze(tmp_path / "b")["loop"]
    assert loop["controller_lag_steps"] == {"p50": 3.0, "p99": 3.0}
    assert loop["latency_us"]["p50"] == pytest.approx(3500.0)


def test_analyze_bag_cli_writes_json_figures_and_a_comparison(tmp_path):
    _write_run(tmp_path / "a" / "bag", _smooth_trace(1500), latency_ns=np.full(1500, 300_000))
    _write_run(tmp_path / "b" / "bag", _smooth_trace(1500, violate=[(100, 110)]),
               latency_ns=np.full(1500, 200_000))
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "a" / "bag"),
                          "--json", str(tmp_path / "a.json"), "--compare", str(tmp_path / "b" / "bag")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "| violations position | 0 | 10 |" in out.stdout
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["a"]["latency_us"]["p50"] == pytest.approx(300.0)
    assert doc["b"]["violations"]["position"] == 10
    figs = sorted(p.name for p in (tmp_path / "a" / "compare_bag").glob("*.png"))
    assert figs == [f"fig{i}.png" for i in range(3, 9)]
    # one bag: figures next to it by default
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "b" / "bag")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "position: 0.100-0.109 s" in out.stdout
    assert len(list((tmp_path / "b" / "figures").glob("fig*.png"))) == 6


def test_analyze_bag_cli_says_what_is_wrong_with_a_bad_bag(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "none")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "no bag at" in out.stderr
    w = BagWriter(tmp_path / "nodiag")
    w.add_topic(names.TOPIC_CLOCK, names.TOPIC_TYPES[names.TOPIC_CLOCK])
    w.close()
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "nodiag")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "no controller diagnostics" in out.stderr


def _same(a, b) -> bool:
    """Equal as JSON (NaN equal to NaN)."""
    return json.dumps(a, sort_keys=True, default=float) == json.dumps(b, sort_keys=True, default=float)


def test_analysis_reads_the_bag_once_and_then_needs_nothing_but_the_run_record(tmp_path, monkeypatch):
    import shutil

    from _reads import count_passes
    from ftc_tools.run_record import RunRecord, read_run

    T = 800
    path = tmp_path / "run" / "bag"
    _write_run(path, _smooth_trace(T, violate=[(200, 210)]), latency_ns=np.full(T, 300_000),
               skip={50}, retune_at=0.4,
               sim_stats={"steps": T - 1, "late_steps": 1, "dropped": 0, "final": True, "clock": "lockstep"})
    passes = count_passes(monkeypatch)
    report = analysis.analyze(path)
    assert len(passes) == 1
    assert isinstance(report["_run"], RunRecord)
    # a bag without metadata.yaml: rebuilt from the same pass
    (path / "metadata.yaml").unlink()
    rebuilt = analysis.analyze(path)
    assert len(passes) == 2 and rebuilt["metadata"] == "rebuilt" and (path / "metadata.yaml").is_file()
    assert _same(analysis.summary(rebuilt), analysis.summary(report))

    record = read_run(path)
    assert len(passes) == 3
    shutil.rmtree(path)   # from here on there is no bag: everything comes from the record
    again = analysis.analyze(record)
    assert _same(analysis.summary(again), analysis.summary(report))
    assert _same(again["loop"], report["loop"]) and _same(again["parameters"], report["parameters"])
    assert analysis.format_summary(again) == analysis.format_summary(report)
    assert again["metrics"]["violations"]["position"] == 10 and again["retunes"][0]["name"] == "k2"
    # analysing a record leaves it as it was (the parameter events gain t_sim in the report only)
    assert all("t_sim" not in e for e in record.parameter_events)
    figs = analysis.figures({analysis.label_of(again): again}, tmp_path / "figs")
    assert sorted(p.name for p in figs) == [f"fig{i}.png" for i in range(3, 9)]
    assert len(passes) == 3


def test_analyze_bag_cli_reads_each_bag_once_and_offers_the_replay(tmp_path, monkeypatch):
    from _reads import count_passes
    from ftc_tools import analyze_bag

    for name in ("a", "b"):
        _write_run(tmp_path / name / "bag", _smooth_trace(300), latency_ns=np.full(300, 200_000))
    passes = count_passes(monkeypatch)
    code = analyze_bag.main([str(tmp_path / "a" / "bag"), "--compare", str(tmp_path / "b" / "bag"),
                             "--no-figures", "--json", str(tmp_path / "ab.json")])
    assert code == 0
    assert sorted(p.parent.parent.name for p in passes) == ["a", "b"]
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--replay-controller" in out.stdout and "--set NAME=VALUE" in out.stdout


def test_violation_intervals_count_the_steps_the_metrics_count():
    """One criterion: a step that is not completed (non-finite torque, e.g. a state the
    controller did not answer) is no violation in the intervals either, and a NaN margin
    on one joint makes a step no violation in both."""
    from arm_scenario.metrics import summarize

    T = 50
    t = np.arange(T) * 1e-3
    q = np.zeros((T, 2))
    tr = {"t": t, "q": q, "dq": np.zeros((T, 2)), "yd": np.zeros((T, 2)), "e1": np.zeros((T, 2)),
          "tau": np.ones((T, 2)), "pos_lo": -np.ones((T, 2)), "pos_hi": np.ones((T, 2)),
          "vel_lo": -np.ones((T, 2)), "vel_hi": np.ones((T, 2)),
          "trk_lo": -np.ones((T, 2)), "trk_hi": np.ones((T, 2))}
    q[0] = [3.0, -3.0]          # outside, but not a completed step:
    tr["tau"][0] = np.nan
    q[10:13, 1] = 2.0           # three completed steps outside (joint 2, upper)
    q[20, 0] = 5.0              # outside on joint 1, while joint 2's margin is NaN
    tr["pos_hi"][20, 1] = np.nan
    metrics = summarize(tr)
    iv = analysis.violation_intervals(tr)
    for name in ("position", "velocity", "tracking"):
        assert iv[name]["steps"] == metrics["violations"][name] == \
            sum(i["steps"] for i in iv[name]["intervals"])
    assert metrics["violations"]["position"] == 3
    assert iv["position"]["intervals"] == [{"start": t[10], "end": t[12], "steps": 3, "joints": [2],
                                            "sides": ["hi"]}]


def test_ce_takes_the_rated_torques_the_simulators_stats_name(tmp_path):
    """The bag says how to normalise CE (``tau_rated`` of /arm_sim/stats); a bag without it
    gets the paper's two rated torques for two joints, and 1 N m each for any other count."""
    from arm_scenario.metrics import TAU_RATED, summarize
    from ftc_tools.run_record import rated_torques_of

    smooth = _smooth_trace(300)
    _write_run(tmp_path / "rated", smooth, latency_ns=np.full(300, 250_000),
               sim_stats={"steps": 299, "final": True, "tau_rated": [300.0, 40.0]})
    report = analysis.analyze(tmp_path / "rated")
    assert report["tau_rated"] == [300.0, 40.0] and report["tau_rated_source"] == "simulator"
    assert report["metrics"]["CE"] == summarize(smooth, tau_rated=(300.0, 40.0))["CE"]
    assert report["metrics"]["CE"] != summarize(smooth)["CE"]
    assert analysis.summary(report)["tau_rated"] == [300.0, 40.0]
    _write_run(tmp_path / "unrated", smooth, latency_ns=np.full(300, 250_000),
               sim_stats={"steps": 299, "final": True})
    report = analysis.analyze(tmp_path / "unrated")
    assert report["tau_rated"] == list(TAU_RATED) and report["tau_rated_source"] == "default"
    assert report["metrics"]["CE"] == summarize(smooth)["CE"]
    # the simulator's values for another joint count, or bad ones, are not taken
    assert rated_torques_of({"tau_rated": [300.0] * 7}, 7) == ((300.0,) * 7, "simulator")
    assert rated_torques_of([{"tau_rated": [300.0] * 7}], 2) == (TAU_RATED, "default")
    assert rated_torques_of({"tau_rated": [300.0, -1.0]}, 2) == (TAU_RATED, "default")
    assert rated_torques_of({}, 7) == ((1.0,) * 7, "default")
