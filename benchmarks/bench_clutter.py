"""Planning in clutter: generated scenes with a known witness, today's planner vs the new one.

Scenes: :func:`rtrkit.planning.clutter.generate_scenes` (seeds 0.., alternating planar-7
and spatial-7; a random 2-4-step witness plan with continuous commanded angles, obstacles
across the one-step alternatives, near the witness's swept volume and across what a quick
lattice search finds instead; the witness re-certified on the finished scene).

In the same run, per scene: ``method: lattice`` (the planner before issue 14) and
``method: refine`` (lattice first, then the sampled goal set with continuous goal shots),
``time_limit_s: 10``; a scene counts as solved when a plan comes back within 10 s of wall
time. Reported: success rate, median / max planning time, median / max cost (pack
execution time) relative to the witness's. Then the six built-in scenarios under both
methods: pack time and planning time (best of 2).

Targets (issue 14): >= 95 % solved within 10 s, median cost <= 1.1 x witness, built-ins
the same or lower pack time and planned no slower. ``CLUTTER_SCENES`` (environment)
overrides the scene count (default 50; ``--quick`` or ``BENCH_QUICK=1``: 8). Both methods
run with ``time_limit_s: 10`` and the default expansion budget (the generator blocked the
baseline on ``clutter.BASELINE_BUDGET``'s 200 expansions, a deterministic budget).
"""

from __future__ import annotations

import copy
import os
import sys
import time
from typing import Any

import numpy as np

METHODS = ("lattice", "refine")
LIMIT_S = 10.0
TOLERANCES_M = (0.0015,)
"""the generated 1.5 mm window (the issue's figure)."""


def _plan(data: dict[str, Any], method: str) -> tuple[bool, float, float | None, str | None]:
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import Scenario

    d = copy.deepcopy(data)
    d.setdefault("planner", {})["method"] = method
    d["planner"]["time_limit_s"] = LIMIT_S
    sc = Scenario.from_dict(d)
    t0 = time.perf_counter()
    p = plan(sc, statics=False)
    dt = time.perf_counter() - t0
    ok = p.feasible and dt <= LIMIT_S
    stages = p.settings.get("stages") or [{}]
    found_by = next((s.get("stage") for s in reversed(stages) if s.get("found")), None)
    return ok, dt, (p.total_time_s if p.feasible else None), found_by


