#!/usr/bin/env python3
"""Replay the timing of a realtime ROS run on the offline model plant (issue 7).

    python -m studies.replay_timing runs/.../bag --lc 1.0
    python -m studies.replay_timing runs/.../bag --lc 1.0 --gains gamma=200 --options elapsed_dt=false

From the bag: which JointStates the controller answered (the diagnostics' stamps) and, for every
simulator step, which answer it applied (the JointState ``effort`` of the next state, matched to
the answers' torques clipped to [60, 30] N m; a step with none matched gets zero torque, as after
the simulator's command timeout). The same pattern then drives ``core.law.step`` on the RK4 model
plant (2 sub-steps, torque held): the law under the real loop's skipped states and variable delay,
deterministic and free of the machine's load. Prints the delay histogram and the metrics.
"""

import sys

from studies._entry import enter_venv

if __name__ == "__main__":
    enter_venv()

import dataclasses  # noqa: E402
import math  # noqa: E402
import numpy as np  # noqa: E402
from ftc_tools.run_record import read_run  # noqa: E402
from ftc_controller.core.offline import plant_params, rk4_step  # noqa: E402
from ftc_controller.core.law import make_config, init_state, step  # noqa: E402
from ftc_controller.core.rbf import grid_layout  # noqa: E402
from arm_scenario.scenario import load_scenario, default_scenario_path  # noqa: E402
from arm_scenario import metrics  # noqa: E402


def timing(bagdir):
    run = read_run(bagdir, rebuild_metadata=False)
    js = run.joint_states
    tr = run.trace
    ts = np.round(np.asarray(js.stamp) / 1e-3).astype(int)          # state index of each JointState
    eff = np.asarray(js.effort)
    ans = np.round(tr["t"] / 1e-3).astype(int)                       # answered state indices
    tau = tr["tau"]
    # applied[k] = index into ans of the command applied over [k, k+1] (effort of state k+1), -1 = zero
    N = ts.max()
    e_by_k = {int(k): e for k, e in zip(ts, eff)}
    applied = np.full(N, -1)
    j = 0
    for k in range(N):
        e = e_by_k.get(k + 1)
        if e is None or not np.all(np.isfinite(e)):
            applied[k] = applied[k - 1] if k else -1
            continue
        # the answer whose (clipped) torque equals the effort, searching backwards from the newest answered <= k
        while j + 1 < len(ans) and ans[j + 1] <= k:
            j += 1
        found = -1
        for i in range(j, max(-1, j - 60), -1):
            if np.allclose(np.clip(tau[i], [-60, -30], [60, 30]), e, atol=1e-9):
                found = i
                break
        applied[k] = found
    return ans, applied


def replay(ans, applied, preset="robust_1khz", lc=1.0, options=None, T=None, gains=None):
    sc = load_scenario(default_scenario_path())
    model = dataclasses.replace(sc.model, lc1=lc, lc2=lc)
    dt = 1e-3
    cfg = make_config(law="npftcsc", preset=preset, model=model, rbf=grid_layout(**sc.rbf), signals=sc.signals,
                      dt=dt, options=options or {}, gains=gains or {})
    P = plant_params(model)
    N = len(applied) if T is None else int(T / dt)
    grid = sc.signals.sample(np.arange(N + 1) * dt)
    x = (float(sc.q0[0]), float(sc.q0[1]), float(sc.dq0[0]), float(sc.dq0[1]))
    states = {}
    cmds = {}
    state = None
    ans_set = {int(a): i for i, a in enumerate(ans)}
    rec = {k: [] for k in ("t", "q", "dq", "tau", "e1", "yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi")}
    for k in range(N):
        if k in ans_set:
            if state is None:
                state = init_state(k * dt, np.array(x[:2]), np.array(x[2:]), cfg, sample=grid[k])
            tau, state, d = step(k * dt, [x[0], x[1]], [x[2], x[3]], state, cfg, sample=grid[k])
            cmds[ans_set[k]] = (float(tau[0]), float(tau[1]))
            e1 = d["e1"]
        else:
            e1 = [np.nan, np.nan]
        a = applied[k]
        u = cmds.get(a, (0.0, 0.0)) if a >= 0 else (0.0, 0.0)
        u = (max(-60, min(60, u[0])), max(-30, min(30, u[1])))
        g = grid[k]
        rec["t"].append(k * dt); rec["q"].append(x[:2]); rec["dq"].append(x[2:]); rec["tau"].append(u); rec["e1"].append(e1)
        for f in ("yd", "pos_lo", "pos_hi", "vel_lo", "vel_hi", "trk_lo", "trk_hi"):
            rec[f].append(getattr(g, f))
        ds = [sc.disturbance.value(k * dt + i * dt / 4) for i in range(5)]
        f_ = lambda dd: (u[0] + dd[0], u[1] + dd[1])  # noqa: E731
        x = rk4_step(P, x, f_(ds[0]), f_(ds[1]), f_(ds[2]), dt / 2)
        x = rk4_step(P, x, f_(ds[2]), f_(ds[3]), f_(ds[4]), dt / 2)
        if not all(map(math.isfinite, x)):
            break
    tr = {k: np.array(v, dtype=float) for k, v in rec.items()}
    return metrics.summarize(tr, duration=len(tr["t"]) * dt, dt=dt)


def _kv(items):
    import yaml

    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key.strip()] = yaml.safe_load(value)
    return out


def main(argv) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="replay_timing.py", description=__doc__.split("\n\n")[0])
    p.add_argument("bag", help="bag directory of a realtime run (scripts/start_system.py)")
    p.add_argument("--lc", type=float, required=True, help="the run's centroid offsets lc1 = lc2 [m]")
    p.add_argument("--preset", default="robust_1khz", help="the run's controller preset (default %(default)s)")
    p.add_argument("--gains", nargs="*", default=[], metavar="K=V", help="gain overrides")
    p.add_argument("--options", nargs="*", default=[], metavar="K=V", help="option overrides")
    a = p.parse_args(argv)
    ans, applied = timing(a.bag)
    ok = applied >= 0
    dly = np.arange(len(applied))[ok] - ans[applied[ok]]
    hist = {int(v): int((dly == v).sum()) for v in range(0, 11)}
    print(f"answered states {len(ans)}, steps {len(applied)}, steps with no matched command {int((~ok).sum())}")
    print(f"delay (steps from the state answered to the step its torque was applied): {hist}, "
          f">10: {int((dly > 10).sum())}, max {int(dly.max())}")
    gains = {k: float(v) for k, v in _kv(a.gains).items()}
    m = replay(ans, applied, preset=a.preset, lc=a.lc, options=_kv(a.options), gains=gains)
    v = m["violations"]
    print(f"{a.preset} {gains or ''} {_kv(a.options) or ''}: violations P V T {v['position']} {v['velocity']} "
          f"{v['tracking']}, IAE {m['IAE']:.4f}, ISE {m['ISE']:.5f}, CE {m['CE']:.3f}, first {m['first_violation']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

