"""Scenario loader (arm_scenario.scenario): the paper's defaults, merging, and named errors."""

import json
import math
import time

import numpy as np
import pytest
import yaml

from arm_scenario.scenario import Scenario, ScenarioError, default_scenario_path, load_scenario


def test_paper_scenario_has_the_papers_values():
    s = load_scenario(default_scenario_path())
    assert isinstance(s, Scenario) and s.source == str(default_scenario_path())
    # Section 4 of Lou, Wen, Shavetov 2025 / shared/spec/system.md "Scenario files"
    m = s.model
    assert (m.m1, m.m2, m.l1, m.l2, m.lc1, m.lc2, m.g) == (2.3, 0.8, 1.0, 1.0, 0.5, 0.5, 9.81)
    assert m.I1 == pytest.approx(2.3 / 4, abs=1e-15) and m.I2 == pytest.approx(0.8 / 4, abs=1e-15)  # m l^2 / 4
    assert s.q0.tolist() == [0.2, 0.1] and s.dq0.tolist() == [0.4, 0.5]
    assert (s.duration, s.rate_hz, s.dt, s.steps, s.n) == (20.0, 1000.0, 1e-3, 20000, 2)
    assert s.rbf == {"grid": [3, 3, 3, 3], "lo": [-1.0, -1.0, -1.5, -1.5], "hi": [1.0, 1.0, 1.5, 1.5],
                     "width": 1.0}
    assert s.controller == {"law": "npftcsc", "preset": "paper", "gains": {}, "options": {}}
    # d(0) = [0.5 sin 0 + 0.7 cos 0, 0.5 cos 0 + 0.4 sin 0] = [0.7, 0.5]
    assert s.disturbance.value(0.0).tolist() == [0.7, 0.5]
    x = s.signals.sample(0.0)
    assert x.pos_lo.tolist() == [-0.55, -0.55] and x.pos_hi.tolist() == [0.45, 0.45]
    assert x.vel_lo.tolist() == [-0.5, -0.5] and x.vel_hi.tolist() == [1.0, 1.0]
    assert x.trk_hi.tolist() == [2.5, 2.5] and x.yd_dot.tolist() == [0.5, 0.5]
    assert s.reference is s.signals.reference


def test_empty_sources_mean_the_paper_scenario(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    paper = load_scenario(default_scenario_path()).raw
    for src in ({}, None, empty, str(empty)):
        assert load_scenario(src).raw == paper


def test_raw_is_json_serialisable_and_arrays_are_read_only():
    s = load_scenario({})
    assert json.loads(json.dumps(s.raw)) == s.raw
    assert s.raw["model"]["I1"] == pytest.approx(0.575)
    with pytest.raises(ValueError):
        s.q0[0] = 1.0
    with pytest.raises(AttributeError):
        s.duration = 1.0


def test_omitted_keys_take_the_papers_values():
    s = load_scenario({"model": {"lc1": 1.0}, "constraints": {"position": {"hi": "0.5"}},
                       "controller": {"gains": {"gamma": 100}}})
    assert s.model.lc1 == 1.0 and s.model.lc2 == 0.5 and s.model.m1 == 2.3
    assert s.signals.position.hi.texts == ("0.5", "0.5")
    assert s.signals.position.lo.texts == ("-0.55 + 0.1*sin(5*t)",) * 2
    assert s.controller["gains"] == {"gamma": 100.0} and s.controller["preset"] == "paper"


def test_inertias_default_to_m_l2_over_4_of_the_given_model():
    s = load_scenario({"model": {"m1": 4.0, "l1": 2.0, "m2": 1.0, "l2": 3.0}})
    assert s.model.I1 == pytest.approx(4.0 * 4.0 / 4) and s.model.I2 == pytest.approx(1.0 * 9.0 / 4)
    s = load_scenario({"model": {"I1": 0.3, "I2": None}})
    assert s.model.I1 == 0.3 and s.model.I2 == pytest.approx(0.2)


def test_overrides_merge_over_the_file(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"duration": 5.0, "model": {"lc1": 0.7}}))
    s = load_scenario(f, overrides={"model": {"lc1": 1.0, "lc2": 1.0}, "rate_hz": 500})
    assert (s.model.lc1, s.model.lc2, s.duration, s.rate_hz) == (1.0, 1.0, 5.0, 500.0)
    s = load_scenario(f, overrides={"model.lc2": 0.9, "constraints.position.hi": "0.5"})
    assert s.model.lc1 == 0.7 and s.model.lc2 == 0.9 and s.signals.position.hi.texts == ("0.5", "0.5")
    with pytest.raises(ScenarioError, match=r"^overrides: expected a mapping"):
        load_scenario(f, overrides=[("rate_hz", 1)])
    with pytest.raises(ScenarioError, match=r"^model.lc1: must be > 0 \(got -1\)"):
        load_scenario(f, overrides={"model.lc1": -1})


