"""The simulator's parameters: one schema drives declarations, validation and docs.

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

from arm_scenario.model import ArmModel
from ftc_msgs_py import names

__all__ = ["PARAMETERS", "Param", "SimConfig", "ConfigError", "load_config", "defaults",
           "PAPER_DISTURBANCE", "CLOCKS", "parameters_markdown", "doc_text", "doc_path"]

#: d(t) of Section 4 of the paper.
PAPER_DISTURBANCE = ("0.5*sin(t) + 0.7*cos(t)", "0.5*cos(t) + 0.4*sin(t)")
CLOCKS = ("realtime", "lockstep")


class ConfigError(ValueError):
    """Bad parameters; ``errors`` lists ``"name: reason (got value)"`` per parameter."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


@dataclass(frozen=True)
class Param:
    """One parameter: name, kind, default, unit and description."""

    name: str
    kind: str          # "double", "int", "bool", "string", "double[]", "string[]"
    default: object
    unit: str
    description: str


_M = ArmModel()
PARAMETERS: tuple[Param, ...] = (
    Param("joints", "string[]", list(names.JOINTS), "",
          "joint names, base joint first: order of /joint_states and of command data"),
    Param("rate_hz", "double", 1000.0, "Hz",
          "physics and publishing rate; one pybullet step of 1/rate_hz per JointState "
          "(0 < r <= 10000)"),
    Param("clock", "string", "realtime", "",
          "'realtime': steps paced by the wall clock, latest command held; 'lockstep': each "
          "step waits for the command answering the previous state (deterministic)"),
    Param("command_timeout", "double", 0.1, "s",
          "zero torque once no valid command came for this long, counted in sim steps in both "
          "clocks; 0 disables. 0.1 s: a controller stall of 50-80 ms on this loaded 2-core "
          "machine turned into zero torque at 0.05 s and lost the arm (docs/timing_model.md)"),
    Param("lockstep_timeout", "double", 0.5, "s",
          "lockstep only: wall time to wait for the answer to a state before stepping with the "
          "held command (counted); 0 waits forever"),
    Param("wait_for_controller", "double", 10.0, "s",
          "before state 0, wait up to this long for a controller (a node publishing commands "
          "and reading JointStates) with every JointState and /clock reader and command "
          "writer in the graph matched (counted from ~/start with wait_for_start); then "
          "start anyway. 0 starts at once"),
    Param("wait_for_start", "bool", False, "",
          "do not start by itself: wait (without limit) for a call of ~/start "
          "(std_srvs/Trigger), the launcher's start signal; the run then starts as soon as "
          "the controller has matched (wait_for_controller)"),
    Param("wait_for_readers", "int", 1, "",
          "before state 0, wait (as wait_for_controller) for at least this many matched "
          "/joint_states readers: the launcher passes 2 with its recorder, whose reader this "
          "node's graph may not show yet when the controller's does (>= 1)"),
    Param("first_answer_timeout", "double", 0.25, "s",
          "realtime: the clock starts at the controller's answer to state 0, or after this "
          "long without one; keep it below the controller's stale_timeout. 0 starts the "
          "clock at once"),
    Param("disturbance", "string[]", list(PAPER_DISTURBANCE), "N m",
          "d(t) added to the commanded torque, one expression per joint or one for all "
          "(whitelist grammar); [] for none. Default: Section 4 of the paper"),
    Param("initial.q", "double[]", [0.2, 0.1], "rad",
          "initial joint positions (paper: [0.2, 0.1])"),
    Param("initial.dq", "double[]", [0.4, 0.5], "rad/s",
          "initial joint velocities (paper: [0.4, 0.5])"),
    Param("torque_limit", "double[]", [60.0, 30.0], "N m",
          "actuator limit per joint: commands are clipped to +-limit (counted). Above the "
          "paper's rated [20, 5], which only scale CE; does not bind in the paper's scenario "
          "under a tracking controller"),
    Param("model.m1", "double", _M.m1, "kg", "link 1 mass"),
    Param("model.m2", "double", _M.m2, "kg", "link 2 mass"),
    Param("model.l1", "double", _M.l1, "m", "link 1 length"),
    Param("model.l2", "double", _M.l2, "m", "link 2 length"),
    Param("model.lc1", "double", _M.lc1, "m", "joint 1 to link 1 centroid"),
    Param("model.lc2", "double", _M.lc2, "m", "joint 2 to link 2 centroid"),
    Param("model.I1", "double", 0.0, "kg m^2",
          "link 1 inertia about its centroid (axis parallel to the joints); 0 = m1 l1^2 / 4"),
    Param("model.I2", "double", 0.0, "kg m^2",
          "link 2 inertia about its centroid; 0 = m2 l2^2 / 4"),
    Param("model.g", "double", _M.g, "m/s^2", "gravity (acts along -z; q = 0 is horizontal)"),
    Param("joint_damping", "double[]", [0.0, 0.0], "N m s/rad",
          "viscous joint damping (pybullet jointDamping); the paper's plant has none"),
    Param("joint_friction", "double[]", [0.0, 0.0], "N m",
          "Coulomb joint friction (pybullet velocity motor, target 0); the paper's plant has none"),
    Param("duration", "double", 0.0, "s",
          "stop and exit cleanly after this much sim time; 0 runs until shut down"),
    Param("gui", "bool", False, "", "open the pybullet GUI (needs a display)"),
    Param("stats_file", "string", "", "",
          "write the final run statistics as JSON to this path at shutdown; '' = none"),
    Param("realtime_priority", "int", 50, "",
          "realtime clock: SCHED_FIFO priority (1-99) of the stepping thread when the OS "
          "permits (else normal scheduling, logged); 50 as ros2_control's controller_manager; "
          "0 keeps the normal scheduler"),
)
_BY_NAME = {p.name: p for p in PARAMETERS}


