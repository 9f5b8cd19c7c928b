"""scripts/simulate.py and scripts/reproduce_paper.py end to end, through subprocess."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[4]
SIMULATE = ROOT / "scripts" / "simulate.py"
REPRODUCE = ROOT / "scripts" / "reproduce_paper.py"


def run(script, *args, timeout=120):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def test_simulate_json_has_the_contract_keys():
    out = run(SIMULATE, "--scenario", str(ROOT / "scenarios" / "paper.yaml"), "--json", "--duration", "0.05")
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    for key in ("IAE", "ISE", "CE", "violations", "max_abs_tau", "steps", "completed"):
        assert key in m
    assert set(m["violations"]) == {"position", "velocity", "tracking"}
    assert m["steps"] == 50 and m["completed"] is True and len(m["max_abs_tau"]) == 2
    assert m["settings"]["law"] == "npftcsc" and m["settings"]["neurons"] == 81


def test_simulate_overrides_reach_the_run():
    out = run(SIMULATE, "--json", "--law", "npcsc", "--lc", "1.0", "--rate-hz", "2000", "--substeps", "3",
              "--duration", "0.02", "--preset", "paper")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)["settings"]
    assert (s["law"], s["lc"], s["rate_hz"], s["substeps"], s["steps"]) == ("npcsc", [1.0, 1.0], 2000.0, 3, 40)
    assert s["gains"]["k3"] == 0.0


def test_simulate_paper_run_reports_the_blow_up_as_strict_json():
    out = run(SIMULATE, "--json")
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)                          # strict: no NaN / Infinity tokens
    assert m["completed"] is False
    assert m["first_violation_at"]["velocity"]["side"] == "lo"


@pytest.mark.parametrize("text, key", [("rate_hz: -5\n", "rate_hz"),
                                       ("constraints:\n  velocity: {hi: 'foo(t)'}\n", "constraints.velocity.hi"),
                                       ("controller: {gains: {k9: 1.0}}\n", "k9")])
def test_simulate_bad_scenario_exits_2_naming_the_key(tmp_path, text, key):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    out = run(SIMULATE, "--scenario", str(bad), "--json")
    assert out.returncode == 2
    assert key in out.stderr and out.stdout == ""


def test_reproduce_paper_writes_table_json_and_figures(tmp_path):
    out = run(REPRODUCE, "--out", str(tmp_path), "--duration", "0.2", "--lc", "0.5", timeout=180)
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "table2.json").read_text())
    assert doc["paper"]["npftcsc"] == {"IAE": 0.368, "ISE": 0.056, "CE": 6.348}
    assert doc["paper"]["npcsc"] == {"IAE": 1.571, "ISE": 0.107, "CE": 6.107}
    assert doc["settings"]["rate_hz"] == 1000.0 and doc["settings"]["neurons"] == 81
    assert doc["npftcsc"]["first_violation_at"]["velocity"]["joint"] == 1
    # beside the printed law, the same law with the 1 kHz preset: no crossing in the same 0.2 s
    robust = doc["npftcsc_robust_1khz"]
    assert robust["completed"] and robust["violations"] == {"position": 0, "velocity": 0, "tracking": 0}
    assert doc["settings"]["options_by_run"]["npftcsc_robust_1khz"]["applied_torque"] is True
    md = (tmp_path / "table2.md").read_text()
    assert "1000 Hz" in md and "81 neurons" in md and "velocity (joint 1, lo bound)" in md
    for k in range(3, 9):
        png = tmp_path / f"fig{k}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_from_a_start_outside_the_bounds_runs_the_supervised_path_and_says_so(tmp_path):
    # issue 15: refused (exit 2) before; now the supervised path, as the node does
    f = tmp_path / "outside.yaml"
    f.write_text("initial: {q: [0.6, 0.1], dq: [0.4, 1.5]}\nduration: 1.0\n")
    out = run(SIMULATE, "--scenario", str(f), "--json", "--preset", "robust_1khz")
    assert out.returncode == 0, out.stderr
    assert "simulate.py: note: initial.q: q[0] = 0.6 is not strictly inside the position bounds" in out.stderr
    assert "simulate.py: note: initial.dq: dq[1] = 1.5 is not strictly inside the velocity bounds" in out.stderr
    assert "running the supervised path" in out.stderr
    m = json.loads(out.stdout)
    for key in ("IAE", "ISE", "CE", "violations", "max_abs_tau", "steps", "completed"):
        assert key in m
    assert m["settings"]["path"] == "supervised" and m["start"]["kind"] == "bounds" and len(m["start"]["notes"]) == 2
    assert m["supervisor"]["transitions"] == {"start_outside": 1, "back_inside": 1} and m["end_inside"] is True
    assert m["violations"]["position"] > 0                       # counted from the start, which is outside
    assert m["first_violation_at"]["position"] == {"t": 0.0, "joint": 1, "side": "hi"}
    assert m["steps"] == 1000 and m["completed"] is True


def test_simulate_inside_start_keeps_the_law_path():
    out = run(SIMULATE, "--json", "--duration", "0.02")
    assert out.returncode == 0 and "note" not in out.stderr, out.stderr
    assert json.loads(out.stdout)["settings"]["path"] == "law"
