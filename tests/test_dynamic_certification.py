"""Plans the MuJoCo replay agrees are safe in motion: the replay in the loop (issue 22, part 1).

:func:`rtrkit.sim.certified.plan_certified` plans, replays the plan in MuJoCo, forbids every
step whose dynamic clearance is below the certification margin (``sample_spacing / 2``)
and plans again, for a bounded number of rounds. Checked here:

* the demo scenario (obstacle-avoidance on paper-prototype, whose quasi-static plan passes
  into the bar in step 4) gets, through ``rtr plan --json``, a plan whose every step's
  clearance in a replay run here on the written plan folder
  (:func:`rtrkit.sim.replay.replay` on :func:`~rtrkit.planning.plan_file.load_plan`) is at
  least the margin; the edges it forbade are exactly the steps of the quasi-static plan
  (planned and replayed here) that are below the margin, and no step of the plan it
  returned starts one of them;
* a scenario that is already clear in motion (narrow-gap) gets the plan of the planner
  alone, with no extra round;
* the round bound: ``rounds=0`` on the demo returns the quasi-static plan marked
  ``dynamically_certified: false``; with a replay that rejects every step, the loop stops
  after exactly ``rounds`` re-plannings, each plan avoiding every edge forbidden before it;
* the planning layer's forbidden set alone: a forbidden first step is not taken.

Budgets are counts (the planners' defaults) with the generous time limit of
``tests/planning_budgets.py``; nothing depends on the clock.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from planning_budgets import scenario, scenario_file
from rtrkit.cli import run
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.planning.forbidden import ForbiddenEdge
from rtrkit.planning.plan_file import load_plan
from rtrkit.planning.planner import plan

pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")

import rtrkit.sim.certified as certified
from rtrkit.sim.certified import plan_certified
from rtrkit.sim.replay import replay


def _margin_m(sc) -> float:
    return 0.5 * float(sc.planner.sample_spacing)


def _actions(p) -> list[tuple]:
    """(unlock, lock, commanded angles rounded to 1e-9 rad) of every step."""
    return [
        (s.unlock, s.lock, tuple(sorted((g, round(a, 9)) for g, a in s.angle_rad.items())))
        for s in p.steps
    ]


def _starts(edge: dict, step: dict) -> bool:
    """Whether plan.json step ``step`` is the forbidden edge ``edge`` (both as JSON)."""
    return (
        np.allclose(edge["theta_before_deg"], _before_deg(step), atol=1e-4)
        and edge["lock"] == step["lock"]
        and edge["commanded_angle_deg"].keys() == step["commanded_angle_deg"].keys()
        and all(
            abs(edge["commanded_angle_deg"][g] - v) < 1e-4
            for g, v in step["commanded_angle_deg"].items()
        )
    )


def _before_deg(step: dict) -> list[float]:
    """The posture a plan.json step starts from: after the unlocks less the snap."""
    return [a - s for a, s in zip(step["theta_after_unlock_deg"], step["snap_deg"], strict=True)]


@pytest.fixture
def no_envelope(monkeypatch):
    """The planner without its energy envelope (rtrkit.planning.certify.DYNAMIC_ENVELOPE):
    the quasi-static search of the issue, whose demo plan passes into the bar in motion, so
    that the replay in the loop has a step to forbid (with the envelope the demo's first
    plan is clear in motion already)."""
    monkeypatch.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)


@pytest.fixture(scope="module")
def quasi_static_demo():
    """The demo scenario's quasi-static plan (the planner alone, without its energy
    envelope) and each step's least clearance in a replay run here, for the two tests
    below that need both (a frozen Plan and a tuple: nothing to mutate)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)
        sc = scenario("obstacle-avoidance")
        first = plan(sc, statics=False)
    return sc, first, tuple(s["min_clearance_m"] for s in replay(first).steps)


