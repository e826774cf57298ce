"""Generated cluttered scenes with a known witness plan (the planning benchmark's scenes).

A scene is drawn as follows (``generate_scene``, deterministic in its seed):

1. **Witness.** From the straight, locked, untensioned start, 2–4 random ideal steps
   (:func:`rtrkit.model.ideal.step`): each a random unlock set of the planner's
   ``group-ranges`` family and random commanded group angles, uniform within 80 % of the
   joint limits (continuous values, off any lattice). Each step must move some joint by at
   least 8°. The tip position after the last step is the goal (tolerance 1.5 mm, the
   issue's figure).
2. **Swept volume.** Every straight joint-space segment of the witness's motion (the snap
   edges of every unlocking order, the drive; :func:`rtrkit.planning.certify.step_waypoints`)
   sampled every 0.25° of the largest joint change.
3. **Blocking obstacles** ("across the simpler alternatives"): the one-step alternatives
   (from the start, every unlock set with commanded angles solved onto the tip goal,
   :meth:`rtrkit.planning.moves.MoveGenerator.goal_shots`) are blocked one by one: a
   disc/ball of radius 3–6 mm centred on a random point of the alternative's backbone at
   mid-motion, kept only if it stays at least ``keep_clear_m`` (1.5 mm) from the witness's
   swept capsules.
4. **Near obstacles** ("close to its swept volume"): further discs/balls at 1.5–4 mm from a
   random point of the swept volume, kept under the same rule.
5. **Detours blocked** (up to ``adversarial_rounds`` = 8): the baseline planner
   (``method: lattice`` on :data:`BASELINE_BUDGET`: 200 expansions, no refinement pass, a
   deterministic budget) plans the scene; while it finds a plan, a ball is put on the
   point of that plan's swept backbone farthest from the witness's (radius up to 6 mm,
   same 1.5 mm rule) and it plans again. The rounds stop when the baseline fails
   (``baseline_fails``), after the last round, or when the baseline's plan lies everywhere
   within 3 mm + 1.5 mm of the witness's swept volume (nothing can be placed across it
   without touching the witness: the limit of this construction, see docs/planning.md).

The witness is then re-certified on the finished scene with the planner's own certificate
(:func:`rtrkit.planning.planner.replay`): a scene whose witness does not certify is drawn
again. ``witness_time_s`` is the witness's execution time on the pack model (the cost the
planners are compared against). Blocking is heuristic: a scene may still admit a plan that
no round covered; ``alternatives_blocked`` counts the blocked ones. Generation uses
expansion counts, never wall-clock limits, and one seeded RNG: a seed gives the same scene
on any machine and under any load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import RtrError
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.state import RobotState
from rtrkit.planning.certify import step_waypoints
from rtrkit.planning.collision import backbone_points
from rtrkit.planning.moves import unlock_sets

FloatArray = NDArray[np.float64]
__all__ = ["ClutterScene", "generate_scene", "generate_scenes", "swept_postures"]

GOAL_TOLERANCE_M = 0.0015
LINK_RADIUS_M = 0.002
KEEP_CLEAR_M = 0.0015
ADVERSARIAL_ROUNDS = 8
BASELINE_BUDGET: dict[str, Any] = {
    "method": "lattice",
    "max_expansions": 200,
    "time_limit_s": 120.0,
    "improve_time_s": 0.0,
}
"""the baseline's budget in the blocking rounds: a count of expansions (deterministic: a
seed always gives the same scene); the time limit is only a safety net."""


def _baseline(data: dict[str, Any]) -> dict[str, Any]:
    return {**data, "planner": {**data["planner"], **BASELINE_BUDGET}}


def _block(
    robot: Robot,
    planar: bool,
    alt: Any,
    swept_pts: FloatArray,
    min_gap: float,
    rng: np.random.Generator,
    index: int,
) -> dict[str, Any] | None:
    """An obstacle across a plan's swept volume (on the point of its backbone farthest from
    the witness's swept capsules, radius up to 6 mm, at least ``min_gap`` from the witness);
    None when every point of the plan lies within 1.5 mm + ``min_gap`` of the witness."""
    alt_swept = backbone_points(robot, swept_postures(robot, list(_results(alt)), 2.0))
    cand = alt_swept[:, 2:, :].reshape(-1, 3)
    cand = cand[rng.permutation(cand.shape[0])[:300]]
    dist = _segment_distances(swept_pts, cand)
    i = int(np.argmax(dist))
    r = min(0.006, float(dist[i]) - min_gap)
    if r < 0.0015:
        return None
    return _obstacle(planar, cand[i], r, f"detour{index}")


@dataclass(frozen=True)
class ClutterScene:
    """A generated scene: the scenario as a dict (``Scenario.from_dict``), its witness."""

    seed: int
    planar: bool
    scenario: dict[str, Any]
    """the scenario file's content (robot, obstacles, tip goal, planner settings)."""
    witness: tuple[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]], ...]
    """(unlock, lock, commanded angle per group in rad) per witness step."""
    witness_time_s: float
    """the witness's execution time on the pack model."""
    witness_clearance_m: float
    """the least clearance of the witness's certified motion."""
    alternatives_blocked: int
    baseline_fails: bool = False
    """whether the baseline (``method: lattice`` on :data:`BASELINE_BUDGET`) failed on the
    finished scene in the last blocking round (False: it still found a plan)."""


