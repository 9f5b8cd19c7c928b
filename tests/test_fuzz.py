"""Fuzz of the scenario loader: more than 10,000 generated inputs (hypothesis), well within CI time.

The expression parser's fuzz already runs 12,000 generated texts
(``ros2_ws/src/ftc_controller/test/test_expr_properties.py``,
``test_fuzz_parser_returns_expr_or_expr_error_quickly``, plus about 1,700
hypothesis examples there), so it is not repeated here. The loader's fuzz
there (``test_scenario_fuzz.py``) runs 800 random mutations; this one runs
10,000 hypothesis-generated mutations of the paper's scenario mapping (and
1,000 of its YAML text): values of every kind (None, bools, huge integers,
NaN, inf, subnormals, expression-like and hostile text, lists, mappings)
at every key path, keys deleted and added, expression texts edited.

Properties: every input gives a ``Scenario`` or a ``ScenarioError`` (never
another exception, never a hang); an error names a key path of the input or
of the scenario format, in the ``"<key>: <reason>"`` form; a loaded scenario
is finite, its start is classified by where it lies (strictly inside its bounds, or noted as
beginning in recovery: issue 15) and its raw form is strict JSON.
``derandomize=True`` keeps CI runs identical.
"""

from __future__ import annotations

import copy
import json
import math
import re
import time

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm_scenario.scenario import Scenario, ScenarioError, default_scenario_path, load_scenario

PAPER_TEXT = default_scenario_path().read_text()
PAPER = yaml.safe_load(PAPER_TEXT)
#: top-level keys of the format: the paper file's, and the optional description
FORMAT_KEYS = set(PAPER) | {"description"}
N_MAPPINGS = 10_000
N_TEXTS = 1_000


def _paths(node, prefix=()):
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


PATHS = [p for p in _paths(PAPER) if p]
KEYS = sorted({str(p[-1]) for p in PATHS if isinstance(p[-1], str)}) + [
    "extra", "options", "gainz", "I1", "I2", "k9", "omega_rate", "tau_limit", "filter", "0", "",
    "description", "gains", "preset", "law"]

_HOSTILE = ["__import__('os')", "t.real", "(t).__class__", "9**9**9", "1/0", "sqrt(-1)", "exp(1000)",
            "exp(1000*t)", "1/(t-1)", "lambda: 0", "t**t", "sin(t, 1)", "", " ", "-(", "((((t))))",
            "(" * 300 + "t" + ")" * 300, "t" + "+t" * 2000, "1e999", "-1e999", "0x10", "1_000",
            "\u2212t", "t\x00", "npcsc", "npftcsc", "paper", "robust_1khz", "euler", "exact", "ab"]
#: valid expressions, some inside the paper's bounds, some not
_EXPRS = ["2.4*exp(-5*t) + 0.1", "-(2.4*exp(-5*t) + 0.1)", "0.45 + 0.1*sin(t)", "0.1",
          "-0.55 + 0.1*sin(5*t)", "0.5*sin(t)", "1 - 0.5*sin(0.5*t)", "-1 + 0.5*cos(0.5*t)", "t",
          "0.4*sin(t)", "0.6*cos(t)", "-0.5", "0.5", "1", "-1", "0.3*tanh(t)", "sqrt(t + 1) - 1",
          "0.5*sin(t) + 0.7*cos(t)", "0.5*cos(t) + 0.4*sin(t)", "2**(-t)", "(t + 1)**-1", "-t"]
_NUMBERS = [0, 1, -1, 2, 3, 4, 15, 16, 1000, 2**31, 2**63, 10**40, -10**40, 0.0, -0.0, 5e-324,
            1e-300, 1e308, -1e308, 0.2, 0.1, 0.4, 0.5, 1.0, 2.3, 9.81, 20.0, 1000.0, 1e6,
            float("nan"), float("inf"), -float("inf"), True, False, None]
_FACTORS = [0.0, -1.0, 0.5, 0.9, 0.99, 1.01, 1.1, 2.0, 10.0, 1e-3, 1e3, 1e300]
_TOKENS = ["(", ")", "x", "*", ".", ",", "**9", " ", "t", "e", "-", "/0", "__", "sin", "+1"]


