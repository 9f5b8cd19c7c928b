"""The law (core.law): one step against an independent plain-Python re-derivation, batches, errors."""

import math

import numpy as np
import pytest

from ftc_controller.core import law, rbf
from arm_scenario import model
from arm_scenario.scenario import default_scenario_path, load_scenario
from ftc_msgs_py.layouts import DIAGNOSTIC_FIELDS

# the paper's signals, 81-neuron layout and arm (Section 4), from the project's one copy of them
PAPER_SCENARIO = load_scenario(default_scenario_path())      # scenarios/paper.yaml
SIGNALS = PAPER_SCENARIO.signals
LAYOUT = rbf.grid_layout(**PAPER_SCENARIO.rbf)
ARM = PAPER_SCENARIO.model
PAPER = dict(k1=0.1, k2=5.0, k3=5.0, k4=2.0, k5=2.0, k6=2.0, k7=1.0, omega=0.01, gamma=10.0, p=0.6, eta=10.0)


def config(law_name="npftcsc", gains=None, dt=1e-3, **kw):
    return law.make_config(law=law_name, preset="paper", gains=gains or {}, model=ARM, rbf=LAYOUT,
                           signals=SIGNALS, dt=dt, **kw)


# ---------------------------------------------------------------- the independent re-derivation

def _paper_sample(t):
    """The scenario's time functions at t, by hand (control_law.md sections 1-2)."""
    he, dhe = 2.4 * math.exp(-5 * t) + 0.1, -12.0 * math.exp(-5 * t)
    one = dict(yd=0.5 * math.sin(t), yd_dot=0.5 * math.cos(t),
               pos_lo=-0.55 + 0.1 * math.sin(5 * t), pos_hi=0.45 + 0.1 * math.sin(t),
               pos_dlo=0.5 * math.cos(5 * t), pos_dhi=0.1 * math.cos(t),
               vel_lo=-1 + 0.5 * math.cos(0.5 * t), vel_hi=1 - 0.5 * math.sin(0.5 * t),
               vel_dlo=-0.25 * math.sin(0.5 * t), vel_dhi=-0.25 * math.cos(0.5 * t),
               trk_lo=-he, trk_hi=he, trk_dlo=-dhe, trk_dhi=dhe)
    return {k: [v, v] for k, v in one.items()}


def _map(x, lo, hi, dlo, dhi):
    """Eq. 7: eps = ln((x - lo)/(hi - x)), J = (hi - lo) s (1 - s), Phi_t = lo' + (hi' - lo') s."""
    eps = math.log((x - lo) / (hi - x))
    s = 1.0 / (1.0 + math.exp(-eps))
    return eps, (hi - lo) * s * (1 - s), dlo + (dhi - dlo) * s


