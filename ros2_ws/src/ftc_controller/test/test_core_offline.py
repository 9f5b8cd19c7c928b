"""Offline simulator (core.offline) on the paper's scenario: accuracy, honesty past bounds, batches."""

import numpy as np
import pytest

from ftc_controller.core import offline
from arm_scenario import metrics
from arm_scenario.model import ArmModel
from arm_scenario.scenario import default_scenario_path, load_scenario

PAPER = load_scenario(default_scenario_path())
#: A configuration that keeps every bound on the paper scenario (control_law.md section 8:
#: controller at 10 kHz, gamma = 100), run for 0.5 s = 5000 steps to fit the test budget.
STABLE = dict(rate_hz=10000.0, gains={"gamma": 100.0}, duration=0.5)


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("case", [dict(duration=0.08), STABLE], ids=["paper-1kHz-0.08s", "10kHz-gamma100-0.5s"])
def test_rk4_with_10_substeps_changes_the_metrics_by_less_than_0p1_percent(case):
    # Shortened: with the printed gains at 1 kHz the run crosses the velocity bound at t = 0.084 s
    # and blows up (control_law.md section 8), so the full 20 s metrics are those of a blow-up;
    # 0.08 s is the paper scenario up to just before the crossing. (Measured: ~1e-14 relative.)
    m2 = offline.simulate(PAPER, substeps=2, **case).metrics
    m10 = offline.simulate(PAPER, substeps=10, **case).metrics
    assert m2["completed"] and m10["completed"]
    for key in ("IAE", "ISE", "CE"):
        assert _rel(m2[key], m10[key]) < 1e-3, key


def test_substeps_below_two_are_refused():
    with pytest.raises(ValueError, match="substeps"):
        offline.simulate(PAPER, substeps=1, duration=0.01)


@pytest.mark.parametrize("law, t_cross", [("npftcsc", 0.084), ("npcsc", 0.116)])
def test_paper_preset_at_1khz_crosses_the_velocity_bound_and_the_run_goes_on_until_it_blows_up(law, t_cross):
    # control_law.md section 8: q1' crosses its lower bound near t = 0.08 s (NPCSC: 0.12 s)
    r = offline.simulate(PAPER, law=law)
    m = r.metrics
    at = m["first_violation_at"]["velocity"]
    assert at == {"t": pytest.approx(t_cross, abs=1.5e-3), "joint": 1, "side": "lo"}
    assert m["violations"]["velocity"] >= 1 and m["floored_steps"] >= 1
    assert m["completed"] is False                      # the numbers left the floats after the crossing
    dt = r.settings["dt"]
    assert m["steps"] * dt > at["t"]                    # steps past the violation were run and counted
    assert not np.all(np.isfinite(r.trace["q"][-1])) or not np.all(np.isfinite(r.trace["tau"][-1]))
    assert np.all(np.isfinite(r.trace["q"][:-1]))
    assert r.trace["t"].shape[0] == r.trace["q"].shape[0] == m["steps"] + 1


