"""The necessary-witness suite (benchmarks/clutter_suite/): every planner method side by side.

Scenes are files (benchmarks/clutter_suite/*.yaml, the format ``rtr plan`` reads), each with
its witness plan (``*.witness.json``) and the proof that no plan with fewer steps exists
(``*.proof.json``; :mod:`rtrkit.planning.prover`, written by
:mod:`rtrkit.planning.necessary_suite`). In one run, every scene under every method
(``planner.method``: by default every value the scenario schema accepts, e.g. ``lattice``
and ``refine``; ``CLUTTER_METHODS=a,b`` or ``--methods a,b`` picks them), each with
``max_expansions`` = ``CLUTTER_EXPANSIONS`` (default :data:`EXPANSIONS`: the budget that
corresponds to the 10 s limit) and ``time_limit_s: 10`` as an early stop only. A scene
counts as solved when a feasible plan comes back within 10 s that passes the independent
re-check (tests/plan_check.py: own kinematics, point samples, every snap order). Reported
per method, in the style of MotionBenchMaker (scenes as files, one command, a table): the
share solved, the median planning time, the median cost (pack execution time) against the
witness's, by family (robot and witness length) and over the suite.

``--quick`` / ``BENCH_QUICK=1``: the first 8 scenes. ``CLUTTER_LIMIT_S=none`` (or
``--budget-only``): no wall-clock limit at all, a scene solved when its plan comes back
within the expansion budget and passes the re-check: the counts then depend on the
scenes and the budget only, not on the machine or its load. Each plan's CPU time
(``time.process_time``, less sensitive to other jobs than the wall clock) is kept beside
its wall-clock time, and the table gives its median too.
"""

from __future__ import annotations

import copy
import os
import sys
import time
import typing
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
SUITE = HERE / "clutter_suite"
LIMIT_S = 10.0


def limit_s() -> float | None:
    """The wall-clock limit: :data:`LIMIT_S`, ``CLUTTER_LIMIT_S`` (seconds, or ``none``), or
    None with ``--budget-only``."""
    text = os.environ.get("CLUTTER_LIMIT_S", "")
    if "--budget-only" in sys.argv[1:] or text.lower() == "none":  # run.py sets the variable
        return None
    return float(text) if text else LIMIT_S


EXPANSIONS = 3000
"""``max_expansions`` per plan: at the lattice search's 2-4 ms per expansion on these scenes
on one core, about the 10 s limit; the limit itself only stops a search early (the result
then says ``stopped_by: time_limit``)."""


def methods() -> list[str]:
    """The methods to compare: ``--methods a,b``, ``CLUTTER_METHODS``, or every value of
    the scenario schema's ``planner.method``."""
    for i, a in enumerate(sys.argv):
        if a == "--methods" and i + 1 < len(sys.argv):
            return sys.argv[i + 1].split(",")
        if a.startswith("--methods="):
            return a.split("=", 1)[1].split(",")
    if os.environ.get("CLUTTER_METHODS"):
        return os.environ["CLUTTER_METHODS"].split(",")
    from rtrkit.planning.scenario_spec import PlannerSpec

    return list(typing.get_args(PlannerSpec.model_fields["method"].annotation))


def _plan(
    data: dict[str, Any], method: str, expansions: int, limit: float | None
) -> dict[str, Any]:
    from plan_check import check_plan
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import Scenario

    d = copy.deepcopy(data)
    d["planner"] = {
        **(d.get("planner") or {}),
        "method": method,
        "time_limit_s": 3600.0 if limit is None else limit,  # the schema's largest
        "max_expansions": expansions,
    }
    sc = Scenario.from_dict(d, source=str(SUITE), base_dir=SUITE)
    t0, c0 = time.perf_counter(), time.process_time()
    p = plan(sc, statics=False)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    out: dict[str, Any] = {
        "feasible": bool(p.feasible),
        "planning_s": dt,
        "cpu_s": dc,
        "expansions": int(p.expansions),
        "stopped_by": p.stopped_by,
        "cost_s": float(p.total_time_s) if p.feasible else None,
        "steps": len(p.steps) if p.feasible else None,
        "checked": None,
    }
    if p.feasible:
        try:
            out["checked"] = check_plan(p.to_dict())["min_clearance_m"]
        except AssertionError as exc:  # the independent check refuses the plan
            out["checked"] = f"refused: {exc}"
    in_time = limit is None or dt <= limit
    out["solved"] = bool(p.feasible and in_time and isinstance(out["checked"], float))
    return out


