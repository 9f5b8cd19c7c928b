"""The measurements of ``scripts/bench.py``, each with the baseline it is read against.

=========================  ==========================================  =========================
figure                     how                                         baseline beside it
=========================  ==========================================  =========================
controller step            ``studies.bench.controller_step``           ``core.law.step``,
                           (the node's callback in process,            ``TimeSignals.sample``,
                           nothing spun or published)                   message conversion alone
offline run                ``core.offline.simulate`` of the 20 s        the 20 s it simulates
                           scenario; 256 batched runs (``Batch``)       (real-time factor)
closed loop                simulator + controller processes, realtime,  bare rclpy ping-pong
                           for S s; the simulator's own statistics      (``studies.bench.pingpong``)
                           (``stats_file``); psutil CPU per process     in the same run
lockstep                   simulator in lockstep against the real       the same against a
                           controller node, S sim seconds               minimal echo controller
recorder                   the recorder process against                 the publisher's achieved
                           :mod:`.flood` at rising rates, counted       rate (is it the limit?)
                           per phase in the bag
=========================  ==========================================  =========================

Every function returns a JSON-ready dict and calls ``say(text)`` with
progress. All processes run in a ROS domain claimed for the bench
(:func:`.procs.system_env`), DDS on loopback.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from . import procs

__all__ = ["WORKLOAD", "SCENARIO_7DOF", "machine_info", "controller_step", "controller_step_7dof",
           "scenario_params_file", "offline_runs", "closed_loop",
           "BusyLoops", "closed_loop_loaded",
           "closed_loop_recorded", "lockstep", "recorder_throughput", "bare_pingpong", "Ticker"]

#: The controller workload of every part: the project's 1 kHz preset (issue 7), which keeps
#: every bound of the paper's scenario for its 20 s offline (``simulate.py --preset
#: robust_1khz``) with the paper's 81-neuron layout. Under the printed ``paper`` preset the
#: arm leaves its bounds within 0.1 s at 1 kHz and the law is then not what runs.
WORKLOAD = {"preset": "robust_1khz"}


#: The 7-joint workload (issue 17): pybullet_data's KUKA iiwa, the per-joint RBF layout (63 neurons).
SCENARIO_7DOF = "scenarios/iiwa7.yaml"


def workload_params(preset: str | None, overrides) -> dict:
    """The controller parameters of a benchmark: :data:`WORKLOAD`, ``--preset``, ``-p NAME:=VALUE``.

    Values are YAML, as ``ros2 param set`` reads them. ``ValueError`` names
    an override without ``:=``.
    """
    import yaml

    params = dict(WORKLOAD)
    if preset:
        params["preset"] = preset
    for item in overrides:
        if ":=" not in item:
            raise ValueError(f"-p expects NAME:=VALUE (got {item!r})")
        k, v = item.split(":=", 1)
        params[k.strip()] = yaml.safe_load(v)
    return params


def _noop(_text: str) -> None:
    pass


class Ticker:
    """Prints ``label: n/total s`` every ``every`` seconds from a thread until stopped."""

    def __init__(self, say, label: str, total: float, every: float = 2.0):
        self._say, self._label, self._total, self._every = say, label, total, every
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(self._every):
            self._say(f"  {self._label}: {time.monotonic() - self._t0:5.1f} / {self._total:g} s")

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=1.0)


# -- the machine ------------------------------------------------------------------------------

def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(dist: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    try:
        from ftc_msgs_py.paths import repo_root

        root = repo_root()
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head + ("+local changes" if dirty else "") if head else None
    except (OSError, subprocess.SubprocessError, FileNotFoundError):
        return None


def machine_info() -> dict:
    """CPU model, cores, memory, Python and the stack's versions, load average now."""
    import psutil

    return {
        "cpu_model": _cpu_model(),
        "cores_logical": os.cpu_count(),
        "cores_physical": psutil.cpu_count(logical=False),
        "memory_gb": round(psutil.virtual_memory().total / 2**30, 1),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "rclpy": _version("ros-jazzy-rclpy"), "numpy": _version("numpy"),
        "pybullet": _version("pybullet"),
        "rmw": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)"),
        "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        "git": _git_commit(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
    }


# -- in process -------------------------------------------------------------------------------

