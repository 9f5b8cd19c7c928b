"""The campaign's offline part: batched supervised runs on the model plant (no ROS).

All through ``ftc_controller.core.supervised.simulate_supervised`` (supervisor, the paper's law,
the recovery law, RK4 plant of Section 4 of [1] with the scenario's ``d(t)``, the actuator
clipped to the torque limits), ``batch`` runs per call, with a progress bar over the runs:

- :func:`starts_inside`: random starts uniform inside the position and velocity bounds at
  ``t = 0``; each start is also classified by ``core.recovery.viable`` (can any controller
  within the torque limits keep it inside its position bounds? ``braking_decel`` with
  ``kappa = 1``, the physical room);
- :func:`starts_outside`: random states outside the bounds: positions up to ``past`` rad
  beyond a bound, velocities up to ``speed`` rad/s, every row outside at least one bound;
- :func:`outages`: controller outages (the last torque held for the simulator's
  ``command_timeout`` 0.1 s, then zero) of the realtime stalls' lengths at random phases,
  beside a ``none`` row (no outage: the nominal run).

Each returns one result per run with the keys of :func:`.judge.judge` that the tables read
(``violations``, ``time_outside_after_end``, ``time_to_funnel``, ``end_inside``,
``max_excursion``, ``max_abs_tau``), so the realtime and the offline tables read alike.
(This replaces ``scripts/supervised_check.py``: its ``starts`` and ``outages`` checks.)

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Section 4.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_controller.core.recovery import braking_decel, viable
from ftc_controller.core.supervised import Faults, simulate_supervised
from ftc_tools.progress import bar

from .report import summarise

__all__ = ["batched", "starts_inside", "starts_outside", "outages", "offline_campaign", "OUTAGE_LENGTHS"]

#: outage lengths [s]: the realtime campaign's controller stalls
OUTAGE_LENGTHS = (0.05, 0.1, 0.15, 0.3, 1.0, 3.0)


def _disturbance_bound(sc) -> np.ndarray:
    """``max |d(t)|`` per joint over ten periods of ``2 pi`` (as ``simulate_supervised``)."""
    return np.max(np.abs(sc.disturbance.value(np.linspace(0.0, 20.0 * np.pi, 4001))), axis=0)


def batched(sc, *, q0, dq0, start, length, duration: float, preset: str, batch: int, desc: str) -> list[dict]:
    """``simulate_supervised`` over the rows of ``q0``, ``dq0`` (``(R, n)``) and ``start``, ``length``
    (``(R,)``, nan start: no outage), ``batch`` rows per call; one result dict per row."""
    rows = q0.shape[0]
    out: list[dict] = []
    with bar(rows, desc, unit="run") as progress:
        for a in range(0, rows, batch):
            b = min(a + batch, rows)
            r = simulate_supervised(sc, preset=preset, q0=q0[a:b], dq0=dq0[a:b], duration=duration,
                                    faults=Faults(start=start[a:b], length=length[a:b]))
            m = r.metrics
            for i in range(b - a):
                out.append({
                    "violations": {"position": int(m["violations"]["position"][i]),
                                   "velocity": int(m["violations"]["velocity"][i]),
                                   "tracking": int(m["violations"]["tracking"][i])},
                    "time_outside_after_end": float(m["time_to_inside"][i]),
                    "time_to_funnel": float(m["time_to_funnel"][i]),
                    "end_inside": bool(m["end_inside"][i]), "max_excursion": float(m["max_excursion"][i]),
                    "max_abs_tau": m["max_abs_tau"][i].tolist(), "IAE": float(m["IAE"][i]),
                    "replans": int(m["replans"][i]),
                })
            progress.update(b - a)
    return out


def _none(rows: int) -> tuple[np.ndarray, np.ndarray]:
    return np.full(rows, math.nan), np.zeros(rows)


def starts_inside(sc, *, runs: int, seed: int, duration: float, preset: str, batch: int) -> list[dict]:
    """``runs`` starts uniform inside the position and velocity bounds at ``t = 0`` (module doc).

    Each result also has ``viable`` (``core.recovery.viable`` at the physical braking room).
    """
    rng = np.random.default_rng(seed)
    x = sc.signals.sample(0.0)
    q0 = rng.uniform(x.pos_lo, x.pos_hi, (runs, sc.n))
    dq0 = rng.uniform(x.vel_lo, x.vel_hi, (runs, sc.n))
    ok = viable(q0, dq0, x, braking_decel(sc.model, [60.0, 30.0], _disturbance_bound(sc), kappa=1.0))
    res = batched(sc, q0=q0, dq0=dq0, start=_none(runs)[0], length=_none(runs)[1], duration=duration,
                  preset=preset, batch=batch, desc="offline starts inside")
    for r, v in zip(res, ok):
        r["viable"] = bool(v)
    return res


def starts_outside(sc, *, runs: int, seed: int, duration: float, preset: str, batch: int,
                   past: float = 3.0, speed: float = 10.0) -> list[dict]:
    """``runs`` states outside the bounds at ``t = 0``: ``q`` uniform from ``past`` rad below the lower
    to ``past`` rad above the upper position bound, ``dq`` uniform in ``[-speed, speed]``, rows
    with every joint inside every bound drawn again. Each result also has ``start_excursion``
    (rad past a position bound at ``t = 0``, 0 when only a velocity is outside)."""
    rng = np.random.default_rng(seed)
    x = sc.signals.sample(0.0)
    q0 = np.zeros((0, sc.n))
    dq0 = np.zeros((0, sc.n))
    while q0.shape[0] < runs:
        q = rng.uniform(x.pos_lo - past, x.pos_hi + past, (runs, sc.n))
        dq = rng.uniform(-speed, speed, (runs, sc.n))
        inside = np.all((q > x.pos_lo) & (q < x.pos_hi) & (dq > x.vel_lo) & (dq < x.vel_hi), axis=-1)
        q0, dq0 = np.vstack([q0, q[~inside]])[:runs], np.vstack([dq0, dq[~inside]])[:runs]
    start_exc = np.maximum(np.max(np.maximum(x.pos_lo - q0, q0 - x.pos_hi), axis=-1), 0.0)
    res = batched(sc, q0=q0, dq0=dq0, start=_none(runs)[0], length=_none(runs)[1], duration=duration,
                  preset=preset, batch=batch, desc="offline starts outside")
    for r, e in zip(res, start_exc):
        r["start_excursion"] = float(e)
    return res


def outages(sc, *, lengths=OUTAGE_LENGTHS, runs: int, seed: int, duration: float, preset: str, batch: int,
            phases: tuple[float, float] = (1.0, 5.5)) -> dict[str, list[dict]]:
    """``runs`` outages per length at phases uniform in ``phases`` [s], from the scenario's start, and
    one ``none`` run; ``{row name: results}`` (``outage_0.3s``, ...), each result with ``phase``."""
    rng = np.random.default_rng(seed)
    names = ["none"] + [f"outage_{L:g}s" for L in lengths]
    start = np.concatenate([[math.nan], rng.uniform(*phases, len(lengths) * runs)])
    length = np.concatenate([[0.0], np.repeat(np.asarray(lengths, dtype=float), runs)])
    rows = start.size
    q0 = np.broadcast_to(np.asarray(sc.q0, dtype=float), (rows, sc.n))
    dq0 = np.broadcast_to(np.asarray(sc.dq0, dtype=float), (rows, sc.n))
    res = batched(sc, q0=q0, dq0=dq0, start=start, length=length, duration=duration, preset=preset,
                  batch=batch, desc="offline outages")
    out: dict[str, list[dict]] = {n: [] for n in names}
    for i, r in enumerate(res):
        r["phase"] = None if math.isnan(start[i]) else float(start[i])
        out[names[0] if i == 0 else names[1 + (i - 1) // runs]].append(r)
    return out


def offline_campaign(sc, *, starts: int, outside: int, outage_runs: int, seed: int, preset: str, batch: int,
                     starts_duration: float = 5.0, outside_duration: float = 8.0,
                     outage_duration: float = 12.0, lengths=OUTAGE_LENGTHS,
                     phases: tuple[float, float] = (1.0, 5.5)) -> tuple[dict, dict]:
    """The three offline parts; ``(tables, runs)``. ``phases``: the outages' start range [s].

    ``tables``: ``{"starts": {"inside the bounds": row, "outside the bounds": row}, "outages":
    {"none": row, "outage_0.05s": row, ...}}`` (rows of :func:`.report.summarise`; the inside row
    also counts ``viable`` starts and ``viable_crossing``, viable starts with a violation; the
    ``none`` row has the nominal run's ``IAE``). ``runs``: every run's result.
    """
    common = dict(seed=seed, preset=preset, batch=batch)
    inside = starts_inside(sc, runs=starts, duration=starts_duration, **common)
    out = starts_outside(sc, runs=outside, duration=outside_duration, **common)
    outs = outages(sc, lengths=lengths, runs=outage_runs, duration=outage_duration, phases=phases, **common)
    row = summarise(inside)
    row.update(viable=sum(r["viable"] for r in inside),
               viable_crossing=sum(r["viable"] and r["violations"]["position"] + r["violations"]["velocity"] > 0
                                   for r in inside))
    tables = {"starts": {"inside the bounds": row, "outside the bounds": summarise(out)},
              "outages": {name: summarise(rs) for name, rs in outs.items()}}
    tables["outages"]["none"]["IAE"] = outs["none"][0]["IAE"]
    return tables, {"starts_inside": inside, "starts_outside": out, "outages": outs}
