"""The arm_sim node in a real process, driven by a peer node in this process.

Lockstep runs make the counts exact (each state waits for its answer); realtime
runs only assert generous timing (the machine is shared: speed goals are
benchmarks, studies.bench.simulator).
"""

import math
import signal
import time

import numpy as np
import pytest

from arm_sim.params import PAPER_DISTURBANCE
from arm_sim.sim import Sim
from arm_scenario.model import ArmModel
from arm_scenario.signals import VectorSignal

pytestmark = pytest.mark.ros

Q0, DQ0 = (0.2, 0.1), (0.4, 0.5)


def _pd(rec):
    """A deterministic scripted controller: PD towards (0.5, -0.3) plus a constant."""
    _, t, q, dq, _ = rec
    return [[30.0 * (0.5 - q[0]) - 5.0 * dq[0] + 20.0, 10.0 * (-0.3 - q[1]) - 2.0 * dq[1] + 4.0]]


def _lockstep_run(sim_process, peer_factory, answer, duration, **params):
    n = int(round(duration * 1000)) + 1

    def answer_but_the_last(rec):
        # the last state is answered by no one in a real run either; answering it would race
        # the node's shutdown and make the command count 1 off at random
        return [] if int(round(rec[1] * 1000)) >= n - 1 else answer(rec)

    peer = peer_factory(answer_but_the_last)
    sim = sim_process(clock="lockstep", duration=duration, **params)
    peer.wait_for_sim()
    rc = sim.wait(timeout=60.0)
    assert rc == 0, sim.log()
    peer.wait_for(lambda p: len(p.states) >= n, 5.0, f"{n} states")
    peer.wait_for(lambda p: any(s["final"] for s in p.stats), 5.0, "the final stats message")
    return peer, sim


def test_lockstep_runs_are_identical_and_replay_in_a_local_sim(sim_process, peer_factory):
    runs = []
    for _ in range(2):
        peer, sim = _lockstep_run(sim_process, peer_factory, _pd, 0.5)
        stats = sim.stats()
        assert stats["steps"] == 500 and stats["lockstep_timeouts"] == 0, stats
        assert stats["commands"] == 500 and stats["dropped"] == 0
        runs.append(peer.states)
        peer.close()
    (a, b) = [np.array([s[2] for s in r]) for r in runs]
    assert a.shape == (501, 2)
    np.testing.assert_array_equal(a, b)  # bitwise: lockstep is deterministic
    # stamps are k * dt and state 0 is the initial state with effort 0
    t = np.array([s[1] for s in runs[0]])
    np.testing.assert_allclose(t, np.arange(501) * 1e-3, atol=1e-12)
    assert runs[0][0][2:] == (Q0, DQ0, (0.0, 0.0))
    # replay: state k+1 = step(effort_{k+1} + d(t_k)) from state k, so the reported effort is
    # the command without the disturbance, and d is taken at the start of the step
    d = VectorSignal.from_spec(list(PAPER_DISTURBANCE), 2, key="disturbance")
    with Sim(ArmModel()) as local:
        local.reset(Q0, DQ0)
        for k in range(1, 501):
            effort = np.array(runs[0][k][4])
            np.testing.assert_allclose(effort, _pd(runs[0][k - 1])[0], rtol=1e-12)
            q, _ = local.step(effort + d.value((k - 1) * 1e-3))
            np.testing.assert_array_equal(q, runs[0][k][2])


def test_bad_commands_are_dropped_and_counted(sim_process, peer_factory):
    bad = {5: [[float("nan"), 1.0], [1.0], [1.0, 2.0, 3.0]], 7: [[float("inf"), 0.0]]}

    def answer(rec):
        k = int(round(rec[1] * 1000))
        return bad.get(k, []) + [[1.0, 0.5]]

    peer, sim = _lockstep_run(sim_process, peer_factory, answer, 0.02)
    stats = sim.stats()
    # every bad one dropped (lockstep waits past them for the valid answer), all counted
    assert stats["dropped_nonfinite"] == 2 and stats["dropped_length"] == 2, stats
    assert stats["dropped"] == 4 and stats["commands"] == 20 and stats["steps"] == 20
    assert all(s[4] == (1.0, 0.5) for s in peer.states[1:])
    # the same counters went out on /arm_sim/stats at shutdown
    final = [s for s in peer.stats if s["final"]][-1]
    assert final["dropped"] == 4 and final["steps"] == 20
    assert "dropping command" in sim.log()