def test_lists_per_joint_and_numbers_as_expressions():
    s = load_scenario({"reference": ["0.5*sin(t)", 0.1], "constraints": {"tracking": {"lo": -3, "hi": 3}}})
    assert s.reference.value(0.0).tolist() == [0.0, 0.1]
    assert s.signals.tracking.hi.value(0.3).tolist() == [3.0, 3.0]


def test_yaml_numbers_written_as_exponent_text_are_numbers(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("rate_hz: 1e3\nduration: 2e0\n")  # YAML 1.1 (PyYAML) reads these as strings
    s = load_scenario(f)
    assert (s.rate_hz, s.duration) == (1000.0, 2.0)


def test_a_start_outside_the_funnel_loads_with_a_note_npcsc_needs_no_funnel():
    # issue 15: such a start gets a re-planned funnel instead of a refusal (this test asserted
    # the refusal before); the note keeps the refusal's text: key, joint, e1(0) and the bounds
    bad_trk = {"constraints": {"tracking": {"lo": "-0.5", "hi": "0.5"}}}  # e1(0) = 0.898 on joint 1
    s = load_scenario(bad_trk)
    assert s.start.kind == "funnel" and not s.start.inside and len(s.notes) == 1
    assert s.notes[0].startswith("initial.q: the initial tracking error e1 = 0.897942 (mapped, eq. 9) is not "
                                 "strictly inside the configured tracking bounds (-0.5, 0.5) at t = 0 (joint 1): "
                                 "the law engages with a re-planned funnel")
    npcsc = load_scenario({**bad_trk, "controller": {"law": "npcsc"}})
    assert npcsc.controller["law"] == "npcsc" and npcsc.start.inside and npcsc.notes == ()
    paper = load_scenario({})
    assert paper.start.kind == "inside" and paper.notes == ()


@pytest.mark.parametrize("mapping,notes", [
    ({"initial": {"q": [0.5, 0.1]}},
     ["initial.q: q[0] = 0.5 is not strictly inside the position bounds (-0.55, 0.45) at t = 0 (joint 1)"]),
    ({"initial": {"q": [0.2, 0.45]}}, ["initial.q: q[1] = 0.45 is not strictly inside the position bounds"]),
    ({"initial": {"q": [4.0, -3.0], "dq": [10.0, -0.5]}},
     ["initial.q: q[0] = 4 is not strictly inside the position bounds (-0.55, 0.45) at t = 0 (joint 1)",
      "initial.q: q[1] = -3 is not strictly inside the position bounds (-0.55, 0.45) at t = 0 (joint 2)",
      "initial.dq: dq[0] = 10 is not strictly inside the velocity bounds (-0.5, 1) at t = 0 (joint 1)",
      "initial.dq: dq[1] = -0.5 is not strictly inside the velocity bounds (-0.5, 1) at t = 0 (joint 2)"]),
])
def test_a_start_outside_the_bounds_loads_and_says_it_begins_in_recovery(mapping, notes):
    # issue 15: "a start outside the bounds begins in recovery" (these starts were refused
    # before, with the same text up to the colon after the joint)
    s = load_scenario(mapping, presets=("paper", "robust_1khz"))
    assert s.start.kind == "bounds" and len(s.notes) == len(notes)
    for got, want in zip(s.notes, notes):
        assert got.startswith(want), got
        assert got.endswith("the run begins in recovery (the supervisor's recovery law brings the arm strictly "
                            "inside its bounds, then the law engages with a re-planned funnel)")
    assert s.q0.tolist() == [float(v) for v in mapping["initial"]["q"]]


def test_options_are_passed_through_loosely():
    s = load_scenario({"controller": {"options": {"filter": "exact", "inv_je_max": 20,
                                                  "d_hat0": [1.0, -2.0], "margin_floor": 1e-9}}})
    assert s.controller["options"] == {"filter": "exact", "inv_je_max": 20.0, "d_hat0": [1.0, -2.0],
                                       "margin_floor": 1e-9}


def test_boolean_options_stay_booleans():
    # YAML `tracking_map: false` must reach the law as False, not be refused as a non-number
    s = load_scenario(yaml.safe_load("controller: {options: {tracking_map: false}}"))
    assert s.controller["options"]["tracking_map"] is False


ERRORS = [
    # (scenario mapping, exact message or its beginning)
    ({"rate_hz": -5}, "rate_hz: must be > 0 (got -5)"),
    ({"rate_hz": 0}, "rate_hz: must be > 0 (got 0)"),
    ({"rate_hz": "fast"}, "rate_hz: expected a number (got 'fast')"),
    ({"rate_hz": True}, "rate_hz: expected a number (got True)"),
    ({"duration": float("nan")}, "duration: must be a finite number (got nan)"),
    ({"duration": float("inf")}, "duration: must be a finite number (got inf)"),
    ({"duration": 1e-5}, "duration: shorter than one control period (1/1000 s) (got 1e-05)"),
    ({"initial": {"q": [0.2]}}, "initial.q: expected 2 numbers (got [0.2])"),
    ({"initial": {"q": [0.2, "a"]}}, "initial.q: expected 2 finite numbers (got [0.2, 'a'])"),
    ({"initial": {"dq": 0.4}}, "initial.dq: expected 2 numbers (got 0.4)"),
    ({"initial": {"q": [0.2, 0.1], "x": 1}}, "initial.x: unknown key"),
    ({"initial": [0.2, 0.1]}, "initial: expected a mapping (got [0.2, 0.1])"),
    ({"controller": {"gainz": {}}}, "controller.gainz: unknown key"),
    ({"controler": {}}, "controler: unknown key"),
    ({"controller": {"law": "pid"}}, "controller.law: must be one of npftcsc, npcsc (got 'pid')"),
    ({"controller": {"preset": "fastest"}}, "controller.preset: unknown preset (known: "),
    ({"controller": {"gains": {"k2": "big"}}}, "controller.gains.k2: expected a number (got 'big')"),
    ({"controller": {"gains": {"k2": float("inf")}}}, "controller.gains.k2: must be a finite number (got inf)"),
    ({"controller": {"gains": {"K2": 1}}}, "controller.gains.K2: not a valid gain name"),
    ({"controller": {"gains": [1, 2]}}, "controller.gains: expected a mapping of gain names to numbers"),
    ({"controller": {"options": {"filter": {"a": 1}}}}, "controller.options.filter: expected a number"),
    ({"constraints": {"velocity": {"hi": "foo(t)"}}},
     "constraints.velocity.hi: unknown function 'foo' at position 3 (got 'foo(t)')"),
    ({"constraints": {"position": {"lo": "__import__('os').system('ls')"}}},
     "constraints.position.lo: unknown function '__import__' at position 10"),
    ({"constraints": {"position": {"mid": "0"}}}, "constraints.position.mid: unknown key"),
    ({"constraints": {"position": "0.45"}}, "constraints.position: expected a mapping (got '0.45')"),
    ({"constraints": {"position": {"lo": ["-0.5", "-0.5", "-0.5"]}}},
     "constraints.position.lo: expected 1 or 2 expressions (one for all joints or one per joint), got 3"),
    ({"constraints": {"position": {"lo": "0.5"}}},
     "constraints.position: lo(0) = 0.5 must be below hi(0) = 0.45 (joint 1)"),
    ({"constraints": {"velocity": {"lo": "-1 + 2*t"}}},
     # crosses hi(t) = 1 - 0.5 sin(0.5 t) between t = 0.892 s (0.784 < 0.78431) and 0.893 s
     "constraints.velocity: lo >= hi for joint 1 at t = 0.893 s (0.786 >= 0.784094)"),
    # the pole of hi at t = 1 s: hi(t) falls through lo(t) = -(2.4 exp(-5 t) + 0.1) first (this entry
    # was refused at t = 0 for e1(0) = 0.898 outside (-2.5, -1) before issue 15: such starts load now)
    ({"constraints": {"tracking": {"hi": "1/(t - 1)"}}},
     "constraints.tracking: lo >= hi for joint 1 at t = 0.159 s (-1.18379 >= -1.18906)"),
    ({"constraints": {"tracking": {"hi": "2.5/(1 + 0*t) + 1/(t - 3)**2"}}},
     "constraints.tracking.hi: not finite at t = 3 s (inf, joint 1)"),
    ({"constraints": {"tracking": {"hi": "sqrt(3 - t) + 2"}}},  # d/dt = -0.5/sqrt(3 - t)
     "constraints.tracking.hi: time derivative not finite at t = 3 s (-inf, joint 1)"),
    # (starts outside the position or velocity bounds load since issue 15: see
    # test_a_start_outside_the_bounds_loads_and_says_it_begins_in_recovery)
    ({"initial": {"q": [0.2, float("nan")]}}, "initial.q: expected 2 finite numbers (got [0.2, nan])"),
    ({"initial": {"dq": [float("inf"), 0.5]}}, "initial.dq: expected 2 finite numbers (got [inf, 0.5])"),
    ({"initial": {"dq": [0.4, 0.5, 0.1]}}, "initial.dq: expected 2 numbers (got [0.4, 0.5, 0.1])"),
    ({"reference": "0.5 + t"}, "reference: y_d(0) = 0.5 is not strictly inside the position bounds"),
    # 0.4 + t meets 0.45 + 0.1 sin t between t = 0.055 s (0.455 < 0.4555) and 0.056 s
    ({"reference": "0.4 + t"}, "reference: leaves the position bounds at t = 0.056 s (y_d = 0.456 "),
    ({"reference": ["t", "x"]}, "reference[1]: unknown name 'x'"),
    ({"reference": None}, "reference: expected an expression (a string) or a number (got None)"),
    ({"disturbance": "exp(t)**1e4"}, "disturbance: exponent 10000 too large"),
    # exp(100 t) overflows once 100 t > 709.78: first at t = 7.098 s
    ({"disturbance": "exp(t*100)"}, "disturbance: not finite at t = 7.098 s (inf, joint 1)"),
    ({"model": {"m1": -2.3}}, "model.m1: must be > 0 (got -2.3)"),
    ({"model": {"lc2": "half"}}, "model.lc2: expected a number (got 'half')"),
    ({"model": {"mass": 1}}, "model.mass: unknown key"),
    ({"model": None}, "model: expected a mapping (got None)"),
    ({"rbf": {"grid": [3, 3, 3]}}, "rbf.grid: expected 4 integers >= 1"),
    ({"rbf": {"grid": [3, 3, 3, 0]}}, "rbf.grid: expected 4 integers >= 1"),
    ({"rbf": {"grid": [3, 3, 3, 2.5]}}, "rbf.grid: expected 4 integers >= 1"),
    ({"rbf": {"grid": [100, 100, 100, 100]}}, "rbf.grid: too many neurons (100000000, at most 1000000)"),
    ({"rbf": {"lo": [1, 1, 1, 1]}}, "rbf.hi: must exceed rbf.lo = [1.0, 1.0, 1.0, 1.0] in every dimension"),
    ({"rbf": {"width": 0}}, "rbf.width: must be > 0 (got 0)"),
    ({"description": 3}, "description: expected a string (got 3)"),
]


@pytest.mark.parametrize("mapping,message", ERRORS, ids=[m for _, m in ERRORS])
def test_errors_name_the_key_and_value(mapping, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario(mapping, presets=("paper", "robust_1khz"))   # the names ftc_controller knows
    err = info.value
    assert str(err).startswith(message), str(err)
    assert isinstance(err, ValueError)
    assert err.key == message.split(":")[0]


def test_unknown_key_error_carries_the_value():
    with pytest.raises(ScenarioError) as info:
        load_scenario({"controller": {"gainz": {"k2": 1}}})
    assert (info.value.key, info.value.value) == ("controller.gainz", {"k2": 1})
    assert str(info.value) == "controller.gainz: unknown key"


@pytest.mark.parametrize("text,message", [
    ("rate_hz: [1, 2\n", "invalid YAML"),
    ("- 1\n- 2\n", "a scenario must be a mapping"),
    ("'just text'\n", "a scenario must be a mapping"),
    ("rate_hz: !!python/object/apply:os.system ['true']\n", "invalid YAML"),
])
def test_file_errors(tmp_path, text, message):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(f)


def test_missing_file_and_wrong_source_type(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read the scenario file"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ScenarioError, match="a scenario source is a file path or a mapping"):
        load_scenario(42)


def test_oversized_file_is_refused(tmp_path):
    f = tmp_path / "big.yaml"
    f.write_text("# " + "x" * (1 << 20) + "\n")
    with pytest.raises(ScenarioError, match="scenario file too large"):
        load_scenario(f)


def test_self_referencing_yaml_is_refused_quickly(tmp_path):
    f = tmp_path / "loop.yaml"
    f.write_text("initial: {q: &q [0.1, *q]}\n")
    with pytest.raises(ScenarioError, match=r"^initial.q: expected 2 finite numbers"):
        load_scenario(f)
    # alias bombs (9^9 leaves if expanded): neither the checks nor the message may expand them
    anchors = ["&a [x, x, x, x, x, x, x, x, x]"] + [
        f"&{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]" for p, c in zip("abcdefgh", "bcdefghi")]
    f.write_text("reference: [" + ", ".join(anchors) + "]\n")
    start = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"^reference: expected 1 or 2 expressions .*, got 9"):
        load_scenario(f)
    f.write_text("constraints: {position: {lo: [" + ", ".join(anchors[:8]) + "], hi: *h}}\n")
    with pytest.raises(ScenarioError, match=r"^constraints.position.lo: expected 1 or 2 expressions"):
        load_scenario(f)
    f.write_text("junk: [" + ", ".join(anchors) + "]\n")
    with pytest.raises(ScenarioError, match=r"^junk: unknown key$"):
        load_scenario(f)
    assert time.perf_counter() - start < 5.0  # generous; milliseconds in fact


def test_deeply_nested_input_is_refused(tmp_path):
    f = tmp_path / "deep.yaml"
    f.write_text("reference: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match="nested too deeply"):
        load_scenario(f)
    deep = "t"
    for _ in range(5000):
        deep = {"x": deep}
    with pytest.raises(ScenarioError, match="nested too deeply"):
        load_scenario({"reference": deep})


def test_loader_does_not_mutate_its_inputs():
    src = {"model": {"lc1": 1.0}}
    ov = {"model": {"lc2": 1.0}}
    load_scenario(src, overrides=ov)
    assert src == {"model": {"lc1": 1.0}} and ov == {"model": {"lc2": 1.0}}


def test_initial_state_on_the_bound_counts_as_outside():
    # exactly on hi(0) = 0.45: "strictly inside" is required (mapping eq. 7 needs x < hi); since
    # issue 15 such a start loads (it was refused before) and is noted as beginning in recovery
    on = load_scenario({"initial": {"q": [0.45, 0.1]}})
    assert on.start.kind == "bounds" and "not strictly inside" in on.notes[0]
    # just inside is inside (npcsc: the tracking-error map, which e1 = 9.0 would leave, is not used)
    near = load_scenario({"initial": {"q": [0.4499, 0.1]}, "controller": {"law": "npcsc"}})
    assert math.isclose(near.q0[0], 0.4499) and near.start.inside
    # npftcsc: that e1 = 9.0 lies outside the tracking bounds (-2.5, 2.5): a re-planned funnel
    assert load_scenario({"initial": {"q": [0.4499, 0.1]}}).start.kind == "funnel"
    assert np.all(np.isfinite(load_scenario({}).signals.sample(np.linspace(0, 20, 101)).trk_dlo))


# --- the up-front check of the signals over the run (arm_scenario.signal_check) ---------------------

def _refusal(mapping) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(mapping, presets=("paper", "robust_1khz"))   # the names ftc_controller knows
    return info.value


def test_run_check_names_the_item_the_joint_the_time_and_the_value():
    # d/dt exp(1000 t) overflows once 1000 t > 709.78 - ln 1000 = 702.875: first at t = 0.703 s
    err = _refusal({"constraints": {"position": {"hi": ["0.45 + 0.1*sin(t)", "exp(1000*t)"]}}})
    assert (err.key, err.value) == ("constraints.position.hi[1]", "exp(1000*t)")
    assert str(err) == ("constraints.position.hi[1]: time derivative not finite at t = 0.703 s "
                        "(inf, joint 2) (got 'exp(1000*t)')")


def test_run_check_refuses_a_pole_between_control_instants():
    # 2 + 0.001/(t - 5.0005): 0 at t = 5.000 s, 4 at 5.001 s, derivative -4000 at both
    err = _refusal({"constraints": {"tracking": {"hi": "2 + 0.001/(t - 5.0005)"}}})
    assert err.key == "constraints.tracking.hi"
    assert "a pole or a change faster than the 0.001 s check grid between t = 5 s and 5.001 s" in str(err)


def test_run_check_grid_steps_at_most_1_ms_at_a_slow_control_rate():
    # at 10 Hz the control instants are 0.1 s apart; the grid splits them into 1 ms steps
    err = _refusal({"rate_hz": 10, "constraints": {"tracking": {"hi": "2 + 0.001/(t - 5.0005)"}}})
    assert "check grid between t = 5 s and 5.001 s" in str(err)


def test_run_check_covers_the_scenarios_own_duration_only():
    # lo = t - 25 reaches hi = 1 - 0.5 sin(0.5 t) after the paper's 20 s: accepted; a 30 s run is not
    bound = {"constraints": {"velocity": {"lo": ["-1 + 0.5*cos(0.5*t)", "t - 25"]}}}
    assert load_scenario(bound).duration == 20.0
    err = _refusal({**bound, "duration": 30.0})
    assert err.key == "constraints.velocity"
    assert str(err).startswith("constraints.velocity: lo >= hi for joint 2 at t = 25.")


def test_run_check_of_a_long_run_uses_a_coarser_grid_and_still_passes_the_paper():
    s = load_scenario({"duration": 2000.0})             # 2,000,001 instants > 200,001 grid points
    assert s.duration == 2000.0
    err = _refusal({"duration": 2000.0, "constraints": {"velocity": {"lo": "t - 1500"}}})
    assert err.key == "constraints.velocity"
