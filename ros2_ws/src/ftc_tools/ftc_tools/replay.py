"""Re-run the controller's law against a recorded run: what other parameters would have commanded.

``python scripts/analyze_bag.py BAG --replay-controller [--params FILE] [--set k2=7.0 ...]``
(or ``python -m ftc_tools.replay BAG ...``) feeds the recorded joint states
through the core law (``ftc_controller.core.law.init_state`` / ``step``) and
sets what it commands beside what the controller commanded:

Parameters
    The recorded ones come from ``/parameter_events``: rclpy publishes a
    ``ParameterEvent`` with ``new_parameters`` when the controller declares
    its parameters, so a recorder subscribed before the controller started
    holds the full initial set, and every retune after (``changed_parameters``,
    applied with the schema's preset rule, ``schema.expand_request``). A bag
    without the declarations falls back to the defaults file
    ``ftc_controller/config/ftc_controller.yaml`` (said loudly: the replay is
    then only right if the run used the defaults). ``--params FILE`` (a
    ``ftc_controller: ros__parameters:`` file) and ``--set NAME=VALUE`` pin
    parameters for the whole replay (a retune of a pinned name is ignored).
    Values become a ``LawConfig`` only through the controller's own
    ``ftc_controller.settings.build_settings`` after ``schema.check``.

Steps
    One step per diagnostics row the controller stepped (flag ``engaged``),
    on the JointState with that row's stamp ``t`` (the diagnostics' own
    ``q``, ``dq`` if the bag lacks it). The law's state starts with
    ``init_state`` at the first such row and again wherever the recording
    shows a fresh start (the row before was not engaged, or the row carries
    the initial state's signature ``W_hat = 0``, ``zeta = 0`` after a stale
    input or a refused torque); a change of the RBF layout zeroes ``W_hat``,
    as the node does; the torque is saturated at ``torque_limit``. A retune
    is applied from the step after its event's stamp (the controller's
    clock); with the recorded parameters the exact step is taken where the
    recorded torque says (within 2 steps of the stamp), and the replay with
    other parameters switches at those same steps.

It is an *open-loop* replay: the arm's response to the other torques is not
simulated, so the tracking metrics (IAE, ISE, violations) are those of the
recorded motion in both columns; the torques, control effort (CE) and the
law's internal signals (v1, v2, D_hat, W_hat^T phi, ...) are what differ.
Replaying with the recorded parameters reproduces the recorded commands to
float round-off (a test checks it); the report says how close it came.

Output: a text report, ``replay.json`` and figures (``replay_torque.png``:
recorded vs replayed torque per joint and their difference;
``replay_signals.png``: the law's signals that differ most) in
``--replay-out`` (default: ``replay/`` beside a bag directory named
``bag``, else ``<bag>_replay/``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ftc_msgs_py import names
from ftc_msgs_py.layouts import FLAGS

from . import bag_reader
from .run_record import RunRecord, rated_torques_of, read_run

__all__ = ["ReplayError", "Retune", "ParameterHistory", "ReplayInput", "ReplayPass", "ReplayResult",
           "recorded_parameters", "defaults_values", "load_overrides", "replay_input",
           "replay_pass", "replay", "compare", "write_figures", "report_text", "default_out_dir",
           "add_arguments", "run", "main"]

_ENGAGED = FLAGS["engaged"]
_SATURATED = FLAGS["saturated"]
_FLOORED = FLAGS["margin_floored"]
#: Steps before/after a retune's stamp where the recorded torque decides the switch.
_ALIGN_BEFORE, _ALIGN_AFTER = 2, 2
#: Fields of the diagnostics that describe the measurement, not the law (never "differ").
_MEASURED = ("q", "dq")


class ReplayError(RuntimeError):
    """A bag or a parameter set that cannot be replayed; the message says which and why."""


# --- parameters ------------------------------------------------------------------------------

@dataclass
class Retune:
    """One ``ParameterEvent`` of the controller after its declarations."""

    stamp: float          # the controller's clock at the event [s] (sim time)
    log_time: int         # when the recorder received it [ns]
    changes: dict         # name -> value


@dataclass
class ParameterHistory:
    """The controller's parameters over a run.

    ``initial``: a complete set of schema values; ``source``:
    ``"parameter_events"``, ``"defaults_file"`` or ``"schema_defaults"``;
    ``filled``: names the declarations lacked (taken from the defaults);
    ``retunes``: in receive order; ``notes``: what the reader had to assume.
    """

    initial: dict
    source: str
    filled: list = field(default_factory=list)
    retunes: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    declared: int = 0


def _schema():
    from ftc_controller import schema

    return schema


def _controller_node() -> str:
    return "/" + names.NODE_CONTROLLER


def _coerce(name: str, value):
    """A value as the schema types it: ints where a double is meant become floats."""
    spec = _schema().SPECS.get(name)
    if spec is None:
        return value
    if spec.type == "double" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.type == "double array" and isinstance(value, (list, tuple)):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    if spec.is_array and isinstance(value, tuple):
        return list(value)
    return value


def _settable(name: str) -> bool:
    spec = _schema().SPECS.get(name)
    return spec is not None and not spec.rclpy


def defaults_values() -> tuple[dict, str, list]:
    """``(values, source, notes)``: the defaults file's values on the schema's defaults."""
    schema = _schema()
    from .param_client import parameters_from_file, python_value

    values = {k: v for k, v in schema.defaults().items() if _settable(k)}
    path = schema.config_path()
    notes = []
    if not path.is_file():
        notes.append(f"no defaults file at {path}: the schema's defaults are used")
        return values, "schema_defaults", notes
    try:
        params = parameters_from_file(path, names.NODE_CONTROLLER, use_wildcard=True)
    except ValueError as exc:
        notes.append(f"cannot read the defaults file ({exc}): the schema's defaults are used")
        return values, "schema_defaults", notes
    given = {p.name: _coerce(p.name, python_value(p.value)) for p in params if _settable(p.name)}
    values.update(schema.expand_request(values, given))
    return values, "defaults_file", notes


def _events(changes: list[dict]) -> list[tuple[int, float, list]]:
    """The controller's events as ``(log_time, stamp, [change, ...])`` in receive order."""
    node = _controller_node()
    grouped: dict = {}
    order = []
    for c in changes:
        if c["node"] != node:
            continue
        key = (c["log_time"], c["stamp"])
        if key not in grouped:
            grouped[key] = []
            order.append(key)
        grouped[key].append(c)
    return [(k[0], k[1], grouped[k]) for k in order]


