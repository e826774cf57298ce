"""``method: continuous`` (issue 23, part 1): the seeded tree of steps with continuous
commanded angles (rtrkit.planning.continuous) plans a dozen generated clutter scenes on its
own (``lattice_expansions: 0``), within sample budgets; every plan is re-checked from its
JSON by the independent re-check (tests/plan_check.py: its own kinematics, snaps in every
order, point-sampled clearance). The tree's result depends on the seed and the budgets only:
the same plan twice, and under a time limit that does not bind.

The scenes (tests/data/clutter_scenes_100.json) are issue 14's generator's seeds 100-111
(``generate_scenes(12, first_seed=100, adversarial_rounds=0)``: six planar-7, six
spatial-7), kept as files: generating them takes ~100 s. Budget: the 12 tree plans take
~17 s of CPU on one core."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from plan_check import check_plan
from planning_budgets import scenario
from rtrkit.model._jit import kernel_group
from rtrkit.planning.planner import plan
from rtrkit.planning.results import Plan

SCENES = json.loads(
    (Path(__file__).parent / "data" / "clutter_scenes_100.json").read_text(encoding="utf-8")
)
TREE = {
    "method": "continuous",
    "lattice_expansions": 0,  # the tree alone
    "tree_samples": 40,
    "improve_expansions": 0,
}
"""the budgets: counts only (planning_budgets gives a time limit that never binds)."""
SOLVED_AT_LEAST = 11
"""of the 12 scenes (measured: all 12 with these budgets and the compiled kernels; one spared
for the numpy kernels' last-bit differences where numba is missing)."""

# The compiled kernels from the start: rtrkit.model._jit switches a group from its python to
# its compiled twin after a count of calls in the process, and the two may differ in the last
# bits; loaded first, every plan of this module runs the same implementation.
for _group in ("statics", "collision"):
    kernel_group(_group).load()


def _plan(data: dict[str, Any], **planner: Any) -> Plan:
    return plan(scenario(data, **{**TREE, **planner}), statics=False)


def _json(p: Plan) -> dict[str, Any]:
    return json.loads(json.dumps(p.to_dict(), default=float))


def test_tree_plans_the_clutter_scenes_and_every_plan_rechecks() -> None:
    solved = 0
    for data in SCENES:
        p = _plan(data)
        if not p.feasible:
            assert p.failure is not None and p.failure.closest_position_error_m is not None
            continue
        solved += 1
        stages = p.settings["stages"]
        assert [s["stage"] for s in stages] == ["continuous tree"] and stages[0]["found"]
        assert stages[0]["samples"] <= TREE["tree_samples"]
        res = check_plan(_json(p))  # raises naming the first problem
        assert res["min_clearance_m"] > 0.0
        assert p.settings["suboptimality_bound"] is None  # a tree plan: no lattice bound
    assert solved >= SOLVED_AT_LEAST


def _steps(p: Plan) -> list[tuple[Any, ...]]:
    return [
        (s.unlock, s.lock, tuple(sorted(s.angle_rad.items())), s.after.theta_rad.tobytes())
        for s in p.steps
    ]


def test_tree_is_deterministic_and_the_clock_only_stops_it_early(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    data = SCENES[2]  # planar-7
    a = _plan(data)
    b = _plan(data)
    assert a.feasible and _steps(a) == _steps(b)
    # a clock running 50 times fast (a hidden wall-clock budget would bind: the retired
    # improve_time_s of 0.6 s would be 12 ms) with a limit it does not reach changes nothing
    real = time.perf_counter
    origin = real()
    monkeypatch.setattr(time, "perf_counter", lambda: origin + 50.0 * (real() - origin))
    c = _plan(data)
    monkeypatch.undo()
    assert c.stopped_by is None and _steps(c) == _steps(a)
    # another seed: other samples, and the result says which seed produced it
    d = _plan(data, seed=1)
    assert d.settings["seed"] == 1


@pytest.mark.parametrize("name", ["confined-channel"])
def test_continuous_keeps_a_plan_the_lattice_stage_finds(name: str) -> None:
    # with its lattice stage, method continuous returns what method refine returns when
    # that stage succeeds (the tree only runs after it fails)
    ref = plan(scenario(name), statics=False)
    cont = plan(scenario(name, method="continuous"), statics=False)
    assert ref.feasible and cont.feasible
    assert _steps(cont) == _steps(ref)
    assert math.isclose(cont.total_time_s, ref.total_time_s, rel_tol=0, abs_tol=1e-12)
    assert np.array_equal(cont.final_state.theta_rad, ref.final_state.theta_rad)
