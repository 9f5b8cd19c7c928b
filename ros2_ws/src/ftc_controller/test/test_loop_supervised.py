"""ControlLoop under the supervisor (issue 15): modes, reasons, re-planned funnel, recovery torque, source lock."""

import dataclasses
import math

import numpy as np

from arm_scenario.scenario import load_scenario
from ftc_controller.core.offline import plant_params, plant_period_floats
from ftc_controller.loop import DROPPED, STEPPED, ControlLoop
from ftc_controller.settings import settings_from_defaults
from ftc_controller.supervisor import HOLDING, RECOVERING, REASONS, TRACKING
from ftc_msgs_py.layouts import DIAGNOSTICS, FLAGS

R = {name: code for code, name in REASONS.items()}
Q0, DQ0 = [0.2, 0.1], [0.4, 0.5]        # the paper's initial state (Section 4)


def _diag(loop):
    return DIAGNOSTICS.unpack(loop.diag)


def test_the_paper_start_tracks_with_the_configured_funnel():
    loop = ControlLoop(settings_from_defaults())
    assert loop.on_state(0.0, Q0, DQ0, now=0.0) == STEPPED
    d = _diag(loop)
    assert int(d["mode"][0]) == TRACKING and int(d["reason"][0]) == R["engaged"]
    assert int(d["flags"][0]) & FLAGS["engaged"]
    assert loop.plan is None and np.array_equal(d["trk_use_lo"], d["trk_lo"])
    assert loop.supervisor.summary()["engagements"] == 1


def test_a_start_outside_begins_in_recovery_within_the_torque_limit():
    loop = ControlLoop(settings_from_defaults())
    limit = loop.settings.torque_limit
    for k, (q, dq) in enumerate((([3.5, -2.0], [10.0, -10.0]), ([-4.0, 3.0], [-10.0, 10.0]))):
        assert loop.on_state(0.001 * k, q, dq, now=0.001 * k) == STEPPED
        d = _diag(loop)
        assert int(d["mode"][0]) == RECOVERING and int(d["flags"][0]) & FLAGS["recovering"]
        assert np.all(np.abs(loop.tau) <= limit) and np.all(np.isfinite(loop.tau))
        # never pushes further out: the torque beyond gravity opposes the velocity out of the bounds
    assert loop.counters["violations"] == 2 and loop.counters["not_engaged"] == 0
    assert loop.supervisor.transitions[R["start_outside"]] == 1


def test_a_state_at_a_bound_leaves_the_law_and_a_gap_reengages_with_fresh_estimates():
    loop = ControlLoop(settings_from_defaults())
    for k in range(50):
        assert loop.on_state(0.001 * k, Q0, DQ0, now=0.001 * k) == STEPPED
    # position upper bound near 0.45 rad at t = 0.05: 0.449 is within exit_margin of it
    assert loop.on_state(0.05, [0.449, 0.1], DQ0, now=0.05) == STEPPED
    assert int(_diag(loop)["mode"][0]) == RECOVERING and loop.state is None
    assert "position" in str(loop.transition)
    # a state that did not advance is still dropped in recovery
    assert loop.on_state(0.05, [0.2, 0.1], DQ0, now=0.0505) == DROPPED