def test_commands_are_clipped_to_the_torque_limit(sim_process, peer_factory):
    peer, sim = _lockstep_run(sim_process, peer_factory, lambda rec: [[100.0, -100.0]], 0.05,
                              torque_limit=[60.0, 30.0])
    assert all(s[4] == (60.0, -30.0) for s in peer.states[1:])
    stats = sim.stats()
    assert stats["saturated"] == 50 and stats["saturated_by_joint"] == [50, 50], stats


def test_lockstep_steps_with_the_held_command_after_lockstep_timeout(sim_process, peer_factory):
    # the peer answers only state 0: every later step waits lockstep_timeout, then holds
    # the command; command_timeout 0 so that it stays held
    peer, sim = _lockstep_run(sim_process, peer_factory,
                              lambda rec: [[2.0, 1.0]] if rec[1] == 0.0 else [], 0.005,
                              lockstep_timeout=0.05, command_timeout=0.0)
    stats = sim.stats()
    assert stats["lockstep_timeouts"] == 4 and stats["steps"] == 5, stats
    assert all(s[4] == (2.0, 1.0) for s in peer.states[1:])


def test_command_timeout_applies_zero_torque(sim_process, peer_factory):
    peer = peer_factory()
    sim = sim_process(clock="realtime", command_timeout=0.2, wait_for_controller=10.0)
    peer.wait_for_sim()
    peer.wait_for(lambda p: p.states, 20.0, "the first state")
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        peer.publish([2.0, 1.0])
        time.sleep(0.01)
    last_command = time.monotonic()
    time.sleep(0.8)
    assert sim.stop(signal.SIGTERM) == 0, sim.log()  # SIGTERM: a clean exit too
    with peer.lock:
        states = sorted(peer.states, key=lambda s: s[1])       # by stamp: the simulator's own order
    held = [s for s in states if s[4] == (2.0, 1.0)]
    assert len(held) > 100  # the command was applied while it came
    # after the last step that applied the command, zero torque and nothing else: judged on the
    # states' stamps (sim time), not on when this process received them (a starved test process
    # received states published before the timeout later than last_command + 0.5 s)
    after = states[states.index(held[-1]) + 1:]
    assert after and all(s[4] == (0.0, 0.0) for s in after)
    # the timeout ran out in sim time: the zero-torque steps cover at least the 0.8 s waited
    # here less the 0.2 s timeout, less what the peer had not received when it was stopped
    assert after[-1][1] - after[0][1] > 0.3
    stats = sim.stats()
    assert stats["timeout_episodes"] >= 1 and stats["timed_out_steps"] > 0, stats
    assert stats["final"] is True
    assert "applying zero torque" in sim.log()


def test_realtime_clock_paces_at_the_rate_and_publishes_clock(sim_process, peer_factory):
    peer = peer_factory()
    # the peer is a controller to the simulator (it writes commands, reads states): state 0 waits
    # until the peer's readers matched. With wait_for_controller=0 the 3 s run could be over before
    # a starved peer matched (CI at 5937179: no state and no /clock at all reached it)
    sim = sim_process(clock="realtime", duration=3.0, wait_for_controller=30.0)
    assert sim.wait(timeout=90.0) == 0, sim.log()
    stats = sim.stats()
    print(f"\nrealtime 3 s: {stats['rate_hz']:.1f} Hz, late {stats['late_pct']:.2f} %, "
          f"max late {stats['max_late_us']:.0f} us")
    assert stats["steps"] == 3000 and stats["sim_time"] == pytest.approx(3.0)
    # paced by the wall clock: never ahead of real time (how close to 1000 Hz it keeps is a
    # benchmark figure, scripts/bench.py, not an assertion)
    assert stats["wall_time"] >= 3.0 - 0.002 and stats["realtime_factor"] <= 1.001
    # every state and /clock tick was delivered to the peer's deep reliable queue before the
    # simulator ended (it waits for the acknowledgements); a loaded peer takes them later
    peer.wait_for(lambda p: p.states and p.clock and p.states[-1][1] >= 3.0 and max(p.clock) >= 3.0,
                  30.0, "the last state and /clock tick")
    with peer.lock:
        stamps = [s[1] for s in peer.states]
        clock = list(peer.clock)
    assert stamps and clock
    # every stamp (and /clock) is a whole number of 1 ms steps, increasing
    assert all(abs(t * 1000 - round(t * 1000)) < 1e-6 for t in stamps + clock)
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert math.isclose(max(clock), 3.0) and math.isclose(max(stamps), 3.0)