def main() -> dict[str, Any]:
    import yaml

    from rtrkit.model.kinematics import tip_pose_batch
    from rtrkit.planning.clutter import BASELINE_BUDGET, generate_scenes
    from rtrkit.planning.scenario import SCENARIOS, Scenario

    tip_pose_batch(Scenario.load("narrow-gap").robot, np.zeros((2, 7)))  # JIT warm-up
    quick = os.environ.get("BENCH_QUICK") == "1" or "--quick" in sys.argv[1:]
    count = int(os.environ.get("CLUTTER_SCENES", "8" if quick else "50"))
    t0 = time.perf_counter()
    scenes = generate_scenes(count)
    t_gen = time.perf_counter() - t0
    n_fail = sum(s.baseline_fails for s in scenes)
    print(f"{count} scenes generated in {t_gen:.1f} s; the baseline failed on {n_fail} at the end")
    summary = [
        f"{count} generated scenes (generation {t_gen:.0f} s; baseline blocked on {n_fail} "
        f"within {BASELINE_BUDGET['max_expansions']} expansions), limit {LIMIT_S:g} s each"
    ]
    stats: dict[str, Any] = {}
    all_rows: dict[str, Any] = {}
    for tol in TOLERANCES_M:
        rows = []
        print(
            f"\ntip window {tol * 1e3:g} mm\n{'scene':<24} {'steps':>5} {'obst':>4} "
            f"{'witness s':>9} " + " ".join(f"{m + ' s':>10} {m + ' cost':>12}" for m in METHODS)
        )
        for s in scenes:
            data = copy.deepcopy(s.scenario)
            data["goal"]["position_tolerance"] = tol
            row: dict[str, Any] = {
                "scene": s.scenario["name"],
                "planar": s.planar,
                "witness_steps": len(s.witness),
                "obstacles": len(s.scenario["obstacles"]),
                "witness_time_s": s.witness_time_s,
                "witness_clearance_m": s.witness_clearance_m,
            }
            for m in METHODS:
                ok, dt, cost, stage = _plan(data, m)
                row[m] = {
                    "solved": ok,
                    "found_by": stage if ok else None,
                    "planning_s": dt,
                    "cost_s": cost,
                    "cost_ratio": cost / s.witness_time_s if cost is not None else None,
                }
            rows.append(row)
            print(
                f"{row['scene']:<24} {row['witness_steps']:>5} {row['obstacles']:>4} "
                f"{s.witness_time_s:>9.2f} "
                + " ".join(
                    f"{row[m]['planning_s']:>10.2f} "
                    + (
                        f"{row[m]['cost_ratio']:>12.3f}"
                        if row[m]["cost_ratio"] is not None
                        else f"{'no plan':>12}"
                    )
                    for m in METHODS
                ),
                flush=True,
            )
        key = f"{tol * 1e3:g} mm"
        all_rows[key] = rows
        for m in METHODS:
            solved = [r for r in rows if r[m]["solved"]]
            times = np.array([r[m]["planning_s"] for r in rows])
            ratios = (
                np.array([r[m]["cost_ratio"] for r in solved]) if solved else np.array([np.nan])
            )
            st = {
                "solved": len(solved),
                "success_rate": len(solved) / len(rows),
                "median_planning_s": float(np.median(times)),
                "max_planning_s": float(np.max(times)),
                "median_cost_ratio": float(np.median(ratios)),
                "max_cost_ratio": float(np.max(ratios)),
                "solved_by_stage_2": sum(r[m]["found_by"] == "goal shots" for r in solved),
                "solved_by_suffix": sum(r[m]["found_by"] == "suffix plans" for r in solved),
            }
            stats[f"{key} {m}"] = st
            summary.append(
                f"{key} {m:<8} solved {st['solved']}/{len(rows)} "
                f"({100 * st['success_rate']:.0f} %), planning median "
                f"{st['median_planning_s']:.2f} s (max {st['max_planning_s']:.2f}), cost/witness "
                f"median {st['median_cost_ratio']:.3f} (max {st['max_cost_ratio']:.3f})"
                + (
                    f", {st['solved_by_stage_2']} by stage 2 (shots), "
                    f"{st['solved_by_suffix']} by suffix plans"
                    if m == "refine"
                    else ""
                )
            )
    builtin = []
    print(f"\n{'scenario':<22} " + " ".join(f"{m + ' s':>10} {m + ' pack s':>14}" for m in METHODS))
    for name in SCENARIOS:
        data = yaml.safe_load(SCENARIOS[name])
        b: dict[str, Any] = {"scenario": name}
        for m in METHODS:
            best = np.inf
            cost = None
            for _ in range(2):
                d = copy.deepcopy(data)
                d.setdefault("planner", {})["method"] = m
                from rtrkit.planning.planner import plan

                tt = time.perf_counter()
                p = plan(Scenario.from_dict(d), statics=False)
                best = min(best, time.perf_counter() - tt)
                cost = p.total_time_s if p.feasible else None
            b[m] = {"planning_s": float(best), "pack_s": cost}
        builtin.append(b)
        print(
            f"{name:<22} "
            + " ".join(
                f"{b[m]['planning_s']:>10.2f} {b[m]['pack_s'] or float('nan'):>14.3f}"
                for m in METHODS
            )
        )
    same = all(
        b["refine"]["pack_s"] is not None
        and b["lattice"]["pack_s"] is not None
        and b["refine"]["pack_s"] <= b["lattice"]["pack_s"] + 1e-9
        for b in builtin
    )
    summary.append(f"built-in scenarios: refine pack time <= lattice on all six: {same}")
    shelf = _shelf_and_post()
    summary.append(
        "shelf-and-post (examples/, the issue's scene, its own 20 s limit): "
        + "; ".join(
            f"{m} "
            + (
                f"plan in {shelf[m]['planning_s']:.2f} s, {shelf[m]['pack_s']:.2f} s on the pack "
                f"({shelf[m]['found_by']})"
                if shelf[m]["pack_s"] is not None
                else f"no plan after {shelf[m]['planning_s']:.2f} s"
            )
            for m in METHODS
        )
    )
    return {
        "rows": all_rows,
        "stats": stats,
        "builtin": builtin,
        "shelf_and_post": shelf,
        "summary": summary,
    }


def _shelf_and_post() -> dict[str, Any]:
    """Issue 14's scene, built by hand (examples/shelf-and-post.yaml), under both methods
    with the scene's own settings (the default 20 s limit)."""
    from pathlib import Path

    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import Scenario

    path = Path(__file__).resolve().parent.parent / "examples" / "shelf-and-post.yaml"
    out: dict[str, Any] = {}
    import yaml

    for m in METHODS:
        data = yaml.safe_load(path.read_text())
        data.setdefault("planner", {})["method"] = m
        t0 = time.perf_counter()
        p = plan(Scenario.from_dict(data), statics=False)
        stages = p.settings.get("stages") or [{}]
        found = [st["stage"] for st in stages if st.get("found")]
        out[m] = {
            "planning_s": time.perf_counter() - t0,
            "pack_s": p.total_time_s if p.feasible else None,
            "found_by": found[-1] if found else None,
            "reason": p.reason,
        }
        print(f"shelf-and-post {m}: {out[m]}", flush=True)
    return out


if __name__ == "__main__":
    main()
