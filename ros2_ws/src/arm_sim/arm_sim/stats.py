"""Run statistics of the simulator, published as JSON on ``/arm_sim/stats``.

Keys of :meth:`RunStats.as_dict` (counts since the run started or was reset):

==========================  =======================================================
``clock``                   ``"realtime"`` or ``"lockstep"``
``steps``, ``sim_time``     physics steps taken and sim time reached [s]
``wall_time``               wall time since the run started [s]
``rate_hz``                 achieved steps per wall second (``steps / wall_time``)
``realtime_factor``         ``sim_time / wall_time`` (lockstep: how much faster than real time)
``target_rate_hz``          the ``rate_hz`` parameter
``late_steps``, ``late_pct`` realtime: steps started > 0.5 ms after their deadline
``max_late_us``             realtime: the latest step start past its deadline [us]
``resyncs``                 realtime: schedule re-anchored after a stall > 0.1 s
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
``answer_latency_us``       ``{"p50", "p99", "max"}``: JointState published to the first
                            valid command received after it, over the last 60 s
``resets``                  ``~/reset`` calls
``final``                   true in the message published at shutdown
==========================  =======================================================
"""

from __future__ import annotations

import numpy as np

__all__ = ["RunStats", "LATENCY_WINDOW"]

#: Answer latencies kept for the percentiles (60 s at 1 kHz).
LATENCY_WINDOW = 60_000


class RunStats:
    """Counters of one run; cheap to update on the 1 kHz path."""

    def __init__(self, n_joints: int, clock: str, target_rate_hz: float):
        self.n = n_joints
        self.clock = clock
        self.target_rate_hz = float(target_rate_hz)
        self._lat = np.zeros(LATENCY_WINDOW)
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
        self._lat_n = 0

    def add_latency(self, seconds: float) -> None:
        self._lat[self._lat_n % LATENCY_WINDOW] = seconds
        self._lat_n += 1

    @property
    def dropped(self) -> int:
        return self.dropped_nonfinite + self.dropped_length

    def latency_us(self) -> dict:
        n = min(self._lat_n, LATENCY_WINDOW)
        if n == 0:
            return {"p50": None, "p99": None, "max": None, "count": 0}
        lat = self._lat[:n] * 1e6
        p50, p99 = np.percentile(lat, (50, 99))
        return {"p50": round(float(p50), 1), "p99": round(float(p99), 1),
                "max": round(float(lat.max()), 1), "count": int(self._lat_n)}

    def as_dict(self, *, dt: float, wall_time: float, final: bool = False) -> dict:
        """The JSON object of the module doc."""
        steps = self.steps
        sim_time = steps * dt
        wall = max(float(wall_time), 1e-9)
        return {
            "clock": self.clock,
            "steps": steps,
            "sim_time": round(sim_time, 9),
            "wall_time": round(wall, 6),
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
            "final": bool(final),
        }
