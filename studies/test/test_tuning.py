"""studies.tuning: one objective for every controller (issue 18), and the NPCSC preset it starts from."""

import math

from ftc_controller.core import presets
from studies.tuning import BASES, PAPER_CE, SPACES, score


def _metrics(iae=0.1, ce=4.0, p=0, v=0, t=0, completed=True):
    return {"IAE": iae, "CE": ce, "completed": completed,
            "violations": {"position": p, "velocity": v, "tracking": t}}


def test_score_is_the_iae_of_a_feasible_run_and_ranks_every_breach_behind_it():
    assert score("npftcsc", _metrics(iae=0.07)) == 0.07
    worst_feasible = score("npcsc", _metrics(iae=900.0))
    # a velocity crossing, a CE above the paper's, a run that blew up: all score above any feasible IAE < 1e3
    assert score("npcsc", _metrics(v=1)) > worst_feasible
    assert score("npftcsc", _metrics(ce=PAPER_CE["npftcsc"] + 0.01)) > 1e3
    assert score("pd", _metrics(iae=math.inf, completed=False)) == 1e6
    # the funnel is NPFTCSC's bound only: NPCSC and the PD are measured against it, not held to it
    assert score("npcsc", _metrics(t=500)) == 0.1 and score("npftcsc", _metrics(t=1)) > 1e3


def test_the_searches_start_from_the_1khz_presets_and_npcsc_1khz_keeps_the_printed_gains():
    assert set(SPACES) == set(BASES) == set(PAPER_CE) == {"npftcsc", "npcsc", "pd"}
    assert BASES["npftcsc"][1] == "robust_1khz" and BASES["npftcsc"][2]["inv_je_max"] == math.inf
    npcsc = presets.preset("npcsc_1khz")
    assert npcsc["gains"] == presets.preset("paper")["gains"]
    assert npcsc["options"]["omega_rate"] == 0.15 and npcsc["options"]["tau_limit"] == [60.0, 30.0]
    assert npcsc["options"]["inv_je_max"] == math.inf
