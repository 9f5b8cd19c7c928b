"""Eq. 7 maps (core.mapping): derivatives by finite differences, inverse, floors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ftc_controller.core import mapping

finite = dict(allow_nan=False, allow_infinity=False)
eps_s = st.floats(-12.0, 12.0, **finite)
lo_s = st.floats(-5.0, 5.0, **finite)
width_s = st.floats(0.05, 10.0, **finite)


@settings(max_examples=60, deadline=None)
@given(eps=eps_s, lo=lo_s, width=width_s)
def test_jac_matches_central_difference_of_phi(eps, lo, width):
    hi = lo + width
    h = 1e-5
    fd = (mapping.phi(eps + h, lo, hi) - mapping.phi(eps - h, lo, hi)) / (2 * h)
    J = mapping.jac(eps, lo, hi)
    # central difference error ~ h^2 |Phi'''| <= h^2 width; rounding ~ 1e-16 |x| / h
    assert J == pytest.approx(fd, rel=1e-6, abs=1e-9 * (1 + abs(lo) + width))
    assert J > 0


@settings(max_examples=60, deadline=None)
@given(eps=eps_s, lo0=lo_s, width=width_s, a=st.floats(-2, 2, **finite), b=st.floats(-2, 2, **finite),
       t=st.floats(0.0, 5.0, **finite))
def test_phi_t_matches_time_difference_of_phi_with_moving_bounds(eps, lo0, width, a, b, t):
    # lo(t) = lo0 + 0.1 a sin t, hi(t) = lo0 + width + 0.5 + 0.1 b sin t: hi - lo >= width + 0.1 > 0
    def lo(tt):
        return lo0 + 0.1 * a * math.sin(tt)

    def hi(tt):
        return lo0 + width + 0.1 * b * math.sin(tt) + 0.5

    h = 1e-5
    fd = (mapping.phi(eps, lo(t + h), hi(t + h)) - mapping.phi(eps, lo(t - h), hi(t - h))) / (2 * h)
    dlo, dhi = 0.1 * a * math.cos(t), 0.1 * b * math.cos(t)
    assert mapping.phi_t(eps, dlo, dhi) == pytest.approx(fd, rel=1e-6, abs=1e-8)


@settings(max_examples=80, deadline=None)
@given(s=st.floats(1e-6, 1 - 1e-6, **finite), lo=lo_s, width=width_s)
def test_phi_of_phi_inv_is_identity_inside_the_bounds(s, lo, width):
    hi = lo + width
    x = lo + s * width
    if not lo < x < hi:
        return
    eps, floored = mapping.phi_inv(x, lo, hi)
    assert not floored
    assert mapping.phi(eps, lo, hi) == pytest.approx(x, rel=1e-9, abs=1e-9 * width)


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-20, 20, **finite), lo=lo_s, width=width_s)
def test_invert_agrees_with_jac_and_phi_t_at_its_eps(x, lo, width):
    hi = lo + width
    for xs, los, his in ((x, lo, hi), (np.array([x, x]), np.array([lo, lo]), np.array([hi, hi]))):
        p = mapping.invert(xs, los, his, 0.3, -0.7)
        assert np.allclose(p.J, mapping.jac(p.eps, los, his), rtol=1e-9, atol=0)
        assert np.allclose(p.Phi_t, mapping.phi_t(p.eps, 0.3, -0.7), rtol=1e-9, atol=1e-12)
        assert np.all(np.isfinite(p.eps))


@pytest.mark.parametrize("where", ["at_lo", "at_hi", "below", "above"])
def test_phi_inv_floors_and_counts_at_and_outside_a_bound(where):
    lo, hi = -0.55, 0.45
    x = {"at_lo": lo, "at_hi": hi, "below": lo - 0.3, "above": hi + 2.0}[where]
    eps, floored = mapping.phi_inv(x, lo, hi)
    assert floored is True
    assert math.isfinite(eps)
    # the floor is 1e-9 of the width: |eps| = ln(width/floor) at most, about 20.7 + ln of the overshoot
    assert abs(eps) < 25
    assert (eps < 0) == (where in ("at_lo", "below"))
    e_arr, f_arr = mapping.phi_inv(np.array([x, 0.0]), np.array([lo, lo]), np.array([hi, hi]))
    assert f_arr.tolist() == [True, False]
    assert e_arr[0] == pytest.approx(eps)


def test_phi_inv_does_not_floor_strictly_inside():
    eps, floored = mapping.phi_inv(np.linspace(-0.5, 0.4, 7), -0.55, 0.45)
    assert not np.any(floored)
    # eps = ln((x - lo) / (hi - x)): x = -0.05 (the middle) gives 0
    assert mapping.phi_inv(-0.05, -0.55, 0.45)[0] == pytest.approx(0.0, abs=1e-12)


def test_non_finite_state_stays_non_finite():
    eps, floored = mapping.phi_inv(float("nan"), -1.0, 1.0)
    assert math.isnan(eps) and not floored
    p = mapping.invert(np.array([np.nan, 0.0]), -1.0, 1.0, 0.0, 0.0)
    assert np.isnan(p.eps[0]) and np.isfinite(p.eps[1])


def test_logistic_is_stable_for_large_arguments():
    assert mapping.logistic(1000.0) == 1.0
    assert mapping.logistic(-1000.0) == 0.0
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        s = mapping.logistic(np.array([-1000.0, 0.0, 1000.0]))
    assert s.tolist() == [0.0, 0.5, 1.0]
    assert mapping.jac(800.0, 0.0, 1.0) >= 0.0