def recorded_parameters(run: RunRecord) -> ParameterHistory:
    """The controller's parameters as the run's record holds them (see the module doc)."""
    defaults, dsource, dnotes = defaults_values()
    events = _events(run.parameter_events)
    declared: dict = {}
    retunes: list[Retune] = []
    notes: list[str] = []
    ignored = set()
    for log_time, stamp, changes in events:
        new = {c["name"]: c["value"] for c in changes if c["kind"] == "new"}
        changed = {c["name"]: c["value"] for c in changes if c["kind"] == "changed"}
        for c in changes:
            if c["kind"] == "deleted" or not _settable(c["name"]):
                if c["name"] not in _schema().SPECS:
                    ignored.add(c["name"])
        new = {k: _coerce(k, v) for k, v in new.items() if _settable(k) and v is not None}
        changed = {k: _coerce(k, v) for k, v in changed.items() if _settable(k) and v is not None}
        if new and not retunes:
            declared.update(new)
        elif new:
            changed.update(new)
        if changed:
            retunes.append(Retune(stamp=float(stamp), log_time=int(log_time), changes=changed))
    if ignored:
        notes.append(f"ignored parameters the schema does not know: {sorted(ignored)}")
    if not declared:
        why = ("the bag has no /parameter_events topic" if names.TOPIC_PARAMETER_EVENTS
               not in run.topics else f"/parameter_events holds no declarations of {_controller_node()}")
        notes.append(f"{why} (was the recorder started after the controller?): replaying with "
                     f"the defaults ({dsource.replace('_', ' ')}); the comparison is only right "
                     "if the run used them")
        notes += dnotes
        initial = dict(defaults)
        hint = _stats_law_preset(run)
        if hint and any(initial.get(k) != v for k, v in hint.items()):
            initial.update(_schema().expand_request(initial, hint))
            notes.append(f"the controller's stats name {hint}: taken over the defaults (with the "
                         "preset's gains)")
        return ParameterHistory(initial=initial, source=dsource, retunes=retunes, notes=notes)
    filled = sorted(k for k in defaults if k not in declared)
    initial = {**defaults, **declared}
    if filled:
        notes.append(f"the declarations lack {filled}: taken from the defaults ({dsource})")
    return ParameterHistory(initial=initial, source="parameter_events", filled=filled,
                            retunes=retunes, notes=notes, declared=len(declared))


def _stats_law_preset(run: RunRecord) -> dict:
    """``law`` and ``preset`` of the controller's first stats record (``{}`` if none)."""
    records = run.controller_stats
    if not records:
        return {}
    first = records[0]
    return {k: first[k] for k in ("law", "preset") if isinstance(first.get(k), str)}