def _pool() -> list:
    """Replacement values of every kind (deterministic): the inputs the fuzz draws from."""
    import random

    rng = random.Random(2336)
    chars = "t0123456789.+-*/() eEsincoxphqra_,'[]"
    scalars = list(_NUMBERS) + _HOSTILE + _EXPRS + [
        "".join(rng.choice(chars) for _ in range(rng.randint(1, 20))) for _ in range(60)]
    lists = [[], [0.2], [0.2, 0.1], [0.2, 0.1, 0.0], [3, 3, 3, 3], [3, 3, 3], [2, 2, 2, 2],
             [1, 1, 1, 1], [15, 15, 15, 15], [0, 3, 3, 3], [-1, -1, -1.5, -1.5], [1, 1, 1.5, 1.5],
             ["t", "t"], ["0.5*sin(t)"], ["0.5*sin(t)", "t.real"], [None, None], [[0.2], [0.1]],
             [float("nan"), 0.1], [1e308, 1e308]]
    lists += [[rng.choice(scalars) for _ in range(rng.randint(1, 4))] for _ in range(40)]
    maps = [{}, {"lo": "-1", "hi": "1"}, {"lo": "1", "hi": "-1"}, {"lo": "-1"}, {"q": [0.2, 0.1]},
            {"k2": 7.0}, {"k9": 1.0}, {"p": 1.0}, {"m1": -1.0}, {"grid": [3, 3, 3, 3]},
            {"law": "npcsc", "preset": "paper", "gains": {}}, {"extra": None}, {1: 2}, {None: 1}]
    maps += [{rng.choice(KEYS): rng.choice(scalars + lists) for _ in range(rng.randint(1, 3))}
             for _ in range(30)]
    return scalars + lists + maps


POOL = _pool()
_OPS = ("set", "set", "scale", "expr", "delete", "add", "edit")


def mutate(rng) -> tuple[dict, list]:
    """``(mapping, edits)``: the paper mapping with 1-4 edits chosen by ``rng``.

    Each edit picks a key path, an operation (replace by a value of any kind, scale a
    number, swap in another valid expression, delete, add a key, edit a text) and its
    argument from the pools above.
    """
    data = copy.deepcopy(PAPER)
    done = []
    for _ in range(rng.randint(1, 4)):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = rng.choice(paths)
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        last = path[-1]
        old = parent[last]
        op = rng.choice(_OPS)
        if op == "delete" and isinstance(parent, dict):
            del parent[last]
        elif op == "add" and isinstance(parent, dict):
            key = rng.choice(KEYS)
            parent[key] = copy.deepcopy(rng.choice(POOL))
            path = path[:-1] + (key,)
        elif op == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            f = rng.choice(_FACTORS)
            parent[last] = old * int(f) if isinstance(old, int) and f.is_integer() and abs(f) < 1e3 \
                else old * f
        elif op == "expr" and isinstance(old, str):
            parent[last] = rng.choice(_EXPRS)
        elif op == "edit" and isinstance(old, str):
            i = rng.randint(0, len(old))
            parent[last] = old[:i] + rng.choice(_TOKENS) + old[i + rng.randint(0, 2):]
        else:
            op = "set"
            parent[last] = copy.deepcopy(rng.choice(POOL))
        done.append((op, path))
    return data, done


#: hypothesis hands each example a seeded ``random.Random``: one draw per input keeps
#: generation cheap next to loading, and the failing seed is reported and replayed
mutations = st.randoms(use_true_random=True).map(mutate)


def _top(key: str) -> str:
    return re.split(r"[.\[]", key, maxsplit=1)[0]