def _closed_loop(outage_start, outage, duration, action="zero"):
    """The loop driving the RK4 plant of the paper's arm (lc 0.5); the controller silent over the outage.

    The actuator holds the last torque for 0.1 s of the outage, then zero (``zero``) or keeps the
    joints still (``brake``). Returns per-step ``t``, inside-bounds flags and the loop.
    """
    sc = load_scenario_paper()
    P = plant_params(dataclasses.replace(sc.model, lc1=0.5, lc2=0.5))
    loop = ControlLoop(settings_from_defaults(preset="robust_1khz"))
    sig = loop.settings.law.signals
    T, S, h = int(round(duration / 1e-3)), 2, 5e-4
    d = np.asarray(sc.disturbance.value(np.arange(2 * S * T + 1) * 0.5 * h), dtype=float).tolist()
    x = (*map(float, sc.q0), *map(float, sc.dq0))
    tau, ts, inside, in_funnel = [0.0, 0.0], [], [], []
    for k in range(T):
        t = k * 1e-3
        if not (outage_start <= t < outage_start + outage):
            assert loop.on_state(t, [x[0], x[1]], [x[2], x[3]], now=t) == STEPPED
            tau = loop.tau.tolist()
            assert all(abs(a) <= b for a, b in zip(tau, loop.settings.torque_limit))
            applied = tau
        else:
            applied = tau if t < outage_start + 0.1 else [0.0, 0.0]
        r = sig.sample_row(t)
        q, dq = x[:2], x[2:]
        ok = all(lo < v < hi for v, lo, hi in zip(q, r.pos_lo, r.pos_hi)) and \
            all(lo < v < hi for v, lo, hi in zip(dq, r.vel_lo, r.vel_hi))
        inside.append(ok)
        e1 = [math.log((v - lo) / (hi - v)) - math.log((y - lo) / (hi - y)) if ok else math.nan
              for v, y, lo, hi in zip(q, r.yd, r.pos_lo, r.pos_hi)]
        in_funnel.append(ok and all(a < e < b for e, a, b in zip(e1, r.trk_lo, r.trk_hi)))
        ts.append(t)
        if action == "brake" and outage_start + 0.1 <= t < outage_start + outage:
            x = (x[0], x[1], 0.0, 0.0)
        else:
            x, _ = plant_period_floats(P, x, applied[0], applied[1], d[2 * S * k:2 * S * (k + 1) + 1], h)
    return np.array(ts), np.array(inside), np.array(in_funnel), loop


def load_scenario_paper():
    from pathlib import Path

    return load_scenario(Path(__file__).resolve().parents[4] / "scenarios" / "paper.yaml")


def test_a_300_ms_outage_is_recovered_inside_the_bounds_then_the_configured_funnel():
    t, inside, in_funnel, loop = _closed_loop(0.5, 0.3, 4.9)
    end = 0.8
    # back strictly inside every bound within 1.0 s after the controller runs again, and stays
    back = t[(t >= end) & ~inside]
    assert back.size == 0 or back.max() < end + 1.0
    assert inside[t >= end + 1.0].all()
    # inside the configured funnel within 3 s after that, to the end
    assert in_funnel[t >= end + 1.0 + 3.0].all()
    s = loop.supervisor.summary()
    assert s["recoveries"] == 1 and s["transitions"]["back_inside"] == 1, s
    assert loop.counters["funnel_replans"] >= 1


def test_holding_after_the_recovery_budget_is_spent():
    loop = ControlLoop(settings_from_defaults(**{"supervisor.max_recoveries": 0, "supervisor.dwell": 0.0}))
    assert loop.on_state(0.0, [3.0, 0.0], [0.0, 0.0], now=0.0) == STEPPED     # recovering (1st)
    k = 1
    while loop.supervisor.mode == RECOVERING and k < 50:
        loop._settled = True                 # the recovery law's hand-over condition, as if settled
        loop.on_state(0.001 * k, Q0, DQ0, now=0.001 * k)
        k += 1
    assert loop.supervisor.mode == HOLDING
    assert np.all(np.abs(loop.tau) <= loop.settings.torque_limit)


def test_the_source_lock_follows_one_publisher_until_it_is_gone():
    loop = ControlLoop(settings_from_defaults(stale_timeout=0.5))
    assert loop.admit(b"arm_sim/1/aa", 0.0)
    assert not loop.admit(b"", 0.1) and not loop.admit(b"", 0.2)
    assert loop.admit(b"arm_sim/1/aa", 0.3)
    assert loop.counters["foreign"] == 2 and loop.lock.dropped == {b"": 2}
    # the followed one silent for more than stale_timeout: the next source is followed
    assert loop.admit(b"arm_sim/2/bb", 0.9)
    assert not loop.admit(b"arm_sim/1/aa", 0.95)
    assert loop.lock.switches == 1 and loop.stats()["source"]["followed"] == "'arm_sim/2/bb'"
