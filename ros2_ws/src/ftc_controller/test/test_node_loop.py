"""The node's per-state logic without ROS (ftc_controller.loop): engage, drop, stale, saturate."""

import numpy as np
import pytest

from ftc_controller.core.law import init_state, step
from ftc_controller.loop import DROPPED, NOT_ENGAGED, RESTART_JUMP_S, STEPPED, ControlLoop
from ftc_controller.settings import build_settings, settings_from_defaults
from ftc_msgs_py.layouts import DIAGNOSTICS, FLAGS

Q0, DQ0 = np.array([0.2, 0.1]), np.array([0.4, 0.5])   # the paper's initial state (Section 4)


#: the law alone, without the supervisor (the behaviour before issue 15; test_loop_supervised.py has it)
LAW_ALONE = {"supervisor.enabled": False}


def _loop(**overrides):
    return ControlLoop(settings_from_defaults(**overrides))


def _diag(loop):
    return DIAGNOSTICS.unpack(loop.diag)


def test_engages_at_first_state_inside_and_steps_like_the_core():
    loop = _loop()
    assert loop.on_state(0.0, Q0, DQ0, now=0.0) == STEPPED
    cfg = loop.settings.law
    tau, _, d = step(0.0, Q0, DQ0, init_state(0.0, Q0, DQ0, cfg), cfg)
    np.testing.assert_array_equal(loop.tau, tau)           # same code, same inputs: exact
    np.testing.assert_array_equal(_diag(loop)["e1"], d["e1"])
    assert int(_diag(loop)["flags"][0]) == FLAGS["engaged"]
    assert loop.counters["engagements"] == 1


def test_outside_position_bound_does_not_engage_and_names_the_joint():
    loop = _loop(**LAW_ALONE)
    # velocity upper bound at t = 0: 1 - 0.5 sin(0) = 1 rad/s (scenarios/paper.yaml)
    assert loop.on_state(0.0, Q0, np.array([0.4, 1.2]), now=0.0) == NOT_ENGAGED
    assert loop.outside.startswith("joint2 velocity 1.2 rad/s is not inside (")
    d = _diag(loop)
    assert int(d["flags"][0]) == FLAGS["outside_bounds"] and np.isnan(d["tau"]).all()
    assert d["vel_hi"][1] == pytest.approx(1.0) and loop.state is None
    assert loop.on_state(0.001, Q0, DQ0, now=0.001) == STEPPED
    assert loop.counters["not_engaged"] == 1 and loop.counters["stepped"] == 1


def test_stamps_that_do_not_advance_are_dropped_while_engaged():
    loop = _loop()
    assert loop.on_state(0.010, Q0, DQ0, now=0.0) == STEPPED
    assert loop.on_state(0.005, Q0, DQ0, now=0.001) == DROPPED
    assert loop.last_drop == "time_backwards"
    assert loop.on_state(0.010, Q0, DQ0, now=0.002) == DROPPED
    assert loop.last_drop == "repeated_stamp"
    assert loop.on_state(0.011, Q0, DQ0, now=0.003) == STEPPED
    assert loop.counters["dropped"]["time_backwards"] == 1
    assert loop.counters["dropped"]["repeated_stamp"] == 1


def test_stale_gap_disengages_and_the_next_state_reinitialises():
    loop = _loop(stale_timeout=0.5)
    for k in range(10):
        assert loop.on_state(k * 0.001, Q0, DQ0, now=k * 0.001) == STEPPED
    assert np.abs(loop.state.W_hat).sum() > 0
    assert not loop.check_stale(0.3)                     # within the timeout
    assert loop.check_stale(0.7) and loop.state is None  # went stale: once
    assert loop.gap == (pytest.approx(0.7 - 0.009), None)  # for the node to say (then None)
    loop.gap = None
    assert not loop.check_stale(0.9) and loop.gap is None
    # after a stale gap an earlier stamp is accepted (a restarted simulator starts at t = 0)
    assert loop.on_state(0.0, Q0, DQ0, now=5.0) == STEPPED
    d = _diag(loop)
    assert d["w_norm"][0] == 0.0 and np.all(d["zeta1"] == 0.0)
    assert loop.counters["stale_events"] == 1 and loop.counters["engagements"] == 2


def test_stale_gap_found_at_the_next_state_without_the_watch_timer():
    loop = _loop(stale_timeout=0.5)
    loop.on_state(0.0, Q0, DQ0, now=0.0)
    loop.on_state(0.001, Q0, DQ0, now=0.001)
    assert loop.on_state(0.002, Q0, DQ0, now=2.0) == STEPPED
    assert loop.counters["stale_events"] == 1 and loop.counters["engagements"] == 2
    # kept for the node to say, with the state that found it: every counted episode is said
    assert loop.gap == (pytest.approx(1.999), 0.002)


def test_torque_saturated_at_the_limit_counted_and_flagged():
    loop = _loop(torque_limit=[1.0, 0.5])
    assert loop.on_state(0.0, Q0, DQ0, now=0.0) == STEPPED
    d = _diag(loop)
    assert np.all(np.abs(d["tau_cmd"]) > [1.0, 0.5])      # the law asks for more (about -21, -6)
    np.testing.assert_array_equal(loop.tau, np.sign(d["tau_cmd"]) * [1.0, 0.5])
    assert int(d["flags"][0]) & FLAGS["saturated"] and loop.counters["saturations"] == 1


