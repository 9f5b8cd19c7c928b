"""arm_scenario.signal_check: each kind of fault found at its time, named; the paper's signals pass."""

import math

import numpy as np
import pytest

from arm_scenario import signal_check as sc
from arm_scenario.scenario import default_scenario_path, load_scenario
from arm_scenario.signals import TimeSignals

# The paper's signals (Section 4 of Lou et al. 2025; scenarios/paper.yaml)
REF = "0.5*sin(t)"
POS = ("-0.55 + 0.1*sin(5*t)", "0.45 + 0.1*sin(t)")
VEL = ("-1 + 0.5*cos(0.5*t)", "1 - 0.5*sin(0.5*t)")
TRK = ("-(2.4*exp(-5*t) + 0.1)", "2.4*exp(-5*t) + 0.1")


def _signals(reference=REF, position=POS, velocity=VEL, tracking=TRK):
    return TimeSignals.from_spec(reference=reference, position=position, velocity=velocity,
                                 tracking=tracking, n=2)


def test_paper_scenario_passes_over_its_duration_and_over_60_s():
    s = load_scenario(default_scenario_path())
    assert sc.check_signals(s.signals, 0.0, s.duration) is None
    assert sc.check_signals(s.signals, 0.0, 60.0) is None
    assert sc.check_signals(_signals(), 0.0, 600.0) is None


def test_value_overflow_is_found_at_the_first_grid_point_past_it():
    # d/dt exp(1000 t) = 1000 exp(1000 t) overflows first: 1000 t > ln(DBL_MAX) - ln(1000)
    # = 709.7827 - 6.9078 = 702.875, so at t = 0.703 s on the 1 ms grid
    f = sc.check_signals(_signals(tracking=(TRK[0], ["2.4*exp(-5*t) + 0.1", "exp(1000*t)"])),
                         0.0, 60.0)
    assert (f.kind, f.key, f.joint, f.derivative) == (sc.NOT_FINITE, "constraints.tracking.hi", 1, True)
    assert f.t == pytest.approx(0.703, abs=1e-12)
    assert f.message() == "constraints.tracking.hi[1]: time derivative not finite at t = 0.703 s (inf, joint 2)"


