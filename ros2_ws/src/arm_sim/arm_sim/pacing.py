"""Wall-clock pacing on absolute deadlines: no drift, late steps counted.

Deadline ``k`` is ``t0 + k * period`` (never ``now + period``), so a late step
does not push the schedule: the next one is simply due sooner. A step is
*late* when it starts more than ``late_threshold`` after its deadline. After
a stall longer than ``resync_after`` (the process was descheduled, stopped,
the machine swapped) the schedule is re-anchored instead of bursting through
the missed steps; each re-anchor is counted in ``resyncs``.

Why re-anchor after only :data:`RESYNC_AFTER_S` (2 ms): the steps of a burst
follow each other within microseconds, so no command can answer them; a
burst of ``m`` steps is ``m`` periods of the plant running open loop on the
held torque, and after ``command_timeout`` on zero torque. A realtime run
(18:17, 13 Dec) lost its arm that way: a 50 ms stall of the simulator
process, then 50 back-to-back steps on a stale command and zero torque,
while the controller was answering in time. A simulator that falls behind
should slow the simulated world down (as Gazebo's real-time factor does),
not fast-forward it open loop: sim time then lags the wall clock by the
stall, which the rate in the statistics shows.

Sleeping: ``time.sleep`` to ``spin`` seconds before the deadline, then a
short busy wait. On Linux the calling thread's timer slack (50 us by default)
is the largest part of a sleep's overshoot; :func:`tighten_timer_slack` sets
it to 1 ns for the calling thread (measured here: sleep overshoot p50 79 us ->
26 us, p99 1.5 ms -> 90 us on a loaded 2-core machine).
"""

from __future__ import annotations

import ctypes
import sys
import time

__all__ = ["Pacer", "tighten_timer_slack", "LATE_THRESHOLD_S", "RESYNC_AFTER_S"]

#: A step that starts later than this after its deadline is late [s].
LATE_THRESHOLD_S = 5e-4
#: A step later than this re-anchors the schedule (module doc) [s].
RESYNC_AFTER_S = 2e-3
_PR_SET_TIMERSLACK = 29


def tighten_timer_slack(ns: int = 1) -> bool:
    """Set the calling thread's timer slack to ``ns`` (Linux); True if it worked."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class Pacer:
    """Wait for deadlines ``t0 + k period``; count late steps and re-anchors.

    Parameters
    ----------
    period : float
        Step period [s].
    late_threshold : float
        Lateness above which a step counts as late [s].
    spin : float
        Busy-wait this long before each deadline instead of sleeping [s].
    resync_after : float
        Re-anchor the schedule when a step is later than this [s].
    clock, sleep : callables
        ``time.monotonic`` and ``time.sleep`` (injectable for tests).
    """

    def __init__(self, period: float, *, late_threshold: float = LATE_THRESHOLD_S,
                 spin: float = 0.0, resync_after: float = RESYNC_AFTER_S, clock=time.monotonic,
                 sleep=time.sleep):
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self.period = float(period)
        self.late_threshold = float(late_threshold)
        self.spin = float(spin)
        self.resync_after = float(resync_after)
        self._clock = clock
        self._sleep = sleep
        self.start()

    def start(self, t0: float | None = None) -> None:
        """Anchor deadline 0 at ``t0`` (now by default) and zero the counters."""
        self.t0 = self._clock() if t0 is None else float(t0)
        self._k = 0
        self.late = 0
        self.resyncs = 0
        self.max_late = 0.0

    @property
    def next_deadline(self) -> float:
        return self.t0 + self._k * self.period

    def wait(self) -> float:
        """Wait for the next deadline; return how late we are past it [s] (>= 0)."""
        self._k += 1
        deadline = self.t0 + self._k * self.period
        clock = self._clock
        now = clock()
        remaining = deadline - now - self.spin
        if remaining > 0:
            self._sleep(remaining)
        while clock() < deadline:
            pass
        late = clock() - deadline
        if late > self.late_threshold:
            self.late += 1
        if late > self.max_late:
            self.max_late = late
        if late > self.resync_after:
            # a stall: restart the schedule here rather than burst through the missed steps
            self.resyncs += 1
            self.t0 = deadline + late - self._k * self.period
        return late
