"""Eq. 6 disturbance observer (core.observer) and sig(x)^p."""

import math

import numpy as np
import pytest

from ftc_controller.core import observer


def test_sig_is_the_odd_real_power():
    assert observer.sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0)        # the real cube root
    assert observer.sig(0.0, 0.6) == 0.0
    x = np.array([-2.0, -0.5, 0.0, 0.5, 2.0])
    assert observer.sig(x, 0.6) == pytest.approx(np.sign(x) * np.abs(x) ** 0.6)
    big = np.linspace(-3, 3, 2001)                                       # the large-array branch
    assert observer.sig(big, 0.6) == pytest.approx(np.sign(big) * np.abs(big) ** 0.6, rel=1e-13, abs=1e-15)


def test_initial_xi_gives_the_requested_estimate():
    xi = observer.initial_xi(np.array([0.4, 0.5]), 10.0, np.array([1.0, -2.0]))
    assert observer.estimate(np.array([0.4, 0.5]), xi, 10.0) == pytest.approx([1.0, -2.0])


@pytest.mark.parametrize("D", [2.0, -0.7])
def test_observer_converges_on_a_constant_disturbance(D):
    # plant x2' = u(t) + D with W^T phi = 0 (so M^-1 tau = u): D_hat' = gamma (D - D_hat) - k1 sig(D_hat)^p.
    # Its rest point solves gamma (D - Dh) = k1 sig(Dh)^p: Dh = D - (k1/gamma) sig(Dh)^p, about 1 % off D
    # for k1 = 0.1, gamma = 10 (the leakage of the proof). Forward Euler, dt = 1 ms, 3 s (30 time constants).
    k1, gamma, p, dt = 0.1, 10.0, 0.6, 1e-3
    x2, xi = 0.3, 0.3                                     # xi(0) = x2(0): D_hat(0) = 0
    for k in range(3000):
        u = math.sin(2.0 * k * dt)
        D_hat = observer.estimate(x2, xi, gamma)
        xi = xi + dt * observer.xi_rate(0.0, u, D_hat, k1, gamma, p)
        x2 = x2 + dt * (u + D)
    D_hat = observer.estimate(x2, xi, gamma)
    rest = D
    for _ in range(50):                                   # fixed point of the rest condition
        rest = D - k1 / gamma * math.copysign(abs(rest) ** p, rest)
    assert D_hat == pytest.approx(rest, abs=1e-6)
    assert D_hat == pytest.approx(D, rel=0.02)
