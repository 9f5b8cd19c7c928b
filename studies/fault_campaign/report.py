"""The campaign's tables (one row per fault), as markdown and JSON, and the figure of one recovery.

A row (:func:`summarise`) over the runs of one fault, realtime or offline alike:

- ``runs``, ``zero_violations`` (runs with no state on or outside a position or velocity
  bound), ``end_inside`` (runs whose last state is strictly inside every bound);
- ``time_outside_after_end`` and ``time_to_funnel``: ``max`` and ``median`` over the runs
  that got back [s], and ``never``: how many did not (nan in a run);
- ``max_excursion``: the largest distance past a position bound over the runs [rad];
- ``max_abs_tau``: the largest torque per joint [N m].
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ftc_controller.supervisor import MODES

__all__ = ["summarise", "markdown_table", "write_json", "recovery_figure", "COLUMNS"]

#: (header, row key, how it is printed) of :func:`markdown_table`
COLUMNS = (
    ("runs", "runs", "{}"),
    ("0 violations", "zero_violations", "{}"),
    ("outside after the fault ends [s] max (median)", "time_outside_after_end", None),
    ("to the configured funnel after that [s] max (median)", "time_to_funnel", None),
    ("largest excursion [rad]", "max_excursion", "{:.3f}"),
    ("end inside", "end_inside", "{}"),
    ("max abs tau [N m]", "max_abs_tau", None),
)


def _spread(values) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    ok = v[np.isfinite(v)]
    return {"max": float(ok.max()) if ok.size else None, "median": float(np.median(ok)) if ok.size else None,
            "never": int(v.size - ok.size)}


def summarise(results: list[dict]) -> dict:
    """One row of the table from the runs' results (module doc); JSON-ready."""
    viol = [r["violations"]["position"] + r["violations"]["velocity"] for r in results]
    tau = np.max(np.array([r["max_abs_tau"] for r in results], dtype=float), axis=0) if results else []
    return {
        "runs": len(results), "zero_violations": int(sum(v == 0 for v in viol)),
        "end_inside": int(sum(bool(r["end_inside"]) for r in results)),
        "time_outside_after_end": _spread(r["time_outside_after_end"] for r in results),
        "time_to_funnel": _spread(r["time_to_funnel"] for r in results),
        "max_excursion": max((float(r["max_excursion"]) for r in results), default=0.0),
        "max_abs_tau": [round(float(x), 2) for x in tau],
    }


def _cell(row: dict, key: str, fmt: str | None) -> str:
    v = row.get(key)
    if fmt is not None:
        return fmt.format(v)
    if key == "max_abs_tau":
        return ", ".join(f"{x:.1f}" for x in v)
    if v["max"] is None:
        return f"never ({v['never']})"
    text = f"{v['max']:.3f} ({v['median']:.3f})"
    return text + (f", never in {v['never']}" if v["never"] else "")


def markdown_table(rows: dict[str, dict], title: str, extra: tuple = ()) -> str:
    """``rows`` (``{name: summarise(...)}``) as a markdown table under ``### title``.

    ``extra``: more ``(header, key, format)`` columns, read from each row.
    """
    cols = COLUMNS + tuple(extra)
    lines = [f"### {title}", "", "| fault | " + " | ".join(c[0] for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for name, row in rows.items():
        cells = [_cell(row, key, fmt) if row.get(key) is not None else "-" for _, key, fmt in cols]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _clean(o):
    """NaN/inf -> None, numpy -> Python, for strict JSON."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_json(path, doc: dict) -> Path:
    """``doc`` as indented strict JSON (nan and inf written as null) in ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(doc), indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return path


def recovery_figure(path, *, t, q, dq, signals, mode_t, mode, window, title: str) -> Path:
    """Positions and velocities with their bounds, and the supervisor's mode, around one recovery.

    Parameters
    ----------
    t, q, dq : arrays ``(T,)``, ``(T, n)``
        The run's states (sim time); no line is drawn across a gap in ``t``.
    signals : arm_scenario.signals.Signals
        Bounds to draw.
    mode_t, mode : sequences
        The mode as a step function: ``mode[k]`` (name) from ``mode_t[k]`` on.
    window : (float, float)
        The fault (sim time), shaded.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(t, dtype=float)
    s = signals.sample(t)
    q, dq = np.array(q, dtype=float), np.array(dq, dtype=float)
    gap = np.concatenate(([False], np.diff(t) > 1.5 * np.median(np.diff(t))))
    q[gap], dq[gap] = np.nan, np.nan          # no line drawn across states the probe has not got
    n = q.shape[1]
    fig, axes = plt.subplots(2 * n + 1, 1, sharex=True, figsize=(9, 2.0 * (2 * n + 1)))
    for j in range(n):
        for ax, x, lo, hi, what in ((axes[j], q[:, j], s.pos_lo[:, j], s.pos_hi[:, j], f"q{j + 1} [rad]"),
                                    (axes[n + j], dq[:, j], s.vel_lo[:, j], s.vel_hi[:, j], f"dq{j + 1} [rad/s]")):
            ax.plot(t, x, lw=1.0, label=what.split()[0])
            ax.plot(t, lo, "r--", lw=0.8)
            ax.plot(t, hi, "r--", lw=0.8, label="bounds")
            span = max(float(np.max(hi) - np.min(lo)), 1e-3)
            ax.set_ylim(min(float(np.min(lo)), float(np.nanpercentile(x, 1))) - 0.2 * span,
                        max(float(np.max(hi)), float(np.nanpercentile(x, 99))) + 0.2 * span)
            ax.set_ylabel(what)
            ax.axvspan(*window, color="0.85")
    axes[0].legend(loc="upper right", fontsize=7)
    names = [MODES[k] for k in sorted(MODES)]
    if not len(mode):
        mode_t, mode = [float(t[0])], [names[0]]
    axes[-1].step(list(mode_t) + [float(t[-1])], [names.index(m) for m in mode] + [names.index(mode[-1])],
                  where="post")
    axes[-1].set_yticks(range(len(names)), names)
    axes[-1].axvspan(*window, color="0.85")
    axes[-1].set_xlabel("sim time [s]")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
