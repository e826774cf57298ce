"""The planner: both paper demonstrations and the harder built-ins solved, every plan
re-checked independently (tests/plan_check.py), impossible goals rejected with a reason."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from plan_check import check_plan
from planning_budgets import GENEROUS_TIME_LIMIT_S, scenario
from rtrkit.model import ideal
from rtrkit.planning.planner import certify_step, plan, replay, step_waypoints
from rtrkit.planning.scenario import SCENARIOS, Scenario


@pytest.fixture(scope="module")
def plans():
    return {name: plan(scenario(name)) for name in SCENARIOS}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_builtin_scenarios_plan_and_recheck(plans, name):
    p = plans[name]
    assert p.feasible, p.reason
    data = p.to_dict()
    report = check_plan(data)
    # The independent re-check samples points along the links (0.2 mm) and joints in 0.05°
    # steps; its least clearance can only exceed the planner's certified bound (half the
    # 0.5 mm resolution) or be close to it, never be negative (asserted inside check_plan).
    assert report["min_clearance_m"] > 0.0
    assert report["configurations"] > 10 * len(p.steps)
    # durations: the program's per-step times add up to the total
    assert math.isclose(
        sum(s["duration_s"] for s in data["steps"]), data["total_time_s"], rel_tol=1e-12
    )


def test_paper_demonstrations_need_several_steps(plans):
    # Swinging straight across hits the bar: the obstacle avoidance needs more than one step.
    oa = plans["obstacle-avoidance"]
    assert len(oa.steps) >= 2
    direct = ideal.step(
        oa.scenario.robot, oa.scenario.start, [0, 2, 4, 6], angle_rad={0: math.radians(-20)}
    )
    chk = certify_step(
        oa.scenario.model,
        direct.before.theta_rad,
        direct.unlocked.theta_rad,
        direct.after.theta_rad,
        5e-4,
    )
    assert not chk.clear and chk.contact is not None and chk.contact.obstacle_name == "bar"
    ta = plans["target-alignment"]
    final = ta.to_dict()
    assert (
        np.linalg.norm(np.array(final["final_tip_position_m"]) - ta.scenario.goal.position_m)
        <= 0.0015
    )


def test_replay_matches_ideal_steps(plans):
    p = plans["both-sides"]
    steps, program = replay(
        p.scenario,
        [(s.unlock, s.lock, s.angle_rad) for s in p.steps],
        relax=[s.relax_groups for s in p.steps],
    )
    state = p.scenario.start
    for s in steps:
        res = ideal.step(
            p.scenario.robot,
            state,
            list(s.lock),
            angle_rad=s.angle_rad,
            relax_groups=s.relax_groups,
        )
        np.testing.assert_allclose(res.after.theta_rad, s.after.theta_rad, atol=0)
        state = res.after
    assert program.total_time_s == pytest.approx(p.total_time_s, rel=1e-12)


def test_snap_is_checked_in_every_unlock_order():
    # Two snapping joints: the box edges are the 4 single-joint moves of both orders.
    before = np.zeros(3)
    snapped = np.array([0.3, 0.2, 0.0])
    edges, _drive = step_waypoints(before, snapped, snapped)
    assert len(edges) == 4
    mids = {tuple(np.round(a, 6)) for a, _ in edges} | {tuple(np.round(b, 6)) for _, b in edges}
    assert (0.3, 0.0, 0.0) in mids and (0.0, 0.2, 0.0) in mids


def _variant(name, **changes):
    data = yaml.safe_load(SCENARIOS[name])
    for k, v in changes.items():
        data[k] = v
    data["planner"] = {**(data.get("planner") or {}), "time_limit_s": GENEROUS_TIME_LIMIT_S}
    return Scenario.from_dict(data, source=f"{name} variant")


def test_unreachable_tip_goal_rejected_with_reason():
    sc = _variant("narrow-gap", goal={"tip_position": [0.0, 0.2]})
    p = plan(sc)
    assert not p.feasible and "beyond the robot's reach" in p.reason and "75" in p.reason
    assert p.to_dict()["reason"] == p.reason and p.to_dict()["steps"] == []


def test_colliding_goal_configuration_rejected():
    sc = _variant("both-sides", goal={"theta_deg": [-30, 0, 0, 0, 0, 0, 0]})
    p = plan(sc)
    assert not p.feasible and "goal configuration collides" in p.reason and "post-right" in p.reason


def test_colliding_start_rejected():
    sc = _variant("both-sides", start={"theta_deg": [30, 0, 0, 0, 0, 0, 0]})
    p = plan(sc)
    assert not p.feasible and "start posture collides" in p.reason


def test_too_few_steps_reports_the_limit():
    sc = _variant("obstacle-avoidance", planner={"groups": ["x"], "max_steps": 1})
    assert sc.planner.time_limit_s == GENEROUS_TIME_LIMIT_S
    p = plan(sc)
    assert not p.feasible
    assert "at most 1 steps" in p.reason and "no collision-free plan" in p.reason


def test_unreachable_pose_without_candidates():
    # The channel walls leave no configuration with the tip at this point pointing there.
    sc = _variant(
        "confined-channel",
        goal={"tip_position": [0.03, 0.03], "heading_deg": 90, "heading_tolerance_deg": 2},
    )
    p = plan(sc)
    assert not p.feasible and "meets the tip goal" in p.reason


def test_start_with_free_joints():
    # Joints 6 and 7 start free at their (zero-tension) equilibrium 0°: the first step
    # drives them without an unlock operation and locks them.
    sc = _variant("narrow-gap", start={"locked": [True] * 5 + [False, False]})
    p = plan(sc, statics=False)
    assert p.feasible, p.reason
    assert p.steps[0].unlock == () and set(p.steps[0].lock) >= {5, 6}
    check_plan(p.to_dict())
    unlocks = [c for c in p.program.commands if c.step == 1 and c.action == "unlock"]
    assert unlocks == []


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.filter_too_much],
)
@given(
    st.lists(
        st.tuples(st.floats(-0.05, 0.05), st.floats(0.02, 0.085), st.floats(0.002, 0.008)),
        min_size=1,
        max_size=3,
    ),
    st.lists(st.sampled_from([-27.0, -18.0, 0.0, 18.0, 27.0]), min_size=7, max_size=7),
)
def test_random_scenarios_plans_recheck(discs, goal):
    # Random discs and goal postures on planar-7: whatever the planner returns as a plan
    # must pass the independent re-check; otherwise it must say why.
    data = {
        "name": "random",
        "robot": "planar-7",
        "link_radius": 0.002,
        "obstacles": [{"type": "circle", "centre": [y, z], "radius": r} for y, z, r in discs],
        "goal": {"theta_deg": goal},
        "planner": {
            "max_expansions": 300,
            "time_limit_s": GENEROUS_TIME_LIMIT_S,
            "improve_expansions": 0,
        },
    }
    sc = Scenario.from_dict(data)
    assume(float(sc.model.min_clearance(np.zeros(7))) > 0.001)
    assume(float(sc.model.min_clearance(np.radians(goal))) > 0.001)
    p = plan(sc, statics=False)
    if p.feasible:
        check_plan(p.to_dict())
    else:
        assert p.reason
