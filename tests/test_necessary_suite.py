"""The necessary-witness suite (benchmarks/clutter_suite/): every committed scene loads as a
scenario file, its witness's ideal steps end at the goal, its record says what it should
(snaps, off-lattice angles, a proof); a fixed subset (the hand-built scene and the first
of each family) re-certifies its witness, and one scene per robot passes the independent
re-check; the generator is deterministic in its seed; one scene's one-step proof re-runs
to the same record."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plan_check import check_plan
from rtrkit.model import ideal
from rtrkit.model.robot import load_robot
from rtrkit.planning.clutter import swept_postures
from rtrkit.planning.collision import backbone_points
from rtrkit.planning.necessary_suite import (
    MIN_WITNESS_CLEARANCE_M,
    _Builder,
    _shapes,
    _witness,
    load_suite,
    witness_actions,
)
from rtrkit.planning.planner import replay
from rtrkit.planning.prover import prove_steps
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario

SUITE = Path(__file__).resolve().parents[1] / "benchmarks" / "clutter_suite"
SCENES = load_suite(SUITE)


def _representatives(scenes: list[dict]) -> list[dict]:
    """The scenes whose witness is re-certified (a few seconds each): the hand-built one
    and the first of each family (robot, witness length), a fixed subset however large the
    suite grows; every scene's record is checked by the cheap tests."""
    picked: dict[object, dict] = {}
    for s in scenes:
        key = "hand-built" if s["witness"]["seed"] < 0 else (
            s["witness"]["robot"], len(s["witness"]["steps"])
        )  # fmt: skip
        picked.setdefault(key, s)
    return list(picked.values())


CERTIFIED = _representatives(SCENES)


def test_the_suite_is_there() -> None:
    robots = {s["witness"]["robot"] for s in SCENES}
    assert len(SCENES) >= 1 and robots <= {"planar-7", "spatial-7"}
    # the scene is in it
    assert any("shelf-and-post" in s["name"] for s in SCENES)


@pytest.mark.parametrize("scene", CERTIFIED, ids=[s["name"] for s in CERTIFIED])
def test_witness_certifies(scene: dict) -> None:
    sc = Scenario.load(scene["path"])  # the file as `rtr plan` reads it
    w = scene["witness"]
    steps, _program = replay(sc, witness_actions(w["steps"]))  # raises if a step collides
    clearance = min(s.check.min_clearance_m for s in steps)
    assert clearance >= MIN_WITNESS_CLEARANCE_M - 1e-9
    # the record's clearance is this certificate's (same code, same inputs)
    assert clearance == pytest.approx(w["clearance_m"], abs=1e-9)


@pytest.mark.parametrize("scene", SCENES, ids=[s["name"] for s in SCENES])
def test_scene_loads_and_its_record_holds(scene: dict) -> None:
    sc = Scenario.load(scene["path"])  # the file as `rtr plan` reads it
    w = scene["witness"]
    assert w["clearance_m"] >= MIN_WITNESS_CLEARANCE_M - 1e-9
    state = sc.start
    for u, _lock, ang in witness_actions(w["steps"]):  # the ideal steps (no certificate)
        state = ideal.step(sc.robot, state, list(u), angle_rad=ang).after
    # the goal is the witness's tip, as written (generated: to 0.1 µm; the hand-built
    # example: to 10 µm)
    tip = backbone_points(sc.robot, state.theta_rad)[-1]
    assert np.linalg.norm(tip - sc.goal.position_m) < 1e-5
    proof = scene["proof"]
    assert proof["proven"] and proof["min_steps"] >= 3
    assert all(length["unresolved"] == 0 for length in proof["lengths"])
    if "shelf-and-post" not in scene["name"]:
        # generated witnesses command angles off the 9° and 6° lattices; 4-step ones snap
        if len(w["steps"]) == 4:
            assert max(st["snap_deg"] for st in w["steps"]) >= 1.0
        for st in w["steps"]:
            for a in st["angles_deg"].values():
                assert 0.39 <= a % 3.0 <= 2.61


def test_witnesses_pass_the_independent_check() -> None:
    # tests/plan_check.py (own kinematics, 0.2 mm points, 0.05° joint steps) on the first
    # scene of each robot (a few seconds each)
    picked = {}
    for s in SCENES:
        picked.setdefault(s["witness"]["robot"], s)
    for s in picked.values():
        sc = Scenario.load(s["path"])
        steps, program = replay(sc, witness_actions(s["witness"]["steps"]))
        p = Plan(sc, True, None, tuple(steps), program, 0.0, 0, {}, ())
        checked = check_plan(p.to_dict())
        # the point-sampled clearance is at most the certified one plus the 0.2 mm spacing
        assert checked["min_clearance_m"] > 0.0
        assert checked["min_clearance_m"] == pytest.approx(
            min(st.check.min_clearance_m for st in steps), abs=3e-4
        )


def _layout(robot: str, seed: int, steps: int) -> tuple[list, list]:
    rb = load_robot(robot)
    rng = np.random.default_rng([seed, int(rb.is_planar), steps])
    drawn = _witness(rb, rng, steps)
    assert drawn is not None
    b = _Builder(rb, swept_postures(rb, [r for _, _, r in drawn], 0.1))
    tip = backbone_points(rb, drawn[-1][2].after.theta_rad)[-1]
    _shapes(b, tip, rng)
    return [(u, ang) for u, ang, _ in drawn], b.obstacles


def test_generation_is_deterministic_in_the_seed() -> None:
    # the same seed: the same witness and the same obstacles, twice in a process; a
    # different seed: a different witness
    a = _layout("planar-7", 3, 4)
    assert a == _layout("planar-7", 3, 4)
    assert a[0] != _layout("planar-7", 4, 4)[0]
    # and the committed scenes drawn at their first attempt: their witness again
    for s in SCENES:
        w = s["witness"]
        if w.get("generation", {}).get("attempt") != 0:
            continue
        rb = load_robot(w["robot"])
        rng = np.random.default_rng([w["seed"], int(rb.is_planar), len(w["steps"])])
        drawn = _witness(rb, rng, len(w["steps"]))
        assert drawn is not None
        for (u, ang, _res), st in zip(drawn, w["steps"], strict=True):
            assert [j + 1 for j in u] == st["unlock"]
            for g, v in ang.items():
                assert math.degrees(v) == pytest.approx(st["angles_deg"]["xy"[g]], abs=1e-6)


def test_a_proof_re_runs_to_its_record() -> None:
    # the one-step part of one scene's proof (a fraction of a second): the same counts
    s = SCENES[0]
    sc = Scenario.load(s["path"])
    rec = s["proof"]
    again = prove_steps(
        sc,
        2,
        w_min_deg=rec["w_min_deg"],
        margin_m=rec["margin_m"],
        taylor=rec.get("bound", "lipschitz") == "taylor",
        max_unresolved=rec.get("max_unresolved", 0),
    )
    one = rec["lengths"][0]
    got = again.lengths[0]
    assert got.proven
    assert (got.cells, got.goal_prunes, got.collision_prunes, got.excluded) == (
        one["cells"],
        one["goal_prunes"],
        one["collision_prunes"],
        one["excluded"],
    )
