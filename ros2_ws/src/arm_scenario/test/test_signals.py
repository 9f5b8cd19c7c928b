"""Time signals of a scenario (arm_scenario.signals): shapes, dedupe, errors, grid rows."""

import math
import pickle
import time

import numpy as np
import pytest

from arm_scenario.expr import parse
from arm_scenario.signals import SAMPLE_FIELDS, BoundPair, Sample, SignalError, TimeSignals, VectorSignal

# the paper's scenario, Section 4 of Lou, Wen, Shavetov 2025 (shared/spec/control_law.md s. 1-2)
PAPER = dict(
    reference="0.5*sin(t)",
    position=("-0.55 + 0.1*sin(5*t)", "0.45 + 0.1*sin(t)"),
    velocity=("-1 + 0.5*cos(0.5*t)", "1 - 0.5*sin(0.5*t)"),
    tracking=("-(2.4*exp(-5*t) + 0.1)", "2.4*exp(-5*t) + 0.1"),
)


def paper_signals(n=2):
    return TimeSignals.from_spec(n=n, **PAPER)


def hand_sample(t):
    """The 14 fields by hand from control_law.md s. 1-2 (scalars; same for both joints)."""
    e = math.exp(-5 * t)
    return dict(
        yd=0.5 * math.sin(t), yd_dot=0.5 * math.cos(t),
        pos_lo=-0.55 + 0.1 * math.sin(5 * t), pos_hi=0.45 + 0.1 * math.sin(t),
        pos_dlo=0.5 * math.cos(5 * t), pos_dhi=0.1 * math.cos(t),
        vel_lo=-1 + 0.5 * math.cos(0.5 * t), vel_hi=1 - 0.5 * math.sin(0.5 * t),
        vel_dlo=-0.25 * math.sin(0.5 * t), vel_dhi=-0.25 * math.cos(0.5 * t),
        trk_lo=-(2.4 * e + 0.1), trk_hi=2.4 * e + 0.1, trk_dlo=12 * e, trk_dhi=-12 * e,
    )


@pytest.mark.parametrize("t", [0.0, 0.05, 1.0, 7.3, 20.0])
def test_sample_at_a_float_matches_hand_values(t):
    s = paper_signals().sample(t)
    want = hand_sample(t)
    for f in SAMPLE_FIELDS:
        got = getattr(s, f)
        assert got.shape == (2,)
        np.testing.assert_allclose(got, [want[f]] * 2, rtol=0, atol=1e-12, err_msg=f)


def test_grid_sample_shapes_and_rows_equal_float_samples():
    sig = paper_signals()
    ts = np.linspace(0.0, 2.0, 201)
    grid = sig.sample(ts)
    assert len(grid) == 201
    for f in SAMPLE_FIELDS:
        assert getattr(grid, f).shape == (201, 2)
    for k in (0, 17, 200, -1):
        row, single = grid[k], sig.sample(float(ts[k]))
        for f in SAMPLE_FIELDS:
            # float path (math) vs numpy path: same functions, may differ in the last bits
            np.testing.assert_allclose(getattr(row, f), getattr(single, f), rtol=1e-13, atol=1e-15)
            assert getattr(row, f).shape == (2,)


def test_grid_rows_are_read_only_views():
    grid = paper_signals().sample(np.linspace(0.0, 1.0, 11))
    row = grid[3]
    assert np.shares_memory(row.yd, grid.yd)
    with pytest.raises(ValueError):
        row.yd[0] = 1.0
    with pytest.raises(ValueError):
        grid.pos_hi[0, 0] = 1.0
    single = paper_signals().sample(0.5)
    single.yd[0] = 9.0  # a single-time sample is the caller's own
    with pytest.raises(IndexError):
        single[0]


def test_hand_built_sample_indexes_fieldwise():
    arrays = {f: np.arange(6.0).reshape(3, 2) + i for i, f in enumerate(SAMPLE_FIELDS)}
    s = Sample(**arrays)
    row = s[1]
    assert row.trk_dhi.tolist() == [2.0 + 13, 3.0 + 13]
    assert set(s.as_dict()) == set(SAMPLE_FIELDS)


def test_identical_expressions_are_evaluated_once():
    sig = paper_signals()
    # 14 fields x 2 joints = 28 values, one expression for both joints: 14 distinct
    # (reference, its derivative, 6 bounds, 6 bound derivatives)
    assert sig.unique_count == 14
    same = TimeSignals.from_spec(n=3, reference=["t", "t", "0.5*sin(t)"], position=("-1", "1"),
                                 velocity=("-1", "1"), tracking=("-t - 1", "t + 1"))
    # t, 0.5*sin(t), 1, 0.5*cos(t), -1, 0 (derivative of every constant), -t - 1, t + 1, -1 already present
    assert same.unique_count == 8
    vs = VectorSignal.from_spec(["0.5*sin(t)", "1/2*sin(t)"], 2, key="reference")
    assert len(vs._uniq_v) == 1  # structurally equal after folding


