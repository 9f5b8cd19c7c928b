"""One recorded run, read from its bag in one pass: what analysis, figures and replay take.

:func:`read_run` opens a bag (:mod:`ftc_tools.bag_reader`: a directory or one
``.mcap`` file; a file cut short is read up to its last complete chunk), reads
it once, and returns a :class:`RunRecord`:

- ``trace``: the controller's trace, rebuilt from the diagnostics' labelled
  layout (``ftc_msgs_py.layouts``, only the run after its last reset), with
  ``floored`` from the flags: the common currency of metrics and figures;
- ``diagnostics``, ``joint_states``, ``commands``: receive and publish times
  of those topics, with the stamps (JointState header; the diagnostics' own
  ``t``) and the values the loop statistics and the replay use;
- ``sim_stats``, ``controller_stats``: the JSON records of ``/arm_sim/stats``
  and ``/ftc_controller/stats`` (the simulator's name the rated torques of CE,
  :func:`rated_torques_of`);
- ``parameter_events``: ``/parameter_events`` as a list of changes;
- the bag's metadata (``metadata.yaml``, or the one rebuilt from the file when
  the bag has none and ``rebuild_metadata``), message counts, truncation.

Nothing here goes back to the bag: a record is data, and everything that
takes one (``ftc_tools.analysis``, ``ftc_tools.replay``) reads nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ftc_msgs_py import names
from ftc_msgs_py.layouts import FLAGS

from . import bag_reader
from .bag_writer import write_metadata_yaml

__all__ = ["Stream", "JointStates", "Commands", "Diagnostics", "RunRecord", "read_run",
           "trace_of", "rated_torques_of"]


@dataclass(frozen=True, eq=False)
class Stream:
    """One topic's messages in receive order: ``log_time``, ``publish_time`` (int64 ns)."""

    log_time: np.ndarray
    publish_time: np.ndarray

    @property
    def count(self) -> int:
        return int(self.log_time.size)


@dataclass(frozen=True, eq=False)
class JointStates(Stream):
    """``/joint_states``: header ``stamp`` (s) and ``(N, n)`` arrays in the order of ``names``."""

    stamp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    names: tuple = ()
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    effort: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


@dataclass(frozen=True, eq=False)
class Commands(Stream):
    """``/effort_controller/commands``: ``data`` ``(N, n)``."""

    data: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


@dataclass(frozen=True, eq=False)
class Diagnostics(Stream):
    """Every diagnostics row as received (resets included): its ``t`` and ``flags``.

    ``t``/``flags`` are ``None`` when the layout has no such label. ``resets``:
    how often ``t`` went back (a ``~/reset`` of the simulator).
    """

    t: np.ndarray | None = None
    flags: np.ndarray | None = None
    resets: int = 0


@dataclass(frozen=True, eq=False)
class RunRecord:
    """A recorded run (see the module doc). ``bag``: the bag's directory."""

    bag: str
    metadata_source: str                # "metadata.yaml", "rebuilt" or "none"
    metadata: dict | None               # the rosbag2_bagfile_information mapping
    truncated: bool
    damage: tuple
    topics: dict                        # topic -> messages in the files (every channel)
    trace: dict
    diagnostics: Diagnostics | None
    joint_states: JointStates | None
    commands: Commands | None
    sim_stats: list
    controller_stats: list
    parameter_events: list


def rated_torques_of(sim_stats, n: int) -> tuple:
    """CE's rated torque per joint of a run of ``n`` joints, and where it came from.

    ``sim_stats``: the simulator's statistics, one record (its ``stats_file``) or
    the records of ``/arm_sim/stats`` in a bag. Their ``tau_rated`` is the rule of
    ``arm_scenario.metrics.rated_torques`` applied to the arm the simulator ran (the
    paper's ``(20, 5)`` for the two-link model, a robot file's effort limits), the
    values ``simulate.py`` takes from the same scenario. A record without it (a bag
    of an older simulator, a run whose simulator wrote nothing) gets the paper's for
    two joints and 1 N m per joint otherwise.

    Returns
    -------
    (tuple of float, str)
        The rated torques, and ``"simulator"`` or ``"default"``.
    """
    from arm_scenario.metrics import TAU_RATED

    records = [sim_stats] if isinstance(sim_stats, dict) else list(sim_stats or [])
    for rec in reversed(records):
        rated = rec.get("tau_rated") if isinstance(rec, dict) else None
        if isinstance(rated, list) and len(rated) == n and all(
                isinstance(x, (int, float)) and np.isfinite(x) and x > 0 for x in rated):
            return tuple(float(x) for x in rated), "simulator"
    return (TAU_RATED if n == len(TAU_RATED) else (1.0,) * n), "default"


