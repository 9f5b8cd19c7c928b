"""The controller's parameters, defined once (the generate_parameter_library idea).

Every ROS parameter of the ``ftc_controller`` node is one entry of the schema
file ``parameters.yaml`` beside this module (data: name, type, default, unit,
range, description, the paper's equation, ``read_only``), read by
:func:`arm_scenario.spec.load_specs` into :data:`PARAMETERS`. Cross-field
rules are the named functions of :data:`RULES`, each returning an error
string or ``None``. From this one table come

- the declarations (``ParameterDescriptor``: description, range, read_only;
  ``ftc_controller.params``),
- the validation of every set request (:func:`check`; the node refuses a
  request with the first error, which names the parameter and the value),
- the defaults file ``config/ftc_controller.yaml`` (:func:`yaml_text`) and
  the page ``doc/parameters.md`` (:func:`markdown_text`): regenerate both
  with ``python -m ftc_controller.schema --write-docs``; a test fails when
  either is stale.

Defaults: the gains and discretisation options (``preset: true`` in the
file) are those of the preset :data:`DEFAULT_PRESET`
(``ftc_controller.core.presets``); the entries with a ``scenario:`` key take
the paper's scenario's value (``scenarios/paper.yaml``, the one place its
numbers are written); the rest are the file's ``default``.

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
import re
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from arm_scenario.spec import ParamSpec, defaults_file_text, load_specs, markdown_table

from .core import presets as _presets

__all__ = [
    "DEFAULT_PRESET", "LAWS", "NODE_NAME", "ParamSpec", "Rule", "PARAMETERS", "SPECS",
    "PRESET_KEYS", "RULES", "Checked", "check", "defaults", "expand_request",
    "preset_values", "to_param_value", "from_param_value", "yaml_text", "markdown_text",
    "config_path", "doc_path", "main",
]

#: The laws the node runs (control_law.md sections 5 and 6).
LAWS = ("npftcsc", "npcsc")

#: The node's name: the section of the parameters file.
NODE_NAME = "ftc_controller"

#: The schema file (data): every parameter's type, default, range, unit, equation.
SCHEMA_FILE = Path(__file__).resolve().parent / "parameters.yaml"

#: Options whose core value is one number or one per joint (a double array parameter).
_ARRAY_OPTIONS = ("d_hat0", "tau_limit")


def _specs() -> tuple[ParamSpec, ...]:
    """The schema file's specs, completed from the core: a ``preset: true`` entry defaults
    to :data:`DEFAULT_PRESET`'s value (its description, if none, is the core's meaning of the
    option), ``preset`` lists the core's presets, and an option the core added since the
    schema was written gets an entry typed from its default."""
    loaded = load_specs(SCHEMA_FILE)
    default_preset = next(s.default for s in loaded if s.name == "preset")
    values = preset_values(default_preset)
    meaning = {k: m for k, (_, m) in _presets.OPTIONS.items()}
    out = []
    for s in loaded:
        if s.preset:
            s = replace(s, default=values[s.name], description=s.description or meaning[s.name])
        elif s.name == "preset":
            s = replace(s, choices=tuple(sorted(_presets.PRESETS)))
        out.append(s)
    names = {s.name for s in out}
    missing = set(_presets.GAIN_NAMES) - names
    if missing:
        raise RuntimeError(f"schema: gains {sorted(missing)} of core.presets have no entry in "
                           f"{SCHEMA_FILE.name}")
    at = max(i for i, s in enumerate(out) if s.group == "options") + 1
    for key in _presets.OPTIONS:
        if key not in names:  # an option the core added since: typed from its default
            kind = {bool: "bool", int: "integer", float: "double",
                    str: "string"}.get(type(values[key]), "double")
            out.insert(at, ParamSpec(key, kind, values[key], meaning[key], group="options",
                                     preset=True))
            at += 1
    return tuple(out)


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


PARAMETERS: tuple[ParamSpec, ...] = _specs()
SPECS: dict[str, ParamSpec] = {s.name: s for s in PARAMETERS}
if len(SPECS) != len(PARAMETERS):
    raise RuntimeError("schema: a parameter is defined twice")

#: What a preset sets: every gain and option.
PRESET_KEYS: tuple[str, ...] = tuple(s.name for s in PARAMETERS if s.preset)

#: The preset the node (and so start_system.py) starts from when none is given:
#: the one designed for the 1 kHz loop (issue 7, docs/robust_preset.md). The
#: paper's law as printed stays available as ``preset: paper``.
DEFAULT_PRESET: str = SPECS["preset"].default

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
    """Joint names are unique and non-empty, two of them for the two-link model (any number with
    a ``robot_description`` or a ``robot_description_topic``); per-joint arrays
    have one item per joint (or one for all where allowed); the RBF arrays have one item per
    entry of ``Z = [q, q']``."""
    joints = list(v["joints"])
    n = len(joints)
    if n == 0 or len(set(joints)) != n or any(not j for j in joints):
        return f"joints: names must be non-empty and unique, got {joints}"
    if n != _MODEL_JOINTS and not v.get("robot_description") and not v.get("robot_description_topic"):
        return (f"joints: the model.* parameters are the two-link arm of Section 4: need "
                f"{_MODEL_JOINTS} joints, got {n}: {joints} (any other arm: robot_description or "
                "robot_description_topic)")
    per_joint = v.get("rbf.layout") == "per_joint"
    for s in PARAMETERS:
        if s.length is None:
            continue
        size = len(v[s.name])
        want = {"joints": (n,), "joints|1": (1, n), "state": (2 * n,)}.get(s.length, (s.length,))
        if per_joint and s.name.startswith("rbf."):     # (q_i, q_i') of every joint
            want = (2,) if s.name == "rbf.grid" else (2, 2 * n)
        if size not in want:
            text = " or ".join(str(w) for w in want)
            return f"{s.name}: needs {text} items for {n} joints {joints}, got {size}: {list(v[s.name])}"
    return None


def robot_description_topic_is_a_name(v: dict, ctx: RuleContext) -> str | None:
    """``robot_description_topic`` is '' or a ROS topic name (``/robot_description``: letters,
    digits, ``_`` and ``/``-separated tokens that do not start with a digit; relative names resolve
    in the node's namespace)."""
    topic = v.get("robot_description_topic", "")
    if topic and not _TOPIC_RE.match(topic):
        return (f"robot_description_topic: not a topic name (tokens of letters, digits and _ "
                f"separated by /, none starting with a digit), got {topic!r}")
    return None


_TOPIC_RE = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*\Z")


def rbf_box_is_ordered(v: dict, ctx: RuleContext) -> str | None:
    """``rbf.lo < rbf.hi`` item by item, and the grid has at most 4096 neurons."""
    for i, (lo, hi) in enumerate(zip(v["rbf.lo"], v["rbf.hi"])):
        if not lo < hi:
            return f"rbf.lo[{i}] = {lo} must be below rbf.hi[{i}] = {hi}"
    size = math.prod(v["rbf.grid"]) * (len(v["joints"]) if v.get("rbf.layout") == "per_joint" else 1)
    if size > 4096:
        return f"rbf.grid: {list(v['rbf.grid'])} gives {size} neurons, at most 4096"
    return None


def supervisor_margins_ordered(v: dict, ctx: RuleContext) -> str | None:
    """``supervisor.exit_margin < supervisor.enter_margin`` (the hysteresis of the supervisor)."""
    lo, hi = v["supervisor.exit_margin"], v["supervisor.enter_margin"]
    if not lo < hi:
        return f"supervisor.exit_margin = {lo} must be below supervisor.enter_margin = {hi}"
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
    for f in (joint_vectors_match_joints, robot_description_topic_is_a_name, rbf_box_is_ordered,
              supervisor_margins_ordered, signals_build, bounds_ordered_now, reference_inside_position_bounds,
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


def yaml_text() -> str:
    """The defaults file: standard ``ftc_controller: ros__parameters:`` YAML, commented."""
    return defaults_file_text(NODE_NAME, PARAMETERS, "\n".join((
        "Defaults of the ftc_controller node: generated from ftc_controller/parameters.yaml by",
        "  python -m ftc_controller.schema --write-docs",
        "(do not edit; a test fails when this file is stale). Start with",
        "  ftc_controller --ros-args --params-file <this file or a copy>",
        "A copy may keep only the parameters it changes. See doc/parameters.md.")))


def markdown_text() -> str:
    """``doc/parameters.md``: every parameter, the rules, the preset rule."""
    groups = {"gains": "Gains", "options": "Discretisation options (core.presets)",
              "law": "Law and preset", "reference": "Reference", "constraints": "Constraints",
              "rbf": "RBF network", "robot": "Robot, limits, timing", "model": "Model of M(q)",
              "supervisor": "Supervisor and recovery law (docs/supervisor.md)"}
    out = [
        "# ftc_controller parameters",
        "",
        "Generated from `ftc_controller/parameters.yaml` (the schema) and the rules of "
        "`ftc_controller/schema.py` by "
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
        out += [f"## {title}", "", *markdown_table(specs), ""]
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
