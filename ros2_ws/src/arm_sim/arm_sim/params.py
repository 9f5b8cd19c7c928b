"""The simulator's parameters: one schema file drives declarations, validation and docs.

The schema is ``parameters.yaml`` beside this module (data, read by
:func:`arm_scenario.spec.load_specs`); the entries with a ``scenario:`` key
(rate, disturbance, initial state, model) default to the paper's scenario,
``scenarios/paper.yaml``, where its numbers are written.

Every parameter is read-only (fixed at start-up; ``~/reset`` restarts a run
with them). Names that tools rely on are system.md's: ``joints``,
``rate_hz``, ``clock``, ``command_timeout``, ``disturbance``, ``initial.q``,
``initial.dq``, ``torque_limit``.

:func:`load_config` turns the declared values into a :class:`SimConfig`,
or raises :class:`ConfigError` listing every bad parameter with its value.
Integers are accepted where a double is expected (``-p rate_hz:=500``).

``torque_limit`` defaults to ``[60, 30]`` N m, not the paper's rated
``[20, 5]``: the rated torques only normalise the control energy (CE, Table 2
of the paper), and the paper's CE of about 6 itself implies torques above
them. The torque that makes the arm follow the paper's reference exactly
against its disturbance (inverse dynamics, ``tau = M yd'' + C yd' + G - d``)
peaks at 24 / 4.5 N m with ``lc = l/2`` and 40 / 8.5 N m with ``lc = l``
(gravity dominates), so ``[60, 30]`` leaves 1.5x / 3.5x headroom for the
transient and only stops a diverging controller from throwing the arm about.
Checked with the system: the paper's 20 s scenario in lockstep with the
``robust_1khz`` preset clipped no command here (``saturated: 0``); the printed
``paper`` preset diverges at 1 kHz (control_law.md section 8) and then it binds.
Saturation in a study belongs to the controller's own ``torque_limit``; set
the actuator's real limits here for a hardware study.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from arm_scenario.model import ArmModel
from arm_scenario.spec import ParamSpec, defaults_file_text, load_specs, markdown_table

__all__ = ["PARAMETERS", "SCHEMA_FILE", "SimConfig", "ConfigError", "load_config", "robot_config", "defaults",
           "PAPER_DISTURBANCE", "CLOCKS", "parameters_markdown", "doc_text", "doc_path", "config_text", "config_path"]

CLOCKS = ("realtime", "lockstep")


class ConfigError(ValueError):
    """Bad parameters; ``errors`` lists ``"name: reason (got value)"`` per parameter."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


#: The schema file (data): type, default, unit, description of every parameter.
SCHEMA_FILE = Path(__file__).resolve().parent / "parameters.yaml"

#: Every parameter, in file order (``scenario:`` entries default to the paper's scenario).
PARAMETERS: tuple[ParamSpec, ...] = load_specs(SCHEMA_FILE)
_BY_NAME = {p.name: p for p in PARAMETERS}

#: What the arm does once the command timed out (parameter ``command_timeout_action``).
TIMEOUT_ACTIONS = ("zero", "brake")

#: d(t) of Section 4 of the paper (the ``disturbance`` default, from the scenario file).
PAPER_DISTURBANCE = tuple(_BY_NAME["disturbance"].default)


@dataclass(frozen=True)
class SimConfig:
    """Validated parameters of one simulator run."""

    joints: tuple[str, ...]
    robot_file: str
    rate_hz: float
    clock: str
    command_timeout: float
    lockstep_timeout: float
    command_timeout_action: str
    wait_for_controller: float
    wait_for_start: bool
    wait_for_readers: int
    first_answer_timeout: float
    disturbance: tuple[str, ...]
    q0: tuple[float, ...]
    dq0: tuple[float, ...]
    torque_limit: tuple[float, ...]
    model: ArmModel
    joint_damping: tuple[float, ...]
    joint_friction: tuple[float, ...]
    duration: float
    gui: bool
    stats_file: str
    realtime_priority: int
    realtime_dds: bool
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def max_steps(self) -> int:
        """Steps of a run of ``duration`` (0 = unbounded)."""
        return int(round(self.duration * self.rate_hz)) if self.duration > 0 else 0


