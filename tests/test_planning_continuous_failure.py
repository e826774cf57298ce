"""A failed search says why (issue 23, part 4): the closest posture it reached (tip distance
to the goal, its steps), the obstacle most often in the way, whether the goal set is empty;
in the Plan, in ``rtr plan``'s output and in its --json.

The closest posture is re-derived independently: its steps replayed by the JSON re-check's
own forward kinematics (tests/plan_check.py, 4x4 transforms; no rtrkit kinematics) give the
reported tip distance."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import yaml

from plan_check import chain_points
from planning_budgets import scenario, scenario_file
from rtrkit.cli import run
from rtrkit.planning.planner import plan
from rtrkit.planning.scenario import SCENARIOS


def _one_step_narrow_gap() -> dict[str, Any]:
    # narrow-gap needs three steps (the joints below the 7 mm gap can hardly move): with
    # planner.max_steps 1 the lattice is searched to its end without reaching the goal
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["planner"] = {"max_steps": 1, "method": "lattice", "improve_expansions": 0}
    return data


def test_failed_search_reports_closest_posture_and_what_blocked_it() -> None:
    p = plan(scenario(_one_step_narrow_gap()), statics=False)
    assert not p.feasible and p.failure is not None
    rec = p.to_dict()["failure"]
    assert rec["goal_set_empty"] is False and rec["goal_configurations"] >= 1
    close = rec["closest"]
    assert len(close["steps"]) == 1  # max_steps 1
    # the posture follows from its step: the unlocked joints at the commanded angle, the
    # others where they started (straight); its tip by an independent forward kinematics
    theta = np.zeros(7)
    (step,) = close["steps"]
    theta[[j - 1 for j in step["unlock"]]] = math.radians(step["commanded_angle_deg"]["x"])
    np.testing.assert_allclose(np.radians(close["theta_deg"]), theta, atol=1e-9)
    params = p.to_dict()["scenario"]["robot_parameters"]
    tip = chain_points(params, theta)[-1]
    goal = np.array([0.0, -0.02, 0.06])  # narrow-gap's tip goal (y, z) in the base frame
    dist = float(np.linalg.norm(tip - goal))
    # 1e-9 m: two forward kinematics of the same chain in float64
    assert abs(dist - close["tip_distance_m"]) < 1e-9
    assert dist > 0.0015  # outside the goal's 1.5 mm window, else it would be a plan
    # the drops are charged to the scene's obstacles, most first, and add up
    names = {"pin-left", "pin-right", "cap"}
    counts = [b["moves"] for b in rec["blocked_by"]]
    assert {b["obstacle"] for b in rec["blocked_by"]} <= names
    assert counts == sorted(counts, reverse=True) and sum(counts) == rec["blocked_moves"] > 0


def test_empty_goal_set_is_reported_with_the_obstacle_in_the_way() -> None:
    # the tip goal is pin-right's centre: every configuration meeting it puts the tip
    # inside that pin, so the goal set is empty and every rejected candidate meets it
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["goal"]["tip_position"] = [0.0085, 0.05]
    p = plan(scenario(data), statics=False)
    assert not p.feasible and p.failure is not None
    rec = p.failure.to_dict()
    assert rec["goal_set_empty"] is True and rec["goal_configurations"] == 0
    assert rec["blocked_by"][0]["obstacle"] == "pin-right"
    assert "goal set: EMPTY" in "\n".join(p.failure.lines())


def test_rtr_plan_prints_and_writes_the_failure(capsys: Any, tmp_path: Any) -> None:
    f = scenario_file(_one_step_narrow_gap(), tmp_path)
    args = ["plan", str(f), "--no-statics", "--no-replay", "--no-animation"]
    assert run([*args, "--out", str(tmp_path / "o")]) == 1
    out = capsys.readouterr().out
    assert "closest posture reached: tip" in out and "most often in the way" in out
    assert run([*args, "--json", "--out", str(tmp_path / "j")]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["failure"]["closest"]["tip_distance_m"] > 0.0015
    saved = json.loads((tmp_path / "j" / "plan.json").read_text(encoding="utf-8"))
    assert saved["failure"] == data["failure"]
