"""The whitelist expression grammar (arm_scenario.expr): accepts, refuses, evaluates, derives."""

import math
import pickle
import time

import numpy as np
import pytest

from arm_scenario.expr import MAX_LENGTH, ExprError, parse

# --- the paper's bounds (Section 4 of Lou, Wen, Shavetov 2025; shared/spec/control_law.md s. 2)

PAPER = {
    "pos_hi": "0.45 + 0.1*sin(t)",
    "pos_lo": "-0.55 + 0.1*sin(5*t)",
    "vel_lo": "-1 + 0.5*cos(0.5*t)",
    "vel_hi": "1 - 0.5*sin(0.5*t)",
    "trk_lo": "-(2.4*exp(-5*t) + 0.1)",
    "trk_hi": "2.4*exp(-5*t) + 0.1",
    "ref": "0.5*sin(t)",
    "dist1": "0.5*sin(t) + 0.7*cos(t)",
}

# hand-computed values, tolerance 1e-12 (sin(pi/2) = 1, sin(5 pi/2) = 1, cos(pi/4) = sin(pi/4) = 0.70710678...,
# e^-1 = 0.36787944117144233)
HAND = [
    ("pos_hi", 0.0, 0.45), ("pos_lo", 0.0, -0.55), ("vel_lo", 0.0, -0.5), ("vel_hi", 0.0, 1.0),
    ("trk_hi", 0.0, 2.5), ("trk_lo", 0.0, -2.5), ("ref", 0.0, 0.0), ("dist1", 0.0, 0.7),
    ("pos_hi", math.pi / 2, 0.55), ("pos_lo", math.pi / 2, -0.45),
    ("vel_lo", math.pi / 2, -1 + 0.5 * 0.7071067811865476), ("vel_hi", math.pi / 2, 1 - 0.5 * 0.7071067811865476),
    ("trk_hi", 0.2, 2.4 * 0.36787944117144233 + 0.1), ("trk_lo", 0.2, -(2.4 * 0.36787944117144233 + 0.1)),
    ("dist1", math.pi / 2, 0.5),
]


@pytest.mark.parametrize("name,t,expected", HAND)
def test_paper_bounds_evaluate_to_hand_values(name, t, expected):
    e = parse(PAPER[name])
    assert e(t) == pytest.approx(expected, abs=1e-12)
    assert float(e(np.array([t]))[0]) == pytest.approx(expected, abs=1e-12)


# analytic derivatives by hand: d/dt of each bound, checked at t = 0.3 and t = 1.7 (tolerance 1e-12)
HAND_DERIV = {
    "pos_hi": ("0.1*cos(t)", lambda t: 0.1 * math.cos(t)),
    "pos_lo": ("0.5*cos(5*t)", lambda t: 0.5 * math.cos(5 * t)),
    "vel_lo": ("-0.25*sin(0.5*t)", lambda t: -0.25 * math.sin(0.5 * t)),
    "vel_hi": ("-0.25*cos(0.5*t)", lambda t: -0.25 * math.cos(0.5 * t)),
    "trk_lo": ("12*exp(-5*t)", lambda t: 12 * math.exp(-5 * t)),
    "trk_hi": ("-12*exp(-5*t)", lambda t: -12 * math.exp(-5 * t)),
    "ref": ("0.5*cos(t)", lambda t: 0.5 * math.cos(t)),
    "dist1": ("0.5*cos(t) - 0.7*sin(t)", lambda t: 0.5 * math.cos(t) - 0.7 * math.sin(t)),
}


@pytest.mark.parametrize("name", sorted(HAND_DERIV))
def test_paper_bound_derivatives_are_small_and_exact(name):
    text, f = HAND_DERIV[name]
    d = parse(PAPER[name]).diff()
    assert str(d) == text  # simplified: constants folded, no 0*/1* left over
    for t in (0.3, 1.7):
        assert d(t) == pytest.approx(f(t), abs=1e-12)


