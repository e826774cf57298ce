"""Planning in clutter (issue 14): early refusal below the certification margin, goal shots
(continuous commanded angles) into a goal window narrower than the lattice step, and
generated scenes with a known witness, every plan and witness re-checked independently
(tests/plan_check.py)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from plan_check import chain_points, check_plan
from planning_budgets import GENEROUS_TIME_LIMIT_S, scenario
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.planning.clutter import generate_scene, generate_scenes
from rtrkit.planning.collision import backbone_points
from rtrkit.planning.moves import MoveGenerator
from rtrkit.planning.planner import certification_margin_m, plan, replay
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario
from rtrkit.planning.search import _Search
from rtrkit.planning.shots import PAIR_KEEP, pair_problems, pair_shots


def _planar(obstacles, goal, **planner):
    return Scenario.from_dict(
        {
            "name": "t",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": obstacles,
            "goal": goal,
            "planner": {"time_limit_s": GENEROUS_TIME_LIMIT_S, **planner},
        }
    )


def _lattice_fails_shots_plan(sc, target, lattice_expansions=None):
    """The lattice search (no goal configuration, the heuristic towards ``target``) stops
    at its limit; the same search with the shots plans: its steps, after the independent
    re-check of the replayed plan."""
    lattice = _Search(sc, [])
    lattice.h_goals = target[None, :]
    if lattice_expansions is not None:
        lattice.max_expansions = lattice_expansions
    path, _, reason = lattice.run()
    assert path is None and "search limit" in reason
    shots = _Search(sc, [], shots=True)
    shots.h_goals = target[None, :]
    path, _, reason = shots.run()
    assert path is not None, reason
    steps, program = replay(sc, [(n.unlock, n.moving, n.angles) for n in path[1:]])
    check_plan(Plan(sc, True, None, tuple(steps), program, 0.0, 0, {}).to_dict())
    return steps


@pytest.mark.parametrize("method", ["lattice", "refine"])
def test_start_below_margin_refused_at_once_with_both_figures(method):
    # planar-7 straight: the links lie on the z axis, 2 mm thick. A post whose surface is
    # 2.1 mm from the axis leaves 0.1 mm of clearance: positive, below the margin 0.25 mm.
    sc = _planar(
        [{"type": "circle", "name": "post", "centre": [0.0071, 0.03], "radius": 0.005}],
        {"tip_position": [-0.03, 0.06]},
        method=method,
    )
    clearance = float(sc.model.min_clearance(np.zeros(7)))
    assert clearance == pytest.approx(0.0001, abs=1e-9)
    p = plan(sc, statics=False)
    assert not p.feasible and p.expansions == 0
    assert "start posture" in p.reason and "'post'" in p.reason
    assert "0.1 mm" in p.reason and "0.25 mm" in p.reason  # both figures
    assert certification_margin_m(sc) == pytest.approx(0.00025)


def test_goal_configuration_below_margin_refused_with_both_figures():
    goal = np.radians([0, 0, 0, 0, 0, 0, 30.0])
    pts = backbone_points(Scenario.load("narrow-gap").robot, goal)
    along = (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
    # a disc of 3 mm radius 0.15 mm beyond the tip's capsule end cap (link radius 2 mm)
    centre = pts[-1] + along * (0.002 + 0.00015 + 0.003)
    sc = _planar(
        [{"type": "circle", "name": "cap", "centre": [centre[1], centre[2]], "radius": 0.003}],
        {"theta_deg": np.degrees(goal).tolist()},
    )
    c_goal = float(sc.model.min_clearance(goal))
    assert 0.0 < c_goal < certification_margin_m(sc)
    p = plan(sc, statics=False)
    assert not p.feasible and p.expansions == 0
    assert "goal configuration" in p.reason and "certification margin of 0.25 mm" in p.reason
    assert f"{c_goal * 1e3:.4g} mm" in p.reason


def test_goal_shots_land_in_a_window_narrower_than_the_lattice_step():
    # One step commands one common angle per group: from a posture, the tips a step can
    # reach form one curve per unlock set. The target lies on one of them (joints 4-7 at
    # 13.7°, off the 9° lattice); the window is 0.1 mm, while a 9° lattice step of those
    # four joints moves the tip by about 5 mm. Every shot must land within half the window.
    robot = Scenario.load("narrow-gap").robot
    theta = np.radians([3.0, -4.0, 7.0, 0.0, 0.0, 5.0, 0.0])
    target = theta.copy()
    target[3:] = math.radians(13.7)
    tip = tip_pose_batch(robot, target[None])[0][0]
    sc = _planar([], {"tip_position": [tip[1], tip[2]], "position_tolerance": 0.0001})
    gen = MoveGenerator(sc, [], shots=True)
    shots = gen.goal_shots(theta, gen.sets)
    assert shots is not None
    masks, assigns, set_idx, angles = shots
    q = np.where(masks, assigns, theta[None, :])
    pos = tip_pose_batch(robot, q)[0]
    err = np.linalg.norm(pos[:, 1:] - tip[1:], axis=1)
    assert np.all(err <= 0.5 * 0.0001 + 1e-12)
    sets = [gen.sets[i] for i in set_idx]
    k = sets.index((3, 4, 5, 6))
    assert math.degrees(angles[k][0]) == pytest.approx(13.7, abs=0.01)
    # the lattice's nearest values miss the window by far
    for v in (9.0, 18.0):
        off = target.copy()
        off[3:] = math.radians(v)
        assert np.linalg.norm(tip_pose_batch(robot, off[None])[0][0] - tip) > 0.002


def test_search_with_goal_shots_reaches_a_window_the_lattice_misses():
    # The target: joints 1-3 at 9° (on the lattice), then joints 4-7 at 13.7° (off it),
    # window 0.1 mm. Without goal configurations the lattice search can only stop at a
    # lattice posture inside the window (none within 300 expansions); with goal shots it
    # lands the last step. The plan is replayed, certified and re-checked independently.
    robot = Scenario.load("narrow-gap").robot
    target = np.radians([9.0, 9.0, 9.0, 13.7, 13.7, 13.7, 13.7])
    tip = tip_pose_batch(robot, target[None])[0][0]
    obstacles = [{"type": "circle", "name": "post", "centre": [-0.02, 0.03], "radius": 0.004}]
    goal = {"tip_position": [tip[1], tip[2]], "position_tolerance": 0.0001}
    sc = _planar(obstacles, goal, max_expansions=300)
    # Both searches get the same guidance (heuristic towards the target posture) and no
    # goal configuration on their lattice; they differ only in the goal shots.
    steps = _lattice_fails_shots_plan(sc, target, lattice_expansions=150)
    end = tip_pose_batch(robot, steps[-1].after.theta_rad[None])[0][0]
    assert np.linalg.norm(end[1:] - tip[1:]) <= 0.5 * 0.0001 + 1e-12


@pytest.fixture(scope="module")
def scenes():
    return generate_scenes(12, first_seed=100, adversarial_rounds=0)


def test_generated_witnesses_recheck(scenes):
    # The witness itself is certified on the finished scene and passes the independent
    # re-check (four of them: the re-check at 0.05° steps is slow on the witnesses' swings).
    # Obstacles are kept 1.5 mm from the swept samples (0.25° apart: a point moves at most
    # 0.33 mm between samples on a 75 mm chain), so the certified clearance is >= 1.2 mm.
    for s in scenes:
        assert s.witness_clearance_m >= 0.0012
    for s in scenes[:4]:
        sc = Scenario.from_dict(s.scenario)
        steps, program = replay(sc, list(s.witness))
        w = Plan(sc, True, None, tuple(steps), program, 0.0, 0, {})
        check_plan(w.to_dict())
        assert program.total_time_s == pytest.approx(s.witness_time_s)


def test_generated_scenes_plan_and_recheck(scenes):
    # An expansion budget, not a time limit: the outcome does not depend on the machine's
    # load (every one of the twelve needs at most 34 expansions today; 400 leaves room).
    for s in scenes:
        data = copy.deepcopy(s.scenario)
        p = plan(scenario(data, max_expansions=400, improve_expansions=0), statics=False)
        assert p.feasible, f"{s.scenario['name']}: {p.reason}"
        check_plan(p.to_dict())


def test_scene_the_baseline_could_not_plan_is_planned_and_rechecks():
    # Scene 11 (spatial-7; benchmarks/bench_search_speed.py's blocked scene): the
    # generator's blocking rounds ended with the baseline (lattice, 200 expansions)
    # failing; the planner on its default method with 400 expansions plans it (202 today),
    # and the plan passes the independent re-check. (Seed 11, not 19 as before: the same
    # claim on a scene whose blocking rounds cost ~11 s of CPU to generate, not ~56 s.)
    s = generate_scene(11, planar=False)
    assert s.baseline_fails
    data = copy.deepcopy(s.scenario)
    p = plan(scenario(data, max_expansions=400, improve_expansions=0), statics=False)
    assert p.feasible, p.reason
    check_plan(p.to_dict())


def test_two_step_shots_reach_a_window_no_single_step_reaches():
    # The target: joints 1-3 at 11.3°, joints 4-7 at -17.9° (two blocks, both off the 9°
    # lattice), window 0.1 mm. From the straight start one step sets one block: one unknown
    # against two tip coordinates, and no set's curve passes through the window. Two steps
    # solved jointly (two unknowns, the intermediate step's angle continuous) land in it.
    robot = Scenario.load("narrow-gap").robot
    target = np.radians([11.3, 11.3, 11.3, -17.9, -17.9, -17.9, -17.9])
    tip = tip_pose_batch(robot, target[None])[0][0]
    sc = _planar([], {"tip_position": [tip[1], tip[2]], "position_tolerance": 0.0001})
    gen = MoveGenerator(sc, [], shots=True)
    start = np.zeros(7)
    assert gen.goal_shots(start, gen.sets) is None
    two = gen.pair_shots(start, gen.sets)
    assert two is not None
    # every two-step shot ends inside half the window, by an independent forward kinematics
    params = sc.to_dict()["robot_parameters"]
    for k, (s2, a2) in enumerate(two.second):
        q = np.where(two.first.masks[k], two.first.assigns[k], start)
        q[list(s2)] = a2[0]
        assert np.allclose(q, two.final[k])
        end = chain_points(params, q)[-1]
        assert np.linalg.norm(end[1:] - tip[1:]) <= 0.5 * 0.0001 + 1e-9
    # unrestricted (the planner keeps the PAIR_KEEP least-moving ones): the target itself
    two = pair_shots(
        robot, sc.goal, start, pair_problems(robot, gen.sets, gen.sets), gen.sets, keep=10_000
    )
    assert two is not None and len(two.second) > PAIR_KEEP
    firsts = [gen.sets[i] for i in two.first.set_idx]
    hits = [
        k
        for k, (s1, (s2, a2)) in enumerate(zip(firsts, two.second, strict=True))
        if s1 == (0, 1, 2) and s2 == (3, 4, 5, 6)
    ]
    assert hits, "the target's own block structure is among the two-step shots"
    found = [
        (math.degrees(two.first.angles[k][0]), math.degrees(two.second[k][1][0])) for k in hits
    ]
    assert any(abs(a - 11.3) < 0.01 and abs(b + 17.9) < 0.01 for a, b in found), found


def test_search_with_two_step_shots_plans_two_off_lattice_steps():
    # Same target, a post beside the straight robot's middle. With no goal configuration
    # and no lattice posture in the 0.1 mm window, the lattice search fails within 150
    # expansions; with the shots, the first step of a two-step shot is queued with its own
    # goal posture in the heuristic, and the plan (two steps, both angles continuous) is
    # replayed, certified and re-checked independently.
    robot = Scenario.load("narrow-gap").robot
    target = np.radians([11.3, 11.3, 11.3, -17.9, -17.9, -17.9, -17.9])
    tip = tip_pose_batch(robot, target[None])[0][0]
    obstacles = [{"type": "circle", "name": "post", "centre": [0.012, 0.04], "radius": 0.004}]
    goal = {"tip_position": [tip[1], tip[2]], "position_tolerance": 0.0001}
    sc = _planar(obstacles, goal, max_expansions=150)
    # both get the same guidance (the heuristic towards the target posture), as in the
    # one-step test above; they differ only in the shots
    steps = _lattice_fails_shots_plan(sc, target)
    angles = [math.degrees(v) for s in steps for v in s.angle_rad.values()]
    assert any(abs(a / 9.0 - round(a / 9.0)) > 0.05 for a in angles[:-1]), angles
    end = chain_points(sc.to_dict()["robot_parameters"], steps[-1].after.theta_rad)[-1]
    assert np.linalg.norm(end[1:] - tip[1:]) <= 0.5 * 0.0001 + 1e-9


def test_generated_scene_is_deterministic_with_baseline_rounds():
    # The blocking rounds run the baseline on an expansion budget (no wall-clock limit),
    # so a seed gives the same scene twice, obstacles and witness alike; a round placed
    # at least one obstacle across a baseline plan, every obstacle clear of the witness.
    # Seed 4: a seed whose baseline plans survive the near obstacles, so that detour rounds
    # run (since the energy envelope joined the certificate, seed 2's baseline fails first)
    a = generate_scene(4, planar=True)
    b = generate_scene(4, planar=True)
    assert a.scenario == b.scenario and a.witness == b.witness
    assert any(o["name"].startswith("detour") for o in a.scenario["obstacles"])
    assert a.witness_clearance_m >= 0.0012


@pytest.mark.parametrize("method", ["lattice", "refine"])
def test_empty_goal_set_refine_searches_with_shots_lattice_refuses(method, monkeypatch):
    # The goal sampler is replaced by one that finds nothing (as when every sampled goal
    # configuration collides in a thin goal set). The lattice method refuses before any
    # search; refine searches with goal shots from the start on, says so in its stages,
    # and its plan is replayed, certified and re-checked independently. Without goal
    # configurations the heuristic is zero (uniform cost): the target is joint 1 at 9°
    # (among the first states expanded) and then joints 4-7 at 13.7° (off the 9° lattice,
    # 0.1 mm window: a goal shot from that state).
    import rtrkit.planning.planner as planner_mod

    robot = Scenario.load("narrow-gap").robot
    target = np.radians([9.0, 0.0, 0.0, 13.7, 13.7, 13.7, 13.7])
    tip = tip_pose_batch(robot, target[None])[0][0]
    obstacles = [{"type": "circle", "name": "post", "centre": [-0.02, 0.03], "radius": 0.004}]
    goal = {"tip_position": [tip[1], tip[2]], "position_tolerance": 0.0001}
    sc = _planar(
        obstacles,
        goal,
        method=method,
        max_expansions=400,
        improve_expansions=0,
        empty_goal_set="search",
    )
    calls = []

    def none_found(*args, **kwargs):
        calls.append(kwargs)
        return []

    monkeypatch.setattr(planner_mod, "goal_configurations", none_found)
    p = plan(sc, statics=False)
    assert calls, "the goal sampler was consulted"
    if method == "lattice":
        assert not p.feasible and p.expansions == 0
        assert "no collision-free configuration" in p.reason
        return
    assert p.feasible, p.reason
    stages = p.settings["stages"]
    assert stages[0] == {"stage": "goal set", "goal_configurations": 0, "goal_samples": 300}
    assert stages[1]["stage"] == "goal shots" and stages[1]["found"]
    check_plan(p.to_dict())
    end = chain_points(sc.to_dict()["robot_parameters"], p.steps[-1].after.theta_rad)[-1]
    assert np.linalg.norm(end[1:] - tip[1:]) <= 0.0001 + 1e-9


def test_refine_failure_names_the_users_limit_and_both_stages():
    # tip-behind-obstacle needs 3 expansions; with max_expansions 2 the lattice stage gets
    # ceil(0.75 * 2) = 2 and the shots stage the 1 left: the reason must name the user's
    # limit (not the stage's share) and what each stage spent.
    p = plan(scenario("tip-behind-obstacle", max_expansions=2, improve_expansions=0), statics=False)
    assert not p.feasible and p.stopped_by == "max_expansions"
    assert "planner.max_expansions = 2 used up" in p.reason
    assert "2 states on the lattice, then 1 with goal shots" in p.reason
