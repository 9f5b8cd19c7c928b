"""Supervised recovery on the running system (issue 15): a stalled controller, a foreign publisher, the brake.

Real processes (``studies.bench.procs``, ``ftc_runtime.child.ChildProcess``) in the test's
own ROS domain; a probe node in this process records the wire. The arm's state is judged
against the paper scenario's bounds at each state's own stamp (``arm_scenario``), the
windows after a fault on the probe's receive clock with the slack the goals give (1 s).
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


def _stall_and_check(system, **sim_params):  # noqa: F811
    probe = system.probe()
    ctl = system.controller()
    system.sim(clock="realtime", wait_for_controller=START, **sim_params)
    probe.wait_for(lambda p: p.states and p.states[-1][1] >= 1.5, START + 10, "1.5 s of sim time")
    ctl.send(signal.SIGSTOP)
    time.sleep(0.3)
    ctl.send(signal.SIGCONT)
    cont = time.monotonic()
    probe.wait_for(lambda p: p.states[-1][0] > cont + 2.0, 30.0, "2 s of states after SIGCONT")
    states = [s for s in probe.snapshot("states") if s[0] >= cont]
    inside = _inside(states)
    recv = np.array([s[0] for s in states])
    # back inside within 1 s after SIGCONT, and inside from then on (to the end of the window)
    late = recv >= cont + 1.0
    assert late.any() and inside[late].all(), (f"{int((~inside[late]).sum())} of {int(late.sum())} states "
                                               "outside a bound from 1 s after SIGCONT")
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
