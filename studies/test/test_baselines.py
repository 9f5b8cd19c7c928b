"""studies.baselines: the computed-torque PD baseline of ``python -m studies.robustness``."""

from ftc_controller.core import offline
from arm_scenario.scenario import default_scenario_path, load_scenario
from studies.baselines import simulate_pd

PAPER = load_scenario(default_scenario_path())


def test_computed_torque_pd_baseline_tracks_on_the_nominal_plant_and_suffers_from_delay():
    # the baseline of studies/robustness.py (studies.baselines): with the controller's own model,
    # no disturbance and no delay, computed torque cancels the dynamics and the PD error decays
    calm = offline.Batch(size=1, disturbance_scale=0.0)
    ideal = simulate_pd(PAPER, calm, duration=0.5)[0]
    late = simulate_pd(PAPER, offline.Batch(size=1, disturbance_scale=0.0, delay_steps=5), duration=0.5)[0]
    disturbed = simulate_pd(PAPER, offline.Batch(size=1), duration=0.5)[0]
    assert ideal["completed"] and ideal["IAE"] < disturbed["IAE"] and ideal["IAE"] < late["IAE"]
