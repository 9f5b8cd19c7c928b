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


def test_pacer_rejects_a_non_positive_period():
    with pytest.raises(ValueError, match="period"):
        Pacer(0.0)
