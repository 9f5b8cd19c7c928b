"""Parameter specs as data: one schema file per node, one checker for every layer.

The pure half of the parameter engine (the ROS half, descriptors and set
requests, is ``ftc_runtime.parameters``). A node's schema is a YAML file
beside the node, in the spirit of generate_parameter_library::

    parameters:
      k2:
        type: double            # bool, integer, double, string, <base> array
        description: virtual control gain
        unit: 1/s
        eq: eqs. 13, 16
        range: [0.0, 1.0e4]     # inclusive; lo_open / hi_open make an end exclusive
        lo_open: true
      initial.q:
        type: double array
        scenario: initial.q     # the default is the paper scenario's value of this key
        length: joints
        read_only: true

``scenario: KEY`` says the default is the scenario's (dotted ``KEY``): the
paper's numbers are written in ``scenarios/paper.yaml`` alone, and
:func:`scenario_values` turns any scenario into the node's parameters (what
``start_system.py --scenario`` passes). Cross-field rules stay named Python
functions beside the schema (as ros2_controllers' ``validate_*``).

:meth:`ParamSpec.check` is what a node applies to a set request and what the
law core (``ftc_controller.core.gain_specs``) and the model
(:class:`arm_scenario.model.ArmModel`) apply to their inputs; its errors
name the field and the value. numpy and yaml only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["TYPES", "ParamSpec", "SpecError", "load_specs", "scenario_values", "lookup",
           "describe_value", "num_text", "yaml_scalar", "parameters_file_text", "spec_comment",
           "defaults_file_text", "markdown_table"]

#: Types, by their ``ros2 param describe`` names.
TYPES = ("bool", "integer", "double", "string", "integer array", "double array",
         "string array")

_FIELDS = ("type", "default", "scenario", "description", "unit", "eq", "range", "lo_open",
           "hi_open", "read_only", "choices", "length", "expression", "group", "rclpy", "notes",
           "preset")


class SpecError(ValueError):
    """A schema file that cannot be read; names the file and the field."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: type, default, range, unit, description, the paper's equation.

    ``range`` is ``(lo, hi)`` for numbers (or every item of a numeric array);
    ``lo_open``/``hi_open`` make an end exclusive (ROS ranges are inclusive,
    so an open end is checked here and stated in the descriptor's
    additional constraints). ``length`` of an array: an int, ``"joints"``
    (one per joint), ``"joints|1"`` (one per joint or one for all) or
    ``"state"`` (``2 n``, the RBF input ``Z = [q, q']``). ``expression``:
    every item is parsed by the whitelist grammar. ``rclpy`` marks a
    parameter rclpy declares itself (``use_sim_time``). ``scenario``: the
    dotted scenario key the default comes from; ``preset``: the default is
    the start-up preset's value (the controller's gains and options).
    """

    name: str
    type: str
    default: object
    description: str
    unit: str = ""
    eq: str = ""
    range: tuple | None = None
    lo_open: bool = False
    hi_open: bool = False
    read_only: bool = False
    choices: tuple | None = None
    length: object = None
    expression: bool = False
    group: str = ""
    rclpy: bool = False
    notes: str = ""
    scenario: str = ""
    preset: bool = False

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type!r}")

    @property
    def is_array(self) -> bool:
        return self.type.endswith("array")

    def range_text(self) -> str:
        """``0 < p < 1``-style text of the range (empty without one)."""
        if self.range is None:
            return ""
        lo, hi = self.range
        x = f"{self.name}[i]" if self.is_array else self.name
        left = "" if lo == -math.inf else f"{num_text(lo)} {'<' if self.lo_open else '<='} "
        right = "" if hi == math.inf else f" {'<' if self.hi_open else '<='} {num_text(hi)}"
        return f"{left}{x}{right}" if (left or right) else ""

    def constraints_text(self) -> str:
        """The descriptor's ``additional_constraints``: what the ROS range cannot say."""
        parts = []
        if self.choices:
            parts.append("one of: " + ", ".join(self.choices))
        if self.length is not None:
            parts.append({"joints": "one item per joint",
                          "joints|1": "one item per joint, or one for all joints",
                          "state": "one item per entry of Z = [q, q'] (2 x joints; rbf.layout per_joint: "
                                   "rbf.grid 2, rbf.lo/hi 2 or 2 x joints)"}
                         .get(self.length, f"{self.length} items"))
        if self.range is not None and (self.is_array or self.lo_open or self.hi_open):
            parts.append(self.range_text())
        if self.expression:
            parts.append("expressions of t: numbers, t, + - * / **, ( ), sin cos exp tanh sqrt")
        if self.notes:
            parts.append(self.notes)
        return "; ".join(parts)

    def ros_description(self) -> str:
        """The descriptor's ``description``: text, unit, equation."""
        text = self.description
        if self.unit:
            text += f" [{self.unit}]"
        if self.eq:
            text += f" ({self.eq})"
        return text

    def range_error(self, value, where: str | None = None) -> str | None:
        """Range of one number (or of every item of an array); error text or ``None``."""
        if self.range is None:
            return None
        lo, hi = self.range
        items = list(value) if self.is_array else [value]
        for i, v in enumerate(items):
            bad = (not math.isfinite(v) and not (v == math.inf and hi == math.inf)) \
                if isinstance(v, float) else False
            below = v < lo or (self.lo_open and v == lo)
            above = v > hi or (self.hi_open and v == hi)
            if bad or below or above:
                name = where or self.name
                at = f"{name}[{i}]" if self.is_array else name
                return f"{at}: {num_text(v)} is out of range, must satisfy {self.range_text()}"
        return None

    def check(self, value) -> str | None:
        """Type, length-free shape, range and choices of one value; error text or ``None``."""
        err = _check_type(self.type, value)
        if err:
            return f"{self.name}: {err}"
        err = self.range_error(value)
        if err:
            return err
        if self.choices is not None and value not in self.choices:
            return f"{self.name}: {value!r} is not one of {', '.join(self.choices)}"
        if self.expression:
            from .expr import ExprError, parse

            for i, text in enumerate(list(value) if self.is_array else [value]):
                try:
                    parse(text)
                except ExprError as exc:
                    return f"{self.name}[{i}]: {exc}"
                except Exception as exc:  # the parser must never let text crash the node
                    return f"{self.name}[{i}]: cannot parse {text!r}: {exc}"
        return None


def num_text(v) -> str:
    """A number as the error texts show it (``1.0``, ``0.25``, ``3``)."""
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return f"{v:.1f}"
    return repr(v) if isinstance(v, float) else str(v)


def _check_type(type_: str, value) -> str | None:
    scalar = {"bool": (bool,), "integer": (int,), "double": (float,), "string": (str,)}
    base = type_.replace(" array", "")
    ok_types = scalar[base]
    article = "an" if base == "integer" else "a"

    def fits(v) -> bool:
        if isinstance(v, bool) and base != "bool":
            return False
        return isinstance(v, ok_types)

    if type_.endswith("array"):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return f"expected {article} {type_}, got {describe_value(value)}"
        bad = [v for v in value if not fits(v)]
        if bad:
            return f"expected {article} {type_}, got an item {describe_value(bad[0])}"
        return None
    if not fits(value):
        hint = ""
        if base == "double" and isinstance(value, int) and not isinstance(value, bool):
            hint = f" (write {value}.0 for a double)"
        return f"expected {article} {type_}, got {describe_value(value)}{hint}"
    if base == "double" and math.isnan(value):
        return "NaN is not a value"
    return None


def describe_value(value) -> str:
    """``double 1.5``, ``array [1, 2]``: a value with its kind, for error texts."""
    kind = {bool: "bool", int: "integer", float: "double", str: "string"}.get(type(value))
    if kind:
        return f"{kind} {value!r}"
    if isinstance(value, (list, tuple)):
        return f"array {list(value)!r}"
    return f"{type(value).__name__} {value!r}"


# --- schema files ---------------------------------------------------------------------------

_MISSING = object()
_RAISE = object()


def lookup(mapping: dict, key: str, default=_RAISE):
    """``mapping[a][b]`` for the dotted ``key = "a.b"`` (``KeyError`` or ``default``)."""
    node = mapping
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            if default is _RAISE:
                raise KeyError(key)
            return default
        node = node[part]
    return node


def _as_type(type_: str, value):
    """A scenario value as a parameter of ``type_`` holds it (numbers widened, one text listed)."""
    base = type_.replace(" array", "")
    conv = {"double": float, "integer": int, "bool": bool, "string": str}[base]
    if type_.endswith("array"):
        items = [value] if isinstance(value, (str, int, float)) else list(value)
        return [conv(v) for v in items]
    return conv(value)


def scenario_values(specs, scenario: dict) -> dict:
    """``{name: value}`` of every spec with a ``scenario`` key found in ``scenario``.

    ``scenario``: a scenario as a mapping (the YAML of a scenario file, the
    paper's values filled in). Keys the scenario lacks are left out.
    """
    out = {}
    for s in specs:
        if not s.scenario:
            continue
        value = lookup(scenario, s.scenario, _MISSING)
        if value is not _MISSING:
            out[s.name] = _as_type(s.type, value)
    return out


def _paper_mapping() -> dict:
    from .scenario import default_scenario_path
    import yaml

    return yaml.safe_load(default_scenario_path().read_text(encoding="utf-8"))


def load_specs(path, *, scenario: dict | None = None) -> tuple[ParamSpec, ...]:
    """The :class:`ParamSpec` of every entry of the schema file ``path``, in file order.

    ``scenario`` (default: the paper's, ``scenarios/paper.yaml``) fills the
    defaults of the entries with a ``scenario`` key; an entry whose key the
    scenario lacks keeps its ``default`` (``None`` without one, unless the
    scenario is the paper's: then it is an error; ``scenario={}`` reads
    the specs alone). ``SpecError`` names the file and field.
    """
    import yaml

    path = Path(path)
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("parameters"), dict):
        raise SpecError(f"{path}: expected a mapping with a 'parameters' mapping")
    paper = scenario is None
    if paper:
        scenario = _paper_mapping()
    specs = []
    for name, entry in data["parameters"].items():
        if not isinstance(entry, dict):
            raise SpecError(f"{path}: parameters.{name}: expected a mapping")
        unknown = sorted(set(entry) - set(_FIELDS))
        if unknown:
            raise SpecError(f"{path}: parameters.{name}: unknown field(s) {unknown}")
        kw = dict(entry)
        kw.setdefault("description", "")
        if "range" in kw:
            rng = kw["range"]
            if not (isinstance(rng, list) and len(rng) == 2
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)):
                raise SpecError(f"{path}: parameters.{name}: range: expected [lo, hi] numbers, "
                                f"got {rng!r} (YAML reads 1.0e5 as text: write 1.0e+5)")
            kw["range"] = (rng[0], rng[1])
        if "choices" in kw:
            kw["choices"] = tuple(kw["choices"])
        key = kw.get("scenario", "")
        if key:
            value = lookup(scenario, key, _MISSING)
            if value is not _MISSING:
                kw["default"] = _as_type(kw["type"], value)
        if "default" not in kw and not kw.get("preset") and (paper or not key):
            raise SpecError(f"{path}: parameters.{name}: no default (give default, "
                            "scenario or preset)" + (f"; the paper's scenario has no {key}"
                                                     if key else ""))
        kw.setdefault("default", None)
        try:
            specs.append(ParamSpec(name=str(name), **kw))
        except (TypeError, ValueError) as exc:
            raise SpecError(f"{path}: parameters.{name}: {exc}") from None
    return tuple(specs)


