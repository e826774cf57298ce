"""MuJoCo replay benchmark: speed against real time, the demo's per-step table, and the
six built-in plans' settled postures against the μ = 0 statics.

* **Speed**: the demo plan (obstacle-avoidance on paper-prototype) replayed at the default
  time step; simulated seconds per wall-clock second (> 1: faster than real time), with,
  side by side in the same process, a bare ``mj_step`` loop over the same number of steps
  on the same model (the engine's own cost: recording, profiles, lock toggles).
* **Per-step table** of the demo (the README's).
* **Statics agreement** (the issue's check, all six built-in plans; the test suite runs
  a subset): μ = 0, bends slowed ×5, every step's settled posture against the μ = 0 statics
  re-simulation; largest deviation per plan (target < 0.05°).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _bare_steps(robot: Any, steps: int) -> float:
    """Seconds for ``steps`` plain mj_step calls on the replay model (all joints free)."""
    from rtrkit.export.sim import ReplayModel

    m = ReplayModel(robot, locked=np.zeros(robot.n_joints, dtype=bool))
    mj = m._mj
    t0 = time.perf_counter()
    mj.mj_step(m.model, m.data, nstep=steps)
    return time.perf_counter() - t0


def main() -> dict[str, Any]:
    from rtrkit.planning.planner import plan
    from rtrkit.planning.resimulate import resimulate
    from rtrkit.planning.scenario import SCENARIOS, demo_scenario
    from rtrkit.sim.replay import ReplayOptions, replay

    demo = plan(demo_scenario(), statics=False)
    resimulate(demo, mu=0.0)  # JIT warm-up of the statics
    best = None
    for _ in range(3):
        r = replay(demo)
        if best is None or r.trajectory.wall_time_s < best.trajectory.wall_time_s:
            best = r
    assert best is not None
    tr = best.trajectory
    n_steps = round(best.simulated_time_s / tr.timestep_s)
    bare = min(_bare_steps(demo.scenario.robot, n_steps) for _ in range(3))
    print(
        f"demo replay: {best.simulated_time_s:.2f} s simulated in {tr.wall_time_s:.3f} s wall "
        f"= {best.realtime_ratio:.1f}x real time (time step {tr.timestep_s:g} s); bare mj_step "
        f"loop over {n_steps} steps: {bare:.3f} s (engine / bare = {tr.wall_time_s / bare:.2f})"
    )
    print(
        f"{'step':>4s} {'unlock':>7s} {'dev°':>8s} {'peak°/s':>8s} {'over°':>7s} "
        f"{'settle s':>8s} {'drift°':>8s} {'qs mm':>7s} {'dyn mm':>7s}  flag"
    )
    table = []
    for s in best.steps:
        settle = s["snap_settling_time_s"]
        row = (
            f"{s['step']:4d} {','.join(map(str, s['unlock'])):>7s} {s['max_deviation_deg']:8.4f} "
            f"{s['peak_speed_deg_s']:8.0f} {s['overshoot_deg']:7.2f} "
            f"{'moving' if settle is None else f'{settle:.2f}':>8s} {s['lock_drift_deg']:8.4f} "
            f"{s['quasi_static_min_clearance_m'] * 1e3:7.2f} {s['min_clearance_m'] * 1e3:7.2f}  "
            f"{'DYNAMIC COLLISION' if s['dynamic_collision'] else 'ok'}"
        )
        print(row)
        table.append(row)
    rows = []
    for name in SCENARIOS:
        p = plan(name, statics=False)
        ref = resimulate(p, mu=0.0).statics
        t0 = time.perf_counter()
        r = replay(p, ReplayOptions(bend_slowdown=5.0))
        wall = time.perf_counter() - t0
        dev = max(
            float(np.abs(np.asarray(s["theta_deg"]) - np.asarray(q["theta_deg"])).max())
            for s, q in zip(r.steps, ref["steps"], strict=True)
        )
        rows.append(
            {
                "scenario": name,
                "steps": len(p.steps),
                "max_deviation_deg": dev,
                "simulated_s": r.simulated_time_s,
                "wall_s": wall,
                "realtime_ratio": r.realtime_ratio,
                "max_lock_drift_deg": max(s["lock_drift_deg"] for s in r.steps),
                "dynamic_collision_steps": r.flagged_steps,
            }
        )
        print(
            f"{name:22s} steps {len(p.steps)}  max |replay - statics| {dev:.5f}°  "
            f"{r.simulated_time_s:6.2f} s sim in {wall:5.2f} s  lock drift "
            f"{rows[-1]['max_lock_drift_deg']:.4f}°  dynamic collisions {r.flagged_steps}"
        )
    worst = max(r["max_deviation_deg"] for r in rows)
    summary = [
        f"replay of the demo: {best.realtime_ratio:.1f}x real time ({best.simulated_time_s:.1f} s "
        f"in {tr.wall_time_s:.2f} s); engine / bare mj_step loop = {tr.wall_time_s / bare:.2f}",
        f"settled postures vs mu = 0 statics (bends x5 slower), all six plans: worst {worst:.5f}° "
        "(target < 0.05°)",
        "demo dynamic collisions at steps " + str(best.flagged_steps),
    ]
    return {
        "realtime_ratio": best.realtime_ratio,
        "engine_over_bare": tr.wall_time_s / bare,
        "demo_table": table,
        "rows": rows,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
