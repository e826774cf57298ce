"""The planner's search, this tree against an earlier revision, side by side.

Issue 14's clutter suite runs each scene under a 10 s limit, and its spatial-7 scenes need
230-640 lattice expansions: the time per expansion decides them. This benchmark measures
milliseconds per expansion of the lattice search (:class:`rtrkit.planning.search._Search`,
the first 250 expansions, the ranked goal configurations) on two generated spatial-7 scenes
(``clutter-spatial-11`` and ``-35``, on which the generator's baseline was blocked) for this
tree and for ``SEARCH_BASE_REV`` (default ``edd2531``: main before issue 23's compiled
clearance and certificate kernels, :mod:`rtrkit.planning._collision_kernel`),
each in its own process (``PYTHONPATH`` = that tree's ``src``), rounds interleaved
(``SEARCH_ROUNDS``, default 3), medians reported with their ratio. Times are the processes'
CPU time (``time.process_time``): on a shared machine the wall clock measures the other
processes as much as this one (the wall-clock figures are kept in the JSON beside them). Both trees must expand
the same states (the same expansion count and end state): the speed-ups do not change the
search. Then the six built-in scenarios, planned by both trees with ``improve_time_s: 0``:
best planning time of the rounds, pack time and expansions (the same in both). The earlier revision is checked out into a temporary git worktree (this must be a
git checkout with that commit; otherwise the benchmark says so and measures this tree only).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from _worktree import trees as worktree_trees

ROOT = Path(__file__).resolve().parent.parent
SEEDS = (11, 35)
EXPANSIONS = 250

_CHILD = r"""
import json, sys, time
from rtrkit.planning.moves import goal_configurations
from rtrkit.planning.scenario import Scenario
from rtrkit.planning.search import _Search
import numpy as np
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.planning.collision import certify_segment
scenes = json.load(open(sys.argv[1]))
warm = Scenario.from_dict(scenes[0])  # compiled kernels loaded before any timing
warm.model.min_clearance(np.zeros((2, 7)))
warm.model.clearances(np.zeros((2, 7)))
certify_segment(warm.model, np.zeros(7), np.full(7, 0.01), 0.0005)
tip_pose_batch(warm.robot, np.zeros((2, 7)))
out = []
for data in scenes:
    sc = Scenario.from_dict(data)
    search = _Search(sc, goal_configurations(sc))
    search.max_expansions, search.time_limit_s = int(sys.argv[2]), 600.0
    t0, c0 = time.perf_counter(), time.process_time()
    path, expansions, _ = search.run()
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    end = None if path is None else [round(float(v), 9) for v in path[-1].theta]
    out.append({"ms_per_expansion": 1e3 * dc / max(expansions, 1), "wall_ms_per_expansion": 1e3 * dt / max(expansions, 1), "expansions": expansions, "end": end})
import yaml
from rtrkit.planning.planner import plan
from rtrkit.planning.scenario import SCENARIOS
for name in SCENARIOS:  # the six built-ins, improve_time_s 0: the search alone
    data = yaml.safe_load(SCENARIOS[name])
    data.setdefault("planner", {})["improve_time_s"] = 0
    t0, c0 = time.perf_counter(), time.process_time()
    p = plan(Scenario.from_dict(data), statics=False)
    out.append({"scenario": name, "planning_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0, "pack_s": p.total_time_s, "expansions": p.expansions})
print(json.dumps(out))
"""


def _run(src: Path, scenes_file: str) -> list[dict[str, Any]]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, scenes_file, str(EXPANSIONS)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return list(json.loads(proc.stdout.strip().splitlines()[-1]))


def main() -> dict[str, Any]:
    from rtrkit.planning.clutter import generate_scene

    rev = os.environ.get("SEARCH_BASE_REV", "edd2531")
    rounds = int(os.environ.get("SEARCH_ROUNDS", "3"))
    scenes = [generate_scene(s, planar=False).scenario for s in SEEDS]
    with tempfile.TemporaryDirectory() as tmp, worktree_trees(rev) as trees:
        scenes_file = str(Path(tmp) / "scenes.json")
        Path(scenes_file).write_text(json.dumps(scenes))
        res: dict[str, list[list[dict[str, Any]]]] = {k: [] for k in trees}
        for r in range(rounds):
            for name, src in trees.items():
                res[name].append(_run(src, scenes_file))
                ms = [f"{x['ms_per_expansion']:.2f}" for x in res[name][-1][: len(SEEDS)]]
                print(f"round {r + 1} {name:<16} ms/expansion {' '.join(ms)}", flush=True)
    summary = []
    medians: dict[str, list[float]] = {}
    for name, runs in res.items():
        medians[name] = [
            statistics.median(run[i]["ms_per_expansion"] for run in runs) for i in range(len(SEEDS))
        ]
    names = list(res)
    n_builtin = len(res[names[0]][0]) - len(SEEDS)
    for k in range(len(SEEDS), len(SEEDS) + n_builtin):
        rows = {n: [run[k] for run in res[n]] for n in names}
        best = {n: min(r["planning_s"] for r in rows[n]) for n in names}
        first = rows[names[0]][0]
        line = f"{first['scenario']}: " + ", ".join(
            f"{n} {best[n]:.3f} s (pack {rows[n][0]['pack_s']:.3f} s, "
            f"{rows[n][0]['expansions']} expansions)"
            for n in names
        )
        if len(names) == 2:
            line += (
                f", planning-time ratio {best[names[0]] / best[names[1]]:.2f}x (best of {rounds})"
            )
        summary.append(line)
        print(line)
    for i, seed in enumerate(SEEDS):
        line = f"clutter-spatial-{seed}: " + ", ".join(
            f"{n} {medians[n][i]:.2f} ms/expansion" for n in names
        )
        if len(names) == 2:
            a, b = (res[n][0][i] for n in names)
            same = a["expansions"] == b["expansions"] and a["end"] == b["end"]
            line += f", ratio {medians[names[0]][i] / medians[names[1]][i]:.2f}x"
            line += ", same states expanded" if same else ", DIFFERENT search"
        summary.append(line)
        print(line)
    return {"medians_ms_per_expansion": medians, "rounds": rounds, "summary": summary}


if __name__ == "__main__":
    main()
