"""Suffix plans: snap-free multi-step plans built backwards from sampled goal configurations.

A goal configuration ``G`` of the sampled goal set (:func:`rtrkit.planning.moves.goal_configurations`)
is the start posture with up to three contiguous blocks of joints at common group angles.
Cut ``G`` where it bends: the first cut is the first joint where ``G`` differs from the
start; after it, a cut at every joint whose goal angle differs from the angle its group was
last set to (the goal angle of that group's first joint after the previous cut). The
**suffix plan** of ``G`` has one step per cut ``c``, proximal cut first: unlock every joint
from ``c`` to the tip (of the planner's groups) and command, per group, the goal angle of
its first joint from ``c`` on. Step ``k`` leaves the joints beyond the next cut at its own
angle, and step ``k + 1`` unlocks exactly those joints: they sit at the angle the held
tensions were set for (the last commanded one), so **no joint snaps** after the first step
(whose joints snap to the start's held equilibrium, 0° without tension, as in any step).
The last step lands on ``G`` exactly: its commanded angles are ``G``'s, continuous, not
the lattice's. Such plans are what a nested hook or S-shape needs (bend the whole chain
one way, the distal part back, the tip part again: ``examples/shelf-and-post.yaml``), and
the lattice search reaches them only when the intermediate angles happen to be on its
lattice: a suffix step commands ``G``'s angle of one block on a longer range, where ``G``
is not common (the lattice carries the angles of the first ``goal_candidates`` goal
configurations, and only on the sets where they are common).

:func:`suffix_plan` builds the suffix plan of every goal configuration, orders them by
their execution time on the pack model (:func:`rtrkit.pack.program.compile_program`) and
certifies them in that order (:func:`rtrkit.planning.certify.certify_step`, every snap
order, the drive), returning the first that certifies: the cheapest certified suffix plan
of the goal set. It costs a replay and a compiled program per goal configuration and a
certificate per step tried (0.7-1.2 s for 108-133 clear goal configurations on planar-7);
``method: refine`` runs it after ``SUFFIX_AFTER_EXPANSIONS`` lattice expansions, or when
the lattice stage ends sooner without a plan (:func:`rtrkit.planning.planner.plan`). See
docs/planning.md, "Planning in clutter".
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import RtrError
from rtrkit.model.robot import Robot
from rtrkit.model.tendons import displacements
from rtrkit.pack.program import StepMotion, compile_program
from rtrkit.planning.certify import certify_step
from rtrkit.planning.forbidden import ForbiddenEdge, is_forbidden
from rtrkit.planning.results import GROUP_NAMES
from rtrkit.planning.scenario import Scenario

FloatArray = NDArray[np.float64]
Action = tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]
"""(unlock, lock, commanded angle per group), 0-based joints, rad: the planner's actions."""
__all__ = [
    "SUFFIX_AFTER_EXPANSIONS",
    "PathStep",
    "SuffixPlan",
    "suffix_actions",
    "suffix_plan",
    "suffix_stage_record",
]

SUFFIX_AFTER_EXPANSIONS = 1000
"""method refine: the lattice stage is paused after this many expansions (a count:
deterministic) for the suffix plans, and resumed for the rest of its share (of
``max_expansions``) when none certifies. The six built-in scenarios plan within 203
expansions, so they never reach it."""
ANGLE_EQUAL_RAD = 1e-9
"""two joint angles closer than this are one segment of a goal configuration."""


@dataclass(frozen=True)
class SuffixPlan:
    """The cheapest certified suffix plan of a goal set (:func:`suffix_plan`)."""

    actions: list[Action]
    """the steps: unlock, lock (0-based), commanded angle per group (rad)."""
    goal: FloatArray
    """(n,) the goal configuration it ends on, rad."""
    total_time_s: float
    """its execution time on the pack model (compiled program), s."""
    tried: int
    """suffix plans certified (or rejected) before this one was found, it included."""
    built: int
    """suffix plans built (goal configurations with a valid suffix plan)."""
    seconds: float
    """wall-clock time spent, s (for information: nothing depends on it)."""

    def path(self, scenario: Scenario) -> list[PathStep]:
        """The plan as the planner's path: a start entry, then one entry per step with its
        action and the cumulative execution time ``g`` (s, compiled program)."""
        ends = _replay_ends(scenario.robot, scenario, self.actions)
        assert ends is not None  # replayed when the plan was built
        times = compile_program(scenario.robot, [e[3] for e in ends]).step_time_s
        out = [PathStep((), (), {}, 0.0)]
        for (unlock, moving, angles), t in zip(self.actions, times, strict=True):
            out.append(PathStep(unlock, moving, angles, out[-1].g + float(t)))
        return out


@dataclass(frozen=True)
class PathStep:
    """One entry of a planner path (the fields :func:`rtrkit.planning.planner.plan` reads
    from the search's nodes): the step's unlock set, moving joints, commanded angles (rad)
    and the execution time from the start to its end ``g`` (s)."""

    unlock: tuple[int, ...]
    moving: tuple[int, ...]
    angles: dict[int, float]
    g: float