def trace_of(diag: bag_reader.TopicData | None) -> dict:
    """The controller's trace (diagnostics labels) plus ``floored`` from its flags."""
    if diag is None or diag.count == 0:
        return {}
    trace = bag_reader.trace_from_diagnostics(diag)
    if "flags" in trace and "floored" not in trace:
        flags = np.nan_to_num(trace["flags"]).astype(np.int64)
        trace["floored"] = (flags & FLAGS["margin_floored"]) != 0
    return trace


def _diag_column(diag: bag_reader.TopicData, name: str) -> np.ndarray | None:
    for label, size, stride in diag.fields.get("dims") or []:
        if label == name and size == 1:
            return diag.fields["data"][:, stride]
    return None


def _diagnostics(diag: bag_reader.TopicData | None) -> Diagnostics | None:
    if diag is None:
        return None
    return Diagnostics(log_time=diag.log_time, publish_time=diag.publish_time,
                       t=bag_reader._diag_times(diag), flags=_diag_column(diag, "flags"),
                       resets=bag_reader.diagnostics_resets(diag))


def _joint_states(js: bag_reader.TopicData | None) -> JointStates | None:
    if js is None:
        return None
    f = js.fields
    return JointStates(log_time=js.log_time, publish_time=js.publish_time, stamp=f["stamp"],
                       names=tuple(f["names"]), position=f["position"], velocity=f["velocity"],
                       effort=f["effort"])


def _commands(cmd: bag_reader.TopicData | None) -> Commands | None:
    if cmd is None:
        return None
    return Commands(log_time=cmd.log_time, publish_time=cmd.publish_time, data=cmd.fields["data"])


def read_run(path, *, rebuild_metadata: bool = True) -> RunRecord:
    """Read the bag at ``path`` once into a :class:`RunRecord`.

    ``rebuild_metadata``: a bag directory without ``metadata.yaml`` gets one
    written from what its file holds (``bag_reader.Bag.rebuilt_metadata``, the
    same pass); ``metadata_source`` is then ``"rebuilt"``. Raises
    ``bag_reader.BagReadError`` for a bag that cannot be read.
    """
    path = Path(path)
    bag = bag_reader.open_bag(path)
    data = bag.read()
    source, metadata = bag.metadata_source, bag.metadata
    if rebuild_metadata and path.is_dir() and bag.metadata is None:
        try:
            metadata = bag.rebuilt_metadata()
            write_metadata_yaml(bag.dir, metadata)
            source = "rebuilt"
        except (bag_reader.BagReadError, OSError):
            metadata = None
    return RunRecord(
        bag=str(bag.dir), metadata_source=source, metadata=metadata, truncated=bag.truncated,
        damage=tuple(bag.damage), topics=bag.counts(),
        trace=trace_of(data.get(names.TOPIC_DIAGNOSTICS)),
        diagnostics=_diagnostics(data.get(names.TOPIC_DIAGNOSTICS)),
        joint_states=_joint_states(data.get(names.TOPIC_JOINT_STATES)),
        commands=_commands(data.get(names.TOPIC_COMMANDS)),
        sim_stats=bag_reader.stats_records(data.get(names.TOPIC_SIM_STATS)),
        controller_stats=bag_reader.stats_records(data.get(names.TOPIC_CONTROLLER_STATS)),
        parameter_events=bag_reader.parameter_changes(data.get(names.TOPIC_PARAMETER_EVENTS)))
