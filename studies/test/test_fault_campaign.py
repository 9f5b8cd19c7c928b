"""studies.fault_campaign: the judge of a realtime run, the offline tables, one realtime run end to end."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from arm_scenario.scenario import default_scenario_path, load_scenario
from studies import ROOT
from studies.fault_campaign.faults import FAULTS, select_faults
from studies.fault_campaign.judge import Trace, judge, sim_time_at
from studies.fault_campaign.offline import offline_campaign
from studies.fault_campaign.report import COLUMNS

SC = load_scenario(default_scenario_path())
DT = SC.dt


def _trace(t, q, dq) -> Trace:
    return Trace(t=t, q=q, dq=dq, effort=np.zeros_like(q), sent=1000.0 + t)


def test_judge_measures_the_time_outside_after_the_fault_on_the_stamps():
    # 3 s of states on the reference (inside every bound: q = y_d, dq = y_d'), then joint 1 put
    # 0.2 rad above its bound from t = 1.0 to t = 1.25 (exclusive): the fault ends at 1.1, so the
    # arm is back inside 1.25 - 1.1 = 0.15 s after it; the excursion is 0.2 rad
    t = np.round(np.arange(3001) * DT, 9)
    s = SC.signals.sample(t)
    q, dq = s.yd.copy(), s.yd_dot.copy()
    out = (t >= 1.0) & (t < 1.25)
    q[out, 0] = s.pos_hi[out, 0] + 0.2
    r = judge(_trace(t, q, dq), SC.signals, t_start=1.0, t_end=1.1, dt=DT)
    assert r["violations"] == {"position": 250, "velocity": 0, "any": 250}
    assert r["first_violation_at"] == pytest.approx(1.0)
    assert r["time_outside_after_end"] == pytest.approx(0.15, abs=1e-9)
    assert r["max_excursion"] == pytest.approx(0.2) and r["end_inside"] and r["missing_states"] == 0
    # the same run ending outside: never back
    q[-10:, 1] = s.pos_lo[-10:, 1] - 0.1
    assert math.isnan(judge(_trace(t, q, dq), SC.signals, t_start=1.0, t_end=1.1, dt=DT)["time_outside_after_end"])


def test_sim_time_at_follows_the_source_timestamps_and_stops_with_a_stopped_simulator():
    t = np.arange(100) * DT
    tr = _trace(t, np.zeros((100, 2)), np.zeros((100, 2)))
    assert sim_time_at(tr, 1000.0 + 0.0505) == pytest.approx(0.0505)            # stepping on: stamp + wall since
    assert sim_time_at(tr, 1000.0 + 0.0505, clock_runs=False) == pytest.approx(0.050)
    assert sim_time_at(tr, 999.0) == 0.0


def test_faults_are_selected_by_name_and_an_unknown_one_is_named():
    assert [f.name for f in select_faults("stall_300ms, foreign")] == ["stall_300ms", "foreign"]
    assert len(select_faults(None)) == len(FAULTS) == 11
    assert FAULTS["drop_50"].seconds(1000.0) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="stall_2s"):
        select_faults("stall_300ms,stall_2s")


def test_offline_campaign_tables_and_the_nominal_run_keeps_every_bound():
    tables, runs = offline_campaign(SC, starts=6, outside=3, outage_runs=1, seed=1, preset="robust_1khz",
                                    batch=6, starts_duration=0.5, outside_duration=1.0,
                                    outage_duration=1.2, lengths=(0.3,), phases=(0.5, 0.5))
    assert set(tables) == {"starts", "outages"}
    assert set(tables["starts"]) == {"inside the bounds", "outside the bounds"}
    assert set(tables["outages"]) == {"none", "outage_0.3s"}
    for row in [*tables["starts"].values(), *tables["outages"].values()]:
        assert {key for _, key, _ in COLUMNS} <= set(row)
    nominal = tables["outages"]["none"]
    assert nominal["runs"] == 1 and nominal["zero_violations"] == 1 and nominal["end_inside"] == 1
    assert nominal["max_excursion"] == 0.0 and math.isfinite(nominal["IAE"])
    inside = tables["starts"]["inside the bounds"]
    assert inside["runs"] == 6 and inside["viable_crossing"] == 0
    assert len(runs["starts_outside"]) == 3 and all(r["start_excursion"] >= 0.0 for r in runs["starts_outside"])
    # the recovery law's torque stays within the limits from states far outside the bounds
    assert np.all(np.array(tables["starts"]["outside the bounds"]["max_abs_tau"]) <= np.array([60.0, 30.0]))


@pytest.mark.ros
def test_one_realtime_stall_run_end_to_end(tmp_path):
    out = tmp_path / "campaign"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "fault_campaign.py"), "--realtime-only",
                           "--faults", "stall_300ms", "--runs", "1", "--duration", "4", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=str(ROOT))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "| stall_300ms | 1 |" in proc.stdout
    doc = json.loads((out / "fault_campaign.json").read_text())
    [run] = doc["realtime"]["runs"]["stall_300ms"]
    assert "error" not in run, run
    row = doc["realtime"]["table"]["stall_300ms"]
    assert row["runs"] == 1 and row["failed"] == 0
    # the fault is placed on the simulator's clock inside the run, and the arm ends inside every bound
    assert 0.0 < run["t_start"] < run["t_end"] < run["t_last"]
    assert run["stopped_s"] >= 0.3 and run["end_inside"], run
    assert run["controller_rc"] == 0 and run["controller"]["restarts"] == 0
    assert (out / "recovery.png").stat().st_size > 0 and (out / "tables.md").exists()