def controller_step(steps: int = 20000, warmup: int = 1000, *, params: dict | None = None,
                    say=_noop) -> dict:
    """Step time of the controller node's real per-message path, and of its parts."""
    from .controller_step import controller_step_us

    params = dict(WORKLOAD if params is None else params)
    say(f"controller step: {steps} steps of the node's callback in process ({params})")
    out = controller_step_us(steps, warmup, overrides={k: procs.param_text(v)
                                                       for k, v in params.items()})
    out["path"] = ("ftc_controller.node.ControllerNode._on_joint_state_raw: CDR -> floats, time "
                   "signals, engagement, core.law.step, saturation, command and diagnostics "
                   "buffers filled (no publish)")
    out["params"] = params
    return out


def controller_step_7dof(steps: int = 20000, warmup: int = 1000, *, params: dict | None = None,
                         say=_noop) -> dict:
    """:func:`controller_step` for the 7-joint arm of :data:`SCENARIO_7DOF` (configured from the file)."""
    from ftc_msgs_py.paths import repo_root

    from .controller_step import controller_step_us

    params = dict(WORKLOAD if params is None else params)
    path = str(repo_root() / SCENARIO_7DOF)
    say(f"controller step, 7 joints: {steps} steps of the node's callback in process ({SCENARIO_7DOF}, {params})")
    out = controller_step_us(steps, warmup, overrides={k: procs.param_text(v) for k, v in params.items()},
                             scenario=path)
    out["params"] = params
    return out


def offline_runs(batch: int = 256, *, params: dict | None = None, say=_noop) -> dict:
    """Wall time of one 20 s offline run and of ``batch`` runs at once."""
    import numpy as np

    from ftc_controller.core.offline import Batch, simulate
    from arm_scenario.scenario import default_scenario_path, load_scenario

    params = dict(WORKLOAD if params is None else params)
    kw = {"preset": params["preset"]} if "preset" in params else {}
    sc = load_scenario(default_scenario_path())
    say(f"offline: one {sc.duration:g} s run at {sc.rate_hz:g} Hz ({kw or 'scenario preset'})")
    t0 = time.perf_counter()
    single = simulate(sc, **kw)
    t_single = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    b = Batch(size=batch, q0=sc.q0 + rng.uniform(-0.05, 0.05, (batch, 2)),
              dq0=sc.dq0 + rng.uniform(-0.05, 0.05, (batch, 2)),
              disturbance_scale=rng.uniform(0.5, 1.5, batch))
    say(f"offline: {batch} runs batched (initial states +-0.05, disturbance x0.5-1.5)")
    t0 = time.perf_counter()
    many = simulate(sc, batch=b, **kw)
    t_batch = time.perf_counter() - t0
    m = single.metrics
    return {
        "offline_run_s": round(t_single, 3),
        "batched_s": round(t_batch, 3), "batch": batch,
        "scenario_s": sc.duration, "steps": m["steps"], "completed": m["completed"],
        "violations": m["violations"], "IAE": m["IAE"],
        "batch_completed": int(sum(bool(x["completed"]) for x in many.metrics)),
        "single_realtime_factor": round(sc.duration / t_single, 1),
        "batch_sim_seconds_per_s": round(batch * sc.duration / t_batch, 1),
        "params": kw,
    }


# -- processes --------------------------------------------------------------------------------

def _final_controller_stats(log: str) -> dict | None:
    for _, _, text in reversed(procs.log_records(log, "final stats:")):
        try:
            return json.loads(text.split("final stats:", 1)[1])
        except ValueError:
            continue
    return None


