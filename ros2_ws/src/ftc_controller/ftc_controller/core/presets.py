"""Named gain sets and discretisation options of the law.

A preset is ``{"description": str, "gains": {name: value}, "options": {key: value}}``.
:func:`ftc_controller.core.law.make_config` starts from a preset and lets
explicit gains and options override it.

Gains (Section 4 of [1]; control_law.md section 5)
    ``k1`` (observer leakage, eq. 6), ``k2`` ... ``k5`` (eqs. 13-17),
    ``k6``, ``k7`` (weight update, eq. 18; the paper prints the second "k5"),
    ``omega`` (command filter time constant [s], eq. 15), ``gamma`` (observer
    gain, eq. 6), ``p`` (finite-time exponent, ``0 < p <= 1``), ``eta``
    (learning rate, eq. 18).

Options (:data:`OPTIONS`: key -> (default, meaning)). Each default reproduces
the paper's law exactly, discretised as system.md names it for the ``paper``
preset: every controller state advances by forward Euler at the control
period, the torque is held over the period, and the run starts from
``W_hat = 0``, ``zeta = 0``, ``xi = q'(0)`` (``D_hat = 0``), ``a_d = a(0)``.
A discrete-time-aware preset (``robust_1khz``, issue 7) is added to
:data:`PRESETS` by choosing other values of these keys and gains.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4.
"""

from __future__ import annotations

import math

__all__ = ["GAIN_NAMES", "OPTIONS", "OPTION_DEFAULTS", "PRESETS", "preset"]

#: Every gain of the law, in a stable order.
GAIN_NAMES = ("k1", "k2", "k3", "k4", "k5", "k6", "k7", "omega", "gamma", "p", "eta")

#: Option key -> (default, meaning). The defaults are the paper's law.
OPTIONS = {
    "filter": ("euler",
               "discretisation of the command filter, eq. 15: 'euler' (paper: "
               "a_d += dt (a - a_d)/omega, and a_d' = (a - a_d)/omega in eq. 17) or "
               "'exact' (a_d += (a - a_d)(1 - e^(-dt/omega)), the exact step for a "
               "held a, and a_d' = that increment / dt in eq. 17)"),
    "inv_je_max": (math.inf,
                   "cap on 1/Je, the inverse Jacobian of the tracking map in eps_e' "
                   "(section 4); inf = no cap (paper)"),
    "d_hat0": (0.0,
               "initial observer estimate D_hat(0), one value for all joints or one "
               "per joint: xi(0) = q'(0) - D_hat0/gamma (paper: 0)"),
    "tracking_map": (True,
                     "NPFTCSC with the prescribed tracking-error map of Remark 10 (paper); false: "
                     "eps_e = e1 (Je = 1, Phie_t = 0), observer and finite-time terms kept"),
    "omega_rate": (0.0,
                   "kappa > 0: stretch eq. 15's time constant per joint to omega_k = max(omega, "
                   "J2 dt / (kappa J1 Je)), so that the command filter's fast mode (rate "
                   "J2 / (J1 Je omega)) keeps rate x dt <= kappa at the control period "
                   "(core.discrete, issue 7); 0 = the constant omega (paper)"),
    "tau_limit": (math.inf,
                  "the law's own torque limit per joint [N m] (one value or one per joint): the "
                  "torque is clipped inside the law and the observer of eq. 6 integrates M^-1 of "
                  "the clipped torque (no windup when the actuator saturates); inf = none (paper)"),
    "elapsed_dt": (False,
                   "true: the observer of eq. 6 is integrated over the time that really elapsed "
                   "between two answered measurements (their stamps), not over the nominal period, "
                   "so a skipped or late JointState does not corrupt D_hat (issue 7); false = "
                   "forward Euler over the period (paper)"),
    "applied_torque": (False,
                       "true: the observer of eq. 6 integrates M^-1 of the torque the plant reports as "
                       "applied over the last step (JointState.effort: after the actuator's "
                       "saturation, a command timeout, or a command that came after the step began) "
                       "instead of the torque the law computed; false = the law's own torque (paper)"),
    "margin_floor": (1e-9,
                     "floor of the map margins x - lo, hi - x as a fraction of the "
                     "bound width (numerical guard, counted when hit; not in the paper)"),
}

#: Option key -> default.
OPTION_DEFAULTS = {key: default for key, (default, _) in OPTIONS.items()}