def reference_step(t, q, dq, W, xi, z1, z2, ad, g, ftc, dt):
    """Eqs. 4, 6-18 of the paper as decoded in control_law.md, written out joint by joint."""
    S = _paper_sample(t)
    sig = lambda x: math.copysign(abs(x) ** g["p"], x)  # noqa: E731
    Z = list(q) + list(dq)
    phi = [math.exp(-sum((Z[k] - c[k]) ** 2 for k in range(4)) / b ** 2)
           for c, b in zip(LAYOUT.centres.tolist(), LAYOUT.widths.tolist())]
    out = {name: [0.0, 0.0] for name in ("eps1", "eps_r", "e1", "eps_e", "eps2", "e2", "v1", "v2", "a",
                                         "D_hat", "Wphi", "u", "xi", "zeta1", "zeta2", "a_d", "J2")}
    for i in range(2):
        eps1, J1, P1t = _map(q[i], S["pos_lo"][i], S["pos_hi"][i], S["pos_dlo"][i], S["pos_dhi"][i])
        epsr, J1r, P1tr = _map(S["yd"][i], S["pos_lo"][i], S["pos_hi"][i], S["pos_dlo"][i], S["pos_dhi"][i])
        eps2, J2, P2t = _map(dq[i], S["vel_lo"][i], S["vel_hi"][i], S["vel_dlo"][i], S["vel_dhi"][i])
        eps1_dot = (dq[i] - P1t) / J1                                   # eq. 8
        epsr_dot = (S["yd_dot"][i] - P1tr) / J1r
        e1 = eps1 - epsr                                                # eq. 9
        if ftc:
            eps_e, Je, Pet = _map(e1, S["trk_lo"][i], S["trk_hi"][i], S["trk_dlo"][i], S["trk_dhi"][i])
            eps_e_dot = (eps1_dot - epsr_dot - Pet) / Je
        else:                                                           # NPCSC: identity tracking map
            eps_e, eps_e_dot = e1, eps1_dot - epsr_dot
        a = -g["k2"] * eps_e - eps_e_dot + eps2                         # eq. 16
        ad_dot = (a - ad[i]) / g["omega"]                               # eq. 15
        e2 = eps2 - ad[i]                                               # eq. 10
        v1, v2 = eps_e - z1[i], e2 - z2[i]                              # eqs. 11-12
        D = g["gamma"] * (dq[i] - xi[i]) if ftc else 0.0                # eq. 6
        Wphi = sum(W[j][i] * phi[j] for j in range(len(phi)))          # eq. 4
        u = -Wphi - D + P2t + J2 * (ad_dot - v1 - g["k4"] * e2)        # eq. 17, tau = M u
        vals = dict(eps1=eps1, eps_r=epsr, e1=e1, eps_e=eps_e, eps2=eps2, e2=e2, v1=v1, v2=v2, a=a,
                    D_hat=D, Wphi=Wphi, u=u, J2=J2,
                    zeta1=z1[i] + dt * (-g["k2"] * z1[i] + z2[i] + (ad[i] - a) + g["k3"] * sig(v1)),
                    zeta2=z2[i] + dt * (-g["k4"] * z2[i] + g["k5"] * sig(v2)),
                    a_d=ad[i] + dt * ad_dot,
                    xi=xi[i] + dt * (Wphi + u + D + g["k1"] / g["gamma"] * sig(D)) if ftc else xi[i])
        for k, v in vals.items():
            out[k][i] = v
    # M(q) with p1..p5 from the masses and lengths (Section 4), I = m l^2 / 4
    m1, m2, l1, l2, lc1, lc2, grav = 2.3, 0.8, 1.0, 1.0, 0.5, 0.5, 9.81
    p1 = m1 * lc1 ** 2 + m2 * l1 ** 2 + m1 * l1 ** 2 / 4
    p2 = m2 * lc2 ** 2 + m2 * l2 ** 2 / 4
    p3 = m2 * l1 * lc2
    M = [[p1 + p2 + 2 * p3 * math.cos(q[1]), p2 + p3 * math.cos(q[1])], [p2 + p3 * math.cos(q[1]), p2]]
    tau = [M[0][0] * out["u"][0] + M[0][1] * out["u"][1], M[1][0] * out["u"][0] + M[1][1] * out["u"][1]]
    W_next = [[W[j][i] + dt * g["eta"] * (out["v2"][i] / out["J2"][i] * phi[j] - g["k6"] * W[j][i]
                                          - g["k7"] * math.copysign(abs(W[j][i]) ** g["p"], W[j][i]))
               for i in range(2)] for j in range(len(phi))]
    return tau, W_next, out


@pytest.fixture
def busy_state():
    """A state inside every bound at t = 0.3 s with every estimate non-zero."""
    rng = np.random.default_rng(7)
    q, dq = np.array([0.12, 0.05]), np.array([0.35, 0.2])
    st = law.ControllerState(W_hat=rng.normal(0, 0.3, (LAYOUT.size, 2)), xi=dq + np.array([0.05, -0.08]),
                             zeta1=np.array([0.02, -0.03]), zeta2=np.array([-0.1, 0.04]),
                             a_d=np.array([0.4, -0.2]))
    return 0.3, q, dq, st


