"""Offline supervised runs (core.supervised): nominal run unchanged, outages, random and outside starts."""

from pathlib import Path

import numpy as np
import pytest

from arm_scenario.scenario import load_scenario
from ftc_controller.core.recovery import braking_decel, viable
from ftc_controller.core.supervised import Faults, simulate_supervised

SCENARIO = Path(__file__).resolve().parents[4] / "scenarios" / "paper.yaml"
LIMIT = np.array([60.0, 30.0])


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIO)


def test_nominal_paper_run_unchanged_in_tracking_throughout(sc):
    r = simulate_supervised(sc, preset="robust_1khz")
    m = r.metrics
    assert m["IAE"][0] == pytest.approx(0.0747, rel=0.01)
    assert all(int(v[0]) == 0 for v in m["violations"].values())
    assert r.summary["transitions"] == {"engaged": 1}
    assert r.summary["modes"]["tracking"]["steps"] == sc.steps
    assert r.summary["recoveries"] == 0 and int(m["replans"][0]) == 0


def test_outages_back_inside_then_in_the_configured_funnel(sc):
    lengths = np.array([0.15, 0.3, 1.0, 3.0])
    phases = np.array([1.0, 2.5])
    L, P = (a.ravel() for a in np.meshgrid(lengths, phases, indexing="ij"))
    r = simulate_supervised(sc, preset="robust_1khz", batch=L.size, faults=Faults(start=P, length=L),
                            duration=11.0)
    m = r.metrics
    assert np.all(m["end_inside"])
    limit_inside = np.where(L <= 0.3, 1.0, 2.5)
    assert np.all(m["time_to_inside"] <= limit_inside), (L, P, m["time_to_inside"])
    assert np.all(m["time_to_funnel"] <= 3.0), (L, P, m["time_to_funnel"])
    assert np.all(m["max_abs_tau"] <= LIMIT + 1e-9)
    # every outage ends in one recovery (no cycling between the law and the recovery)
    assert r.summary["recoveries"] == L.size
    assert r.summary["transitions"].get("recovery_budget", 0) == 0
    assert np.max(m["max_excursion"][L >= 1.0]) > 1.0           # the arm did fall far


def test_random_starts_inside_keep_position_and_velocity_bounds(sc):
    rng = np.random.default_rng(5)
    s = sc.signals.sample(0.0)
    B = 48
    q0 = rng.uniform(s.pos_lo, s.pos_hi, (B, 2))
    dq0 = rng.uniform(s.vel_lo, s.vel_hi, (B, 2))
    ok = viable(q0, dq0, s, braking_decel(sc.model, LIMIT, [0.86, 0.64], kappa=1.0))
    assert np.sum(~ok) <= 2                     # a start the torque cannot keep in is rare
    r = simulate_supervised(sc, preset="robust_1khz", q0=q0, dq0=dq0, duration=3.0)
    m = r.metrics
    assert int(np.sum(m["violations"]["position"][ok])) == 0
    assert int(np.sum(m["violations"]["velocity"][ok])) == 0
    assert np.all(m["end_inside"]) and np.all(m["max_abs_tau"] <= LIMIT + 1e-9)
    assert int(np.sum(m["replans"] > 0)) > 0                      # some starts needed a re-planned funnel


def test_starts_far_outside_recover_then_track(sc):
    s = sc.signals.sample(0.0)
    q0 = np.array([[s.pos_hi[0] + 3.0, s.pos_lo[1] - 2.0], [s.pos_lo[0] - 1.0, s.pos_hi[1] + 2.5]])
    dq0 = np.array([[10.0, -10.0], [-10.0, 10.0]])
    r = simulate_supervised(sc, preset="robust_1khz", q0=q0, dq0=dq0, duration=6.0, record=True)
    m = r.metrics
    assert np.all(m["end_inside"]) and np.all(m["max_abs_tau"] <= LIMIT + 1e-9)
    assert r.summary["transitions"]["start_outside"] == 2
    assert np.all(r.trace["mode"][-1] == 1)                      # tracking at the end
    assert np.all(np.isfinite(m["time_to_funnel"]))


def test_bad_estimates_policy_named():
    with pytest.raises(ValueError, match="estimates"):
        simulate_supervised(load_scenario(SCENARIO), estimates="guess", duration=0.01)


def test_a_scenario_file_with_a_start_outside_the_funnel_loads_and_gets_a_replanned_funnel(tmp_path):
    # issue 15: refused by the loader before; e1(0) = 0.898 (joint 1) outside (-0.5, 0.5)
    f = tmp_path / "funnel.yaml"
    f.write_text("constraints:\n  tracking: {lo: '-(0.4*exp(-5*t) + 0.1)', hi: '0.4*exp(-5*t) + 0.1'}\n"
                 "duration: 3.0\n")
    sc = load_scenario(f)
    assert sc.start.kind == "funnel" and "e1 = 0.897942" in sc.notes[0]
    r = simulate_supervised(sc, preset="robust_1khz", record=True)
    m = r.metrics
    assert r.summary["transitions"] == {"engaged": 1}             # the law from the first state, no recovery
    assert int(m["replans"][0]) == 1
    e1, lo, hi = r.trace["e1"][:, 0], r.trace["trk_lo"][:, 0], r.trace["trk_hi"][:, 0]
    assert np.all((lo < e1) & (e1 < hi))                          # inside the funnel in use throughout
    assert e1[0, 0] >= r.trace["trk_cfg_hi"][0, 0]                   # 0.898 >= 0.5: outside the configured one
    assert int(m["violations"]["position"][0]) == 0 and int(m["violations"]["velocity"][0]) == 0
    assert np.isfinite(m["time_to_funnel"][0])                    # then inside the configured funnel


def test_a_scenario_file_with_a_start_outside_the_bounds_begins_in_recovery_and_ends_inside(tmp_path):
    # issue 15: refused by the loader before; q1 = 0.6 > 0.45 and dq2 = 1.5 > 1 at t = 0
    f = tmp_path / "outside.yaml"
    f.write_text("initial: {q: [0.6, 0.1], dq: [0.4, 1.5]}\nduration: 2.0\n")
    sc = load_scenario(f)
    assert sc.start.kind == "bounds" and len(sc.notes) == 2
    r = simulate_supervised(sc, preset="robust_1khz", record=True)
    m = r.metrics
    assert r.trace["mode"][0].tolist() == [2]                     # recovering from the first state
    assert r.events[0].reason == 2                                # start_outside
    assert r.summary["transitions"] == {"start_outside": 1, "back_inside": 1}
    assert bool(m["end_inside"][0]) and r.trace["mode"][-1].tolist() == [1]   # tracking at the end
    assert np.all(m["max_abs_tau"] <= LIMIT + 1e-9)