def _results(p: Any) -> list[Any]:
    return [_StepLike(s.before, s.snapped, s.after) for s in p.steps]


@dataclass(frozen=True)
class _StepLike:
    before: RobotState
    unlocked: RobotState
    after: RobotState


def swept_postures(robot: Robot, steps: list[Any], step_deg: float = 0.25) -> FloatArray:
    """(M, n) postures along every straight segment of a motion (``ideal.step`` results: the
    snap edges of every unlocking order, then the drive), ``step_deg`` apart at most."""
    out = []
    for res in steps:
        edges, drive = step_waypoints(
            res.before.theta_rad, res.unlocked.theta_rad, res.after.theta_rad
        )
        for a, b in [*edges, (drive[0], drive[1])]:
            k = max(2, math.ceil(np.max(np.abs(b - a)) / math.radians(step_deg)) + 1)
            out.append(a[None, :] + np.linspace(0.0, 1.0, k)[:, None] * (b - a)[None, :])
    return np.concatenate(out)


def _obstacle(planar: bool, centre: FloatArray, radius: float, name: str) -> dict[str, Any]:
    if planar:
        return {
            "type": "circle",
            "name": name,
            "centre": [float(centre[1]), float(centre[2])],
            "radius": float(radius),
        }
    return {"type": "sphere", "name": name, "centre": [float(c) for c in centre], "radius": radius}


def _segment_distances(points: FloatArray, centres: FloatArray) -> FloatArray:
    """(P,) least distances from ``centres`` (P, 3) to the polylines ``points`` (M, K, 3)."""
    return np.array([_segment_distance(points, c) for c in centres])


def _segment_distance(points: FloatArray, centre: FloatArray) -> float:
    """Least distance from ``centre`` (3,) to the polylines ``points`` (M, K, 3)."""
    a = points[:, :-1, :].reshape(-1, 3)
    b = points[:, 1:, :].reshape(-1, 3)
    ab = b - a
    t = np.clip(((centre - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - centre, axis=1)))


def _witness(robot: Robot, rng: np.random.Generator, n_steps: int) -> list[Any] | None:
    sets = unlock_sets(robot, "group-ranges")
    state = RobotState.straight(robot)
    steps = []
    for _ in range(n_steps):
        for _try in range(40):
            s = sets[int(rng.integers(len(sets)))]
            groups = sorted({int(robot.axis_index[j]) for j in s})
            lim = float(np.min(robot.limit_rad[list(s)]))
            angles = {g: float(rng.uniform(-0.8 * lim, 0.8 * lim)) for g in groups}
            try:
                res = ideal.step(robot, state, list(s), angle_rad=angles)
            except RtrError:
                continue
            if np.max(np.abs(res.after.theta_rad - state.theta_rad)) >= math.radians(8.0):
                steps.append((tuple(s), angles, res))
                state = res.after
                break
        else:
            return None
    return steps


