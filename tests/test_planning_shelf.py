"""Issue 14's shelf-and-post scene (examples/shelf-and-post.yaml): the hand-built witness
certifies and passes the independent re-check; the lattice planner finds no plan within a
fixed expansion budget; ``method: refine`` plans it with a suffix plan
(:mod:`rtrkit.planning.suffix_plans`), re-checked by tests/plan_check.py. Budgets are
expansion counts (deterministic on any machine), not wall-clock."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plan_check import chain_points, check_plan
from planning_budgets import GENEROUS_TIME_LIMIT_S, scenario, scenario_file
from rtrkit.cli import run
from rtrkit.model import ideal
from rtrkit.model.robot import load_robot
from rtrkit.model.state import RobotState
from rtrkit.planning.planner import plan, replay
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario
from rtrkit.planning.suffix_plans import SUFFIX_AFTER_EXPANSIONS, suffix_actions

SCENE = Path(__file__).resolve().parents[1] / "examples" / "shelf-and-post.yaml"
WITNESS = [(0, -27.6), (2, 47.1), (4, 11.9)]
"""(first joint of the unlocked suffix, 0-based; commanded angle, deg), as in the file."""
CLEARANCE_M = 0.0022
"""the issue's figure: at least 2.2 mm of clearance at every moment of the witness."""


def _scene(**planner) -> Scenario:
    """The example file with the planner settings given and the tests' generous time limit
    (planning_budgets): only the count budgets bound the planner."""
    data = Scenario.load(SCENE).spec.model_dump(mode="json")
    data["planner"] = {**data["planner"], "time_limit_s": GENEROUS_TIME_LIMIT_S, **planner}
    return Scenario.from_dict(data, source=str(SCENE), base_dir=SCENE.parent)


def _witness_plan(sc: Scenario) -> Plan:
    acts = [(tuple(range(c, 7)), tuple(range(c, 7)), {0: math.radians(a)}) for c, a in WITNESS]
    steps, program = replay(sc, acts)  # certifies every step, raises if one is not clear
    return Plan(sc, True, None, tuple(steps), program, 0.0, 0, {}, ())


def test_witness_certifies_and_passes_the_independent_check():
    sc = _scene()
    wp = _witness_plan(sc)
    certified = min(s.check.min_clearance_m for s in wp.steps)
    checked = check_plan(wp.to_dict())  # own kinematics, 0.2 mm points, 0.05° joint steps
    assert certified >= CLEARANCE_M
    assert checked["min_clearance_m"] >= CLEARANCE_M
    # the two formulations agree on the least clearance to within the point spacing
    assert checked["min_clearance_m"] == pytest.approx(certified, abs=2e-4)
    tip = chain_points(wp.to_dict()["scenario"]["robot_parameters"], wp.steps[-1].after.theta_rad)
    assert np.linalg.norm(tip[-1, 1:] - sc.goal.position_m[1:]) < 1e-5  # the goal is its tip


def test_lattice_finds_no_plan_within_its_expansion_budget():
    # 1500 expansions (~6 s here); the default 20 s (~2900 expansions) and a 6° lattice on
    # 6000 expansions fail as well (docs/planning.md), too slow for a test
    p = plan(_scene(method="lattice", max_expansions=1500), statics=False)
    assert not p.feasible and p.stopped_by == "max_expansions"
    assert p.expansions == 1500 and "search limit reached: 1500 states" in p.reason


def test_refine_plans_it_with_a_suffix_plan_that_passes_the_check():
    # default max_expansions: the lattice stage pauses at SUFFIX_AFTER_EXPANSIONS (a count)
    sc = _scene(method="refine", improve_expansions=0)
    p = plan(sc, statics=False)
    assert p.feasible, p.reason
    stages = p.settings["stages"]
    assert stages[0] == {
        **stages[0],
        "stage": "lattice",
        "found": False,
        "expansions": SUFFIX_AFTER_EXPANSIONS,
    }
    assert stages[1]["stage"] == "suffix plans" and stages[1]["found"]
    assert p.settings["suboptimality_bound"] is None  # not a search result: no bound
    checked = check_plan(p.to_dict())
    assert checked["min_clearance_m"] > 0.0
    tip = chain_points(p.to_dict()["scenario"]["robot_parameters"], p.steps[-1].after.theta_rad)
    assert np.linalg.norm(tip[-1] - sc.goal.position_m) <= sc.goal.position_tolerance_m
    # no joint snaps after the first step: each unlocks joints already at the held angle
    for st in p.steps[1:]:
        assert np.allclose(st.snapped.theta_rad, st.before.theta_rad, atol=1e-9)


