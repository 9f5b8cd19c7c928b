"""Where a scenario's initial state lies against the paper's domain at ``t = 0`` (issue 15), pure numpy.

Theorem 1 of [1] starts the law with the state strictly inside its position
and velocity bounds (eq. 3) and, for ``npftcsc``, the initial mapped
tracking error ``e1(0)`` (eq. 9) strictly inside the tracking bounds
(Remark 10). A start that is not is no error of the scenario: the
controller's supervisor (``ftc_controller.supervisor``) handles it, in the
node and in the offline supervised run (``ftc_controller.core.supervised``),
so the loader takes it and says what will happen (:class:`StartCheck`)::

    inside   the paper's start: the law engages at the first state with the configured funnel
    funnel   inside the position and velocity bounds, e1(0) on or outside the configured tracking
             bounds: the law engages with a re-planned funnel that contains e1(0) and decays to the
             configured one (ftc_controller.core.funnel, Remark 10 of [1])
    bounds   a position or velocity on or outside its bounds: the run begins in recovery
             (ftc_controller.core.recovery), and the law engages with a re-planned funnel once
             the arm is back inside

(The supervisor also recovers first a start inside the bounds but within its
``enter_margin`` of one; that threshold is the controller's, not the
scenario's.) What the law cannot run on at all stays a refusal of the loader
(``arm_scenario.scenario``): a non-finite or wrongly sized state, ``lo >=
hi``, a reference outside the position bounds.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, eqs. 3, 9, Theorem 1, Remark 10.

Examples
--------
>>> from arm_scenario.signals import TimeSignals
>>> s = TimeSignals.from_spec(reference="0.5*sin(t)", position=("-0.55", "0.45"), velocity=("-1", "1"),
...                           tracking=("-0.5", "0.5"), n=2)
>>> check_start(s, [0.2, 0.1], [0.4, 0.5], "npftcsc").kind
'funnel'
>>> print(check_start(s, [0.5, 0.1], [0.4, 0.5], "npftcsc").notes[0])   # doctest: +ELLIPSIS
initial.q: q[0] = 0.5 is not strictly inside the position bounds (-0.55, 0.45) at t = 0 (joint 1): ...
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StartCheck", "check_start", "INSIDE", "KINDS"]

#: What :func:`check_start` finds (module doc).
KINDS = ("inside", "funnel", "bounds")

_RECOVERY = ("the run begins in recovery (the supervisor's recovery law brings the arm strictly inside "
             "its bounds, then the law engages with a re-planned funnel)")
_REPLAN = ("the law engages with a re-planned funnel that contains it and decays to the configured one "
           "(Remark 10; funnel re-planned)")


@dataclass(frozen=True)
class StartCheck:
    """Where the start lies: ``kind`` (one of :data:`KINDS`) and one note per joint and bound it is outside.

    Each note is ``"<key>: <what> (joint j): <what the controller does>"``, in the form
    of the loader's errors (``initial.q``, ``initial.dq``).
    """

    kind: str = "inside"
    notes: tuple = ()

    @property
    def inside(self) -> bool:
        """The paper's start: the law can engage at once with the configured funnel."""
        return self.kind == "inside"


INSIDE = StartCheck()
"""A start inside the paper's domain (no notes)."""


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def check_start(signals, q0, dq0, law: str = "npftcsc", t: float = 0.0) -> StartCheck:
    """Classify the start ``(q0, dq0)`` at ``t`` against the bounds of ``signals`` (module doc).

    Parameters
    ----------
    signals : arm_scenario.signals.TimeSignals
        Reference and bounds; ``lo < hi`` and the reference strictly inside the position
        bounds at ``t`` are the caller's checks (the loader refuses the rest).
    q0, dq0 : array_like ``(n,)``
        Finite initial positions [rad] and velocities [rad/s].
    law : {"npftcsc", "npcsc"}
        ``npcsc`` imposes no tracking bounds (control_law.md section 6): no ``funnel`` start.

    Returns
    -------
    StartCheck
    """
    q0, dq0 = np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)
    s = signals.sample(float(t))
    when = f"t = {_fmt(float(t))}"
    notes = []
    for key, x, lo, hi, what in (("initial.q", q0, s.pos_lo, s.pos_hi, "position"),
                                 ("initial.dq", dq0, s.vel_lo, s.vel_hi, "velocity")):
        for j in range(x.shape[0]):
            if not lo[j] < x[j] < hi[j]:
                notes.append(f"{key}: {key.split('.')[1]}[{j}] = {_fmt(x[j])} is not strictly inside the {what} "
                             f"bounds ({_fmt(lo[j])}, {_fmt(hi[j])}) at {when} (joint {j + 1}): {_RECOVERY}")
    if notes:
        return StartCheck("bounds", tuple(notes))
    if law != "npftcsc":
        return INSIDE
    # e1 = Phi1^-1(q) - Phi1^-1(y_d) (eqs. 7, 9; control_law.md s. 4)
    lo, hi = s.pos_lo, s.pos_hi
    e1 = np.log((q0 - lo) / (hi - q0)) - np.log((s.yd - lo) / (hi - s.yd))
    for j in range(q0.shape[0]):
        if not s.trk_lo[j] < e1[j] < s.trk_hi[j]:
            notes.append(f"initial.q: the initial tracking error e1 = {_fmt(e1[j])} (mapped, eq. 9) is not "
                         f"strictly inside the configured tracking bounds ({_fmt(s.trk_lo[j])}, "
                         f"{_fmt(s.trk_hi[j])}) at {when} (joint {j + 1}): {_REPLAN}")
    return StartCheck("funnel", tuple(notes)) if notes else INSIDE
