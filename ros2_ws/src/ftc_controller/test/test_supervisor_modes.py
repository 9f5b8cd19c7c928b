"""The supervisor's transitions (ftc_controller.supervisor): every mode change with its reason, hysteresis, counters."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ftc_controller.supervisor import (HOLDING, MODES, REASONS, RECOVERING, TRACKING, WAITING, Supervisor,
                                       SupervisorConfig)

R = {name: code for code, name in REASONS.items()}


def box(pos=(-1.0, 1.0), vel=(-2.0, 2.0), trk=(-10.0, 10.0), yd=0.0, n=2):
    """A sample-like object with constant bounds (two joints)."""
    full = lambda v: np.full(n, float(v))   # noqa: E731
    return SimpleNamespace(pos_lo=full(pos[0]), pos_hi=full(pos[1]), vel_lo=full(vel[0]), vel_hi=full(vel[1]),
                           trk_lo=full(trk[0]), trk_hi=full(trk[1]), yd=full(yd))


CFG = SupervisorConfig(exit_margin=0.01, enter_margin=0.05, dwell=0.002, gap_timeout=0.1, max_recoveries=1,
                       recovery_window=10.0, hold_time=0.5, lookahead=0.0)


def test_waiting_to_tracking_inside_and_counts():
    sup = Supervisor(CFG)
    assert int(sup.mode) == WAITING
    rec = sup.update(0.0, [0.0, 0.1], [0.0, 0.0], box())
    assert int(rec.mode) == TRACKING and int(rec.reason) == R["engaged"] and bool(rec.engage)
    assert sup.transitions[R["engaged"]] == 1 and int(sup.engagements) == 1
    rec = sup.update(0.001, [0.0, 0.1], [0.0, 0.0], box())
    assert int(rec.reason) == 0 and not bool(rec.engage)
    s = sup.summary()
    assert s["modes"]["tracking"]["steps"] == 2 and s["engagements"] == 1 and s["recoveries"] == 0


def test_start_outside_recovers_then_back_inside_with_dwell():
    sup = Supervisor(CFG)
    rec = sup.update(0.0, [1.5, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["start_outside"]
    assert "joint 1 position" in str(sup.events[-1])
    # inside with the enter margin: the dwell must pass first
    rec = sup.update(0.001, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == RECOVERING and int(rec.reason) == 0
    rec = sup.update(0.002, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == RECOVERING
    rec = sup.update(0.003, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == TRACKING and int(rec.reason) == R["back_inside"] and bool(rec.engage)
    assert int(sup.recoveries) == 1


def test_hysteresis_between_exit_and_enter_margin():
    sup = Supervisor(CFG)
    sup.update(0.0, [0.0, 0.0], [0.0, 0.0], box())
    # margin 0.03 of the width: above exit (0.01): stays tracking
    rec = sup.update(0.001, [1.0 - 0.06, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == TRACKING
    rec = sup.update(0.002, [1.0 - 0.01, 0.0], [0.0, 0.0], box())      # margin 0.005 < 0.01
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["position_bound"]
    # back at margin 0.03 (> exit, < enter 0.05): still recovering
    for k in range(5):
        rec = sup.update(0.003 + k * 0.001, [1.0 - 0.06, 0.0], [0.0, 0.0], box())
        assert int(rec.mode) == RECOVERING
    rec = sup.update(0.01, [0.0, 0.0], [0.0, 0.0], box())
    rec = sup.update(0.013, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == TRACKING and int(rec.reason) == R["back_inside"]


def test_velocity_bound_and_outside_velocity():
    sup = Supervisor(CFG)
    sup.update(0.0, [0.0, 0.0], [0.0, 0.0], box())
    rec = sup.update(0.001, [0.0, 0.0], [0.0, 2.5], box())
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["velocity_bound"]
    assert "joint 2 velocity" in sup.events[-1].detail


def test_time_gap_reengages_inside_and_recovers_outside():
    sup = Supervisor(CFG)
    sup.update(0.0, [0.0, 0.0], [0.0, 0.0], box())
    rec = sup.update(0.05, [0.0, 0.0], [0.0, 0.0], box())          # 50 ms: no transition
    assert int(rec.reason) == 0
    rec = sup.update(0.3, [0.0, 0.0], [0.0, 0.0], box())           # 250 ms gap, inside
    assert int(rec.mode) == TRACKING and int(rec.reason) == R["gap_reengaged"] and bool(rec.engage)
    rec = sup.update(0.7, [0.97, 0.0], [0.0, 0.0], box())          # gap, within enter margin
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["time_gap"]
    # the outage is counted in no mode
    assert sup.summary()["modes"]["tracking"]["time_s"] == pytest.approx(0.05)


def test_funnel_left_reengages():
    sup = Supervisor(CFG)
    sup.update(0.0, [0.0, 0.0], [0.0, 0.0], box(trk=(-0.5, 0.5)))
    rec = sup.update(0.001, [0.5, 0.0], [0.0, 0.0], box(trk=(-0.5, 0.5)))   # e1 = 2 ln 3 > 0.5
    assert int(rec.mode) == TRACKING and int(rec.reason) == R["funnel_left"] and bool(rec.engage)


def test_nonfinite_and_invalid_bounds_hold_then_release():
    sup = Supervisor(CFG)
    sup.update(0.0, [0.0, 0.0], [0.0, 0.0], box())
    rec = sup.update(0.001, [math.nan, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == HOLDING and int(rec.reason) == R["nonfinite_state"]
    rec = sup.update(0.002, [math.nan, 0.0], [0.0, 0.0], box())
    assert int(rec.reason) == 0                                            # no repeated transition
    rec = sup.update(0.003, [0.0, 0.0], [0.0, 0.0], box(pos=(1.0, -1.0)))
    assert int(rec.mode) == HOLDING and int(rec.reason) == R["bounds_invalid"]
    rec = sup.update(0.004, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["hold_released"]


def test_recovery_budget_holds_for_hold_time():
    sup = Supervisor(CFG)                                   # max_recoveries = 1
    t = 0.0
    sup.update(t, [0.0, 0.0], [0.0, 0.0], box())
    for _ in range(2):
        t += 0.001
        rec = sup.update(t, [0.995, 0.0], [0.0, 0.0], box())
        assert int(rec.mode) == RECOVERING
        for _ in range(4):
            t += 0.001
            rec = sup.update(t, [0.0, 0.0], [0.0, 0.0], box())
    # second hand-over exceeds the budget: holding
    assert int(rec.mode) == HOLDING and int(sup.events[-1].reason) == R["recovery_budget"]
    t += 0.2
    rec = sup.update(t, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == HOLDING
    t += 0.4
    rec = sup.update(t, [0.0, 0.0], [0.0, 0.0], box())
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["hold_released"]
    assert sup.summary()["recoveries"] == 3


def test_batched_rows_are_independent_and_inactive_rows_frozen():
    sup = Supervisor(CFG, shape=(3,))
    q = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    rec = sup.update(0.0, q, np.zeros((3, 2)), box(), active=[True, True, False])
    assert rec.mode.tolist() == [TRACKING, RECOVERING, WAITING]
    assert rec.reason.tolist() == [R["engaged"], R["start_outside"], 0]
    assert sup.summary()["transitions"] == {"engaged": 1, "start_outside": 1}
    assert [e.index for e in sup.events] == [(0,), (1,)]


def test_config_checked():
    with pytest.raises(ValueError, match="enter_margin"):
        SupervisorConfig(exit_margin=0.1, enter_margin=0.05)
    assert set(MODES) == {0, 1, 2, 3}


def test_supervisor_and_its_core_modules_import_no_ros():
    import subprocess
    import sys
    mods = ("ftc_controller.supervisor", "ftc_controller.core.recovery", "ftc_controller.core.funnel",
            "ftc_controller.core.supervised")
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            "print(sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'pybullet', 'rclpy_message')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_lookahead_leaves_the_law_before_the_band_is_crossed():
    cfg = SupervisorConfig(exit_margin=0.01, enter_margin=0.05, dwell=0.002, lookahead=2.0)
    sup = Supervisor(cfg)
    sup.update(0.0, [0.0, 0.0], [1.0, 0.0], box())               # velocity bounds (-2, 2): width 4
    rec = sup.update(0.001, [0.0, 0.0], [1.2, 0.0], box())       # margin 0.2; two states on 1.6: 0.1
    assert int(rec.mode) == TRACKING
    rec = sup.update(0.002, [0.0, 0.0], [1.7, 0.0], box())       # margin 0.075; two states on 2.7: out
    assert int(rec.mode) == RECOVERING and int(rec.reason) == R["velocity_bound"]
    assert "margin 0.075" in sup.events[-1].detail
