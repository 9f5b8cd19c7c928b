"""The law's one step path gives the same numbers however its element-wise part is evaluated.

``core.law.step`` evaluates :func:`~ftc_controller.core.law.joint_law`
(eqs. 6-17 per joint) joint by joint in Python floats for one run with
float gains (the node's path) and once on ``(..., n)`` arrays otherwise;
a batch of one (``q`` of shape ``(1, 2)``) forces the arrays on the same
numbers, and a batch of ``B`` runs with per-run gains must equal ``B``
single runs. Torques, next states and diagnostics must agree (to 1e-12:
the evaluations differ only in rounding, e.g. ``|x|**p`` against
``exp(p ln|x|)`` on large arrays) for every preset and option that changes
the step, over many steps along a busy trajectory.
"""

import math

import numpy as np
import pytest

from ftc_controller.core import law, rbf
from arm_scenario import model
from arm_scenario.scenario import default_scenario_path, load_scenario
from arm_scenario.signals import SampleRow

# the paper's signals, 81-neuron layout and arm (Section 4), from the project's one copy of them
PAPER_SCENARIO = load_scenario(default_scenario_path())      # scenarios/paper.yaml
SIGNALS = PAPER_SCENARIO.signals
LAYOUT = rbf.grid_layout(**PAPER_SCENARIO.rbf)
ARM = PAPER_SCENARIO.model

CASES = {
    "paper": dict(preset="paper"),
    "robust_1khz": dict(preset="robust_1khz"),
    "npcsc": dict(preset="paper", law="npcsc"),
    # small torque limit: the law's own clipping and the observer's fix are exercised
    "clipped": dict(preset="robust_1khz", options={"tau_limit": [2.0, 1.0]}),
    "exact_filter": dict(preset="paper", options={"filter": "exact", "tracking_map": False}),
    # the observer re-integrated with a reported torque that differs from the law's
    "applied": dict(preset="robust_1khz", options={"applied_torque": True}),
}


def _config(case):
    kw = dict(CASES[case])
    return law.make_config(law=kw.pop("law", "npftcsc"), model=ARM, rbf=LAYOUT, signals=SIGNALS,
                           dt=1e-3, **kw)


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
    assert np.max(np.abs(a - b)) <= 1e-12 * scale, what


@pytest.mark.parametrize("case", sorted(CASES))
def test_single_path_equals_array_path_over_a_trajectory(case):
    cfg = _config(case)
    rng = np.random.default_rng(11)
    t = 0.3
    q = np.array([0.5 * math.sin(t) + 0.01, 0.5 * math.sin(t) - 0.02])
    dq = np.array([0.2, -0.1])
    single = law.init_state(t, q, dq, cfg)
    batch = law.init_state(t, q[None], dq[None], cfg)
    clipped = 0
    for k in range(200):
        # uneven stamps (elapsed_dt), a wandering state well inside the bounds
        t += 1e-3 * (1.0 + (0.5 if k % 7 == 3 else 0.0))
        q = np.clip(q + rng.normal(0, 2e-3, 2), -0.3, 0.3)
        dq = np.clip(dq + rng.normal(0, 2e-2, 2), -0.4, 0.4)
        row = SIGNALS.sample_row(t)
        # a reported torque: the last one, off by a little (a late command, the actuator's limit)
        applied = None if single.tau_prev is None else single.tau_prev + rng.normal(0, 0.5, 2)
        tau_s, single_n, d_s = law.step(t, q.tolist(), dq.tolist(), single, cfg, sample=row,
                                        applied=None if applied is None else applied.tolist())
        tau_b, batch_n, d_b = law.step(t, q[None], dq[None], batch, cfg, sample=SIGNALS.sample(t),
                                       applied=None if applied is None else applied[None])
        # both evaluations ran: per joint in floats (a bool), on the arrays (one per run)
        assert type(d_s["floored"]) is bool and isinstance(d_b["floored"], np.ndarray)
        _close(tau_s, tau_b[0], f"tau at step {k}")
        for name in ("W_hat", "xi", "zeta1", "zeta2", "a_d"):
            _close(getattr(single_n, name), getattr(batch_n, name)[0], f"{name} at step {k}")
        if cfg.options["elapsed_dt"]:
            assert single_n.t == batch_n.t == t
            _close(single_n.xi_rate, batch_n.xi_rate[0], f"xi_rate at step {k}")
        if cfg.options["applied_torque"]:
            _close(single_n.tau_prev, batch_n.tau_prev[0], f"tau_prev at step {k}")
            _close(single_n.m_prev, batch_n.m_prev[0], f"m_prev at step {k}")
        else:
            assert single_n.tau_prev is None and batch_n.tau_prev is None
        for name in law.DIAG_JOINT_FIELDS:
            _close(d_s[name], np.broadcast_to(d_b[name], (1, 2))[0], f"diag {name} at step {k}")
        _close(d_s["w_norm"], d_b["w_norm"][0], f"w_norm at step {k}")
        assert bool(d_s["floored"]) == bool(d_b["floored"][0])
        limit = cfg.options["tau_limit"]
        clipped += any(abs(x) >= lim for x, lim in zip(tau_s.tolist(), limit))
        single, batch = single_n, batch_n
    if case == "clipped":
        assert clipped > 0, "the small limit never clipped: the case tests nothing"


