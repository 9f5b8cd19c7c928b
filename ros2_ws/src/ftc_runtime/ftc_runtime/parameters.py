"""The ROS half of the parameter engine: a schema entry on a live rclpy node.

The pure half, the schema files and the checks every layer shares, is
:mod:`arm_scenario.spec`. Here:

- :func:`descriptor`: a :class:`~arm_scenario.spec.ParamSpec` as a
  ``ParameterDescriptor`` (description with unit and equation,
  ``FloatingPointRange``/``IntegerRange`` for numbers, ``read_only``,
  additional constraints for what a ROS range cannot say);
- :func:`declare_specs`: every spec of a schema declared on a node;
- :func:`normalize` and :func:`type_error`: a set request's values as the
  schema holds them, and the refusal of a wrong type that says what to write;
- :class:`AtomicParameterService`: rclpy's parameter services with a
  multi-parameter ``set_parameters`` applied all or nothing.

The controller's whole-request validation and atomic swap
(``ftc_controller.params``) build on these.
"""

from __future__ import annotations

import array

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter
from rclpy.parameter_service import ParameterService

__all__ = ["ROS_TYPES", "TYPE_WORDS", "descriptor", "declare_specs", "normalize", "type_error",
           "AtomicParameterService"]

#: schema type -> ROS ParameterType.
ROS_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "integer": ParameterType.PARAMETER_INTEGER,
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "integer array": ParameterType.PARAMETER_INTEGER_ARRAY,
    "double array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string array": ParameterType.PARAMETER_STRING_ARRAY,
}
#: ROS ParameterType -> words for error texts.
TYPE_WORDS = {
    ParameterType.PARAMETER_NOT_SET: "no value", ParameterType.PARAMETER_BOOL: "a bool",
    ParameterType.PARAMETER_INTEGER: "an integer", ParameterType.PARAMETER_DOUBLE: "a double",
    ParameterType.PARAMETER_STRING: "a string", ParameterType.PARAMETER_BYTE_ARRAY: "a byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "a bool array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "an integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "a double array",
    ParameterType.PARAMETER_STRING_ARRAY: "a string array",
}


def normalize(spec, value):
    """A parameter value as the schema holds it (arrays as lists of Python scalars)."""
    if spec.is_array and value is not None and not isinstance(value, (str, bytes)):
        return list(value)
    return value


def descriptor(spec, *, read_only: bool | None = None,
               dynamic_typing: bool = False) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one schema entry.

    ``read_only`` (default: the spec's) and ``dynamic_typing`` (a node that
    coerces values itself, such as the simulator taking ``-p rate_hz:=500``)
    override the spec.
    """
    d = ParameterDescriptor(name=spec.name, type=ROS_TYPES[spec.type],
                            description=spec.ros_description(),
                            read_only=spec.read_only if read_only is None else read_only,
                            additional_constraints=spec.constraints_text(),
                            dynamic_typing=dynamic_typing)
    if spec.range is not None and not spec.is_array and not dynamic_typing:
        lo, hi = spec.range
        if spec.type == "double":
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                         step=0.0)]
        elif spec.type == "integer":
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    return d


def declare_specs(node, specs, **descriptor_options) -> dict:
    """Declare every spec on ``node`` at its default; ``{name: value}`` as declared (start-up
    overrides, ``--params-file`` and ``-p``, win). ``descriptor_options``: see :func:`descriptor`."""
    return {s.name: node.declare_parameter(s.name, s.default,
                                           descriptor(s, **descriptor_options)).value
            for s in specs}


def type_error(spec, pvalue_type: int, value) -> str:
    """The refusal of a value of the wrong ROS type, saying what to write."""
    hint = ""
    if spec.type == "double" and pvalue_type == ParameterType.PARAMETER_INTEGER:
        hint = f" (write {value}.0 for a double)"
    elif spec.type == "double array" and pvalue_type == ParameterType.PARAMETER_INTEGER_ARRAY:
        hint = " (write every item with a decimal point, e.g. [1.0, 2.0])"
    elif spec.type == "string array" and pvalue_type == ParameterType.PARAMETER_STRING:
        hint = f" (write a list, e.g. ['{value}'])"
    return (f"{spec.name}: wrong type: expected {TYPE_WORDS[ROS_TYPES[spec.type]]}, got "
            f"{TYPE_WORDS.get(pvalue_type, str(pvalue_type))} {value!r}{hint}")


class AtomicParameterService(ParameterService):
    """rclpy's parameter services, with ``set_parameters`` all-or-nothing per request.

    ``gate``: the node's request checker, with ``precheck(msgs) -> error | None`` (names,
    read-only, types of the ``rcl_interfaces/Parameter`` messages, before rclpy sees them)
    and ``note`` (text an accepted request answers with, set by its callbacks).

    A multi-parameter ``set_parameters`` request is applied as one
    ``set_parameters_atomically``: every result then carries the same
    outcome, and a refusal's reason names the parameter at fault. Setting a
    read-only parameter to the value it has is accepted as a no-op (so a
    ``dump`` loads back); any other value is refused.
    """

    def __init__(self, node, gate):
        self._gate = gate
        super().__init__(node)

    def _read_only_unchanged(self, msg) -> bool:
        node = self._get_node()
        if not node.has_parameter(msg.name) or not node.describe_parameter(msg.name).read_only:
            return False
        if msg.value.type != node.get_parameter(msg.name).type_.value:
            return False
        new = Parameter.from_parameter_msg(msg).value
        old = node.get_parameter(msg.name).value
        listy = (list, tuple, array.array)
        return (list(new) if isinstance(new, listy) else new) == \
            (list(old) if isinstance(old, listy) else old)

    def _apply(self, msgs) -> SetParametersResult:
        node = self._get_node()
        # a read-only parameter "set" to its current value (a dump loaded back) is a no-op
        msgs = [p for p in msgs if not self._read_only_unchanged(p)]
        err = self._gate.precheck(msgs)
        if err:
            return SetParametersResult(successful=False, reason=err)
        if not msgs:
            return SetParametersResult(successful=True)
        self._gate.note = ""
        try:
            result = node.set_parameters_atomically([Parameter.from_parameter_msg(p) for p in msgs])
            if result.successful and self._gate.note:
                # shown by ros2 param set as "Set parameter successful: <reason>"
                result = SetParametersResult(successful=True, reason=self._gate.note)
            return result
        except ParameterNotDeclaredException as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # a request never crashes the node
            return SetParametersResult(successful=False, reason=f"cannot set: {exc!r}")

    def _set_parameters_callback(self, request, response):
        if not request.parameters:
            return response
        result = self._apply(request.parameters)
        response.results = [SetParametersResult(successful=result.successful, reason=result.reason)
                            for _ in request.parameters]
        return response

    def _set_parameters_atomically_callback(self, request, response):
        response.result = self._apply(request.parameters)
        return response

