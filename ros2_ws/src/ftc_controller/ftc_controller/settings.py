"""Parameter values -> the immutable bundle one control step reads.

The node builds a :class:`Settings` from a complete, validated set of
parameter values (:func:`ftc_controller.schema.check`) and swaps it in with
one reference assignment; each step reads that reference once, so a
request is never seen half-applied. No rclpy here (the benchmark and the
tests build settings without ROS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import schema
from .core.law import LawConfig, make_config
from arm_scenario.model import ArmModel
from .core.rbf import RBFLayout, layout_from_spec
from .core.recovery import RecoveryGains, braking_decel
from .supervisor import SupervisorConfig

__all__ = ["Settings", "build_settings", "rbf_key", "model_from_values", "settings_from_defaults"]

_RBF_KEYS = ("rbf.layout", "rbf.grid", "rbf.lo", "rbf.hi", "rbf.width")


@dataclass(frozen=True)
class Settings:
    """What a control step needs: the law's config and the node's own limits.

    ``values`` is the parameter snapshot the bundle was built from;
    ``rbf_key`` identifies the RBF layout (a change resets the weights).
    """

    law: LawConfig
    joints: tuple
    torque_limit: np.ndarray
    stale_timeout: float
    rbf_key: tuple
    values: dict
    supervisor: SupervisorConfig | None = None    # None: the law alone (supervisor.enabled false)
    recovery: RecoveryGains | None = None

    @property
    def n(self) -> int:
        return len(self.joints)


def rbf_key(values: dict) -> tuple:
    """The RBF layout's identity: grid, box and width."""
    return tuple(tuple(values[k]) if schema.SPECS[k].is_array else values[k] for k in _RBF_KEYS)


def model_from_values(values: dict):
    """The law's model: :class:`~arm_scenario.rigid_body.RigidBodyModel` of ``robot_description``
    (its joints matched to ``joints`` by name; pinocchio), or, without one, ``ArmModel`` of the
    ``model.*`` parameters (``I1 = I2 = 0`` mean ``m l^2 / 4``). ``ValueError`` names the field."""
    if values.get("robot_description"):
        from arm_scenario.rigid_body import RigidBodyModel

        g = float(values["model.g"])
        try:
            return RigidBodyModel(values["robot_description"], list(values["joints"]), g=g)
        except ValueError as exc:
            raise ValueError(f"robot_description: {exc}") from None
    kw = {k: float(values[f"model.{k}"]) for k in ("m1", "m2", "l1", "l2", "lc1", "lc2", "g")}
    for k in ("I1", "I2"):
        v = float(values[f"model.{k}"])
        kw[k] = None if v == 0.0 else v
    return ArmModel(**kw)


def build_settings(values: dict, *, signals=None, previous: Settings | None = None) -> Settings:
    """A :class:`Settings` from a complete set of valid values.

    ``signals``: the ``TimeSignals`` :func:`schema.check` built (built here
    if ``None``); ``previous``: the bundle in use, whose RBF layout and
    model are reused when unchanged. ``ValueError`` names the bad field.
    """
    if signals is None:
        signals = schema.build_signals(values)
    key = rbf_key(values)
    if previous is not None and previous.rbf_key == key:
        layout: RBFLayout = previous.law.rbf
    else:
        layout = layout_from_spec({k.split(".", 1)[1]: values[k] for k in _RBF_KEYS}, len(values["joints"]))
    model_keys = [s.name for s in schema.PARAMETERS if s.group == "model"] + ["robot_description", "joints"]
    if previous is not None and all(previous.values[k] == values[k] for k in model_keys):
        model = previous.law.model
    else:
        model = model_from_values(values)
    gains = {k: float(values[k]) for k in schema.PRESET_KEYS if schema.SPECS[k].group == "gains"}
    options = {k: schema.from_param_value(k, values[k])
               for k in schema.PRESET_KEYS if schema.SPECS[k].group == "options"}
    law = make_config(law=values["law"], preset=values["preset"], gains=gains, model=model,
                      rbf=layout, signals=signals, dt=1.0 / float(values["rate_hz"]),
                      options=options)
    limit = np.array([float(v) for v in values["torque_limit"]], dtype=float)
    limit.setflags(write=False)
    snapshot = {k: (list(v) if schema.SPECS[k].is_array else v) for k, v in values.items()}
    supervisor, recovery = _supervision(values, model, limit, previous)
    return Settings(law=law, joints=tuple(values["joints"]), torque_limit=limit,
                    stale_timeout=float(values["stale_timeout"]), rbf_key=key, values=snapshot,
                    supervisor=supervisor, recovery=recovery)


_SUP_KEYS = ("exit_margin", "enter_margin", "dwell", "gap_timeout", "max_recoveries", "recovery_window",
             "hold_time", "lookahead")


def _supervision(values: dict, model, limit, previous):
    """The supervisor's thresholds and the recovery gains of the ``supervisor.*``/``recovery.*`` values.

    The braking curve's ``alpha`` per joint is :func:`core.recovery.braking_decel` of the model,
    ``torque_limit`` and ``recovery.d_max`` (kept from ``previous`` when those are unchanged).
    """
    if not values["supervisor.enabled"]:
        return None, None
    cfg = SupervisorConfig(**{k: (int if k == "max_recoveries" else float)(values[f"supervisor.{k}"])
                              for k in _SUP_KEYS})
    keys = [k for k in values if k.startswith("model.")] + ["torque_limit", "recovery.d_max"]
    if (previous is not None and previous.recovery is not None
            and all(previous.values.get(k) == (list(values[k]) if k == "torque_limit" else values[k]) for k in keys)):
        alpha = previous.recovery.alpha
    else:
        # floored: a torque limit below gravity leaves no braking at all (the recovery law then
        # does what the limit allows; RecoveryGains needs a positive alpha)
        alpha = tuple(max(float(a), 0.1) for a in braking_decel(model, limit, float(values["recovery.d_max"])))
    gains = RecoveryGains(kp=float(values["recovery.kp"]), kv=float(values["recovery.kv"]), alpha=alpha,
                          margin=float(values["recovery.margin"]))
    return cfg, gains


def settings_from_defaults(**overrides) -> Settings:
    """Settings of the schema's defaults with ``overrides`` (name -> value); checked first."""
    values = schema.defaults()
    values.pop("use_sim_time", None)
    values.update(schema.expand_request(values, overrides))
    checked = schema.check(values)
    if not checked.ok:
        raise ValueError(checked.reason)
    return build_settings(values, signals=checked.signals)
