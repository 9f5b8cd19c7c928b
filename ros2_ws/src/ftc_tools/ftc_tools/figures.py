"""Figures 3-8 of [1] from traces (offline runs or bags), matplotlib with the Agg backend, no ROS.

``paper_figures({"NPCSC": trace, "NPFTCSC": trace}, out_dir)`` writes

- ``fig3.png`` joint positions ``x_1,i`` with the reference ``y_d,i`` and the position bounds;
- ``fig4.png`` joint velocities ``x_2,i`` with the velocity bounds;
- ``fig5.png`` actual tracking errors ``E_1,i = q_i - y_d,i``;
- ``fig6.png`` compensation error norms ``|v1|`` and ``|v2|`` (eqs. 11-12);
- ``fig7.png`` tracking errors ``e_1,i`` (eq. 9, mapped coordinates) in their prescribed bounds;
- ``fig8.png`` torques ``tau_i``;

each with one panel per joint (fig6: one per norm) and every controller
overlaid. A trace is a dict keyed by ``ftc_msgs_py.layouts.DIAGNOSTIC_FIELDS``
names, time axis first. A run that ended early (non-finite numbers) is drawn
up to its last finite sample and its end is marked; axis limits come from
the bounds and the samples before any map margin was floored, so the numbers
of a run past its bounds do not flatten the rest.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025, Figures 3-8.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["paper_figures", "FIGURES"]

#: file stem -> (caption, what is drawn)
FIGURES = {
    "fig3": "Joint positions x_1,i, reference y_d,i and position bounds (Fig. 3)",
    "fig4": "Joint velocities x_2,i and velocity bounds (Fig. 4)",
    "fig5": "Actual tracking errors E_1,i = q_i - y_d,i (Fig. 5)",
    "fig6": "Compensation error norms |v1|, |v2| (Fig. 6)",
    "fig7": "Tracking errors e_1,i (mapped) and prescribed bounds (Fig. 7)",
    "fig8": "Input torques tau_i (Fig. 8)",
}

_STYLE = [("tab:blue", "-"), ("tab:red", "--"), ("tab:green", "-."), ("tab:purple", ":")]


def paper_figures(traces: dict, out_dir, *, title: str = "") -> list[Path]:
    """Write Figures 3-8 for the given traces; returns the paths written.

    Parameters
    ----------
    traces : dict
        ``{label: trace}``, e.g. ``{"NPCSC": ..., "NPFTCSC": ...}``; every
        trace has at least ``t``, ``q``, ``dq``; the other panels are drawn
        from the fields present (``yd``, bounds, ``v1``, ``v2``, ``e1``,
        ``tau`` or ``tau_cmd``).
    out_dir : path
        Created if missing.
    title : str
        Prefix of every figure title (e.g. the rate and ``lc`` of the runs).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {label: _clean(tr) for label, tr in traces.items()}
    written = []
    for stem, caption in FIGURES.items():
        fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
        drawer = globals()[f"_{stem}"]
        drawer(axes, runs)
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=7)
            for label, tr in runs.items():
                if tr["ended"] is not None:
                    ax.axvline(tr["ended"], color="0.5", lw=0.8, ls=":")
        axes[-1].set_xlabel("t [s]")
        ended = [f"{label} ended at t = {tr['ended']:.4g} s (non-finite)"
                 for label, tr in runs.items() if tr["ended"] is not None]
        head = f"{title}: {caption}" if title else caption
        fig.suptitle(head + ("\n" + "; ".join(ended) if ended else ""), fontsize=9)
        fig.tight_layout()
        path = out / f"{stem}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


# ------------------------------------------------------------------ one function per figure


def _fig3(axes, runs):
    for i, ax in enumerate(axes):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            color, ls = _STYLE[n % len(_STYLE)]
            ax.plot(tr["t"], tr["q"][:, i], color=color, ls=ls, lw=1.0, label=f"x_1,{i + 1} {label}")
            lims.append((tr["q"][:, i], tr["healthy"]))
        tr = _first_with(runs, "yd")
        if tr is not None:
            ax.plot(tr["t"], tr["yd"][:, i], color="k", lw=0.8, ls="-", alpha=0.6, label=f"y_d,{i + 1}")
            lims.append((tr["yd"][:, i], None))
        lims += _bounds(ax, runs, "pos_lo", "pos_hi", i)
        _limits(ax, lims)
        ax.set_ylabel(f"x_1,{i + 1} [rad]")


def _fig4(axes, runs):
    for i, ax in enumerate(axes):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            color, ls = _STYLE[n % len(_STYLE)]
            ax.plot(tr["t"], tr["dq"][:, i], color=color, ls=ls, lw=1.0, label=f"x_2,{i + 1} {label}")
            lims.append((tr["dq"][:, i], tr["healthy"]))
        lims += _bounds(ax, runs, "vel_lo", "vel_hi", i)
        _limits(ax, lims)
        ax.set_ylabel(f"x_2,{i + 1} [rad/s]")


