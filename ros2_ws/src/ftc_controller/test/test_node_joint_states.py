"""The controller node in a real process: steps, bad input, engagement, staleness, shutdown.

Each test starts ``python -m ftc_controller.node`` in the ``ros_env`` domain and
talks to it from a probe node in the test process (its own rclpy Context).
"""

import os
import signal

import numpy as np
import pytest

from ftc_controller.core.law import init_state, step
from ftc_controller.settings import settings_from_defaults
from ftc_controller.testing import ControllerProcess, Probe
from ftc_msgs_py.layouts import DIAGNOSTIC_FIELDS, FLAGS

pytestmark = pytest.mark.ros

Q0, DQ0 = np.array([0.2, 0.1]), np.array([0.4, 0.5])   # the paper's initial state (Section 4)
STALE = 0.4


@pytest.fixture
def running(ros_env, tmp_path):
    # the law alone (supervisor.enabled false): these tests compare the node's message path with
    # core.law.step on hand-made states; the supervised node is tests/test_supervised_faults.py's
    proc = ControllerProcess(ros_env, params={"stale_timeout": STALE, "supervisor.enabled": False},
                             log_path=tmp_path / "controller.log")
    probe = Probe(ros_env)
    try:
        assert probe.wait_for_controller(30.0), f"controller did not come up:\n{proc.output()}"
        yield proc, probe
    finally:
        probe.close()
        proc.stop()


def _cmds(probe):
    return len(probe.commands)


def _reference_steps(states, **overrides):
    """The core law run on the same inputs as the node: [(tau, diag), ...] (fresh init first)."""
    cfg = settings_from_defaults(stale_timeout=STALE, **overrides)
    out, st = [], None
    for t, q, dq in states:
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        if st is None:
            st = init_state(t, q, dq, cfg.law)
        # the probe reports zero applied torque (Probe.state_msg); robust_1khz reads it
        tau, st, diag = step(t, q, dq, st, cfg.law, applied=[0.0, 0.0])
        out.append((np.clip(tau, -cfg.torque_limit, cfg.torque_limit), diag))
    return out


