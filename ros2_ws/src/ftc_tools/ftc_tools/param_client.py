"""The ``ros2 param`` verbs over the rcl_interfaces parameter services.

There is no ``ros2`` command line here (shared/spec/system.md), so
``scripts/ftc_param.py`` speaks the node's ``~/list_parameters``,
``~/get_parameters``, ``~/set_parameters``, ``~/set_parameters_atomically``
and ``~/describe_parameters`` services itself, with the verbs, the value
typing and the output text of ros2cli's ``ros2param`` (Jazzy):

======================  =====================================================
``list [NODE]``         ``  name`` lines (``/node:`` headers without NODE)
``get NODE NAME``       ``Double value is: 5.0``, ``Parameter not set``
``set NODE NAME VALUE`` ``Set parameter successful`` /
                        ``Setting parameter failed: <reason>``; more
                        ``NAME VALUE`` pairs go in one request, ``--atomic``
                        uses ``set_parameters_atomically``
``describe NODE NAME``  ``Parameter name:``, ``  Type:``, ``  Description:``,
                        ``  Constraints:`` and its lines
``dump NODE``           the ``/node: ros__parameters:`` YAML of ros2param
                        (``--output-dir DIR`` writes ``DIR/<node>.yaml``)
``load NODE FILE``      one ``set_parameters_atomically`` request with the
                        file's parameters (all or nothing; see below)
======================  =====================================================

Differences from ros2param, on purpose: a failed ``set``/``load`` exits with
status 1 (ros2param prints the failure and exits 0, which scripts cannot
test); ``load`` is atomic (ros2param's ``load`` sends ``set_parameters`` and
may leave half a file applied), its output is ros2param's per-parameter
``Set parameter NAME successful`` on success and ``Setting parameters
atomically failed: <reason>`` (the text of ``ros2 param set --atomic``) on
failure; a node that does not appear within ``--timeout`` seconds gives
``Node not found: ...`` with the domain id, instead of a bare
``Node not found``.

Values are typed from their YAML reading exactly as ``ros2 param set`` does
(:func:`parameter_value_from_string`): ``7`` is an integer, ``7.0`` a double,
``[1.0, 2.0]`` a double array, ``true`` a bool, anything else a string.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import yaml

__all__ = [
    "ParamClient", "NodeNotFound", "parameter_value_from_string", "python_value",
    "python_to_parameter_value", "format_get", "format_descriptor", "dump_yaml",
    "parameters_from_file", "absolute_node_name", "main",
]

PARAMETER_SEPARATOR = "."


class NodeNotFound(RuntimeError):
    """The node (or its parameter services) did not appear within the timeout."""


def absolute_node_name(name: str) -> str:
    """``ftc_controller`` -> ``/ftc_controller`` (as ros2node's ``get_absolute_node_name``)."""
    name = name.strip()
    return name if name.startswith("/") else "/" + name


# --- values ----------------------------------------------------------------------------------

def parameter_value_from_string(text: str):
    """A ``ParameterValue`` typed from the YAML reading of ``text`` (as ``ros2 param set``).

    >>> parameter_value_from_string("7").type, parameter_value_from_string("7.0").type
    (2, 3)
    """
    from rcl_interfaces.msg import ParameterType, ParameterValue

    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        value = ParameterValue(type=ParameterType.PARAMETER_STRING)
        value.string_value = text
        return value
    if isinstance(loaded, list) and loaded and not all(
            isinstance(v, (bool, int, float, str)) for v in loaded):
        loaded = text
    if isinstance(loaded, (bool, int, float, list)):
        value = python_to_parameter_value(loaded)
        if value is not None:
            return value
    value = ParameterValue(type=ParameterType.PARAMETER_STRING)
    value.string_value = text
    return value


def python_to_parameter_value(value):
    """A ``ParameterValue`` for a Python scalar or homogeneous list; ``None`` if no type fits.

    The rules are ros2param's: ``bool`` before ``int``; a list is an array of
    the one type all its items share (an empty list is a string array; a
    mixed list has no type).
    """
    from rcl_interfaces.msg import ParameterType, ParameterValue

    out = ParameterValue()
    if isinstance(value, bool):
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        out.type, out.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        out.type, out.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (list, tuple)):
        items = list(value)
        if items and all(isinstance(v, bool) for v in items):
            out.type, out.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, items
        elif items and all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            out.type, out.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, items
        elif items and all(isinstance(v, float) for v in items):
            out.type, out.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, items
        elif all(isinstance(v, str) for v in items):
            out.type, out.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, items
        else:
            return None
    else:
        return None
    return out


