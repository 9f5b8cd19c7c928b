"""Property tests of the expression grammar: derivative vs finite differences, float vs array path, fuzz."""

import math
import random
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from arm_scenario.expr import Expr, ExprError, parse

# --- well-formed expression texts -------------------------------------------

_consts = st.sampled_from(["0", "1", "2", "0.5", "3", "1.5", "0.1", "2.4", "1e-1", "5"])
_leaves = st.one_of(st.just("t"), _consts)


def _extend(children):
    binary = st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children).map(
        lambda x: f"({x[0]}) {x[1]} ({x[2]})")
    unary = children.map(lambda a: f"-({a})")
    func = st.tuples(st.sampled_from(["sin", "cos", "exp", "tanh", "sqrt"]), children).map(
        lambda x: f"{x[0]}({x[1]})")
    power = st.tuples(children, st.sampled_from(["2", "3", "-1", "0.5", "1.5", "-2"])).map(
        lambda x: f"({x[0]})**{x[1]}")
    exp_base = children.map(lambda a: f"2**({a})")
    return st.one_of(binary, unary, func, power, exp_base)


EXPRESSIONS = st.recursive(_leaves, _extend, max_leaves=12)


def _parse_or_reject(text: str) -> Expr:
    try:
        return parse(text)
    except ExprError:
        assume(False)  # e.g. a folded 1/0; refusals are tested elsewhere


@settings(max_examples=800, deadline=None, suppress_health_check=[HealthCheck.filter_too_much,
                                                                   HealthCheck.too_slow])
@given(EXPRESSIONS, st.floats(0.1, 2.0))
def test_derivative_matches_central_difference(text, t):
    e = _parse_or_reject(text)
    d = e.diff()
    h = 1e-5 * max(1.0, abs(t))
    vals = [e(t + k * h) for k in (-2, -1, 1, 2)]
    assume(all(math.isfinite(v) and abs(v) < 1e6 for v in vals))
    fd_h = (vals[2] - vals[1]) / (2 * h)
    fd_2h = (vals[3] - vals[0]) / (4 * h)
    scale = 1.0 + abs(fd_h)
    # well-conditioned only: two step sizes agree (truncation error O(h^2) small, no kink or pole nearby)
    assume(abs(fd_h - fd_2h) < 1e-6 * scale)
    dv = d(t)
    # f can be finite while a subexpression is outside its domain: -(2**(-t/(t - t))) is
    # -2**-inf = -0 in IEEE arithmetic but 1/(t - t) is not a number; its derivative is
    # undefined there (nan), which is not a wrong derivative (hypothesis found this case)
    assume(math.isfinite(dv))
    # central difference error: O(h^2 f''') + O(eps |f| / h); with the filter above, 1e-5 relative is ample
    assert abs(dv - fd_h) <= 1e-5 * scale, (text, str(d), dv, fd_h)


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(EXPRESSIONS)
def test_float_path_equals_array_path(text):
    e = _parse_or_reject(text)
    ts = np.array([-3.0, -1.0, -0.25, 0.0, 0.3, 1.0, 2.5, 40.0, 800.0])
    for expr in (e, e.diff()):
        arr = expr(ts)
        assert arr.shape == ts.shape
        for ti, ai in zip(ts, arr):
            fi = expr(float(ti))
            assert type(fi) is float
            if math.isnan(fi) or math.isnan(ai):
                assert math.isnan(fi) and math.isnan(ai), (text, ti, fi, ai)
            elif math.isinf(fi) or math.isinf(ai):
                assert fi == ai, (text, ti, fi, ai)
            else:
                # libm vs numpy SIMD kernels may differ in the last bits; chains can amplify that
                if not math.isclose(fi, ai, rel_tol=1e-9, abs_tol=1e-12):
                    # only where f is ill-conditioned at ti: one ulp of t already moves it by more
                    # than the tolerance (sin(exp(t)) at t = 40: exp's last bit is worth ~32 rad)
                    near = [expr(math.nextafter(float(ti), d)) for d in (-math.inf, math.inf)]
                    assert any(not math.isclose(fi, v, rel_tol=1e-9, abs_tol=1e-12) for v in near), \
                        (text, ti, fi, ai)


