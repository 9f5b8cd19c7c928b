"""Pacer: absolute deadlines (no drift), late steps counted, stalls re-anchored."""

import pytest

from arm_sim.pacing import Pacer


class FakeClock:
    """A clock that sleeps exactly plus a scripted overshoot per sleep."""

    def __init__(self, overshoots=()):
        self.now = 100.0
        self.overshoots = list(overshoots)

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.now += s + (self.overshoots.pop(0) if self.overshoots else 0.0)


def test_deadlines_are_absolute_so_a_late_step_does_not_shift_the_schedule():
    clock = FakeClock(overshoots=[0.0, 0.0008, 0.0, 0.0])
    pacer = Pacer(1e-3, clock=clock, sleep=clock.sleep)
    lates = [pacer.wait() for _ in range(4)]
    assert lates[1] == pytest.approx(0.0008)
    # step 3 is due at t0 + 3 ms, not at (late step 2) + 1 ms
    assert clock.now == pytest.approx(100.0 + 4e-3)
    assert pacer.late == 1 and pacer.max_late == pytest.approx(0.0008)


def test_steps_within_half_a_millisecond_are_not_late():
    clock = FakeClock(overshoots=[0.0004] * 10)
    pacer = Pacer(1e-3, clock=clock, sleep=clock.sleep)
    for _ in range(10):
        pacer.wait()
    assert pacer.late == 0


def test_a_long_stall_reanchors_instead_of_bursting():
    clock = FakeClock(overshoots=[0.0, 0.5, 0.0, 0.0])
    pacer = Pacer(1e-3, clock=clock, sleep=clock.sleep)
    for _ in range(4):
        pacer.wait()
    assert pacer.resyncs == 1
    # after the 0.5 s stall the next steps are again 1 ms apart (no burst of 500)
    assert clock.now == pytest.approx(100.0 + 2e-3 + 0.5 + 2e-3)


def test_a_few_milliseconds_stall_does_not_run_the_plant_open_loop():
    # 5 ms late: bursting would take 5 steps back to back, none of them answerable by a command
    clock = FakeClock(overshoots=[0.0, 0.005, 0.0, 0.0])
    pacer = Pacer(1e-3, clock=clock, sleep=clock.sleep)
    starts = []
    for _ in range(4):
        pacer.wait()
        starts.append(clock.now)
    assert pacer.resyncs == 1
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    assert gaps[1] == pytest.approx(1e-3) and gaps[2] == pytest.approx(1e-3)


def test_pacer_rejects_a_non_positive_period():
    with pytest.raises(ValueError, match="period"):
        Pacer(0.0)


def test_latency_percentiles_come_from_10us_bins():
    from arm_sim.stats import RunStats

    stats = RunStats(2, "lockstep", 1000.0)
    for us in range(1, 1001):  # 1 .. 1000 us, uniform
        stats.add_latency(us * 1e-6)
    lat = stats.latency_us()
    # exact p50 = 500 us, p99 = 990 us; reported as the upper edge of their 10 us bin
    assert lat["count"] == 1000 and lat["max"] == 1000.0
    assert 500.0 <= lat["p50"] <= 510.0 and 990.0 <= lat["p99"] <= 1000.0
    stats.add_latency(5.0)  # beyond the histogram: counted in the last bin, max exact
    assert stats.latency_us()["max"] == 5e6
    stats.clear()
    assert stats.latency_us()["count"] == 0
