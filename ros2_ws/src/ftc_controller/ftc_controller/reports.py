"""What the controller node says: its log texts and its stats document (ROS-free).

The node (:mod:`ftc_controller.node`) only logs and publishes these; the
texts are built from :class:`ftc_controller.loop.ControlLoop`'s state
after a step (its ``gap``, ``restart``, ``violation``, ``outside`` and
``last_drop``), the stats from its counters and the accepted parameters.
"""

from __future__ import annotations

import json
import time

import numpy as np

from ftc_msgs_py import names

from .loop import NOT_ENGAGED, STEPPED, source_name
from .supervisor import MODES

__all__ = ["classify_drop", "gap_text", "foreign_text", "supervisor_reports", "state_reports", "params_changed_texts",
           "stats_document", "stats_json", "final_summary", "ready_text", "Throttle"]

_FINAL_KEYS = ("received", "stepped", "dropped_total", "not_engaged", "saturations", "floors",
               "violations", "stale_events", "engagements", "step_us", "supervisor")


class Throttle:
    """``say(key, text)``: log ``text`` at most once per ``period`` seconds per ``key`` (wall clock)."""

    def __init__(self, logger):
        self._log = logger
        self._last: dict = {}

    def say(self, key: str, text: str, *, warn: bool = False, period: float = 1.0) -> None:
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < period:
            return
        self._last[key] = now
        (self._log.warning if warn else self._log.info)(text)


def classify_drop(error) -> str:
    """The ``dropped`` counter key of a ``JointStateError`` (from its message)."""
    text = str(error)
    for prefix, reason in (("duplicated", "duplicated_joint"), ("missing", "missing_joint"),
                           ("unknown", "unknown_joint"), ("non-finite", "non_finite")):
        if text.startswith(prefix):
            return reason
    return "wrong_length"


def gap_text(loop) -> str:
    """The stale episode the loop just counted (:attr:`ControlLoop.gap`, consumed), every one.

    Found by the watch, the input has stopped; found at a state, it came
    after a gap (a starved peer or process) and engages afresh. Episodes
    are at least ``stale_timeout`` apart, so this is not throttled.
    """
    (gap, t), loop.gap = loop.gap, None
    head = (f"{names.TOPIC_JOINT_STATES} stale: nothing for {gap:.3f} s (stale_timeout "
            f"{loop.settings.stale_timeout:g} s)")
    if t is None:
        return (f"{head}; stopped publishing commands. The next state re-initialises the "
                "estimates (W_hat, xi, zeta, a_d) before engaging")
    return (f"{head} before the state at t = {t:.4f} s: the estimates (W_hat, xi, zeta, a_d) "
            "start again from it")


def supervisor_reports(loop) -> list[str]:
    """Every supervisor transition and funnel re-plan since the last call (consumed; not throttled:
    transitions are rare and each one is what the run record must explain)."""
    out = []
    if loop.transition is not None:
        out.append(f"supervisor: {loop.transition}")
        loop.transition = None
    if loop.replanned is not None:
        out.append(loop.replanned)
        loop.replanned = None
    return out


def foreign_text(loop) -> str:
    """The (throttled) warning of a state refused by the source lock: who sent it, how many so far."""
    lock = loop.lock
    return (f"dropping {names.TOPIC_JOINT_STATES} from another publisher (source "
            f"{source_name(lock.last_refused)}: {lock.dropped[lock.last_refused]} so far; following "
            f"{source_name(lock.followed)} until it is silent for stale_timeout "
            f"{loop.settings.stale_timeout:g} s)")


def state_reports(loop, status: str) -> list[tuple[str, str]]:
    """``(throttle key, warning)`` for what the state just stepped on showed (``restart`` consumed)."""
    out = []
    if loop.restart is not None:
        (before, now), loop.restart = loop.restart, None
        out.append(("restart", f"{names.TOPIC_JOINT_STATES} went back in time from t = "
                    f"{before:.4f} s to t = {now:.4f} s: the source restarted (e.g. the "
                    "simulator's ~/reset); the estimates (W_hat, xi, zeta, a_d) start again "
                    "from this state"))
    if status == STEPPED:
        if loop.violation is not None:
            if loop.supervisor is not None:
                mode = MODES[int(loop.supervisor.mode)]
                out.append(("violation", f"constraint violation at t = {loop.last_t:.4f} s: "
                            f"{loop.violation}; supervisor mode {mode} (counted)"))
            else:
                out.append(("violation", f"constraint violation while engaged at t = "
                            f"{loop.last_t:.4f} s: {loop.violation}; still publishing (the mapped "
                            "law pushes back; margins floored and counted)"))
    elif status == NOT_ENGAGED:
        out.append(("not_engaged", f"not engaged at t = {loop.last_t:.4f} s: {loop.outside}; "
                    "no command until the state is inside its position and velocity bounds "
                    "(Assumption 1)"))
    elif loop.last_drop in ("time_backwards", "repeated_stamp"):
        d = loop.counters["dropped"]
        out.append(("time", f"dropping a JointState whose stamp does not advance past "
                    f"t = {loop.last_t:.6f} s ({d['time_backwards']} backwards, "
                    f"{d['repeated_stamp']} repeated so far)"))
    elif loop.last_drop == "nonfinite_torque":
        out.append(("nonfinite", "the law gave a non-finite torque: command dropped, "
                    "re-initialising at the next state"))
    return out


def params_changed_texts(settings, changes: dict, rbf_changed: bool) -> tuple[str, str | None]:
    """The info line of an accepted parameter change, and the warning of an RBF reset (or None)."""
    text = ", ".join(f"{k}: {_short(a)} -> {_short(b)}" for k, (a, b) in sorted(changes.items()))
    warn = (f"RBF layout changed ({settings.law.rbf.size} neurons): the weights W_hat are reset "
            "to zero at the next step") if rbf_changed else None
    return f"parameters changed ({text}); effective at the next step", warn


def ready_text(values: dict, settings, use_sim_time, model_from: str) -> str:
    """The log line of a configured controller (``ready: ...``): law, joints, RBF, limits, clock."""
    return (f"ready: law {values['law']}, preset {values['preset']}, joints {list(settings.joints)}, "
            f"{settings.law.rbf.size} RBF neurons, model from {model_from}, dt {settings.law.dt:g} s, "
            f"torque_limit {settings.torque_limit.tolist()} N m, use_sim_time {use_sim_time} (sim time "
            f"from {values['sim_time_source']}); waiting for {names.TOPIC_JOINT_STATES}")


def stats_document(loop, values: dict, param_changes: int, last_change, *, final: bool,
                   description=None) -> dict:
    """The JSON document of ``/ftc_controller/stats``: the loop's counters and the law in use.

    ``loop`` ``None``: not configured yet (``configured: false``, no counters); ``description``:
    the :class:`~ftc_controller.description.DescriptionSource` when the model comes from a topic.
    """
    out = {"node": names.NODE_CONTROLLER, "wall_time": round(time.time(), 3), "configured": loop is not None}
    if loop is not None:
        out.update(loop.stats())
        if loop.supervisor is not None:
            out["supervisor"] = loop.supervisor.summary()
    if description is not None:
        out["robot_description"] = description.stats()
    out.update({"law": values["law"], "preset": values["preset"], "param_changes": param_changes,
                "last_param_change": last_change, "final": final})
    return out


def stats_json(doc: dict) -> str:
    return json.dumps(doc, allow_nan=False, default=_json_default)


def final_summary(doc: dict) -> str:
    """The log line of the final stats."""
    return "final stats: " + json.dumps({k: doc[k] for k in _FINAL_KEYS if k in doc}, default=_json_default)


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
