"""Load and validate a scenario YAML (``shared/spec/system.md``, "Scenario files").

A scenario is data: the arm model, the initial state, duration and rate, the
reference, the disturbance, the constraint bounds (eq. 3 of [1]), the RBF grid
(eq. 4) and the controller choice. Keys left out take the paper's values
(``scenarios/paper.yaml``, merged under the file); ``I1``, ``I2`` default to
``m l^2 / 4`` (:class:`~.model.ArmModel`). Every error is a
:class:`ScenarioError` naming the key path and the value::

    constraints.velocity.hi: unknown function 'foo' at position 3 (got 'foo(t)')
    rate_hz: must be > 0 (got -5)
    initial.q: expected 2 numbers (got [0.2])
    controller.gainz: unknown key

Any arm (issue 17): ``robot: {urdf: PATH, joints: [...], g: 9.81}`` in place
of ``model:`` gives the n-joint :class:`~.rigid_body.RigidBodyModel` of that
URDF (``PATH`` a file or a path inside pybullet_data; ``joints`` default
every revolute joint in order). ``initial.q``, ``initial.dq`` then have one
value per joint; ``reference``, ``disturbance`` and each bound are one
expression for all joints or one per joint. A robot scenario takes from the
paper's file only what does not depend on the arm (``duration``,
``rate_hz``, ``controller``); ``model``, ``initial`` and ``rbf`` are its own,
and a per-joint list of the paper's (two entries) is refused for ``n != 2``.

Besides the types, the loader checks what the law needs to run: ``lo <
hi`` for every bound and the reference strictly inside the position bounds
at ``t = 0``; and, over ``[0, duration]``, what
:func:`~.signal_check.check_signals` checks (every signal and its analytic
derivative finite, no pole between grid points, ``lo < hi``, the reference
strictly inside the position bounds) and a finite disturbance, on a grid
holding every control instant with steps of at most 1 ms (at most 200,001
points)::

    constraints.position.hi[1]: time derivative not finite at t = 0.703 s (inf, joint 2) (got 'exp(1000*t)')
    constraints.velocity: lo >= hi for joint 1 at t = 0.893 s (0.786 >= 0.784094) (got {'hi': ..., 'lo': '-1 + 2*t'})
    reference: leaves the position bounds at t = 0.056 s (y_d = 0.456 not strictly inside (-0.522364, 0.455597), joint 1) (got '0.4 + t')

Any finite start is taken (issue 15): a start outside the position or
velocity bounds, or (``npftcsc``) with its mapped tracking error ``e1(0)``
(eq. 9) outside the tracking bounds, loads; :attr:`Scenario.start`
(:class:`~.start_check.StartCheck`) says so, with one note per joint and
bound in the errors' ``"<key>: ..."`` form, and what the controller's
supervisor does with it (``bounds``: the run begins in recovery;
``funnel``: the law engages with a re-planned funnel, Remark 10)::

    initial.q: q[0] = 0.5 is not strictly inside the position bounds (-0.55, 0.45) at t = 0 (joint 1): the run begins in recovery (...)

``controller.gains`` accepts any name ``[a-z_][a-z0-9_]*`` with a finite
number and ``controller.options`` any such name with a number, a string or a
list of numbers: the law's :func:`~.law.make_config` rejects unknown gains
and options and owns their ranges.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4.
"""

from __future__ import annotations

import copy
import math
import numbers
import re
import reprlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from . import signal_check as _signal_check
from .metrics import rated_torques
from .model import MODEL_SPECS, ArmModel
from .signals import BoundPair, SignalError, TimeSignals, VectorSignal
from .start_check import INSIDE, StartCheck, check_start

__all__ = ["ScenarioError", "Scenario", "load_scenario", "default_scenario_path", "JOINTS", "LAWS",
           "RBF_LAYOUTS"]

JOINTS = 2
"""Joints of the arm of Section 4 of [1] (the model is two-link)."""
LAWS = ("npftcsc", "npcsc")
RBF_LAYOUTS = ("grid", "per_joint")
"""``rbf.layout``: a full grid over ``Z = [q, q']``, or a grid per joint on its own ``(q_i, q_i')``."""
"""``npftcsc``: the paper's law; ``npcsc``: the baseline of control_law.md section 6."""

