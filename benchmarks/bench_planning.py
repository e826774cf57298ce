"""Planning benchmark: planning time per built-in scenario (target < 2 s), plan durations.

Side by side in one process:

* the planner as shipped (weight 2, then refinement passes at 1.5, 1.2, 1 on up to
  ``improve_expansions`` (200) expansions in all) against the first weight-2 pass alone
  (``improve_expansions: 0``): planning time and plan duration;
* the step certification used by the planner (branch and bound on the joint-space box)
  against uniform dense sampling at the same resolution (0.5 mm point motion between
  samples), on the steps of every plan: time ratio.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _best_of(fn: Any, repeat: int = 3) -> tuple[float, Any]:
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return float(best), out


def _dense_certify(model: Any, before: Any, snapped: Any, after: Any, spacing: float) -> bool:
    from rtrkit.planning.collision import check_samples, dense_path
    from rtrkit.planning.planner import step_waypoints

    edges, drive = step_waypoints(before, snapped, after)
    ok = True
    for a, b in [*edges, (drive[0], drive[1])]:
        s, w = dense_path(model, [a, b], spacing)
        ok &= check_samples(model, s, w).clear
    return bool(ok)


def main() -> dict[str, Any]:
    import yaml

    from rtrkit.model.kinematics import tip_pose_batch
    from rtrkit.planning.planner import certify_step, plan
    from rtrkit.planning.scenario import SCENARIOS, Scenario

    tip_pose_batch(Scenario.load("narrow-gap").robot, np.zeros((2, 7)))  # JIT warm-up
    rows = []
    for name in SCENARIOS:
        t_plan, p = _best_of(lambda n=name: plan(n, statics=False))
        t_stat, _ = _best_of(lambda n=name: plan(n, statics=True), repeat=1)
        data = yaml.safe_load(SCENARIOS[name])
        data.setdefault("planner", {})["improve_expansions"] = 0
        sc15 = Scenario.from_dict(data, source=f"{name} (first pass only)")
        t15, p15 = _best_of(lambda s=sc15: plan(s, statics=False))
        spacing = p.scenario.planner.sample_spacing
        t_bb, _ = _best_of(
            lambda pp=p, spacing=spacing: [
                certify_step(
                    pp.scenario.model,
                    s.before.theta_rad,
                    s.snapped.theta_rad,
                    s.after.theta_rad,
                    spacing,
                )
                for s in pp.steps
            ]
        )
        t_dense, ok = _best_of(
            lambda pp=p, spacing=spacing: [
                _dense_certify(
                    pp.scenario.model,
                    s.before.theta_rad,
                    s.snapped.theta_rad,
                    s.after.theta_rad,
                    spacing,
                )
                for s in pp.steps
            ]
        )
        assert all(ok)
        rows.append(
            {
                "scenario": name,
                "robot": p.scenario.robot.name,
                "feasible": p.feasible,
                "planning_s": t_plan,
                "steps": len(p.steps),
                "plan_duration_s": p.total_time_s,
                "expansions": p.expansions,
                "bound": p.settings.get("suboptimality_bound"),
                "with_statics_s": t_stat,
                "w15_planning_s": t15,
                "w15_feasible": p15.feasible,
                "w15_plan_duration_s": p15.total_time_s if p15.feasible else None,
                "certify_bb_s": t_bb,
                "certify_dense_s": t_dense,
            }
        )
    print(
        f"{'scenario':22s} {'plan s':>7s} {'+stat s':>7s} {'steps':>5s} {'dur s':>7s} {'bound':>5s} | "
        f"{'1st s':>6s} {'dur s':>7s} | {'cert B&B':>9s} {'dense':>8s} {'ratio':>6s}"
    )
    for r in rows:
        d15 = (
            f"{r['w15_plan_duration_s']:7.2f}"
            if r["w15_plan_duration_s"] is not None
            else "   none"
        )
        print(
            f"{r['scenario']:22s} {r['planning_s']:7.3f} {r['with_statics_s']:7.3f} {r['steps']:5d} "
            f"{r['plan_duration_s']:7.2f} {r['bound']:5.1f} | "
            f"{r['w15_planning_s']:6.2f} {d15} | {r['certify_bb_s'] * 1e3:7.1f}ms {r['certify_dense_s'] * 1e3:6.1f}ms "
            f"{r['certify_dense_s'] / r['certify_bb_s']:6.1f}"
        )
    worst = max(r["planning_s"] for r in rows)
    summary = [
        f"planning: slowest built-in {worst:.2f} s (target < 2 s); "
        + ", ".join(
            f"{r['scenario']} {r['planning_s']:.2f} s / {r['plan_duration_s']:.1f} s plan"
            for r in rows
        ),
        "first weight-2 pass alone: "
        + ", ".join(
            f"{r['scenario']} {r['w15_planning_s']:.2f} s / {r['w15_plan_duration_s']:.1f} s plan"
            for r in rows
        ),
        "certification: dense sampling / branch-and-bound time = "
        + ", ".join(f"{r['certify_dense_s'] / r['certify_bb_s']:.1f}x" for r in rows),
    ]
    return {"rows": rows, "summary": summary, "max_planning_s": worst}


if __name__ == "__main__":
    main()
