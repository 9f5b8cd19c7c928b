"""Fuzz of the scenario loader: random mutations of the paper's scenario give a Scenario or a ScenarioError."""

import copy
import random
import time

import yaml

from arm_scenario.scenario import Scenario, ScenarioError, default_scenario_path, load_scenario

PAPER = yaml.safe_load(default_scenario_path().read_text())

_EXPRS = ["t", "0.5*sin(t)", "foo(t)", "1/0", "sqrt(t)", "__import__('os')", "t.real", "", "9**9**9", "1/(t-1)",
          "-(", "0.45 + 0.1*sin(t)", "exp(t)", "1e999", "2**t", "t**t", "sin(t, 1)", "[1]", "0.1", "-0.55"]


def _random_value(rng: random.Random, depth: int = 0):
    kind = rng.randrange(12)
    if kind == 0:
        return None
    if kind == 1:
        return rng.choice([True, False])
    if kind == 2:
        return rng.choice([0, 1, -1, 2, 3, 1000, -5, 10 ** 30])
    if kind == 3:
        return rng.choice([0.0, 0.2, -0.5, 1.5, 1e-9, 1e300, float("inf"), float("-inf"), float("nan")])
    if kind in (4, 5):
        return rng.choice(_EXPRS)
    if kind == 6:
        return "".join(rng.choice("abc01.e-+*()[]{}: '\"") for _ in range(rng.randint(0, 12)))
    if kind in (7, 8) and depth < 2:
        return [_random_value(rng, depth + 1) for _ in range(rng.choice([0, 1, 2, 2, 3, 4]))]
    if kind == 9 and depth < 2:
        return {rng.choice(["lo", "hi", "q", "x", "k2", "grid", 1, None]): _random_value(rng, depth + 1)
                for _ in range(rng.randint(0, 3))}
    return rng.choice([[0.2, 0.1], [3, 3, 3, 3], ["t", "t"], {"lo": "-1", "hi": "1"}, "npcsc", "paper"])


def _paths(node, prefix=()):
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(rng: random.Random, data: dict) -> dict:
    data = copy.deepcopy(data)
    for _ in range(rng.randint(1, 3)):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = rng.choice(paths)
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        last = path[-1]
        op = rng.random()
        if op < 0.2 and isinstance(parent, dict):
            del parent[last]
        elif op < 0.3 and isinstance(parent, dict):
            parent[rng.choice(["extra", "gainz", "lo", "q", "I1", "options", "width"])] = _random_value(rng)
        elif op < 0.45 and isinstance(parent[last], str):
            s = parent[last]
            i = rng.randint(0, len(s))
            parent[last] = s[:i] + rng.choice(["(", ")", "x", "*", ".", ",", "**9", " ", "t"]) + s[i + 1:]
        else:
            parent[last] = _random_value(rng)
    return data


def test_mutated_scenarios_load_or_raise_scenario_error():
    rng = random.Random(2336)
    n, ok, slowest = 600, 0, 0.0
    for _ in range(n):
        data = _mutate(rng, PAPER)
        t0 = time.perf_counter()
        try:
            s = load_scenario(data)
        except ScenarioError as exc:
            assert str(exc)
            assert exc.key == "" or str(exc).startswith(exc.key + ":")
        else:
            ok += 1
            assert isinstance(s, Scenario)
            s.signals.sample(0.5)
        slowest = max(slowest, time.perf_counter() - t0)
    print(f"scenario fuzz: {n} mutations, {ok} loaded, slowest {slowest * 1e3:.1f} ms")
    assert 0 < ok < n  # both outcomes are exercised
    assert slowest < 5.0  # generous (shared machine)


def test_mutated_yaml_text_loads_or_raises_scenario_error(tmp_path):
    rng = random.Random(15)
    text = default_scenario_path().read_text()
    f = tmp_path / "m.yaml"
    n, ok = 200, 0
    for _ in range(n):
        chars = list(text)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(chars))
            op = rng.random()
            if op < 0.4:
                chars[i] = rng.choice(":{}[],-&*!#|>'\"\n 0123456789.abtx")
            elif op < 0.7:
                del chars[i]
            else:
                chars.insert(i, rng.choice(":{}[],-&*!#\n 0.9tx"))
        f.write_text("".join(chars))
        try:
            load_scenario(f)
            ok += 1
        except ScenarioError as exc:
            assert str(exc)
    print(f"YAML text fuzz: {n} mutations, {ok} loaded")
    assert ok < n