def defaults() -> dict:
    """``{name: default}`` of every parameter (the ``config/arm_sim.yaml`` content)."""
    return {p.name: (list(p.default) if isinstance(p.default, list) else p.default)
            for p in PARAMETERS}


def _coerce(p: ParamSpec, value, errors: list[str]):
    """``value`` as the kind of ``p``, or None after appending an error."""
    def bad(reason):
        errors.append(f"{p.name}: {reason} (got {value!r})")

    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if p.type == "double":
        if not is_num(value) or not math.isfinite(value):
            return bad("expected a finite number")
        return float(value)
    if p.type == "integer":
        if not isinstance(value, int) or isinstance(value, bool):
            return bad("expected an integer")
        return int(value)
    if p.type == "bool":
        if not isinstance(value, bool):
            return bad("expected true or false")
        return value
    if p.type == "string":
        if not isinstance(value, str):
            return bad("expected a string")
        return value
    if value is None and p.is_array:
        return ()  # an empty array on the command line arrives as "not set"
    if p.type == "double array":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return bad("expected a list of numbers")
        vals = list(value)
        if not all(is_num(v) and math.isfinite(v) for v in vals):
            return bad("expected a list of finite numbers")
        return tuple(float(v) for v in vals)
    if p.type == "string array":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return bad("expected a list of strings")
        vals = list(value)
        if not all(isinstance(v, str) for v in vals):
            return bad("expected a list of strings")
        return tuple(vals)
    raise AssertionError(p.type)


def load_config(values: dict) -> SimConfig:
    """Validate ``{name: value}`` (missing names take their defaults) into a :class:`SimConfig`.

    Raises
    ------
    ConfigError
        Listing every bad parameter, each as ``"name: reason (got value)"``.
    """
    errors: list[str] = []
    unknown = sorted(set(values) - set(_BY_NAME))
    if unknown:
        errors.append(f"unknown parameters {unknown}")
    v = {}
    for p in PARAMETERS:
        v[p.name] = _coerce(p, values.get(p.name, p.default), errors)
    raw = {k: values.get(k, _BY_NAME[k].default) for k in _BY_NAME}

    def need(name, ok, reason):
        if v[name] is not None and not ok(v[name]):
            errors.append(f"{name}: {reason} (got {raw[name]!r})")

    robot = bool(v["robot_file"])
    count = (lambda x: True) if robot else (lambda x: len(x) == 2)   # n joints: checked on loading
    need("joints", lambda j: (robot and not j) or (count(j) and len(set(j)) == len(j) and all(j)),
         "needs 2 distinct non-empty names (the model is a two-link arm)" if not robot
         else "needs distinct non-empty joint names of the robot file, or [] for every revolute joint")
    need("rate_hz", lambda r: 0 < r <= 10000, "must be in (0, 10000]")
    need("clock", lambda c: c in CLOCKS, f"must be one of {list(CLOCKS)}")
    need("command_timeout_action", lambda c: c in TIMEOUT_ACTIONS, f"must be one of {list(TIMEOUT_ACTIONS)}")
    for name in ("command_timeout", "lockstep_timeout", "wait_for_controller", "duration",
                 "first_answer_timeout"):
        need(name, lambda x: x >= 0, "must be >= 0")
    need("disturbance", lambda d: robot or len(d) in (0, 1, 2),
         "needs one expression per joint, one for all, or none")
    need("initial.q", count, "needs 2 values")
    need("initial.dq", count, "needs 2 values")
    need("torque_limit", lambda x: count(x) and all(t > 0 for t in x),
         "needs 2 values, each > 0" if not robot else "needs values > 0")
    for name in ("joint_damping", "joint_friction"):
        need(name, lambda x: len(x) == 2 and all(t >= 0 for t in x), "needs 2 values, each >= 0")
    need("realtime_priority", lambda x: 0 <= x <= 99, "must be in 0..99")
    need("wait_for_readers", lambda x: x >= 1, "must be >= 1")

    model = None
    mvals = {k.split(".", 1)[1]: v[k] for k in _BY_NAME if k.startswith("model.")}
    if all(x is not None for x in mvals.values()):
        for key in ("I1", "I2"):
            if mvals[key] == 0.0:
                mvals[key] = None
        try:
            model = ArmModel(**mvals)
        except ValueError as exc:
            errors.append(str(exc))
    if errors:
        raise ConfigError(errors)
    return SimConfig(
        joints=v["joints"], robot_file=v["robot_file"], rate_hz=v["rate_hz"], clock=v["clock"],
        command_timeout=v["command_timeout"], lockstep_timeout=v["lockstep_timeout"],
        command_timeout_action=v["command_timeout_action"],
        wait_for_controller=v["wait_for_controller"], wait_for_start=v["wait_for_start"],
        wait_for_readers=v["wait_for_readers"], first_answer_timeout=v["first_answer_timeout"],
        disturbance=v["disturbance"],
        q0=v["initial.q"], dq0=v["initial.dq"], torque_limit=v["torque_limit"], model=model,
        joint_damping=v["joint_damping"], joint_friction=v["joint_friction"],
        duration=v["duration"], gui=v["gui"], stats_file=v["stats_file"],
        realtime_priority=v["realtime_priority"], realtime_dds=v["realtime_dds"],
        raw=raw)


