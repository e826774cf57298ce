"""Planning time with the dynamic check against the planner before it, side by side.

Issue 22 asks: "planning time with the dynamic check <= 2x today's per built-in". *Today's*
is the planner the issue was filed against, ``CERT_BASE_REV`` (default ``3497943``: main
before issue 22's first change, a quasi-static certificate only). This tree plans with the
energy envelope of every unlock in the search (``rtrkit.planning.certify``). Both trees
plan the six built-ins with their defaults (``plan(name)``: the search, its improvement
stage, the plan's statics), each tree in its own process (``PYTHONPATH`` = that tree's
``src``), rounds interleaved (``CERT_ROUNDS``, default 3), after a warm-up plan in each
process (imports, numba kernels). Times are the process's CPU time (``time.process_time``):
on a shared machine the wall clock measures the other processes as much as this one.

Reported per built-in: the best CPU time of each tree over the rounds, their ratio, and the
pack time of both plans. Then, for this tree only, the MuJoCo replay loop ``rtr plan`` adds
by default (:func:`rtrkit.sim.certified.plan_certified`: the replay at x1, x0.1 and x10 the
file's damping, repairs if a step is not clear), one round, when the ``sim`` extra is
installed: that is the final check, not the search. The earlier revision is checked out
into a temporary git worktree (a git checkout with that commit is needed; otherwise this
tree is measured alone).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _worktree import trees as worktree_trees

ROOT = Path(__file__).resolve().parent.parent

_CHILD = r"""
import json, time
from rtrkit.planning.planner import plan
from rtrkit.planning.scenario import SCENARIOS
plan("narrow-gap")  # warm-up: imports, compiled kernels
out = {}
for name in SCENARIOS:
    c0 = time.process_time()
    p = plan(name)
    out[name] = {"cpu_s": time.process_time() - c0, "pack_s": None if p is None else p.total_time_s}
print(json.dumps(out))
"""


def _run(src: Path) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
    )
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def _replay_loop_times() -> dict[str, float] | None:
    """CPU seconds of ``plan_certified`` (search + MuJoCo replays) per built-in."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return None
    from rtrkit.sim.certified import plan_certified

    out = {}
    for name in (
        "obstacle-avoidance",
        "target-alignment",
        "narrow-gap",
        "both-sides",
        "tip-behind-obstacle",
        "confined-channel",
    ):
        c0 = time.process_time()
        plan_certified(name)
        out[name] = time.process_time() - c0
    return out


def main() -> dict[str, Any]:
    rev = os.environ.get("CERT_BASE_REV", "3497943")
    rounds = int(os.environ.get("CERT_ROUNDS", "3"))
    with worktree_trees(rev) as trees:
        res: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
        for r in range(rounds):
            for name, src in trees.items():
                res[name].append(_run(src))
                cpu = " ".join(f"{v['cpu_s']:.2f}" for v in res[name][-1].values())
                print(f"round {r + 1} {name:<14} CPU s {cpu}", flush=True)
    names = list(res)
    scen = list(res[names[-1]][0])
    summary = []
    table: dict[str, dict[str, Any]] = {}
    for s in scen:
        best = {n: min(run[s]["cpu_s"] for run in res[n]) for n in names}
        pack = {n: res[n][0][s]["pack_s"] for n in names}
        row: dict[str, Any] = {"best_cpu_s": best, "pack_s": pack}
        line = f"{s}: " + ", ".join(f"{n} {best[n]:.3f} s (pack {pack[n]:.3f} s)" for n in names)
        if len(names) == 2:
            row["ratio"] = best[names[1]] / best[names[0]]
            line += f", this tree / base {row['ratio']:.2f}x (best of {rounds})"
        table[s] = row
        summary.append(line)
        print(line)
    loop = _replay_loop_times()
    if loop is not None:
        line = "with the MuJoCo replay loop (this tree, one round, CPU s): " + ", ".join(
            f"{k} {v:.2f}" for k, v in loop.items()
        )
        summary.append(line)
        print(line)
    return {
        "base_rev": rev,
        "rounds": rounds,
        "table": table,
        "replay_loop_cpu_s": loop,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
