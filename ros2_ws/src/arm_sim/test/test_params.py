"""The simulator's parameter schema: defaults, coercion, errors naming the parameter."""

import pytest
import yaml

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
    cfg = load_config({})
    assert cfg.q0 == (0.2, 0.1) and cfg.dq0 == (0.4, 0.5)
    assert cfg.disturbance == PAPER_DISTURBANCE
    assert cfg.dt == pytest.approx(1e-3) and cfg.clock == "realtime"
    assert cfg.model.I1 == pytest.approx(2.3 / 4) and cfg.model.I2 == pytest.approx(0.8 / 4)
    assert cfg.max_steps == 0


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
