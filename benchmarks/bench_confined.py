"""Confined-space benchmark (issue 15): the collision-aware workspace against brute force.

planar-7 in the built-in ``confined-channel`` scenario, joints 1..4 locked at 20° (the
channel holds them), step 1 mm: the box search (:func:`rtrkit.analysis.confined.
constrained_workspace`) and brute-force sampling (:func:`~rtrkit.analysis.confined.
sample_constrained`) side by side in one process; brute force doubles its samples until it
covers 97 % of the box search's cells (or a cap), and the time ratio is reported at that
coverage. Run: ``python benchmarks/run.py confined``. Not run by the tests.
"""

from __future__ import annotations

import json
import time
from typing import Any

from rtrkit.analysis.cells import overlap_cells
from rtrkit.analysis.confined import (
    constrained_workspace,
    lock_ranges,
    parse_locks,
    sample_constrained,
)
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import CollisionModel
from rtrkit.planning.scenario import Scenario


def main(
    step_m: float = 1e-3, coverage: float = 0.97, max_samples: int = 1_600_000
) -> dict[str, Any]:
    rb = Robot.load("planar-7")
    sc = Scenario.load("confined-channel")
    clear = CollisionModel(rb, sc.obstacles, sc.link_radius_m).link_clearances
    rng = lock_ranges(rb, parse_locks(rb, ["1..4=20"]))
    t0 = time.perf_counter()
    box = constrained_workspace(rb, step_m, clear, ranges_rad=rng)
    tb = time.perf_counter() - t0
    n = 50_000
    while True:
        t0 = time.perf_counter()
        bf = sample_constrained(rb, step_m, clear, n, ranges_rad=rng, seed=0)
        ts = time.perf_counter() - t0
        cov = overlap_cells(box.cells, bf) / box.cells.cells
        if cov >= coverage or n >= max_samples:
            break
        n *= 2
    out = {
        "step_mm": step_m * 1e3,
        "box_search_cells": box.cells.cells,
        "box_search_s": tb,
        "search": box.extra["search"],
        "brute_samples": n,
        "brute_cells": bf.cells,
        "brute_coverage_of_box_search": cov,
        "brute_inside_box_search": overlap_cells(box.cells, bf) / max(bf.cells, 1),
        "brute_s": ts,
        "brute_over_box_time_ratio": ts / tb,
    }
    print(json.dumps(out, indent=2), flush=True)
    return out


if __name__ == "__main__":
    main()
