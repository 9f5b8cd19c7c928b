"""The simulator's parameter schema: defaults, coercion, errors naming the parameter."""

import pytest
import yaml

from arm_scenario.scenario import default_scenario_path, load_scenario
from arm_sim.params import PAPER_DISTURBANCE, ConfigError, defaults, load_config
from ftc_msgs_py.paths import share_path


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_defaults_are_the_papers_scenario():
    # the paper's numbers are read from the scenario file, the one place they are written
    sc = load_scenario(default_scenario_path())
    cfg = load_config({})
    assert cfg.q0 == tuple(sc.q0) and cfg.dq0 == tuple(sc.dq0)
    assert cfg.disturbance == PAPER_DISTURBANCE == tuple(sc.raw["disturbance"])
    assert cfg.dt == pytest.approx(sc.dt) and cfg.clock == "realtime"
    assert cfg.model == sc.model
    assert cfg.model.I1 == pytest.approx(sc.model.m1 * sc.model.l1 ** 2 / 4)
    assert cfg.model.I2 == pytest.approx(sc.model.m2 * sc.model.l2 ** 2 / 4)
    assert cfg.max_steps == 0


def test_the_schema_file_restates_none_of_the_papers_numbers():
    from arm_sim.params import SCHEMA_FILE

    entries = yaml.safe_load(SCHEMA_FILE.read_text())["parameters"]
    backed = {k for k, e in entries.items() if "scenario" in e}
    assert {"rate_hz", "disturbance", "initial.q", "initial.dq", "model.m1", "model.lc2"} <= backed
    # only the inertias keep a default (0 = m l^2 / 4), for a scenario that gives none
    assert {k for k in backed if "default" in entries[k]} == {"model.I1", "model.I2"}


def test_config_yaml_equals_the_schema_defaults():
    doc = yaml.safe_load(share_path("arm_sim", "config", "arm_sim.yaml").read_text())
    assert _flatten(doc["arm_sim"]["ros__parameters"]) == defaults()


def test_integers_are_accepted_for_doubles():
    cfg = load_config({"rate_hz": 500, "initial.q": [0, 1], "duration": 2})
    assert cfg.rate_hz == 500.0 and cfg.q0 == (0.0, 1.0) and cfg.max_steps == 1000


def test_empty_disturbance_means_none():
    assert load_config({"disturbance": None}).disturbance == ()


def test_every_bad_parameter_is_named_with_its_value():
    with pytest.raises(ConfigError) as info:
        load_config({"rate_hz": 0.0, "clock": "fast", "torque_limit": [60.0, -1.0],
                     "initial.dq": [0.0], "model.l1": -1.0, "command_timeout": "x", "bogus": 1})
    text = str(info.value)
    for fragment in ("rate_hz: must be in (0, 10000] (got 0.0)", "clock: must be one of",
                     "torque_limit: needs 2 values, each > 0 (got [60.0, -1.0])",
                     "initial.dq: needs 2 values (got [0.0])",
                     "command_timeout: expected a finite number (got 'x')",
                     "unknown parameters ['bogus']"):
        assert fragment in text
    # the model is only built from valid numbers; its own check names model.l1
    with pytest.raises(ConfigError, match="model.l1"):
        load_config({"model.l1": -1.0})


def test_parameters_doc_is_generated_from_the_schema():
    from arm_sim.params import doc_path, doc_text

    # regenerate with: python -m arm_sim.params
    assert doc_path().read_text(encoding="utf-8") == doc_text()


def test_config_yaml_is_generated_from_the_schema():
    from arm_sim.params import config_path, config_text

    # regenerate with: python -m arm_sim.params
    assert config_path().read_text(encoding="utf-8") == config_text()
