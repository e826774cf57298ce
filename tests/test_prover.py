"""The step-count prover (rtrkit.planning.prover) against independent references.

* its snap-and-drive model against :func:`rtrkit.model.ideal.step` (the project's step
  model, a different formulation: free equilibria solved from the tensions) on random
  two-step sequences of planar-7 and spatial-7 and three-step sequences of planar-7;
* its one-step verdict against a brute force over a fine angle grid with the vectorised
  collision model (:class:`rtrkit.planning.collision.CollisionModel`, segment distances)
  on two scenes: one where a one-step plan exists, one where none does.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rtrkit.model import ideal
from rtrkit.model.errors import CommandError, RtrError
from rtrkit.model.robot import load_robot
from rtrkit.model.state import RobotState
from rtrkit.planning import _prover_kernel as _k
from rtrkit.planning.collision import backbone_points
from rtrkit.planning.prover import prove_steps, scene_arrays
from rtrkit.planning.scenario import Scenario

SHELF = Path(__file__).resolve().parents[1] / "examples" / "shelf-and-post.yaml"


def _trace(
    sc: Scenario, sets: list[list[int]], angles: list[dict[int, float]], relax_bits: int = 0
) -> np.ndarray:
    arr = scene_arrays(sc)
    n = sc.robot.n_joints
    masks = np.zeros((len(sets), n), dtype=bool)
    vals = np.zeros(2 * len(sets))
    for i, (s, a) in enumerate(zip(sets, angles, strict=True)):
        masks[i, s] = True
        for g, v in a.items():
            vals[2 * i + g] = v
    trace = np.zeros((len(sets), 2, n))
    final = np.zeros(n)
    _k.plan_motion(
        vals, masks, arr["axis"], arr["reach"], 0.01, arr["geo"], arr["planar"],
        np.zeros((0, 4)), np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros((0, 7)),
        0.002, -1e300, final, trace, relax_bits,
    )  # fmt: skip
    return trace


def _rule_scene(robot: str) -> Scenario:
    """An empty scene on ``robot`` (the snap-rule tests need its arrays only)."""
    planar = load_robot(robot).is_planar
    return Scenario.from_dict(
        {
            "name": "snap-rule",
            "robot": robot,
            "obstacles": [],
            "goal": {"tip_position": [0.0, 0.07] if planar else [0.0, 0.0, 0.07]},
        }
    )


@pytest.mark.parametrize(("robot", "steps"), [("planar-7", 3), ("spatial-7", 2)])
def test_snap_rule_matches_the_ideal_step(robot: str, steps: int) -> None:
    rb = load_robot(robot)
    sc = _rule_scene(robot)
    rng = np.random.default_rng(7)
    checked = snapped = 0
    while checked < 25:
        sets, angles = [], []
        state = RobotState.straight(rb)
        results = []
        try:
            for _ in range(steps):
                s = [int(j) for j in np.flatnonzero(rng.random(rb.n_joints) < 0.5)] or [3]
                a = {g: float(rng.uniform(-0.8, 0.8)) for g in {int(rb.axis_index[j]) for j in s}}
                res = ideal.step(rb, state, s, angle_rad=a)
                sets.append(s)
                angles.append(a)
                results.append(res)
                state = res.after
        except RtrError:
            continue
        tr = _trace(sc, sets, angles)
        for i, res in enumerate(results):
            # brentq solves the equilibria to 1e-15 rad; the rule gives the command itself
            np.testing.assert_allclose(tr[i, 0], res.unlocked.theta_rad, atol=1e-9)
            np.testing.assert_allclose(tr[i, 1], res.after.theta_rad, atol=1e-9)
            snapped += bool(np.any(np.abs(res.snap_rad) > 1e-6))
        checked += 1
    assert snapped >= 10  # the cases do exercise snaps


@pytest.mark.parametrize(("robot", "steps"), [("planar-7", 2), ("planar-7", 3)])
def test_relaxed_snap_rule_matches_the_ideal_step(robot: str, steps: int) -> None:
    """The prover's rule for a relaxed step (its relaxed groups snap to 0) against
    :func:`rtrkit.model.ideal.step` with ``relax_groups`` (the relaxed tensions solved for
    the free equilibrium), on random sequences that relax a random choice of the groups
    an earlier step commanded (planar: the prover refuses relaxations on spatial robots,
    whose relaxed group moves the other group's equilibrium)."""
    rb = load_robot(robot)
    sc = _rule_scene(robot)
    rng = np.random.default_rng(11)
    checked = relaxed_snaps = 0
    while checked < 25:
        sets, angles, results = [], [], []
        bits = 0
        commanded: set[int] = set()
        state = RobotState.straight(rb)
        try:
            for i in range(steps):
                s = [int(j) for j in np.flatnonzero(rng.random(rb.n_joints) < 0.5)] or [3]
                groups = {int(rb.axis_index[j]) for j in s}
                a = {g: float(rng.uniform(-0.8, 0.8)) for g in groups}
                relax = [g for g in sorted(groups & commanded) if rng.random() < 0.7]
                res = ideal.step(rb, state, s, angle_rad=a, relax_groups=relax)
                for g in relax:
                    bits |= 1 << (2 * i + g)
                sets.append(s)
                angles.append(a)
                results.append(res)
                commanded |= groups
                state = res.after
        except RtrError:
            continue
        tr = _trace(sc, sets, angles, bits)
        for i, res in enumerate(results):
            np.testing.assert_allclose(tr[i, 0], res.unlocked.theta_rad, atol=1e-9)
            np.testing.assert_allclose(tr[i, 1], res.after.theta_rad, atol=1e-9)
            relaxed_snaps += bool(res.relax)
        checked += 1
    assert relaxed_snaps >= 10  # the cases do relax


def _brute_one_step(sc: Scenario, step_deg: float, margin_m: float) -> list[tuple[int, float]]:
    """Every one-step plan on a ``step_deg`` grid (every unlock subset) whose tip lies in the
    goal window and whose drive (from the straight start: no snap) stays above
    ``margin_m`` at 0.05° samples: the CollisionModel's own segment distances."""
    rb = sc.robot
    n = rb.n_joints
    lim = math.degrees(float(rb.limit_rad.min()))
    grid = np.radians(np.arange(-lim, lim + 1e-9, step_deg))
    found = []
    for code in range(1, 2**n):
        mask = ((code >> np.arange(n)) & 1).astype(bool)
        q = np.where(mask[None, :], grid[:, None], 0.0)
        tips = backbone_points(rb, q)[:, -1, :]
        near = np.flatnonzero(
            np.linalg.norm(tips - sc.goal.position_m, axis=1) <= sc.goal.position_tolerance_m
        )
        for i in near:
            k = max(2, math.ceil(abs(grid[i]) / math.radians(0.05)) + 1)
            path = np.linspace(0.0, 1.0, k)[:, None] * q[i][None, :]
            if sc.model.min_clearance(path).min() > margin_m:
                found.append((code, float(np.degrees(grid[i]))))
    return found


def _scene(goal_yz: list[float]) -> Scenario:
    data = Scenario.load(SHELF).spec.model_dump(mode="json")
    data["goal"] = {"tip_position": goal_yz, "position_tolerance": 0.0015}
    return Scenario.from_dict(data)


def test_one_step_verdicts_agree_with_a_brute_force() -> None:
    rb = load_robot("planar-7")
    reachable = backbone_points(rb, np.radians([0, 0, 0, -20.3, -20.3, -20.3, -20.3]))[-1]
    # (a) a goal one step reaches clear of the shelf and the post
    sc = _scene([float(reachable[1]), float(reachable[2])])
    brute = _brute_one_step(sc, 0.1, 0.0001)
    proof = prove_steps(sc, 2)
    assert brute and not proof.proven
    cand = proof.candidate
    assert cand is not None
    # the prover's candidate is a one-step plan the brute force confirms to 0.1° (its
    # angle within a grid step of a brute-force plan on the same unlock set)
    code = sum(1 << (j - 1) for j in cand["unlock"][0])
    angles = [a for c, a in brute if c == code]
    assert angles and min(abs(a - cand["angles_deg"][0]["x"]) for a in angles) <= 0.1 + 1e-9
    # (b) the shelf-and-post goal: no one-step plan, by both
    sc = Scenario.load(SHELF)
    assert _brute_one_step(sc, 0.1, 0.0001) == []
    proof = prove_steps(sc, 2)
    assert proof.proven
    assert proof.lengths[0].excluded == 127 and proof.lengths[0].unresolved == 0


def test_prover_refuses_what_it_cannot_prove() -> None:
    sc = Scenario.load(SHELF)
    with pytest.raises(CommandError, match="min_steps"):
        prove_steps(sc, 5)
    spatial = Scenario.from_dict(
        {
            "name": "s",
            "robot": "spatial-7",
            "obstacles": [],
            "goal": {"tip_position": [0.0, 0.01, 0.07]},
        }
    )
    with pytest.raises(CommandError, match="exact for two steps"):
        prove_steps(spatial, 4)
    data = Scenario.load(SHELF).spec.model_dump(mode="json")
    data["start"] = {"theta_deg": [5, 0, 0, 0, 0, 0, 0]}
    with pytest.raises(CommandError, match="straight"):
        prove_steps(Scenario.from_dict(data), 2)
