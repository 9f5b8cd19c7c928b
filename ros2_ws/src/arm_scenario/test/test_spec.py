"""The pure parameter engine: schema files, scenario-backed defaults, checks naming field and value."""

import math

import pytest
import yaml

from arm_scenario.scenario import default_scenario_path, load_scenario
from arm_scenario.spec import ParamSpec, SpecError, load_specs, parameters_file_text, scenario_values

SCHEMA = """
parameters:
  rate_hz:
    type: double
    scenario: rate_hz
    description: control rate
    unit: Hz
    range: [1.0, 1.0e+5]
  initial.q:
    type: double array
    scenario: initial.q
    description: initial positions
  model.I1:
    type: double
    scenario: model.I1
    default: 0.0
    description: inertia; 0 = m l^2 / 4
  bounds:
    type: string array
    scenario: constraints.position.lo
    description: lower position bound
    expression: true
  gain:
    type: double
    default: 2.0
    range: [0.0, 1.0]
    hi_open: true
    description: a gain
"""


@pytest.fixture()
def schema_file(tmp_path):
    path = tmp_path / "parameters.yaml"
    path.write_text(SCHEMA)
    return path


def test_scenario_entries_default_to_the_papers_scenario_file(schema_file):
    paper = yaml.safe_load(default_scenario_path().read_text())
    specs = {s.name: s for s in load_specs(schema_file)}
    assert specs["rate_hz"].default == float(paper["rate_hz"])
    assert isinstance(specs["rate_hz"].default, float)
    assert specs["initial.q"].default == [float(x) for x in paper["initial"]["q"]]
    assert specs["bounds"].default == [paper["constraints"]["position"]["lo"]]   # one text, listed
    assert specs["model.I1"].default == 0.0          # the paper file has no I1: the file's default
    assert specs["gain"].default == 2.0 and specs["rate_hz"].unit == "Hz"
    assert specs["rate_hz"].range == (1.0, 1e5)


def test_another_scenario_fills_other_defaults_and_scenario_values_follow_it(schema_file):
    other = {"rate_hz": 500, "initial": {"q": [0.0, 0.3]},
             "constraints": {"position": {"lo": ["-1", "-2"]}}}
    specs = load_specs(schema_file, scenario=other)
    assert {s.name: s.default for s in specs}["rate_hz"] == 500.0
    values = scenario_values(specs, other)
    assert values == {"rate_hz": 500.0, "initial.q": [0.0, 0.3], "bounds": ["-1", "-2"]}
    sc = load_scenario(default_scenario_path())
    assert scenario_values(specs, sc.raw)["model.I1"] == pytest.approx(sc.model.I1)


def test_checks_name_the_field_and_the_value(schema_file):
    specs = {s.name: s for s in load_specs(schema_file)}
    assert specs["gain"].check(1.0) == "gain: 1.0 is out of range, must satisfy 0.0 <= gain < 1.0"
    assert specs["gain"].check(2) == "gain: expected a double, got integer 2 (write 2.0 for a double)"
    assert specs["rate_hz"].check(math.nan) == "rate_hz: NaN is not a value"
    assert "bounds[1]" in specs["bounds"].check(["t", "t +"])
    assert specs["initial.q"].check([0.1, "x"]).startswith("initial.q: expected a double array")


@pytest.mark.parametrize("entry, message", [
    ("{type: double, default: 1.0, ragne: [0, 1]}", r"bad.yaml: parameters.x: unknown field\(s\) \['ragne'\]"),
    ("{type: float, default: 1.0}", "parameters.x: x: unknown type 'float'"),
    ("{type: double, default: 1.0, range: [0, 1.0e5]}", r"parameters.x: range: expected \[lo, hi\] numbers"),
    ("{type: double}", "parameters.x: no default"),
])
def test_a_bad_schema_file_is_refused_naming_file_and_field(tmp_path, entry, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"parameters:\n  x: {entry}\n")
    with pytest.raises(SpecError, match=message):
        load_specs(bad)


def test_old_style_type_names_are_refused():
    with pytest.raises(ValueError):
        ParamSpec("y", "double[]", [], "old-style type name")


def test_parameters_file_text_is_a_ros_parameters_file_that_reads_back():
    nodes = {"arm_sim": {"rate_hz": 1000.0, "initial.q": [0.2, 0.1], "initial.dq": [0.4, 0.5]},
             "ftc_controller": {"reference": ["1"], "constraints.position.lo": ["-1"], "law": "npcsc"}}
    doc = yaml.safe_load(parameters_file_text(nodes, "header"))
    assert doc["arm_sim"]["ros__parameters"] == {"rate_hz": 1000.0,
                                                 "initial": {"q": [0.2, 0.1], "dq": [0.4, 0.5]}}
    ctl = doc["ftc_controller"]["ros__parameters"]
    assert ctl["reference"] == ["1"] and ctl["constraints"]["position"]["lo"] == ["-1"]