def test_infinite_derivative_of_a_finite_value_is_refused():
    # sqrt(t): finite value, derivative 0.5/sqrt(t) infinite at t = 0
    f = sc.check_signals(_signals(velocity=(VEL[0], "1 + sqrt(t)")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint, f.derivative, f.t) == \
        (sc.NOT_FINITE, "constraints.velocity.hi", 0, True, 0.0)
    assert f.values == (math.inf,)


def test_pole_on_a_grid_point_is_not_finite():
    # 1/(t - 5)**2 is inf at t = 5.000 exactly (5000 * 0.001 rounds to 5.0)
    f = sc.check_signals(_signals(tracking=(TRK[0], "0.1 + 1/(t - 5)**2")), 0.0, 60.0)
    assert (f.kind, f.key, f.t, f.derivative) == (sc.NOT_FINITE, "constraints.tracking.hi", 5.0, False)
    assert f.message(per_joint=()) == "constraints.tracking.hi: not finite at t = 5 s (inf, joint 1)"


def test_pole_between_grid_points_is_found():
    # 3 + 0.001/(t - 5.0005): 1 at t = 5.000, 5 at t = 5.001 while the derivative
    # -0.001/(t - 5.0005)^2 = -4000 at both ends: the value rises against it
    f = sc.check_signals(_signals(tracking=(TRK[0], "3 + 0.001/(t - 5.0005)")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint) == (sc.UNRESOLVED, "constraints.tracking.hi", 0)
    assert (f.t, f.t_end) == pytest.approx((5.0, 5.001), abs=1e-12)
    v0, v1, d0, d1 = f.values
    assert (v0, v1, d0, d1) == pytest.approx((1.0, 5.0, -4000.0, -4000.0), rel=1e-6)
    assert "a pole or a change faster than the 0.001 s check grid between t = 5 s and 5.001 s" \
        in f.message()


def test_pole_across_a_chunk_border_is_found():
    # chunks of _CHUNK points share their border point: the interval from index
    # _CHUNK - 1 to _CHUNK is the second chunk's first
    a = (sc._CHUNK - 1 + 0.5) * 1e-3
    f = sc.check_signals(_signals(tracking=(TRK[0], f"3 + 0.001/(t - {a!r})")), 0.0, 60.0)
    assert f.kind == sc.UNRESOLVED
    assert f.t == pytest.approx((sc._CHUNK - 1) * 1e-3, abs=1e-9)


def test_lo_crossing_hi_later_is_refused_at_the_crossing():
    # lo = t - 2 reaches hi = 1 at t = 3 exactly (3000 * 0.001 = 3.0, 3.0 - 2 = 1.0)
    f = sc.check_signals(_signals(velocity=(["-1", "t - 2"], "1")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint, f.t, f.values) == (sc.ORDER, "constraints.velocity", 1, 3.0, (1.0, 1.0))
    assert f.message() == "constraints.velocity: lo >= hi for joint 2 at t = 3 s (1 >= 1)"


def test_reference_leaving_the_position_bounds_is_refused():
    # y_d = 0.5 t reaches hi = 1 at t = 2
    f = sc.check_signals(_signals(reference=["0", "0.5*t"], position=("-1", "1")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint, f.t) == (sc.OUTSIDE, "reference", 1, 2.0)
    assert f.message() == ("reference[1]: leaves the position bounds at t = 2 s "
                           "(y_d = 1 not strictly inside (-1, 1), joint 2)")


def test_paper_reference_with_a_tighter_upper_bound_leaves_it():
    # hi = 0.45 < max y_d = 0.5: y_d = 0.5 sin t reaches 0.45 at t = asin(0.9) = 1.11977 s
    f = sc.check_signals(_signals(position=(POS[0], "0.45")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint) == (sc.OUTSIDE, "reference", 0)
    assert f.t == pytest.approx(math.asin(0.9), abs=1e-3)


def test_earliest_fault_wins_and_at_one_time_not_finite_comes_first():
    s = _signals(reference=["0", "0.5*t"], position=("-1", "1"),
                 velocity=("-1", ["1", "1 + 1/(t - 1)**2"]))
    f = sc.check_signals(s, 0.0, 60.0)
    assert (f.kind, f.t) == (sc.NOT_FINITE, 1.0)       # before the reference leaves at t = 2
    # sqrt(1 - t) is nan for t > 1 and lo = -1 is not below it there: nan, not "lo >= hi"
    f = sc.check_signals(_signals(velocity=("-1", "sqrt(1 - t) + 0.5")), 0.0, 60.0)
    assert (f.kind, f.derivative, f.t) == (sc.NOT_FINITE, True, 1.0)   # d/dt = -0.5/sqrt(0)


def test_what_the_law_does_not_require_is_accepted():
    # control_law.md s. 2: only loe < e1 < hie of the state; a funnel away from 0 is valid
    assert sc.check_signals(_signals(tracking=("0.1", "0.3")), 0.0, 60.0) is None
    # no equation maps y_d' through the velocity bounds: |y_d'| up to 3 beyond them is accepted
    assert sc.check_signals(_signals(reference="0.3*sin(10*t)"), 0.0, 60.0) is None


def test_horizon_start_is_the_given_time():
    s = _signals(velocity=(["-1", "t - 2"], "1"))
    assert sc.check_signals(s, 0.0, 2.5) is None
    f = sc.check_signals(s, 2.5, 62.5)
    assert (f.kind, f.t) == (sc.ORDER, pytest.approx(3.0, abs=1e-9))
    assert sc.check_signals(s, 0.0, 0.0) is None       # a zero span checks t0 alone
    with pytest.raises(ValueError):
        sc.check_signals(s, 1.0, 0.0)
    with pytest.raises(ValueError):
        sc.check_signals(s, 0.0, math.inf)


def test_check_grid_has_the_step_both_ends_and_at_most_max_points():
    t, step = sc.check_grid(0.0, 60.0)
    assert (len(t), step, t[0], t[-1]) == (60001, 1e-3, 0.0, 60.0)
    assert np.allclose(np.diff(t), 1e-3)
    t, step = sc.check_grid(0.0, 0.0105, 1e-3)
    assert len(t) == 12 and t[-1] == 0.0105            # 0, 1, ..., 10 ms and the end
    t, step = sc.check_grid(0.0, 1000.0, 1e-3, max_points=1001)
    assert (len(t), step, t[-1]) == (1001, 1.0, 1000.0)
    t, step = sc.check_grid(1.7e9, 1.7e9 + 60.0)       # a wall-clock stamp: still 1 ms apart
    assert len(t) == 60001 and np.allclose(np.diff(t), 1e-3, atol=1e-6)


def test_result_is_cached_per_signals_and_span():
    s = _signals(velocity=(["-1", "t - 2"], "1"))
    a = sc.check_signals(s, 0.0, 60.0)
    assert sc.check_signals(_signals(velocity=(["-1", "t - 2"], "1")), 0.0, 60.0) is a
    assert sc.check_signals(s, 0.0, 2.5) is None


def test_extra_signals_need_finite_values_only():
    from arm_scenario.signals import VectorSignal

    good = VectorSignal.from_spec("1/(t - 5.0005)", 2, key="disturbance")   # poles allowed here
    assert sc.check_signals(_signals(), 0.0, 60.0, extra=(("disturbance", good),)) is None
    bad = VectorSignal.from_spec(["0", "exp(100*t)"], 2, key="disturbance")
    f = sc.check_signals(_signals(), 0.0, 60.0, extra=(("disturbance", bad),))
    # exp(100 t) overflows once 100 t > 709.78: first at t = 7.098 s
    assert (f.kind, f.key, f.joint, f.t) == (sc.NOT_FINITE, "disturbance", 1, pytest.approx(7.098))


def test_check_grid_of_a_huge_span_or_a_tiny_step_is_coarsened_not_overflowed():
    # span / step = 1e300 / 1e-5 overflows to inf: found by the scenario fuzz (duration x 1e300)
    t, step = sc.check_grid(0.0, 1e300, 1e-5, max_points=11)
    assert (len(t), step, t[-1]) == (11, 1e299, 1e300)
    # on a grid coarsened beyond the step asked for, sin(5 t) is not resolved: no pole test then
    assert sc.check_signals(_signals(), 0.0, 1e300, max_points=11) is None
    with pytest.raises(ValueError):
        sc.check_grid(-1e308, 1e308)


def test_fast_sinusoids_pass_below_the_grid_nyquist_rate_and_are_refused_above():
    # sin(w t) sampled every 1 ms: the value can run against both end derivatives only when
    # w * 1 ms > pi (w > 3141.6 rad/s)
    fast = _signals(velocity=(VEL[0], "1 + 0.1*sin(3000*t)"))
    assert sc.check_signals(fast, 0.0, 60.0) is None
    f = sc.check_signals(_signals(velocity=(VEL[0], "1 + 0.1*sin(3200*t)")), 0.0, 60.0)
    assert (f.kind, f.key) == (sc.UNRESOLVED, "constraints.velocity.hi")


def test_only_checks_the_named_signals_their_pair_and_the_reference_inside_position():
    # a live change checks what it changes (schema.signals_hold_over_horizon): a fault in a
    # signal left out is not looked for, one in a signal named is, with its pair's order
    # and (for the reference or a position bound) the reference inside the position bounds
    bad_hi = _signals(velocity=(VEL[0], "1 + sqrt(t)"))        # d/dt not finite at t = 0
    assert sc.check_signals(bad_hi, 0.0, 60.0, only={"constraints.position.hi"}) is None
    f = sc.check_signals(bad_hi, 0.0, 60.0, only={"constraints.velocity.hi"})
    assert (f.kind, f.key) == (sc.NOT_FINITE, "constraints.velocity.hi")
    crossing = _signals(velocity=(["-1", "t - 2"], "1"))      # lo reaches hi at t = 3
    for side in ("lo", "hi"):
        f = sc.check_signals(crossing, 0.0, 60.0, only={f"constraints.velocity.{side}"})
        assert (f.kind, f.key, f.t) == (sc.ORDER, "constraints.velocity", 3.0)
    assert sc.check_signals(crossing, 0.0, 60.0, only={"reference"}) is None
    leaving = _signals(reference=["0", "0.5*t"], position=("-1", "1"))   # y_d reaches 1 at t = 2
    for key in ("reference", "constraints.position.lo", "constraints.position.hi"):
        f = sc.check_signals(leaving, 0.0, 60.0, only={key})
        assert (f.kind, f.key, f.t) == (sc.OUTSIDE, "reference", 2.0), key
    assert sc.check_signals(leaving, 0.0, 60.0, only={"constraints.tracking.lo"}) is None
    assert sc.check_signals(leaving, 0.0, 60.0, only=None) is not None      # None: everything


def test_even_order_pole_between_grid_points_is_found_at_its_turn():
    # 0.1 + 1/(t - 5.0005)**2 is 4e6 at both t = 5.000 and 5.001: no sign rule can see it,
    # but its derivative turns from +1.6e10 to -1.6e10 inside the step; bisection on that
    # sign ends at the pole, where the value is inf (or ~1e30), not within 4 x 1 ms x 1.6e10
    f = sc.check_signals(_signals(tracking=(TRK[0], "0.1 + 1/(t - 5.0005)**2")), 0.0, 60.0)
    assert (f.kind, f.key, f.joint) == (sc.UNRESOLVED, "constraints.tracking.hi", 0)
    assert (f.t, f.t_end) == pytest.approx((5.0, 5.001), abs=1e-12)
    v0, v1, d0, d1, t_turn, v_turn = f.values
    assert (v0, v1, d0, d1) == pytest.approx((4e6, 4e6, 1.6e10, -1.6e10), rel=1e-6)
    assert t_turn == pytest.approx(5.0005, abs=1e-12) and not v_turn < 1e20
    assert "turns at t = 5.0005 s" in f.message()
    # off the step's middle, and of order 4: the same
    for expr, a in (("0.1 + 1e-6/(t - 5.0002)**2", 5.0002), ("0.1 + 1e-12/(t - 5.0007)**4", 5.0007)):
        f = sc.check_signals(_signals(tracking=(TRK[0], expr)), 0.0, 60.0)
        assert (f.kind, f.t) == (sc.UNRESOLVED, pytest.approx(5.0, abs=1e-12)), expr
        assert f.values[4] == pytest.approx(a, abs=1e-12) and not f.values[5] < 1e20, expr


def test_a_turn_that_is_no_pole_passes():
    # a kink |t - 5.0005| turns inside a step and goes 0.5 ms x slope 1 past its ends' values:
    # within the 4 x; so do the paper's sinusoids at every turn (test_paper_... above)
    assert sc.check_signals(_signals(tracking=(TRK[0], "0.2 + sqrt((t - 5.0005)**2)")),
                            0.0, 60.0) is None


def test_an_even_pole_among_many_turns_is_found_by_the_array_bisection(monkeypatch):
    # sin(3000 t) turns in about every step (more than _SCALAR_TURNS per chunk): the brackets
    # go through numpy at once, and the pole at 5.0005 is found there too (its derivative,
    # 1.6e7 at the step's ends, outweighs the sinusoid's 300 there: see the module doc)
    expr = "2 + 0.1*sin(3000*t) + 1e-3/(t - 5.0005)**2"
    f = sc.check_signals(_signals(velocity=(VEL[0], expr)), 0.0, 60.0)
    assert (f.kind, f.t) == (sc.UNRESOLVED, pytest.approx(5.0, abs=1e-12))
    assert f.values[4] == pytest.approx(5.0005, abs=1e-12)
    # both paths end on the same brackets
    s = _signals(velocity=(VEL[0], "2 + 0.1*sin(3000*t)"))
    d = s.velocity.hi.derivs[0]
    t = np.arange(0.0, 0.05, 1e-3)
    dd = d(t)
    k = np.flatnonzero(dd[:-1] * dd[1:] < 0)
    assert k.size > 40
    monkeypatch.setattr(sc, "_SCALAR_TURNS", k.size)
    scalar = sc._turn_brackets(d, t[k], t[k + 1], dd[k] > 0)
    monkeypatch.setattr(sc, "_SCALAR_TURNS", 0)
    arrays = sc._turn_brackets(d, t[k], t[k + 1], dd[k] > 0)
    np.testing.assert_array_equal(scalar[0], arrays[0])
    np.testing.assert_array_equal(scalar[1], arrays[1])
    # each bracket holds the turn of sin(3000 t): 3000 t = pi/2 + j pi
    turns = (np.pi / 2 + np.pi * np.round((3000 * scalar[0] - np.pi / 2) / np.pi)) / 3000
    np.testing.assert_allclose(scalar[0], turns, atol=1e-12)
