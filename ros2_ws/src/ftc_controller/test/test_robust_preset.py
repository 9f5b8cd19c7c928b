"""The robust_1khz preset (issue 7) and the options it uses; the paper preset stays the printed law.

Targets of issue 7 (docs/robust_preset.md): on the paper's scenario at 1 kHz, with
lc = 0.5 m and lc = 1 m, no step on or outside the position, velocity or tracking
bound over the 20 s, IAE <= 0.10, ISE <= 0.012 (the paper's NPFTCSC: 0.368, 0.056),
CE <= 6.348 (the paper's NPFTCSC) at lc = 1 m.
"""

import math

import numpy as np
import pytest

from ftc_controller.core import discrete, law, presets, rbf
from arm_scenario import model
from ftc_controller.core.mapping import invert
from ftc_controller.core.offline import Batch, simulate
from arm_scenario.scenario import default_scenario_path, load_scenario

SCENARIO = load_scenario(default_scenario_path())
ARM = model.ArmModel()


def _metrics(res):
    return res.metrics[0] if isinstance(res.metrics, list) else res.metrics


@pytest.mark.parametrize("lc", [0.5, 1.0])
def test_robust_preset_keeps_every_bound_and_beats_the_targets_at_1khz(lc):
    m = _metrics(simulate(SCENARIO, lc=lc, preset="robust_1khz"))
    assert m["completed"] and m["steps"] == 20000
    assert m["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    # measured 0.0747 / 0.0743 (python -m studies.ablation --only robust_1khz); target 0.10
    assert m["IAE"] <= 0.10
    # measured 0.00715 / 0.00712; target 0.012
    assert m["ISE"] <= 0.012
    if lc == 1.0:
        assert m["CE"] <= 6.348           # measured 4.646; the paper's NPFTCSC 6.348
    # the law's own limit is the simulator's actuator limit: nothing left for the actuator to clip
    assert m["max_abs_tau"][0] <= 60.0 + 1e-9 and m["max_abs_tau"][1] <= 30.0 + 1e-9


def test_robust_preset_keeps_every_bound_with_a_step_of_delay():
    # 5 s cover the transient and the first pass near q1's lower bound (t ~ 4.7 s)
    m = _metrics(simulate(SCENARIO, lc=1.0, preset="robust_1khz", duration=5.0,
                          batch=Batch(size=1, delay_steps=1)))
    assert m["completed"]
    assert m["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    assert m["IAE"] <= 0.10               # measured 0.0723 over these 5 s


def test_paper_preset_is_the_printed_law_with_every_option_off():
    p = presets.preset("paper")
    assert p["gains"] == {"k1": 0.1, "k2": 5.0, "k3": 5.0, "k4": 2.0, "k5": 2.0, "k6": 2.0, "k7": 1.0,
                          "omega": 0.01, "gamma": 10.0, "p": 0.6, "eta": 10.0}   # Section 4 of the paper
    assert p["options"]["omega_rate"] == 0.0 and p["options"]["tau_limit"] == math.inf
    assert p["options"]["inv_je_max"] == math.inf and p["options"]["filter"] == "euler"


def _cfg(preset="paper", dt=1e-3, **options):
    return law.make_config(law="npftcsc", preset=preset, model=ARM, rbf=_layout(), signals=SCENARIO.signals,
                           dt=dt, options=options)


def _layout():
    return rbf.grid_layout(**SCENARIO.rbf)


def _plain_steps(q, dq, n_steps, dt=1e-3):
    """The paper's law (control_law.md eqs. 4-18), forward Euler, written out with numpy and no core.law."""
    g = presets.preset("paper")["gains"]
    lay = _layout()
    c, b = np.asarray(lay.centres), np.asarray(lay.widths)
    sig = lambda x: np.sign(x) * np.abs(x) ** g["p"]           # noqa: E731
    W = np.zeros((c.shape[0], 2))
    z1 = np.zeros(2)
    z2 = np.zeros(2)
    xi = np.array(dq, float)
    a_d = None
    taus = []
    for k in range(n_steps):
        t = k * dt
        s = SCENARIO.signals.sample(t)

        def m(x, lo, hi, dlo, dhi):
            eps = np.log((x - lo) / (hi - x))
            sg = 1 / (1 + np.exp(-eps))
            return eps, (hi - lo) * sg * (1 - sg), dlo + (dhi - dlo) * sg

        eps1, J1, P1 = m(q, s.pos_lo, s.pos_hi, s.pos_dlo, s.pos_dhi)
        epsr, J1r, P1r = m(s.yd, s.pos_lo, s.pos_hi, s.pos_dlo, s.pos_dhi)
        eps2, J2, P2 = m(dq, s.vel_lo, s.vel_hi, s.vel_dlo, s.vel_dhi)
        e1 = eps1 - epsr
        epse, Je, Pe = m(e1, s.trk_lo, s.trk_hi, s.trk_dlo, s.trk_dhi)
        epse_dot = ((dq - P1) / J1 - (s.yd_dot - P1r) / J1r - Pe) / Je
        a = -g["k2"] * epse - epse_dot + eps2
        if a_d is None:
            a_d = a.copy()
        phi = np.exp(-np.sum((np.r_[q, dq] - c) ** 2, axis=1) / b ** 2)
        Wphi = phi @ W
        D = g["gamma"] * (dq - xi)
        ad_dot = (a - a_d) / g["omega"]
        e2 = eps2 - a_d
        v1, v2 = epse - z1, e2 - z2
        u = -Wphi - D + P2 + J2 * (ad_dot - v1 - g["k4"] * e2)
        M = model.mass_matrix(ARM, np.asarray(q, float))
        tau = M @ u
        taus.append(tau)
        xi = xi + dt * (Wphi + u + D + g["k1"] / g["gamma"] * sig(D))
        z1 = z1 + dt * (-g["k2"] * z1 + z2 + (a_d - a) + g["k3"] * sig(v1))
        z2 = z2 + dt * (-g["k4"] * z2 + g["k5"] * sig(v2))
        a_d = a_d + dt * ad_dot
        W = W + dt * g["eta"] * (np.outer(phi, v2 / J2) - g["k6"] * W - g["k7"] * sig(W))
        q, dq = q + dt * dq, dq + dt * np.array([0.3, -0.2])   # any measured sequence will do
    return np.array(taus)


def test_paper_preset_first_steps_equal_a_plain_rederivation():
    q = np.array(SCENARIO.q0, float)
    dq = np.array(SCENARIO.dq0, float)
    want = _plain_steps(q, dq, 5)
    cfg = _cfg()
    st = law.init_state(0.0, q, dq, cfg)
    got = []
    for k in range(5):
        tau, st, _ = law.step(k * 1e-3, q, dq, st, cfg)
        got.append(tau)
        q, dq = q + 1e-3 * dq, dq + 1e-3 * np.array([0.3, -0.2])
    # same equations, different arithmetic order: agreement to rounding
    np.testing.assert_allclose(np.array(got), want, rtol=1e-9, atol=1e-9)


def test_filter_time_constant_keeps_the_sampled_mode_rate_within_kappa():
    rng = np.random.default_rng(3)
    J1, J2, inv_je = rng.uniform(0.01, 0.5, 100), rng.uniform(0.01, 0.5, 100), rng.uniform(0.5, 30, 100)
    dt, kappa, omega = 1e-3, 0.15, 0.01
    om = discrete.filter_time_constant(omega, J1, J2, inv_je, dt, kappa)
    rate = discrete.boundary_layer_rate(om, J1, J2, inv_je)
    assert np.all(om >= omega) and np.all(rate * dt <= kappa * (1 + 1e-12))
    stretched = om > omega
    assert np.allclose(rate[stretched] * dt, kappa)          # stretched just enough
    assert np.all(om[~stretched] == omega)
    # the paper's law at 1 kHz with the tracking bound at +-0.1 (Je = 0.05): lambda dt = 0.5/(0.25 0.05 0.01) 1e-3 = 4
    assert discrete.boundary_layer_rate(0.01, 0.25, 0.5, 1 / 0.05) * 1e-3 == pytest.approx(4.0)
    # floats in, float out (the single-run fast path)
    assert type(discrete.filter_time_constant(0.01, 0.25, 0.5, 20.0, 1e-3, 0.15)) is float


def _busy():
    q, dq = np.array([0.19, 0.16]), np.array([0.3, 0.55])     # inside every bound at t = 0.37
    cfg = _cfg()
    st = law.init_state(0.0, np.array(SCENARIO.q0, float), np.array(SCENARIO.dq0, float), cfg)
    st.a_d = st.a_d + np.array([0.04, -0.07])
    st.xi = st.xi + np.array([0.05, -0.02])
    return 0.37, q, dq, st


def test_law_advances_the_filter_with_the_stretched_time_constant():
    t, q, dq, st = _busy()
    kappa, dt = 0.15, 1e-3
    _, nxt, d = law.step(t, q, dq, st, _cfg(omega_rate=kappa))
    s = SCENARIO.signals.sample(t)
    J1 = invert(q, s.pos_lo, s.pos_hi, s.pos_dlo, s.pos_dhi).J
    J2 = invert(dq, s.vel_lo, s.vel_hi, s.vel_dlo, s.vel_dhi).J
    Je = invert(d["e1"], s.trk_lo, s.trk_hi, s.trk_dlo, s.trk_dhi).J
    om = np.maximum(0.01, J2 * dt / (kappa * J1 * Je))             # by hand, core.discrete's rule
    assert np.all(om > 0.01)                                        # this state does stretch it
    np.testing.assert_allclose(nxt.a_d, st.a_d + dt / om * (d["a"] - st.a_d), rtol=1e-12)
    # nothing else of the step changes: zeta1 sees the same a_d - a
    _, base, bd = law.step(t, q, dq, st, _cfg())
    np.testing.assert_allclose(nxt.zeta1, base.zeta1, rtol=1e-12)
    np.testing.assert_allclose(d["a"], bd["a"], rtol=1e-12)


@pytest.mark.parametrize("batched", [False, True])
def test_tau_limit_clips_and_the_observer_integrates_the_clipped_torque(batched):
    t, q, dq, st = _busy()
    cfg = _cfg(tau_limit=[1.0, 0.5])
    free_tau, free, fd = law.step(t, q, dq, st, _cfg())
    assert abs(free_tau[0]) > 1.0 and abs(free_tau[1]) > 0.5       # the state asks for more
    if batched:
        st2 = law.ControllerState(*(np.stack([getattr(st, f)] * 3) for f in ("W_hat", "xi", "zeta1", "zeta2",
                                                                             "a_d")))
        tau, nxt, d = law.step(t, np.stack([q] * 3), np.stack([dq] * 3), st2, cfg)
        tau, xi_n = tau[1], nxt.xi[1]
    else:
        tau, nxt, d = law.step(t, q, dq, st, cfg)
        xi_n = nxt.xi
    np.testing.assert_allclose(tau, np.clip(free_tau, [-1.0, -0.5], [1.0, 0.5]), rtol=1e-12)
    M = model.mass_matrix(ARM, q)
    g = presets.preset("paper")["gains"]
    D = fd["D_hat"]
    want = st.xi + 1e-3 * (fd["Wphi"] + np.linalg.solve(M, tau) + D
                           + g["k1"] / g["gamma"] * np.sign(D) * np.abs(D) ** g["p"])   # eq. 6
    np.testing.assert_allclose(xi_n, want, rtol=1e-10)
    np.testing.assert_allclose(free.zeta2, nxt.zeta2 if not batched else nxt.zeta2[1], rtol=1e-12)


@pytest.mark.parametrize("options, key", [
    ({"omega_rate": -0.1}, "options.omega_rate"),
    ({"omega_rate": math.nan}, "options.omega_rate"),
    ({"tau_limit": 0.0}, "options.tau_limit"),
    ({"tau_limit": [60.0, 30.0, 1.0]}, "options.tau_limit"),
    ({"tau_limit": "big"}, "options.tau_limit"),
])
def test_new_options_reject_bad_values_naming_the_key(options, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        _cfg(**options)


def test_saturate_is_a_plain_clip_and_inverts_m():
    M = model.mass_matrix(ARM, np.array([0.1, 0.4]))
    (s1, s2), minv, clipped = discrete.saturate([70.0, -3.0], (60.0, 30.0), M)
    assert (s1, s2) == (60.0, -3.0) and clipped.tolist() == [True, False]
    np.testing.assert_allclose(minv, np.linalg.solve(M, [60.0, -3.0]), rtol=1e-12)
    (s1, s2), _, clipped = discrete.saturate([1.0, 2.0], (math.inf, math.inf), M)
    assert (s1, s2) == (1.0, 2.0) and not clipped.any()


def test_elapsed_dt_integrates_the_observer_over_the_interval_that_elapsed():
    q, dq = np.array(SCENARIO.q0, float), np.array(SCENARIO.dq0, float)
    cfg = _cfg(elapsed_dt=True)
    s0 = law.init_state(0.0, q, dq, cfg)
    _, s1, d1 = law.step(0.0, q, dq, s0, cfg)
    assert s1.t == 0.0
    # xi_rate is eq. 6's right-hand side of that step
    g = presets.preset("paper")["gains"]
    M = model.mass_matrix(ARM, q)
    D = d1["D_hat"]
    rate = d1["Wphi"] + np.linalg.solve(M, d1["tau_cmd"]) + D + g["k1"] / g["gamma"] * np.sign(D) * np.abs(D) ** g["p"]
    np.testing.assert_allclose(s1.xi_rate, rate, rtol=1e-9)
    # the next answered measurement comes 3 periods later (two JointStates went unanswered)
    dq3 = dq + 0.003 * np.array([-5.0, 2.0])
    _, _, d_gap = law.step(0.003, q, dq3, s1, cfg)
    ref = s1.copy()
    ref.xi = s1.xi + 0.002 * s1.xi_rate          # xi Euler-integrated over the 3 ms, not 1 ms
    _, _, d_ref = law.step(0.003, q, dq3, ref, _cfg())
    np.testing.assert_allclose(d_gap["D_hat"], d_ref["D_hat"], rtol=1e-12)
    # without the option the observer integrates one period whatever the stamps say
    _, plain1, _ = law.step(0.0, q, dq, s0, _cfg())
    assert plain1.t is None
    _, _, d_plain = law.step(0.003, q, dq3, plain1, _cfg())
    assert not np.allclose(d_plain["D_hat"], d_gap["D_hat"])
    # a stall longer than MAX_GAP_S counts as MAX_GAP_S
    assert np.allclose(discrete.elapsed_correction(np.zeros(2), np.ones(2), 5.0, 1e-3),
                       discrete.MAX_GAP_S - 1e-3)
