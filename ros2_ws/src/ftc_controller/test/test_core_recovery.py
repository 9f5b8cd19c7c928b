"""The recovery law (core.recovery) offline on the paper's plant, from states far outside the bounds."""

from pathlib import Path

import numpy as np
import pytest

from arm_scenario.scenario import load_scenario
from ftc_controller.core.offline import plant_params, plant_period
from ftc_controller.core.recovery import RecoveryGains, recovery_torque, shrunk_bounds, torque_scale

SCENARIO = Path(__file__).resolve().parents[4] / "scenarios" / "paper.yaml"
LIMIT = np.array([60.0, 30.0])


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


def far_starts(sc):
    s = sc.signals.sample(1.0)
    lo, hi = s.pos_lo, s.pos_hi
    q = np.array([[hi[0] + 3.0, lo[1] - 2.0], [lo[0] - 2.5, hi[1] + 3.0], [hi[0] + 0.5, hi[1] + 0.5],
                  [lo[0] - 1.0, 0.0], [0.0, 0.0], [hi[0] + 4.0, lo[1] - 4.0], [0.0, hi[1] + 2.0],
                  [lo[0] - 3.0, lo[1] - 3.0]])
    dq = np.array([[10.0, -10.0], [-10.0, 10.0], [10.0, 10.0], [-10.0, -10.0], [10.0, -10.0],
                   [0.0, 0.0], [-10.0, 10.0], [3.0, -8.0]])
    return q, dq


def test_torque_scale_keeps_every_joint_inside_its_limit():
    g = np.array([[20.0, 5.0], [59.0, -29.0], [70.0, 0.0]])
    b = np.array([[100.0, -100.0], [10.0, -10.0], [1.0, 1.0]])
    s = torque_scale(g, b, LIMIT)
    tau = g + s[:, None] * b
    assert np.all(np.abs(tau[:2]) <= LIMIT + 1e-9)
    assert s[0] == pytest.approx(min(40.0 / 100.0, 35.0 / 100.0))
    assert s[2] == 0.0                                  # gravity alone beyond the limit: no push


def test_recovery_from_far_outside_returns_strictly_inside_within_limits(scenario):
    sc = scenario
    q, dq = far_starts(sc)
    B = q.shape[0]
    P = plant_params(sc.model)
    dt, sub = sc.dt, 2
    h = dt / sub
    t0, T = 1.0, 4000
    gains = RecoveryGains()
    d_all = np.asarray(sc.disturbance.value(t0 + np.arange(2 * sub * T + 1) * 0.5 * h))
    inside_at = np.full(B, np.nan)
    margin = 0.01
    checked = 0
    for k in range(T):
        t = t0 + k * dt
        s = sc.signals.sample(t)
        out = recovery_torque(q, dq, s, sc.model, LIMIT, gains)
        assert np.all(np.abs(out.tau) <= LIMIT + 1e-9)
        # never pushes a joint further out: the commanded acceleration points inward
        above_v, below_v = dq >= s.vel_hi, dq <= s.vel_lo
        above_p = (q >= s.pos_hi) & (dq >= 0)
        below_p = (q <= s.pos_lo) & (dq <= 0)
        # the documented exception: outside the position box and coming back along the braking curve
        plo, phi = shrunk_bounds(s.pos_lo, s.pos_hi, gains.margin)
        pos_out = (q > phi) | (q < plo)
        # between the bound and the box the velocity set-point stays inside the velocity bounds
        band = ((q > phi) & (q < s.pos_hi)) | ((q < plo) & (q > s.pos_lo))
        assert np.all((out.v_star[band] > s.vel_lo[np.nonzero(band)[1]])
                      & (out.v_star[band] < s.vel_hi[np.nonzero(band)[1]]))
        assert np.all(out.a_cmd[above_p] < 0) and np.all(out.a_cmd[below_p] > 0)
        assert np.all(out.a_cmd[above_v & ~pos_out] < 0) and np.all(out.a_cmd[below_v & ~pos_out] > 0)
        # the velocity set-point of a joint outside its position bound points inward
        assert np.all(out.v_star[q >= s.pos_hi] < 0) and np.all(out.v_star[q <= s.pos_lo] > 0)
        checked += int(np.sum(above_p | below_p | above_v | below_v))
        wp, wv = s.pos_hi - s.pos_lo, s.vel_hi - s.vel_lo
        ok = np.all((q > s.pos_lo + margin * wp) & (q < s.pos_hi - margin * wp)
                    & (dq > s.vel_lo + margin * wv) & (dq < s.vel_hi - margin * wv), axis=-1)
        inside_at = np.where(ok & np.isnan(inside_at), t, np.where(ok, inside_at, np.nan))
        q, dq = plant_period(P, q, dq, out.tau, d_all[2 * sub * k:2 * sub * (k + 1) + 1, None], h)
    assert checked > 1000                                # the sign checks ran on many outside states
    # every run back strictly inside with the margin, and stayed there to the end
    assert np.all(np.isfinite(inside_at)), inside_at
    assert np.all(inside_at - t0 < 3.9), inside_at - t0


def test_gains_checked():
    with pytest.raises(ValueError, match="recovery.kp"):
        RecoveryGains(kp=0.0)
    with pytest.raises(ValueError, match="recovery.margin"):
        RecoveryGains(margin=0.6)


def test_viability_of_a_start_near_a_bound(scenario):
    from ftc_controller.core.recovery import braking_decel, viable
    s = scenario.signals.sample(0.0)
    cap = braking_decel(scenario.model, LIMIT, [0.86, 0.64], kappa=1.0)
    assert cap[0] == pytest.approx(11.5, abs=0.5) and cap[1] > cap[0]
    near = np.array([[s.pos_hi[0] - 0.001, 0.0], [s.pos_hi[0] - 0.2, 0.0], [s.pos_hi[0] - 0.001, 0.0]])
    dq = np.array([[0.9, 0.0], [0.9, 0.0], [-0.3, 0.0]])
    assert viable(near, dq, s, cap).tolist() == [False, True, True]
