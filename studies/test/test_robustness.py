"""studies.robustness: every controller of Table 2 in the Monte-Carlo, and its summary in Table 2 (issue 18)."""

import json
import os
import subprocess
import sys

from studies import ROOT
from studies import robustness


def test_every_controller_of_table2_is_in_the_monte_carlo():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import reproduce_paper
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    # each run of the table maps to a Monte-Carlo controller with the same law and preset
    assert set(reproduce_paper.MONTE_CARLO) == set(reproduce_paper.RUNS)
    for key, (_, _, law, preset) in reproduce_paper.RUNS.items():
        assert robustness.RUNS[reproduce_paper.MONTE_CARLO[key]][1:] == (law, preset), key


def test_summary_counts_the_runs_of_the_table_and_reproduce_paper_shows_them(tmp_path):
    summary = tmp_path / "robustness_lc0.5.json"
    assert robustness.main(["--runs", "4", "--duration", "0.05", "--controllers", "robust_1khz,npcsc_tuned,pd",
                            "--summary", str(summary)]) == 0
    doc = json.loads(summary.read_text())
    assert doc["lc"] == 0.5 and doc["runs"] == 4 and doc["seed"] == 7
    assert list(doc["controllers"]) == ["robust_1khz", "npcsc_tuned", "pd"]
    for c in doc["controllers"].values():
        assert c["runs"] == 4 and c["near"] == 2 and c["anywhere"] == 2
        assert c["violating"] == c["near_violating"] + c["anywhere_violating"]
        # NPCSC and the PD impose no funnel: a tracking crossing alone is not one of their own bounds
        assert c["own_violating"] <= c["violating"]
        assert max(c["position"], c["velocity"], c["tracking"]) <= c["violating"]
    # the computed-torque PD crosses q1's lower velocity bound from the paper's start at 0.017 s (Table 2)
    assert doc["controllers"]["pd"]["near_violating"] == 2
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"), "--out", str(tmp_path / "t2"),
                          "--duration", "0.05", "--lc", "0.5", "--robustness", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "t2" / "table2.md").read_text()
    pd = doc["controllers"]["pd"]
    assert (f"| computed-torque PD, Kp 400, Kd 40 (studies/baselines.py) | {pd['violating']} / 4 | "
            f"{pd['own_violating']} / 4 | 2 / 2 |") in md
    assert "Monte-Carlo of every controller" in md and "NPCSC, tuned (preset npcsc_tuned) |" in md
    # no summary for the lc asked: refused, naming the option
    missing = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"), "--out",
                              str(tmp_path / "t3"), "--duration", "0.02", "--lc", "1.0", "--robustness",
                              str(tmp_path)], capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert missing.returncode == 2 and "--robustness: no summary for lc 1" in missing.stderr