def load_overrides(params_file=None, sets=()) -> dict:
    """Pinned values of ``--params FILE`` then ``--set NAME=VALUE`` (ReplayError on a bad one).

    Values of ``--set`` are typed as ``ros2 param set`` types them (YAML), then
    an integer given for a double becomes a float.
    """
    from .param_client import parameter_value_from_string, parameters_from_file, python_value

    schema = _schema()
    out: dict = {}
    if params_file:
        try:
            params = parameters_from_file(params_file, names.NODE_CONTROLLER, use_wildcard=True)
        except ValueError as exc:
            raise ReplayError(str(exc)) from None
        out.update({p.name: _coerce(p.name, python_value(p.value)) for p in params})
    for item in sets or ():
        name, sep, text = str(item).partition("=")
        name = name.strip()
        if not sep or not name:
            raise ReplayError(f"--set {item!r}: expected NAME=VALUE (e.g. k2=7.0)")
        out[name] = _coerce(name, python_value(parameter_value_from_string(text.strip())))
    unknown = sorted(k for k in out if not _settable(k))
    if unknown:
        raise ReplayError(f"unknown controller parameter(s) {unknown} (see "
                          f"{schema.doc_path().name} for the names)")
    return out


# --- the recorded run ------------------------------------------------------------------------

@dataclass
class ReplayInput:
    """What the replay reads of a bag: the stepped states and the recorded answers.

    ``t``, ``q``, ``dq``: the states the controller stepped (``(S,)``, ``(S, n)``);
    ``effort``: their reported applied torque (``(S, n)``, NaN where the bag has
    no JointState for a step; the law's option ``applied_torque`` reads it);
    ``fresh``: True where the recorded controller (re)started its state;
    ``recorded``: the recorded trace on those steps (diagnostics fields);
    ``from_diag``: steps whose state came from the diagnostics (no JointState);
    ``tau_rated``: CE's rated torque per joint (``run_record.rated_torques_of``).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    fresh: np.ndarray
    recorded: dict
    joints: tuple
    history: ParameterHistory
    from_diag: int = 0
    notes: list = field(default_factory=list)
    source: str = "diagnostics"
    effort: np.ndarray | None = None
    tau_rated: tuple | None = None


def _reorder(names_in_bag, joints):
    try:
        return [list(names_in_bag).index(j) for j in joints]
    except ValueError:
        raise ReplayError(f"/joint_states names {list(names_in_bag)} do not include the "
                          f"controller's joints {list(joints)}") from None


def replay_input(run: RunRecord, history: ParameterHistory | None = None) -> ReplayInput:
    """The steps to replay and the recorded answers (see the module doc)."""
    if history is None:
        history = recorded_parameters(run)
    joints = tuple(history.initial["joints"])
    n = len(joints)
    js = run.joint_states
    notes: list[str] = []
    stamps = np.zeros(0)
    pos = vel = eff = np.zeros((0, n))
    if js is not None and js.count:
        idx = _reorder(js.names, joints)
        stamps = js.stamp
        pos, vel = js.position[:, idx], js.velocity[:, idx]
        eff = js.effort
        eff = eff[:, idx] if eff.ndim == 2 and eff.shape[1] >= n else np.full(pos.shape, np.nan)
    trace = run.trace
    if trace and "t" in trace and "flags" in trace:
        inp = _from_diagnostics(trace, stamps, pos, vel, eff, joints, history, notes)
    else:
        inp = _from_commands(run, stamps, pos, vel, eff, joints, history, notes)
    return dataclasses.replace(inp, tau_rated=rated_torques_of(run.sim_stats, n)[0])


def _from_diagnostics(trace, stamps, pos, vel, eff, joints, history, notes) -> ReplayInput:
    flags = np.nan_to_num(trace["flags"]).astype(np.int64)
    engaged = (flags & _ENGAGED) != 0
    rows = np.nonzero(engaged)[0]
    if rows.size == 0:
        raise ReplayError("the controller never engaged in this run (no diagnostics row with the "
                          "'engaged' flag): nothing to replay")
    prev_engaged = np.concatenate([[False], engaged[:-1]])
    signature = np.ones(flags.size, dtype=bool)
    for name in ("zeta1", "zeta2"):
        if name in trace:
            signature &= np.all(trace[name] == 0.0, axis=-1)
    if "w_norm" in trace:
        signature &= trace["w_norm"] == 0.0
    fresh = (~prev_engaged | signature)[rows]
    fresh[0] = True
    t = trace["t"][rows]
    q = trace["q"][rows].astype(float).copy()
    dq = trace["dq"][rows].astype(float).copy()
    effort = np.full(q.shape, np.nan)
    from_diag = t.size
    if stamps.size:
        order = np.argsort(stamps, kind="stable")
        s_sorted = stamps[order]
        k = np.clip(np.searchsorted(s_sorted, t), 0, s_sorted.size - 1)
        hit = s_sorted[k] == t
        src = order[k[hit]]
        q[hit], dq[hit] = pos[src], vel[src]
        effort[hit] = eff[src]
        from_diag = int((~hit).sum())
    if from_diag:
        notes.append(f"{from_diag} of {t.size} stepped states have no JointState in the bag: "
                     "their q, dq come from the diagnostics")
    recorded = {name: np.asarray(v)[rows] for name, v in trace.items()}
    recorded["floored"] = (flags[rows] & _FLOORED) != 0
    return ReplayInput(t=t, q=q, dq=dq, fresh=fresh, recorded=recorded, joints=joints,
                       history=history, from_diag=from_diag, notes=notes, effort=effort)


def _from_commands(run: RunRecord, stamps, pos, vel, eff, joints, history, notes) -> ReplayInput:
    cmds = run.commands
    if stamps.size == 0 or cmds is None or not cmds.count:
        raise ReplayError("the bag has neither the controller's diagnostics nor joint states and "
                          "commands to replay against")
    tau = cmds.data
    m = min(stamps.size, tau.shape[0])
    notes.append(f"no diagnostics in the bag: the controller's engagement is unknown; stepping "
                 f"every JointState from the first and matching commands by order ({m} pairs)")
    t = stamps[:m]
    fresh = np.zeros(m, dtype=bool)
    fresh[0] = True
    recorded = {"t": t, "q": pos[:m], "dq": vel[:m], "tau": tau[:m, :len(joints)],
                "tau_cmd": tau[:m, :len(joints)]}
    return ReplayInput(t=t, q=pos[:m].copy(), dq=vel[:m].copy(), fresh=fresh, recorded=recorded,
                       joints=joints, history=history, notes=notes, source="commands",
                       effort=eff[:m].copy())


# --- one pass --------------------------------------------------------------------------------

@dataclass
class ReplayPass:
    """A replay with one parameter set: the trace and the steps where each retune took effect."""

    trace: dict
    switches: list
    overrides: dict
    ignored_retunes: list = field(default_factory=list)
    nonfinite: int = 0


def _build(values: dict, t: float, previous=None, *, what: str):
    from ftc_controller.settings import build_settings

    schema = _schema()
    checked = schema.check(values, t=float(t))
    if not checked.ok:
        raise ReplayError(f"{what} are refused by the controller's schema: {checked.reason}")
    return build_settings(values, signals=checked.signals, previous=previous)


def _record(buf: dict, k: int, d: dict, tau, flags: int, fields) -> None:
    for name in fields:
        buf[name][k] = d[name]
    buf["tau"][k] = tau
    buf["w_norm"][k] = d["w_norm"]
    buf["flags"][k] = flags
    buf["floored"][k] = bool(np.any(d["floored"]))


def replay_pass(inp: ReplayInput, overrides: dict | None = None, switches: list | None = None
                ) -> ReplayPass:
    """Step the law over ``inp`` with the recorded parameters, ``overrides`` pinned.

    ``switches``: the step index at which each retune takes effect (default:
    found from the recorded torque, see the module doc).
    """
    from ftc_controller.core.law import DIAG_JOINT_FIELDS, init_state, step

    schema = _schema()
    overrides = dict(overrides or {})
    hist = inp.history
    S, n = inp.t.size, len(inp.joints)
    recorded_values = dict(hist.initial)
    pinned = schema.expand_request(recorded_values, overrides) if overrides else {}
    what = "the given parameters" if overrides else "the recorded parameters"
    values = {**recorded_values, **pinned}
    settings = _build(values, inp.t[0], what=what)
    if len(settings.joints) != n or tuple(settings.joints) != inp.joints:
        raise ReplayError(f"joints: the replay parameters name {list(settings.joints)}, the "
                          f"recording {list(inp.joints)}")
    fields = tuple(f for f in DIAG_JOINT_FIELDS)
    buf = {name: np.full((S, n), np.nan) for name in fields}
    buf.update(tau=np.full((S, n), np.nan), w_norm=np.full(S, np.nan), flags=np.zeros(S),
               floored=np.zeros(S, dtype=bool), t=inp.t.copy())
    rec_cmd = inp.recorded.get("tau_cmd")
    if rec_cmd is None or not np.all(np.isfinite(rec_cmd)):
        rec_cmd = inp.recorded.get("tau")
    targets = [int(np.searchsorted(inp.t, r.stamp, side="right")) for r in hist.retunes]
    align = switches is None and not overrides and rec_cmd is not None
    found: list = [] if switches is None else list(switches)
    pending = 0
    ignored = []
    state = None
    state_key = None
    nonfinite = 0
    for k in range(S):
        t, q, dq = float(inp.t[k]), inp.q[k], inp.dq[k]
        applied = None
        if inp.effort is not None and np.all(np.isfinite(inp.effort[k])):
            applied = inp.effort[k].tolist()    # what the node passes (option applied_torque)
        while pending < len(hist.retunes):
            at = found[pending] if switches is not None else None
            if at is None:
                target = targets[pending]
                if k < target - _ALIGN_BEFORE:
                    break
                if (align and k < target + _ALIGN_AFTER and state is not None
                        and not inp.fresh[k] and np.all(np.isfinite(rec_cmd[k]))):
                    cand_values = _retuned(recorded_values, hist.retunes[pending].changes, pinned)
                    cand = _build(cand_values, t, settings, what="the recorded parameters")
                    if not _better(cand, settings, t, q, dq, state, state_key, rec_cmd[k], applied,
                                   strict=k < target):
                        break
                elif k < target:
                    break
                found.append(k)
                at = k
            if at != k:
                break
            r = hist.retunes[pending]
            if pinned:
                ignored += [name for name in r.changes if name in pinned]
            recorded_values = _retuned(recorded_values, r.changes, {})
            settings = _build({**recorded_values, **pinned}, t, settings,
                              what=what + f" after the retune at t = {r.stamp:.6g} s")
            pending += 1
        law = settings.law
        sample = law.signals.sample_row(t)      # as the node's loop: the law's float path
        if inp.fresh[k] or state is None:
            state = init_state(t, q, dq, law, sample)
            state_key = settings.rbf_key
        elif settings.rbf_key != state_key:
            state = dataclasses.replace(state, W_hat=np.zeros((law.rbf.size, n)))
            state_key = settings.rbf_key
        tau_cmd, nxt, d = step(t, q.tolist(), dq.tolist(), state, law, sample, applied=applied)
        tau = np.clip(tau_cmd, -settings.torque_limit, settings.torque_limit)
        if not np.all(np.isfinite(tau)):
            nonfinite += 1
            state = None
            continue
        state = nxt
        flags = _ENGAGED
        if np.any(tau != tau_cmd):
            flags |= _SATURATED
        if np.any(d["floored"]):
            flags |= _FLOORED
        _record(buf, k, d, tau, flags, fields)
    while len(found) < len(hist.retunes):
        found.append(S)  # retunes after the last step
    return ReplayPass(trace=buf, switches=found, overrides=overrides,
                      ignored_retunes=sorted(set(ignored)), nonfinite=nonfinite)


def _retuned(values: dict, changes: dict, pinned: dict) -> dict:
    out = dict(values)
    out.update(_schema().expand_request(values, changes))
    out.update(pinned)
    return out


def _better(cand, current, t, q, dq, state, state_key, target, applied, *, strict: bool) -> bool:
    """True when the retuned settings explain the recorded torque at least as well."""
    from ftc_controller.core.law import step

    errs = []
    for s in (cand, current):
        st = state
        if s.rbf_key != state_key:
            st = dataclasses.replace(state, W_hat=np.zeros_like(state.W_hat))
        # the same inputs as the replay's own step (float path, the reported effort)
        tau, _, _ = step(t, q.tolist(), dq.tolist(), st, s.law, s.law.signals.sample_row(t), applied=applied)
        errs.append(float(np.max(np.abs(np.asarray(tau) - target))))
    return errs[0] < errs[1] if strict else errs[0] <= errs[1]


# --- comparison ------------------------------------------------------------------------------

@dataclass
class ReplayResult:
    """Recorded vs replayed: the traces, metrics and differences (``as_dict`` is replay.json)."""

    bag: str
    inp: ReplayInput
    reproduction: ReplayPass
    replayed: ReplayPass
    comparison: dict
    check: dict
    figures: list = field(default_factory=list)

    def as_dict(self) -> dict:
        h = self.inp.history
        return {
            "bag": self.bag,
            "steps": int(self.inp.t.size),
            "t": [float(self.inp.t[0]), float(self.inp.t[-1])],
            "source": self.inp.source,
            "parameters": {
                "source": h.source, "declared": h.declared, "filled_from_defaults": h.filled,
                "retunes": [{"stamp": r.stamp, "changes": r.changes,
                             "step": int(s) if s < self.inp.t.size else None}
                            for r, s in zip(h.retunes, self.reproduction.switches)],
                "overrides": self.replayed.overrides,
                "ignored_retunes": self.replayed.ignored_retunes,
            },
            "reproduction": self.check,
            **self.comparison,
            "notes": self.notes(),
            "figures": [str(p) for p in self.figures],
        }

    def notes(self) -> list:
        out = list(self.inp.history.notes) + list(self.inp.notes)
        if self.replayed.ignored_retunes:
            out.append(f"recorded retunes of pinned parameters ignored: "
                       f"{self.replayed.ignored_retunes}")
        if self.replayed.nonfinite:
            out.append(f"{self.replayed.nonfinite} replayed steps gave a non-finite torque "
                       "(left out; the state restarts at the next step)")
        return out


def _diff_stats(a: np.ndarray, b: np.ndarray) -> dict:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    ok = np.isfinite(d)
    if d.ndim == 1:
        d, ok = d[:, None], ok[:, None]
    mx = [float(np.max(np.abs(d[ok[:, j], j]))) if ok[:, j].any() else None
          for j in range(d.shape[1])]
    rms = [float(np.sqrt(np.mean(d[ok[:, j], j] ** 2))) if ok[:, j].any() else None
           for j in range(d.shape[1])]
    return {"max_abs": mx, "rms": rms}


def _metrics(trace: dict, tau_rated) -> dict | None:
    from arm_scenario.metrics import summarize

    needed = ("q", "dq", "yd", "e1", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")
    if any(k not in trace for k in needed):
        return None
    try:
        if tau_rated is None:
            tau_rated = rated_torques_of({}, np.shape(trace["q"])[-1])[0]
        return summarize(trace, tau_rated=tau_rated)      # steps from diff(t), as analyze_bag.py
    except (ValueError, KeyError):
        return None


def compare(inp: ReplayInput, rep: ReplayPass) -> dict:
    """Differences (max/RMS per joint) of torques and signals, and both sets of metrics."""
    rec = inp.recorded
    out = {"difference": {}, "signals": {}, "metrics": {}}
    for name in ("tau", "tau_cmd"):
        if name in rec:
            out["difference"][name] = _diff_stats(rep.trace[name], rec[name])
    for name, value in rep.trace.items():
        if name in ("t", "tau", "tau_cmd", "flags", "floored", *_MEASURED) or name not in rec:
            continue
        out["signals"][name] = _diff_stats(value, rec[name])
    base = {k: v for k, v in rec.items() if k != "flags"}
    out["metrics"]["recorded"] = _metrics(base, inp.tau_rated)
    out["metrics"]["replayed"] = _metrics({**base, **{k: v for k, v in rep.trace.items()
                                                      if k != "flags"}}, inp.tau_rated)
    return out


def _largest(signals: dict, rec: dict, count: int = 4) -> list:
    """Names of the per-joint signals whose difference is largest relative to their size."""
    scored = []
    for name, st in signals.items():
        mx = [v for v in st["max_abs"] if v is not None]
        if not mx or max(mx) == 0.0 or np.ndim(rec[name]) != 2:
            continue
        scale = float(np.nanmax(np.abs(rec[name]))) or 1.0
        scored.append((max(mx) / scale, name))
    return [name for _, name in sorted(scored, reverse=True)[:count]]


def default_out_dir(bag) -> Path:
    """``runs/<stamp>/replay`` for ``runs/<stamp>/bag``, else ``<bag>_replay`` beside it."""
    p = Path(bag)
    if p.is_file():
        p = p.parent
    p = p.resolve()
    return p.parent / ("replay" if p.name == "bag" else f"{p.name}_replay")


def write_figures(result: ReplayResult, out_dir: Path) -> list[Path]:
    """``replay_torque.png`` and ``replay_signals.png`` in ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    inp, rep = result.inp, result.replayed.trace
    t = inp.t
    rec = inp.recorded
    n = len(inp.joints)
    label = _label(result)
    paths = []
    fig, axes = plt.subplots(n + 1, 1, figsize=(9, 2.4 * (n + 1)), sharex=True)
    retunes = [t[s] for s in result.reproduction.switches if s < t.size]
    for j in range(n):
        ax = axes[j]
        ax.plot(t, rec["tau"][:, j], lw=1.2, color="C0", label="recorded")
        ax.plot(t, rep["tau"][:, j], lw=1.0, ls="--", color="C1", label=f"replayed ({label})")
        ax.set_ylabel(f"tau {inp.joints[j]} [N m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    for j in range(n):
        axes[n].plot(t, rep["tau"][:, j] - rec["tau"][:, j], lw=1.0, label=inp.joints[j])
    axes[n].set_ylabel("replayed - recorded [N m]")
    axes[n].set_xlabel("t [s]")
    axes[n].grid(alpha=0.3)
    axes[n].legend(loc="upper right", fontsize=8)
    _mark(axes, retunes)
    fig.suptitle(f"Controller replay: torques ({_run_name(result.bag)})")
    fig.tight_layout()
    p = out_dir / "replay_torque.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)

    names_ = _largest(result.comparison["signals"], rec)
    fig, axes = plt.subplots(max(1, len(names_)), 1, figsize=(9, 2.2 * max(1, len(names_))),
                             sharex=True, squeeze=False)
    if not names_:
        axes[0, 0].text(0.5, 0.5, "no signal of the law differs from the recording",
                        ha="center", va="center", transform=axes[0, 0].transAxes)
        axes[0, 0].set_axis_off()
    for ax, name in zip(axes[:, 0], names_):
        for j in range(n):
            ax.plot(t, rec[name][:, j], lw=1.2, color=f"C{j}", label=f"recorded {inp.joints[j]}")
            ax.plot(t, rep[name][:, j], lw=1.0, ls="--", color=f"C{j}",
                    label=f"replayed {inp.joints[j]}")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    if names_:
        _mark(axes[:, 0], retunes)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Controller replay: the law's signals that differ most")
    fig.tight_layout()
    p = out_dir / "replay_signals.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths


def _run_name(bag) -> str:
    """``runs/<stamp>/bag`` -> ``<stamp>``; any other bag: its name."""
    p = Path(bag).resolve()
    if p.is_file():
        p = p.parent
    return p.parent.name if p.name == "bag" else p.name


def _mark(axes, times) -> None:
    """Dotted vertical lines where a recorded retune took effect."""
    for ax in axes:
        for x in times:
            ax.axvline(x, color="0.5", ls=":", lw=0.9)


def _label(result: ReplayResult) -> str:
    o = result.replayed.overrides
    if not o:
        return "recorded parameters"
    text = ", ".join(f"{k}={v}" for k, v in list(o.items())[:4])
    return text + (", ..." if len(o) > 4 else "")


def replay(run, *, params_file=None, sets=(), overrides: dict | None = None) -> ReplayResult:
    """The whole replay of a run (no figures; see :func:`write_figures`).

    ``run``: its :class:`~ftc_tools.run_record.RunRecord`, or the path of its
    bag, read once (``read_run``, no metadata written).
    """
    if isinstance(run, RunRecord):
        bag_path = run.bag
    else:
        bag_path = run
        try:
            run = read_run(bag_path, rebuild_metadata=False)
        except bag_reader.BagReadError as exc:
            raise ReplayError(str(exc)) from None
    pinned = dict(overrides or {})
    pinned.update(load_overrides(params_file, sets))
    inp = replay_input(run)
    reproduction = replay_pass(inp)
    check = _diff_stats(reproduction.trace["tau"], inp.recorded["tau"])
    if pinned:
        replayed = replay_pass(inp, pinned, switches=reproduction.switches)
    else:
        replayed = reproduction
    return ReplayResult(bag=str(bag_path), inp=inp, reproduction=reproduction, replayed=replayed,
                        comparison=compare(inp, replayed), check=check)


# --- report and command line -----------------------------------------------------------------

def _fmt(values, unit="") -> str:
    text = " / ".join("-" if v is None else f"{v:.6g}" for v in values)
    return text + (f" {unit}" if unit else "")


def report_text(result: ReplayResult) -> str:
    inp, h = result.inp, result.inp.history
    lines = [f"controller replay of {result.bag}: {inp.t.size} steps, t = {inp.t[0]:.4f} .. "
             f"{inp.t[-1]:.4f} s (open loop: the recorded states, other torques)"]
    src = {"parameter_events": f"recorded (/parameter_events: {h.declared} declared",
           "defaults_file": "DEFAULTS FILE (no declarations in the bag",
           "schema_defaults": "SCHEMA DEFAULTS (no declarations in the bag"}[h.source]
    lines.append(f"parameters: {src}, {len(h.retunes)} retune(s))"
                 + (f" + pinned {_label(result)}" if result.replayed.overrides else ""))
    for r, s in zip(h.retunes, result.reproduction.switches):
        at = f"step {s} (t = {inp.t[s]:.4f} s)" if s < inp.t.size else "after the last step"
        lines.append(f"  retune at t = {r.stamp:.4f} s -> {at}: {r.changes}")
    c = result.check
    exact = all(v == 0.0 for v in c["max_abs"] if v is not None)
    lines.append(f"reproduction with the recorded parameters: max |dtau| = "
                 f"{_fmt(c['max_abs'], 'N m')} ({'exact' if exact else 'per joint'})")
    d = result.comparison["difference"].get("tau")
    if d and result.replayed.overrides:
        lines.append(f"replayed - recorded torque: max |d| = {_fmt(d['max_abs'], 'N m')}, "
                     f"RMS = {_fmt(d['rms'], 'N m')}")
    m = result.comparison["metrics"]
    if m.get("recorded") and m.get("replayed"):
        lines.append(f"{'metric':<22}{'recorded':>18}{'replayed':>18}")
        for key in ("IAE", "ISE", "CE"):
            lines.append(f"{key:<22}{m['recorded'][key]:>18.6g}{m['replayed'][key]:>18.6g}")
        for j, name in enumerate(inp.joints):
            lines.append(f"{'max |tau| ' + name:<22}{m['recorded']['max_abs_tau'][j]:>18.6g}"
                         f"{m['replayed']['max_abs_tau'][j]:>18.6g}")
        for key in ("position", "velocity", "tracking"):
            lines.append(f"{'violations ' + key:<22}{m['recorded']['violations'][key]:>18d}"
                         f"{m['replayed']['violations'][key]:>18d}")
    top = _largest(result.comparison["signals"], inp.recorded)
    if top and result.replayed.overrides:
        lines.append("signals that differ most: " + ", ".join(
            f"{k} (max |d| {_fmt(result.comparison['signals'][k]['max_abs'])})" for k in top))
    for p in result.figures:
        lines.append(f"figure: {p}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The replay's options (``analyze_bag.py`` adds them beside its own)."""
    g = parser.add_argument_group("controller replay")
    g.add_argument("--replay-controller", action="store_true",
                   help="re-run the law on the recorded joint states and compare its torques "
                        "with the recorded ones (with --params / --set: other parameters)")
    g.add_argument("--params", metavar="FILE",
                   help="ftc_controller: ros__parameters: file whose values the replay uses")
    g.add_argument("--set", dest="set_params", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter value for the replay, e.g. k2=7.0 (repeatable)")
    g.add_argument("--replay-out", metavar="DIR",
                   help="where the replay's figures and replay.json go (default: replay/ beside "
                        "the bag, or OUT/replay with --out)")
    g.add_argument("--replay-json", metavar="FILE", help="also write replay.json to FILE")


def run(args) -> int:
    """Run the replay for parsed ``args`` (``bag`` plus :func:`add_arguments`): 0, 1 or 2."""
    bag = getattr(args, "bag", None)
    err = sys.stderr
    if not bag:
        err.write("[replay] error: no bag given\n")
        return 2
    try:
        result = replay(bag, params_file=getattr(args, "params", None),
                        sets=getattr(args, "set_params", None) or ())
    except ReplayError as exc:
        err.write(f"[replay] error: {exc}\n")
        return 1
    for note in result.notes():
        loud = result.inp.history.source != "parameter_events" and note in result.inp.history.notes
        err.write(f"[replay] {'WARNING' if loud else 'note'}: {note}\n")
    if getattr(args, "replay_out", None):
        out_dir = Path(args.replay_out)
    elif getattr(args, "out", None):
        out_dir = Path(args.out) / "replay"
    else:
        out_dir = default_out_dir(bag)
    result.figures = write_figures(result, out_dir)
    doc = json.dumps(_jsonable(result.as_dict()), indent=2) + "\n"
    (out_dir / "replay.json").write_text(doc)
    json_path = getattr(args, "replay_json", None) or getattr(args, "json", None)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(doc)
    print(report_text(result))
    print(f"replay.json: {out_dir / 'replay.json'}")
    return 0


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def main(argv: list[str] | None = None) -> int:
    """``python -m ftc_tools.replay BAG [--params FILE] [--set NAME=VALUE ...]``."""
    ap = argparse.ArgumentParser(prog="python -m ftc_tools.replay", description=(
        "Re-run the controller's law against a recorded run and compare the torques."))
    ap.add_argument("bag", help="bag directory or .mcap file")
    add_arguments(ap)
    ap.add_argument("--out", metavar="DIR",
                    help="analyze_bag.py's name: the replay goes to DIR/replay")
    ap.add_argument("--json", metavar="FILE", help="analyze_bag.py's name: same as --replay-json")
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
