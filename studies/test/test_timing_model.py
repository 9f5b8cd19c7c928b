"""studies.timing_model: the realtime loop's timing on the offline plant.

References: ``core.offline.simulate`` / ``Batch(delay_steps=d)`` (the same plant, RK4 and
disturbance; the model must reproduce them where the timing is theirs, to 1e-12: the law's
float and array paths differ by rounding only, test_core_law_paths) and ``arm_sim/node.py``
(``_torque_locked``: zero torque once ``(k - k_received) dt > command_timeout``; the effort of
state k+1 is the torque applied over step k). Runs are cut to 0.3-0.5 s.
"""

import numpy as np
import pytest

from ftc_controller.core import offline
from studies import timing_model as tm
from arm_scenario.scenario import default_scenario_path, load_scenario

DT = 1e-3


@pytest.fixture(scope="module")
def sc():
    return load_scenario(default_scenario_path())


@pytest.mark.parametrize("preset", ["robust_1khz", "paper"])
@pytest.mark.parametrize("timing", [tm.TimingParams(fixed_delay_steps=0), tm.TimingParams(lat_p50=0.0, lat_p99=0.0)],
                         ids=["fixed0", "zero_latency"])
def test_no_latency_reproduces_offline_simulate(sc, preset, timing):
    ref = offline.simulate(sc, lc=1.0, preset=preset, duration=0.5)
    got = tm.run(sc, timing, seed=3, lc=1.0, preset=preset, duration=0.5, record=True)
    assert got["timing"]["answered"] == 1.0 and got["timing"]["delay_hist"]["0"] == 1.0
    np.testing.assert_allclose(got["trace"]["q"], ref.trace["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["trace"]["dq"], ref.trace["dq"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["trace"]["tau"], ref.trace["tau"], rtol=0, atol=1e-12)
    for key in ("IAE", "ISE", "CE"):
        assert got["metrics"][key] == pytest.approx(ref.metrics[key], rel=1e-12, abs=1e-15)
    assert got["metrics"]["violations"] == ref.metrics["violations"]


def test_applied_torque_changes_nothing_when_every_command_is_in_time(sc):
    # core.discrete.applied_correction: applied == tau_prev adds exactly zero
    base = tm.run(sc, tm.TimingParams(fixed_delay_steps=0), lc=0.5, duration=0.3, record=True)
    app = tm.run(sc, tm.TimingParams(fixed_delay_steps=0), lc=0.5, duration=0.3, record=True,
                 options={"applied_torque": True})
    np.testing.assert_array_equal(base["trace"]["q"], app["trace"]["q"])


@pytest.mark.parametrize("delay", [1, 2])
def test_fixed_delay_equals_batch_delay_steps(sc, delay):
    # offline.Batch gives the law no reported torque: compare with applied_torque off (on, the
    # model's law sees the delayed torque it applied and the runs differ, as they should)
    off = {"applied_torque": False}
    ref = offline.simulate(sc, lc=1.0, preset="robust_1khz", duration=0.5, options=off,
                           batch=offline.Batch(size=1, delay_steps=delay, record=("q", "tau")))
    got = tm.run(sc, tm.TimingParams(fixed_delay_steps=delay), lc=1.0, duration=0.5, record=True,
                 options=off)
    seen = tm.run(sc, tm.TimingParams(fixed_delay_steps=delay), lc=1.0, duration=0.5, record=True)
    assert np.max(np.abs(seen["trace"]["tau"] - got["trace"]["tau"])) > 1e-6
    assert got["timing"]["delay_hist"][str(delay)] == 1.0
    np.testing.assert_allclose(got["trace"]["q"], ref.trace["q"][:, 0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(got["trace"]["tau"], ref.trace["tau"][:, 0], rtol=0, atol=1e-9)
    assert np.all(got["trace"]["tau"][:delay] == 0.0)          # before the first torque arrives


def test_fixed_seed_is_deterministic_and_seeds_differ():
    p = tm.LEVELS["stressed"]
    a, b, c = (tm.schedule(3000, DT, p, s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.answered, b.answered)
    np.testing.assert_array_equal(a.act_step, b.act_step)
    assert not np.array_equal(a.act_step, c.act_step)


def test_fixed_seed_run_is_deterministic(sc):
    r1, r2 = (tm.run(sc, tm.LEVELS["loaded"], seed=5, lc=1.0, duration=0.3, torque_limit=tm.TORQUE_LIMIT)
              for _ in range(2))
    assert r1 == r2


def test_busy_controller_skips_to_the_newest_state():
    # constant 2.5 ms latency, busy throughout: state 0 (the clock starts at its answer), then
    # 1 taken at 1 ms -> arrives 3.5 ms (acts from step 3); free at 3.5: newest is 3 (2 skipped),
    # arrives 6.0 (step 6); 6 taken at 6.0 -> 8.5 (step 8); 8 taken at 8.5 -> 11.0 (11);
    # 11 taken at 11.0 -> 13.5 (13); 13 taken at 13.5
    s = tm.schedule(14, DT, tm.TimingParams(lat_p50=2.5e-3, lat_p99=2.5e-3), seed=0)
    assert np.flatnonzero(s.answered).tolist() == [0, 1, 3, 6, 8, 11, 13]
    assert s.act_step[[0, 1, 3, 6, 8, 11]].tolist() == [0, 3, 6, 8, 11, 13]
    src, timed_out = tm.acting(s, 14, DT)
    assert src.tolist() == [0, 0, 0, 1, 1, 1, 3, 3, 6, 6, 6, 8, 8, 11]
    assert not timed_out.any()


def test_half_busy_controller_answers_more():
    full = tm.schedule(2000, DT, tm.TimingParams(lat_p50=1.5e-3, lat_p99=3e-3), seed=1)
    half = tm.schedule(2000, DT, tm.TimingParams(lat_p50=1.5e-3, lat_p99=3e-3, busy_share=0.5), seed=1)
    assert half.answered.mean() > full.answered.mean() + 0.2


def _stalled_schedule(T, last_in_time, resume):
    """States 0..last_in_time answered in time, nothing until ``resume``, then in time again."""
    answered = np.zeros(T, dtype=bool)
    answered[:last_in_time + 1] = True
    answered[resume:] = True
    act = np.where(answered, np.arange(T), -1)
    return tm.Schedule(answered, act, np.where(answered, 0.0, np.nan))


def test_command_timeout_zero_torque_after_50_steps(sc):
    s = _stalled_schedule(300, 9, 200)
    r = tm.run(sc, s, lc=1.0, duration=0.3, record=True, torque_limit=tm.TORQUE_LIMIT,
               command_timeout=0.05)
    tau, src = r["trace"]["tau"], r["trace"]["src"]
    # the command of step 9 (k_received 9) is held while (k - 9) dt <= 0.05 s: up to step 59
    assert np.all(tau[10:60] == tau[9]) and np.all(tau[9] != 0.0)
    assert np.all(tau[60:200] == 0.0) and np.all(src[60:200] == -1)
    assert r["trace"]["timed_out"][60:200].all() and not r["trace"]["timed_out"][:60].any()
    assert r["timing"]["timed_out_steps"] == 140
    assert np.all(src[200:] == np.arange(200, 300))
    off = tm.run(sc, s, lc=1.0, duration=0.3, record=True, command_timeout=0.0)
    assert np.all(off["trace"]["tau"][60:200] == off["trace"]["tau"][9])


def test_law_gets_the_torque_the_plant_applied(sc, monkeypatch):
    seen = {}
    real_step = tm.step

    def spy(t, q, dq, state, config, sample=None, out=None, applied=None):
        seen[int(round(t / DT))] = list(applied)
        return real_step(t, q, dq, state, config, sample=sample, out=out, applied=applied)

    monkeypatch.setattr(tm, "step", spy)
    p = tm.TimingParams(lat_p50=1.2e-3, lat_p99=4e-3, stall_prob=0.02, stall_mean=0.03)
    # a small actuator limit: the applied torque is clipped, not the law's
    r = tm.run(sc, p, seed=2, lc=1.0, duration=0.4, record=True, torque_limit=(5.0, 2.0),
               options={"applied_torque": True, "tau_limit": [1e9, 1e9]})
    tau = r["trace"]["tau"]
    assert seen[0] == [0.0, 0.0]                                   # state 0 reports effort 0
    ks = sorted(k for k in seen if k > 0)
    assert len(ks) < 390                                           # some states were skipped
    for k in ks:
        assert seen[k] == tau[k - 1].tolist()
    assert np.max(np.abs(tau[:, 0])) <= 5.0 and np.any(np.abs(r["trace"]["tau_cmd"][:, 0]) > 5.0)
    assert r["timing"]["timed_out_steps"] > 0 or r["timing"]["delay_max"] > 10


def test_acting_agrees_with_the_run(sc):
    p = tm.TimingParams(lat_p50=1.2e-3, lat_p99=3e-3, stall_prob=0.01, stall_mean=0.02)
    s = tm.schedule(400, DT, p, seed=4)
    r = tm.run(sc, s, lc=1.0, duration=0.4, record=True)
    src, timed_out = tm.acting(s, 400, DT)
    np.testing.assert_array_equal(src, r["trace"]["src"])
    assert r["timing"] == tm.timing_stats(src, s.answered, timed_out)


@pytest.mark.parametrize("kw, field", [(dict(lat_p50=-1.0), "lat_p50"), (dict(lat_p50=2e-3, lat_p99=1e-3), "lat_p99"),
                                       (dict(stall_prob=1.5), "stall_prob"), (dict(busy_share=0.0), "busy_share"),
                                       (dict(fixed_delay_steps=-1), "fixed_delay_steps")])
def test_bad_timing_parameters_name_the_field(kw, field):
    with pytest.raises(ValueError, match=f"timing.{field}"):
        tm.TimingParams(**kw)


def test_levels_and_unknown_level():
    assert set(tm.LEVELS) == {"quiet", "loaded", "late", "stressed"}
    with pytest.raises(ValueError, match="unknown level 'busy'"):
        tm.level("busy")


def test_the_models_simulator_constants_are_arm_sims_defaults():
    # the core may not import arm_sim, so the model keeps its own copies: they must not drift
    from arm_sim.params import PARAMETERS

    defaults = {p.name: p.default for p in PARAMETERS}
    assert tm.COMMAND_TIMEOUT_S == defaults["command_timeout"]
    assert list(tm.TORQUE_LIMIT) == list(defaults["torque_limit"])
