"""The simulator's parameters declared on its node (read-only), from ``arm_sim.params``.

Moved as a block out of :mod:`arm_sim.node` (the parameter engine is being
replaced: this is the one place the node declares its parameters).
"""

from __future__ import annotations

from .params import PARAMETERS, SimConfig, load_config

__all__ = ["declare_config"]


def _types():
    from rcl_interfaces.msg import ParameterType

    return {
        "double": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
        "bool": ParameterType.PARAMETER_BOOL, "string": ParameterType.PARAMETER_STRING,
        "double[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
        "string[]": ParameterType.PARAMETER_STRING_ARRAY,
    }


def declare_config(node) -> SimConfig:
    """Declare every parameter of ``arm_sim.params.PARAMETERS`` on ``node``; the checked
    configuration (``ConfigError`` naming every bad value)."""
    from rcl_interfaces.msg import ParameterDescriptor

    types = _types()
    values = {}
    for p in PARAMETERS:
        desc = ParameterDescriptor(
            name=p.name, type=types[p.kind], read_only=True, dynamic_typing=True,
            description=p.description + (f" [{p.unit}]" if p.unit else ""))
        values[p.name] = node.declare_parameter(p.name, p.default, desc).value
    return load_config(values)