def test_reset_service_restores_the_initial_state(sim_process, peer_factory):
    peer = peer_factory()
    sim = sim_process(clock="realtime", wait_for_controller=0.0)
    peer.wait_for(lambda p: len(p.states) > 300, 30.0, "300 states")
    before = peer.wait_for(lambda p: p.stats and p.stats[-1], 5.0, "a stats message")
    assert before["steps"] > 0
    t_call = time.monotonic()
    response = peer.reset()
    assert response.success and "initial.q" in response.message
    after = peer.wait_for(lambda p: [s for s in p.states if s[0] >= t_call and s[1] == 0.0],
                          5.0, "state 0 after the reset")
    assert after[0][2:4] == (Q0, DQ0)
    peer.wait_for(lambda p: p.states[-1][0] > after[0][0] + 0.2, 5.0, "states after the reset")
    assert sim.stop(signal.SIGINT) == 0, sim.log()
    stats = sim.stats()
    assert stats["resets"] == 1
    # counters restarted at the reset: fewer steps than the time since start
    t_since_reset = time.monotonic() - t_call
    assert stats["steps"] <= t_since_reset * 1000 + 50


def test_bad_parameter_exits_2_naming_it(sim_process):
    sim = sim_process(clock="fast", **{"initial.q": [1.0]})
    assert sim.wait(timeout=60.0) == 2
    log = sim.log()
    assert "clock: must be one of" in log and "initial.q: needs 2 values" in log
    assert "Traceback" not in log


def test_bad_expression_or_missing_display_exits_2_naming_it(sim_process, ros_env):
    sim = sim_process(disturbance=["sin(t", "0"])
    assert sim.wait(timeout=60.0) == 2
    assert "disturbance[0]: missing ')'" in sim.log() and "Traceback" not in sim.log()
    ros_env.pop("DISPLAY", None)  # the fixture's env is the child's env
    sim = sim_process(gui=True)
    assert sim.wait(timeout=60.0) == 2
    assert "gui: pybullet's GUI needs an X display" in sim.log()


def test_non_finite_disturbance_is_skipped_and_counted(sim_process, peer_factory):
    # 1/(t - 0.002) is inf at t = 2 ms (IEEE: the grammar evaluates to inf, never raises)
    peer, sim = _lockstep_run(sim_process, peer_factory, lambda rec: [[0.0, 0.0]], 0.005,
                              disturbance=["1/(t - 0.002)", "0"])
    assert sim.stats()["disturbance_nonfinite"] == 1, sim.stats()
    assert all(math.isfinite(x) for s in peer.states for x in s[2] + s[3])


def test_wait_for_start_holds_the_run_until_the_start_service(sim_process, peer_factory):
    peer = peer_factory()
    sim = sim_process(clock="realtime", wait_for_start=True, duration=0.3)
    peer.wait_for_sim()
    time.sleep(1.0)
    with peer.lock:
        assert not peer.states  # nothing before the start signal
    first = peer.call("start")
    assert first.success, first.message
    assert not peer.call("start").success  # a second start is refused
    assert sim.wait(timeout=30.0) == 0, sim.log()
    peer.wait_for(lambda p: p.states and p.states[-1][1] >= 0.3 - 1e-9, 5.0, "the last state")
    assert min(s[1] for s in peer.states) < 0.05  # the run began at sim time 0
    # the peer never answers state 0: the realtime clock started anyway after a bounded wait
    assert "no answer to state 0" in sim.log(), sim.log()
