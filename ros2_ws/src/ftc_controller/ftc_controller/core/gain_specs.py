"""The law's own check of its gains and discretisation options (``LawConfig``).

What :class:`.law.LawConfig` accepts, the gains through their specs
(``gains.yaml``, read by :mod:`arm_scenario.spec`): wider than the node's
parameter schema (``ftc_controller/parameters.yaml``, whose ranges are what a
live request may set, and which lie inside these), because studies and
batches run the core with gains a node would refuse (``k2 = 0``, ``p = 1``,
arrays of gains). Errors name the field
(``gains.k2``, ``options.tau_limit``) and the value. numpy only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arm_scenario.spec import load_specs

from .presets import GAIN_NAMES, OPTION_DEFAULTS, OPTIONS

__all__ = ["LAW_GAIN_SPECS", "checked_gains", "checked_options"]

#: What the law accepts per gain (``gains.yaml`` beside this module): sign and upper end.
LAW_GAIN_SPECS = {s.name: s for s in load_specs(Path(__file__).resolve().parent / "gains.yaml",
                                                scenario={})}
if set(LAW_GAIN_SPECS) != set(GAIN_NAMES):
    raise RuntimeError(f"gains.yaml: entries {sorted(LAW_GAIN_SPECS)} are not the gains {GAIN_NAMES}")


def checked_gains(gains: dict) -> dict:
    """Every gain of :data:`.presets.GAIN_NAMES`, checked against :data:`LAW_GAIN_SPECS`: a
    finite number (or array, one value per run of a batch), ``omega, gamma, p > 0``, the
    others ``>= 0``, ``p <= 1`` (eqs. 6, 13-18). ``ValueError`` names ``gains.<name>`` and
    the value."""
    out = {}
    for name in GAIN_NAMES:
        if name not in gains:
            raise ValueError(f"gains.{name}: missing")
        value = gains[name]
        if isinstance(value, bool):
            raise ValueError(f"gains.{name}: must be a number, got {value!r}")
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"gains.{name}: must be a number, got {value!r}") from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"gains.{name}: must be finite, got {value!r}")
        spec = LAW_GAIN_SPECS[name]
        lo, hi = spec.range
        strict = spec.lo_open
        if np.any(arr <= lo) if strict else np.any(arr < lo):
            raise ValueError(f"gains.{name}: must be {'positive' if strict else 'non-negative'}, got {value!r}")
        if np.any(arr > hi):
            raise ValueError(f"gains.{name}: the {spec.description} must be in (0, {hi:g}], got {value!r}")
        out[name] = float(arr) if arr.ndim == 0 else arr
    extra = set(gains) - set(GAIN_NAMES)
    if extra:
        raise ValueError(f"gains.{sorted(extra)[0]}: unknown gain (known: {', '.join(GAIN_NAMES)})")
    return out


def checked_options(options: dict, n: int = 2) -> dict:
    """The discretisation options, :data:`.presets.OPTION_DEFAULTS` filled in, checked and
    normalised (floats, bools, ``tau_limit`` one per joint of the ``n``, ``d_hat0`` one or
    ``n`` numbers). ``ValueError`` names
    ``options.<key>`` and the value."""
    out = dict(OPTION_DEFAULTS)
    for key, value in options.items():
        if key not in OPTIONS:
            raise ValueError(f"options.{key}: unknown option (known: {', '.join(OPTIONS)})")
        out[key] = value
    if out["filter"] not in ("euler", "exact"):
        raise ValueError(f"options.filter: must be 'euler' or 'exact', got {out['filter']!r}")
    cap = out["inv_je_max"]
    if isinstance(cap, bool) or not isinstance(cap, (int, float)) or not cap > 0:
        raise ValueError(f"options.inv_je_max: must be a positive number or inf, got {cap!r}")
    out["inv_je_max"] = float(cap)
    d0 = np.asarray(out["d_hat0"], dtype=float)
    if d0.ndim > 1 or (d0.ndim == 1 and d0.shape[0] != n) or not np.all(np.isfinite(d0)):
        raise ValueError(f"options.d_hat0: must be one finite number or {n}, got {out['d_hat0']!r}")
    if not isinstance(out["tracking_map"], (bool, int, float)) or out["tracking_map"] not in (0, 1):
        raise ValueError(f"options.tracking_map: must be true or false, got {out['tracking_map']!r}")
    out["tracking_map"] = bool(out["tracking_map"])
    kappa = out["omega_rate"]
    if isinstance(kappa, bool) or not isinstance(kappa, (int, float)) or not (math.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"options.omega_rate: must be a finite number >= 0 (0: off), got {kappa!r}")
    out["omega_rate"] = float(kappa)
    lim = out["tau_limit"]
    try:
        arr = np.broadcast_to(np.asarray(lim, dtype=float), (n,)) if np.ndim(lim) <= 1 else None
    except (TypeError, ValueError):
        arr = None
    if isinstance(lim, bool) or arr is None or np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"options.tau_limit: must be one positive number or {n} (inf: no limit), got {lim!r}")
    out["tau_limit"] = tuple(float(v) for v in arr)
    for key in ("elapsed_dt", "applied_torque"):
        if not isinstance(out[key], (bool, int, float)) or out[key] not in (0, 1):
            raise ValueError(f"options.{key}: must be true or false, got {out[key]!r}")
        out[key] = bool(out[key])
    floor = out["margin_floor"]
    if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not 0.0 < floor < 0.01:
        raise ValueError(f"options.margin_floor: must be in (0, 0.01), got {floor!r}")
    out["margin_floor"] = float(floor)
    return out