@dataclass(frozen=True)
class SimConfig:
    """Validated parameters of one simulator run."""

    joints: tuple[str, ...]
    rate_hz: float
    clock: str
    command_timeout: float
    lockstep_timeout: float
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


def _coerce(p: Param, value, errors: list[str]):
    """``value`` as the kind of ``p``, or None after appending an error."""
    def bad(reason):
        errors.append(f"{p.name}: {reason} (got {value!r})")

    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if p.kind == "double":
        if not is_num(value) or not math.isfinite(value):
            return bad("expected a finite number")
        return float(value)
    if p.kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            return bad("expected an integer")
        return int(value)
    if p.kind == "bool":
        if not isinstance(value, bool):
            return bad("expected true or false")
        return value
    if p.kind == "string":
        if not isinstance(value, str):
            return bad("expected a string")
        return value
    if value is None and p.kind.endswith("[]"):
        return ()  # an empty array on the command line arrives as "not set"
    if p.kind == "double[]":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return bad("expected a list of numbers")
        vals = list(value)
        if not all(is_num(v) and math.isfinite(v) for v in vals):
            return bad("expected a list of finite numbers")
        return tuple(float(v) for v in vals)
    if p.kind == "string[]":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            return bad("expected a list of strings")
        vals = list(value)
        if not all(isinstance(v, str) for v in vals):
            return bad("expected a list of strings")
        return tuple(vals)
    raise AssertionError(p.kind)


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

    need("joints", lambda j: len(j) == 2 and len(set(j)) == 2 and all(j),
         "needs 2 distinct non-empty names (the model is a two-link arm)")
    need("rate_hz", lambda r: 0 < r <= 10000, "must be in (0, 10000]")
    need("clock", lambda c: c in CLOCKS, f"must be one of {list(CLOCKS)}")
    for name in ("command_timeout", "lockstep_timeout", "wait_for_controller", "duration",
                 "first_answer_timeout"):
        need(name, lambda x: x >= 0, "must be >= 0")
    need("disturbance", lambda d: len(d) in (0, 1, 2),
         "needs one expression per joint, one for all, or none")
    need("initial.q", lambda x: len(x) == 2, "needs 2 values")
    need("initial.dq", lambda x: len(x) == 2, "needs 2 values")
    need("torque_limit", lambda x: len(x) == 2 and all(t > 0 for t in x),
         "needs 2 values, each > 0")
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
        joints=v["joints"], rate_hz=v["rate_hz"], clock=v["clock"],
        command_timeout=v["command_timeout"], lockstep_timeout=v["lockstep_timeout"],
        wait_for_controller=v["wait_for_controller"], wait_for_start=v["wait_for_start"],
        wait_for_readers=v["wait_for_readers"], first_answer_timeout=v["first_answer_timeout"],
        disturbance=v["disturbance"],
        q0=v["initial.q"], dq0=v["initial.dq"], torque_limit=v["torque_limit"], model=model,
        joint_damping=v["joint_damping"], joint_friction=v["joint_friction"],
        duration=v["duration"], gui=v["gui"], stats_file=v["stats_file"],
        realtime_priority=v["realtime_priority"], raw=raw)


def parameters_markdown() -> str:
    """A markdown table of :data:`PARAMETERS` (for docs)."""
    rows = ["| parameter | type | default | unit | description |", "|---|---|---|---|---|"]
    for p in PARAMETERS:
        rows.append(f"| `{p.name}` | {p.kind} | `{p.default!r}` | {p.unit} | {p.description} |")
    return "\n".join(rows) + "\n"


def doc_path():
    """``doc/parameters.md`` of the package (generated by ``python -m arm_sim.params``)."""
    from ftc_msgs_py.paths import share_path

    return share_path("arm_sim", "doc", "parameters.md")


def doc_text() -> str:
    """The generated parameters page."""
    return ("# arm_sim parameters\n\n"
            "Generated from `arm_sim/params.py` by `python -m arm_sim.params`; do not edit.\n"
            "All are read-only (set at start-up: `--ros-args -p name:=value` or "
            "`--params-file config/arm_sim.yaml`).\n\n" + parameters_markdown())


if __name__ == "__main__":
    path = doc_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(doc_text(), encoding="utf-8")
    print(path)