def generate_scene(
    seed: int, *, planar: bool, adversarial_rounds: int = ADVERSARIAL_ROUNDS
) -> ClutterScene:
    """One scene (see the module docstring); deterministic in ``seed`` and ``planar``."""
    from rtrkit.planning.moves import MoveGenerator
    from rtrkit.planning.planner import plan, replay
    from rtrkit.planning.scenario import Scenario

    robot_name = "planar-7" if planar else "spatial-7"
    robot = load_robot(robot_name)
    rng = np.random.default_rng([seed, int(planar)])
    for _attempt in range(50):
        n_steps = int(rng.integers(2, 5))
        wsteps = _witness(robot, rng, n_steps)
        if wsteps is None:
            continue
        results = [r for _, _, r in wsteps]
        final = results[-1].after.theta_rad
        tip = backbone_points(robot, final)[-1]
        if np.linalg.norm(tip - np.array([0.0, 0.0, robot.total_length_m])) < 0.01:
            continue  # a goal near the straight posture: no clutter needed
        goal = {
            "tip_position": [float(tip[1]), float(tip[2])] if planar else tip.tolist(),
            "position_tolerance": GOAL_TOLERANCE_M,
        }
        data: dict[str, Any] = {
            "name": f"clutter-{'planar' if planar else 'spatial'}-{seed}",
            "robot": robot_name,
            "link_radius": LINK_RADIUS_M,
            "obstacles": [],
            "goal": goal,
            "planner": {"time_limit_s": 10.0},
        }
        swept_pts = backbone_points(robot, swept_postures(robot, results))  # (M, n + 2, 3)
        min_gap = LINK_RADIUS_M + KEEP_CLEAR_M
        obstacles: list[dict[str, Any]] = []
        # 3. block the one-step alternatives
        base = Scenario.from_dict(data)
        gen = MoveGenerator(base, [], shots=True)
        start = base.start.theta_rad
        shots = gen.goal_shots(start, gen.sets)
        blocked = 0
        if shots is not None:
            order = rng.permutation(len(shots[0]))[:24]
            for k in order:
                q_end = np.where(shots[0][k], shots[1][k], start)
                mids = backbone_points(robot, np.stack([0.5 * (start + q_end), 0.75 * q_end]))
                for _t in range(6):
                    p = mids[int(rng.integers(2)), int(rng.integers(2, robot.n_joints + 2))]
                    r = float(rng.uniform(0.003, 0.006))
                    if _segment_distance(swept_pts, p) >= r + min_gap:
                        obstacles.append(_obstacle(planar, p, r, f"block{len(obstacles)}"))
                        blocked += 1
                        break
        # 4. obstacles near the swept volume
        n_near = int(rng.integers(2, 5))
        for _t in range(60):
            if n_near == 0:
                break
            m = int(rng.integers(swept_pts.shape[0]))
            j = int(rng.integers(1, robot.n_joints + 2))
            d = rng.normal(size=3)
            if planar:
                d[0] = 0.0
            d /= np.linalg.norm(d)
            r = float(rng.uniform(0.003, 0.006))
            gap = float(rng.uniform(KEEP_CLEAR_M, 0.004))
            p = swept_pts[m, j] + d * (LINK_RADIUS_M + gap + r)
            if p[2] < 0.0:
                continue
            if _segment_distance(swept_pts, p) >= r + min_gap:
                obstacles.append(_obstacle(planar, p, r, f"near{len(obstacles)}"))
                n_near -= 1
        # 5. block what the baseline finds instead of the witness, round after round
        baseline_fails = False
        for _round in range(adversarial_rounds):
            alt = plan(
                Scenario.from_dict(_baseline({**data, "obstacles": obstacles})), statics=False
            )
            if not alt.feasible:
                baseline_fails = True
                break
            placed = _block(robot, planar, alt, swept_pts, min_gap, rng, len(obstacles))
            if placed is None:
                break
            obstacles.append(placed)
            blocked += 1
        if not obstacles:
            continue
        data["obstacles"] = obstacles
        sc = Scenario.from_dict(data)
        try:
            steps, program = replay(sc, [(u, u, a) for u, a, _ in wsteps])
        except RtrError:
            continue
        clearance = min(s.check.min_clearance_m for s in steps)
        return ClutterScene(
            seed,
            planar,
            data,
            tuple((tuple(u), tuple(u), dict(a)) for u, a, _ in wsteps),
            float(program.total_time_s),
            float(clearance),
            blocked,
            baseline_fails,
        )
    raise RtrError(f"no clutter scene drawn for seed {seed} (planar={planar}) in 50 attempts")


def generate_scenes(
    count: int, *, first_seed: int = 0, adversarial_rounds: int = ADVERSARIAL_ROUNDS
) -> list[ClutterScene]:
    """``count`` scenes alternating planar and spatial, seeds ``first_seed``, ..."""
    return [
        generate_scene(first_seed + i, planar=i % 2 == 0, adversarial_rounds=adversarial_rounds)
        for i in range(count)
    ]
