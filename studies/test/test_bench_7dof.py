"""studies.bench: the 7-joint step workload stays inside the scenario's bounds, and bench.py reports it."""

from __future__ import annotations

import argparse

import numpy as np

from arm_scenario.scenario import load_scenario
from ftc_controller.core.funnel import mapped_error
from ftc_msgs_py.paths import repo_root
from studies.bench import measure, run
from studies.bench.controller_step import _scenario_states


def test_the_7dof_step_states_lie_inside_every_bound_and_the_configured_funnel():
    sc = load_scenario(repo_root() / measure.SCENARIO_7DOF)
    signals = sc.signals
    for t, q, dq in _scenario_states(signals, 3000, 1e-3):      # the first 3 s, as timed (and more)
        s = signals.sample(t)
        q, dq = np.array(q), np.array(dq)
        assert q.shape == (7,) and dq.shape == (7,)
        assert np.all((s.pos_lo < q) & (q < s.pos_hi)), t
        assert np.all((s.vel_lo < dq) & (dq < s.vel_hi)), t
        e1 = mapped_error(q, s.yd, s.pos_lo, s.pos_hi)
        assert np.all((s.trk_lo < e1) & (e1 < s.trk_hi)), t   # no re-planned funnel: the law as configured


def test_bench_json_carries_the_7dof_step_and_loop_beside_the_two_joint_ones():
    step2 = {"controller_step_us": {"p50": 90.0, "p99": 200.0}}
    step7 = {"controller_step_us": {"p50": 150.0, "p99": 300.0}}
    loop7 = {"rate_hz": 999.0, "late_pct": 0.1, "unanswered_pct": 0.2,
             "latency_us": {"p50": 400.0, "p99": 900.0}, "cpu_pct": {"arm_sim": 30.0},
             "controller": {"violations": 0, "step_us": {"p50": 160.0}}}
    res = {"machine": {}, "controller_step": step2, "controller_step_7dof": step7, "loop_7dof": loop7}
    out = run._contract(res, argparse.Namespace())
    assert out["controller_step_us"] == step2["controller_step_us"]
    assert out["controller_step_7dof_us"] == step7["controller_step_us"]
    assert out["loop_7dof"]["rate_hz"] == 999.0 and out["loop_7dof"]["violations"] == 0
    assert out["loop_7dof"]["controller_step_us"] == {"p50": 160.0}
    assert "loop_7dof" in run.OPTIONAL_PARTS and "loop_7dof" not in run.PARTS
    assert run.PARTS.index("step_7dof") == run.PARTS.index("step") + 1