def _check(data, where) -> bool:
    """Load ``data``; the properties of the module doc. True when it loaded."""
    t0 = time.perf_counter()
    try:
        s = load_scenario(data)
    except ScenarioError as exc:
        text = str(exc)
        assert text, where
        if exc.key:
            assert text.startswith(exc.key + ":"), (where, text)
            assert _top(exc.key) in FORMAT_KEYS | set(data if isinstance(data, dict) else ()) \
                | {"overrides"}, (where, text)
        loaded = False
    else:
        assert isinstance(s, Scenario)
        assert math.isfinite(s.duration) and s.duration > 0 and math.isfinite(s.rate_hz) \
            and s.rate_hz > 0, where
        assert np.isfinite(s.q0).all() and np.isfinite(s.dq0).all(), where
        smp = s.signals.sample(0.0)
        inside = (np.all(smp.pos_lo < s.q0) and np.all(s.q0 < smp.pos_hi)
                  and np.all(smp.vel_lo < s.dq0) and np.all(s.dq0 < smp.vel_hi))
        # issue 15: a start outside the bounds loads, noted as beginning in recovery (refused before)
        assert inside == (s.start.kind != "bounds"), (where, s.start)
        assert all(n.startswith(("initial.q: ", "initial.dq: ")) for n in s.notes), (where, s.notes)
        assert bool(s.notes) == (not s.start.inside), where
        json.dumps(s.raw, allow_nan=False)
        loaded = True
    elapsed = time.perf_counter() - t0
    assert elapsed < 5.0, (where, elapsed)       # generous (shared machine); typical < 5 ms
    return loaded


def test_scenario_loader_fuzz_10000_mutated_mappings():
    seen = {"n": 0, "loaded": 0, "ops": {}, "unique": set()}

    @settings(max_examples=N_MAPPINGS + N_MAPPINGS // 20, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(mutations)
    def run(case):
        data, done = case
        seen["n"] += 1
        seen["unique"].add(repr(data))
        seen["loaded"] += _check(data, done)
        for op, _ in done:
            seen["ops"][op] = seen["ops"].get(op, 0) + 1

    start = time.perf_counter()
    run()
    unique = len(seen["unique"])
    print(f"scenario fuzz: {seen['n']} mappings ({unique} distinct), {seen['loaded']} loaded, "
          f"ops {seen['ops']}, {time.perf_counter() - start:.1f} s")
    assert unique >= N_MAPPINGS
    assert 0.02 * seen["n"] < seen["loaded"] < 0.98 * seen["n"]   # both outcomes exercised


_YAML_BITS = [":", "{", "}", "[", "]", ",", "-", "&a", "*a", "!!python/object:os.system", "!!binary",
              "#", "|", ">", "'", '"', "\n", "  ", "0", "1e999", ".nan", ".inf", "~", "null", "t",
              "x", "<<: *a", "? ", "%YAML 1.1\n", "\t", "\ufeff", "\x00"]


def test_scenario_loader_fuzz_1000_mutated_yaml_texts(tmp_path):
    f = tmp_path / "s.yaml"
    seen = {"n": 0, "loaded": 0}

    @settings(max_examples=N_TEXTS, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(st.tuples(st.integers(0, len(PAPER_TEXT)), st.integers(0, 4),
                              st.sampled_from(_YAML_BITS)), min_size=1, max_size=4))
    def run(edits):
        text = PAPER_TEXT
        for pos, cut, bit in edits:
            pos = min(pos, len(text))
            text = text[:pos] + bit + text[pos + cut:]
        f.write_text(text, encoding="utf-8", errors="surrogateescape")
        seen["n"] += 1
        try:
            s = load_scenario(f)
        except ScenarioError as exc:
            assert str(exc)
        else:
            assert isinstance(s, Scenario)
            seen["loaded"] += 1

    run()
    print(f"YAML text fuzz: {seen['n']} texts, {seen['loaded']} loaded")
    assert seen["n"] >= N_TEXTS
    assert seen["loaded"] < seen["n"]


@pytest.mark.parametrize("key", ["l1", "l2", "lc1", "lc2"])
def test_an_absurd_model_length_is_a_scenario_error(key):
    """Regression: the fuzz above found an OverflowError escaping the loader (I = m l**2 / 4)."""
    with pytest.raises(ScenarioError) as info:
        load_scenario({"model": {key: 1e300}})
    assert info.value.key == f"model.{key}"