def test_node_step_equals_core_law_step(running):
    proc, probe = running
    states = [(0.0, Q0, DQ0), (0.001, Q0 + 0.0004, DQ0 - 0.002), (0.002, Q0 + 0.0008, DQ0 - 0.003)]
    got = []
    for t, q, dq in states:
        assert probe.send_and_wait(t, q, dq), proc.output()
        got.append((probe.commands[-1][1], probe.diag_at(t)))
    ref = _reference_steps(states)
    for (cmd, diag), (tau, rdiag) in zip(got, ref):
        # same code on the same float64 inputs, carried exactly by the messages
        np.testing.assert_allclose(cmd, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(diag["tau"], tau, rtol=1e-12, atol=1e-12)
        for name in ("e1", "eps_e", "e2", "v1", "v2", "a", "a_d", "D_hat", "Wphi", "tau_cmd",
                     "zeta1", "zeta2", "yd", "pos_lo", "vel_hi", "trk_hi"):
            np.testing.assert_allclose(diag[name], rdiag[name], rtol=1e-12, atol=1e-12,
                                       err_msg=name)
        assert int(diag["flags"][0]) & FLAGS["engaged"]
    assert set(got[0][1]) == {name for name, _, _ in DIAGNOSTIC_FIELDS}  # every field labelled


def test_joints_matched_by_name_in_any_order(running):
    proc, probe = running
    assert probe.send_and_wait(0.0, Q0, DQ0)
    assert probe.send_and_wait(0.001, Q0[::-1], DQ0[::-1], names_=("joint2", "joint1"))
    ref = _reference_steps([(0.0, Q0, DQ0), (0.001, Q0, DQ0)])
    np.testing.assert_allclose(probe.commands[-1][1], ref[1][0], rtol=1e-12, atol=1e-12)


def test_bad_joint_states_are_dropped_counted_and_node_stays_alive(running):
    proc, probe = running
    assert probe.send_and_wait(0.0, Q0, DQ0)
    assert probe.send_and_wait(0.002, Q0, DQ0)
    before = _cmds(probe)
    nan, inf = float("nan"), float("inf")
    bad = [
        dict(t=0.003, q=[nan, 0.1], dq=DQ0),                                   # non_finite
        dict(t=0.003, q=Q0, dq=[0.4, inf]),                                    # non_finite
        dict(t=0.003, q=[0.2], dq=[0.4], names_=("joint1", "joint2")),         # wrong_length
        dict(t=0.003, q=Q0, dq=DQ0, names_=("joint1", "jointX")),              # missing first
        dict(t=0.003, q=[0.2, 0.1, 0.0], dq=[0.4, 0.5, 0.0],
             names_=("joint1", "joint2", "joint3")),                           # unknown_joint
        dict(t=0.003, q=Q0, dq=DQ0, names_=("joint1", "joint1")),              # duplicated
        dict(t=0.003, q=[0.2], dq=[0.4], names_=("joint1",)),                  # missing_joint
        dict(t=0.001, q=Q0, dq=DQ0),                                           # time_backwards
        dict(t=0.002, q=Q0, dq=DQ0),                                           # repeated_stamp
    ]
    for b in bad:
        t, q, dq = b.pop("t"), b.pop("q"), b.pop("dq")
        probe.send(t, q, dq, **b)
        # spaced: the controller answers only the newest good state of its queue
        # (qos.drained_profile); a burst of good states would count only its last
        probe.spin_for(0.02)  # 9 x 20 ms stays well inside STALE (0.4 s)
    probe.spin_for(0.5)
    assert _cmds(probe) == before, "a bad JointState was answered with a command"
    assert probe.send_and_wait(0.003, Q0, DQ0), "the node stopped answering good states"
    assert _cmds(probe) == before + 1
    stats = probe.latest_stats(timeout=3.0)
    d = stats["dropped"]
    assert d["non_finite"] == 2 and d["wrong_length"] == 1 and d["duplicated_joint"] == 1
    assert d["missing_joint"] == 2 and d["unknown_joint"] == 1
    assert d["time_backwards"] == 1 and d["repeated_stamp"] == 1
    assert stats["dropped_total"] == 9 and stats["received"] == 12 and stats["stepped"] == 3
    assert proc.alive()
    out = proc.output()
    assert "dropping a JointState" in out and "non-finite" in out


def test_not_engaged_outside_position_bound_then_engages_inside(running):
    proc, probe = running
    # position upper bound at t = 0 is 0.45 + 0.1 sin(0) = 0.45 rad (scenarios/paper.yaml)
    assert probe.send_and_wait(0.0, [0.7, 0.1], DQ0)
    assert probe.send_and_wait(0.001, [0.7, 0.1], DQ0)
    probe.spin_for(0.2)
    assert _cmds(probe) == 0
    diag = probe.diag_at(0.001)
    assert int(diag["flags"][0]) == FLAGS["outside_bounds"]
    assert np.isnan(diag["tau"]).all() and diag["q"][0] == 0.7
    stats = probe.latest_stats(timeout=3.0)
    assert stats["not_engaged"] == 2 and stats["engaged"] is False and stats["stepped"] == 0
    assert "not engaged" in proc.output() and "joint1 position 0.7" in proc.output()
    assert probe.send_and_wait(0.002, Q0, DQ0)
    probe.spin_for(0.1)
    assert _cmds(probe) == 1
    ref = _reference_steps([(0.002, Q0, DQ0)])      # the law starts at the first state inside
    np.testing.assert_allclose(probe.commands[-1][1], ref[0][0], rtol=1e-12, atol=1e-12)


def test_stale_input_stops_commands_and_reengages_with_reset_estimates(running):
    proc, probe = running
    states = [(k * 0.001, Q0 + 0.0004 * k, DQ0) for k in range(20)]
    for t, q, dq in states:
        assert probe.send_and_wait(t, q, dq)
    assert probe.diag_at(states[-1][0])["w_norm"][0] > 0          # the weights have learnt
    n = _cmds(probe)
    probe.spin_for(STALE + 0.6)
    assert _cmds(probe) == n
    stats = probe.latest_stats(timeout=3.0)
    assert stats["stale_events"] == 1 and stats["engaged"] is False
    assert "stale" in proc.output()
    # a later state re-initialises: W_hat = 0, zeta = 0, a_d = a(t), as a fresh start
    t1, q1, dq1 = 5.0, Q0, DQ0
    assert probe.send_and_wait(t1, q1, dq1)
    probe.spin_for(0.05)
    assert _cmds(probe) == n + 1
    diag = probe.diag_at(t1)
    assert diag["w_norm"][0] == 0.0 and np.all(diag["zeta1"] == 0) and np.all(diag["zeta2"] == 0)
    ref = _reference_steps([(t1, q1, dq1)])
    np.testing.assert_allclose(probe.commands[-1][1], ref[0][0], rtol=1e-12, atol=1e-12)
    stats = probe.latest_stats(timeout=3.0)
    assert stats["engagements"] == 2 and stats["stepped"] == len(states) + 1


def test_sigterm_publishes_final_stats_and_exits_cleanly(running):
    proc, probe = running
    assert probe.send_and_wait(0.0, Q0, DQ0)
    proc.proc.send_signal(signal.SIGTERM)
    assert probe.wait_for(lambda: any(s.get("final") for s in probe.stats), 10.0), proc.output()
    final = [s for s in probe.stats if s.get("final")][-1]
    assert final["stepped"] == 1 and final["step_us"]["n"] == 1
    code, out = proc.stop()
    assert code == 0, out
    assert "SIGTERM: stopping" in out


def test_sigint_exits_cleanly(running):
    proc, probe = running
    code, out = proc.stop(signal.SIGINT)
    assert code == 0, out
    assert "Traceback" not in out


def test_foreign_states_queued_behind_the_followed_one_do_not_evict_it(running):
    """Issue 15: ``JointState`` has no key, so every writer of ``/joint_states`` shares the
    controller's KEEP_LAST slots; at depth 1 a foreign message that came before the take
    evicted the followed source's state. The controller is stopped while one state of the
    followed source and three foreign ones arrive (``Probe.state_msg``'s ``frame_id`` is the
    source id): on waking it must answer the followed state and refuse the three."""
    proc, probe = running
    assert probe.send_and_wait(0.0, Q0, DQ0), "no answer to the first state"
    before = probe.latest_stats()["foreign"]
    os.kill(proc.proc.pid, signal.SIGSTOP)
    try:
        probe.send(0.001, Q0 + 0.0004, DQ0 - 0.002)
        for k in range(3):
            probe.send(5.0 + k, Q0, DQ0, frame_id="another_publisher/1/0")
        probe.spin_for(0.1)           # well inside STALE: the followed source is not gone
    finally:
        os.kill(proc.proc.pid, signal.SIGCONT)
    assert probe.wait_for(lambda: probe.diag_at(0.001) is not None, 5.0), (
        "the followed state was evicted by the foreign ones:\n" + proc.output()[-2000:])
    stats = probe.wait_for(lambda: probe.stats and probe.stats[-1]["foreign"] >= before + 3, 5.0)
    assert stats and probe.stats[-1]["foreign"] == before + 3, probe.stats[-1]
    assert not any(abs(float(d["t"][0]) - 5.0) < 3.5 for d in probe.diags), "a foreign state was answered"
    assert proc.alive()