def python_value(pvalue):
    """The Python value of a ``ParameterValue`` (lists for arrays; ``None`` if not set)."""
    from rcl_interfaces.msg import ParameterType as T

    return {
        T.PARAMETER_BOOL: lambda v: v.bool_value,
        T.PARAMETER_INTEGER: lambda v: v.integer_value,
        T.PARAMETER_DOUBLE: lambda v: v.double_value,
        T.PARAMETER_STRING: lambda v: v.string_value,
        T.PARAMETER_BYTE_ARRAY: lambda v: list(v.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: lambda v: list(v.bool_array_value),
        T.PARAMETER_INTEGER_ARRAY: lambda v: list(v.integer_array_value),
        T.PARAMETER_DOUBLE_ARRAY: lambda v: list(v.double_array_value),
        T.PARAMETER_STRING_ARRAY: lambda v: list(v.string_array_value),
    }.get(pvalue.type, lambda v: None)(pvalue)


_TYPE_NAMES = {  # ros2param.api.get_parameter_type_string
    0: "not set", 1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array",
    6: "boolean array", 7: "integer array", 8: "double array", 9: "string array",
}


def format_get(pvalue) -> str:
    """The line ``ros2 param get`` prints for a value (the field printed as rclpy holds it)."""
    from rcl_interfaces.msg import ParameterType as T

    labels = {
        T.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
        T.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
        T.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
        T.PARAMETER_STRING: ("String value is:", "string_value"),
        T.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
        T.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
        T.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
        T.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
        T.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
    }
    if pvalue.type == T.PARAMETER_NOT_SET:
        return "Parameter not set."
    if pvalue.type not in labels:
        return f"Unknown parameter type '{pvalue.type}'"
    label, field = labels[pvalue.type]
    return f"{label} {getattr(pvalue, field)}"


def format_descriptor(descriptor) -> list[str]:
    """The lines ``ros2 param describe`` prints for one descriptor."""
    lines = [f"Parameter name: {descriptor.name}",
             f"  Type: {_TYPE_NAMES.get(descriptor.type, str(descriptor.type))}"]
    if descriptor.description:
        lines.append(f"  Description: {descriptor.description}")
    lines.append("  Constraints:")
    if descriptor.read_only:
        lines.append("    Read only: true")
    if descriptor.dynamic_typing:
        lines.append("    Dynamic typing: true")
    ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
    if ranges:
        r = ranges[0]
        lines.append(f"    Min value: {r.from_value}")
        lines.append(f"    Max value: {r.to_value}")
        if r.step:
            lines.append(f"    Step: {r.step}")
    if descriptor.additional_constraints:
        lines.append(f"    Additional constraints: {descriptor.additional_constraints}")
    return lines


def _insert_nested(tree: dict, name: str, value) -> None:
    head, sep, rest = name.partition(PARAMETER_SEPARATOR)
    if sep:
        _insert_nested(tree.setdefault(head, {}), rest, value)
    else:
        tree[name] = value


def dump_yaml(node_name: str, names, values) -> str:
    """The YAML ``ros2 param dump`` prints: ``/node: ros__parameters:`` nested on ``.``."""
    params: dict = {}
    for name, pvalue in zip(names, values):
        _insert_nested(params, name, python_value(pvalue))
    return yaml.dump({absolute_node_name(node_name): {"ros__parameters": params}},
                     default_flow_style=False)


def _flatten(tree: dict, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for key, value in tree.items():
        name = prefix + str(key)
        if isinstance(value, dict):
            out += _flatten(value, name + PARAMETER_SEPARATOR)
        else:
            out.append((name, value))
    return out


def parameters_from_file(path, node_name: str, *, use_wildcard: bool = False) -> list:
    """``rcl_interfaces/Parameter`` messages of a ``NODE: ros__parameters:`` YAML file.

    The node's section may be spelled ``/ftc_controller`` or ``ftc_controller``;
    ``/**`` is taken too with ``use_wildcard`` (as ros2param's ``--use-wildcard``).
    Raises ``ValueError`` naming the file and the problem.
    """
    from rcl_interfaces.msg import Parameter

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read parameter file {path}: {exc}") from exc
    if not isinstance(doc, dict):
        raise ValueError(f"parameter file {path} is not a mapping of node names")
    absolute = absolute_node_name(node_name)
    keys = [k for k in (["/**"] if use_wildcard else []) + [absolute, absolute.lstrip("/")]
            if k in doc]
    if not keys:
        raise ValueError(f"Param file does not contain parameters for {absolute}, "
                         f"only for nodes: {list(doc)}")
    flat: dict = {}
    for key in keys:
        section = doc[key]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ValueError(f"Invalid structure of parameter file for node {key}: expected "
                             "the format of ros2 param dump (NODE: ros__parameters: ...)")
        flat.update(_flatten(section["ros__parameters"] or {}))
    params = []
    for name, value in flat.items():
        pvalue = python_to_parameter_value(value)
        if pvalue is None:
            raise ValueError(f"{path}: parameter {name} has a value of no ROS type: {value!r}")
        params.append(Parameter(name=name, value=pvalue))
    return params


# --- the client ------------------------------------------------------------------------------

class ParamClient:
    """Calls a node's parameter services from a node of its own, in its own context.

    Use as a context manager; ``timeout`` bounds the wait for the node and
    its services, ``service_timeout`` each call.
    """

    def __init__(self, *, timeout: float = 5.0, service_timeout: float = 10.0):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.timeout = float(timeout)
        self.service_timeout = float(service_timeout)
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"_ftc_param_{os.getpid()}", context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict = {}

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self._rclpy.shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def node_names(self) -> list[str]:
        """Absolute names of the nodes in the graph."""
        out = []
        for name, ns in self.node.get_node_names_and_namespaces():
            if name == self.node.get_name():
                continue
            out.append(("" if ns == "/" else ns.rstrip("/")) + "/" + name)
        return sorted(set(out))

    def wait_for_node(self, node_name: str, timeout: float | None = None) -> None:
        """Wait until ``node_name`` is in the graph; :class:`NodeNotFound` after ``timeout``."""
        name = absolute_node_name(node_name)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            if name in self.node_names():
                return
            if time.monotonic() >= deadline:
                raise NodeNotFound(
                    f"Node not found: {name} did not appear within "
                    f"{self.timeout if timeout is None else timeout:g} s "
                    f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}; "
                    f"nodes seen: {self.node_names() or 'none'})")
            self.executor.spin_once(timeout_sec=0.05)

    def _client(self, srv_type, node_name: str, service: str):
        key = (node_name, service)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(
                srv_type, f"{absolute_node_name(node_name)}/{service}")
        client = self._clients[key]
        if not client.wait_for_service(timeout_sec=self.timeout):
            raise NodeNotFound(f"Node not found: {absolute_node_name(node_name)} offers no "
                               f"{service} service within {self.timeout:g} s")
        return client

    def _call(self, srv_type, node_name: str, service: str, request):
        client = self._client(srv_type, node_name, service)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=self.service_timeout)
        if not future.done():
            client.remove_pending_request(future)
            raise RuntimeError(f"{absolute_node_name(node_name)}/{service} did not answer "
                               f"within {self.service_timeout:g} s")
        if future.exception() is not None:
            raise RuntimeError(f"Exception while calling service of node "
                               f"'{absolute_node_name(node_name)}': {future.exception()}")
        return future.result()

    def list(self, node_name: str, prefixes=()) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        request = ListParameters.Request(prefixes=list(prefixes))
        return sorted(self._call(ListParameters, node_name, "list_parameters", request).result.names)

    def get(self, node_name: str, names) -> list:
        from rcl_interfaces.srv import GetParameters

        return list(self._call(GetParameters, node_name, "get_parameters",
                               GetParameters.Request(names=list(names))).values)

    def describe(self, node_name: str, names) -> list:
        from rcl_interfaces.srv import DescribeParameters

        return list(self._call(DescribeParameters, node_name, "describe_parameters",
                               DescribeParameters.Request(names=list(names))).descriptors)

    def set(self, node_name: str, parameters) -> list:
        from rcl_interfaces.srv import SetParameters

        return list(self._call(SetParameters, node_name, "set_parameters",
                               SetParameters.Request(parameters=list(parameters))).results)

    def set_atomically(self, node_name: str, parameters):
        from rcl_interfaces.srv import SetParametersAtomically

        return self._call(SetParametersAtomically, node_name, "set_parameters_atomically",
                          SetParametersAtomically.Request(parameters=list(parameters))).result

    def nodes_with_parameters(self) -> list[str]:
        """Nodes offering ``list_parameters`` (what ``ros2 param list`` without NODE shows)."""
        services = {name for name, _ in self.node.get_service_names_and_types()}
        return [n for n in self.node_names() if f"{n}/list_parameters" in services]