@pytest.mark.parametrize("text,t,expected", [
    ("1 + 2*3", 0.0, 7.0),
    ("2**3**2", 0.0, 512.0),          # right-associative: 2**9
    ("t**2**3", 2.0, 256.0),          # 2**(2**3), not (2**2)**3 = 64
    ("-2**2", 0.0, -4.0),             # ** binds tighter than unary minus (as in Python)
    ("(-2)**2", 0.0, 4.0),
    ("-t**2", 3.0, -9.0),
    ("2**-1", 0.0, 0.5),
    ("t**-2", 2.0, 0.25),
    ("8/4/2", 0.0, 1.0),
    ("t/2/2", 8.0, 2.0),              # left-associative
    ("t-1-1", 5.0, 3.0),
    ("t/2*3", 2.0, 3.0),
    ("2*t**2", 3.0, 18.0),
    ("--t", 2.0, 2.0),
    ("+t", 2.0, 2.0),
    ("-(t+1)*2", 1.0, -4.0),
    ("2**t", 3.0, 8.0),
    ("sqrt(t)*exp(0)", 4.0, 2.0),
    ("tanh(0*t) + cos(0) + sin(0)", 1.0, 1.0),
    ("(((t)))", 1.5, 1.5),
    ("  t\t*\n2 ", 1.5, 3.0),
])
def test_precedence_and_associativity(text, t, expected):
    assert parse(text)(t) == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("text,value", [
    ("1", 1.0), ("1.5", 1.5), (".5", 0.5), ("1.", 1.0), ("1e3", 1000.0), ("1E-3", 0.001),
    ("2.5e+2", 250.0), ("007", 7.0), ("1.e2", 100.0), ("1e-400", 0.0),
])
def test_number_forms(text, value):
    e = parse(text)
    assert e.is_constant
    assert e(0.0) == value


REFUSALS = [
    # (text, fragment of the message, position or None)
    ("__import__('os')", "unknown function '__import__'", 10),
    ("os", "unknown name 'os'", 0),
    ("x", "unknown name 'x'", 0),
    ("t + y", "unknown name 'y'", 4),
    ("foo(t)", "unknown function 'foo'", 3),
    ("t.real", "attribute access is not allowed", 1),
    ("().__class__", "empty parentheses", 0),
    ("sin(t).x", "attribute access is not allowed", 6),
    ("os.system('ls')", "unknown name 'os'", 0),
    ("t(2)", "'t' is not a function", 1),
    ("(t)(2)", "only sin, cos, exp, tanh, sqrt can be called", 3),
    ("sin(t, 1)", "sin() takes exactly one argument (got more)", 5),
    ("sin()", "sin() takes exactly one argument (got none)", 4),
    ("sin t", "function 'sin' needs its argument in parentheses", 0),
    ("sin", "function 'sin' needs its argument in parentheses", 0),
    ("1, 2", "commas are not allowed", 1),
    ("(1, 2)", "commas are not allowed", 2),
    ("'t'", "strings are not allowed", 0),
    ('"t"', "strings are not allowed", 0),
    ("[t]", "brackets are not allowed", 0),
    ("{t}", "braces are not allowed", 0),
    ("t^2", "use ** for powers", 1),
    ("", "empty expression", None),
    ("   ", "empty expression", None),
    ("t" + "+t" * 300, "expression too long", None),
    ("(" * 60 + "t" + ")" * 60, "too deeply nested", None),
    ("-" * 80 + "t", "too deeply nested", None),
    ("t+" * 120 + "t", "too deeply nested", None),
    ("(t", "missing ')'", 2),
    ("sin(t", "missing ')'", 5),
    ("t)", "unmatched ')'", 1),
    (")", "unexpected ')'", 0),
    ("t +", "the input ended", 3),
    ("* t", "expected a number", 0),
    ("2t", "expected an operator, got 't'", 1),
    ("1.2.3", "expected an operator, got number .3", 3),
    ("t $ 1", "unexpected character '$'", 2),
    ("lambda: 0", "unknown name 'lambda'", 0),
    ("1/0", "division by zero", 1),
    ("t/(1-1)", "division by zero", 1),
    ("sqrt(-1)", "sqrt of the negative constant -1", 0),
    ("(-8)**(1/3)", "not a real number", 4),
    ("t**t", "non-constant exponent needs a positive constant base", 1),
    ("(-2)**t", "non-constant exponent needs a positive constant base", 4),
    ("0**t", "non-constant exponent needs a positive constant base", 1),
    ("t**1e6", "exponent 1000000 too large", 1),
    ("1e999", "number 1e999 is too large", 0),
    ("9**9**9", "not a finite number", 1),
    ("exp(exp(exp(99)))", "not a finite number", 4),
    ("1e308*10", "not a finite number", 5),
    ("t\u00a0+1", "unexpected character", 1),
]


