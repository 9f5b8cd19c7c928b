"""The soak run of ``studies/soak.py``: the recorded realtime system for minutes, sampled each second.

Simulator (realtime, 1 kHz), controller and recorder run as processes, as
``start_system.py`` runs them. Each second the run samples every process's
resident memory and CPU (psutil) and the loop's rate from the simulator's
own statistics (``/arm_sim/stats``, 1 Hz: steps over wall time between two
messages), plus the controller's answer rate (``/ftc_controller/stats``:
states stepped per second) and the bag's size.

When the controller has been disengaged for ``reset_after`` seconds (the arm
left its bounds and fell: Assumption 1 forbids engaging outside them), the
run calls ``/arm_sim/reset`` like an operator restarting the episode, so
that the controller's whole law keeps running for the length of the soak;
the resets are counted and reported (0 disables).

Verdict (:func:`verdict`): after a warm-up (default 30 s), every process's
memory grows by at most 20 MB (mean of the last 10 samples minus the mean of
the first 10 after the warm-up), and the mean rate of the last minute is
within 0.5 % of the mean of the first minute after the warm-up. The
controller's answer rate is reported beside it (on a shared machine it
follows the machine's load, not the system's health).
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

from . import procs
from .probe import SystemProbe

__all__ = ["run_soak", "verdict", "write_csv", "write_png", "MEMORY_GROWTH_MB", "RATE_TOLERANCE"]

MEMORY_GROWTH_MB = 20.0
RATE_TOLERANCE = 0.005
_NODES = ("arm_sim", "ftc_controller", "recorder")


def _dir_mb(path: Path) -> float:
    try:
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2**20
    except OSError:
        return float("nan")


def _rate(stats: list[dict], key: str, wall: str, seen: int) -> float | None:
    """``d key / d wall`` between the last two messages of ``stats``; None if none came
    since ``seen`` messages (the previous sample) or the counters restarted (a reset)."""
    if len(stats) < 2 or len(stats) <= seen:
        return None
    a, b = stats[-2], stats[-1]
    dt = b[wall] - a[wall]
    if dt <= 0 or b[key] < a[key] or b.get("resets", 0) != a.get("resets", 0):
        return None
    return (b[key] - a[key]) / dt


def run_soak(minutes: float, out: Path, *, params: dict, warmup_s: float = 30.0,
             reset_after: float = 2.0, say=print) -> dict:
    """Run the system for ``minutes``; the per-second rows, the final statistics, the verdict."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env = procs.system_env()
    total = minutes * 60.0
    rows: list[dict] = []
    started: list[procs.NodeProcess] = []
    try:
        rec = procs.recorder(env, out / "logs", out / "bag")
        started.append(rec)
        if not rec.wait_for_log("recording", procs.START_TIMEOUT_S):
            raise RuntimeError(f"the recorder did not start:\n{rec.log()[-2000:]}")
        ctl = procs.controller(env, out / "logs", **params)
        sim = procs.simulator(env, out / "logs", clock="realtime", duration=0.0,
                              wait_for_controller=procs.START_TIMEOUT_S, wait_for_readers=2,
                              stats_file=str(out / "arm_sim_stats.json"))
        started += [ctl, sim]
        meters = {"arm_sim": procs.ProcessMeter(sim.pid), "ftc_controller": procs.ProcessMeter(ctl.pid),
                  "recorder": procs.ProcessMeter(rec.pid)}
        with SystemProbe(env, joint_states=False, commands=False) as probe:
            if not sim.wait_for_log("controller found", procs.START_TIMEOUT_S + 5):
                raise RuntimeError(f"the simulator did not see the controller:\n{sim.log()[-2000:]}")
            say(f"soak: running {minutes:g} min (warm-up {warmup_s:g} s), sampling every second; "
                f"output in {out}")
            t0 = time.monotonic()
            next_at = t0
            last_cpu = {}
            last_say = t0
            seen = {"sim": 0, "ctl": 0}
            resets = []
            idle_since = None
            while True:
                next_at += 1.0
                time.sleep(max(0.0, next_at - time.monotonic()))
                now = time.monotonic()
                dead = [p.name for p in started if not p.alive()]
                if dead:
                    raise RuntimeError(f"{', '.join(dead)} exited during the soak: "
                                       + " | ".join(p.log()[-800:] for p in started if not p.alive()))
                row = {"t_s": round(now - t0, 2)}
                for name, m in meters.items():
                    s = m.sample()
                    if s is None:
                        continue
                    row[f"rss_mb_{name}"] = round(s[2] / 2**20, 2)
                    prev = last_cpu.get(name)
                    row[f"cpu_pct_{name}"] = (round(100.0 * (s[1] - prev[1]) / (s[0] - prev[0]), 1)
                                              if prev and s[0] > prev[0] else None)
                    last_cpu[name] = s
                sim_stats = probe.snapshot("sim_stats")
                ctl_stats = probe.snapshot("controller_stats")
                r = _rate(sim_stats, "steps", "wall_time", seen["sim"])
                row["sim_rate_hz"] = round(r, 3) if r is not None else None
                r = _rate(ctl_stats, "stepped", "wall_time", seen["ctl"])
                row["controller_rate_hz"] = round(r, 3) if r is not None else None
                seen = {"sim": len(sim_stats), "ctl": len(ctl_stats)}
                row["sim_steps"] = sim_stats[-1]["steps"] if sim_stats else None
                row["sim_late_steps"] = sim_stats[-1]["late_steps"] if sim_stats else None
                row["controller_stepped"] = ctl_stats[-1]["stepped"] if ctl_stats else None
                engaged = bool(ctl_stats[-1].get("engaged")) if ctl_stats else None
                row["engaged"] = engaged
                if engaged is False and reset_after > 0:
                    idle_since = now if idle_since is None else idle_since
                    if now - idle_since >= reset_after:
                        probe.reset_sim()
                        resets.append(round(now - t0, 2))
                        say(f"  {row['t_s']:7.1f} s: the controller has been disengaged for "
                            f"{reset_after:g} s: /arm_sim/reset ({len(resets)} so far)")
                        idle_since = None
                else:
                    idle_since = None
                row["resets"] = len(resets)
                row["bag_mb"] = round(_dir_mb(out / "bag"), 2)
                row["load1"] = round(os.getloadavg()[0], 2)
                rows.append(row)
                if now - last_say >= 30.0:
                    last_say = now
                    say(f"  {row['t_s'] / 60:5.1f} / {minutes:g} min: rate {row['sim_rate_hz']} Hz, "
                        f"controller {row['controller_rate_hz']} Hz, RSS "
                        + ", ".join(f"{n} {row.get(f'rss_mb_{n}')}" for n in _NODES)
                        + f" MB, bag {row['bag_mb']} MB, load {row['load1']}")
                if now - t0 >= total:
                    break
        codes = {"arm_sim": sim.stop(), "ftc_controller": ctl.stop(), "recorder": rec.stop(timeout=120)}
    finally:
        for p in started:
            p.close()
        procs.release_env(env)
    try:
        final_sim = json.loads((out / "arm_sim_stats.json").read_text())
    except (OSError, ValueError):
        final_sim = None
    v = verdict(rows, warmup_s=warmup_s)
    engaged = [r["engaged"] for r in rows if r["t_s"] >= warmup_s and r.get("engaged") is not None]
    return {"minutes": minutes, "warmup_s": warmup_s, "params": params, "rows": rows,
            "exit_codes": codes, "final_sim_stats": final_sim, "verdict": v, "out": str(out),
            "resets": resets, "reset_after_s": reset_after,
            "engaged_pct": round(100.0 * sum(engaged) / len(engaged), 1) if engaged else None}


