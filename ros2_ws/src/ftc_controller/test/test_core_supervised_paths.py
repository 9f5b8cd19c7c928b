"""core.supervised: one run on the single-run float path gives the numbers of the batch path.

``simulate_supervised`` steps one run with float gains as the controller node does
(supervisor, law, recovery law and plant in plain floats) and anything else on ``(B, n)``
arrays; a per-run gain (an array of one value) sends the same run down the arrays. Through
an outage, the recovery, the hand-over with the seeded observer and a re-planned funnel the
two must give the same doubles: the same functions on the same numbers (the single run
carries ``W_hat`` in the batch's memory order, which fixes the order of the sum in
``W_hat^T phi``). Runs of a larger batch can differ from it in the last bits (BLAS picks
its kernel by shape in eq. 4's products); they must take the same decisions.
"""

from pathlib import Path

import numpy as np
import pytest

from arm_scenario.scenario import load_scenario
from ftc_controller.core.supervised import Faults, simulate_supervised

SCENARIO = Path(__file__).resolve().parents[4] / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIO)


def test_one_run_on_floats_equals_the_batch_path_through_an_outage(sc):
    kw = dict(preset="robust_1khz", duration=1.6, record=True)
    one = simulate_supervised(sc, faults=Faults(start=1.0, length=0.15), **kw)
    # the same run on the arrays: k2 = 5.0 (robust_1khz's) as a per-run gain
    arrays = simulate_supervised(sc, faults=Faults(start=1.0, length=0.15), gains={"k2": np.array([5.0])}, **kw)
    assert one.summary["transitions"] == {"engaged": 1, "time_gap": 1, "back_inside": 1}
    assert int(one.metrics["replans"][0]) == 1                    # the hand-over re-planned the funnel
    assert one.summary == arrays.summary
    assert [str(e) for e in one.events] == [str(e) for e in arrays.events]
    for key in ("q", "dq", "tau", "mode", "reason", "e1", "trk_lo", "trk_hi"):
        assert np.array_equal(one.trace[key], arrays.trace[key], equal_nan=True), key
    for key, value in one.metrics.items():
        if key == "violations":
            assert {k: int(v[0]) for k, v in value.items()} == {k: int(v[0]) for k, v in arrays.metrics[key].items()}
        else:
            assert np.array_equal(value, arrays.metrics[key], equal_nan=True), key
    # beside a run without a fault, in a batch of two: the same decisions
    two = simulate_supervised(sc, batch=2, faults=Faults(start=np.array([1.0, np.nan]), length=np.array([0.15, 0.0])),
                              **kw)
    assert [(e.t, e.src, e.dst, e.reason) for e in one.events] == \
        [(e.t, e.src, e.dst, e.reason) for e in two.events if e.index == (0,)]
    assert np.array_equal(one.trace["mode"][:, 0], two.trace["mode"][:, 0])
