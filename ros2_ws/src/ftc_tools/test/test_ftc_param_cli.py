"""``scripts/ftc_param.py``: the ros2 param verbs and their output, against a real controller."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterType

from ftc_controller.testing import ControllerProcess
from ftc_tools.param_client import (format_descriptor, format_get, parameter_value_from_string,
                                    python_value)

ROOT = Path(__file__).resolve().parents[4]
SCRIPT = ROOT / "scripts" / "ftc_param.py"
NODE = "/ftc_controller"


def _cli(env, *args, timeout=60):
    return subprocess.run([sys.executable, str(SCRIPT), "--timeout", "20", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("text, type_, value", [
    # ros2param's typing of `ros2 param set` values (api.get_parameter_value)
    ("7", ParameterType.PARAMETER_INTEGER, 7),
    ("7.0", ParameterType.PARAMETER_DOUBLE, 7.0),
    ("[1.0, 2.0]", ParameterType.PARAMETER_DOUBLE_ARRAY, [1.0, 2.0]),
    ("[3, 3]", ParameterType.PARAMETER_INTEGER_ARRAY, [3, 3]),
    ("true", ParameterType.PARAMETER_BOOL, True),
    ("npcsc", ParameterType.PARAMETER_STRING, "npcsc"),
    ("['0.5*sin(t)', 't']", ParameterType.PARAMETER_STRING_ARRAY, ["0.5*sin(t)", "t"]),
    ("[1, 2.0]", ParameterType.PARAMETER_STRING, "[1, 2.0]"),      # mixed: kept as text
    ("0.45 + 0.1*sin(t)", ParameterType.PARAMETER_STRING, "0.45 + 0.1*sin(t)"),
])
def test_values_are_typed_like_ros2_param_set(text, type_, value):
    pv = parameter_value_from_string(text)
    assert pv.type == type_ and python_value(pv) == value


def test_get_and_describe_text_match_ros2param():
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

    assert format_get(parameter_value_from_string("5.0")) == "Double value is: 5.0"
    assert format_get(parameter_value_from_string("[1.0, 2.0]")) == \
        "Double values are: array('d', [1.0, 2.0])"
    d = ParameterDescriptor(name="p", type=ParameterType.PARAMETER_DOUBLE, description="exp",
                            read_only=True, additional_constraints="0 < p < 1",
                            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)])
    assert format_descriptor(d) == [
        "Parameter name: p", "  Type: double", "  Description: exp", "  Constraints:",
        "    Read only: true", "    Min value: 0.0", "    Max value: 1.0",
        "    Additional constraints: 0 < p < 1"]


@pytest.mark.ros
def test_ftc_param_verbs_against_the_controller(ros_env, tmp_path):
    proc = ControllerProcess(ros_env, log_path=tmp_path / "controller.log")
    try:
        r = _cli(ros_env, "set", NODE, "k2", "7.0")
        assert (r.returncode, r.stdout.strip()) == (0, "Set parameter successful"), r.stderr
        r = _cli(ros_env, "get", NODE, "k2")
        assert (r.returncode, r.stdout.strip()) == (0, "Double value is: 7.0")

        r = _cli(ros_env, "set", NODE, "k2", "7")          # integer for a double: refused
        assert r.returncode == 1
        assert r.stderr.startswith("Setting parameter failed: k2:") and "7.0" in r.stderr
        r = _cli(ros_env, "set", NODE, "p", "1.2")
        assert r.returncode == 1 and r.stderr.startswith("Setting parameter failed: p: 1.2")
        r = _cli(ros_env, "set", NODE, "constraints.position.hi", "[\"__import__('os')\"]")
        assert r.returncode == 1 and "Setting parameter failed: constraints.position.hi[0]" \
            in r.stderr and "__import__" in r.stderr

        r = _cli(ros_env, "describe", NODE, "p")
        lines = r.stdout.splitlines()
        assert lines[:2] == ["Parameter name: p", "  Type: double"]
        assert lines[2].startswith("  Description: finite-time exponent")
        assert "  Constraints:" in lines and "    Min value: 0.0" in lines \
            and "    Max value: 1.0" in lines

        bad = tmp_path / "bad.yaml"      # one bad value: nothing of the file may apply
        bad.write_text("/ftc_controller:\n  ros__parameters:\n    k3: 4.0\n    omega: 0.0\n")
        r = _cli(ros_env, "load", NODE, str(bad))
        assert r.returncode == 1 and "Setting parameters atomically failed: omega" in r.stderr
        r = _cli(ros_env, "get", NODE, "k3")
        assert r.stdout.strip() == "Double value is: 5.0"

        r = _cli(ros_env, "dump", NODE, "--output-dir", str(tmp_path / "dump"))
        assert r.returncode == 0, r.stderr
        dumped = yaml.safe_load((tmp_path / "dump" / "ftc_controller.yaml").read_text())
        params = dumped[NODE]["ros__parameters"]
        assert params["k2"] == 7.0 and params["constraints"]["position"]["hi"] == \
            ["0.45 + 0.1*sin(t)"] and params["use_sim_time"] is True
        params["k3"] = 4.5                # a dump, edited, loads back (read-only ones unchanged)
        good = tmp_path / "good.yaml"
        good.write_text(yaml.safe_dump(dumped))
        r = _cli(ros_env, "load", NODE, str(good))
        assert r.returncode == 0, r.stderr
        assert "Set parameter k3 successful" in r.stdout.splitlines()
        r = _cli(ros_env, "get", NODE, "k3")
        assert r.stdout.strip() == "Double value is: 4.5"

        r = _cli(ros_env, "list", NODE)
        assert "  k2" in r.stdout.splitlines() and "  rbf.grid" in r.stdout.splitlines()
        r = _cli(ros_env, "get", NODE, "no_such_parameter")
        assert r.returncode == 1 and "Parameter not set" in r.stderr
    finally:
        proc.stop()


@pytest.mark.ros
def test_missing_node_is_reported_within_the_timeout(ros_env):
    r = subprocess.run([sys.executable, str(SCRIPT), "--timeout", "1", "get", "/nobody", "k2"],
                       env=ros_env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr.startswith("Node not found: /nobody did not appear within 1 s")
