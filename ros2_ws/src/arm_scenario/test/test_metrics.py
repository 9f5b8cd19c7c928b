"""Table 2 metrics (arm_scenario.metrics) on hand-made traces."""

import numpy as np
import pytest

from arm_scenario import metrics


def trace():
    """4 steps of 0.1 s: q1 = 0.1 .. 0.4, q2 = 0, y_d = 0, tau = [2, 1]; position bounds [-0.5, 0.3]."""
    T = 4
    c = lambda v: np.full((T, 2), v, dtype=float)  # noqa: E731
    q = np.zeros((T, 2))
    q[:, 0] = [0.1, 0.2, 0.3, 0.4]
    return {"t": np.arange(T) * 0.1, "q": q, "dq": np.zeros((T, 2)), "yd": c(0.0), "e1": q.copy(),
            "tau": np.tile([2.0, 1.0], (T, 1)), "pos_lo": c(-0.5), "pos_hi": c(0.3), "vel_lo": c(-1.0),
            "vel_hi": c(1.0), "trk_lo": c(-1.0), "trk_hi": c(1.0), "floored": np.array([0, 0, 1, 1], bool)}


def test_iae_ise_ce_by_hand():
    m = metrics.summarize(trace(), duration=0.4)
    # IAE = 0.1 (0.1 + 0.2 + 0.3 + 0.4) = 0.1;  ISE = 0.1 (0.01 + 0.04 + 0.09 + 0.16) = 0.03
    assert m["IAE"] == pytest.approx(0.1)
    assert m["ISE"] == pytest.approx(0.03)
    # CE = 2^2 0.4 / (20^2 0.4) + 1^2 0.4 / (5^2 0.4) = 0.01 + 0.04
    assert m["CE"] == pytest.approx(0.05)
    assert m["max_abs_tau"] == pytest.approx([2.0, 1.0])
    assert m["steps"] == 4 and m["completed"] is True and m["floored_steps"] == 2


def test_violations_count_steps_on_and_outside_a_bound():
    m = metrics.summarize(trace())
    # q1 = 0.3 is on the upper bound (t = 0.2), 0.4 outside (t = 0.3)
    assert m["violations"] == {"position": 2, "velocity": 0, "tracking": 0}
    assert m["first_violation"] == {"position": pytest.approx(0.2), "velocity": None, "tracking": None}
    assert m["first_violation_at"]["position"] == {"t": pytest.approx(0.2), "joint": 1, "side": "hi"}


def test_non_finite_step_is_not_completed_and_is_left_out():
    tr = trace()
    tr["q"][3, 1] = np.nan
    m = metrics.summarize(tr, duration=0.4)
    assert m["completed"] is False and m["steps"] == 3
    assert m["IAE"] == pytest.approx(0.1 * (0.1 + 0.2 + 0.3))
    assert m["violations"]["position"] == 1


def test_chunks_merge_to_the_whole():
    tr = trace()
    whole = metrics.accumulate(tr, dt=0.1)
    a = metrics.accumulate({k: v[:3] for k, v in tr.items()}, dt=0.1)
    b = metrics.accumulate({k: v[3:] for k, v in tr.items()}, dt=0.1)
    assert metrics.finish(metrics.merge(a, b)) == metrics.finish(whole)


def test_batched_trace_with_shared_bounds():
    tr = trace()
    batch = dict(tr)
    for name in ("q", "dq", "e1", "tau"):
        batch[name] = np.stack([tr[name], 2 * tr[name]], axis=1)      # (T, 2 runs, n)
    batch["floored"] = np.stack([tr["floored"]] * 2, axis=1)
    runs = metrics.summarize_batch(batch, duration=0.4)
    assert [r["IAE"] for r in runs] == pytest.approx([0.1, 0.2])
    # run 2: q1 = 0.2, 0.4, 0.6, 0.8 is on or above 0.3 from t = 0.1
    assert [r["violations"]["position"] for r in runs] == [2, 3]
    assert runs[1]["first_violation"]["position"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="summarize_batch"):
        metrics.summarize(batch)


def test_rated_torques_are_the_papers_for_the_two_link_arm_and_the_effort_limits_of_a_robot():
    assert metrics.rated_torques() == metrics.TAU_RATED == (20.0, 5.0)
    # a joint whose URDF names no effort (inf, or 0 as pybullet reports it) is rated 1 N m
    assert metrics.rated_torques([300.0, np.inf, 0.0, np.nan]) == (300.0, 1.0, 1.0, 1.0)
    # CE = 2^2 / 10^2 + 1^2 / 2^2 = 0.04 + 0.25 with the trace's constant torque [2, 1]
    m = metrics.summarize(trace(), tau_rated=metrics.rated_torques([10.0, 2.0]), duration=0.4)
    assert m["CE"] == pytest.approx(0.29)
