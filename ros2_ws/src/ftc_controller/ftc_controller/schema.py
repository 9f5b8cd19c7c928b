"""The controller's parameters, defined once (the generate_parameter_library idea, in Python).

Every ROS parameter of the ``ftc_controller`` node is one :class:`ParamSpec`
in :data:`PARAMETERS`: name, type, default, unit, range, description, the
paper's equation, ``read_only``. Cross-field rules are the named functions of
:data:`RULES`, each returning an error string or ``None``. From this one
table come

- the declarations (``ParameterDescriptor``: description, range, read_only;
  ``ftc_controller.params``),
- the validation of every set request (:func:`check`; the node refuses a
  request with the first error, which names the parameter and the value),
- the defaults file ``config/ftc_controller.yaml`` (:func:`yaml_text`) and
  the page ``doc/parameters.md`` (:func:`markdown_text`): regenerate both
  with ``python -m ftc_controller.schema --write-docs``; a test fails when
  either is stale.

Defaults: the gains and discretisation options are those of the preset
:data:`DEFAULT_PRESET` (``ftc_controller.core.presets``); everything else is
the paper's scenario (``scenarios/paper.yaml``; a test checks they agree).

The preset rule
    A request that contains ``preset`` sets every gain and option of
    :data:`PRESET_KEYS` to that preset's value, except the ones given in the
    same request, which win. Setting ``preset`` to its current name
    re-applies it (undoing hand-tuned gains). A request without ``preset``
    changes only what it names; ``preset`` then still names the preset the
    gains started from. At start-up the gains not given in the parameters
    file come from the file's ``preset`` (or :data:`DEFAULT_PRESET`).

This module imports neither rclpy nor numpy at import time (the core is
imported inside the functions that parse expressions), so the docs
generator and tools run anywhere.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .core import presets as _presets

__all__ = [
    "DEFAULT_PRESET", "LAWS", "NODE_NAME", "ParamSpec", "Rule", "PARAMETERS", "SPECS",
    "PRESET_KEYS", "RULES", "Checked", "check", "defaults", "expand_request",
    "preset_values", "to_param_value", "from_param_value", "yaml_text", "markdown_text",
    "config_path", "doc_path", "main",
]

#: The preset the node (and so start_system.py) starts from when none is given:
#: the one designed for the 1 kHz loop (issue 7, docs/robust_preset.md). The
#: paper's law as printed stays available as ``preset: paper``.
DEFAULT_PRESET = "robust_1khz"

#: The laws the node runs (control_law.md sections 5 and 6).
LAWS = ("npftcsc", "npcsc")

#: The node's name: the section of the parameters file.
NODE_NAME = "ftc_controller"

#: Types, by their ``ros2 param describe`` names.
_TYPES = ("bool", "integer", "double", "string", "integer array", "double array",
          "string array")


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter of the controller.

    ``range`` is ``(lo, hi)`` for numbers (or every item of a numeric array);
    ``lo_open``/``hi_open`` make an end exclusive (ROS ranges are inclusive,
    so an open end is checked here and stated in the descriptor's
    additional constraints). ``length`` of an array: an int, ``"joints"``
    (one per joint), ``"joints|1"`` (one per joint or one for all) or
    ``"state"`` (``2 n``, the RBF input ``Z = [q, q']``). ``expression``:
    every item is parsed by the core's whitelist grammar. ``rclpy`` marks
    a parameter rclpy declares itself (``use_sim_time``).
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

    def __post_init__(self):
        if self.type not in _TYPES:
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
        left = "" if lo == -math.inf else f"{_num(lo)} {'<' if self.lo_open else '<='} "
        right = "" if hi == math.inf else f" {'<' if self.hi_open else '<='} {_num(hi)}"
        return f"{left}{x}{right}" if (left or right) else ""

    def constraints_text(self) -> str:
        """The descriptor's ``additional_constraints``: what the ROS range cannot say."""
        parts = []
        if self.choices:
            parts.append("one of: " + ", ".join(self.choices))
        if self.length is not None:
            parts.append({"joints": "one item per joint",
                          "joints|1": "one item per joint, or one for all joints",
                          "state": "one item per entry of Z = [q, q'] (2 x joints)"}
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

    def check(self, value) -> str | None:
        """Type, length-free shape, range and choices of one value; error text or ``None``."""
        err = _check_type(self.type, value)
        if err:
            return f"{self.name}: {err}"
        items = list(value) if self.is_array else [value]
        if self.range is not None:
            lo, hi = self.range
            for i, v in enumerate(items):
                bad = (not math.isfinite(v) and not (v == math.inf and hi == math.inf)) \
                    if isinstance(v, float) else False
                below = v < lo or (self.lo_open and v == lo)
                above = v > hi or (self.hi_open and v == hi)
                if bad or below or above:
                    where = f"{self.name}[{i}]" if self.is_array else self.name
                    return f"{where}: {_num(v)} is out of range, must satisfy {self.range_text()}"
        if self.choices is not None and value not in self.choices:
            return f"{self.name}: {value!r} is not one of {', '.join(self.choices)}"
        if self.expression:
            from arm_scenario.expr import ExprError, parse

            for i, text in enumerate(items):
                try:
                    parse(text)
                except ExprError as exc:
                    return f"{self.name}[{i}]: {exc}"
                except Exception as exc:  # the parser must never let text crash the node
                    return f"{self.name}[{i}]: cannot parse {text!r}: {exc}"
        return None


def _num(v) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return f"{v:.1f}"
    return repr(v) if isinstance(v, float) else str(v)


def _check_type(type_: str, value) -> str | None:
    scalar = {"bool": (bool,), "integer": (int,), "double": (float,), "string": (str,)}
    base = type_.replace(" array", "")
    ok_types = scalar[base]

    def fits(v) -> bool:
        if isinstance(v, bool) and base != "bool":
            return False
        return isinstance(v, ok_types)

    if type_.endswith("array"):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return f"expected {'an' if base == 'integer' else 'a'} {type_}, got {_describe(value)}"
        bad = [v for v in value if not fits(v)]
        if bad:
            return f"expected {'an' if base == 'integer' else 'a'} {type_}, got an item {_describe(bad[0])}"
        return None
    if not fits(value):
        hint = ""
        if base == "double" and isinstance(value, int) and not isinstance(value, bool):
            hint = f" (write {value}.0 for a double)"
        return f"expected {'an' if base == 'integer' else 'a'} {type_}, got {_describe(value)}{hint}"
    if base == "double" and math.isnan(value):
        return "NaN is not a value"
    return None


def _describe(value) -> str:
    kind = {bool: "bool", int: "integer", float: "double", str: "string"}.get(type(value))
    if kind:
        return f"{kind} {value!r}"
    if isinstance(value, (list, tuple)):
        return f"array {list(value)!r}"
    return f"{type(value).__name__} {value!r}"


# --- the table -------------------------------------------------------------------------------

def _gain_specs() -> list[ParamSpec]:
    gains = preset_values(DEFAULT_PRESET)
    inf = math.inf
    table = [
        ("k1", "observer finite-time gain: (k1/gamma) sig(D_hat)^p in xi'", "1/s", "eq. 6",
         (0.0, 1e4, False, False)),
        ("k2", "virtual control gain: a = -k2 eps_e - eps_e' + eps2; zeta1' = -k2 zeta1 + ...",
         "1/s", "eqs. 13, 16", (0.0, 1e4, True, False)),
        ("k3", "finite-time gain of zeta1: + k3 sig(v1)^p", "1/s", "eq. 13",
         (0.0, 1e4, False, False)),
        ("k4", "torque gain on e2, and zeta2' = -k4 zeta2 + ...", "1/s", "eqs. 14, 17",
         (0.0, 1e4, True, False)),
        ("k5", "finite-time gain of zeta2: + k5 sig(v2)^p", "1/s", "eq. 14",
         (0.0, 1e4, False, False)),
        ("k6", "weight leakage: - k6 w_hat_i", "1/s", "eq. 18", (0.0, 1e4, False, False)),
        ("k7", "finite-time weight leakage: - k7 sig(w_hat_i)^p (printed as a second 'k5')",
         "1/s", "eq. 18", (0.0, 1e4, False, False)),
        ("omega", "command filter time constant: omega a_d' = -(a_d - a)", "s", "eq. 15",
         (0.0, 10.0, True, False)),
        ("gamma", "disturbance observer gain: D_hat = gamma (x2 - xi)", "1/s", "eq. 6",
         (0.0, 1e6, True, False)),
        ("p", "finite-time exponent of sig(x)^p = sign(x) |x|^p", "", "eqs. 6, 13, 14, 18",
         (0.0, 1.0, True, True)),
        ("eta", "learning rate of the RBF weights", "", "eq. 18", (0.0, 1e4, False, False)),
    ]
    specs = []
    for name, text, unit, eq, (lo, hi, lo_open, hi_open) in table:
        notes = ""
        if name == "p":
            notes = ("p need not be a ratio of odd integers: the law uses the real odd root "
                     "sig(x)^p = sign(x)|x|^p; p < 1 is what makes the convergence finite-time")
        specs.append(ParamSpec(name, "double", gains[name], text, unit=unit, eq=eq,
                               range=(lo, hi), lo_open=lo_open, hi_open=hi_open,
                               group="gains", notes=notes))
    missing = set(_presets.GAIN_NAMES) - {s.name for s in specs}
    if missing:
        raise RuntimeError(f"schema: gains {sorted(missing)} of core.presets have no ParamSpec")
    return specs


#: Known discretisation options of core.presets: type, unit, range (items for arrays).
_OPTION_SPECS = {
    "filter": dict(type="string", choices=("euler", "exact")),
    "inv_je_max": dict(type="double", unit="", eq="section 4 (eps_e')",
                       range=(0.0, math.inf), lo_open=True),
    "tracking_map": dict(type="bool", eq="Remark 10"),
    "d_hat0": dict(type="double array", unit="rad/s^2", eq="eq. 6", length="joints|1",
                   range=(-1e6, 1e6)),
    "margin_floor": dict(type="double", unit="", eq="eq. 7", range=(0.0, 0.01), lo_open=True,
                         hi_open=True),
    # issue 7 (core.discrete): the robust_1khz preset's options
    "omega_rate": dict(type="double", unit="", eq="eq. 15", range=(0.0, 10.0)),
    "tau_limit": dict(type="double array", unit="N m", eq="eqs. 6, 17", length="joints|1",
                      range=(0.0, math.inf), lo_open=True),
    "elapsed_dt": dict(type="bool", eq="eq. 6"),
    "applied_torque": dict(type="bool", eq="eq. 6"),
}

#: Options whose core value is one number or one per joint (a double array parameter).
_ARRAY_OPTIONS = ("d_hat0", "tau_limit")


def _option_specs() -> list[ParamSpec]:
    values = preset_values(DEFAULT_PRESET)
    specs = []
    for key, (_, meaning) in _presets.OPTIONS.items():
        extra = dict(_OPTION_SPECS.get(key, {}))
        if "type" not in extra:  # an option the core added since: typed from its default
            extra["type"] = {bool: "bool", int: "integer", float: "double",
                             str: "string"}.get(type(values[key]), "double")
        specs.append(ParamSpec(key, extra.pop("type"), values[key], meaning, group="options",
                               **extra))
    return specs


def _scenario_specs() -> list[ParamSpec]:
    # The paper's scenario (scenarios/paper.yaml; test_params_schema checks they agree).
    pos = "position"
    vel = "velocity"
    trk = "tracking"
    specs = [
        ParamSpec("joints", "string array", ["joint1", "joint2"],
                  "joint names, in the order of the model (joint 1 at the base); "
                  "data[i] of a command is the torque of joints[i]",
                  read_only=True, group="robot"),
        ParamSpec("law", "string", "npftcsc",
                  "npftcsc: the paper's law; npcsc: the baseline (k1 = k3 = k5 = k7 = 0, "
                  "no observer, identity tracking map)", eq="sections 5-6 of control_law.md",
                  choices=LAWS, group="law"),
        ParamSpec("preset", "string", DEFAULT_PRESET,
                  "named gain set; setting it sets its gains and options except those given "
                  "in the same request", choices=tuple(sorted(_presets.PRESETS)), group="law"),
        ParamSpec("rate_hz", "double", 1000.0,
                  "control rate the law discretises with (dt = 1/rate_hz): the rate of "
                  "/joint_states", unit="Hz", range=(1.0, 1e5), group="law"),
        ParamSpec("reference", "string array", ["0.5*sin(t)", "0.5*sin(t)"],
                  "reference y_d(t), one expression per joint or one for all", unit="rad",
                  eq="section 4", length="joints|1", expression=True, group="reference"),
    ]
    bounds = {
        pos: (["-0.55 + 0.1*sin(5*t)"], ["0.45 + 0.1*sin(t)"], "rad", "joint position"),
        vel: (["-1 + 0.5*cos(0.5*t)"], ["1 - 0.5*sin(0.5*t)"], "rad/s", "joint velocity"),
        trk: (["-(2.4*exp(-5*t) + 0.1)"], ["2.4*exp(-5*t) + 0.1"], "",
              "tracking error e1 (mapped coordinates, Remark 10)"),
    }
    for kind, (lo, hi, unit, what) in bounds.items():
        for side, default in (("lo", lo), ("hi", hi)):
            specs.append(ParamSpec(
                f"constraints.{kind}.{side}", "string array", default,
                f"{'lower' if side == 'lo' else 'upper'} bound of the {what}, "
                "one expression per joint or one for all",
                unit=unit, eq="eq. 3", length="joints|1", expression=True, group="constraints"))
    specs.append(ParamSpec(
        "check_horizon", "double", 60.0,
        "horizon of the up-front check of the reference and the bounds: on [t, t + check_horizon] "
        "(t the latest state's stamp, 0 at start-up; a 1 ms grid) every value and time derivative "
        "must be finite, without a pole (of odd or even order) between grid points, lo < hi for "
        "every pair and the reference strictly inside the position bounds, or the set is "
        "refused; 0 disables",
        unit="s", eq="control_law.md sections 2, 4", range=(0.0, 600.0), group="constraints",
        notes="a 60 s horizon takes about 15 ms per request or start-up for the paper's "
              "signals (measured; it grows linearly with the horizon, and with the number of "
              "steps in which a signal's derivative changes sign: several times that for "
              "sin(3000*t))"))
    specs += [
        ParamSpec("rbf.grid", "integer array", [3, 3, 3, 3],
                  "RBF centres per input dimension of Z = [q, q'] (a full grid: 81 neurons)",
                  eq="eq. 4", length="state", range=(1, 15), group="rbf"),
        ParamSpec("rbf.lo", "double array", [-1.0, -1.0, -1.5, -1.5],
                  "lower corner of the box the RBF grid spans", unit="rad, rad/s",
                  eq="eq. 4", length="state", group="rbf"),
        ParamSpec("rbf.hi", "double array", [1.0, 1.0, 1.5, 1.5],
                  "upper corner of the box the RBF grid spans", unit="rad, rad/s",
                  eq="eq. 4", length="state", group="rbf"),
        ParamSpec("rbf.width", "double", 1.0, "common width b_j of every Gaussian",
                  eq="eq. 4", range=(0.0, 1e3), lo_open=True, group="rbf"),
        ParamSpec("torque_limit", "double array", [60.0, 30.0],
                  "saturation of the published torque, per joint (counted and flagged when hit); "
                  "the default is the simulator's actuator limit (arm_sim torque_limit), which "
                  "the robust_1khz preset also gives the law as tau_limit",
                  unit="N m", length="joints", range=(0.0, 1e4), lo_open=True, group="robot"),
        ParamSpec("stale_timeout", "double", 0.5,
                  "wall-clock gap of /joint_states after which the controller disengages; the "
                  "next state re-initialises the estimates", unit="s", range=(0.0, 3600.0),
                  lo_open=True, group="robot"),
        ParamSpec("use_sim_time", "bool", True,
                  "the node's ROS clock reads sim time, taken where sim_time_source says "
                  "(declared by rclpy; the node makes true its default)",
                  group="robot", rclpy=True),
        ParamSpec("sim_time_source", "string", "joint_states",
                  "where the ROS clock takes sim time from when use_sim_time is true. "
                  "joint_states: the header stamp of the latest /joint_states state, set on the "
                  "10 Hz watch and just before each parameter request (so a ParameterEvent is "
                  "stamped with the sim time of the last state); no /clock subscription, so no "
                  "second wake-up per step at 1 kHz. clock: subscribe /clock (rclpy's "
                  "TimeSource, read from the serialised message). The law steps on the state "
                  "stamps either way", choices=("joint_states", "clock"), group="robot"),
    ]
    model = {"m1": (2.3, "kg", "mass of link 1"), "m2": (0.8, "kg", "mass of link 2"),
             "l1": (1.0, "m", "length of link 1"), "l2": (1.0, "m", "length of link 2"),
             "lc1": (0.5, "m", "centre of mass of link 1 from joint 1 (not printed; l/2)"),
             "lc2": (0.5, "m", "centre of mass of link 2 from joint 2 (not printed; l/2)"),
             "I1": (0.0, "kg m^2", "inertia of link 1; 0 = m1 l1^2 / 4 as printed"),
             "I2": (0.0, "kg m^2", "inertia of link 2; 0 = m2 l2^2 / 4 as printed"),
             "g": (9.81, "m/s^2", "gravity")}
    for key, (default, unit, text) in model.items():
        specs.append(ParamSpec(f"model.{key}", "double", default,
                               f"{text}: the model of M(q) the law uses (Assumption 3)",
                               unit=unit, eq="eqs. 1-2, section 4",
                               range=(0.0, 1e3) if key != "g" else (-100.0, 100.0),
                               lo_open=key not in ("g", "I1", "I2"),
                               read_only=True, group="model"))
    return specs


def preset_values(name: str) -> dict:
    """Gains and options of preset ``name`` as parameter values (``ValueError`` if unknown)."""
    entry = _presets.preset(name)
    merged = {**entry["gains"], **entry["options"]}
    return {key: to_param_value(key, value) for key, value in merged.items()}


def to_param_value(key: str, value):
    """A gain/option value of the core as the ROS parameter holds it."""
    if key in _ARRAY_OPTIONS:
        return [float(v) for v in value] if hasattr(value, "__iter__") else [float(value)]
    if isinstance(value, int) and not isinstance(value, bool) and key in _presets.GAIN_NAMES:
        return float(value)
    return value


def from_param_value(key: str, value):
    """A ROS parameter value as the core takes it (inverse of :func:`to_param_value`)."""
    if key in _ARRAY_OPTIONS:
        items = [float(v) for v in value]
        return items[0] if len(items) == 1 else items
    return value


PARAMETERS: tuple[ParamSpec, ...] = tuple(_gain_specs() + _option_specs() + _scenario_specs())
SPECS: dict[str, ParamSpec] = {s.name: s for s in PARAMETERS}
if len(SPECS) != len(PARAMETERS):
    raise RuntimeError("schema: a parameter is defined twice")

#: What a preset sets: every gain and option.
PRESET_KEYS: tuple[str, ...] = tuple(s.name for s in PARAMETERS if s.group in ("gains", "options"))

_BOUND_KINDS = ("position", "velocity", "tracking")

#: Joints of the model (core.model.ArmModel, Section 4 of the paper).
_MODEL_JOINTS = 2


def defaults() -> dict:
    """Every parameter's default value (fresh lists)."""
    return {s.name: list(s.default) if s.is_array else s.default for s in PARAMETERS}


def expand_request(current: dict, request: dict) -> dict:
    """The request with the preset rule applied (see the module doc).

    ``current``: the node's values now; ``request``: name -> new value. A
    ``preset`` in the request adds every :data:`PRESET_KEYS` entry not in
    the request, at the preset's value. An unknown preset name is left for
    :func:`check` to refuse.
    """
    out = dict(request)
    if "preset" in request:
        try:
            values = preset_values(request["preset"])
        except (ValueError, TypeError):
            return out
        for key in PRESET_KEYS:
            if key not in out and key in values:
                out[key] = values[key]
    return out


# --- cross-field rules -----------------------------------------------------------------------

@dataclass
class RuleContext:
    """What a rule may look at besides the values.

    ``t``: the time the bounds are checked at (the latest JointState stamp,
    0 before the first); ``q``, ``dq``: the latest state (``None`` before
    the first); ``changed``: names the request changes; ``signals``: the
    TimeSignals built from the values (``None`` when they do not build).
    """

    t: float = 0.0
    q: object = None
    dq: object = None
    changed: frozenset = frozenset()
    signals: object = None


@dataclass(frozen=True)
class Rule:
    name: str
    doc: str
    fn: Callable[[dict, RuleContext], "str | None"]


def joint_vectors_match_joints(v: dict, ctx: RuleContext) -> str | None:
    """Joint names are unique and non-empty, two of them (the two-link model); per-joint arrays
    have one item per joint (or one for all where allowed); the RBF arrays have one item per
    entry of ``Z = [q, q']``."""
    joints = list(v["joints"])
    n = len(joints)
    if n == 0 or len(set(joints)) != n or any(not j for j in joints):
        return f"joints: names must be non-empty and unique, got {joints}"
    if n != _MODEL_JOINTS:
        return (f"joints: the law and its model are the two-link arm of Section 4: need "
                f"{_MODEL_JOINTS} joints, got {n}: {joints}")
    for s in PARAMETERS:
        if s.length is None:
            continue
        size = len(v[s.name])
        want = {"joints": (n,), "joints|1": (1, n), "state": (2 * n,)}.get(s.length, (s.length,))
        if size not in want:
            text = " or ".join(str(w) for w in want)
            return f"{s.name}: needs {text} items for {n} joints {joints}, got {size}: {list(v[s.name])}"
    return None


def rbf_box_is_ordered(v: dict, ctx: RuleContext) -> str | None:
    """``rbf.lo < rbf.hi`` item by item, and the grid has at most 4096 neurons."""
    for i, (lo, hi) in enumerate(zip(v["rbf.lo"], v["rbf.hi"])):
        if not lo < hi:
            return f"rbf.lo[{i}] = {lo} must be below rbf.hi[{i}] = {hi}"
    size = math.prod(v["rbf.grid"])
    if size > 4096:
        return f"rbf.grid: {list(v['rbf.grid'])} gives {size} neurons, at most 4096"
    return None


def signals_build(v: dict, ctx: RuleContext) -> str | None:
    """The reference and the bounds build into time signals (expressions and their analytic
    derivatives)."""
    if ctx.signals is None:
        try:
            ctx.signals = build_signals(v)
        except ValueError as exc:
            return str(exc)
    return None


def bounds_ordered_now(v: dict, ctx: RuleContext) -> str | None:
    """Every bound pair satisfies ``lo(t) < hi(t)`` at the current time ``t``."""
    for kind in _BOUND_KINDS:
        pair = getattr(ctx.signals, kind)
        lo, hi, _, _ = pair.at(ctx.t)
        for i, (a, b) in enumerate(zip(_as_list(lo), _as_list(hi))):
            if not a < b:
                return (f"constraints.{kind}: lo = {a:.6g} is not below hi = {b:.6g} for "
                        f"{v['joints'][i]} at t = {ctx.t:.6g} s "
                        f"(lo = {_spec_text(v, kind, 'lo', i)!r}, hi = {_spec_text(v, kind, 'hi', i)!r})")
    return None


def reference_inside_position_bounds(v: dict, ctx: RuleContext) -> str | None:
    """The reference lies strictly inside the position bounds at the current time (otherwise
    the mapped reference ``eps_r = Phi1^-1(y_d)`` does not exist)."""
    if not ({"reference", "constraints.position.lo", "constraints.position.hi", "joints"}
            & ctx.changed) and ctx.changed:
        return None
    yd = _as_list(ctx.signals.reference.value(ctx.t))
    lo, hi, _, _ = ctx.signals.position.at(ctx.t)
    for i, (y, a, b) in enumerate(zip(yd, _as_list(lo), _as_list(hi))):
        if not a < y < b:
            return (f"reference: y_d = {y:.6g} of {v['joints'][i]} is not strictly inside the position "
                    f"bounds ({a:.6g}, {b:.6g}) at t = {ctx.t:.6g} s")
    return None


def state_inside_changed_bounds(v: dict, ctx: RuleContext) -> str | None:
    """A change of the position or velocity bounds must keep the current state strictly
    inside them (a change cannot put the arm in violation)."""
    if ctx.q is None:
        return None
    for kind, x, unit in (("position", ctx.q, "rad"), ("velocity", ctx.dq, "rad/s")):
        if not {f"constraints.{kind}.lo", f"constraints.{kind}.hi"} & ctx.changed:
            continue
        lo, hi, _, _ = getattr(ctx.signals, kind).at(ctx.t)
        for i, (xi, a, b) in enumerate(zip(_as_list(x), _as_list(lo), _as_list(hi))):
            if not a < xi < b:
                return (f"constraints.{kind}: the new bounds ({a:.6g}, {b:.6g}) {unit} at "
                        f"t = {ctx.t:.6g} s would put {v['joints'][i]} ({xi:.6g} {unit}) outside them")
    return None


#: The parameters the time signals are built from.
_SIGNAL_KEYS = ("reference",) + tuple(f"constraints.{kind}.{side}" for kind in _BOUND_KINDS
                                      for side in ("lo", "hi"))
#: The parameters whose change needs the time signals built again.
SIGNAL_INPUTS = frozenset(("joints",) + _SIGNAL_KEYS)


def signals_hold_over_horizon(v: dict, ctx: RuleContext) -> str | None:
    """Over ``[t, t + check_horizon]`` (a 1 ms grid; ``t`` the latest state's stamp, 0 at
    start-up) the reference and every bound, and their analytic time derivatives, are finite,
    have no pole (odd or even order) between grid points, ``lo < hi`` for position, velocity
    and tracking, and the reference stays strictly inside the position bounds (control_law.md
    section 2: the mapping needs ``lo, hi, lo', hi'`` and ``J > 0``; section 4: ``eps_r =
    Phi1^-1(y_d)``, ``eps_r'``).
    Nothing is asked of 0 and the tracking bounds (their target ``eps_e = 0`` is the funnel's
    midpoint). A live change checks the signals it changes, their pair's order and, for the
    reference or a position bound, the reference inside the position bounds (the others passed
    when they were set). ``check_horizon = 0`` disables the check."""
    if ctx.changed and not ({"check_horizon"} | SIGNAL_INPUTS) & ctx.changed:
        return None
    horizon = float(v["check_horizon"])
    if horizon == 0.0:
        return None
    from arm_scenario.signal_check import check_signals

    # a live change checks what it changes (the rest passed its own check when it was set):
    # the executor answers no state meanwhile, about 14 ms for everything over 60 s
    only = None
    if ctx.changed and not {"check_horizon", "joints"} & ctx.changed:
        only = frozenset(ctx.changed) & SIGNAL_INPUTS
    fault = check_signals(ctx.signals, ctx.t, ctx.t + horizon, only=only)
    if fault is None:
        return None
    per_joint = {k for k in _SIGNAL_KEYS if len(v[k]) > 1}
    if fault.key in _SIGNAL_KEYS:
        got = f"{fault.key} = {_item(v, fault.key, fault.joint)!r}"
    else:  # a pair: constraints.<kind>
        kind = fault.key.split(".")[1]
        got = (f"lo = {_spec_text(v, kind, 'lo', fault.joint)!r}, "
               f"hi = {_spec_text(v, kind, 'hi', fault.joint)!r}")
    return (f"{fault.message(per_joint)}; checked over check_horizon = {horizon:g} s from "
            f"t = {ctx.t:g} s ({got})")


RULES: tuple[Rule, ...] = tuple(
    Rule(f.__name__, " ".join((f.__doc__ or "").split()), f)
    for f in (joint_vectors_match_joints, rbf_box_is_ordered, signals_build,
              bounds_ordered_now, reference_inside_position_bounds,
              state_inside_changed_bounds, signals_hold_over_horizon))


def _as_list(x) -> list:
    return [float(a) for a in (x.tolist() if hasattr(x, "tolist") else x)]


def _spec_text(v: dict, kind: str, side: str, i: int) -> str:
    items = list(v[f"constraints.{kind}.{side}"])
    return items[i] if len(items) > 1 else items[0]


def _item(v: dict, name: str, i: int) -> str:
    items = list(v[name])
    return items[i] if len(items) > 1 else items[0]


def build_signals(v: dict):
    """``TimeSignals`` of the reference and bounds (``ValueError`` naming the field)."""
    from arm_scenario.signals import BoundPair, TimeSignals, VectorSignal

    n = len(v["joints"])
    try:
        reference = VectorSignal.from_spec(list(v["reference"]), n, key="reference")
        pairs = {kind: BoundPair.from_spec(list(v[f"constraints.{kind}.lo"]),
                                           list(v[f"constraints.{kind}.hi"]), n,
                                           key=f"constraints.{kind}")
                 for kind in _BOUND_KINDS}
    except ValueError:
        raise
    except Exception as exc:  # never let a bad expression take the node down
        raise ValueError(f"reference/constraints: {exc}") from exc
    return TimeSignals(reference=reference, **pairs)


# --- checking a whole set of values ----------------------------------------------------------

@dataclass
class Checked:
    """Outcome of :func:`check`: the errors (empty = valid) and the signals built on the way."""

    errors: list = field(default_factory=list)
    signals: object = None

    @property
    def ok(self) -> bool:
        return not self.errors

    @property
    def reason(self) -> str:
        return "; ".join(self.errors)


def check(values: dict, *, t: float = 0.0, q=None, dq=None, changed=None,
          names=None, signals=None) -> Checked:
    """Validate a complete set of values (types, ranges, expressions, then :data:`RULES`).

    ``names``: check only these parameters' own constraints (the ones a
    request touches; default all); the rules always see the whole set.
    ``changed`` (default: all names) tells the rules what the request
    changes. ``signals``: the ``TimeSignals`` already built from these
    values' :data:`SIGNAL_INPUTS` (a request that changes none of them
    reuses the running ones: parsing the expressions again is most of a
    gain change's cost, milliseconds in which the executor answers no
    state). Every error names the parameter and the value.
    """
    out = Checked()
    unknown = [k for k in values if k not in SPECS]
    if unknown:
        out.errors.append(f"unknown parameter(s) {unknown}")
        return out
    missing = [s.name for s in PARAMETERS if s.name not in values and not s.rclpy]
    if missing:
        out.errors.append(f"missing parameter(s) {missing}")
        return out
    for name in (names if names is not None else values):
        err = SPECS[name].check(values[name])
        if err:
            out.errors.append(err)
    if out.errors:
        return out
    ctx = RuleContext(t=float(t), q=q, dq=dq,
                      changed=frozenset(values if changed is None else changed), signals=signals)
    for rule in RULES:
        try:
            err = rule.fn(values, ctx)
        except Exception as exc:  # a rule that cannot evaluate refuses, it never crashes
            err = f"{rule.name}: cannot evaluate: {exc}"
        if err:
            out.errors.append(err)
            return out
    out.signals = ctx.signals
    return out


# --- generated files -------------------------------------------------------------------------

def _pkg_dir() -> Path:
    return Path(__file__).resolve().parent.parent


def config_path() -> Path:
    """``ros2_ws/src/ftc_controller/config/ftc_controller.yaml`` (source tree)."""
    return _pkg_dir() / "config" / "ftc_controller.yaml"


def doc_path() -> Path:
    """``ros2_ws/src/ftc_controller/doc/parameters.md`` (source tree)."""
    return _pkg_dir() / "doc" / "parameters.md"


def _yaml_scalar(value) -> str:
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


def yaml_text() -> str:
    """The defaults file: standard ``ftc_controller: ros__parameters:`` YAML, commented."""
    lines = [
        "# Defaults of the ftc_controller node: generated from ftc_controller/schema.py by",
        "#   python -m ftc_controller.schema --write-docs",
        "# (do not edit; a test fails when this file is stale). Start with",
        "#   ftc_controller --ros-args --params-file <this file or a copy>",
        "# A copy may keep only the parameters it changes. See doc/parameters.md.",
        f"{NODE_NAME}:",
        "  ros__parameters:",
    ]
    opened: list[str] = []
    for s in PARAMETERS:
        parts = s.name.split(".")
        common = 0
        while common < min(len(opened), len(parts) - 1) and opened[common] == parts[common]:
            common += 1
        opened = opened[:common]
        for depth in range(common, len(parts) - 1):
            lines.append("    " + "  " * depth + f"{parts[depth]}:")
            opened.append(parts[depth])
        indent = "    " + "  " * (len(parts) - 1)
        comment = s.ros_description()
        rng = s.range_text()
        if rng:
            comment += f"; {rng}"
        if s.read_only:
            comment += "; read-only"
        lines.append(f"{indent}# {comment}")
        lines.append(f"{indent}{parts[-1]}: {_yaml_scalar(s.default)}")
    return "\n".join(lines) + "\n"


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|")


def markdown_text() -> str:
    """``doc/parameters.md``: every parameter, the rules, the preset rule."""
    groups = {"gains": "Gains", "options": "Discretisation options (core.presets)",
              "law": "Law and preset", "reference": "Reference", "constraints": "Constraints",
              "rbf": "RBF network", "robot": "Robot, limits, timing", "model": "Model of M(q)"}
    out = [
        "# ftc_controller parameters",
        "",
        "Generated from `ftc_controller/schema.py` by "
        "`python -m ftc_controller.schema --write-docs`; do not edit (a test fails when "
        "this page is stale). The defaults file is `config/ftc_controller.yaml`.",
        "",
        "Every parameter is a ROS parameter of the `ftc_controller` node with a "
        "`ParameterDescriptor` (description, range, read-only): `python scripts/ftc_param.py "
        "describe /ftc_controller NAME` shows it. A set request is checked as a whole "
        "(types, ranges, expressions, the rules below) and applies at the next control step, "
        "all of it or none of it; a refusal answers `Setting parameter failed: <reason>` naming "
        "the parameter and the value.",
        "",
        f"Gains and options default to the preset `{DEFAULT_PRESET}`; the rest is the paper's "
        "scenario (`scenarios/paper.yaml`).",
        "",
        "## The preset rule",
        "",
        "A request that contains `preset` sets every gain and option ("
        + ", ".join(f"`{k}`" for k in PRESET_KEYS) + ") to that preset's value, except those "
        "given in the same request, which win. Setting `preset` to its current name re-applies "
        "it (undoing hand-tuned gains). A request without `preset` changes only what it names "
        "(`preset` then still names the preset the gains started from). At start-up the gains "
        "not in the parameters file come from the file's `preset`.",
        "",
        "## Live changes",
        "",
        "- Read-only parameters (`joints`, `model.*`) are fixed at start-up "
        "(`--ros-args --params-file FILE` or `-p name:=value`).",
        "- A change of `rbf.*` resets the weights `W_hat` to zero at the next step "
        "(said in the answer's reason, `Set parameter successful: RBF layout changed: ...`, "
        "logged, and counted as `rbf_resets` in the stats).",
        "- A change of the position or velocity bounds that would put the current state "
        "outside them is refused.",
        "- A change of the reference, a bound or `check_horizon` is checked over "
        "`[t, t + check_horizon]` (`t` the latest state's stamp, 0 at start-up; a 1 ms grid, "
        "`arm_scenario.signal_check`): a value or analytic derivative that is not finite, "
        "a pole between grid points, `lo >= hi`, or the reference on or outside the position "
        "bounds refuses it, e.g. `constraints.velocity: lo >= hi for joint 2 at t = 3.8 s "
        "(1 >= 1)`. At start-up such a parameters file stops the node (exit 2, one line). "
        "Beyond the horizon the law's non-finite torque is still dropped (and counted).",
        "- A ROS double parameter refuses an integer value (`ros2 param set ... k2 7` fails "
        "on any ROS 2; write `7.0`).",
        "",
    ]
    for group, title in groups.items():
        specs = [s for s in PARAMETERS if s.group == group]
        if not specs:
            continue
        out += [f"## {title}", "",
                "| name | type | default | unit | range | eq. | description |",
                "|---|---|---|---|---|---|---|"]
        for s in specs:
            desc = s.description
            extra = s.constraints_text()
            if extra:
                desc += f". Constraints: {extra}"
            if s.read_only:
                desc += ". **Read-only.**"
            out.append("| " + " | ".join(_md_escape(x) for x in (
                f"`{s.name}`", s.type, f"`{_yaml_scalar(s.default)}`", s.unit,
                s.range_text() or (", ".join(s.choices) if s.choices else ""), s.eq, desc))
                + " |")
        out.append("")
    out += ["## Cross-field rules", "",
            "Checked on every request against the whole resulting set of values, in this order "
            "(`ftc_controller.schema.RULES`):", ""]
    for r in RULES:
        out.append(f"- `{r.name}`: {r.doc}")
    out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m ftc_controller.schema [--write-docs | --check]``."""
    ap = argparse.ArgumentParser(prog="python -m ftc_controller.schema",
                                 description="Generate or check the defaults file and the "
                                             "parameters page from the schema.")
    ap.add_argument("--write-docs", action="store_true",
                    help=f"write {config_path().name} and {doc_path().name}")
    ap.add_argument("--check", action="store_true", help="exit 1 when either file is stale")
    a = ap.parse_args(argv)
    files = {config_path(): yaml_text(), doc_path(): markdown_text()}
    if a.write_docs:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path}")
        return 0
    if a.check:
        stale = [str(p) for p, text in files.items() if not p.exists() or p.read_text() != text]
        for p in stale:
            print(f"stale: {p} (run python -m ftc_controller.schema --write-docs)", file=sys.stderr)
        return 1 if stale else 0
    print(markdown_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