def robot_config(cfg: SimConfig, joints, effort) -> SimConfig:
    """``cfg`` for the robot file's ``joints`` (as loaded) and effort limits: the per-joint
    counts checked for ``n``, ``torque_limit`` from the URDF unless set (issue 17).

    Raises
    ------
    ConfigError
        Listing every parameter whose count does not fit the robot's ``n`` joints.
    """
    import dataclasses

    from .robot_loader import torque_limits

    n = len(joints)
    errors = [f"{name}: needs {n} values, one per joint of {cfg.robot_file!r} (got {list(x)!r})"
              for name, x in (("initial.q", cfg.q0), ("initial.dq", cfg.dq0)) if len(x) != n]
    if len(cfg.disturbance) not in (0, 1, n):
        errors.append(f"disturbance: needs one expression per joint ({n}), one for all, or none "
                      f"(got {list(cfg.disturbance)!r})")
    limit = cfg.torque_limit
    if not limit or (n != 2 and limit == tuple(_BY_NAME["torque_limit"].default)):
        limit = None                                   # unset: the URDF's effort limits
    try:
        limit = tuple(float(x) for x in torque_limits(limit, effort))
    except ValueError as exc:
        errors.append(f"torque_limit: {exc}")
    if errors:
        raise ConfigError(errors)
    return dataclasses.replace(cfg, joints=tuple(joints), torque_limit=limit,
                               joint_damping=(0.0,) * n, joint_friction=(0.0,) * n)


def parameters_markdown() -> str:
    """A markdown table of :data:`PARAMETERS` (for docs)."""
    return "\n".join(markdown_table(PARAMETERS)) + "\n"


def doc_path():
    """``doc/parameters.md`` of the package (generated by ``python -m arm_sim.params``)."""
    from ftc_msgs_py.paths import share_path

    return share_path("arm_sim", "doc", "parameters.md")


def config_path():
    """``config/arm_sim.yaml`` of the package (generated by ``python -m arm_sim.params``)."""
    from ftc_msgs_py.paths import share_path

    return share_path("arm_sim", "config", "arm_sim.yaml")


def doc_text() -> str:
    """The generated parameters page."""
    return ("# arm_sim parameters\n\n"
            "Generated from `arm_sim/parameters.yaml` by `python -m arm_sim.params`; do not edit.\n"
            "All are read-only (set at start-up: `--ros-args -p name:=value` or "
            "`--params-file config/arm_sim.yaml`).\n\n" + parameters_markdown())


def config_text() -> str:
    """The generated defaults file ``config/arm_sim.yaml``."""
    return defaults_file_text("arm_sim", PARAMETERS, "\n".join((
        "Defaults of the arm_sim node: generated from arm_sim/parameters.yaml by",
        "  python -m arm_sim.params",
        "(do not edit; a test fails when this file is stale). Use:",
        "  python -m arm_sim.node --ros-args --params-file arm_sim.yaml")))


if __name__ == "__main__":
    for path, text in ((doc_path(), doc_text()), (config_path(), config_text())):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(path)
