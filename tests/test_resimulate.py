"""Friction re-simulation of plans with rtrkit.statics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.planning.collision import CollisionModel, Sphere
from rtrkit.planning.planner import plan
from rtrkit.planning.resimulate import resimulate


@pytest.fixture(scope="module")
def oa():
    """The demo's quasi-static plan (the planner's energy envelope off), whose steps the
    figures below describe (the envelope's plan drives joint 1 to -53.9°, 0.1° inside its
    stop, where the friction statics of step 2 does not converge)."""
    import rtrkit.planning.certify as certify

    old = certify.DYNAMIC_ENVELOPE
    certify.DYNAMIC_ENVELOPE = False
    try:
        return plan("obstacle-avoidance", statics=True)
    finally:
        certify.DYNAMIC_ENVELOPE = old


def test_frictionless_resimulation_matches_the_ideal_plan():
    # planar-7 has mu = 0: the statics (a second formulation) must reproduce the ideal
    # plan; Newton converges to 1e-10 N·m, i.e. ~1e-8 rad on k_free = 0.01 N·m/rad.
    p = plan("both-sides", statics=True)
    st = p.statics
    assert st["mu"] == 0.0 and st["converged"]
    assert st["max_deviation_deg"] < 1e-5 and st["colliding_steps"] == []


def test_friction_deviation_on_the_prototype(oa):
    st = oa.statics
    assert st["mu"] == pytest.approx(0.085) and st["converged"]
    # Step 1 drives one joint (J1) from the start: its tendon's length fixes the angle
    # whatever the friction, so the prediction equals the plan (Newton tolerance).
    assert len(oa.steps[0].lock) == 1 and st["steps"][0]["max_deviation_deg"] < 1e-6
    # Two x-joints driven together (step 2 unlocks joints 5 and 7): friction lowers the
    # distal tension, so they part by a fraction of a degree (the paper's table: 0.2-1.2°).
    two = [s for s, step in zip(st["steps"], oa.steps, strict=True) if len(step.lock) >= 2]
    assert any(0.01 < s["max_deviation_deg"] < 3.0 for s in two)
    assert st["colliding_steps"] == []
    d = oa.to_dict()["statics"]
    assert {"max_deviation_deg", "colliding_steps", "steps"} <= set(d)


def test_predicted_collision_is_flagged(oa):
    last = oa.statics["steps"][-1]
    pred = np.radians(last["theta_deg"])
    ideal = oa.steps[-1].after.theta_rad
    rb = oa.scenario.robot
    tp, ti = tip_pose_batch(rb, pred)[0], tip_pose_batch(rb, ideal)[0]
    gap = np.linalg.norm(tp - ti)
    assert gap > 5e-5
    u = (tp - ti) / gap
    r_s, r_l = 0.003, oa.scenario.link_radius_m
    centre = tp + u * (r_s + r_l - 0.2 * gap)  # predicted tip inside, ideal tip outside
    model = CollisionModel(rb, (*oa.scenario.obstacles, Sphere(tuple(centre), r_s, "probe")), r_l)
    assert model.min_clearance(ideal) > 0
    sc2 = dataclasses.replace(oa.scenario, model=model)
    again = resimulate(dataclasses.replace(oa, scenario=sc2, statics=None))
    assert again.statics["colliding_steps"][-1] == len(oa.steps)
    assert "probe" in again.statics["steps"][-1]["collision"]
