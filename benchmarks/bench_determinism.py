"""The same plan on an idle and on a loaded machine (issue 23): every built-in scenario and
every scene of the necessary-witness suite (benchmarks/clutter_suite/), planned twice in
this process, once as the machine is and once while ``LOAD_PROCESSES`` busy processes
(started here, stopped by their pid) compete for its cores. The planner's work is bounded
by counts (expansions, tree samples, the sampled goal set, fixed seeds); the scenario's
``time_limit_s`` is raised to ``LIMIT_S`` so that it stays what it is meant to be, an early
stop that a correct run never reaches (a run it stopped is reported, not compared).

A plan's fingerprint is everything it commits to: feasibility, every step's unlocked
joints, commanded angles, snaps, pack time and least clearance, the expansions used and
the limit that stopped it. Reported: how many plans are identical, the CPU and wall time
of each pass (the load shows as wall time over CPU time).

``--quick`` / ``BENCH_QUICK=1``: the built-ins and the first 6 suite scenes.
"""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SUITE = HERE / "clutter_suite"
LOAD_PROCESSES = 3
"""busy processes of the loaded pass: more than this machine's 2 cores."""
LIMIT_S = 3600.0
EXPANSIONS = 3000
"""``max_expansions`` of the suite scenes (as in bench_clutter)."""


def _cases(quick: bool) -> list[tuple[str, Any]]:
    from rtrkit.planning.necessary_suite import load_suite
    from rtrkit.planning.scenario import SCENARIOS, Scenario

    out: list[tuple[str, Any]] = []
    for name in SCENARIOS:
        data = Scenario.load(name).spec.model_dump(mode="json")
        data["planner"] = {**data["planner"], "time_limit_s": LIMIT_S}
        out.append((name, Scenario.from_dict(data)))
    scenes = load_suite(SUITE)
    for s in scenes[:6] if quick else scenes:
        d = copy.deepcopy(s["scenario"])
        d["planner"] = {**(d.get("planner") or {}), "time_limit_s": LIMIT_S}
        d["planner"].setdefault("max_expansions", EXPANSIONS)
        out.append((s["name"], Scenario.from_dict(d, source=str(SUITE), base_dir=SUITE)))
    return out


WALL_CLOCK_KEYS = ("planning_time_s", "seconds")
"""the plan file's wall-clock figures, at any depth: how long the planning took
(``planning_time_s``) and a stage's time (``planner.stages[i].seconds``, the suffix plans)."""


def _without_clock(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _without_clock(v) for k, v in x.items() if k not in WALL_CLOCK_KEYS}
    if isinstance(x, list):
        return [_without_clock(v) for v in x]
    return x


def fingerprint(p: Any) -> str:
    """What a plan commits to: its whole plan file (every step's unlocked joints, commanded
    angles, snaps, pack time, clearances, the expansions, the stages' records, the limit
    that stopped it; floats exact) less its wall-clock figures."""
    import json

    return json.dumps(_without_clock(p.to_dict()), sort_keys=True, default=repr)


def _pass(cases: list[tuple[str, Any]]) -> tuple[dict[str, str], float, float]:
    from rtrkit.planning.planner import plan

    out: dict[str, str] = {}
    c0, w0 = time.process_time(), time.perf_counter()
    for name, sc in cases:
        out[name] = fingerprint(plan(sc, statics=False))
    return out, time.process_time() - c0, time.perf_counter() - w0


def main() -> dict[str, Any]:
    quick = os.environ.get("BENCH_QUICK") == "1" or "--quick" in sys.argv[1:]
    cases = _cases(quick)
    _pass(cases[:1])  # numba's kernels load here, not in the first timed plan
    idle, idle_cpu, idle_wall = _pass(cases)
    busy = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
        for _ in range(LOAD_PROCESSES)
    ]
    try:
        time.sleep(0.5)
        loaded, load_cpu, load_wall = _pass(cases)
    finally:
        for proc in busy:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    same = [n for n in idle if idle[n] == loaded[n]]
    differ = [n for n in idle if idle[n] != loaded[n]]
    cut = [n for n in idle if '"stopped_by": "time_limit"' in idle[n] + loaded[n]]
    feasible = sum('"feasible": true' in idle[n] for n in idle)
    print(
        f"{len(cases)} plans ({feasible} feasible): identical on the idle and the loaded pass "
        f"{len(same)}/{len(cases)}; different: {', '.join(differ) or 'none'}; "
        f"stopped by the clock: {', '.join(cut) or 'none'}\n"
        f"idle pass  : CPU {idle_cpu:7.1f} s, wall {idle_wall:7.1f} s\n"
        f"loaded pass: CPU {load_cpu:7.1f} s, wall {load_wall:7.1f} s "
        f"({LOAD_PROCESSES} busy processes; wall/CPU {load_wall / max(load_cpu, 1e-9):.2f})"
    )
    return {
        "cases": len(cases),
        "identical": len(same),
        "different": differ,
        "stopped_by_time_limit": cut,
        "idle": {"cpu_s": idle_cpu, "wall_s": idle_wall},
        "loaded": {"cpu_s": load_cpu, "wall_s": load_wall, "processes": LOAD_PROCESSES},
        "summary": [
            f"same plan idle and loaded: {len(same)}/{len(cases)} "
            f"(loaded wall/CPU {load_wall / max(load_cpu, 1e-9):.2f})"
        ],
    }


if __name__ == "__main__":
    main()