def _warm_up(ms: list[str]) -> None:
    """Plan a built-in once per method, untimed: numba's kernels load (or compile) here,
    not inside the first scene's 10 s."""
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import Scenario

    for m in ms:
        data = Scenario.load("narrow-gap").spec.model_dump(mode="json")
        data["planner"] = {**data["planner"], "method": m, "max_expansions": 50}
        plan(Scenario.from_dict(data), statics=False)


def main() -> dict[str, Any]:
    sys.path.insert(0, str(HERE.parent / "tests"))
    from rtrkit.planning.necessary_suite import load_suite

    scenes = load_suite(SUITE)
    quick = os.environ.get("BENCH_QUICK") == "1" or "--quick" in sys.argv[1:]
    if quick:
        scenes = scenes[:8]
    ms = methods()
    expansions = int(os.environ.get("CLUTTER_EXPANSIONS", EXPANSIONS))
    limit = limit_s()
    _warm_up(ms)
    print(
        f"{len(scenes)} scenes from {SUITE.name}/, methods {', '.join(ms)}, "
        f"max_expansions {expansions}, "
        + ("no time limit (budget only)" if limit is None else f"limit {limit:g} s")
        + "\n"
        f"{'scene':<34} {'wit':>3} {'wit s':>7} "
        + " ".join(f"{m[:9] + ' s':>11} {'cost':>6}" for m in ms)
    )
    rows = []
    for sc in scenes:
        w = sc["witness"]
        row: dict[str, Any] = {
            "scene": sc["name"],
            "robot": w["robot"],
            "witness_steps": len(w["steps"]),
            "witness_time_s": w["pack_time_s"],
            "proven_min_steps": sc["proof"]["min_steps"] if sc["proof"] else None,
        }
        for m in ms:
            r = _plan(sc["scenario"], m, expansions, limit)
            r["cost_ratio"] = r["cost_s"] / w["pack_time_s"] if r["cost_s"] is not None else None
            row[m] = r
        rows.append(row)
        print(
            f"{row['scene']:<34} {row['witness_steps']:>3} {row['witness_time_s']:>7.2f} "
            + " ".join(
                f"{row[m]['planning_s']:>11.2f} "
                + (f"{row[m]['cost_ratio']:>6.3f}" if row[m]["solved"] else f"{'-':>6}")
                for m in ms
            ),
            flush=True,
        )
    families = sorted({(r["robot"], r["witness_steps"]) for r in rows})
    table = []
    for fam in [*families, None]:
        sel = [r for r in rows if fam is None or (r["robot"], r["witness_steps"]) == fam]
        for m in ms:
            solved = [r for r in sel if r[m]["solved"]]
            ratios = [r[m]["cost_ratio"] for r in solved]
            table.append(
                {
                    "family": "all" if fam is None else f"{fam[0]}, {fam[1]}-step witness",
                    "method": m,
                    "scenes": len(sel),
                    "solved": len(solved),
                    "success_rate": len(solved) / len(sel) if sel else float("nan"),
                    "median_planning_s": float(np.median([r[m]["planning_s"] for r in sel]))
                    if sel
                    else float("nan"),
                    "median_cpu_s": float(np.median([r[m]["cpu_s"] for r in sel]))
                    if sel
                    else float("nan"),
                    "median_cost_ratio": float(np.median(ratios)) if ratios else float("nan"),
                    "refused_by_check": sum(isinstance(r[m]["checked"], str) for r in sel),
                }
            )
    print(
        "\n| family | method | solved | median planning s | median CPU s | median cost / witness |\n"
        "|---|---|---|---|---|---|"
    )
    summary = []
    for t in table:
        line = (
            f"| {t['family']} | {t['method']} | {t['solved']}/{t['scenes']} "
            f"({100 * t['success_rate']:.0f} %) | {t['median_planning_s']:.2f} | "
            f"{t['median_cpu_s']:.2f} | {t['median_cost_ratio']:.3f} |"
        )
        print(line)
        if t["family"] == "all":
            summary.append(line)
    refused = sum(t["refused_by_check"] for t in table if t["family"] == "all")
    summary.append(f"plans refused by tests/plan_check.py: {refused}")
    return {
        "rows": rows,
        "table": table,
        "summary": summary,
        "expansions": expansions,
        "limit_s": limit,
    }


if __name__ == "__main__":
    main()