# --- the command line ------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ftc_param.py",
                                description="The ros2 param verbs against a running node.")
    p.add_argument("--timeout", type=float, default=5.0,
                   help="seconds to wait for the node and its services (default %(default)s)")
    p.add_argument("--service-timeout", type=float, default=10.0,
                   help="seconds to wait for each service answer (default %(default)s)")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")
    v = verbs.add_parser("list", help="Output a list of available parameters")
    v.add_argument("node_name", nargs="?", help="node to list (default: every node with parameter services)")
    v.add_argument("--param-prefixes", nargs="+", default=[], metavar="PREFIX",
                   help="only the parameters whose names start with one of these prefixes")
    v.add_argument("--param-type", action="store_true", help="print each parameter's type beside its name")
    v = verbs.add_parser("get", help="Get parameter")
    v.add_argument("node_name", help="the node, e.g. /ftc_controller")
    v.add_argument("parameter_name", help="the parameter to read, e.g. k2")
    v.add_argument("--hide-type", action="store_true", help="print the value only, without its type")
    v = verbs.add_parser("set", help="Set parameter")
    v.add_argument("node_name", help="the node, e.g. /ftc_controller")
    v.add_argument("params_and_values", nargs="+", metavar="name value",
                   help="one or more NAME VALUE pairs; VALUE is YAML (7.0, true, [1, 2])")
    v.add_argument("--atomic", action="store_true",
                   help="set all pairs in one request: all or none take effect")
    v = verbs.add_parser("describe", help="Show descriptive information about declared parameters")
    v.add_argument("node_name", help="the node, e.g. /ftc_controller")
    v.add_argument("parameter_names", nargs="+", help="the parameters to describe")
    v = verbs.add_parser("dump", help="Show all of the parameters of a node in a YAML file format")
    v.add_argument("node_name", help="the node, e.g. /ftc_controller")
    v.add_argument("--output-dir", default=None,
                   help="write <dir>/<node>.yaml instead of printing")
    v = verbs.add_parser("load", help="Load parameter file for a node (atomically)")
    v.add_argument("node_name", help="the node, e.g. /ftc_controller")
    v.add_argument("parameter_file", help="YAML file in the ros__parameters layout (as dump writes it)")
    v.add_argument("--use-wildcard", action="store_true",
                   help="also load the file's /** section (the values for every node)")
    for sub in verbs.choices.values():  # ros2cli accepts the options after the verb too
        sub.add_argument("--timeout", type=float, default=argparse.SUPPRESS,
                         help="seconds to wait for the node and its services (default 5.0)")
        sub.add_argument("--service-timeout", type=float, default=argparse.SUPPRESS,
                         help="seconds to wait for each service answer (default 10.0)")
    return p