@pytest.mark.parametrize("law_name", ["npftcsc", "npcsc"])
def test_one_step_matches_independent_rederivation(busy_state, law_name):
    t, q, dq, st = busy_state
    cfg = config(law_name)
    tau, nxt, diag = law.step(t, q, dq, st, cfg)
    g = dict(PAPER)
    if law_name == "npcsc":                       # control_law.md section 6
        g.update(k1=0.0, k3=0.0, k5=0.0, k7=0.0)
    ref_tau, ref_W, ref = reference_step(t, q.tolist(), dq.tolist(), st.W_hat.tolist(), st.xi.tolist(),
                                         st.zeta1.tolist(), st.zeta2.tolist(), st.a_d.tolist(), g,
                                         law_name == "npftcsc", 1e-3)
    # the two agree to rounding: 1e-9 relative covers the margins-vs-logistic and expanded-square forms
    assert tau == pytest.approx(ref_tau, rel=1e-9)
    assert nxt.W_hat == pytest.approx(np.array(ref_W), rel=1e-9, abs=1e-12)
    for name in ("xi", "zeta1", "zeta2", "a_d"):
        assert getattr(nxt, name) == pytest.approx(ref[name], rel=1e-9, abs=1e-12), name
    for name in ("eps1", "eps_r", "e1", "eps_e", "eps2", "e2", "v1", "v2", "a", "D_hat", "Wphi"):
        assert diag[name] == pytest.approx(ref[name], rel=1e-9, abs=1e-12), name
    assert diag["tau_cmd"] == pytest.approx(ref_tau, rel=1e-9)
    assert diag["floored"] is False
    if law_name == "npcsc":
        assert np.all(diag["D_hat"] == 0.0)
        assert diag["eps_e"] == pytest.approx(diag["e1"])


def test_npcsc_zeroes_the_finite_time_and_observer_gains():
    cfg = config("npcsc", gains={"k3": 7.0})
    assert [cfg.gains[k] for k in ("k1", "k3", "k5", "k7")] == [0.0] * 4
    assert cfg.gains["k2"] == 5.0 and cfg.gains["gamma"] == 10.0


def test_first_step_from_paper_initial_state_by_hand():
    # t = 0, q = [0.2, 0.1], dq = [0.4, 0.5]; W = 0, zeta = 0, xi = dq (D_hat = 0), a_d = a(0) (a_d' = 0)
    cfg = config()
    q, dq = np.array([0.2, 0.1]), np.array([0.4, 0.5])
    st = law.init_state(0.0, q, dq, cfg)
    assert np.all(st.W_hat == 0) and np.all(st.zeta1 == 0) and np.all(st.zeta2 == 0)
    assert st.xi.tolist() == [0.4, 0.5]
    tau, nxt, d = law.step(0.0, q, dq, st, cfg)
    assert d["a_d"] == pytest.approx(d["a"])
    # joint 2, velocity map at t = 0: lo = -0.5, hi = 1: eps2 = ln(1.0 / 0.5) = ln 2; e2 = eps2 - a_d
    assert d["eps2"][1] == pytest.approx(math.log(2.0))
    # position map at t = 0: lo = -0.55, hi = 0.45: eps1 = ln(0.75 / 0.25) = ln 3 (q1 = 0.2);
    # the reference y_d(0) = 0: eps_r = ln(0.55 / 0.45)
    assert d["eps1"][0] == pytest.approx(math.log(3.0))
    assert d["eps_r"][0] == pytest.approx(math.log(0.55 / 0.45))
    # with a_d' = 0, v1 = eps_e, e2 = v2 = eps2 - a: u = Phi2_t + J2 (-eps_e - k4 (eps2 - a)), tau = M u
    # velocity bounds at t = 0: lo = -0.5, hi = 1, lo' = 0, hi' = -0.25; s = (x - lo) / (hi - lo)
    # joint 2 (dq = 0.5): s = 2/3, J2 = 1.5 (2/3)(1/3) = 1/3, Phi2_t = -0.25 (2/3) = -1/6
    u2 = -1.0 / 6.0 + (1.0 / 3.0) * (-d["eps_e"][1] - 2.0 * (math.log(2.0) - d["a"][1]))
    # joint 1 (dq = 0.4): s = 0.6, J2 = 1.5 (0.6)(0.4) = 0.36, Phi2_t = -0.25 (0.6) = -0.15
    u1 = -0.15 + 0.36 * (-d["eps_e"][0] - 2.0 * (d["eps2"][0] - d["a"][0]))
    M = model.mass_matrix(ARM, q)
    assert tau == pytest.approx(M @ np.array([u1, u2]), rel=1e-12)