_MAX_FILE_BYTES = 1 << 20
_MAX_GRID_POINTS = 200_001  # 200 s at 1 kHz; a longer run is checked on a coarser grid
_MAX_NEURONS = 1_000_000
_NAME_RE = re.compile(r"[a-z_][a-z0-9_]*\Z", re.ASCII)
_NUMBER_TEXT_RE = re.compile(r"[ ]*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?[ ]*\Z", re.ASCII)
_NO_VALUE = object()

_repr = reprlib.Repr()
_repr.maxstring = 80
_repr.maxother = 80
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 8
_repr.maxlevel = 3


def _show(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return _repr.repr(value)


class ScenarioError(ValueError):
    """An invalid scenario: ``"<key>: <reason> (got <value>)"``.

    Attributes
    ----------
    key : str
        Dotted key path (``constraints.position.lo``, ``reference[1]``); empty
        for problems with the file itself.
    value : object
        The offending value (``None`` if there is none to show).
    reason : str
        The message without key and value.
    """

    def __init__(self, key: str, value=_NO_VALUE, reason: str = "", *, show_value: bool = True):
        self.key = key
        self.value = None if value is _NO_VALUE else value
        self.reason = reason
        msg = f"{key}: {reason}" if key else reason
        if show_value and value is not _NO_VALUE:
            msg += f" (got {_show(value)})"
        super().__init__(msg)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario (see the module doc); arrays are read-only.

    ``controller`` is ``{"law", "preset", "gains", "options"}``; ``rbf`` is
    ``{"grid", "lo", "hi", "width"}`` (keyword arguments of
    :func:`~.rbf.grid_layout`), with ``"layout": "per_joint"`` for the
    per-joint layout (``ftc_controller.core.rbf.layout_from_spec``); ``raw``
    the validated, merged mapping with numbers as floats and ``I1``, ``I2``
    filled in. ``model`` is the two-link :class:`ArmModel` or, for a
    ``robot:`` scenario, a :class:`~.rigid_body.RigidBodyModel`.
    """

    model: object  # ArmModel | RigidBodyModel
    q0: np.ndarray
    dq0: np.ndarray
    duration: float
    rate_hz: float
    reference: object  # VectorSignal
    disturbance: object  # VectorSignal
    signals: TimeSignals
    rbf: dict
    controller: dict
    raw: dict
    source: str | None = None
    start: StartCheck = INSIDE

    @property
    def notes(self) -> tuple:
        """What the loader noticed but took (``start.notes``: a start outside the domain, issue 15)."""
        return self.start.notes

    @property
    def dt(self) -> float:
        """Control period ``1 / rate_hz`` [s]."""
        return 1.0 / self.rate_hz

    @property
    def steps(self) -> int:
        """Control steps in ``duration``: ``round(duration * rate_hz)``."""
        return max(1, int(round(self.duration * self.rate_hz)))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.shape[0]

    @property
    def tau_rated(self) -> tuple:
        """Rated torque per joint [N m] of the CE metric: the paper's ``(20, 5)`` for the
        two-link model, the URDF's effort limits (1 where it has none) for a robot."""
        return rated_torques(None if isinstance(self.model, ArmModel) else self.model.effort_limits)


# ---------------------------------------------------------------------------
# paths and defaults

def default_scenario_path() -> Path:
    """The paper's scenario: ``paper.yaml``, package data of ``arm_scenario``.

    ``scenarios/paper.yaml`` at the repository root is a link to this file,
    so the documented command lines name it there.
    """
    return Path(__file__).resolve().parent / "scenarios" / "paper.yaml"


_DEFAULTS_CACHE: dict = {}


def _paper_defaults() -> dict:
    path = default_scenario_path()
    stamp = path.stat().st_mtime_ns
    hit = _DEFAULTS_CACHE.get(path)
    if hit is None or hit[0] != stamp:
        data = _read_yaml(path)
        if not isinstance(data, dict):
            raise ScenarioError("", str(path), "the paper scenario file is not a mapping")
        hit = _DEFAULTS_CACHE[path] = (stamp, data)
    return copy.deepcopy(hit[1])


def _read_yaml(path: Path):
    try:
        size = path.stat().st_size
        if size > _MAX_FILE_BYTES:
            raise ScenarioError("", str(path), f"scenario file too large ({size} bytes, at most {_MAX_FILE_BYTES})")
        text = path.read_text(encoding="utf-8")
    except ScenarioError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("", str(path), f"cannot read the scenario file: {exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError("", str(path), f"invalid YAML: {exc}".replace("\n", " ")) from None
    except RecursionError:
        raise ScenarioError("", str(path), "invalid YAML: nested too deeply") from None


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged into a copy of ``base``: mappings recursively, anything else replaces."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def _expand_dotted(over: dict, where: str = "overrides") -> dict:
    """``{"model.lc1": 1}`` -> ``{"model": {"lc1": 1}}`` (CLI-style overrides), recursively."""
    out: dict = {}
    for k, v in over.items():
        if isinstance(v, dict):
            v = _expand_dotted(v, where)
        if isinstance(k, str) and "." in k:
            head, *rest = k.split(".")
            node = out
            for part in [head] + rest[:-1]:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise ScenarioError(f"{where}.{k}", v, f"conflicts with the value given for {part!r}")
            leaf = rest[-1]
            node[leaf] = _merge(node[leaf], v) if isinstance(v, dict) and isinstance(node.get(leaf), dict) else v
        else:
            out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


# ---------------------------------------------------------------------------
# field checks

def _mapping(value, key: str, allowed) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(key, value, "expected a mapping")
    for k in value:
        if k not in allowed:
            raise ScenarioError(f"{key}.{k}" if key else str(k), value[k], "unknown key", show_value=False)
    return value


def _number(value, key: str, *, positive: bool = False, finite: bool = True) -> float:
    v = value
    if isinstance(v, str) and _NUMBER_TEXT_RE.match(v):  # YAML 1.1 reads 1e-3 as a string
        v = float(v)
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ScenarioError(key, value, "expected a number")
    v = float(v)
    if math.isnan(v) or (finite and not math.isfinite(v)):
        raise ScenarioError(key, value, "must be a finite number")
    if positive and not v > 0:
        raise ScenarioError(key, value, "must be > 0")
    return v


def _numbers(value, key: str, count: int, what: str = "numbers") -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != count:
        raise ScenarioError(key, value, f"expected {count} {what}")
    out = []
    for item in value:
        try:
            out.append(_number(item, key))
        except ScenarioError:
            raise ScenarioError(key, value, f"expected {count} finite {what}") from None
    return out


def _signal(value, key: str, n: int):
    try:
        return VectorSignal.from_spec(value, n, key=key)
    except SignalError as exc:
        raise ScenarioError(exc.key, exc.value, exc.reason) from None


#: Physical plausibility limits of the model block (far beyond any arm; they keep
#: p1..p5 = products of masses and squared lengths finite in float64).
def _check_model(raw: dict) -> tuple[ArmModel, dict]:
    m = _mapping(raw, "model", ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g"))
    vals = {}
    for k in ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g"):
        if k in ("I1", "I2") and m.get(k) is None:
            continue
        if k not in m:
            raise ScenarioError(f"model.{k}", reason="missing")
        spec = MODEL_SPECS[k]
        vals[k] = _number(m[k], f"model.{k}", positive=spec.lo_open)
        limit = spec.range[1]
        if abs(vals[k]) > limit:
            raise ScenarioError(f"model.{k}", m[k], f"must be at most {limit:g} in magnitude "
                                f"({spec.unit}; larger values overflow the model terms)")
    try:
        model = ArmModel(**vals)
    except ValueError as exc:
        raise ScenarioError("model", m, str(exc)) from None
    return model, {k: getattr(model, k) for k in ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g")}


def _check_robot(raw) -> tuple:
    """``robot: {urdf, joints, g}``: the :class:`~.rigid_body.RigidBodyModel` of that URDF."""
    r = _mapping(raw, "robot", ("urdf", "joints", "g"))
    if "urdf" not in r:
        raise ScenarioError("robot.urdf", reason="missing")
    urdf = r["urdf"]
    if not isinstance(urdf, str) or not urdf.strip():
        raise ScenarioError("robot.urdf", urdf, "expected a path (a file, or a path inside pybullet_data)")
    joints = r.get("joints")
    if joints is not None and (not isinstance(joints, list) or not joints
                               or not all(isinstance(j, str) and j for j in joints)):
        raise ScenarioError("robot.joints", joints, "expected a list of joint names")
    g = _number(r.get("g", 9.81), "robot.g")
    from .rigid_body import RigidBodyModel  # pinocchio: only for robot scenarios
    try:
        model = RigidBodyModel.from_file(urdf, joints, g=g)
    except ValueError as exc:
        key = "robot.joints" if str(exc).startswith("joints:") else "robot.urdf"
        raise ScenarioError(key, joints if key == "robot.joints" else urdf, str(exc)) from None
    except OSError as exc:
        raise ScenarioError("robot.urdf", urdf, f"cannot read the robot file: {exc}") from None
    return model, {"urdf": urdf, "joints": list(model.joints), "g": g}


def _check_rbf(raw: dict, n: int) -> dict:
    r = _mapping(raw, "rbf", ("layout", "grid", "lo", "hi", "width"))
    layout = r.get("layout", "grid")
    if layout not in RBF_LAYOUTS:
        raise ScenarioError("rbf.layout", layout, f"must be one of {', '.join(RBF_LAYOUTS)}")
    for k in ("grid", "lo", "hi", "width"):
        if k not in r:
            raise ScenarioError(f"rbf.{k}", reason="missing")
    per_joint = layout == "per_joint"
    dims = 2 if per_joint else 2 * n
    grid = r["grid"]
    what = "centres along q_i and q_i' of each joint" if per_joint else "centres per dimension of [q, q']"
    if (not isinstance(grid, (list, tuple)) or len(grid) != dims
            or not all(isinstance(g, numbers.Integral) and not isinstance(g, bool) and g >= 1 for g in grid)):
        raise ScenarioError("rbf.grid", grid, f"expected {dims} integers >= 1 ({what})")
    grid = [int(g) for g in grid]
    neurons = math.prod(grid) * (n if per_joint else 1)
    if neurons > _MAX_NEURONS:
        raise ScenarioError("rbf.grid", grid, f"too many neurons ({neurons}, at most {_MAX_NEURONS})")
    box = []
    for side in ("lo", "hi"):
        v = r[side]
        if per_joint and isinstance(v, (list, tuple)) and len(v) == 2:   # (q_i, q_i') of every joint
            v = _numbers(v, f"rbf.{side}", 2)
            v = [v[0]] * n + [v[1]] * n
        what = f"numbers ([q, q']{'; or 2: (q_i, q_i) of every joint' if per_joint else ''})"
        box.append(_numbers(v, f"rbf.{side}", 2 * n, what.replace("(q_i, q_i)", "(q_i, q_i')")))
    lo, hi = box
    if not all(a < b for a, b in zip(lo, hi)):
        raise ScenarioError("rbf.hi", hi, f"must exceed rbf.lo = {lo} in every dimension")
    width = _number(r["width"], "rbf.width", positive=True)
    out = {"grid": grid, "lo": lo, "hi": hi, "width": width}
    if per_joint:
        out = {"layout": layout, **out}
    return out


def _check_controller(raw: dict, presets=None) -> dict:
    c = _mapping(raw, "controller", ("law", "preset", "gains", "options"))
    law = c.get("law", "npftcsc")
    if law not in LAWS:
        raise ScenarioError("controller.law", law, f"must be one of {', '.join(LAWS)}")
    preset = c.get("preset", "paper")
    if not isinstance(preset, str) or not _NAME_RE.match(preset):
        raise ScenarioError("controller.preset", preset, "not a valid preset name ([a-z_][a-z0-9_]*)")
    if presets is not None and preset not in presets:
        raise ScenarioError("controller.preset", preset, f"unknown preset (known: {', '.join(sorted(presets))})")
    gains_raw = c.get("gains") or {}
    if not isinstance(gains_raw, dict):
        raise ScenarioError("controller.gains", gains_raw, "expected a mapping of gain names to numbers")
    gains = {}
    for name, v in gains_raw.items():
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ScenarioError(f"controller.gains.{name}", v, "not a valid gain name ([a-z_][a-z0-9_]*)")
        gains[name] = _number(v, f"controller.gains.{name}")
    options_raw = c.get("options") or {}
    if not isinstance(options_raw, dict):
        raise ScenarioError("controller.options", options_raw, "expected a mapping of option names to values")
    options = {}
    for name, v in options_raw.items():
        key = f"controller.options.{name}"
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ScenarioError(key, v, "not a valid option name ([a-z_][a-z0-9_]*)")
        if isinstance(v, (str, bool)):  # e.g. filter: exact, tracking_map: false
            options[name] = v
        elif isinstance(v, (list, tuple)):
            if not v or len(v) > 64:
                raise ScenarioError(key, v, "expected a number, a string or a list of 1 to 64 numbers")
            options[name] = [_number(x, key, finite=False) for x in v]
        else:
            options[name] = _number(v, key, finite=False)
    return {"law": law, "preset": preset, "gains": gains, "options": options}


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _check_start(signals: TimeSignals, q0, dq0, law: str, texts: dict) -> StartCheck:
    """Bounds ordered and the reference strictly inside the position bounds at ``t = 0`` (else
    :class:`ScenarioError`); where the initial state lies (:func:`~.start_check.check_start`)."""
    n = q0.shape[0]
    s = signals.sample(0.0)
    for kind, lo, hi in (("position", s.pos_lo, s.pos_hi), ("velocity", s.vel_lo, s.vel_hi),
                         ("tracking", s.trk_lo, s.trk_hi)):
        for j in range(n):
            if not (math.isfinite(lo[j]) and math.isfinite(hi[j]) and lo[j] < hi[j]):
                raise ScenarioError(f"constraints.{kind}", texts[f"constraints.{kind}"],
                                    f"lo(0) = {_fmt(lo[j])} must be below hi(0) = {_fmt(hi[j])} (joint {j + 1})")
    for j in range(n):
        if not s.pos_lo[j] < s.yd[j] < s.pos_hi[j]:
            raise ScenarioError("reference", texts["reference"],
                                f"y_d(0) = {_fmt(s.yd[j])} is not strictly inside the position bounds "
                                f"({_fmt(s.pos_lo[j])}, {_fmt(s.pos_hi[j])}) at t = 0 (joint {j + 1})")
    return check_start(signals, q0, dq0, law)


def _check_run(signals: TimeSignals, disturbance: VectorSignal, duration: float, rate_hz: float,
               texts: dict) -> None:
    """The law's signals over the whole run (:func:`~.signal_check.check_signals`: values and
    derivatives finite, no pole, ``lo < hi``, the reference inside the position bounds, a
    finite disturbance), on a grid that holds every control instant ``k / rate_hz`` (the period
    split into steps of at most 1 ms; at most :data:`_MAX_GRID_POINTS` points)."""
    dt = 1.0 / rate_hz
    step = dt / max(1, math.ceil(dt / _signal_check.DEFAULT_STEP - 1e-9))
    fault = _signal_check.check_signals(signals, 0.0, duration, step=step,
                                        max_points=_MAX_GRID_POINTS,
                                        extra=(("disturbance", disturbance),))
    if fault is not None:
        per_joint = {k for k, v in texts.items() if isinstance(v, (list, tuple)) and len(v) > 1}
        where = fault.where(per_joint)
        value = texts[fault.key][fault.joint] if where.endswith("]") else texts[fault.key]
        raise ScenarioError(where, value, fault.reason())


def _readonly(values) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------------
# entry point

_TOP_KEYS = ("description", "model", "robot", "initial", "duration", "rate_hz", "reference", "disturbance",
             "constraints", "rbf", "controller")


def load_scenario(source, *, overrides: dict | None = None, presets=None) -> Scenario:
    """Load, merge over the paper's values, and validate a scenario.

    Parameters
    ----------
    source : str, Path or dict
        A YAML file path, or the mapping itself (``None`` or an empty file
        means the paper's scenario).
    overrides : dict, optional
        Nested mapping merged over the file (e.g. ``{"model": {"lc1": 1.0,
        "lc2": 1.0}}`` for a CLI ``--lc 1.0``); dotted keys
        (``{"model.lc1": 1.0}``) are expanded.
    presets : collection of str, optional
        The preset names the controller knows (``ftc_controller.core.presets.PRESETS``):
        ``controller.preset`` must be one of them. Without it any name is taken
        (this package knows no controller); the controller refuses an unknown one.

    Raises
    ------
    ScenarioError
        Naming the key path and the value.
    """
    try:
        return _load(source, overrides, presets)
    except RecursionError:  # a mapping nested thousands deep, from a Python caller
        raise ScenarioError("", reason="the scenario is nested too deeply") from None


def _load(source, overrides, presets=None) -> Scenario:
    origin = None
    if isinstance(source, (str, Path)):
        origin = str(source)
        data = _read_yaml(Path(source))
    elif source is None or isinstance(source, dict):
        data = copy.deepcopy(source)
    else:
        raise ScenarioError("", source, "a scenario source is a file path or a mapping")
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError("", data, "a scenario must be a mapping of keys (model, initial, ...)")
    if overrides is not None:
        if not isinstance(overrides, dict):
            raise ScenarioError("overrides", overrides, "expected a mapping")
        data = _merge(data, _expand_dotted(overrides))
    _mapping(data, "", _TOP_KEYS)
    defaults = _paper_defaults()
    if "robot" in data:
        if "model" in data:
            raise ScenarioError("model", data["model"], "a scenario gives either model: (the two-link arm) "
                                "or robot: (a URDF), not both", show_value=False)
        for key in ("model", "initial", "rbf"):
            defaults.pop(key, None)
        for key in ("initial", "rbf"):
            if key not in data:
                raise ScenarioError(key, reason="missing (a robot: scenario gives its own)")
    merged = _merge(defaults, data)

    description = merged.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description", description, "expected a string")
    if "robot" in merged:
        model, model_raw = _check_robot(merged["robot"])
    else:
        model, model_raw = _check_model(merged["model"])
    n = model.n
    initial = _mapping(merged["initial"], "initial", ("q", "dq"))
    q0 = _readonly(_numbers(initial.get("q"), "initial.q", n))
    dq0 = _readonly(_numbers(initial.get("dq"), "initial.dq", n))
    duration = _number(merged["duration"], "duration", positive=True)
    rate_hz = _number(merged["rate_hz"], "rate_hz", positive=True)
    if duration * rate_hz < 1:
        raise ScenarioError("duration", merged["duration"], f"shorter than one control period (1/{_fmt(rate_hz)} s)")
    reference = _signal(merged["reference"], "reference", n)
    disturbance = _signal(merged["disturbance"], "disturbance", n)
    cons = _mapping(merged["constraints"], "constraints", ("position", "velocity", "tracking"))
    pairs = {}
    for kind in ("position", "velocity", "tracking"):
        pair = _mapping(cons.get(kind), f"constraints.{kind}", ("lo", "hi"))
        for side in ("lo", "hi"):
            if side not in pair:
                raise ScenarioError(f"constraints.{kind}.{side}", reason="missing")
        pairs[kind] = BoundPair(_signal(pair["lo"], f"constraints.{kind}.lo", n),
                                _signal(pair["hi"], f"constraints.{kind}.hi", n))
    signals = TimeSignals(reference, pairs["position"], pairs["velocity"], pairs["tracking"])
    rbf = _check_rbf(merged["rbf"], n)
    controller = _check_controller(merged["controller"], presets)

    texts = {"reference": merged["reference"], "disturbance": merged["disturbance"]}
    for kind in ("position", "velocity", "tracking"):
        texts[f"constraints.{kind}"] = cons[kind]
        for side in ("lo", "hi"):
            texts[f"constraints.{kind}.{side}"] = cons[kind][side]
    start = _check_start(signals, q0, dq0, controller["law"], texts)
    _check_run(signals, disturbance, duration, rate_hz, texts)

    raw = {
        ("robot" if "robot" in merged else "model"): model_raw,
        "initial": {"q": q0.tolist(), "dq": dq0.tolist()},
        "duration": duration,
        "rate_hz": rate_hz,
        "reference": copy.deepcopy(merged["reference"]),
        "disturbance": copy.deepcopy(merged["disturbance"]),
        "constraints": {k: {"lo": copy.deepcopy(cons[k]["lo"]), "hi": copy.deepcopy(cons[k]["hi"])}
                        for k in ("position", "velocity", "tracking")},
        "rbf": copy.deepcopy(rbf),
        "controller": copy.deepcopy(controller),
    }
    if description:
        raw["description"] = description
    return Scenario(model=model, q0=q0, dq0=dq0, duration=duration, rate_hz=rate_hz, reference=reference,
                    disturbance=disturbance, signals=signals, rbf=rbf, controller=controller, raw=raw,
                    source=origin, start=start)
