"""The ROS half of the parameter engine: descriptors and type refusals from a schema entry."""

from rcl_interfaces.msg import ParameterType

from arm_scenario.spec import ParamSpec
from ftc_runtime.parameters import descriptor, normalize, type_error


def test_a_descriptor_carries_description_unit_equation_range_and_constraints():
    spec = ParamSpec("p", "double", 0.5, "finite-time exponent", unit="", eq="eq. 6",
                     range=(0.0, 1.0), lo_open=True, hi_open=True, notes="p < 1")
    d = descriptor(spec)
    assert d.name == "p" and d.type == ParameterType.PARAMETER_DOUBLE and not d.read_only
    assert d.description == "finite-time exponent (eq. 6)"
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 1.0)
    assert "0.0 < p < 1.0" in d.additional_constraints and "p < 1" in d.additional_constraints


def test_a_self_coercing_node_gets_dynamic_typing_and_no_ros_range():
    spec = ParamSpec("rate_hz", "double", 1000.0, "rate", unit="Hz", range=(1.0, 1e4))
    d = descriptor(spec, read_only=True, dynamic_typing=True)
    assert d.read_only and d.dynamic_typing and not d.floating_point_range
    g = descriptor(ParamSpec("grid", "integer", 3, "centres", range=(1, 15)))
    assert (g.integer_range[0].from_value, g.integer_range[0].to_value) == (1, 15)


def test_a_wrong_type_is_refused_saying_what_to_write():
    spec = ParamSpec("k2", "double", 1.0, "gain")
    assert type_error(spec, ParameterType.PARAMETER_INTEGER, 7) == \
        "k2: wrong type: expected a double, got an integer 7 (write 7.0 for a double)"
    ref = ParamSpec("reference", "string array", ["0"], "reference")
    assert type_error(ref, ParameterType.PARAMETER_STRING, "sin(t)").endswith("(write a list, e.g. ['sin(t)'])")
    assert normalize(ref, ("a", "b")) == ["a", "b"] and normalize(spec, 1.0) == 1.0
