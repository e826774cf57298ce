"""The planner on the necessary-witness suite (benchmarks/clutter_suite/, issue 23): a fixed
dozen of its scenes, six of each witness length, planned with the default method within
the benchmark's expansion budget (``max_expansions`` 3000; the clock never binds: the
generous time limit of every planner test). Every plan must pass the independent re-check
(tests/plan_check.py: own kinematics, point samples, every snap order) and have at least as
many steps as the scene's proof says any plan needs: a shorter plan would mean that the
proof or the planner's certificate is wrong. The first spatial-7 scene is planned the
same way."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from plan_check import check_plan
from planning_budgets import GENEROUS_TIME_LIMIT_S
from rtrkit.planning.necessary_suite import load_suite
from rtrkit.planning.planner import plan
from rtrkit.planning.scenario import Scenario

SUITE = Path(__file__).resolve().parents[1] / "benchmarks" / "clutter_suite"
EXPANSIONS = 3000
"""``max_expansions``: the clutter benchmark's budget (benchmarks/bench_clutter.py)."""
PER_FAMILY = 6


def _dozen() -> list[dict]:
    """The first ``PER_FAMILY`` generated scenes of each witness length, by name."""
    picked: dict[int, list[dict]] = {}
    for s in sorted(load_suite(SUITE), key=lambda s: s["name"]):
        if s["witness"]["seed"] < 0:  # the hand-built scene: tests/test_planning_shelf.py
            continue
        fam = picked.setdefault(len(s["witness"]["steps"]), [])
        if len(fam) < PER_FAMILY:
            fam.append(s)
    return [s for fam in sorted(picked) for s in picked[fam]]


DOZEN = _dozen()
SPATIAL = [s for s in sorted(load_suite(SUITE), key=lambda s: s["name"])
           if s["witness"]["robot"] == "spatial-7"][:1]  # fmt: skip
"""the first spatial-7 scene (the dozen are planar-7)."""


def test_the_dozen_covers_both_witness_lengths() -> None:
    lengths = [len(s["witness"]["steps"]) for s in DOZEN]
    assert sorted(set(lengths)) == [3, 4] and len(DOZEN) == 2 * PER_FAMILY


@pytest.mark.parametrize("scene", DOZEN + SPATIAL, ids=[s["name"] for s in DOZEN + SPATIAL])
def test_suite_scene_plans_and_rechecks(scene: dict) -> None:
    data = copy.deepcopy(scene["scenario"])
    data["planner"] = {
        **(data.get("planner") or {}),
        "max_expansions": EXPANSIONS,
        "time_limit_s": GENEROUS_TIME_LIMIT_S,
    }
    sc = Scenario.from_dict(data, source=str(SUITE), base_dir=SUITE)
    p = plan(sc, statics=False)
    assert p.feasible, p.reason
    assert p.stopped_by != "time_limit"
    checked = check_plan(p.to_dict())
    assert checked["min_clearance_m"] > 0.0
    assert len(p.steps) >= scene["proof"]["min_steps"]