@pytest.mark.parametrize("text,fragment,pos", REFUSALS)
def test_refusals_name_the_problem_position_and_text(text, fragment, pos):
    with pytest.raises(ExprError) as info:
        parse(text)
    err = info.value
    assert isinstance(err, ValueError)
    msg = str(err)
    assert fragment in msg
    if pos is not None:
        assert err.pos == pos
        assert f"at position {pos}" in msg
    shown = text if len(text) <= 80 else text[:77] + "..."
    assert f"(got {shown!r})" in msg


def test_refuses_non_strings():
    for bad in (None, 1.5, ["t"], b"t"):
        with pytest.raises(ExprError, match="must be a string"):
            parse(bad)


def test_length_limit_is_inclusive():
    text = "t" + " " * (MAX_LENGTH - 1)
    assert parse(text)(2.0) == 2.0
    with pytest.raises(ExprError, match="too long"):
        parse(text + " ")


@pytest.mark.parametrize("text", ["9**9**9", "9**9**9**9", "exp(exp(exp(99)))", "99**99**99**99**99",
                                  "exp(" * 40 + "99" + ")" * 40, "sqrt(" * 45 + "t" + ")" * 45,
                                  "(" * 49 + "t" + ")" * 49])
def test_blowups_finish_quickly(text):
    # generous bound (shared machine): the work is O(len(text)), milliseconds at most
    start = time.perf_counter()
    try:
        e = parse(text)
        e(1.5)
        e.diff()(1.5)
    except ExprError:
        pass
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("text,t,expected", [
    ("exp(t)", 1000.0, math.inf),
    ("-exp(t)", 1000.0, -math.inf),
    ("1/t", 0.0, math.inf),
    ("1/t", -0.0, -math.inf),
    ("t/t", 0.0, math.nan),
    ("sqrt(t)", -1.0, math.nan),
    ("t**0.5", -1.0, math.nan),
    ("t**-1", 0.0, math.inf),
    ("t**3", -1e200, -math.inf),
    ("t**2", 1e200, math.inf),
    ("sin(t)", math.inf, math.nan),
    ("cos(t)", -math.inf, math.nan),
    ("2**t", 1e6, math.inf),
    ("t*1e300*t", 1e10, math.inf),
    ("tanh(t)", math.inf, 1.0),
])
def test_runtime_non_finite_is_returned_not_raised(text, t, expected):
    e = parse(text)
    got_f = e(t)
    got_a = e(np.array([t]))[0]
    for got in (got_f, got_a):
        if math.isnan(expected):
            assert math.isnan(got)
        else:
            assert got == expected


def test_float_call_returns_float_and_array_call_returns_new_array():
    e = parse("t")
    assert type(e(2)) is float and type(e(np.float32(2.0))) is float
    t = np.linspace(0.0, 1.0, 5)
    out = e(t)
    assert out is not t and np.array_equal(out, t)
    out[0] = 99.0
    assert t[0] == 0.0
    c = parse("0.5")
    grid = np.zeros((3, 2))
    assert c(grid).shape == (3, 2) and np.all(c(grid) == 0.5)
    assert parse("t*2")(np.array(1.5)).shape == ()