def test_vector_signal_shapes():
    vs = VectorSignal.from_spec(["t", "2*t", "t**2"], 3, key="k")
    assert vs.value(2.0).tolist() == [2.0, 4.0, 4.0]
    assert vs.deriv(2.0).tolist() == [1.0, 2.0, 4.0]
    assert vs.value(np.zeros(5)).shape == (5, 3)
    assert vs.value(np.zeros((4, 5))).shape == (4, 5, 3)
    assert vs.value(np.float64(1.0)).shape == (3,) and vs.value(1).shape == (3,)
    one = VectorSignal.from_spec("0.5", 2, key="k")
    assert one.value(np.linspace(0, 1, 4)).tolist() == [[0.5, 0.5]] * 4
    assert VectorSignal.from_spec(["t"], 2, key="k").texts == ("t", "t")
    assert VectorSignal.from_spec([1, 2.5], 2, key="k").value(0.0).tolist() == [1.0, 2.5]


def test_bound_pair_at():
    bp = BoundPair.from_spec("-1 + 0.5*cos(0.5*t)", "1 - 0.5*sin(0.5*t)", 2, key="constraints.velocity")
    lo, hi, dlo, dhi = bp.at(0.0)
    assert lo.tolist() == [-0.5, -0.5] and hi.tolist() == [1.0, 1.0]
    assert dlo.tolist() == [0.0, 0.0] and dhi.tolist() == [-0.25, -0.25]
    assert all(a.shape == (7, 2) for a in bp.at(np.linspace(0, 1, 7)))


@pytest.mark.parametrize("spec,key,message", [
    (["t", "t", "t"], "reference",
     "reference: expected 1 or 2 expressions (one for all joints or one per joint), got 3 (got ['t', 't', 't'])"),
    ([], "reference", "reference: expected 1 or 2 expressions"),
    ("foo(t)", "constraints.velocity.hi",
     "constraints.velocity.hi: unknown function 'foo' at position 3 (got 'foo(t)')"),
    (["t", "x"], "reference", "reference[1]: unknown name 'x'"),
    (["t", None], "reference", "reference[1]: expected an expression (a string) or a number (got None)"),
    (True, "disturbance", "disturbance: expected an expression (a string) or a number (got True)"),
    ({"a": 1}, "disturbance", "disturbance: expected an expression"),
    ("", "constraints.position.lo", "constraints.position.lo: empty expression (got '')"),
])
def test_spec_errors_name_the_key_and_value(spec, key, message):
    with pytest.raises(SignalError) as info:
        VectorSignal.from_spec(spec, 2, key=key)
    assert str(info.value).startswith(message)
    assert info.value.key.startswith(key) and isinstance(info.value, ValueError)


def test_bound_pair_errors_name_lo_or_hi():
    with pytest.raises(SignalError, match=r"^constraints.tracking.lo: unknown name 'e'"):
        BoundPair.from_spec("-e", "1", 2, key="constraints.tracking")
    with pytest.raises(SignalError, match=r"^limits.hi: "):
        TimeSignals.from_spec(n=2, reference="t", position=("-1", "1"), velocity=("-1", "1"),
                              tracking=("-1", "1 +"), keys={"tracking": "limits"})
    with pytest.raises(SignalError, match=r"^constraints.position: expected a \(lo, hi\) pair"):
        TimeSignals.from_spec(n=2, reference="t", position="1", velocity=("-1", "1"), tracking=("-1", "1"))


def test_signals_of_different_joint_counts_are_refused():
    with pytest.raises(ValueError, match="same number of joints"):
        TimeSignals(VectorSignal.from_spec("t", 3, key="r"), BoundPair.from_spec("-1", "1", 2, key="p"),
                    BoundPair.from_spec("-1", "1", 2, key="v"), BoundPair.from_spec("-1", "1", 2, key="e"))


def test_immutable_equal_and_picklable():
    sig = paper_signals()
    with pytest.raises(AttributeError):
        sig.reference = None
    with pytest.raises(AttributeError):
        sig.reference.exprs = ()
    assert sig == paper_signals() and hash(sig) == hash(paper_signals())
    back = pickle.loads(pickle.dumps(sig))
    assert back == sig
    np.testing.assert_array_equal(back.sample(0.7).trk_hi, sig.sample(0.7).trk_hi)
    assert VectorSignal([parse("t")] * 2) == VectorSignal.from_spec("t", 2, key="k")


def test_non_finite_values_are_returned_for_the_caller_to_count():
    vs = VectorSignal.from_spec(["1/t", "sqrt(t)"], 2, key="k")
    v = vs.value(0.0)
    assert v[0] == math.inf and v[1] == 0.0
    d = vs.deriv(0.0)
    assert d[0] == -math.inf and d[1] == math.inf
    assert np.isnan(vs.value(np.array([-1.0]))[0, 1])


def test_float_sample_is_fast_enough_for_1khz():
    # generous (shared 2-core machine); the figure is printed for the report
    sig = paper_signals()
    n = 5000
    start = time.perf_counter()
    for k in range(n):
        sig.sample(k * 1e-3)
    per = (time.perf_counter() - start) / n * 1e6
    print(f"TimeSignals.sample(float), paper scenario: {per:.1f} us")
    assert per < 500.0
