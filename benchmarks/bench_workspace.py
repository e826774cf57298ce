"""Workspace and dexterity benchmarks (issue 4), side by side in one process.

1. planar-6 area to 1 %: the lemma's propagation against brute-force sampling (target >= 20x).
2. a 10-joint planar RTR's area to 0.5 % (converge option), target < 10 s.
3. the 2000-ratio three-division dexterity map, target < 5 s.
4. the maximum D_p over ratios for 6 divisions, target < 60 s.

Run: ``python benchmarks/bench_workspace.py`` (or ``make bench``). Not run by the tests.
"""

from __future__ import annotations

import time
from typing import Any

from rtrkit.analysis.dexterity_maps import PAPER_TARGET_M, dexterity_map, max_dexterity
from rtrkit.analysis.workspace import propagate, sample_workspace, workspace
from rtrkit.model.robot import Robot


def _reference_area(rb: Robot, fine: float) -> float:
    """Richardson extrapolation 2 A(h/2) − A(h) of the propagation at a fine step."""
    a1 = propagate(rb, 2 * fine)[0].measure
    a2 = propagate(rb, fine)[0].measure
    return 2 * a2 - a1


def bench_area_vs_brute(tol: float = 0.01, max_samples: int = 128_000_000) -> dict[str, Any]:
    rb = Robot.load("planar-6")
    ref = _reference_area(rb, 5e-5)
    # propagation: the coarsest step (halving from 0.8 mm) whose area is within tol
    h = 8e-4
    while True:
        t0 = time.perf_counter()
        a = propagate(rb, h)[0].measure
        tp = time.perf_counter() - t0
        if abs(a - ref) / ref < tol or h < 1e-4:
            break
        h /= 2
    # brute force: at the same step, double the samples until within tol (or the cap)
    n = 1_000_000
    while True:
        t0 = time.perf_counter()
        b = sample_workspace(rb, h, n, seed=0).measure
        tb = time.perf_counter() - t0
        if abs(b - ref) / ref < tol or n >= max_samples:
            break
        n *= 2
    return {
        "reference_area_mm2": ref * 1e6,
        "step_mm": h * 1e3,
        "propagation_area_mm2": a * 1e6,
        "propagation_error": (a - ref) / ref,
        "propagation_s": tp,
        "brute_samples": n,
        "brute_area_mm2": b * 1e6,
        "brute_error": (b - ref) / ref,
        "brute_reached_tol": abs(b - ref) / ref < tol,
        "brute_s": tb,
        "speedup": tb / tp,
    }


def bench_ten_joints(tol: float = 0.005) -> dict[str, Any]:
    base = Robot.load("planar-6")
    rb = base.with_changes(
        name="planar-10", joints={**base.joints.model_dump(mode="json"), "count": 10}
    )
    t0 = time.perf_counter()
    r = workspace(rb, 8e-4, converge=tol)
    dt = time.perf_counter() - t0
    return {
        "area_mm2": r.measure * 1e6,
        "extrapolated_mm2": (r.extrapolated or 0.0) * 1e6,
        "final_step_mm": r.step_m * 1e3,
        "rel_change": r.rel_change,
        "seconds": dt,
        "refinements": [(s * 1e3, v * 1e6) for s, v in r.history],
    }


def bench_map() -> dict[str, Any]:
    rb = Robot.load("planar-6")
    t0 = time.perf_counter()
    m = dexterity_map(rb, PAPER_TARGET_M, samples=2000)
    dt = time.perf_counter() - t0
    best, d = m.best
    return {"seconds": dt, "best_dexterity": d, "best_ratios": best.tolist()}


def bench_max6() -> dict[str, Any]:
    rb = Robot.load("planar-6")
    t0 = time.perf_counter()
    mx = max_dexterity(rb, PAPER_TARGET_M, 6)
    dt = time.perf_counter() - t0
    return {
        "seconds": dt,
        "max_dexterity": mx.dexterity,
        "ratios": mx.ratios.tolist(),
        "evaluations": mx.evaluations,
    }


def main() -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    out = {
        "area_vs_brute": bench_area_vs_brute(),
        "ten_joints": bench_ten_joints(),
        "dexterity_map_2000": bench_map(),
        "max_dp_6_divisions": bench_max6(),
    }
    a, t, m, x = (
        out["area_vs_brute"],
        out["ten_joints"],
        out["dexterity_map_2000"],
        out["max_dp_6_divisions"],
    )
    tab = Table(title="bench_workspace (issue 4)", title_justify="left")
    for c in ("benchmark", "measured", "baseline / note", "target"):
        tab.add_column(c)
    tab.add_row(
        "planar-6 area to 1 %",
        f"propagation {a['propagation_s']:.2f} s at {a['step_mm']:g} mm "
        f"(err {100 * a['propagation_error']:+.2f} %)",
        f"brute force {a['brute_s']:.1f} s, {a['brute_samples']:.3g} samples (err {100 * a['brute_error']:+.2f} %"
        f"{'' if a['brute_reached_tol'] else ', cap reached'}); speed-up {a['speedup']:.0f}x",
        ">= 20x",
    )
    tab.add_row(
        "10-joint area to 0.5 %",
        f"{t['seconds']:.1f} s, {t['area_mm2']:.6g} mm² at {t['final_step_mm']:g} mm",
        f"last change {100 * (t['rel_change'] or 0):.2f} %, extrapolated {t['extrapolated_mm2']:.6g} mm²",
        "< 10 s",
    )
    tab.add_row(
        "2000-ratio dexterity map",
        f"{m['seconds']:.2f} s",
        f"best D_p {100 * m['best_dexterity']:.2f} %",
        "< 5 s",
    )
    tab.add_row(
        "max D_p, 6 divisions",
        f"{x['seconds']:.1f} s",
        f"{100 * x['max_dexterity']:.2f} %, {x['evaluations']} evaluations",
        "< 60 s",
    )
    Console().print(tab)
    return out


if __name__ == "__main__":
    main()