def test_expr_is_immutable_hashable_and_structural():
    e = parse("0.5*sin(t)")
    with pytest.raises(AttributeError):
        e.text = "t"
    with pytest.raises(AttributeError):
        e._node.a = None
    assert parse("0.5 * sin( t )") == e and hash(parse("1/2*sin(t)")) == hash(e)
    assert parse("0.5*cos(t)") != e
    assert e.text == "0.5*sin(t)" and repr(e) == "Expr('0.5*sin(t)')"


def test_pickle_round_trip_keeps_tree_and_text():
    e = parse("2.4*exp(-5*t) + 0.1")
    for x in (e, e.diff()):
        y = pickle.loads(pickle.dumps(x))
        assert y == x and y.text == x.text and y(0.37) == x(0.37)


@pytest.mark.parametrize("text,printed", [
    ("t*1 + 0", "t"), ("0*sin(t) + t", "t"), ("t**1", "t"), ("t**0", "1"), ("1*t/1", "t"),
    ("-(-t)", "t"), ("2*(3*t)", "6*t"), ("t - -2", "t + 2"), ("t + -2", "t - 2"),
    ("(t*2)*3", "6*t"), ("-(t - 1)", "1 - t"), ("2**3*t", "8*t"),
])
def test_simplification_identities(text, printed):
    assert str(parse(text)) == printed


@pytest.mark.parametrize("text,deriv", [
    ("t", "1"), ("3", "0"), ("t**2", "2*t"), ("t**3", "3*t**2"), ("t**0.5", "0.5*t**-0.5"),
    ("sin(2*t)", "2*cos(2*t)"), ("cos(t)", "-sin(t)"), ("exp(-t)", "-exp(-t)"),
    ("tanh(t)", "1 - tanh(t)**2"), ("sqrt(t)", "1/(2*sqrt(t))"), ("1/t", "-1/t**2"),
    ("2**t", "0.6931471805599453*2**t"), ("t/4", "0.25"), ("sin(t)*cos(t)", "cos(t)*cos(t) - sin(t)*sin(t)"),
])
def test_derivative_forms(text, deriv):
    assert str(parse(text).diff()) == deriv


def test_derivative_is_cached_and_parseable():
    e = parse("sqrt(1 + t**2)*tanh(t) - 2**(-t)/(1 + t)")
    d = e.diff()
    assert e.diff() is d
    assert parse(d.text) == d
    t = 0.8
    h = 1e-6
    fd = (e(t + h) - e(t - h)) / (2 * h)
    assert d(t) == pytest.approx(fd, rel=1e-7)  # central difference error ~ h^2 |f'''| ~ 1e-12


def test_str_round_trips():
    for text in list(PAPER.values()) + ["-(t**2)**3", "2**-t", "t/-5", "-t - 1", "(t - 1)*(t + 1)",
                                        "t - (t - 1)", "t/(t/2)", "sin(t)**-1", "2**2**t", "-t**2"]:
        e = parse(text)
        assert parse(str(e)) == e, text
        assert parse(str(e))(0.7) == pytest.approx(e(0.7), rel=1e-14, abs=1e-300)


def test_float_call_is_fast_enough_for_the_control_loop():
    # not a tight assertion (shared machine): the figure itself is printed for the report.
    e = parse(PAPER["trk_hi"])
    n = 20000
    start = time.perf_counter()
    for _ in range(n):
        e(0.123)
    per_call_us = (time.perf_counter() - start) / n * 1e6
    print(f"trk_hi float evaluation: {per_call_us:.2f} us/call")
    assert per_call_us < 50.0


def test_subtracting_a_negative_constant_simplifies_like_adding_it():
    # hypothesis found it: -t - (-1) became (-t) + 1, while -t + 1 parses to 1 - t, so the
    # printed form of one did not parse back to the same tree
    assert parse("(-(t)) - (-(1))") == parse("-t + 1") == parse("1 - t")
    e = parse("2**((-(t)) - (-(1)))")
    assert parse(str(e)) == e and str(e) == "2**(1 - t)"