def _mean(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def verdict(rows: list[dict], *, warmup_s: float = 30.0, growth_mb: float = MEMORY_GROWTH_MB,
            rate_tol: float = RATE_TOLERANCE) -> dict:
    """Pass/fail of a soak from its rows (see the module doc)."""
    after = [r for r in rows if r["t_s"] >= warmup_s]
    out: dict = {"checks": {}, "passed": True}
    if len(after) < 130:
        out["passed"] = False
        out["checks"]["length"] = f"only {len(after)} s after the warm-up: need at least 130 s"
        return out
    for name in _NODES:
        key = f"rss_mb_{name}"
        first, last = _mean([r.get(key) for r in after[:10]]), _mean([r.get(key) for r in after[-10:]])
        if first is None or last is None:
            out["checks"][f"memory {name}"] = {"passed": False, "reason": "no samples"}
            out["passed"] = False
            continue
        growth = last - first
        ok = growth <= growth_mb
        out["checks"][f"memory {name}"] = {"first_mb": round(first, 2), "last_mb": round(last, 2),
                                           "growth_mb": round(growth, 2), "limit_mb": growth_mb,
                                           "passed": ok}
        out["passed"] &= ok
    t_first = after[0]["t_s"]
    t_last = after[-1]["t_s"]
    for key, judged in (("sim_rate_hz", True), ("controller_rate_hz", False)):
        first = _mean([r.get(key) for r in after if r["t_s"] < t_first + 60.0])
        last = _mean([r.get(key) for r in after if r["t_s"] > t_last - 60.0])
        if first is None or last is None or first <= 0:
            out["checks"][key] = {"passed": False if judged else None, "reason": "no rate samples"}
            out["passed"] &= not judged
            continue
        change = (last - first) / first
        ok = abs(change) <= rate_tol
        out["checks"][key] = {"first_minute": round(first, 3), "last_minute": round(last, 3),
                              "change_pct": round(100.0 * change, 3),
                              "limit_pct": 100.0 * rate_tol,
                              "passed": ok if judged else None,
                              **({} if judged else {"note": "reported, not judged"})}
        if judged:
            out["passed"] &= ok
    return out


def write_csv(rows: list[dict], path: Path) -> Path:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


def write_png(rows: list[dict], path: Path, *, warmup_s: float, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def series(key):
        pts = [(r["t_s"] / 60.0, r[key]) for r in rows if r.get(key) is not None]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for name in _NODES:
        ax1.plot(*series(f"rss_mb_{name}"), label=name)
    ax1.set_ylabel("RSS [MB]")
    ax1.axvline(warmup_s / 60.0, color="grey", linestyle=":", label="end of warm-up")
    ax1.legend(loc="best")
    ax1.grid(True, alpha=0.3)
    ax2.plot(*series("sim_rate_hz"), label="simulator steps/s")
    ax2.plot(*series("controller_rate_hz"), label="controller states stepped/s", alpha=0.7)
    ax2.set_ylabel("rate [Hz]")
    ax2.set_xlabel("time [min]")
    ax2.axvline(warmup_s / 60.0, color="grey", linestyle=":")
    ax2.legend(loc="best")
    ax2.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