def test_non_finite_measurement_takes_the_array_path():
    cfg = _config("robust_1khz")
    st = law.init_state(0.1, np.array([0.1, 0.0]), np.array([0.0, 0.0]), cfg)
    tau, _, d = law.step(0.101, [math.nan, 0.0], [0.0, 0.0], st, cfg, sample=SIGNALS.sample_row(0.101))
    assert not np.all(np.isfinite(tau))
    assert type(d["floored"]) is not bool          # numpy made inf/nan of it, no float exception


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_batch_with_per_run_gains_equals_single_runs_over_a_trajectory(case):
    k2 = np.array([4.0, 5.0, 6.5])
    eta = np.array([10.0, 3.0, 20.0])
    B = k2.shape[0]
    cfg_b = law.make_config(law=CASES[case].get("law", "npftcsc"), model=ARM, rbf=LAYOUT, signals=SIGNALS,
                            dt=1e-3, preset=CASES[case]["preset"], options=CASES[case].get("options"),
                            gains={"k2": k2, "eta": eta})
    cfg_s = [law.make_config(law=CASES[case].get("law", "npftcsc"), model=ARM, rbf=LAYOUT, signals=SIGNALS,
                             dt=1e-3, preset=CASES[case]["preset"], options=CASES[case].get("options"),
                             gains={"k2": float(k2[b]), "eta": float(eta[b])}) for b in range(B)]
    rng = np.random.default_rng(5)
    t = 0.3
    q = np.array([[0.1, 0.05], [0.12, 0.02], [0.09, 0.07]])
    dq = np.array([[0.2, -0.1], [0.1, 0.0], [0.25, -0.2]])
    batch = law.init_state(t, q, dq, cfg_b)
    singles = [law.init_state(t, q[b], dq[b], cfg_s[b]) for b in range(B)]
    for k in range(100):
        t += 1e-3 * (1.0 + (0.5 if k % 5 == 2 else 0.0))
        q = np.clip(q + rng.normal(0, 2e-3, q.shape), -0.3, 0.3)
        dq = np.clip(dq + rng.normal(0, 2e-2, dq.shape), -0.4, 0.4)
        applied = None if batch.tau_prev is None else batch.tau_prev + rng.normal(0, 0.5, q.shape)
        tau_b, batch, d_b = law.step(t, q, dq, batch, cfg_b, applied=applied)
        for b in range(B):
            tau_s, singles[b], d_s = law.step(t, q[b].tolist(), dq[b].tolist(), singles[b], cfg_s[b],
                                              sample=SIGNALS.sample_row(t),
                                              applied=None if applied is None else applied[b].tolist())
            assert type(d_s["floored"]) is bool
            _close(tau_s, tau_b[b], f"tau of run {b} at step {k}")
            for name in ("W_hat", "xi", "zeta1", "zeta2", "a_d"):
                _close(getattr(singles[b], name), getattr(batch, name)[b], f"{name} of run {b} at step {k}")
            for name in law.DIAG_JOINT_FIELDS:
                _close(d_s[name], np.broadcast_to(d_b[name], (B, 2))[b], f"diag {name} of run {b} at step {k}")
            _close(d_s["w_norm"], d_b["w_norm"][b], f"w_norm of run {b} at step {k}")
            assert d_s["floored"] == bool(d_b["floored"][b])