@pytest.mark.parametrize("text", ["-((-((t)**-1))**0.5)", "(-(t**-1))**0.3", "1/((-t)**0.5)", "(-t)**2.5"])
def test_negative_infinite_base_to_a_fractional_power_is_nan_on_both_paths(text):
    # hypothesis found -((-((t)**-1))**0.5) at t = 0: the float path gave -inf (C's pow(-inf, 0.5)
    # is +inf), the array path nan (numpy takes **0.5 as sqrt); and sqrt(-0.0) = -0.0 against
    # pow's +0.0 turned 1/(-t)**0.5 into -inf against +inf
    ts = np.array([-3.0, -1.0, -0.0, 0.0, 0.3, 1.0])
    e = parse(text)
    for expr in (e, e.diff()):
        arr = expr(ts)
        for ti, ai in zip(ts, arr):
            fi = expr(float(ti))
            assert (math.isnan(fi) and math.isnan(ai)) or fi == ai, (str(expr), ti, fi, ai)
    assert math.isnan(parse("(-(t**-1))**0.5")(0.0)) and math.isnan(parse("(-(t**-1))**0.5")(np.array([0.0]))[0])
    assert parse("1/((-t)**0.5)")(0.0) == math.inf and parse("1/((-t)**0.5)")(np.array([-0.0]))[0] == math.inf


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(EXPRESSIONS)
def test_printed_form_parses_back_to_the_same_tree(text):
    e = _parse_or_reject(text)
    for expr in (e, e.diff()):
        printed = str(expr)
        if len(printed) > 500:
            continue
        try:
            back = parse(printed)
        except ExprError as exc:  # only depth limits may refuse a printed derivative
            assert "too deeply nested" in str(exc)
            continue
        assert back == expr, (text, printed)


# --- fuzz: anything in, Expr or ExprError out, fast -------------------------

_TOKENS = ["t", "t", "t", "1", "2.5", ".5", "1e3", "1e999", "9", "0", "+", "-", "*", "/", "**", "(", ")",
           "(", ")", "sin", "cos", "exp", "tanh", "sqrt", "sin(", "exp(", " ", ",", ".", "'", "[", "]",
           "x", "__import__", "os", "t.real", "__class__", "lambda", ";", "\n", "^", "e", "E", "1.", "%",
           "\u00e9", "\x00", "()", "9**9**9", "**-", "1/0", "sqrt(-1)"]
_CHARS = "t0123456789.+-*/()eE sincoxphqrta_,'\"[]{}#@!\\\x00\u00a0\u2212\u00b2"


def _random_valid(rng: random.Random, depth: int = 0) -> str:
    r = rng.random()
    if depth > 4 or r < 0.3:
        return rng.choice(["t", "1", "0.5", "2", "1e-2", "3.", ".25"])
    if r < 0.6:
        return f"{_random_valid(rng, depth + 1)} {rng.choice('+-*/')} {_random_valid(rng, depth + 1)}"
    if r < 0.75:
        return f"{rng.choice(['sin', 'cos', 'exp', 'tanh', 'sqrt'])}({_random_valid(rng, depth + 1)})"
    if r < 0.85:
        return f"({_random_valid(rng, depth + 1)})**{rng.choice(['2', '-1', '0.5', '3'])}"
    return f"-({_random_valid(rng, depth + 1)})"


def _mutate(rng: random.Random, text: str) -> str:
    for _ in range(rng.randint(1, 3)):
        i = rng.randint(0, len(text))
        op = rng.random()
        if op < 0.4:
            text = text[:i] + rng.choice(_CHARS) + text[i:]
        elif op < 0.7:
            text = text[:i] + text[i + 1:]
        else:
            text = text[:i] + rng.choice(_TOKENS) + text[i + 1:]
    return text


def _random_text(rng: random.Random) -> str:
    mode = rng.random()
    if mode < 0.2:
        return _random_valid(rng)
    if mode < 0.4:
        return _mutate(rng, _random_valid(rng))
    if mode < 0.65:
        return "".join(rng.choice(_TOKENS) for _ in range(rng.randint(0, 25)))
    if mode < 0.92:
        return "".join(rng.choice(_CHARS) for _ in range(rng.randint(0, 40)))
    # long / deep inputs near the limits
    unit = rng.choice(["(", "-", "sin(", "t+", "t**", "exp(", "2**"])
    return unit * rng.randint(20, 200) + "t" + ")" * rng.randint(0, 200)


def test_fuzz_parser_returns_expr_or_expr_error_quickly():
    rng = random.Random(20250725)
    n, accepted, slowest = 12000, 0, 0.0
    start = time.perf_counter()
    for _ in range(n):
        text = _random_text(rng)
        t0 = time.perf_counter()
        try:
            e = parse(text)
        except ExprError as exc:
            assert str(exc) and exc.text == text
        else:
            accepted += 1
            v = e(0.7)
            assert type(v) is float
            e(np.array([0.0, 0.7]))
            try:
                e.diff()(0.7)
            except ExprError:
                pass
        slowest = max(slowest, time.perf_counter() - t0)
    total = time.perf_counter() - start
    print(f"fuzz: {n} inputs, {accepted} accepted, {total:.2f} s total, slowest {slowest * 1e3:.2f} ms")
    assert accepted > 2000  # the generator does reach valid expressions
    assert slowest < 1.0  # generous (shared machine); typical is well under a millisecond
