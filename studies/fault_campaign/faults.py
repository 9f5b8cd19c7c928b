"""The faults of the campaign (issue 15): what each one does to the running system, and how long.

=================  =====================================================================
name               mechanism (real processes, real signals, real messages)
=================  =====================================================================
``none``           nothing: the control run
``stall_50ms`` ..  the controller process stopped (``SIGSTOP``) for 50, 100, 150, 300 ms,
``stall_3s``       1 s or 3 s, then continued (``SIGCONT``); the simulator keeps stepping,
                   holds the last command for its ``command_timeout`` (0.1 s), then applies
                   zero torque (``command_timeout_action`` ``zero``, the default)
``sim_stop``       the simulator process stopped for 1 s: its clock stops with it (the
                   pacer re-anchors, ``arm_sim.pacing``), the controller sees its input go
                   stale (``stale_timeout`` 0.5 s) and the arm does not move meanwhile
``foreign``        a second ``/joint_states`` publisher (a node of this process) for 0.6 s:
                   stamps of 0, positions [3, -3] rad and velocities [9, -9] rad/s (far out
                   of bounds), about one message per millisecond
``drop_50``        a burst of 50 states the controller never receives, made by stopping the
                   controller for 50 simulator steps (50 ms at 1 kHz). Its ``/joint_states``
                   subscription keeps only the newest sample (depth 1, ``ftc_msgs_py.qos``),
                   so the 49 written meanwhile are replaced in its reader before it can
                   take them, and it answers none of them. This is the same injection as
                   ``stall_50ms`` seen from the wire: no mechanism drops messages between
                   the two processes without stopping one of them (DDS on this machine runs
                   over shared memory). The run's ``missed`` count (states the simulator
                   wrote that the controller never received, from its stats) measures
                   the burst
``retune_k2``      a live retune over ROS: ``k2 = 20`` set on ``/ftc_controller`` through
                   its ``set_parameters`` service (``ftc_tools.param_client``), the way
                   ``scripts/ftc_param.py set /ftc_controller k2 20.0`` does
=================  =====================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Fault", "FAULTS", "select_faults", "RECOVERY_WINDOW_S"]

#: sim seconds a run keeps going after a fault ends: 2.5 s back inside (the goal for long
#: outages) plus 3 s into the configured funnel, plus slack
RECOVERY_WINDOW_S = 6.0


@dataclass(frozen=True)
class Fault:
    """One fault of the campaign (module doc).

    Parameters
    ----------
    name : str
        Key of :data:`FAULTS` and of the tables.
    kind : {"none", "stall", "sim_stop", "foreign", "retune"}
        What is done: ``stall`` stops the controller, ``sim_stop`` the simulator.
    length : float
        How long [s] (wall clock): the stop, the foreign publisher's burst; 0 otherwise.
    states : int
        When > 0, the length is this many simulator steps (``drop_50``): :meth:`seconds`.
    value : float
        The retune's new ``k2`` (``retune`` only).
    note : str
        One line for the report.
    """

    name: str
    kind: str
    length: float = 0.0
    states: int = 0
    value: float = 0.0
    note: str = ""

    def seconds(self, rate_hz: float) -> float:
        """The fault's length [s] on a simulator stepping at ``rate_hz``."""
        return self.states / float(rate_hz) if self.states > 0 else self.length

    @property
    def sim_clock_runs(self) -> bool:
        """Whether the simulator keeps stepping during the fault (all but ``sim_stop``)."""
        return self.kind != "sim_stop"


def _stall(ms: int) -> Fault:
    label = f"{ms // 1000}s" if ms >= 1000 else f"{ms}ms"
    return Fault(f"stall_{label}", "stall", ms / 1000.0, note=f"controller SIGSTOP {ms / 1000.0:g} s")


#: Every fault, in the order of the tables.
FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("none", "none", note="control run, no fault"),
    *(_stall(ms) for ms in (50, 100, 150, 300, 1000, 3000)),
    Fault("sim_stop", "sim_stop", 1.0, note="simulator SIGSTOP 1 s"),
    Fault("foreign", "foreign", 0.6, note="second /joint_states publisher 0.6 s, stamps 0, out of bounds"),
    Fault("drop_50", "stall", states=50, note="50 states not received: controller SIGSTOP for 50 steps"),
    Fault("retune_k2", "retune", value=20.0, note="live set_parameters k2 = 20"),
)}


def select_faults(text: str | None) -> list[Fault]:
    """The faults named in ``text`` (comma separated; ``None`` or ``"all"``: every one).

    Raises
    ------
    ValueError
        Naming the unknown fault and the known ones.
    """
    if text is None or text.strip() in ("", "all"):
        return list(FAULTS.values())
    out = []
    for name in (s.strip() for s in text.split(",") if s.strip()):
        if name not in FAULTS:
            raise ValueError(f"--faults: unknown fault {name!r}; known: {', '.join(FAULTS)}")
        if FAULTS[name] not in out:
            out.append(FAULTS[name])
    return out