def _run_pair(env, tmp: Path, *, clock: str, seconds: float, params: dict, say,
              label: str, bag: Path | None = None, joint_state_depth: int | None = None,
              params_file=None) -> dict:
    """Controller and simulator processes for one run (and the recorder, given ``bag``);
    the simulator's stats, the controller's final stats, CPU and memory per node.
    ``params_file``: a parameters file both nodes read first (a scenario's, :func:`scenario_params_file`)."""
    stats_file = tmp / f"{clock}_sim_stats.json"
    rec = None
    if bag is not None:
        rec = procs.recorder(env, tmp / "logs", bag)
        if not rec.wait_for_log("recording", procs.START_TIMEOUT_S):
            rec.close()
            raise RuntimeError(f"{label}: the recorder did not start:\n{rec.log()[-2000:]}")
    ctl = procs.controller(env, tmp / "logs", log_name=f"{clock}_controller.log",
                           joint_state_depth=joint_state_depth, params_file=params_file, **params)
    # with a recorder, state 0 waits for its JointState reader too (as start_system does)
    sim = procs.simulator(env, tmp / "logs", log_name=f"{clock}_sim.log", clock=clock,
                          duration=float(seconds), wait_for_controller=procs.START_TIMEOUT_S,
                          wait_for_readers=1 if rec is None else 2, stats_file=str(stats_file),
                          params_file=params_file)
    meters = {"arm_sim": procs.ProcessMeter(sim.pid), "ftc_controller": procs.ProcessMeter(ctl.pid)}
    if rec is not None:
        meters["recorder"] = procs.ProcessMeter(rec.pid)
    try:
        if not sim.wait_for_log("controller found", procs.START_TIMEOUT_S + 5):
            raise RuntimeError(f"{label}: the simulator did not see the controller:\n"
                               f"{sim.log()[-2000:]}\n{ctl.log()[-2000:]}")
        time.sleep(0.3)                       # the simulator's settling delay (0.25 s)
        started = time.monotonic()
        limit = started + seconds * 20 + 60   # a lockstep run may be slower than real time
        with Ticker(say, label, seconds):
            while sim.alive() and time.monotonic() < limit:
                for m in meters.values():
                    m.sample()
                time.sleep(0.25)
        ended = time.monotonic()
        if sim.alive():
            raise RuntimeError(f"{label}: the simulator did not finish its {seconds:g} s")
        sim_code = sim.stop()
        ctl_code = ctl.stop()
        codes = {"arm_sim": sim_code, "ftc_controller": ctl_code}
        if rec is not None:
            codes["recorder"] = rec.stop(timeout=60)
        stats = json.loads(stats_file.read_text())
        return {"sim": stats, "controller": _final_controller_stats(ctl.log()),
                "cpu_pct": {k: (round(v, 1) if v is not None else None)
                            for k, v in ((k, m.cpu_pct(started, ended)) for k, m in meters.items())},
                "rss_mb": {k: (round(m.rss_mb(), 1) if m.rss_mb() else None)
                           for k, m in meters.items()},
                "exit_codes": codes, "wall_s": round(ended - started, 2)}
    finally:
        sim.close()
        ctl.close()
        if rec is not None:
            rec.close()


def scenario_params_file(path, out: Path) -> Path:
    """Both nodes' parameters of the scenario file ``path`` (as ``start_system.py --scenario``) in ``out``."""
    from arm_scenario.spec import parameters_file_text
    from ftc_tools.launcher import _scenario_parameters

    values = _scenario_parameters(str(path))
    nodes = {k: v for k, v in values.items() if k in ("arm_sim", "ftc_controller")}
    out.write_text(parameters_file_text(nodes, f"scenario {path}"), encoding="utf-8")
    return out


def closed_loop(seconds: float = 10.0, *, params: dict | None = None, env=None, say=_noop,
                scenario: str | None = None) -> dict:
    """Realtime simulator + controller for ``seconds``: rate, late steps, latency, CPU.

    ``scenario``: both nodes configured from that scenario file first (``params`` on top),
    e.g. :data:`SCENARIO_7DOF` (the part ``loop_7dof``); default the paper's arm.
    """
    params = dict(WORKLOAD if params is None else params)
    own = env is None
    env = procs.system_env() if own else env
    try:
        with tempfile.TemporaryDirectory(prefix="ftc_bench_loop_") as d:
            pfile = None
            if scenario is not None:
                from ftc_msgs_py.paths import repo_root

                pfile = scenario_params_file(repo_root() / scenario, Path(d) / "scenario_params.yaml")
            say(f"closed loop: simulator (realtime, 1 kHz) + controller ({params}"
                f"{', ' + scenario if scenario else ''}), {seconds:g} s")
            run = _run_pair(env, Path(d), clock="realtime", seconds=seconds, params=params, say=say,
                            label="closed loop", params_file=pfile)
    finally:
        if own:
            procs.release_env(env)
    s = run["sim"]
    lat = s.get("answer_latency_us") or {}
    ctl = run["controller"] or {}
    out = {
        "rate_hz": s["rate_hz"], "late_pct": s["late_pct"], "late_steps": s["late_steps"],
        "max_late_us": s.get("max_late_us"), "steps": s["steps"],
        "latency_us": {"p50": lat.get("p50"), "p99": lat.get("p99"), "max": lat.get("max"),
                       "count": lat.get("count")},
        "latency_source": "arm_sim stats answer_latency_us: JointState k published -> first "
                          "valid command received after it, at the simulator (10 us bins)",
        "cpu_pct": run["cpu_pct"], "rss_mb": run["rss_mb"],
        "commands": s["commands"], "stale_steps": s.get("stale_steps"),
        "dropped": s.get("dropped"), "saturated": s.get("saturated"),
        "controller": {"stepped": ctl.get("stepped"), "dropped_total": ctl.get("dropped_total"),
                       "violations": ctl.get("violations"), "engagements": ctl.get("engagements"),
                       "step_us": ctl.get("step_us")},
        "exit_codes": run["exit_codes"], "params": params, "seconds": seconds,
        "scenario": scenario or "paper (the two-link arm)",
    }
    steps = s["steps"] or 0
    out["unanswered"] = max(0, steps - s["commands"])
    out["unanswered_pct"] = round(100.0 * out["unanswered"] / steps, 3) if steps else None
    out["notes"] = _loop_notes(s)
    return out