def test_batch_step_equals_loop_of_single_steps(busy_state):
    t, q0, dq0, st0 = busy_state
    B = 4
    rng = np.random.default_rng(3)
    q = q0 + rng.normal(0, 0.02, (B, 2))
    dq = dq0 + rng.normal(0, 0.05, (B, 2))
    k2 = np.array([5.0, 3.0, 8.0, 1.0])
    W = st0.W_hat + rng.normal(0, 0.1, (B,) + st0.W_hat.shape)
    batch_state = law.ControllerState(W, np.tile(st0.xi, (B, 1)), np.tile(st0.zeta1, (B, 1)),
                                      np.tile(st0.zeta2, (B, 1)), np.tile(st0.a_d, (B, 1)))
    tau_b, nxt_b, diag_b = law.step(t, q, dq, batch_state, config(gains={"k2": k2}))
    for b in range(B):
        st = law.ControllerState(W[b], st0.xi, st0.zeta1, st0.zeta2, st0.a_d)
        tau, nxt, diag = law.step(t, q[b], dq[b], st, config(gains={"k2": float(k2[b])}))
        assert tau_b[b] == pytest.approx(tau, rel=1e-12, abs=1e-12)
        for name in ("W_hat", "xi", "zeta1", "zeta2", "a_d"):
            assert getattr(nxt_b, name)[b] == pytest.approx(getattr(nxt, name), rel=1e-12, abs=1e-14)
        for name in law.DIAG_JOINT_FIELDS:
            got = np.broadcast_to(diag_b[name], (B, 2))[b]
            assert got == pytest.approx(diag[name], rel=1e-12, abs=1e-13), name
        assert diag_b["w_norm"][b] == pytest.approx(diag["w_norm"])
        assert bool(diag_b["floored"][b]) == diag["floored"]


def test_state_on_velocity_bound_is_floored_and_finite():
    cfg = config()
    q = np.array([0.0, 0.0])
    dq = np.array([-0.5, 0.3])                      # vel_lo(0) = -1 + 0.5 = -0.5: on the bound
    st = law.init_state(0.0, q, dq, cfg)
    tau, nxt, d = law.step(0.0, q, dq, st, cfg)
    assert d["floored"] is True
    assert np.all(np.isfinite(tau))
    # the floor is 1e-9 of the width 1.5: eps2 = ln(1.5e-9 / (1.5 - 1.5e-9)) ~ -20.7
    assert d["eps2"][0] == pytest.approx(math.log(1e-9), abs=1e-6)
    _, _, db = law.step(0.0, np.stack([q, q]), np.stack([dq, [0.1, 0.1]]),
                        law.init_state(0.0, np.stack([q, q]), np.stack([dq, [0.1, 0.1]]), cfg), cfg)
    assert db["floored"].tolist() == [True, False]