def test_step_diag_is_a_read_only_mapping_of_the_block():
    cfg = _config("paper")
    st = law.init_state(0.0, np.array([0.2, 0.1]), np.array([0.4, 0.5]), cfg)
    out = np.zeros((len(law.DIAG_JOINT_FIELDS), 2))
    _, _, d = law.step(0.0, [0.2, 0.1], [0.4, 0.5], st, cfg, out=out)
    assert list(d) == list(law.DIAG_JOINT_FIELDS) + ["w_norm", "t", "floored"]
    assert len(d) == len(list(d))
    assert np.shares_memory(d["eps1"], out) and d["q"].tolist() == [0.2, 0.1]
    assert d["t"] == 0.0 and d["w_norm"] == 0.0 and d["floored"] is False
    with pytest.raises(KeyError):
        d["nope"]
    with pytest.raises(TypeError):
        d["q"] = 1.0


def test_sample_row_equals_sample():
    for t in (0.0, 0.37, 12.5):
        row = SIGNALS.sample_row(t)
        s = SIGNALS.sample(t)
        for k, name in enumerate(law.SAMPLE_FIELDS):
            assert list(row.columns[k]) == getattr(s, name).tolist() == list(getattr(row, name))
            assert [row.joints[i][k] for i in range(2)] == getattr(s, name).tolist()
    built = SampleRow([list(c) for c in SIGNALS.sample_row(0.2).columns])
    assert built.joints == SIGNALS.sample_row(0.2).joints


def _two_steps(cfg, applied):
    t0, q, dq = 0.5, [0.25, 0.2], [0.3, -0.2]
    st = law.init_state(t0, np.array(q), np.array(dq), cfg)
    tau0, st1, _ = law.step(t0, q, dq, st, cfg, sample=SIGNALS.sample_row(t0))
    t1 = t0 + 2e-3      # a late state: 2 ms since the last, the effort reports the last 1 ms step
    q1, dq1 = [0.2503, 0.1998], [0.31, -0.21]
    reported = None if applied is None else applied(tau0.tolist())
    tau1, st2, d = law.step(t1, q1, dq1, st1, cfg, sample=SIGNALS.sample_row(t1), applied=reported)
    return st1, st2, d, tau0


def test_applied_torque_equal_to_the_laws_changes_nothing():
    on = _config("applied")
    off = law.make_config(preset="robust_1khz", model=ARM, rbf=LAYOUT, signals=SIGNALS, dt=1e-3)
    _, st_on, d_on, _ = _two_steps(on, lambda tau: list(tau))
    _, st_off, d_off, _ = _two_steps(off, None)
    assert st_on.xi.tolist() == st_off.xi.tolist()            # exactly: the same doubles
    assert d_on["D_hat"].tolist() == d_off["D_hat"].tolist()


def test_applied_torque_moves_the_observer_by_h_minv_of_the_difference():
    cfg = _config("applied")
    delta = [-4.0, 1.5]                      # N m: e.g. the actuator clipped, or the old command acted
    st1, st2_same, d_same, _ = _two_steps(cfg, lambda tau: list(tau))
    _, st2, d, _ = _two_steps(cfg, lambda tau: [tau[0] + delta[0], tau[1] + delta[1]])
    (m11, m12), (_, m22) = st1.m_prev.tolist()
    assert [m11, m12, m22] == pytest.approx(
        model.mass_matrix(ARM, np.array([0.25, 0.2])).ravel()[[0, 1, 3]].tolist(), rel=1e-12)
    du = np.linalg.solve(np.array([[m11, m12], [m12, m22]]), np.array(delta))
    # D_hat = gamma (dq - xi): xi is h M^-1 delta higher, h = dt, the one step the effort reports
    # (not the 2 ms that elapsed: the earlier step's torque is not reported)
    gamma = cfg.gains["gamma"]
    assert (d["D_hat"] - d_same["D_hat"]) == pytest.approx(-gamma * cfg.dt * du, rel=1e-9)
