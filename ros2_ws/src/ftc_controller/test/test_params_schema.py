"""The parameter schema: defaults, generated files, validation, the preset rule (no ROS)."""

import math

import numpy as np
import pytest

from ftc_controller import schema
from ftc_controller.core import presets
from ftc_controller.core.law import init_state, make_config, step
from ftc_controller.core.rbf import grid_layout
from arm_scenario.scenario import default_scenario_path, load_scenario
from ftc_controller.settings import build_settings, model_from_values, settings_from_defaults


def _values(**changes):
    v = schema.defaults()
    v.update(changes)
    return v


def test_schema_module_imports_no_rclpy():
    import subprocess
    import sys

    code = ("import sys, ftc_controller.schema, ftc_controller.settings, ftc_controller.loop; "
            "sys.exit(1 if any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules) else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_defaults_agree_with_paper_scenario():
    s = load_scenario(default_scenario_path())
    v = schema.defaults()
    m = model_from_values(v)
    assert (m.m1, m.m2, m.l1, m.l2, m.lc1, m.lc2, m.I1, m.I2, m.g) == \
        (s.model.m1, s.model.m2, s.model.l1, s.model.l2, s.model.lc1, s.model.lc2, s.model.I1,
         s.model.I2, s.model.g)
    assert tuple(v["reference"]) == s.reference.texts
    for kind in ("position", "velocity", "tracking"):
        pair = getattr(s.signals, kind)
        for side in ("lo", "hi"):
            texts = v[f"constraints.{kind}.{side}"]
            assert tuple(texts * 2 if len(texts) == 1 else texts) == getattr(pair, side).texts
    assert {k: v[f"rbf.{k}"] for k in ("grid", "lo", "hi", "width")} == s.rbf
    assert v["law"] == s.controller["law"]
    assert v["rate_hz"] == s.rate_hz


def test_the_schema_file_restates_none_of_the_papers_numbers():
    import yaml

    entries = yaml.safe_load(schema.SCHEMA_FILE.read_text())["parameters"]
    backed = {k for k, e in entries.items() if "scenario" in e}
    assert {"reference", "rate_hz", "law", "rbf.grid", "constraints.position.lo", "model.m1"} <= backed
    # only the inertias keep a default (0 = m l^2 / 4), for a scenario that gives none
    assert {k for k in backed if "default" in entries[k]} == {"model.I1", "model.I2"}
    # gains and options come from the preset, not the file
    assert not [k for k, e in entries.items() if e.get("preset") and "default" in e]


def test_every_gain_a_node_accepts_the_law_accepts():
    # the node's ranges (parameters.yaml) lie inside the law's own specs (core/gains.yaml)
    from ftc_controller.core.gain_specs import LAW_GAIN_SPECS, checked_gains

    for name, law in LAW_GAIN_SPECS.items():
        node = schema.SPECS[name]
        (lo, hi), (law_lo, law_hi) = node.range, law.range
        assert lo > law_lo or (lo == law_lo and (node.lo_open or not law.lo_open)), name
        assert hi < law_hi or (hi == law_hi and (node.hi_open or not law.hi_open)), name
    ends = {n: (s.range[0] if not s.lo_open else s.range[0] + 1e-3) for n, s in schema.SPECS.items()
            if n in LAW_GAIN_SPECS}
    assert checked_gains(ends) == ends   # the node's lowest values pass the law's check


def test_gain_and_option_defaults_are_the_default_preset():
    p = presets.preset(schema.DEFAULT_PRESET)
    v = schema.defaults()
    for name, value in p["gains"].items():
        assert v[name] == value
    for key, value in p["options"].items():
        assert schema.from_param_value(key, v[key]) == value
    assert v["preset"] == schema.DEFAULT_PRESET


def test_every_core_gain_and_option_has_a_typed_spec():
    for name in presets.GAIN_NAMES:
        assert schema.SPECS[name].type == "double" and schema.SPECS[name].range is not None
    import yaml

    entries = yaml.safe_load(schema.SCHEMA_FILE.read_text())["parameters"]
    for key in presets.OPTIONS:  # a new option of the core must get its range here
        assert key in entries, f"add an entry for option {key!r} to {schema.SCHEMA_FILE.name}"
    assert set(schema.PRESET_KEYS) == set(presets.GAIN_NAMES) | set(presets.OPTIONS)


def test_names_tools_rely_on_are_declared():
    # shared/spec/system.md "Parameter names that tools rely on"
    for name in ("joints", "law", "preset", "k1", "k2", "k3", "k4", "k5", "k6", "k7", "omega",
                 "gamma", "p", "eta", "reference", "constraints.position.lo",
                 "constraints.position.hi", "constraints.velocity.lo", "constraints.velocity.hi",
                 "constraints.tracking.lo", "constraints.tracking.hi", "torque_limit"):
        assert name in schema.SPECS


def test_every_spec_has_a_description_and_a_valid_default():
    for s in schema.PARAMETERS:
        assert s.description, s.name
        assert s.check(s.default) is None, s.name
    assert schema.check(schema.defaults()).ok


def test_generated_yaml_and_doc_are_fresh():
    assert schema.config_path().read_text() == schema.yaml_text(), \
        "config/ftc_controller.yaml is stale: python -m ftc_controller.schema --write-docs"
    assert schema.doc_path().read_text() == schema.markdown_text(), \
        "doc/parameters.md is stale: python -m ftc_controller.schema --write-docs"


def test_generated_yaml_holds_every_default():
    import yaml

    doc = yaml.safe_load(schema.yaml_text())["ftc_controller"]["ros__parameters"]

    def get(name):
        node = doc
        for part in name.split("."):
            node = node[part]
        return node

    for s in schema.PARAMETERS:
        assert get(s.name) == s.default, s.name


@pytest.mark.parametrize("name, value, words", [
    ("p", 1.2, ["p", "1.2", "0.0 < p < 1.0"]),
    ("p", 1.0, ["p", "1.0"]),             # open end: finite-time needs p < 1
    ("p", 0.0, ["p", "0.0"]),
    ("omega", 0.0, ["omega", "0.0"]),
    ("k2", 7, ["k2", "integer 7", "7.0"]),  # a ROS double refuses an integer
    ("gamma", -1.0, ["gamma", "-1.0"]),
    ("law", "pid", ["law", "pid", "npftcsc"]),
    ("preset", "nope", ["preset", "nope"]),
    ("torque_limit", [10.0], ["torque_limit", "2 items"]),
    ("torque_limit", [10.0, 0.0], ["torque_limit[1]", "0.0"]),
    ("rbf.grid", [3, 3, 3], ["rbf.grid", "4 items"]),
    ("rbf.lo", [-1.0, -1.0, 2.0, -1.5], ["rbf.lo[2]", "rbf.hi[2]"]),
    ("rbf.grid", [15, 15, 15, 15], ["rbf.grid", "50625 neurons"]),
    ("reference", ["0.5*sin(t)", "t", "t"], ["reference", "3"]),
    ("constraints.position.hi", ["__import__('os')"], ["constraints.position.hi[0]", "__import__"]),
    ("constraints.velocity.lo", ["foo(t)"], ["constraints.velocity.lo[0]", "foo"]),
    ("constraints.position.hi", ["-1"], ["constraints.position", "joint1", "t = 0"]),
    ("reference", ["0.9"], ["reference", "0.9", "position bounds"]),
    ("joints", ["joint1", "joint1"], ["joints", "unique"]),
    ("joints", ["a", "b", "c"], ["joints", "2 joints"]),
    ("rate_hz", 0.5, ["rate_hz", "0.5"]),
])
def test_check_refuses_naming_parameter_and_value(name, value, words):
    result = schema.check(_values(**{name: value}))
    assert not result.ok
    for w in words:
        assert w in result.reason, (w, result.reason)


def test_p_need_not_be_a_ratio_of_odd_integers():
    # the law uses sig(x)^p = sign(x)|x|^p, defined for any real p (control_law.md notation)
    assert schema.check(_values(p=0.5)).ok
    assert "odd integers" in schema.SPECS["p"].constraints_text()


def test_bounds_change_refused_when_it_puts_the_state_outside():
    q, dq = [0.2, 0.1], [0.4, 0.5]
    ok = schema.check(_values(**{"constraints.position.hi": ["0.5"]}), t=1.0, q=q, dq=dq,
                      changed={"constraints.position.hi"})
    assert ok.ok
    bad = schema.check(_values(**{"constraints.position.hi": ["0.15"], "reference": ["0.0"]}),
                       t=1.0, q=q, dq=dq, changed={"constraints.position.hi", "reference"})
    assert not bad.ok and "joint1" in bad.reason and "0.2" in bad.reason
    # a gain change while the state is outside its bounds is not refused for that
    outside = schema.check(_values(k2=6.0), t=1.0, q=[0.9, 0.1], dq=dq, changed={"k2"})
    assert outside.ok


def test_expand_request_applies_preset_except_overridden():
    cur = _values(k2=9.0, k3=9.0)
    out = schema.expand_request(cur, {"preset": "paper", "k3": 4.0})
    assert out["k2"] == presets.preset("paper")["gains"]["k2"]   # the preset's value
    assert out["k3"] == 4.0                                       # overridden in the request
    assert set(schema.PRESET_KEYS) <= set(out)
    assert schema.expand_request(cur, {"k2": 1.0}) == {"k2": 1.0}  # no preset: only what it names


def test_settings_build_the_law_config_of_the_values():
    s = settings_from_defaults(k2=6.0, law="npcsc")
    assert s.law.gains["k2"] == 6.0
    assert s.law.gains["k1"] == 0.0 and s.law.law == "npcsc"   # NPCSC zeroes k1, k3, k5, k7
    assert s.law.rbf.size == 81 and s.law.dt == pytest.approx(1e-3)
    assert s.torque_limit.tolist() == schema.SPECS["torque_limit"].default


def test_settings_law_equals_core_make_config_from_the_scenario():
    # the node's config and the offline one agree on a step (thin adapter)
    sc = load_scenario(default_scenario_path())
    ref = make_config(law="npftcsc", preset="paper", gains={}, model=sc.model,
                      rbf=grid_layout(**sc.rbf), signals=sc.signals, dt=sc.dt)
    mine = settings_from_defaults().law
    q, dq = np.array([0.2, 0.1]), np.array([0.4, 0.5])
    a = step(0.0, q, dq, init_state(0.0, q, dq, ref), ref)[0]
    b = step(0.0, q, dq, init_state(0.0, q, dq, mine), mine)[0]
    np.testing.assert_allclose(a, b, rtol=0, atol=0)


def test_rbf_layout_reused_when_unchanged_and_key_changes_otherwise():
    a = settings_from_defaults()
    v = dict(a.values)
    v["k2"] = 6.0
    b = build_settings(v, previous=a)
    assert b.law.rbf is a.law.rbf and b.rbf_key == a.rbf_key
    v["rbf.width"] = 0.5
    c = build_settings(v, previous=b)
    assert c.rbf_key != b.rbf_key and c.law.rbf is not b.law.rbf


def test_descriptor_text_states_unit_equation_and_open_ends():
    s = schema.SPECS["omega"]
    assert "[s]" in s.ros_description() and "eq. 15" in s.ros_description()
    assert "0.0 < omega" in s.constraints_text()
    # defaults follow the default preset; the paper's own value (no cap) is infinite
    from ftc_controller.core.presets import OPTION_DEFAULTS, preset
    assert schema.SPECS["inv_je_max"].default == preset(schema.DEFAULT_PRESET)["options"]["inv_je_max"]
    assert math.isinf(OPTION_DEFAULTS["inv_je_max"])


# --- the up-front check over check_horizon (rule signals_hold_over_horizon) ----------------

_HORIZON_REFUSALS = [
    # d/dt exp(1000 t) overflows once 1000 t > 709.78 - ln 1000 = 702.875: at t = 0.703 s
    ({"constraints.position.hi": ["0.45 + 0.1*sin(t)", "exp(1000*t)"]},
     "constraints.position.hi[1]: time derivative not finite at t = 0.703 s (inf, joint 2); "
     "checked over check_horizon = 60 s from t = 0 s (constraints.position.hi = 'exp(1000*t)')"),
    # lo = t - 2.8 reaches hi = 1 at t = 3.8 s
    ({"constraints.velocity.lo": ["-1", "t - 2.8"], "constraints.velocity.hi": ["1"]},
     "constraints.velocity: lo >= hi for joint 2 at t = 3.8 s (1 >= 1); checked over "
     "check_horizon = 60 s from t = 0 s (lo = 't - 2.8', hi = '1')"),
    # 0.3 + 0.1 t meets 0.45 + 0.1 sin t between t = 2.267 s and 2.268 s
    ({"reference": ["0.5*sin(t)", "0.3 + 0.1*t"]},
     "reference[1]: leaves the position bounds at t = 2.268 s (y_d = 0.5268 not strictly inside "),
    # 1/(t - 5)**2 is infinite on the grid point t = 5 s
    ({"constraints.tracking.hi": ["0.1 + 1/(t - 5)**2"]},
     "constraints.tracking.hi: not finite at t = 5 s (inf, joint 1)"),
    # a pole between the grid points 5.000 and 5.001 s
    ({"constraints.tracking.hi": ["2 + 0.001/(t - 5.0005)"]},
     "constraints.tracking.hi: a pole or a change faster than the 0.001 s check grid between "
     "t = 5 s and 5.001 s"),
]


@pytest.mark.parametrize("changes,message", _HORIZON_REFUSALS, ids=[m[:40] for _, m in _HORIZON_REFUSALS])
def test_check_refuses_signals_that_fail_within_the_horizon(changes, message):
    result = schema.check(_values(**changes))
    assert not result.ok
    assert result.reason.startswith(message), result.reason


def test_check_horizon_bounds_the_check_and_zero_disables_it():
    pole = {"constraints.tracking.hi": ["0.1 + 1/(t - 5)**2"]}
    assert schema.check(_values(check_horizon=4.9, **pole)).ok      # [0, 4.9] s holds
    assert not schema.check(_values(check_horizon=5.0, **pole)).ok
    assert schema.check(_values(check_horizon=0.0, **pole)).ok      # disabled
    assert "check_horizon: 600.1 is out of range" in schema.check(_values(check_horizon=600.1)).reason
    assert "check_horizon: -1.0 is out of range" in schema.check(_values(check_horizon=-1.0)).reason


def test_horizon_starts_at_the_latest_state_time():
    # lo = t - 2.8 < hi = 1 until t = 3.8 s: from t = 1 s a 2 s horizon holds, a 3 s one does not
    v = _values(**{"constraints.velocity.lo": ["-1", "t - 2.8"], "constraints.velocity.hi": ["1"]},
                check_horizon=2.0)
    assert schema.check(v, t=1.0).ok
    bad = schema.check({**v, "check_horizon": 3.0}, t=1.0)
    assert "lo >= hi for joint 2 at t = 3.8 s" in bad.reason and "from t = 1 s" in bad.reason


def test_horizon_check_runs_when_a_signal_or_the_horizon_changes_only():
    pole = _values(check_horizon=60.0, **{"constraints.tracking.hi": ["0.1 + 1/(t - 5)**2"]})
    assert schema.check(pole, changed={"k2"}).ok                    # accepted before: not re-checked
    assert not schema.check(pole, changed={"check_horizon"}).ok
    assert not schema.check(pole, changed={"constraints.tracking.hi"}).ok


def test_paper_defaults_pass_the_longest_horizon():
    assert schema.check(_values(check_horizon=600.0)).ok