def test_demo_scenario_gets_a_plan_clear_in_motion(
    tmp_path, capsys, no_envelope, quasi_static_demo
):
    sc, first, first_clear = quasi_static_demo
    margin_m = _margin_m(sc)
    # the quasi-static plan alone, replayed here: which of its steps are below the margin
    unsafe_first = [i for i, c in enumerate(first_clear) if c < margin_m]
    assert unsafe_first, "the demo's quasi-static plan was expected to fail in motion"

    out = tmp_path / "out"
    rc = run(
        [
            "plan",
            str(scenario_file("obstacle-avoidance", tmp_path)),
            "--json",
            "--no-animation",
            "--no-statics",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dynamically_certified"] is True
    rec = data["dynamic_certification"]
    assert rec["reason"] is None
    assert 1 <= rec["rounds"] <= rec["max_rounds"] == certified.DEFAULT_ROUNDS

    # independent: replay the written plan folder
    direct = [s["min_clearance_m"] for s in replay(load_plan(out)).steps]
    assert len(direct) == len(data["steps"])
    assert min(direct) >= margin_m
    # the record's figures at the robot file's damping (factor 1, replayed first) are the
    # direct replay's; its min_clearance_m is the least over every damping factor
    assert rec["damping_factors"][0] == 1.0
    at_1 = [s["min_clearance_by_damping_m"][0] for s in rec["steps"]]
    assert at_1 == pytest.approx(direct, abs=1e-9)
    assert all(
        s["min_clearance_m"] == min(s["min_clearance_by_damping_m"]) >= margin_m
        for s in rec["steps"]
    )
    assert data["dynamic_check"]["unsafe_steps"] == []

    # round 0 forbade exactly the steps of the quasi-static plan that fail in motion
    round0 = rec["history"][0]["forbidden"]
    assert len(round0) == len(unsafe_first)
    first_json = first.to_dict()["steps"]
    for e, i in zip(round0, unsafe_first, strict=True):
        assert _starts(e, first_json[i])
    # and the plan returned starts none of the forbidden edges
    assert rec["forbidden_edges"] == data["planner"]["forbidden_edges"]
    for e in rec["forbidden_edges"]:
        assert not any(_starts(e, st) for st in data["steps"])


def test_clear_scenario_keeps_its_plan():
    """narrow-gap is clear in motion already: the same plan as the planner alone, no round."""
    sc = scenario("narrow-gap")
    alone = plan(sc, statics=False)
    looped = plan_certified(sc, statics=False)
    rec = looped.dynamic
    assert rec["dynamically_certified"] is True
    assert rec["rounds"] == 0 and len(rec["history"]) == 1
    assert rec["forbidden_edges"] == []
    assert _actions(looped) == _actions(alone)
    assert looped.total_time_s == pytest.approx(alone.total_time_s, abs=1e-12)
    assert "forbidden_edges" not in looped.settings
    assert min(rec["min_clearance_m"]) >= _margin_m(sc)
    # replayed at every damping factor; the x10 figures against a replay run here on a
    # robot built from the robot file's dictionary with ten times its joint damping
    assert rec["damping_factors"] == [1.0, 0.1, 10.0]
    assert all(len(st["min_clearance_by_damping_m"]) == 3 for st in rec["steps"])
    rb = sc.robot
    data = rb.to_dict()
    data["dynamics"] = {**data.get("dynamics", {}), "joint_damping": 10 * 1e-4}
    assert rb.dynamics.joint_damping == 1e-4  # the file's default, which the x10 is of
    heavy = Robot.from_dict(data, source="x10")
    again = replay(dataclasses.replace(looped, scenario=dataclasses.replace(sc, robot=heavy)))
    assert [st["min_clearance_by_damping_m"][2] for st in rec["steps"]] == pytest.approx(
        [st["min_clearance_m"] for st in again.steps], abs=1e-9
    )
    assert rec["joint_damping_nms_per_rad"] == pytest.approx([1e-4, 1e-5, 1e-3], rel=1e-12)


def test_a_step_unsafe_at_one_damping_only_is_forbidden(monkeypatch):
    """A stand-in replay that passes every step at the robot file's damping and puts step 1
    inside an obstacle at ten times it: the step is forbidden (the plan is planned again),
    and the record names the damping; a plan clear at every damping needs each replayed."""
    seen: list[float] = []

    class Fake:
        def __init__(self, p):
            c = p.scenario.robot.dynamics.joint_damping
            seen.append(c)
            bad = c > 5e-4 and len(seen) <= 3  # the first plan's x10 replay only
            self.steps = tuple(
                {
                    "step": i + 1,
                    "min_clearance_m": -1.0 if (bad and i == 0) else 1.0,
                    "quasi_static_min_clearance_m": 0.0,
                }
                for i in range(len(p.steps))
            )

    monkeypatch.setattr(certified, "replay", lambda p, options=None, on_progress=None: Fake(p))
    # no gentler steps (no slowdowns, no settles): a rejected step is forbidden at once
    looped = plan_certified(
        scenario("narrow-gap"), rounds=2, statics=False, slow_ladder=(), settle_ladder=()
    )
    rec = looped.dynamic
    # round 0: x1 clear, x0.1 clear, x10 rejects step 1; round 1: all three clear
    assert seen == pytest.approx([1e-4, 1e-5, 1e-3, 1e-4, 1e-5, 1e-3], rel=1e-12)
    assert rec["rounds"] == 1 and rec["dynamically_certified"] is True
    assert rec["history"][0]["unsafe_steps"] == [1] and len(rec["forbidden_edges"]) == 1
    assert rec["history"][0]["damping_factors"] == [1.0, 0.1, 10.0]


def test_a_step_unsafe_at_full_speed_is_slowed_not_forbidden(monkeypatch):
    """A stand-in replay that rejects step 1 while its drive is faster than a quarter of full
    speed: the loop slows it along the ladder (2, then 4), keeps the plan (no re-planning,
    nothing forbidden), and the plan's pack time grows by exactly (4 - 1) x step 1's drive
    time at full speed (the trapezoid stretched: docs/model.md#step)."""
    seen: list[tuple[float, ...]] = []

    class Fake:
        def __init__(self, p):
            slow = tuple(s.bend_slowdown for s in p.steps)
            seen.append(slow)
            self.steps = tuple(
                {
                    "step": i + 1,
                    "min_clearance_m": -1.0 if (i == 0 and slow[0] < 4.0) else 1.0,
                    "quasi_static_min_clearance_m": 0.0,
                }
                for i in range(len(p.steps))
            )

    monkeypatch.setattr(certified, "replay", lambda p, options=None, on_progress=None: Fake(p))
    sc = scenario("narrow-gap")
    alone = plan(sc, statics=False)
    looped = plan_certified(sc, statics=False)
    rec = looped.dynamic
    assert rec["dynamically_certified"] is True and rec["rounds"] == 0
    assert rec["forbidden_edges"] == []
    assert _actions(looped) == _actions(alone)  # the same steps
    n = len(alone.steps)
    # x1 rejects (full speed); x2: x1 rejects again; x4: clear at x1, x0.1, x10
    assert seen == [(1.0,) * n, (2.0,) + (1.0,) * (n - 1)] + [(4.0,) + (1.0,) * (n - 1)] * 3
    assert rec["bend_slowdown"] == [4.0] + [1.0] * (n - 1)
    assert rec["history"][0]["slowed"] == {"1": 4.0}
    bend = [c for c in alone.program.commands if c.step == 1 and c.motor == "bending"]
    assert len(bend) == 1
    assert looped.total_time_s - alone.total_time_s == pytest.approx(
        3.0 * bend[0].duration_s, rel=1e-12
    )
    # the same figure from the pack's own profile of the slowed drive (an independent
    # formula: rest-to-rest trapezoid at v/4 and a/16 over the largest motor rotation)
    b = sc.robot.actuation.bending
    angle = max(abs(v) for v in bend[0].detail["motor_angle_rad"].values())
    v, a = b.max_speed_rad_s / 4, b.accel_rad_s2 / 16
    t4 = 2 * math.sqrt(angle / a) if angle <= v * v / a else angle / v + v / a
    slowed = [c for c in looped.program.commands if c.step == 1 and c.motor == "bending"]
    assert slowed[0].duration_s == pytest.approx(t4, rel=1e-12)
    assert slowed[0].detail["bend_slowdown"] == 4.0


@pytest.mark.parametrize("factors", [(), (0.0,), (1.0, 1.0), (1e4,)])
def test_bad_damping_factors_are_refused(factors):
    with pytest.raises(CommandError, match="damping"):
        plan_certified(scenario("narrow-gap"), damping_factors=factors)


def test_zero_rounds_on_the_demo_is_not_certified(no_envelope, quasi_static_demo):
    sc, alone, alone_clear = quasi_static_demo
    looped = plan_certified(sc, rounds=0, statics=False)
    rec = looped.dynamic
    assert rec["dynamically_certified"] is False
    assert "0 re-planning rounds" in rec["reason"]
    assert rec["rounds"] == 0 and rec["forbidden_edges"] == []
    assert _actions(looped) == _actions(alone)
    assert rec["unsafe_steps"] == [i + 1 for i, c in enumerate(alone_clear) if c < _margin_m(sc)]
    assert looped.to_dict()["dynamically_certified"] is False


def test_round_bound_with_a_replay_that_rejects_everything(monkeypatch):
    """A stand-in replay that finds every step 1 m inside an obstacle: the loop forbids,
    plans again, and stops after exactly ``rounds`` re-plannings, not certified; every plan
    of a round avoids every edge forbidden before it."""
    seen: list = []

    class Fake:
        def __init__(self, p):
            self.steps = tuple(
                {"step": i + 1, "min_clearance_m": -1.0, "quasi_static_min_clearance_m": 0.0}
                for i in range(len(p.steps))
            )

    def fake_replay(p, options=None, on_progress=None):
        seen.append(p)
        return Fake(p)

    monkeypatch.setattr(certified, "replay", fake_replay)
    sc = scenario("narrow-gap")
    looped = plan_certified(sc, rounds=2, statics=False, slow_ladder=(), settle_ladder=())
    rec = looped.dynamic
    assert len(seen) == 3  # the first plan and two re-plannings
    assert rec["rounds"] == 2 and rec["dynamically_certified"] is False
    assert "2 re-planning rounds" in rec["reason"]
    forbidden: list[ForbiddenEdge] = []
    for p in seen:
        for s in p.steps:
            assert not any(
                e.at(s.before.theta_rad) and e.same_action(s.lock, s.angle_rad) for e in forbidden
            )
        forbidden += [ForbiddenEdge.from_step(s) for s in p.steps]
    # every step of the first two plans forbidden (the last plan's are not: the rounds ran out)
    assert len(rec["forbidden_edges"]) == len(seen[0].steps) + len(seen[1].steps)
    assert _actions(looped) == _actions(seen[-1])


def test_forbidden_first_step_is_not_taken():
    """The planning layer alone: forbid the first step of narrow-gap's plan; the new plan
    does not start with it, and is certified as every plan is."""
    sc = scenario("narrow-gap")
    alone = plan(sc, statics=False)
    s0 = alone.steps[0]
    edge = ForbiddenEdge.of(s0.before.theta_rad, s0.lock, s0.angle_rad)
    other = plan(sc, statics=False, forbidden=[edge])
    assert other.feasible
    first = other.steps[0]
    assert not (
        np.allclose(first.before.theta_rad, s0.before.theta_rad)
        and first.lock == s0.lock
        and all(
            math.isclose(first.angle_rad.get(g, math.nan), a, abs_tol=1e-9)
            for g, a in s0.angle_rad.items()
        )
    )
    assert other.settings["forbidden_edges"] == [edge.to_dict()]


@pytest.mark.parametrize("rounds", [-1, 101, 2.5])
def test_rounds_out_of_range_is_refused(rounds):
    with pytest.raises(CommandError, match="rounds"):
        plan_certified(scenario("narrow-gap"), rounds=rounds)  # type: ignore[arg-type]