def _normal_scheduling() -> None:
    """In a child before exec: SCHED_OTHER, whatever the parent runs at."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


class BusyLoops:
    """``n`` busy loops (``python3 -c 'while 1: pass'``) at normal priority while inside ``with``.

    What a busy machine does beside the loop (issue 16): each takes a full
    core unless something of higher priority needs it.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self._procs: list[subprocess.Popen] = []

    def __enter__(self):
        for _ in range(self.n):
            self._procs.append(subprocess.Popen([sys.executable, "-c", "while 1: pass"],
                                                stdin=subprocess.DEVNULL,
                                                preexec_fn=_normal_scheduling))
        return self

    def __exit__(self, *_exc):
        for p in self._procs:
            p.kill()
        for p in self._procs:
            p.wait()
        self._procs.clear()
        return False


def closed_loop_loaded(seconds: float = 10.0, busy: int = 2, *, params: dict | None = None,
                       env=None, say=_noop) -> dict:
    """:func:`closed_loop` with ``busy`` :class:`BusyLoops` beside it (started before the nodes)."""
    say(f"closed loop with {busy} busy loop(s) beside it")
    with BusyLoops(busy):
        out = closed_loop(seconds, params=params, env=env, say=say)
    out["busy_loops"] = busy
    return out


def _loop_notes(s: dict) -> list[str]:
    """What a reader of the simulator's statistics should know about this run."""
    lat = s.get("answer_latency_us") or {}
    notes = []
    if lat.get("p99") is not None and lat.get("max") is not None and lat["p99"] > lat["max"]:
        notes.append(f"the simulator's answer_latency_us p99 ({lat['p99']} us) exceeds its max "
                     f"({lat['max']} us): a negative sample (a state published between the "
                     "command's arrival and the simulator taking its lock) went into the last bins")
    if s["commands"] < 0.95 * s["steps"]:
        notes.append(f"only {s['commands']} commands for {s['steps']} steps: the controller did "
                     "not answer every state")
    if s.get("stale_steps") and s["stale_steps"] > 0.05 * s["steps"]:
        notes.append(f"{s['stale_steps']} of {s['steps']} steps were taken before the answer to "
                     "the previous state arrived; the simulator then counts the next command "
                     "against the newer state, so its latency figure is a lower bound")
    return notes