# --- parameter files --------------------------------------------------------------------------

def yaml_scalar(value) -> str:
    """Flow-style YAML of a value; strings always double-quoted (so that an expression such
    as ``"1"`` stays a string for rcl's parameter parser too)."""
    import json

    import yaml

    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return "[" + ", ".join(json.dumps(v) for v in value) + "]"
    text = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
    if text.endswith("\n..."):
        text = text[:-4].strip()
    if text.endswith("..."):
        text = text[:-3].strip()
    return text


def spec_comment(spec: ParamSpec) -> str:
    """The comment a defaults file gives a parameter: description, unit, equation, range."""
    text = spec.ros_description()
    if spec.range_text():
        text += f"; {spec.range_text()}"
    if spec.read_only:
        text += "; read-only"
    return text


def parameters_file_text(nodes: dict, header: str = "", comments: dict | None = None) -> str:
    """A standard ROS parameters file: ``{node: {name: value}}`` as ``node: ros__parameters:``
    YAML, dotted names nested (``initial.q`` under ``initial:``); ``comments``: name -> a
    comment line above the value (the defaults files, :func:`spec_comment`)."""
    lines = [f"# {line}" for line in header.splitlines()]
    for node, values in nodes.items():
        lines += [f"{node}:", "  ros__parameters:"]
        opened: list[str] = []
        for name, value in values.items():
            parts = name.split(".")
            common = 0
            while common < min(len(opened), len(parts) - 1) and opened[common] == parts[common]:
                common += 1
            opened = opened[:common]
            for depth in range(common, len(parts) - 1):
                lines.append("    " + "  " * depth + f"{parts[depth]}:")
                opened.append(parts[depth])
            indent = "    " + "  " * (len(parts) - 1)
            if comments and name in comments:
                lines.append(f"{indent}# {comments[name]}")
            lines.append(f"{indent}{parts[-1]}: {yaml_scalar(value)}")
    return "\n".join(lines) + "\n"


def defaults_file_text(node: str, specs, header: str) -> str:
    """The defaults file of a node (``config/<node>.yaml``): every spec's default, commented."""
    return parameters_file_text({node: {s.name: s.default for s in specs}}, header,
                                {s.name: spec_comment(s) for s in specs})


def markdown_table(specs) -> list[str]:
    """The lines of a markdown table of ``specs``: name, type, default, unit, range, equation,
    description (with the constraints and read-only)."""
    out = ["| name | type | default | unit | range | eq. | description |",
           "|---|---|---|---|---|---|---|"]
    for s in specs:
        desc = s.description
        extra = s.constraints_text()
        if extra:
            desc += f". Constraints: {extra}"
        if s.read_only:
            desc += ". **Read-only.**"
        out.append("| " + " | ".join(str(x).replace("|", "\\|") for x in (
            f"`{s.name}`", s.type, f"`{yaml_scalar(s.default)}`", s.unit,
            s.range_text() or (", ".join(s.choices) if s.choices else ""), s.eq, desc))
            + " |")
    return out
