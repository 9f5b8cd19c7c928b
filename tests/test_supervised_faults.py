"""Supervised recovery on the running system (issue 15): a stalled controller, a foreign publisher, the brake.

Real processes (``studies.bench.procs``, ``ftc_runtime.child.ChildProcess``) in the test's
own ROS domain; a probe node in this process records the wire. The arm's state is judged
against the paper scenario's bounds at each state's own stamp (``arm_scenario``), the
windows after a fault on the simulator's clock with the slack the goals give (1 s).
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from arm_scenario.scenario import load_scenario
from tests.test_faults import START, ROOT, system  # noqa: F401  (the fixture)

pytestmark = pytest.mark.ros

SIGNALS = load_scenario(ROOT / "scenarios" / "paper.yaml").signals


def _inside(states) -> np.ndarray:
    """Per state ``(recv, t, names, q, dq, effort)``: strictly inside every position and velocity bound."""
    t = np.array([s[1] for s in states])
    q = np.array([s[3] for s in states])
    dq = np.array([s[4] for s in states])
    s = SIGNALS.sample(t)
    return np.all((q > s.pos_lo) & (q < s.pos_hi) & (dq > s.vel_lo) & (dq < s.vel_hi), axis=-1)


def _sim_time_at(probe, clock: float) -> float:
    """The simulator's sim time at ``clock`` (``time.time()``), from its own 1 Hz stats.

    Each stats message pairs ``sim_time`` with ``last_step_clock``, when that step was taken;
    between the last message before ``clock`` and the first after it, sim time is interpolated.
    Not from this probe's receive times or the newest state it holds: a probe starved under
    load held states 1.4 s old (load 4.5), and judged on them a recovery that took 0.75 s
    failed the 1 s goal (CI at 5937179: 0.7 s behind; 4 of 10 runs under two busy loops).
    """
    def bracket(p):
        st = [s for s in p.sim_stats if "last_step_clock" in s and not s.get("final")]
        after = [s for s in st if s["last_step_clock"] >= clock]
        before = [s for s in st if s["last_step_clock"] < clock]
        return (before[-1], after[0]) if after and before else None

    try:
        s0, s1 = probe.wait_for(bracket, 30.0, "simulator stats on both sides of the instant")
    except TimeoutError as exc:
        raise AssertionError(f"{exc}: clock {clock:.3f}, stats "
                             f"{[(s.get('last_step_clock'), s['sim_time']) for s in probe.snapshot('sim_stats')]}") from exc
    rate = (s1["sim_time"] - s0["sim_time"]) / (s1["last_step_clock"] - s0["last_step_clock"])
    return s0["sim_time"] + (clock - s0["last_step_clock"]) * rate


def _stall_and_check(system, **sim_params):  # noqa: F811
    # states only: no commands and diagnostics for a loaded test process to take
    probe = system.probe(commands=False)
    ctl = system.controller()
    system.sim(clock="realtime", wait_for_controller=START, **sim_params)
    # and a stats message of the simulator's before the stall, to map SIGCONT by: the probe's
    # stats reader matches in its own time (under load, after the first two 1 Hz messages)
    probe.wait_for(lambda p: p.states and p.states[-1][1] >= 1.5 and p.sim_stats, START + 10,
                   "1.5 s of sim time and a simulator stats message")
    ctl.send(signal.SIGSTOP)
    time.sleep(0.3)
    ctl.send(signal.SIGCONT)
    cont = time.time()
    t_cont = _sim_time_at(probe, cont)
    probe.wait_for(lambda p: p.states[-1][1] > t_cont + 2.0, 30.0, "2 s of states after SIGCONT")
    states = probe.snapshot("states")
    t = np.array([s[1] for s in states])
    inside = _inside(states)
    outside = t[(t >= t_cont) & ~inside]
    back = (outside.max() - t_cont) if outside.size else 0.0
    print(f"\nSIGCONT at sim t = {t_cont:.3f} s; back inside every bound {back:.3f} s after it")
    # back inside within 1 s after SIGCONT, and inside from then on (to the end of the window)
    late = t >= t_cont + 1.0
    assert late.any() and inside[late].all(), (
        f"{int((~inside[late]).sum())} of {int(late.sum())} states stepped 1 s or more after SIGCONT "
        f"(sim t {t_cont:.3f} s) are outside a bound; back inside {back:.3f} s after it")
    return ctl


def test_a_300_ms_controller_stall_is_recovered_within_1_s(system):  # noqa: F811
    ctl = _stall_and_check(system)
    assert ctl.stop() == 0
    assert "supervisor:" in ctl.log()


def test_the_holding_brake_on_a_stall_is_recovered_within_1_s(system):  # noqa: F811
    ctl = _stall_and_check(system, command_timeout_action="brake")
    assert ctl.stop() == 0


def test_a_foreign_joint_state_publisher_is_dropped_and_counted(system):  # noqa: F811
    probe = system.probe()
    ctl = system.controller()
    system.sim(clock="realtime", wait_for_controller=START)
    probe.wait_for(lambda p: p.states and p.states[-1][1] >= 1.0, START + 10, "1 s of sim time")
    # the second publisher must have matched the controller's reader (and the probe's own) before
    # it sends: a message written before the match is lost (CI at 5937179, loaded: the 0.6 s
    # were over before discovery, and the controller counted 0 foreign states)
    probe.wait_for_subscribers(probe.state_publisher(), count=2, timeout=START)
    # 0.6 s of a second publisher: stamps of 0, positions and velocities far out of bounds
    end = time.monotonic() + 0.6
    sent = 0
    while time.monotonic() < end:
        probe.send_state(0.0, [3.0, -3.0], [9.0, -9.0])
        sent += 1
        time.sleep(0.001)
    after = time.monotonic()
    st = probe.wait_for(lambda p: [s for s in p.controller_stats if s["_recv"] > after + 1.5], 20.0,
                        "controller stats after the foreign publisher")[-1]
    assert st["foreign"] > 0 and st["restarts"] == 0, st
    assert st["not_engaged"] == 0 and st["stale_events"] == 0, st
    assert st["supervisor"]["engagements"] == 1 and st["supervisor"]["recoveries"] == 0, st
    assert st["violations"] == 0, st
    followed = st["received"] - st["foreign"]
    assert st["stepped"] >= 0.995 * followed, st
    assert "from another publisher" in ctl.log()
    assert ctl.stop() == 0
