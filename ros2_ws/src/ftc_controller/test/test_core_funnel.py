"""The re-planned tracking funnel of Remark 10 (core.funnel) and its use by the unchanged law."""

from pathlib import Path

import numpy as np
import pytest

from arm_scenario.scenario import load_scenario
from arm_scenario.signals import SAMPLE_FIELDS, SampleRow
from ftc_controller.core.funnel import mapped_error, plan_funnel, replan_funnel, with_funnel
from ftc_controller.core.law import init_state, make_config, step
from ftc_controller.core.rbf import grid_layout

SCENARIO = Path(__file__).resolve().parents[4] / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIO)


def test_mapped_error_is_eq9_and_nan_outside():
    e = mapped_error([0.2, 2.0], [0.0, 0.0], [-0.55, -0.55], [0.45, 0.45])
    assert e[0] == pytest.approx(np.log(0.75 / 0.25) - np.log(0.55 / 0.45))
    assert np.isnan(e[1])


def test_paper_start_keeps_the_configured_funnel(sc):
    plan = plan_funnel(0.0, sc.q0, sc.signals)
    assert not np.any(plan.replanned)
    s = sc.signals.sample(0.0)
    assert with_funnel(s, 0.0, plan) is s


def test_replanned_funnel_contains_e0_and_tends_to_the_configured_one(sc):
    t0 = 0.3
    q0 = np.array([[0.35, -0.4], [-0.4, 0.3]])
    plan = plan_funnel(np.full(2, t0), q0, sc.signals)
    s0 = sc.signals.sample(t0)
    e0 = mapped_error(q0, s0.yd, s0.pos_lo, s0.pos_hi)
    assert np.all(plan.replanned)
    lo, hi, _, _ = plan.bounds(np.full(2, t0), s0.trk_lo, s0.trk_hi, s0.trk_dlo, s0.trk_dhi)
    assert np.all((lo < e0) & (e0 < hi))
    ts = t0 + np.linspace(0.0, 60.0, 601)       # lam >= lam_min = 0.2
    g = sc.signals.sample(ts)
    for k, t in enumerate(ts):
        lo, hi, dlo, dhi = plan.bounds(np.full(2, t), g.trk_lo[k], g.trk_hi[k], g.trk_dlo[k], g.trk_dhi[k])
        assert np.all(lo <= g.trk_lo[k]) and np.all(hi >= g.trk_hi[k])          # never narrower
    assert np.allclose(hi, g.trk_hi[-1], atol=1e-3) and np.allclose(lo, g.trk_lo[-1], atol=1e-3)


def test_replanned_derivative_is_analytic(sc):
    plan = plan_funnel(np.array([0.3]), np.array([[0.35, -0.45]]), sc.signals)
    t, h = np.array([0.7]), 1e-6
    val = lambda tt: plan.bounds(tt, *(np.asarray(getattr(sc.signals.sample(float(tt[0])), f))   # noqa: E731
                                        for f in ("trk_lo", "trk_hi", "trk_dlo", "trk_dhi")))
    lo1, hi1, _, _ = val(t + h)
    lo0, hi0, _, _ = val(t - h)
    _, _, dlo, dhi = val(t)
    assert np.allclose((hi1 - hi0) / (2 * h), dhi, rtol=1e-5, atol=1e-6)
    assert np.allclose((lo1 - lo0) / (2 * h), dlo, rtol=1e-5, atol=1e-6)


def test_rate_respects_the_velocity_headroom(sc):
    t0, q0 = 2.0, np.array([0.3, -0.4])
    kappa = 0.3
    plan = replan_funnel(t0, q0, sc.signals, kappa=kappa, vel_margin=0.05)
    s = sc.signals.sample(t0)
    w = s.vel_hi - s.vel_lo
    head = np.where(q0 > s.yd, s.yd_dot - (s.vel_lo + 0.05 * w), (s.vel_hi - 0.05 * w) - s.yd_dot)
    # the envelope's closing speed at t0 stays within kappa of the headroom
    assert np.all(plan.lam * np.abs(q0 - s.yd) <= kappa * head + 1e-9)


def test_law_takes_the_replanned_funnel_unchanged(sc):
    config = make_config(preset="robust_1khz", model=sc.model, rbf=grid_layout(**sc.rbf), signals=sc.signals,
                         dt=sc.dt)
    t0, q0, dq0 = 0.0, np.array([0.4, -0.5]), np.array([0.0, 0.0])
    plan = plan_funnel(t0, q0, sc.signals)
    row = with_funnel(sc.signals.sample_row(t0), t0, plan)
    assert isinstance(row, SampleRow)
    base = sc.signals.sample_row(t0)
    for k, name in enumerate(SAMPLE_FIELDS):
        if not name.startswith("trk"):
            assert list(row.columns[k]) == list(base.columns[k])
    state = init_state(t0, q0, dq0, config, sample=row)
    tau, _, diag = step(t0, q0, dq0, state, config, sample=row)
    assert np.all(np.isfinite(tau)) and not diag["floored"]
    assert np.all(diag["trk_hi"] > diag["e1"]) and np.all(diag["trk_lo"] < diag["e1"])
    assert np.allclose(diag["trk_hi"], row.trk_hi)