def test_non_finite_measurement_gives_non_finite_torque_without_raising():
    cfg = config()
    q, dq = np.array([0.1, 0.1]), np.array([0.1, 0.1])
    st = law.init_state(0.0, q, dq, cfg)
    tau, _, _ = law.step(0.0, np.array([np.inf, 0.1]), dq, st, cfg)
    assert not np.all(np.isfinite(tau))


def test_options_change_only_what_they_name(busy_state):
    t, q, dq, st = busy_state
    base_tau, base, bd = law.step(t, q, dq, st, config())
    ex_tau, ex, ed = law.step(t, q, dq, st, config(options={"filter": "exact"}))
    # exact filter: a_d+ = a + (a_d - a) exp(-dt/omega) = a_d + (a - a_d)(1 - e^-0.1)
    assert ex.a_d == pytest.approx(st.a_d + (bd["a"] - st.a_d) * (1 - math.exp(-0.1)), rel=1e-12)
    assert not np.allclose(ex_tau, base_tau)
    assert ex.zeta2 == pytest.approx(base.zeta2)
    cap_tau, _, cd = law.step(t, q, dq, st, config(options={"inv_je_max": 1e-3}))
    assert cd["eps_e"] == pytest.approx(bd["eps_e"]) and not np.allclose(cd["a"], bd["a"])
    cfg = config(options={"d_hat0": [0.5, -1.0]})
    s0 = law.init_state(0.0, q, dq, cfg)
    _, _, d0 = law.step(0.0, q, dq, s0, cfg)
    assert d0["D_hat"] == pytest.approx([0.5, -1.0])        # D_hat = gamma (dq - xi)
    plain_tau, _, pd = law.step(t, q, dq, st, config(options={"tracking_map": False}))
    assert pd["eps_e"] == pytest.approx(pd["e1"]) and pd["D_hat"] == pytest.approx(bd["D_hat"])
    assert config().options == {"filter": "euler", "inv_je_max": math.inf, "d_hat0": 0.0,
                                "tracking_map": True, "omega_rate": 0.0, "tau_limit": (math.inf, math.inf),
                                "elapsed_dt": False, "applied_torque": False,
                                "margin_floor": 1e-9}


@pytest.mark.parametrize("kwargs, key", [
    ({"gains": {"k9": 1.0}}, "gains.k9"),
    ({"gains": {"gamma": 0.0}}, "gains.gamma"),
    ({"gains": {"k2": -1.0}}, "gains.k2"),
    ({"gains": {"p": 1.5}}, "gains.p"),
    ({"options": {"filter": "rk4"}}, "options.filter"),
    ({"options": {"bogus": 1}}, "options.bogus"),
    ({"options": {"tracking_map": "yes"}}, "options.tracking_map"),
    ({"options": {"applied_torque": 2}}, "options.applied_torque"),
    ({"law_name": "pid"}, "law"),
    ({"dt": 0.0}, "dt"),
])
def test_make_config_rejects_bad_values_naming_the_key(kwargs, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        config(**kwargs)


def test_diag_keys_are_diagnostic_fields():
    names = {name for name, _, _ in DIAGNOSTIC_FIELDS}
    cfg = config()
    st = law.init_state(0.0, np.array([0.2, 0.1]), np.array([0.4, 0.5]), cfg)
    _, _, d = law.step(0.0, np.array([0.2, 0.1]), np.array([0.4, 0.5]), st, cfg)
    assert set(d) - {"floored"} <= names
    assert set(law.DIAG_JOINT_FIELDS) <= names
    assert set(law.SAMPLE_FIELDS) == set(SIGNALS.sample(0.0).as_dict())


def test_step_writes_diagnostics_into_out(busy_state):
    t, q, dq, st = busy_state
    out = np.zeros((len(law.DIAG_JOINT_FIELDS), 2))
    _, _, d = law.step(t, q, dq, st, config(), out=out)
    assert out[law.DIAG_JOINT_FIELDS.index("e1")] == pytest.approx(d["e1"])
    assert np.shares_memory(d["tau_cmd"], out)