def _err(text: str) -> None:
    print(text, file=sys.stderr)


def _verb_list(c: ParamClient, a) -> int:
    if a.node_name:
        c.wait_for_node(a.node_name)
        nodes = [absolute_node_name(a.node_name)]
    else:
        deadline = time.monotonic() + min(a.timeout, 1.0)  # let discovery settle
        while time.monotonic() < deadline:
            c.executor.spin_once(timeout_sec=0.05)
        nodes = c.nodes_with_parameters()
    for node in nodes:
        names = c.list(node, a.param_prefixes)
        if not a.node_name:
            print(f"{node}:")
        types = {}
        if a.param_type:
            types = {d.name: _TYPE_NAMES.get(d.type, str(d.type)) for d in c.describe(node, names)}
        for name in names:
            print(f"  {name} (type: {types[name]})" if a.param_type else f"  {name}")
    return 0


def _verb_get(c: ParamClient, a) -> int:
    c.wait_for_node(a.node_name)
    values = c.get(a.node_name, [a.parameter_name])
    if not values:
        _err("Parameter not set")
        return 1
    from rcl_interfaces.msg import ParameterType

    if a.hide_type and values[0].type != ParameterType.PARAMETER_NOT_SET:
        print(format_get(values[0]).split(" ", 3)[-1])
    else:
        print(format_get(values[0]))
    return 0