def test_stable_run_keeps_every_bound_and_completes():
    m = offline.simulate(PAPER, **STABLE).metrics
    assert m["completed"] and m["steps"] == 5000
    assert m["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    assert m["first_violation"] == {"position": None, "velocity": None, "tracking": None}


def test_batch_runs_equal_single_runs_with_the_same_settings():
    short = dict(STABLE, duration=0.2)
    q0 = np.array([[0.2, 0.1], [0.15, 0.05], [0.1, -0.1]])
    k2 = np.array([5.0, 3.0, 6.0])
    batch = offline.simulate(PAPER, **dict(short, gains={}), batch=offline.Batch(
        size=3, q0=q0, gains={"gamma": 100.0, "k2": k2}, record=("q", "tau")))
    for b in range(3):
        sc = load_scenario(default_scenario_path(), overrides={"initial.q": q0[b].tolist()})
        single = offline.simulate(sc, **dict(short, gains={"gamma": 100.0, "k2": float(k2[b])}))
        for key in ("IAE", "ISE", "CE"):
            assert batch.metrics[b][key] == pytest.approx(single.metrics[key], rel=1e-9)
        assert batch.trace["q"][:, b] == pytest.approx(single.trace["q"], abs=1e-9)
        assert batch.trace["tau"][:, b] == pytest.approx(single.trace["tau"], rel=1e-8, abs=1e-8)


def test_batch_plant_mismatch_disturbance_noise_and_delay_take_effect():
    short = dict(STABLE, duration=0.1)
    same = offline.simulate(PAPER, **short, batch=offline.Batch(size=1, plant_models=[PAPER.model])).metrics[0]
    base = offline.simulate(PAPER, **short, batch=offline.Batch(size=1)).metrics[0]
    assert same == base
    heavy = offline.simulate(PAPER, **short, batch=offline.Batch(
        size=1, plant_models=[PAPER.model.scaled(m2=1.5)])).metrics[0]
    assert heavy["IAE"] != pytest.approx(base["IAE"], rel=1e-6)
    calm = offline.simulate(PAPER, **short, batch=offline.Batch(size=1, disturbance_scale=0.0)).metrics[0]
    assert calm["IAE"] != pytest.approx(base["IAE"], rel=1e-6)
    noisy = [offline.simulate(PAPER, **short, batch=offline.Batch(size=2, noise_dq=1e-3, seed=4)).metrics
             for _ in range(2)]
    assert noisy[0] == noisy[1]                                # seeded
    assert noisy[0][0]["IAE"] != noisy[0][1]["IAE"]            # each run draws its own noise
    late = offline.simulate(PAPER, **short, batch=offline.Batch(size=1, delay_steps=1, record=("tau", "q")))
    assert np.all(late.trace["tau"][0] == 0.0)                 # nothing arrived yet in the first period
    assert late.metrics[0]["IAE"] != pytest.approx(base["IAE"], rel=1e-6)


def test_one_run_of_a_batch_blowing_up_leaves_the_others_intact():
    short = dict(STABLE, duration=0.15, gains={})
    batch = offline.simulate(PAPER, **short, batch=offline.Batch(size=2, gains={"gamma": np.array([10.0, 100.0])}))
    alone = offline.simulate(PAPER, **dict(short, gains={"gamma": 100.0})).metrics
    assert batch.metrics[0]["completed"] is False
    assert batch.metrics[0]["first_violation_at"]["velocity"]["t"] == pytest.approx(0.0833, abs=1e-3)
    assert batch.metrics[1]["completed"] is True
    assert batch.metrics[1]["IAE"] == pytest.approx(alone["IAE"], rel=1e-9)


def test_single_trace_has_the_diagnostic_fields_and_its_own_metrics():
    r = offline.simulate(PAPER, duration=0.05)
    for name in ("t", "q", "dq", "yd", "e1", "eps_e", "v1", "v2", "D_hat", "Wphi", "tau_cmd", "tau",
                 "trk_lo", "w_norm", "floored", "flags"):
        assert name in r.trace
    assert r.trace["q"].shape == (50, 2)
    assert metrics.summarize(r.trace, duration=0.05, dt=r.settings["dt"]) == r.metrics
    assert metrics.summarize(r.trace, duration=0.05)["IAE"] == pytest.approx(r.metrics["IAE"], rel=1e-12)
    assert r.settings["neurons"] == 81 and r.settings["lc"] == [0.5, 0.5]
    assert offline.simulate(PAPER, duration=0.01, lc=1.0).settings["lc"] == [1.0, 1.0]
    assert isinstance(PAPER.model, ArmModel)


def test_per_run_gains_need_a_batch_of_their_size():
    with pytest.raises(ValueError, match=r"gains\.k2: .*batch"):
        offline.simulate(PAPER, duration=0.01, gains={"k2": np.ones(3)})
    with pytest.raises(ValueError, match=r"batch\.gains\.k2"):
        offline.simulate(PAPER, duration=0.01, batch=offline.Batch(size=2, gains={"k2": np.ones(3)}))
    with pytest.raises(ValueError, match=r"batch\.plant_models"):
        offline.simulate(PAPER, duration=0.01, batch=offline.Batch(size=2, plant_models=[PAPER.model]))


def test_delay_line_returns_zeros_first_then_the_torques_in_order():
    zero = np.zeros(2)
    line = offline.DelayLine(2, zero)
    out = [line(np.full(2, float(k))) for k in range(1, 5)]
    assert [o.tolist() for o in out] == [[0, 0], [0, 0], [1, 1], [2, 2]]
    passthrough = offline.DelayLine(0, zero)
    x = np.ones(2)
    assert passthrough(x) is x
    with pytest.raises(ValueError, match="delay_steps"):
        offline.DelayLine(-1, zero)
