"""Fault injection on the running system: SIGKILL each node mid-run, see what the others do.

Every node runs as a real process (``studies.bench.procs``) in the test's
own ROS domain (the ``ros_env`` fixture); a probe node in this process
(``studies.bench.probe.SystemProbe``, its own rclpy context) records what
goes over the wire. No timing is asserted tighter than the nodes' own
timeouts plus generous slack (the machine is shared): where a bound is in
steps, it is counted on the simulator's own step grid (JointState stamps).
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ftc_msgs_py import names
from studies.bench import procs
from studies.bench.probe import SystemProbe

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3                     # arm_sim rate_hz default 1000 (arm_sim/params.py)
COMMAND_TIMEOUT = 0.05        # the simulator's command_timeout in this test [s] (default 0.1)
START = procs.START_TIMEOUT_S


@pytest.fixture
def system(ros_env, tmp_path):
    """Start nodes with ``system.sim(...)`` etc.; everything started is stopped at the end."""
    started: list[procs.NodeProcess] = []
    probes: list[SystemProbe] = []

    class _System:
        env = ros_env
        logs = tmp_path / "logs"

        def sim(self, **params):
            params.setdefault("stats_file", str(tmp_path / f"sim_stats_{len(started)}.json"))
            p = procs.simulator(ros_env, self.logs, log_name=f"arm_sim_{len(started)}.log", **params)
            started.append(p)
            return p

        def controller(self, **params):
            p = procs.controller(ros_env, self.logs, log_name=f"ftc_controller_{len(started)}.log",
                                 **params)
            started.append(p)
            return p

        def recorder(self, bag, **params):
            p = procs.recorder(ros_env, self.logs, bag, **params)
            started.append(p)
            return p

        def probe(self, **kw):
            p = SystemProbe(ros_env, **kw)
            probes.append(p)
            return p

    yield _System()
    for p in probes:
        p.close()
    for p in reversed(started):
        p.close()


def _held_run(states: list[tuple]) -> tuple[int, int, tuple]:
    """``(first, last, effort)`` of the last run of equal non-zero efforts before the zeros.

    ``states`` in stamp order. The simulator reports the torque it applied
    over the step before each state, so that run is the steps taken with the
    last command held.
    """
    eff = [s[5] for s in states]
    last = max(i for i, e in enumerate(eff) if any(x != 0.0 for x in e))
    first = last
    while first > 0 and eff[first - 1] == eff[last]:
        first -= 1
    return first, last, eff[last]


def _held_window_is_whole(states: list[tuple]) -> bool:
    """True when the probe holds every state from the held run to the first zero-torque one."""
    states = sorted(states, key=lambda s: s[1])
    i0, i1, _ = _held_run(states)
    stamps = np.array([s[1] for s in states[i0:i1 + 2]])
    return len(stamps) > 1 and bool(np.allclose(np.diff(stamps), DT))


# The first controller runs the 1 kHz workload that keeps every bound (core option
# tracking_map = false, studies/bench_offline.py) with limits far away on both sides, so
# that successive commands differ and the simulator's held command shows as a run of
# equal efforts.
SMOOTH = {"tracking_map": False, "torque_limit": [1e4, 1e4]}


def test_killed_controller_gets_zero_torque_and_a_new_one_reengages_within_limits(system):
    probe = system.probe(diagnostics=True)
    first = system.controller(**SMOOTH)
    sim = system.sim(clock="realtime", command_timeout=COMMAND_TIMEOUT, wait_for_controller=START,
                     torque_limit=[1e4, 1e4])
    # the probe's own subscriptions match in their own time: wait until it sees the loop
    probe.wait_for(lambda p: sum(s[5] != (0.0, 0.0) for s in p.states[-300:]) >= 300, START,
                   "300 states with the first controller's torque")

    assert first.kill() == -signal.SIGKILL
    killed_at = time.monotonic()
    probe.wait_for(lambda p: len(p.states) > 200 and p.states[-1][0] > killed_at
                   and all(s[5] == (0.0, 0.0) for s in p.states[-200:]), 20.0,
                   "200 zero-torque states after the kill")
    assert sim.alive(), sim.log()
    # a reliable reader's repair of samples it missed (a starved probe's full shared-memory
    # port) comes at the writer's next heartbeat, after newer samples: wait for the window
    # around the timeout to be whole before judging it (full suite under load: a 34-state
    # gap seen right after the 200 zero-torque states, filled later)
    probe.wait_for(lambda p: _held_window_is_whole(p.states), 5.0,
                   "every state around the timeout (the probe's repair)")
    states = sorted(probe.snapshot("states"), key=lambda s: s[1])
    i0, i1, held = _held_run(states)
    zeros = states[i1 + 1:]
    assert all(s[5] == (0.0, 0.0) for s in zeros), "a torque came back after the timeout"
    assert zeros[0][0] > killed_at - 0.1, "zero torque before the controller was killed"
    stamps = np.array([s[1] for s in states[i0:i1 + 2]])
    assert np.allclose(np.diff(stamps), DT), "the probe missed states around the timeout"
    # steps with the last command held, on the simulator's own grid (stamps = steps * dt)
    held_steps = round((stamps[-1] - stamps[0]) / DT)
    assert "applying zero torque" in sim.log()
    # the simulator counts the episode (1 Hz stats; the reset below zeroes its counters)
    before = probe.wait_for(lambda p: [s for s in p.sim_stats if s["timeout_episodes"] >= 1],
                            5.0, "a timeout episode in /arm_sim/stats")[-1]
    assert before["timed_out_steps"] > 0 and before["dropped"] == 0, before
    # held at most command_timeout / dt steps plus the one in progress; a step started late
    # (counted by the simulator) can add one more
    bound = round(COMMAND_TIMEOUT / DT) + 1 + before["late_steps"]
    print(f"last command {held} held for {held_steps} steps (bound {bound})")
    assert 1 <= held_steps <= bound

    # a new controller: the arm has fallen out of its bounds, so the law alone waits
    # (Assumption 1; under the supervisor it would begin in recovery, test_supervised_faults);
    # the simulator's reset brings the arm back and it engages with fresh estimates
    limit = [20.0, 5.0]
    n_cmd = len(probe.snapshot("commands"))
    second = system.controller(torque_limit=limit, **{"supervisor.enabled": False})
    try:
        probe.wait_for(lambda p: any(s["_recv"] > killed_at and s.get("received", 0) > 0
                                     for s in p.controller_stats),
                       START, "the second controller to receive states")
    except TimeoutError as exc:
        # seen once, in a full suite under 3 busy loops: the second controller said 'ready'
        # and received nothing for 60 s (Fast DDS 2.14 has open issues of shared-memory
        # ports after a SIGKILL, e.g. eProsima/Fast-DDS#5053); say what each side saw
        stats = probe.snapshot("controller_stats")[-2:]
        raise AssertionError(f"{exc}\nlast controller stats: {stats}\n--- second controller ---\n"
                             f"{second.log()[-1500:]}\n--- simulator ---\n{sim.log()[-1500:]}") from exc
    assert len(probe.snapshot("commands")) == n_cmd, "engaged on a state outside the bounds"
    sent_at = time.monotonic()
    reset_answer = probe.reset_sim()
    reset_at = time.monotonic()
    probe.wait_for(lambda p: len(p.commands) >= n_cmd + 200, 30.0, "200 commands after the reset")
    second_cmds = probe.snapshot("commands")[n_cmd:]
    assert all(len(d) == 2 and all(math.isfinite(x) for x in d) for _, d in second_cmds)
    worst = max(max(abs(d[0]) / limit[0], abs(d[1]) / limit[1]) for _, d in second_cmds)
    assert worst <= 1.0, f"a command {worst:.3g} x its torque_limit"
    # diagnostics travel on their own topic and may trail the commands on a loaded machine:
    # wait until an engaged one from after the reset is in (flags bit 0 = engaged)
    from ftc_msgs_py.layouts import DIAGNOSTICS
    i_flags = DIAGNOSTICS.offsets["flags"][0]
    probe.wait_for(lambda p: any(recv >= reset_at - 0.1 and int(msg.data[i_flags]) & 1
                                 for recv, msg in p.diags), 20.0,
                   "an engaged diagnostics message after the reset")
    engaged = [d for _, d in probe.diagnostics(since=reset_at - 0.1) if int(d["flags"][0]) & 1]
    d0 = min(engaged, key=lambda d: float(d["t"][0]))
    # it engaged on the new run's state 0: after a reset the realtime clock starts again at
    # the answer to state 0 (arm_sim.start_rule, step 3). Before it did (flake 2, once in a
    # clean-clone suite) a controller that answered more than 43 ms late found the arm
    # fallen out of its velocity bound, and engaged only when it swung back in, at t = 7.565
    print(f"engaged after the reset at t = {float(d0['t'][0]):.3f} s")
    around = [(round(recv - reset_at, 4), round(float(d["t"][0]), 4), int(d["flags"][0]))
              for recv, d in probe.diagnostics(since=sent_at - 0.5)]
    assert float(d0["t"][0]) <= 0.5, (
        f"reset answered {reset_at - sent_at:.3f} s after the call: {reset_answer!r}\n"
        f"diagnostics (recv - reset answer [s], t, flags) from 0.5 s before the call: "
        f"{around[:8]} ... {around[-3:]} ({len(around)})\n"
        f"--- second controller ---\n{second.log()[-1500:]}\n--- simulator ---\n{sim.log()[-1500:]}")
    # fresh estimates: W_hat = 0, zeta = 0, D_hat = gamma (q' - xi) = 0 (xi = q'(0)), Section 4
    assert d0["w_norm"][0] == 0.0 and not d0["zeta1"].any() and not d0["zeta2"].any()
    assert not d0["D_hat"].any()
    assert second.stop() == 0
    assert sim.stop() == 0


_GAP = re.compile(r"nothing for (?P<gap>[0-9.]+) s")


def test_killed_simulator_stops_the_controller_which_says_so_and_serves_a_new_one(system):
    stale = 0.3
    probe = system.probe(joint_states=False)
    ctl = system.controller(stale_timeout=stale, **SMOOTH)
    # both simulators in lockstep: a controller starved beyond the command timeout on the
    # shared machine would otherwise let a realtime arm fall out of its bounds, where it
    # rightly does not engage again (that is test_killed_controller_...'s subject, not this
    # one's); what the controller sees of a killed simulator does not depend on its clock
    sim = system.sim(clock="lockstep", wait_for_controller=START)
    probe.wait_for(lambda p: len(p.commands) >= 300, START, "300 commands")

    assert sim.kill() == -signal.SIGKILL
    killed, killed_wall = time.monotonic(), time.time()
    st = probe.wait_for(lambda p: [s for s in p.controller_stats if s["_recv"] > killed
                                   and s["stale"]], 10.0, "stats saying stale")[0]
    assert st["engaged"] is False, st
    # every stale episode the controller counts, it says (ftc_controller.node._say_gap). On
    # the shared machine a starved simulator or controller can leave a gap over
    # stale_timeout before the kill too (CI at a7ff37e: stale_events 2, one of them found
    # at the next state): those are said with the state that ended them, the kill's is the
    # one after it
    said = procs.log_records(ctl.log(), f"{names.TOPIC_JOINT_STATES} stale")
    assert st["stale_events"] == len(said), (st, said)
    for stamp, _, text in said:
        if stamp <= killed_wall:
            print(f"a gap before the kill: {text}")
    after = [r for r in said if r[0] > killed_wall]
    assert len(after) == 1 and after[0][1] == "WARN", (said, ctl.log()[-2000:])
    stamp, _, text = after[0]
    assert "stopped publishing commands" in text, text
    # the gap it measured, from its last state: over stale_timeout, by at most the 10 Hz
    # watch's period plus slack for the shared machine; said after the kill, within the same
    gap = float(_GAP.search(text)["gap"])
    delay = stamp - killed_wall
    print(f"controller said stale {delay:.3f} s after the kill, {gap:.3f} s after its last state "
          f"(stale_timeout {stale} s)")
    # the message gives the gap to the millisecond (reports.py, {gap:.3f}): a gap just over
    # stale_timeout reads as stale_timeout itself ("0.300" in a clean-clone suite beside a busy
    # loop), so at that resolution "over" is >=
    assert stale <= gap <= stale + 1.0
    assert 0.0 < delay <= stale + 1.0
    # nothing answered after it went stale: the stats a second later count no new state and
    # no new step (one command per step). (The controller's counters, not the probe's receive
    # times: a starved probe takes commands sent before the kill >0.1 s late.)
    later = probe.wait_for(lambda p: [s for s in p.controller_stats
                                      if s["_recv"] > st["_recv"] + 1.0], 10.0, "later stats")[0]
    assert (later["received"], later["stepped"]) == (st["received"], st["stepped"]), (st, later)
    assert ctl.alive()

    # a new simulator starts again at t = 0: after a stale gap any stamp is accepted, the
    # estimates are re-initialised and the controller engages again
    n = len(probe.snapshot("commands"))
    started = time.monotonic()
    sim2 = system.sim(clock="lockstep", wait_for_controller=START)
    probe.wait_for(lambda p: len(p.commands) >= n + 200, START, "200 commands for the new simulator")
    st2 = probe.wait_for(lambda p: [s for s in p.controller_stats if s["_recv"] > started
                                    and s["engaged"] and s["stepped"] > st["stepped"]],
                         5.0, "engaged again")[-1]
    # said before these stats were sent (the stats' wall_time, ms; the same thread logs)
    said = [r for r in procs.log_records(ctl.log(), f"{names.TOPIC_JOINT_STATES} stale")
            if r[0] <= st2["wall_time"] + 5e-4]
    # re-engaged, with fresh estimates, once per stale episode: the first engagement, the
    # one after the kill, one after each gap the shared machine made (each said)
    assert st2["engagements"] == 1 + st2["stale_events"] and st2["stale_events"] == len(said), \
        (st2, said)
    assert st2["dropped"]["time_backwards"] == 0, st2
    assert sim2.stop() == 0
    assert ctl.stop() == 0


def test_simulator_reset_mid_run_restarts_the_engaged_controller_at_once(system):
    # ~/reset sends the simulator back to initial.q at t = 0 (arm_sim.node._on_reset) while
    # the controller is engaged: it must answer the new t = 0 state with fresh estimates at
    # once (ftc_controller.loop.RESTART_JUMP_S), not drop the new run's states as
    # time_backwards until its input goes stale (by then the unpowered arm has fallen out of
    # its bounds: tens of ms on zero torque)
    probe = system.probe()
    ctl = system.controller()
    sim = system.sim(clock="realtime", wait_for_controller=START)
    probe.wait_for(lambda p: p.states and p.states[-1][1] >= 1.0, START + 10, "1 s of sim time")
    # taken before the call: the reply may come well after the reset's first state and its
    # answer on a loaded machine (the old run's stamps are >= 1 s, so nothing older passes)
    reset_at = time.monotonic()
    probe.reset_sim()
    probe.wait_for(lambda p: any(recv > reset_at and 0.5 <= t < 0.9 for recv, t, *_ in p.states[-20:]),
                   20.0, "0.5 s of sim time after the reset")
    st = probe.wait_for(lambda p: [s for s in p.controller_stats if s["_recv"] > reset_at + 0.3
                                   and s.get("restarts")], 10.0, "stats counting the restart")[-1]
    # a second engagement (init_state: W_hat, xi, zeta, a_d afresh; ftc_controller.loop) without
    # a stale gap and without a state refused for being outside the bounds. (The counters,
    # not the diagnostics: a probe starved on a loaded machine loses samples of a KEEP_LAST
    # writer; the fresh estimates of the restart step are test_node_loop's.)
    assert st["restarts"] == 1 and st["engagements"] == 2 and st["engaged"], st
    assert st["stale_events"] == 0 and st["not_engaged"] == 0, st
    assert st["dropped"]["time_backwards"] <= 2, st      # at most the states in flight
    assert "the source restarted" in ctl.log()
    assert sim.stop() == 0
    assert ctl.stop() == 0


def _wait_until_recorder_matched(env, topics, timeout: float) -> None:
    """Until the recorder's status (``/ftc_recorder/status``) reports a publisher matched on each of ``topics``."""
    import os

    import rclpy
    import rclpy.executors
    from rclpy.context import Context
    from std_msgs.msg import String

    from ftc_msgs_py import qos

    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update({k: env[k] for k in saved if k in env})
    ctx = Context()
    rclpy.init(context=ctx, args=[])
    try:
        node = rclpy.create_node("frozen_test_status", context=ctx)
        seen: list[dict] = []
        node.create_subscription(String, names.TOPIC_RECORDER_STATUS, lambda m: seen.append(json.loads(m.data)),
                                 qos.profile(names.TOPIC_RECORDER_STATUS))
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while not (seen and all(seen[-1].get("matched", {}).get(t, 0) >= 1 for t in topics)):
            assert time.monotonic() < deadline, f"the recorder did not match {topics}: {seen[-1:] or 'no status'}"
            executor.spin_once(timeout_sec=0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_a_recorder_frozen_as_the_run_ends_still_gets_every_state_and_command(system, tmp_path):
    # a writer's history lives in its process: the states a starved recorder has not received
    # when the simulator exits are lost unless it waits for their acknowledgement first
    # (qos.wait_for_acks; the stress runs saw a lockstep run end with the recorder 699 states
    # behind). SIGSTOP stands in for the starved recorder; it is let go 1.2 s after the run's
    # end, past the 1 s the simulator used to wait (for its final stats alone); its repair
    # then waits for the writers' next heartbeat (every 100 ms under the project's Fast DDS
    # profile, ftc_msgs_py/fastdds_profiles.xml; 3 s without it: qos.FINAL_ACK_TIMEOUT_S).
    # What a writer can repair is its KEEP_LAST history (qos.PUBLISHER_HISTORY_DEPTH = 1000
    # samples): the run must fit in it, since a recorder starved before it took state 0 is
    # then frozen for the whole run. A 1 s run has 1001 states and /clock ticks: a recorder
    # that had taken none when frozen lost tick 0 to the 1001st (1 run in a fresh-clone suite).
    from ftc_msgs_py import qos
    from ftc_tools import bag_reader

    steps_in_run = 800
    assert steps_in_run + 1 < qos.PUBLISHER_HISTORY_DEPTH

    bag = tmp_path / "bag"
    rec = system.recorder(bag)
    ctl = system.controller()
    # the recorder must have matched the controller's writers before it is frozen, as the launcher
    # waits for (start_system's start-up step 2): a writer with no matched reader neither keeps
    # its samples for it nor waits for its acknowledgement (1 run in 6: a recorder frozen before
    # it discovered the controller recorded 0 of 801 commands, diagnostics and stats)
    _wait_until_recorder_matched(system.env, (names.TOPIC_COMMANDS, names.TOPIC_DIAGNOSTICS,
                                              names.TOPIC_CONTROLLER_STATS), START)
    stats_file = tmp_path / "frozen_sim_stats.json"
    sim = system.sim(clock="lockstep", duration=steps_in_run / 1000.0, wait_for_controller=START,
                     wait_for_readers=2, stats_file=str(stats_file))
    assert sim.wait_for_log("run started", START), sim.log()
    time.sleep(0.2)
    rec.send(signal.SIGSTOP)
    try:
        assert sim.wait_for_log(f"duration {steps_in_run / 1000.0:g} s reached", 30.0), sim.log()
        time.sleep(1.2)
    finally:
        rec.send(signal.SIGCONT)
    assert sim.wait(30.0) == 0, sim.log()
    assert "not every reader acknowledged" not in sim.log(), sim.log()
    assert ctl.stop() == 0
    assert "not every reader acknowledged" not in ctl.log(), ctl.log()
    assert rec.stop() == 0, rec.log()
    steps = json.loads(stats_file.read_text())
    final = json.loads(procs.log_records(ctl.log(), "final stats: ")[-1][2].split(": ", 1)[1])
    b = bag_reader.open_bag(bag)
    js = b.topic(names.TOPIC_JOINT_STATES)
    # every state 0 .. 800 once, in order; every /clock tick; every command the controller sent
    assert steps["steps"] == steps_in_run
    np.testing.assert_array_equal(np.round(js.fields["stamp"] * 1000), np.arange(steps_in_run + 1))
    assert b.counts()[names.TOPIC_CLOCK] == steps_in_run + 1
    assert b.counts()[names.TOPIC_COMMANDS] == final["stepped"] > 0


START_SYSTEM = ROOT / "scripts" / "start_system.py"


def _children(pid: int) -> dict[str, int]:
    import psutil

    out = {}
    for child in psutil.Process(pid).children(recursive=True):
        cmd = " ".join(child.cmdline())
        for name, module in (("arm_sim", "arm_sim.node"), ("ftc_controller", "ftc_controller.node"),
                             ("recorder", "ftc_tools.recorder")):
            if f"-m {module}" in cmd:
                out[name] = child.pid
    return out


@pytest.mark.skipif(not START_SYSTEM.exists(), reason="scripts/start_system.py not there yet")
@pytest.mark.parametrize("victim", ["arm_sim", "recorder"])   # ftc_controller: ftc_tools tests
def test_start_system_stops_the_others_when_a_child_is_killed_and_names_it(victim, ros_env,
                                                                           tmp_path):
    import psutil

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(START_SYSTEM), "--duration", "0", "--out", str(out),
                             "--no-figures"], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = __import__("threading").Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 120
        while not any("[start_system] running" in line for line in lines):
            assert proc.poll() is None and time.monotonic() < deadline, "".join(lines)
            time.sleep(0.1)
        time.sleep(2.5)                      # the recorder writes a chunk at least every 1 s
        kids = _children(proc.pid)
        assert set(kids) == {"arm_sim", "ftc_controller", "recorder"}, kids
        psutil.Process(kids[victim]).kill()
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    text = "".join(lines)
    assert code == 1, text
    for name, pid in kids.items():
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE, \
            f"{name} still runs after the launcher exited"
    summary = json.loads((out / "summary.json").read_text())
    failed = summary["run"]["failed"]
    assert failed["node"] == victim and failed["exit_code"] == -signal.SIGKILL, failed
    assert failed["last_lines"], failed
    assert f"FAILED: {victim} exited with code -9" in text
    others = {k: v for k, v in summary["run"]["exit_codes"].items() if k != victim}
    assert others and all(c == 0 for c in others.values()), summary["run"]["exit_codes"]

    from ftc_tools import bag_reader

    bag = bag_reader.open_bag(out / "bag")
    assert bag.truncated is (victim == "recorder")
    js = bag.read()[names.TOPIC_JOINT_STATES]
    assert js.count > 500
    # what is there is a run of states without holes (a prefix, for the killed recorder)
    np.testing.assert_allclose(np.diff(js.fields["stamp"]), DT, atol=1e-9)
    # and the analysis reads it, through the command line
    report = tmp_path / "analysis.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(out / "bag"),
                        "--no-figures", "--json", str(report)], env=ros_env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads(report.read_text())
    data = bag.read()
    assert doc["truncated"] is (victim == "recorder")
    assert doc["topics"][names.TOPIC_JOINT_STATES] == js.count
    assert doc["topics"][names.TOPIC_DIAGNOSTICS] == data[names.TOPIC_DIAGNOSTICS].count > 0
    assert doc["loop"]["joint_states"] == js.count and doc["loop"]["missing_steps"] == 0