def applied_command_age(bag) -> dict:
    """How many steps old the state was that the applied torque answered, from a bag alone.

    The simulator reports in state ``k+1`` the torque it applied over step ``k``
    (``effort``); the controller's diagnostics say, per command, the stamp ``t`` of
    the state it answered and the torque it sent (``tau``). A torque value sent once
    only identifies its command, so for those steps the age ``k - t/dt`` is exact: 0
    when the answer to state ``k`` arrived before step ``k`` was taken. Saturated,
    repeated values are left out (``identified`` says how many steps were used).
    """
    from collections import Counter

    import numpy as np

    from ftc_msgs_py import names
    from ftc_tools import bag_reader

    data = bag_reader.open_bag(bag).read()
    js, diag = data.get(names.TOPIC_JOINT_STATES), data.get(names.TOPIC_DIAGNOSTICS)
    if js is None or diag is None or js.count < 2 or diag.count == 0:
        return {"identified": 0}
    tr = bag_reader.trace_from_diagnostics(diag)
    engaged = (np.nan_to_num(tr["flags"]).astype(np.int64) & 1) != 0
    keys = [tuple(row) for row in np.asarray(tr["tau"])[engaged].tolist()]
    counts = Counter(keys)
    answered = {k: t for k, t in zip(keys, np.asarray(tr["t"])[engaged].tolist()) if counts[k] == 1}
    stamps = js.fields["stamp"]
    dt = float(np.median(np.diff(stamps)))
    ages = []
    for k in range(1, js.count):
        t = answered.get(tuple(js.fields["effort"][k].tolist()))
        if t is not None:
            ages.append(int(round((stamps[k] - dt - t) / dt)))
    if not ages:
        return {"identified": 0}
    a = np.asarray(ages)
    hist = {str(int(v)): int((a == v).sum()) for v in np.unique(a)}
    return {"identified": int(a.size), "of_steps": int(js.count - 1),
            "p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": int(a.max()), "fresh_pct": round(100.0 * float((a == 0).mean()), 1),
            "histogram": hist}


def closed_loop_recorded(seconds: float = 10.0, *, params: dict | None = None, env=None,
                         joint_state_depth: int | None = None, say=_noop) -> dict:
    """The closed loop with the recorder as well (as ``start_system.py`` runs it); the latency
    from the bag, each command paired with the state it answers (``ftc_tools.analysis``).
    ``joint_state_depth``: see :func:`.procs.controller` (None: the project's QoS)."""
    from ftc_tools import analysis

    params = dict(WORKLOAD if params is None else params)
    own = env is None
    env = procs.system_env() if own else env
    try:
        with tempfile.TemporaryDirectory(prefix="ftc_bench_loop_bag_") as d:
            say(f"closed loop + recorder: the same, recorded; latency paired in the bag, "
                f"{seconds:g} s")
            run = _run_pair(env, Path(d), clock="realtime", seconds=seconds, params=params,
                            say=say, label="closed loop + recorder", bag=Path(d) / "bag",
                            joint_state_depth=joint_state_depth)
            loop = analysis.analyze(Path(d) / "bag", rebuild_metadata=False)["loop"]
            age = applied_command_age(Path(d) / "bag")
    finally:
        if own:
            procs.release_env(env)
    s = run["sim"]
    lat = loop.get("latency_us") or {}
    return {
        "latency_us": {k: (round(lat[k], 1) if isinstance(lat.get(k), float) else lat.get(k))
                       for k in ("p50", "p99", "max", "n")},
        "latency_source": "bag receive times at the recorder: JointState k -> the command "
                          f"answering k (paired by {loop.get('latency_pairing')})",
        "late_answers": loop.get("late_answers"), "unanswered": loop.get("unanswered"),
        "applied_command_age_steps": age,
        "sim_latency_us": s.get("answer_latency_us"), "rate_hz": s["rate_hz"],
        "late_pct": s["late_pct"], "cpu_pct": run["cpu_pct"], "rss_mb": run["rss_mb"],
        "joint_states_recorded": loop.get("joint_states"), "steps": s["steps"],
        "commands": s["commands"], "joint_state_depth": joint_state_depth,
        "controller": {k: (run["controller"] or {}).get(k)
                       for k in ("stepped", "violations", "dropped_total", "step_us")},
        "exit_codes": run["exit_codes"], "params": params, "seconds": seconds,
        "notes": _loop_notes(s),
    }