def test_violation_while_engaged_keeps_stepping_floored_and_counted():
    loop = _loop(**LAW_ALONE)
    assert loop.on_state(0.0, Q0, DQ0, now=0.0) == STEPPED
    # position upper bound at t = 0.001 is about 0.45: 0.6 is outside
    assert loop.on_state(0.001, np.array([0.6, 0.1]), DQ0, now=0.001) == STEPPED
    assert loop.violation.startswith("joint1 position 0.6 rad")
    d = _diag(loop)
    assert int(d["flags"][0]) & FLAGS["margin_floored"] and int(d["flags"][0]) & FLAGS["engaged"]
    assert np.all(np.isfinite(loop.tau))
    assert loop.counters["violations"] == 1 and loop.counters["floors"] == 1
    assert loop.on_state(0.002, Q0, DQ0, now=0.002) == STEPPED and loop.violation is None


def test_new_settings_apply_at_the_next_step_and_rbf_change_resets_weights():
    loop = _loop()
    for k in range(3):
        loop.on_state(k * 0.001, Q0, DQ0, now=k * 0.001)
    state_before = loop.state
    values = dict(loop.settings.values)
    values["k2"] = 7.0
    tuned = build_settings(values, previous=loop.settings)
    assert loop.set_settings(tuned) is False               # same layout: no reset
    loop.on_state(0.003, Q0, DQ0, now=0.003)
    tau, _, _ = step(0.003, Q0, DQ0, state_before, tuned.law)
    np.testing.assert_array_equal(loop.tau, np.clip(tau, -tuned.torque_limit, tuned.torque_limit))
    values["rbf.grid"] = [2, 2, 2, 2]
    assert loop.set_settings(build_settings(values, previous=tuned)) is True
    loop.on_state(0.004, Q0, DQ0, now=0.004)
    assert _diag(loop)["w_norm"][0] == 0.0 and loop.state.W_hat.shape == (16, 2)
    assert loop.counters["rbf_resets"] == 1


def test_period_mismatch_and_step_time_statistics():
    loop = _loop()
    loop.on_state(0.0, Q0, DQ0, now=0.0)
    loop.on_state(0.001, Q0, DQ0, now=0.001)
    loop.on_state(0.005, Q0, DQ0, now=0.002)               # 4 ms where 1 ms is expected
    s = loop.stats()
    assert s["period_mismatch"] == 1 and s["step_us"]["n"] == 3
    assert 0 < s["step_us"]["p50"] <= s["step_us"]["p99"] <= s["step_us"]["max"]
    assert s["engaged"] is True and s["dropped_total"] == 0


def test_reported_effort_reaches_the_observer_and_a_bad_one_is_ignored():
    # robust_1khz (the default) has applied_torque: the effort of a state is the torque the plant
    # applied over the last step; equal to the loop's own torque it changes nothing
    runs = {}
    for name, effort in (("own", "own"), ("none", None), ("other", [0.0, 0.0]), ("bad", [float("nan"), 1.0])):
        loop = _loop()
        assert loop.on_state(0.0, np.array([0.2, 0.1]), np.array([0.0, 0.0]), 0.0) == STEPPED
        reported = loop.tau.tolist() if effort == "own" else effort
        assert loop.on_state(0.001, np.array([0.2, 0.1]), np.array([0.0, 0.0]), 0.001,
                             effort=reported) == STEPPED
        runs[name] = (_diag(loop)["D_hat"].tolist(), loop.counters["effort_ignored"])
    assert runs["own"] == runs["none"] == runs["bad"][:1] + (0,)
    assert runs["bad"][1] == 1
    assert runs["other"][0] != runs["own"][0]


def test_step_time_percentiles_from_the_histogram_agree_with_numpy_to_a_microsecond():
    loop = _loop()
    assert loop.step_time_stats() == {"p50": None, "p99": None, "max": None, "n": 0}
    times = np.random.default_rng(2).lognormal(np.log(45.0), 0.6, 50_000)
    for us in times:
        loop.record_time(float(us))
    loop.record_time(1.0)
    loop.set_last_time(float(times[0]))        # replaces the last one: the count stays
    ref = np.append(times, times[0])
    s = loop.step_time_stats()
    assert s["n"] == ref.size and s["max"] == pytest.approx(ref.max(), abs=0.01)
    p50, p99 = np.percentile(ref, [50, 99])
    assert abs(s["p50"] - p50) <= 1.0 and abs(s["p99"] - p99) <= 1.0
    loop.record_time(3e6)                       # past the last bin: the max, not a wrong percentile
    assert loop.step_time_stats()["max"] == 3e6


def test_a_stamp_far_back_while_engaged_is_a_restart_answered_with_fresh_estimates():
    # the simulator's ~/reset starts again at t = 0 (arm_sim.node._on_reset); the loop must
    # answer it at once (the arm falls out of its bounds in tens of ms without torque), not
    # drop it as time_backwards until the input goes stale
    loop = _loop(stale_timeout=0.5)
    for k in range(200):
        assert loop.on_state(k * 0.001, Q0, DQ0, now=k * 0.001) == STEPPED
    assert np.abs(loop.state.W_hat).sum() > 0
    # a little back (a late or reordered message) is still dropped
    assert loop.on_state(0.199 - RESTART_JUMP_S / 2, Q0, DQ0, now=0.2) == DROPPED
    assert loop.last_drop == "time_backwards" and loop.restart is None
    assert loop.on_state(0.0, Q0, DQ0, now=0.201) == STEPPED
    assert loop.restart == (0.199, 0.0)
    d = _diag(loop)
    assert d["t"][0] == 0.0 and d["w_norm"][0] == 0.0 and np.all(d["zeta1"] == 0.0)
    assert loop.counters["restarts"] == 1 and loop.counters["engagements"] == 2
    assert loop.counters["dropped"]["time_backwards"] == 1 and loop.counters["stale_events"] == 0
    # and the new run goes on from there
    assert loop.on_state(0.001, Q0, DQ0, now=0.202) == STEPPED