def _fig5(axes, runs):
    for i, ax in enumerate(axes):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            if "yd" not in tr:
                continue
            color, ls = _STYLE[n % len(_STYLE)]
            E1 = tr["q"][:, i] - tr["yd"][:, i]
            ax.plot(tr["t"], E1, color=color, ls=ls, lw=1.0, label=f"E_1,{i + 1} {label}")
            lims.append((E1, tr["healthy"]))
        ax.axhline(0.0, color="k", lw=0.5)
        _limits(ax, lims)
        ax.set_ylabel(f"E_1,{i + 1} [rad]")


def _fig6(axes, runs):
    for ax, name in zip(axes, ("v1", "v2")):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            if name not in tr:
                continue
            color, ls = _STYLE[n % len(_STYLE)]
            norm = np.sqrt(np.sum(tr[name] ** 2, axis=-1))
            ax.plot(tr["t"], norm, color=color, ls=ls, lw=1.0, label=f"|{name}| {label}")
            lims.append((norm, tr["healthy"]))
        _limits(ax, lims, floor=0.0)
        ax.set_ylabel(f"|{name}|")


def _fig7(axes, runs):
    for i, ax in enumerate(axes):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            if "e1" not in tr:
                continue
            color, ls = _STYLE[n % len(_STYLE)]
            ax.plot(tr["t"], tr["e1"][:, i], color=color, ls=ls, lw=1.0, label=f"e_1,{i + 1} {label}")
            lims.append((tr["e1"][:, i], tr["healthy"]))
        lims += _bounds(ax, runs, "trk_lo", "trk_hi", i)
        _limits(ax, lims)
        ax.set_ylabel(f"e_1,{i + 1}")


def _fig8(axes, runs):
    for i, ax in enumerate(axes):
        lims = []
        for n, (label, tr) in enumerate(runs.items()):
            tau = tr.get("tau", tr.get("tau_cmd"))
            if tau is None:
                continue
            color, ls = _STYLE[n % len(_STYLE)]
            ax.plot(tr["t"], tau[:, i], color=color, ls=ls, lw=1.0, label=f"tau_{i + 1} {label}")
            lims.append((tau[:, i], tr["healthy"]))
        _limits(ax, lims)
        ax.set_ylabel(f"tau_{i + 1} [N m]")


# ------------------------------------------------------------------ helpers


def _clean(trace: dict) -> dict:
    """Float arrays cut at the first non-finite state; ``ended`` = time of that sample or None."""
    t = np.asarray(trace["t"], dtype=float).reshape(-1)
    q = np.asarray(trace["q"], dtype=float)
    dq = np.asarray(trace["dq"], dtype=float)
    ok = np.all(np.isfinite(q) & np.isfinite(dq), axis=-1)
    n = t.shape[0] if np.all(ok) else int(np.argmin(ok))
    out = {"t": t[:n], "ended": None if n == t.shape[0] else float(t[n])}
    floored = np.asarray(trace.get("floored", np.zeros(t.shape, dtype=bool))).reshape(-1)[:n]
    out["healthy"] = floored == 0
    for name, value in trace.items():
        if name == "t":
            continue
        arr = np.asarray(value)
        if name != "floored" and arr.dtype.kind in "fiu" and arr.ndim == 2 and arr.shape[0] == t.shape[0]:
            out[name] = arr[:n].astype(float)
    return out


def _first_with(runs: dict, name: str):
    for tr in runs.values():
        if name in tr:
            return tr
    return None


def _bounds(ax, runs, lo_name, hi_name, i):
    tr = _first_with(runs, lo_name)
    if tr is None or hi_name not in tr:
        return []
    lo, hi = tr[lo_name][:, i], tr[hi_name][:, i]
    ax.plot(tr["t"], lo, color="k", lw=0.8, ls="--", label="bounds")
    ax.plot(tr["t"], hi, color="k", lw=0.8, ls="--")
    return [(lo, None), (hi, None)]


def _limits(ax, series, floor=None):
    """y limits from the finite values of the samples with no floored map margin, padded.

    ``series`` holds ``(values, mask)`` pairs (mask None: every sample). Once a
    state is on or past a bound the law's numbers can grow without limit: they
    are drawn, but they do not set the scale.
    """
    vals = []
    for values, mask in series:
        v = np.asarray(values, dtype=float).ravel()
        if mask is not None and np.any(mask):
            v = v[np.asarray(mask, dtype=bool).ravel()[:v.size]]
        vals.append(v)
    vals = np.concatenate(vals) if vals else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return
    lo, hi = float(np.min(vals)), float(np.max(vals))
    if floor is not None:
        lo = min(lo, floor)
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    ax.set_ylim(lo - pad, hi + pad)
