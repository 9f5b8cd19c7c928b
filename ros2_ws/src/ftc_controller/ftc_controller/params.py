"""The schema on a live rclpy node: declarations, whole-request validation, atomic swap.

- the descriptors come from the shared engine (``ftc_runtime.parameters``:
  description with unit and equation, ranges, ``read_only``, additional
  constraints for what a ROS range cannot say).
- :func:`declare_all` declares every parameter; the gains and options not
  given at start-up come from the start-up ``preset`` (the preset rule).
- :class:`ParameterGate` holds the accepted values. Its pre-set callback
  applies the preset rule to a request, its on-set callback validates the
  whole resulting set (:func:`ftc_controller.schema.check`) and builds the
  new :class:`~ftc_controller.settings.Settings`, its post-set callback
  hands that bundle to the node in one call. rclpy commits the values only
  when the on-set callback accepts, so values and settings change together.
- :class:`~ftc_runtime.parameters.AtomicParameterService` (the shared engine)
  replaces rclpy's parameter services so
  that a multi-parameter ``set_parameters`` request, too, applies all of
  its parameters or none (rclpy applies them one by one), and so that a
  wrong type is refused with a message that says what to write.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from ftc_runtime.parameters import (ROS_TYPES, AtomicParameterService, descriptor, normalize,
                                    type_error)

from . import schema
from .settings import Settings, build_settings

__all__ = ["ROS_TYPES", "descriptor", "declare_all", "StartupError", "ParameterGate",
           "AtomicParameterService", "normalize"]

class StartupError(RuntimeError):
    """The start-up parameters (file or ``-p``) cannot run the controller; says why."""


def declare_all(node) -> dict:
    """Declare every schema parameter on ``node``; returns the values (``StartupError``).

    ``preset`` is declared first; the gains and options then default to that
    preset's values (the preset rule at start-up), everything else to the
    schema's default; start-up overrides (``--params-file``, ``-p``) win.
    ``use_sim_time`` (declared by rclpy) is set true unless given.
    """
    errors: list[str] = []
    overrides = dict(getattr(node, "_parameter_overrides", {}) or {})

    def declare(spec: schema.ParamSpec, default):
        try:
            node.declare_parameter(spec.name, default, descriptor(spec))
        except InvalidParameterTypeException:
            given = overrides.get(spec.name)
            errors.append(type_error(spec, given.type_.value, given.value) if given is not None
                          else f"{spec.name}: wrong type")
        except InvalidParameterValueException as exc:
            errors.append(f"{spec.name}: {exc}")

    declare(schema.SPECS["preset"], schema.DEFAULT_PRESET)
    preset = node.get_parameter("preset").value if node.has_parameter("preset") else None
    try:
        preset_values = schema.preset_values(preset)
    except (ValueError, TypeError):
        errors.append(f"preset: unknown preset {preset!r} "
                      f"(known: {', '.join(schema.SPECS['preset'].choices)})")
        preset_values = schema.preset_values(schema.DEFAULT_PRESET)
    for spec in schema.PARAMETERS:
        if spec.rclpy or spec.name == "preset":
            continue
        default = preset_values[spec.name] if spec.name in schema.PRESET_KEYS else spec.default
        declare(spec, list(default) if spec.is_array else default)
    if "use_sim_time" not in overrides:
        node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    unknown = sorted(k for k in overrides if k not in schema.SPECS
                     and not k.startswith("qos_overrides."))
    if unknown:
        node.get_logger().warning(f"ignoring unknown parameter(s) {unknown} "
                                  f"(see doc/parameters.md)")
    if errors:
        raise StartupError("; ".join(errors))
    values = {s.name: normalize(s, node.get_parameter(s.name).value)
              for s in schema.PARAMETERS if not s.rclpy}
    checked = schema.check(values)
    if not checked.ok:
        raise StartupError(checked.reason)
    values["__signals__"] = checked.signals
    return values


class ParameterGate:
    """Accepted values, whole-request validation and the settings swap (see module doc).

    ``on_accept(settings, changes, rbf_changed)`` is called after rclpy has
    committed a request; ``state()`` returns ``(t, q, dq)`` of the latest
    state (``None``s before the first) for the rules that look at it;
    ``before_set()`` (optional) is called first thing for every request,
    before anything is validated or published (the node brings its ROS clock
    up to date there, so the request's ``ParameterEvent`` carries the time of
    the latest state).

    ``settings`` ``None``: not configured yet (the model is to come from
    ``robot_description_topic``, :mod:`ftc_controller.description`); every
    request is refused with ``waiting()`` until :meth:`configure`.
    """

    def __init__(self, node, values: dict, settings: Settings | None, *, on_accept, state,
                 before_set=None, waiting=None):
        self._node = node
        self.values = {k: v for k, v in values.items() if k in schema.SPECS}
        self.settings = settings
        #: values fixed at run time under every request (the robot description received on
        #: robot_description_topic; the parameter itself keeps its value)
        self.fixed: dict = {}
        self.waiting = waiting or (lambda: "not configured yet")
        self._on_accept = on_accept
        self._state = state
        self._before_set = before_set
        self._pending = None
        self.note = ""          # what an accepted request did besides setting (for its reason)
        node.add_pre_set_parameters_callback(self.pre_set)
        node.add_on_set_parameters_callback(self.on_set)
        node.add_post_set_parameters_callback(self.post_set)

    # rclpy callbacks ------------------------------------------------------------------------

    def pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        """The preset rule: a ``preset`` in the request brings its gains and options along.

        rclpy calls this first for every request (before the on-set callbacks,
        its own ``use_sim_time`` one included): ``before_set`` runs here.
        """
        if self._before_set is not None:
            self._before_set()
        names = {p.name for p in parameters}
        if "preset" not in names:
            return parameters
        preset = next(p.value for p in parameters if p.name == "preset")
        request = {p.name: p.value for p in parameters}
        expanded = schema.expand_request(self.values, request)
        extra = [Parameter(k, value=v) for k, v in expanded.items() if k not in names]
        return list(parameters) + extra if isinstance(preset, str) else parameters

    def evaluate(self, request: dict) -> tuple[str | None, dict | None, Settings | None]:
        """``(error, values, settings)`` of applying ``request`` (name -> value) to the values."""
        changes = {k: normalize(schema.SPECS[k], v) for k, v in request.items()
                   if k in schema.SPECS and not schema.SPECS[k].rclpy}
        if not changes:
            return None, None, None
        if self.settings is None:
            return self.waiting(), None, None
        values = {**self.values, **changes}
        changed = {k for k, v in changes.items() if self.values.get(k) != v}
        t, q, dq = self._state()
        # the running signals serve a request that changes nothing they are built from
        signals = None if changed & schema.SIGNAL_INPUTS else self.settings.law.signals
        checked = schema.check(values, t=0.0 if t is None else t, q=q, dq=dq,
                               changed=changed, names=list(changes), signals=signals)
        if not checked.ok:
            return checked.reason, None, None
        try:
            settings = build_settings({**values, **self.fixed}, signals=checked.signals,
                                      previous=self.settings)
        except (ValueError, TypeError) as exc:
            return str(exc), None, None
        return None, values, settings

    def on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate the whole request; keep the new bundle for :meth:`post_set`."""
        self._pending = None
        try:
            err, values, settings = self.evaluate({p.name: p.value for p in parameters})
        except Exception as exc:  # validation must never take the node down
            err, values, settings = f"cannot validate the request: {exc!r}", None, None
        if err:
            return SetParametersResult(successful=False, reason=err)
        if values is not None:
            self._pending = (values, settings)
        return SetParametersResult(successful=True)

    def post_set(self, parameters: list[Parameter]) -> None:
        """rclpy committed the request: swap the bundle in (one assignment in the node)."""
        if self._pending is None:
            return
        values, settings = self._pending
        self._pending = None
        before = self.values
        changes = {k: (before.get(k), v) for k, v in values.items() if before.get(k) != v}
        rbf_changed = settings.rbf_key != self.settings.rbf_key
        self.note = ("RBF layout changed: the weights W_hat are reset to zero at the next step"
                     if rbf_changed else "")
        self.values, self.settings = values, settings
        self._on_accept(settings, changes, rbf_changed)

    def configure(self, settings: Settings, fixed: dict) -> None:
        """The node is configured (from ``robot_description_topic``): requests are evaluated on
        ``settings`` from now on, with ``fixed`` under every one."""
        self.settings, self.fixed = settings, dict(fixed)

    # service-side pre-check -----------------------------------------------------------------

    def unchanged(self, msg) -> bool:
        """True if the ``rcl_interfaces/Parameter`` message sets its current value."""
        spec = schema.SPECS.get(msg.name)
        if spec is None or spec.rclpy or msg.value.type != ROS_TYPES[spec.type]:
            return False
        return normalize(spec, Parameter.from_parameter_msg(msg).value) == self.values.get(msg.name)

    def precheck(self, msgs) -> str | None:
        """Names, read-only and types of a request's ``rcl_interfaces/Parameter`` messages."""
        for p in msgs:
            spec = schema.SPECS.get(p.name)
            if spec is None:
                if not self._node.has_parameter(p.name):
                    return f"{p.name}: no such parameter on {self._node.get_fully_qualified_name()}"
                continue
            if spec.read_only and not self.unchanged(p):
                return (f"{p.name}: read-only (fixed at start-up: give it with --params-file "
                        f"or -p {p.name}:=VALUE)")
            if p.value.type != ROS_TYPES[spec.type]:
                value = Parameter.from_parameter_msg(p).value
                if p.value.type in (ParameterType.PARAMETER_DOUBLE_ARRAY,
                                    ParameterType.PARAMETER_INTEGER_ARRAY):
                    value = list(value)
                return type_error(spec, p.value.type, value)
            err = spec.check(normalize(spec, Parameter.from_parameter_msg(p).value))
            if err:
                return err
        return None