def _verb_set(c: ParamClient, a) -> int:
    from rcl_interfaces.msg import Parameter

    tokens = a.params_and_values
    if len(tokens) % 2:
        _err("Parameters must be provided as name/value pairs: name value [name value ...]. "
             f"Got {len(tokens)} argument(s).")
        return 2
    pairs = list(zip(tokens[::2], tokens[1::2]))
    params = [Parameter(name=n, value=parameter_value_from_string(v)) for n, v in pairs]
    c.wait_for_node(a.node_name)
    if a.atomic:
        result = c.set_atomically(a.node_name, params)
        if result.successful:
            print("Set parameters atomically successful" + (f": {result.reason}" if result.reason else ""))
            return 0
        _err("Setting parameters atomically failed" + (f": {result.reason}" if result.reason else ""))
        return 1
    results = c.set(a.node_name, params)
    ok = True
    for (name, _), result in zip(pairs, results):
        prefix = f"{name}: " if len(pairs) > 1 else ""
        if result.successful:
            print(prefix + "Set parameter successful" + (f": {result.reason}" if result.reason else ""))
        else:
            ok = False
            _err(prefix + "Setting parameter failed" + (f": {result.reason}" if result.reason else ""))
    return 0 if ok else 1


def _verb_describe(c: ParamClient, a) -> int:
    c.wait_for_node(a.node_name)
    descriptors = c.describe(a.node_name, a.parameter_names)
    if not descriptors:
        _err(f"Parameter(s) not declared: {', '.join(a.parameter_names)}")
        return 1
    for d in descriptors:
        print("\n".join(format_descriptor(d)))
    return 0


def _verb_dump(c: ParamClient, a) -> int:
    c.wait_for_node(a.node_name)
    names = c.list(a.node_name)
    text = dump_yaml(a.node_name, names, c.get(a.node_name, names))
    if a.output_dir:
        out = Path(a.output_dir) / (absolute_node_name(a.node_name).strip("/").replace("/", "__")
                                    + ".yaml")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        print(f"Saving to:  {out}")
    else:
        print(text)
    return 0


def _verb_load(c: ParamClient, a) -> int:
    try:
        params = parameters_from_file(a.parameter_file, a.node_name, use_wildcard=a.use_wildcard)
    except ValueError as exc:
        _err(str(exc))
        return 1
    c.wait_for_node(a.node_name)
    result = c.set_atomically(a.node_name, params)
    if not result.successful:
        _err("Setting parameters atomically failed" + (f": {result.reason}" if result.reason else ""))
        return 1
    for p in params:
        print(f"Set parameter {p.name} successful")
    return 0


_VERBS = {"list": _verb_list, "get": _verb_get, "set": _verb_set, "describe": _verb_describe,
          "dump": _verb_dump, "load": _verb_load}


def main(argv: list[str] | None = None) -> int:
    """``ftc_param.py VERB ...``: exit 0 on success, 1 on a refusal or a missing node."""
    from ftc_msgs_py.dds import ensure_local_dds

    ensure_local_dds()
    a = _parser().parse_args(argv)
    try:
        with ParamClient(timeout=a.timeout, service_timeout=a.service_timeout) as client:
            return _VERBS[a.verb](client, a)
    except NodeNotFound as exc:
        _err(str(exc))
        return 1
    except RuntimeError as exc:
        _err(str(exc))
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. piped into head
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
