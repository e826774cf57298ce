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
        0.002, -1e300, final, trace, relax_bits, False, 0.0, np.zeros(vals.size), 0.0, 0.0,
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
    # the cap on a sequence's unresolved cells changes no sequence's exclusion
    uncapped = prove_steps(sc, 2, max_unresolved=0)
    for a, b in zip(proof.lengths, uncapped.lengths, strict=True):
        assert a.excluded == b.excluded
        assert a.unresolved + a.budget_exhausted == b.unresolved + b.budget_exhausted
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


def _bound_scene(robot: str) -> Scenario:
    """Obstacles of every kind the kernel handles, within reach of the robot."""
    if load_robot(robot).is_planar:
        obstacles = [
            {"type": "circle", "centre": [0.02, 0.05], "radius": 0.004},
            {"type": "circle", "centre": [-0.03, 0.075], "radius": 0.006},
            {"type": "box", "centre": [-0.035, 0.059], "size": [0.05, 0.006]},
        ]
        goal = [0.0, 0.07]
    else:
        obstacles = [
            {"type": "sphere", "centre": [0.01, -0.02, 0.06], "radius": 0.005},
            {
                "type": "capsule",
                "a": [-0.08, 0.012, 0.0],
                "b": [0.08, 0.012, 0.12],
                "radius": 0.003,
            },
            # a channel wall: a nearly flat side of a large capsule
            {"type": "capsule", "a": [0.506, 0.0, -0.2], "b": [0.506, 0.0, 0.3], "radius": 0.5},
        ]
        goal = [0.0, 0.0, 0.07]
    return Scenario.from_dict(
        {"name": "bounds", "robot": robot, "obstacles": obstacles, "goal": {"tip_position": goal}}
    )


def _cell_plans(
    rng: np.random.Generator, vals: np.ndarray, w: np.ndarray, count: int
) -> np.ndarray:
    """The corners of the cell ``vals ± w`` and ``count`` random points inside it."""
    nv = vals.size
    corners = ((np.arange(2**nv)[:, None] >> np.arange(nv)[None, :]) & 1) * 2.0 - 1.0
    inside = rng.uniform(-1.0, 1.0, (count, nv))
    return vals[None, :] + np.vstack([corners, inside]) * w[None, :]


def _angles(u: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Joint angles (m, n) of plans ``u`` (m, nv) where joint j's angle is ``u[var[j]]``
    (0 where var[j] is -1)."""
    return np.where(var[None, :] >= 0, u[:, np.maximum(var, 0)], 0.0)


@pytest.mark.parametrize("robot", ["planar-7", "spatial-7"])
def test_first_order_rise_bounds_the_clearance_over_a_cell(robot: str) -> None:
    # rise_bound: no plan of a cell has a clearance (the CollisionModel's own segment
    # distances) above the centre's plus the bound, at the same sample of a straight move
    sc = _bound_scene(robot)
    arr = scene_arrays(sc)
    n, nv = sc.robot.n_joints, 4
    rng = np.random.default_rng(11)
    pts, axes, wit, coef = np.zeros((n + 2, 3)), np.zeros((n, 3)), np.zeros(5), np.zeros(nv)
    sharper = tight = 0
    for _ in range(300):
        vals = rng.uniform(-0.7, 0.7, nv)
        w = 10.0 ** rng.uniform(-4.5, -1.5, nv)
        va, vb = rng.integers(-1, nv, n), rng.integers(-1, nv, n)
        sp = float(rng.uniform())
        q = (1.0 - sp) * _angles(vals[None, :], va)[0] + sp * _angles(vals[None, :], vb)[0]
        _k.backbone(q, arr["axis"], *arr["geo"], pts, axes)
        c = _k.clearance(
            pts, arr["planar"], arr["rounds"], arr["poly_v"], arr["poly_off"], arr["capsules"],
            arr["link_r"], -1e300, wit,
        )  # fmt: skip
        assert c == pytest.approx(float(sc.model.min_clearance(q)), abs=1e-9)
        dev = np.maximum(np.where(va >= 0, w[va], 0.0), np.where(vb >= 0, w[vb], 0.0))
        bound = float(dev @ arr["reach"])
        rise = _k.rise_bound(pts, axes, wit, va, vb, sp, w, coef, float(dev.sum()), bound)
        u = _cell_plans(rng, vals, w, 200)
        got = sc.model.min_clearance((1.0 - sp) * _angles(u, va) + sp * _angles(u, vb))
        assert got.max() <= c + rise + 1e-12
        if wit[0] >= 0:
            # sharper: the witness pair itself, its link point by the project's kinematics
            li, t, y = int(wit[0]), wit[1], wit[2:5]
            pu = backbone_points(sc.robot, (1.0 - sp) * _angles(u, va) + sp * _angles(u, vb))
            x = (1.0 - t) * pu[:, li] + t * pu[:, li + 1]
            x0 = (1.0 - t) * pts[li] + t * pts[li + 1]
            if arr["planar"]:
                x[:, 0] = 0.0
            rises = np.linalg.norm(x - y, axis=1) - np.linalg.norm(x0 - y)
            assert rises.max() <= rise + 1e-12
            tight += rises.max() > 0.5 * rise
        sharper += rise < 0.5 * bound
    assert sharper >= 80  # the bound is sharper than B on many cells (else it prunes nothing)
    assert tight >= 80  # and a cell's plans come near it (it is not loose)


@pytest.mark.parametrize("robot", ["planar-7", "spatial-7"])
def test_first_order_goal_gap_bounds_the_tip_distance(robot: str) -> None:
    # goal_gap_bound: no plan of a cell puts the tip nearer the goal (the project's forward
    # kinematics, backbone_points) than the bound
    sc = _bound_scene(robot)
    arr = scene_arrays(sc)
    rb = sc.robot
    n, k = rb.n_joints, 2
    nv = 2 * k
    rng = np.random.default_rng(12)
    pts, axes, coef = np.zeros((n + 2, 3)), np.zeros((n, 3)), np.zeros(nv)
    dev, dev_f, var_f = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
    sharper = 0
    for _ in range(300):
        masks = rng.uniform(size=(k, n)) < 0.5
        masks[:, 0] |= ~masks.any(axis=1)
        vals = rng.uniform(-0.7, 0.7, nv)
        w = 10.0 ** rng.uniform(-4.5, -1.5, nv)
        _k._deviation(masks, arr["axis"], w, dev, dev_f, var_f)
        final = _angles(vals[None, :], var_f)[0]
        _k.backbone(final, arr["axis"], *arr["geo"], pts, axes)
        bound_tip = float(dev_f @ arr["reach"])
        # a goal beside the tip, up to twice the Lipschitz bound away in a random direction
        d = rng.normal(size=3)
        if arr["planar"]:
            d[0] = 0.0
        goal = pts[-1] + d / np.linalg.norm(d) * rng.uniform(0.0, 2.0) * bound_tip
        lb = _k.goal_gap_bound(pts, axes, goal, var_f, w, coef, float(dev_f.sum()), bound_tip)
        tips = backbone_points(rb, _angles(_cell_plans(rng, vals, w, 200), var_f))[:, -1, :]
        assert np.linalg.norm(tips - goal, axis=1).min() >= lb - 1e-12
        sharper += lb > float(np.linalg.norm(pts[-1] - goal)) - 0.5 * bound_tip
    assert sharper >= 80
