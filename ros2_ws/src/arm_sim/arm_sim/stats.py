"""Run statistics of the simulator, published as JSON on ``/arm_sim/stats``.

Keys of :meth:`RunStats.as_dict` (counts since the run started or was reset):

==========================  =======================================================
``clock``                   ``"realtime"`` or ``"lockstep"``
``steps``, ``sim_time``     physics steps taken and sim time reached [s]
``wall_time``               wall time since the run started [s]
``last_step_clock``         when the step that reached ``sim_time`` was taken, on the
                            system clock (``time.time()`` [s], as ROS stamps are): with
                            ``sim_time`` it maps a wall instant to sim time
``rate_hz``                 achieved steps per wall second (``steps / wall_time``)
``realtime_factor``         ``sim_time / wall_time`` (lockstep: how much faster than real time)
``target_rate_hz``          the ``rate_hz`` parameter
``late_steps``, ``late_pct`` realtime: steps started > 0.5 ms after their deadline
``max_late_us``             realtime: the latest step start past its deadline [us]
``resyncs``                 realtime: schedule re-anchored after a stall > 2 ms (pacing)
``commands``                valid commands received
``dropped``                 commands dropped (total); by reason in ``dropped_nonfinite``
                            (a NaN or inf value) and ``dropped_length`` (wrong length)
``saturated``               valid commands clipped to ``torque_limit``;
                            ``saturated_by_joint`` per joint
``stale_steps``             realtime: steps taken with no new command since the
                            previous step (the answer to that state was late or missing)
``lockstep_timeouts``       lockstep: steps taken after ``lockstep_timeout`` with the
                            held command (the answer was late or missing)
``timeout_episodes``        times the command went older than ``command_timeout``
                            (zero torque applied until the next valid command)
``timed_out_steps``         steps taken with zero torque because of that
``disturbance_nonfinite``   steps where d(t) was not finite (that joint got 0)
``answer_latency_us``       ``{"p50", "p99", "max", "count"}``: JointState published to the
                            first valid command received after it (10 us bins; max exact)
``resets``                  ``~/reset`` calls
``tau_rated``               the rated torque per joint of the arm simulated [N m], what CE
                            divides by (``arm_scenario.metrics.rated_torques``: the paper's
                            ``[20, 5]`` for the two-link model, else the URDF's effort limits,
                            1 where it names none), so a bag says how to normalise CE
``final``                   true in the message published at shutdown
==========================  =======================================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["RunStats", "LATENCY_BIN_S", "LATENCY_BINS", "write_stats_file"]

#: Answer latencies go into a histogram (a snapshot then costs microseconds, not the
#: milliseconds of a percentile over a long array, which would stall the stepping thread).
LATENCY_BIN_S = 1e-5
LATENCY_BINS = 10_000  # 0 .. 100 ms; later answers land in the last bin


class RunStats:
    """Counters of one run; cheap to update on the 1 kHz path."""

    def __init__(self, n_joints: int, clock: str, target_rate_hz: float, tau_rated=None):
        self.n = n_joints
        self.tau_rated = None if tau_rated is None else [float(x) for x in tau_rated]
        self.clock = clock
        self.target_rate_hz = float(target_rate_hz)
        self._hist = np.zeros(LATENCY_BINS, dtype=np.int64)
        self.resets = 0
        self.clear()

    def clear(self) -> None:
        """Zero every counter (a new run or ``~/reset``); ``resets`` is kept."""
        self.steps = 0
        self.commands = 0
        self.dropped_nonfinite = 0
        self.dropped_length = 0
        self.saturated = 0
        self.saturated_by_joint = [0] * self.n
        self.stale_steps = 0
        self.lockstep_timeouts = 0
        self.timeout_episodes = 0
        self.timed_out_steps = 0
        self.disturbance_nonfinite = 0
        self.late_steps = 0
        self.resyncs = 0
        self.max_late = 0.0
        self._hist[:] = 0
        self._lat_n = 0
        self._lat_max = 0.0

    def clip_command(self, data, limits) -> tuple:
        """A valid command (finite, one value per joint) clipped to ``+-limits``, counted
        (``commands``, ``saturated``, ``saturated_by_joint``)."""
        tau = [float(x) for x in data]
        clipped = False
        for i, lim in enumerate(limits):
            if tau[i] > lim:
                tau[i], clipped = lim, True
                self.saturated_by_joint[i] += 1
            elif tau[i] < -lim:
                tau[i], clipped = -lim, True
                self.saturated_by_joint[i] += 1
        if clipped:
            self.saturated += 1
        self.commands += 1
        return tuple(tau)

    def add_latency(self, seconds: float) -> None:
        # a clock read before a lock can make a tiny negative sample: it belongs in bin 0
        # (a negative index would count it in the last bin and lift p99 above the max)
        seconds = max(seconds, 0.0)
        i = int(seconds / LATENCY_BIN_S)
        self._hist[i if i < LATENCY_BINS else LATENCY_BINS - 1] += 1
        self._lat_n += 1
        if seconds > self._lat_max:
            self._lat_max = seconds

    @property
    def dropped(self) -> int:
        return self.dropped_nonfinite + self.dropped_length

    def latency_us(self) -> dict:
        """Percentiles of the answer latency: the upper edge of the bin holding them [us]."""
        n = self._lat_n
        if n == 0:
            return {"p50": None, "p99": None, "max": None, "count": 0}
        cum = np.cumsum(self._hist)
        edge = LATENCY_BIN_S * 1e6

        def pct(p):
            return round(float((np.searchsorted(cum, p * n) + 1) * edge), 1)

        return {"p50": pct(0.5), "p99": pct(0.99), "max": round(float(self._lat_max) * 1e6, 1),
                "count": int(n)}

    def as_dict(self, *, dt: float, wall_time: float, last_step_clock: float,
                final: bool = False) -> dict:
        """The JSON object of the module doc."""
        steps = self.steps
        sim_time = steps * dt
        wall = max(float(wall_time), 1e-9)
        return {
            "clock": self.clock,
            "steps": steps,
            "sim_time": round(sim_time, 9),
            "wall_time": round(wall, 6),
            "last_step_clock": round(float(last_step_clock), 6),
            "rate_hz": round(steps / wall, 3),
            "realtime_factor": round(sim_time / wall, 4),
            "target_rate_hz": self.target_rate_hz,
            "late_steps": self.late_steps,
            "late_pct": round(100.0 * self.late_steps / steps, 4) if steps else 0.0,
            "max_late_us": round(self.max_late * 1e6, 1),
            "resyncs": self.resyncs,
            "commands": self.commands,
            "dropped": self.dropped,
            "dropped_nonfinite": self.dropped_nonfinite,
            "dropped_length": self.dropped_length,
            "saturated": self.saturated,
            "saturated_by_joint": list(self.saturated_by_joint),
            "stale_steps": self.stale_steps,
            "lockstep_timeouts": self.lockstep_timeouts,
            "timeout_episodes": self.timeout_episodes,
            "timed_out_steps": self.timed_out_steps,
            "disturbance_nonfinite": self.disturbance_nonfinite,
            "answer_latency_us": self.latency_us(),
            "resets": self.resets,
            "tau_rated": self.tau_rated,
            "final": bool(final),
        }


def write_stats_file(path, doc: dict) -> None:
    """``doc`` as indented JSON in ``path`` (its folder created); ``OSError`` when it cannot."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