def suffix_actions(
    robot: Robot,
    start: FloatArray,
    goal: FloatArray,
    groups: Sequence[int] = (0, 1),
) -> list[Action] | None:
    """The suffix plan's steps from ``start`` (n,) to ``goal`` (n,) (module docstring):
    one step per cut, unlocking the joints of ``groups`` from the cut to the tip; ``[]``
    when ``goal`` is the start, None when it changes a joint of a group outside
    ``groups``. Joints are 0-based; angles rad."""
    n = robot.n_joints
    axis = [int(a) for a in robot.axis_index]
    allowed = set(groups)
    if any(axis[j] not in allowed and abs(goal[j] - start[j]) > ANGLE_EQUAL_RAD for j in range(n)):
        return None
    free = [j for j in range(n) if axis[j] in allowed]
    changed = [j for j in free if abs(goal[j] - start[j]) > ANGLE_EQUAL_RAD]
    if not changed:
        return []

    def commanded(c: int) -> dict[int, float]:
        # per group present from joint c on: the goal angle of its first joint there
        out: dict[int, float] = {}
        for j in free:
            if j >= c and axis[j] not in out:
                out[axis[j]] = float(goal[j])
        return out

    cuts = [changed[0]]
    current = commanded(cuts[0])
    for j in free:
        if j > cuts[0] and abs(goal[j] - current[axis[j]]) > ANGLE_EQUAL_RAD:
            cuts.append(j)
            current = commanded(j)
    actions: list[Action] = []
    for c in cuts:
        joints = tuple(j for j in free if j >= c)
        actions.append((joints, joints, dict(sorted(commanded(c).items()))))
    return actions


def _replay_ends(
    robot: Robot, scenario: Scenario, actions: Sequence[Action]
) -> list[tuple[FloatArray, FloatArray, FloatArray, StepMotion, FloatArray]] | None:
    """The ideal replay of ``actions`` from the scenario's start: per step (before,
    snapped, after, the pack's motion, the tensions held at the unlock); None when a step is impossible (a joint limit,
    an equilibrium beyond a stop)."""
    state = scenario.start
    out = []
    try:
        for unlock, moving, angles in actions:
            res = ideal.step(robot, state, list(moving), angle_rad=dict(angles))
            motion = StepMotion(
                tuple(unlock),
                tuple(moving),
                displacements(robot, res.unlocked.theta_rad),
                displacements(robot, res.after.theta_rad),
            )
            out.append(
                (
                    res.before.theta_rad,
                    res.unlocked.theta_rad,
                    res.after.theta_rad,
                    motion,
                    res.before.tension_n,
                )
            )
            state = res.after
    except RtrError:
        return None
    return out


def suffix_plan(
    scenario: Scenario,
    goals: Sequence[FloatArray],
    *,
    allowed_sets: Sequence[tuple[int, ...]] | None = None,
    deadline: float = math.inf,
    forbidden: Sequence[ForbiddenEdge] = (),
) -> SuffixPlan | None:
    """The cheapest certified suffix plan into any of ``goals`` (module docstring), or None.

    ``allowed_sets``: the unlock sets the planner may use (a suffix step outside them is
    dropped with its plan); steps beyond ``planner.max_steps`` drop the plan too, and so does
    a step in ``forbidden`` (:mod:`rtrkit.planning.forbidden`).
    The work is bounded by the goal set (one suffix plan built per goal configuration, certified
    in cost order), not by the clock; ``deadline`` (a ``time.perf_counter()`` value, the
    planner's ``time_limit_s`` safety net) gives up (None) when it passes before one certifies."""
    t0 = time.perf_counter()
    rb = scenario.robot
    spec = scenario.planner
    groups = [GROUP_NAMES.index(g) for g in spec.groups]
    allowed = None if allowed_sets is None else {tuple(s) for s in allowed_sets}
    start = scenario.start.theta_rad
    built: list[tuple[float, int, list[Action], list[tuple[FloatArray, ...]]]] = []
    seen: set[tuple[tuple[int, ...], ...]] = set()
    for gi, goal in enumerate(goals):
        acts = suffix_actions(rb, start, np.asarray(goal, dtype=float), groups)
        if not acts or len(acts) > spec.max_steps:
            continue
        if allowed is not None and any(a[0] not in allowed for a in acts):
            continue
        key = tuple(
            (*a[0], *np.round(np.array(list(a[2].values())) / 1e-7).astype(int)) for a in acts
        )
        if key in seen:
            continue
        seen.add(key)
        ends = _replay_ends(rb, scenario, acts)
        if ends is None:
            continue
        if forbidden and any(
            is_forbidden(forbidden, e[0], a[1], a[2]) for e, a in zip(ends, acts, strict=True)
        ):
            continue
        program = compile_program(rb, [e[3] for e in ends])
        built.append((program.total_time_s, gi, acts, [(*e[:3], e[4]) for e in ends]))
    built.sort(key=lambda b: (b[0], b[1]))
    for k, (cost, gi, acts, motion) in enumerate(built):
        if time.perf_counter() > deadline:
            break
        if all(
            certify_step(
                scenario.model,
                b,
                s,
                a,
                spec.sample_spacing,
                want_contact=False,
                tension_n=tn,
                unlock=act[0],
            ).clear
            for (b, s, a, tn), act in zip(motion, acts, strict=True)
        ):
            return SuffixPlan(
                acts,
                np.asarray(goals[gi], dtype=float),
                cost,
                k + 1,
                len(built),
                time.perf_counter() - t0,
            )
    return None


def suffix_stage_record(found: SuffixPlan | None) -> dict[str, object]:
    """The ``planner.stages`` entry of the suffix-plan stage (``plan.json``)."""
    if found is None:
        return {"stage": "suffix plans", "found": False}
    return {
        "stage": "suffix plans",
        "found": True,
        "steps": len(found.actions),
        "total_time_s": found.total_time_s,
        "certified_after": found.tried,
        "built": found.built,
        "seconds": found.seconds,
    }