@pytest.mark.parametrize("robot_name", ["planar-7", "spatial-7"])
def test_suffix_actions_land_on_the_goal_without_snaps(robot_name):
    robot = load_robot(robot_name)
    axis = robot.axis_index
    rng = np.random.default_rng(3)
    # the start with three blocks bent, per group one angle per block (a cut configuration)
    goal = np.zeros(7)
    for block in ([0, 1, 2], [3, 4], [5, 6]):
        for g in (0, 1):
            js = [j for j in block if axis[j] == g]
            goal[js] = rng.uniform(-0.6, 0.6)
    acts = suffix_actions(robot, np.zeros(7), goal)
    assert acts is not None and 1 <= len(acts) <= 5
    assert all(a[0] == tuple(range(a[0][0], 7)) for a in acts)  # suffixes, proximal first
    state = RobotState(np.zeros(7), np.ones(7, dtype=bool), np.zeros(4))
    for k, (_, moving, angles) in enumerate(acts):
        res = ideal.step(robot, state, list(moving), angle_rad=angles)
        if k:
            assert np.allclose(res.unlocked.theta_rad, res.before.theta_rad, atol=1e-9)
        state = res.after
    assert np.allclose(state.theta_rad, goal, atol=1e-12)
    if robot_name == "planar-7":
        assert [a[0][0] for a in acts] == [0, 3, 5]


def test_suffix_actions_keep_to_the_planner_groups():
    robot = load_robot("spatial-7")  # x-joints 1, 3, 5, 7; y-joints 2, 4, 6
    goal = np.zeros(7)
    goal[[4, 6]] = 0.3  # x-joints 5 and 7
    acts = suffix_actions(robot, np.zeros(7), goal, groups=[0])
    assert acts == [((4, 6), (4, 6), {0: 0.3})]  # one step, x-joints only, no y-joint unlocked
    goal[5] = 0.2  # a y-joint changes too: no plan within the x-group
    assert suffix_actions(robot, np.zeros(7), goal, groups=[0]) is None
    assert suffix_actions(robot, np.zeros(7), np.zeros(7)) == []


@pytest.mark.parametrize("name", ["narrow-gap", "tip-behind-obstacle", "target-alignment"])
def test_builtin_tip_goals_never_reach_the_suffix_stage(name):
    # the built-ins plan within 203 lattice expansions: refine's plan is the lattice's
    plans = {
        method: plan(scenario(name, method=method, improve_expansions=0), statics=False)
        for method in ("lattice", "refine")
    }
    lat, ref = plans["lattice"], plans["refine"]
    assert [s["stage"] for s in ref.settings["stages"]] == ["lattice"]
    assert ref.expansions == lat.expansions < SUFFIX_AFTER_EXPANSIONS
    assert [(s.lock, s.angle_rad) for s in ref.steps] == [(s.lock, s.angle_rad) for s in lat.steps]


def test_rtr_plan_on_the_example_file_says_it_is_a_suffix_plan(capsys, tmp_path):
    # the file as a user runs it (defaults: refine, the default count budgets) but with the
    # tests' generous time limit: the 20 s default ran out on a loaded machine (684 lattice
    # states), and no test may depend on the machine's speed. The statics re-simulation is
    # off to keep the test short (the plan is the same).
    scene = scenario_file(SCENE, tmp_path)
    # --no-replay: this test is about the search (the suffix plan); the plan's check in motion
    # (its second drive slowed x8 to clear at a tenth of the damping, docs/model.md#step) takes
    # nine MuJoCo replays, ~2 min, and the slow-down loop is tested in test_dynamic_certification
    rc = run(
        [
            "plan",
            str(scene),
            "--out",
            str(tmp_path / "o"),
            "--no-animation",
            "--no-statics",
            "--no-replay",
        ]
    )
    out = " ".join(capsys.readouterr().out.split())
    assert rc == 0, out
    assert "3 steps" in out
    assert f"a suffix plan into the sampled goal set after {SUFFIX_AFTER_EXPANSIONS}" in out
    check_plan(json.loads((tmp_path / "o" / "plan.json").read_text()))


def test_plan_comparison_figure_draws_the_witness(tmp_path):
    from rtrkit.viz.animation import write_plan_comparison

    wp = _witness_plan(_scene())
    out = write_plan_comparison([("witness", wp), ("again", wp)], tmp_path / "f.png")
    assert out.stat().st_size > 20_000  # two panels with obstacles, postures, sweep