#: Named presets. ``paper``: the gains printed in Section 4 of [1] ("k5 = 1"
#: printed twice; the second is k7), with the paper's discretisation.
PRESETS = {
    "paper": {
        "description": "gains as printed in Section 4 of the paper; forward Euler at the "
                       "control period, torque held, W_hat = 0, zeta = 0, xi = q'(0), a_d = a(0)",
        "gains": {"k1": 0.1, "k2": 5.0, "k3": 5.0, "k4": 2.0, "k5": 2.0, "k6": 2.0,
                  "k7": 1.0, "omega": 0.01, "gamma": 10.0, "p": 3.0 / 5.0, "eta": 10.0},
        "options": dict(OPTION_DEFAULTS),
    },
    # issue 7, docs/robust_preset.md (studies/ablation.py measures every change)
    "robust_1khz": {
        "description": "the paper's law run at 1 kHz: every printed gain but the observer's (gamma "
                       "10 -> 100); rate-aware command filter (omega_rate 0.15), 1/Je capped at 3, torque "
                       "limited inside the law to the actuator's [60, 30] N m with the observer seeing "
                       "the clipped torque, observer integrated over the elapsed interval and "
                       "corrected by the torque the plant reports as applied (JointState.effort)",
        "gains": {"k1": 0.1, "k2": 5.0, "k3": 5.0, "k4": 2.0, "k5": 2.0, "k6": 2.0,
                  "k7": 1.0, "omega": 0.01, "gamma": 100.0, "p": 3.0 / 5.0, "eta": 10.0},
        "options": {**OPTION_DEFAULTS, "omega_rate": 0.15, "inv_je_max": 3.0, "tau_limit": [60.0, 30.0],
                    "elapsed_dt": True, "applied_torque": True},
    },
}
_PRINTED = PRESETS["paper"]["gains"]
PRESETS |= {
    # issue 18, docs/npcsc.md: the baseline NPCSC (law="npcsc") with robust_1khz's discretisation where it
    # applies and none of its tuned gains; the printed gains (k1, k3, k5, k7 are zeroed by the law)
    "npcsc_1khz": {
        "description": "the baseline NPCSC (law npcsc, control_law.md section 6) at 1 kHz: the printed gains, "
                       "robust_1khz's discretisation where it applies (rate-aware command filter, omega_rate "
                       "0.15; torque limited inside the law to [60, 30] N m); no observer, so gamma, elapsed_dt "
                       "and applied_torque do not act, and no tracking map, so inv_je_max does not either. "
                       "It does not keep the velocity bound from the paper's start (docs/npcsc.md)",
        "gains": dict(_PRINTED),
        "options": {**OPTION_DEFAULTS, "omega_rate": 0.15, "tau_limit": [60.0, 30.0]},
    },
    # issue 18: the common tuning procedure (python -m studies.tuning --rounds 8 --batch 6: optuna TPE, seed
    # 18, 48 trials each, every trial at lc = 0.5 and 1 (the worse counts), 20 s at 1 kHz; IAE subject to 0
    # violations and CE <= the paper's; docs/npcsc.md). Gains to 4 significant digits.
    "npftcsc_tuned": {
        "description": "NPFTCSC at 1 kHz with robust_1khz's discretisation but without the 1/Je cap (eq. 16 as "
                       "printed, so eq. 21 holds), gains k2, k4, eta from studies/tuning.py (nominal plant); "
                       "under 20 % model error it crosses a bound from most starts near the paper's "
                       "(docs/robustness.md)",
        "gains": {**_PRINTED, "gamma": 100.0, "k2": 7.991, "k4": 5.829, "eta": 3.864},
        "options": {**OPTION_DEFAULTS, "omega_rate": 0.15, "tau_limit": [60.0, 30.0],
                    "elapsed_dt": True, "applied_torque": True},
    },
    "npcsc_tuned": {
        "description": "the baseline NPCSC (law npcsc) with npcsc_1khz's discretisation, gains k2, k4, eta "
                       "from studies/tuning.py",
        "gains": {**_PRINTED, "k2": 5.04, "k4": 19.41, "eta": 707.1},
        "options": {**OPTION_DEFAULTS, "omega_rate": 0.15, "tau_limit": [60.0, 30.0]},
    },
}


def preset(name: str) -> dict:
    """A copy of preset ``name`` (``ValueError`` naming the known ones)."""
    try:
        entry = PRESETS[name]
    except KeyError:
        raise ValueError(f"preset: unknown preset {name!r} (known: {', '.join(sorted(PRESETS))})") from None
    return {"description": entry["description"], "gains": dict(entry["gains"]),
            "options": {**OPTION_DEFAULTS, **entry.get("options", {})}}