def lockstep(seconds: float = 10.0, *, params: dict | None = None, env=None, baseline: bool = True,
             say=_noop) -> dict:
    """Lockstep simulator against the real controller node for ``seconds`` of sim time."""
    params = dict(WORKLOAD if params is None else params)
    own = env is None
    env = procs.system_env() if own else env
    try:
        with tempfile.TemporaryDirectory(prefix="ftc_bench_lockstep_") as d:
            say(f"lockstep: simulator (lockstep) + controller ({params}), {seconds:g} s of sim time")
            run = _run_pair(env, Path(d), clock="lockstep", seconds=seconds, params=params,
                            say=say, label="lockstep")
    finally:
        if own:
            procs.release_env(env)
    s = run["sim"]
    out = {"realtime_factor": s["realtime_factor"], "steps_per_s": s["rate_hz"],
           "steps": s["steps"], "lockstep_timeouts": s.get("lockstep_timeouts"),
           "answer_latency_us": s.get("answer_latency_us"), "cpu_pct": run["cpu_pct"],
           "params": params, "seconds": seconds}
    if baseline:
        say(f"lockstep baseline: the same against a minimal echo controller, {seconds:g} s")
        try:
            from .simulator import run_lockstep

            b = run_lockstep(seconds)
            out["echo_baseline"] = {"realtime_factor": b.get("realtime_factor"),
                                    "steps_per_s": b.get("steps_per_s"),
                                    "cpu_pct": b.get("cpu_pct")}
        except Exception as exc:  # noqa: BLE001 - the baseline is optional; say why it is missing
            out["echo_baseline"] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def recorder_throughput(rates=(1000, 2000, 4000, 8000), phase_s: float = 2.0, *, env=None,
                        say=_noop) -> dict:
    """Messages per second the recorder writes without loss, against :mod:`.flood`."""
    from ftc_tools import bag_reader

    from .flood import TOPICS, phase_of

    own = env is None
    env = procs.system_env() if own else env
    try:
        with tempfile.TemporaryDirectory(prefix="ftc_bench_rec_") as d:
            tmp = Path(d)
            bag = tmp / "bag"
            rec = procs.recorder(env, tmp / "logs", bag)
            meter = procs.ProcessMeter(rec.pid)
            try:
                if not rec.wait_for_log("recording", procs.START_TIMEOUT_S):
                    raise RuntimeError(f"recorder did not start:\n{rec.log()[-2000:]}")
                say(f"recorder: {len(TOPICS)} topics per tick at {', '.join(str(r) for r in rates)}"
                    f" ticks/s, {phase_s:g} s each")
                total = len(rates) * (phase_s + 1.0)
                flood = subprocess.Popen(
                    [sys.executable, "-m", "studies.bench.flood", "--rates",
                     ",".join(str(r) for r in rates), "--seconds", str(phase_s), "--gap", "1.0"],
                    env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                marks = []
                with Ticker(say, "recorder", total):
                    while flood.poll() is None:
                        marks.append(meter.sample())
                        time.sleep(0.25)
                out_text, err_text = flood.communicate(timeout=60)
                if flood.returncode != 0:
                    raise RuntimeError(f"flood publisher failed: {err_text[-2000:]}")
                published = json.loads(out_text.strip().splitlines()[-1])
                rec_code = rec.stop(timeout=60)
            finally:
                rec.close()
            data = bag_reader.open_bag(bag).read()
            cpu = meter.cpu_pct()
    finally:
        if own:
            procs.release_env(env)
    phases = []
    best = 0.0
    for ph in published["phases"]:
        got = 0
        for topic in TOPICS:
            td = data.get(topic)
            if td is None or td.count == 0:
                continue
            phase, _ = phase_of(topic, td)
            got += int((phase == ph["phase"]).sum())
        sent = ph["ticks"] * len(TOPICS)
        rate = sent / ph["seconds"] if ph["seconds"] else 0.0
        row = {"target_msgs_per_s": ph["rate_hz"] * len(TOPICS), "published": sent,
               "recorded": got, "lost": sent - got, "achieved_msgs_per_s": round(rate, 1),
               "publisher_limited": ph["achieved_hz"] < 0.95 * ph["rate_hz"]}
        phases.append(row)
        if got == sent:
            best = max(best, rate)
    return {"recorder_msgs_per_s": round(best, 1), "phases": phases, "recorder_cpu_pct":
            round(cpu, 1) if cpu is not None else None, "recorder_exit_code": rec_code,
            "system_msgs_per_s": 4000,
            "note": "per control step the system publishes 4 messages (clock, joint_states, "
                    "commands, diagnostics): 4000 msg/s at 1 kHz, plus 1 Hz stats"}


def bare_pingpong(seconds: float = 10.0, *, env=None, say=_noop) -> dict:
    """The physical floor: ``studies.bench.pingpong.measure`` between two processes."""
    from .pingpong import measure

    own = env is None
    env = procs.system_env() if own else env
    try:
        say(f"bare ping-pong: rclpy JointState -> Float64MultiArray round trip, 1 kHz, {seconds:g} s")
        with Ticker(say, "ping-pong", seconds):
            r = measure(seconds, env)
    finally:
        if own:
            procs.release_env(env)
    return {k: (round(v, 1) if isinstance(v, float) else v) for k, v in r.items()}
