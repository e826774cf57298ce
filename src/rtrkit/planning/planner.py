"""Time-phased motion planning: unlock a set of joints, drive the tendons, lock them again.

**Motion model of one step** (the ideal model of :mod:`rtrkit.model.ideal`, docs/model.md#step):

1. *Unlock* the joints ``U`` one at a time. Each joint unlocked under tension snaps to
   the free equilibrium of its group under the tensions the tendons hold
   (:func:`rtrkit.model.ideal.snap`); the snap swings that one joint from its locked angle to
   the equilibrium. The pack may unlock in any order, so the planner checks the snap for
   *every* order: all edges of the joint-space box spanned by the snapping joints.
2. *Drive*: the free joints of each group move together from the snap angle to the
   commanded common angle; with both groups driven, the two common angles move linearly
   and synchronously (the bending motors are synchronised).
3. *Lock* the joints one at a time while the tendons stay tight: nothing moves (the
   paper: the locking force is small against the tendon tension); the final posture is
   part of the checked motion.

**Collision checking** (:mod:`rtrkit.planning.collision`): every straight joint-space move is
sampled so that no point of the robot moves more than ``sample_spacing`` between
samples (bound ``Σ |Δθ_j| R_j``), and every sample must keep a clearance above half that
spacing; then every intermediate configuration is collision-free as well (clearance is
1-Lipschitz in point positions). The step is certified, not just sampled.

**Search**: A* over the states reached by ideal steps. Actions: an unlock set (see
``PlannerSpec.unlock_sets``) and one commanded common angle per group it contains, taken
from a lattice (``angle_step_deg``) plus the start and goal angles. Cost: execution time
on the actuation pack model (:func:`rtrkit.pack.program.step_time_estimate`: operations,
rail sweeps, synchronised bend), ties broken by step count. Heuristic: each joint that
is not yet at its goal angle needs at least one unlock and one lock operation
(admissible). Edges are checked lazily when their end state is taken from the queue.
States that differ only in held tensions are merged (the cheaper arrival wins).

**Tip goals**: final configurations are chosen first (:func:`goal_configurations`): the
start configuration with one to three contiguous blocks of joints set to common group
angles, solved for the tip pose by batched Levenberg–Marquardt, kept when inside the
limits and collision-free; the search then plans to any of them (or to any lattice
state that meets the tip goal).

**Method** ``refine`` (the default; ``lattice`` is the search above alone): the lattice
search runs on ``LATTICE_SHARE`` of the expansion limit; if it fails at that limit,
the same search goes on (its queue and closed set kept) with a sampled goal set
(``goal_samples`` diverse goal configurations), *goal shots* from every state expanded from
then on (the last step's commanded angles solved continuously onto the tip goal) and
*two-step shots* from the first of them (the last two steps' angles solved jointly, the
intermediate step's angle continuous; :mod:`rtrkit.planning.shots`). Before that, after
``SUFFIX_AFTER_EXPANSIONS`` lattice expansions (or when the lattice is exhausted sooner),
the *suffix plans* into the sampled goal set are tried (:mod:`rtrkit.planning.suffix_plans`:
snap-free nested steps, from each cut of a goal configuration to the tip); at the pause
the cheapest that certifies is the first plan, else the lattice stage resumes for the rest
of its share. Then the anytime passes (weights 1.5, 1.2, 1) on ``improve_expansions``.
**Every switch and every budget is a count** (expansions, goal samples with a fixed seed),
so a scenario gives the same plan on any machine; ``time_limit_s`` (wall clock, from the
start of :func:`plan`) only stops the planning early, and the result then says
``stopped_by = "time_limit"``. When not one sampled goal
configuration is clear, both methods refuse at once by default; with
``planner.empty_goal_set: search`` ``refine`` searches with the shots from the start on
instead (a goal set thinner than the samples; ``planner.stages`` says so) — at the cost of
the whole time limit when the goal is really unreachable, so it is opt-in.
A start or configuration goal clear by less than the certification margin
(``sample_spacing / 2``) is refused before any search, by both methods.

After the search the plan is replayed through :func:`rtrkit.model.ideal.step` (the official
states), compiled into a motor program with rail-optimal ordering
(:func:`rtrkit.pack.program.compile_program`) and every step re-certified.

**Modules**: this one holds :func:`plan` (goal configurations, the search and its
refinement passes, the replay) and :func:`replay`; the search is
:mod:`rtrkit.planning.search`, the move generator (unlock sets, angle lattice, actions and
their cost, tip-goal configurations) :mod:`rtrkit.planning.moves`, the certification of a
step's motion :mod:`rtrkit.planning.certify`, the result types
:mod:`rtrkit.planning.results`. Their public names are re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import PlanningError
from rtrkit.model.tendons import displacements
from rtrkit.pack.program import MotorProgram, StepMotion, compile_program, relax_targets_m
from rtrkit.planning import progress
from rtrkit.planning.certify import certify_step, snap_angles, step_waypoints
from rtrkit.planning.collision import CollisionModel, compiled
from rtrkit.planning.failure import FailureTracker
from rtrkit.planning.forbidden import ForbiddenEdge
from rtrkit.planning.moves import STOP_INSET_RAD, angle_values, goal_configurations, unlock_sets
from rtrkit.planning.results import GROUP_NAMES, Plan, PlanStep
from rtrkit.planning.scenario import ConfigGoal, Scenario, load_scenario
from rtrkit.planning.search import KEY_RESOLUTION_RAD, _Search
from rtrkit.planning.suffix_plans import (
    SUFFIX_AFTER_EXPANSIONS,
    PathStep,
    suffix_plan,
    suffix_stage_record,
)

FloatArray = NDArray[np.float64]
__all__ = [
    "GROUP_NAMES",
    "KEY_RESOLUTION_RAD",
    "STOP_INSET_RAD",
    "Plan",
    "PlanStep",
    "angle_values",
    "certification_margin_m",
    "certify_step",
    "goal_configurations",
    "plan",
    "replay",
    "snap_angles",
    "step_waypoints",
    "unlock_sets",
]

# ---- the planner ----------------------------------------------------------------------------


def _infeasible(
    scenario: Scenario,
    reason: str,
    t0: float,
    expansions: int = 0,
    goals: Sequence[FloatArray] = (),
    stopped_by: str | None = None,
    failure: Any = None,
) -> Plan:
    return Plan(
        scenario,
        False,
        reason,
        (),
        None,
        time.perf_counter() - t0,
        expansions,
        _settings(scenario),
        tuple(goals),
        stopped_by=stopped_by,
        failure=failure,
    )


def _settings(scenario: Scenario) -> dict[str, Any]:
    return {
        **scenario.planner.model_dump(mode="json"),
        "algorithm": "A* over ideal time-phased steps; cost = pack execution time, tie-break step count"
        + (
            "; continuous goal shots from every state, sampled goal set"
            if scenario.planner.method in ("refine", "continuous")
            else ""
        )
        + (
            "; then a seeded tree of steps with continuous commanded angles"
            if scenario.planner.method == "continuous"
            else ""
        ),
    }


LATTICE_SHARE = 0.75
"""method 'refine': the share of ``max_expansions`` given to the lattice search (stage 1; a
count, so the switch to stage 2 is the same on any machine)."""


def _goal_set(sc: Scenario, first: Sequence[FloatArray] = ()) -> list[FloatArray]:
    """The sampled goal set of stage 2: ``goal_samples`` diverse goal configurations (the
    lattice's ranked ones first, the rest farthest-point from random LM starts)."""
    more = goal_configurations(
        sc, count=max(sc.planner.goal_samples, sc.planner.goal_candidates), random_starts=4
    )
    out = list(first)
    for g in more:
        if not any(np.max(np.abs(g - o)) < math.radians(1.0) for o in out):
            out.append(g)
    return out


def certification_margin_m(scenario: Scenario) -> float:
    """The clearance (m) below which the planner refuses a start or goal posture:
    ``sample_spacing / 2``, the resolution at which the branch-and-bound certificate
    (:func:`rtrkit.planning.collision.certify_boxes`) stops subdividing a cell and gives up."""
    return 0.5 * float(scenario.planner.sample_spacing)


def _below_margin(what: str, model: CollisionModel, theta: FloatArray, margin: float) -> str:
    c = model.contact(theta)
    clearance = float(model.min_clearance(theta))
    where = ""
    if c is not None:
        link = "base link" if c.link == 0 else f"link {c.link}"
        where = f" ({link} near obstacle {c.obstacle_name!r})"
    return (
        f"the {what} is clear of the obstacles by only {clearance * 1e3:.4g} mm{where}, below "
        f"the certification margin of {margin * 1e3:.4g} mm (planner.sample_spacing / 2 = "
        f"{margin * 2e3:.4g} mm / 2, the resolution of the motion certificate); refused "
        "before searching: move it clear or lower planner.sample_spacing"
    )


def _describe_contact(model: CollisionModel, theta: FloatArray) -> str:
    c = model.contact(theta)
    if c is None:
        return ""
    link = "base link" if c.link == 0 else f"link {c.link}"
    return f"{link} meets obstacle {c.obstacle_name!r} (clearance {c.clearance_m * 1e3:.3g} mm)"


def _refusal(sc: Scenario, t0: float) -> Plan | None:
    """Refuse at once what no search can change: unequal joint stiffness, a start or
    configuration goal that collides or is clear by less than the certification margin."""
    model = sc.model
    k = sc.robot.k_free_per_joint
    if not np.allclose(k, k[0]):
        return _infeasible(sc, "the ideal step model needs equal k_free on every joint", t0)
    margin = certification_margin_m(sc)
    checks = [("start posture", sc.start.theta_rad)]
    if isinstance(sc.goal, ConfigGoal):
        checks.append(("goal configuration", sc.goal.theta_rad))
    for what, theta in checks:
        clearance = float(model.min_clearance(theta))
        if clearance <= 0.0:
            return _infeasible(sc, f"the {what} collides: " + _describe_contact(model, theta), t0)
        if clearance <= margin:
            return _infeasible(sc, _below_margin(what, model, theta, margin), t0)
    return None


def _goal_postures(sc: Scenario, t0: float) -> list[FloatArray] | Plan:
    """The goal configurations the search plans to, or the refusal of an unreachable tip
    goal (beyond the reach, or no collision-free configuration meets it)."""
    if isinstance(sc.goal, ConfigGoal):
        return [sc.goal.theta_rad]
    goal = sc.goal
    reach = sc.robot.total_length_m
    dist = float(np.linalg.norm(goal.position_m))
    if dist > reach + goal.position_tolerance_m:
        return _infeasible(
            sc,
            f"the tip goal is {dist * 1e3:.4g} mm from the base, beyond the robot's reach "
            f"of {reach * 1e3:.4g} mm (total length)",
            t0,
        )
    goals = goal_configurations(sc)
    if not goals and sc.planner.method == "refine" and sc.planner.empty_goal_set == "search":
        # no sampled goal configuration is clear: the shots may still reach the window
        # (they solve the last steps onto the tip from expanded states), so search on
        goals = _goal_set(sc)
        return goals
    if goals:
        return goals
    tracker = FailureTracker(sc)
    goal_configurations(sc, blocked=tracker)  # which obstacles the candidates meet
    return _infeasible(
        sc,
        failure=tracker.record([], "goal set (no search)", goal_set_empty=True),
        t0=t0,
        reason="no collision-free configuration within the joint limits meets the tip goal "
        f"(position ±{goal.position_tolerance_m * 1e3:g} mm"
        + (
            f", direction ±{math.degrees(goal.heading_tolerance_rad):g}°"
            if goal.direction is not None
            else ""
        )
        + "; tried the start posture with 1-3 blocks of joints bent)",
    )


def _staged_search(
    sc: Scenario,
    goals: list[FloatArray],
    deadline: float,
    forbidden: tuple[ForbiddenEdge, ...] = (),
) -> _Staged:
    """Stage 1, the lattice search (with ``method: refine`` on ``LATTICE_SHARE`` of the
    expansion budget, paused after ``SUFFIX_AFTER_EXPANSIONS`` for the suffix plans into the
    sampled goal set: a certified one is returned as a path of
    :class:`~rtrkit.planning.suffix_plans.PathStep`); stage 2 (``refine``, tip goals, only
    when stage 1 and the suffix plans fail): goal shots and two-step shots. Every switch is
    decided by counts; ``deadline`` (``time.perf_counter()``, the start + ``time_limit_s``)
    only stops the planning early, and ``stopped_by`` then says so. No stage takes an edge
    in ``forbidden`` (:mod:`rtrkit.planning.forbidden`)."""
    spec = sc.planner
    refine = spec.method == "refine" and not isinstance(sc.goal, ConfigGoal)
    if refine and not goals:
        # an empty goal set: a lattice search would be blind (no goal configuration for its
        # heuristic, none of its angles); search with the shots from the start on
        search = _Search(sc, goals, shots=True, forbidden=forbidden)
        search.deadline = deadline
        path, expansions, reason = search.run()
        if path is None:
            reason += (
                "; no collision-free goal configuration was found among "
                f"{spec.goal_samples} sampled (planner.goal_samples), so the search relied on "
                "goal shots and two-step shots alone"
            )
        stages = [
            {"stage": "goal set", "goal_configurations": 0, "goal_samples": spec.goal_samples},
            {
                "stage": "goal shots",
                "resumed": False,
                "found": path is not None,
                "expansions": expansions,
                "two_step_shot_nodes": search.moves.pair_calls,
                "reason": reason,
            },
        ]
        stopped = search.stopped_by if path is None else None
        return _Staged(path, search, goals, expansions, reason, stages, stopped)
    search = _Search(sc, goals, forbidden=forbidden)
    search.deadline = deadline
    share_n = max(1, math.ceil(LATTICE_SHARE * spec.max_expansions))
    if refine:  # the lattice's first SUFFIX_AFTER expansions, the suffix plans, the rest
        search.max_expansions = min(share_n, SUFFIX_AFTER_EXPANSIONS)
    path, expansions, reason = search.run()
    timed_out = search.stopped_by == "time_limit"
    suffix, suffix_ran = None, False
    # suffix plans at the pause (a count), or when the lattice is exhausted
    paused = (
        path is None
        and search.stopped_by == "max_expansions"
        and expansions == SUFFIX_AFTER_EXPANSIONS < share_n
    )
    exhausted = path is None and search.stopped_by is None
    if path is None and refine and "collides" not in reason and not timed_out:
        goals = _goal_set(sc, goals)
        if (paused or exhausted) and spec.lock_failure != "avoid":  # (no lock-failure check)
            suffix = suffix_plan(
                sc, goals, allowed_sets=search.moves.sets, deadline=deadline, forbidden=forbidden
            )
            suffix_ran = True
            timed_out = suffix is None and time.perf_counter() > deadline
        if suffix is None and paused and not timed_out:
            search.max_expansions = share_n - expansions
            path, more, reason = search.run(resume=True)  # the rest of stage 1's share
            expansions += more
            timed_out = search.stopped_by == "time_limit"
    stages = [
        {"stage": "lattice", "found": path is not None, "expansions": expansions, "reason": reason}
    ]
    if suffix_ran:
        stages.append(suffix_stage_record(suffix))
    if suffix is not None and paused:
        # found at the pause: a certified plan now, the anytime passes may still beat it
        return _Staged(suffix.path(sc), search, goals, expansions, "", stages, None)
    if timed_out:
        if "time_limit_s" not in reason:  # the suffix plans ran out of time
            reason = (
                f"search limit reached: planner.time_limit_s = {spec.time_limit_s:g} s (wall "
                f"clock) used up after {expansions} lattice states and the suffix plans "
                "without reaching the goal"
            )
        stages[0]["reason"] = reason
        return _Staged(path, search, goals, expansions, reason, stages, "time_limit")
    stopped = search.stopped_by if path is None else None
    if path is None and refine and "collides" not in reason:
        resume = search.stopped_by == "max_expansions"
        if resume:  # go on with stage 1's queue, shots on every node expanded from now
            search.enable_shots(goals)
        else:  # stage 1 searched its whole lattice: start again with the shots
            lattice = search
            search = _Search(sc, goals, shots=True, forbidden=forbidden)
            search.failure.merge(lattice.failure)
        if suffix is not None:  # the lattice was exhausted: stage 2 must beat the plan
            search.upper_bound = suffix.total_time_s
        search.deadline = deadline
        search.max_expansions = max(1, spec.max_expansions - expansions)
        path, exp2, reason = search.run(resume=resume)
        stopped = search.stopped_by if path is None else None
        if path is None and stopped is not None:
            # name the user's limit, not the stage's share of it
            limit = (
                f"planner.time_limit_s = {spec.time_limit_s:g} s (wall clock)"
                if stopped == "time_limit"
                else f"planner.max_expansions = {spec.max_expansions}"
            )
            reason = (
                f"search limit reached: {limit} used up ({expansions} states on the lattice, "
                f"then {exp2} with goal shots and two-step shots) without reaching the goal"
            )
        expansions += exp2
        stages.append(
            {
                "stage": "goal shots",
                "resumed": resume,
                "found": path is not None,
                "expansions": exp2,
                "two_step_shot_nodes": search.moves.pair_calls,
                "reason": reason,
            }
        )
        if path is None and suffix is not None:
            # the suffix plan stands; the goal shots were cut short only if stopped by a limit
            return _Staged(suffix.path(sc), search, goals, expansions, "", stages, stopped)
    return _Staged(path, search, goals, expansions, reason, stages, stopped)


def _continuous(
    sc: Scenario,
    goals: list[FloatArray],
    deadline: float,
    forbidden: tuple[ForbiddenEdge, ...],
) -> tuple[_Staged, list[Any] | None]:
    """``method: continuous``: method refine's stages on ``lattice_expansions`` (within
    ``max_expansions``; 0: none), then, when they fail, the continuous tree
    (:mod:`rtrkit.planning.continuous`) on ``tree_samples``. A tree plan comes back with a
    lattice search for the improvement passes whose lattice carries the plan's postures
    (their commanded angles), so a pass can only return it or something cheaper. Returns
    (the stages' result, the tree's path or None)."""
    from rtrkit.planning.continuous import grow_tree

    spec = sc.planner
    first = dataclasses.replace(
        sc,
        planner=spec.model_copy(
            update={
                "method": "refine",
                "max_expansions": min(spec.lattice_expansions, spec.max_expansions),
            }
        ),
    )
    if spec.lattice_expansions == 0:  # the tree alone (its goal set: refine's sampled one)
        tip = not isinstance(sc.goal, ConfigGoal)
        found = _Staged(
            None,
            _Search(sc, goals, forbidden=forbidden),
            _goal_set(sc, goals) if tip else goals,
            0,
            "",
            [],
            None,
        )
    else:
        found = _staged_search(first, goals, deadline, forbidden)
    stopped_early = found.stopped_by == "time_limit" or "collides" in found.reason
    if found.path is not None or stopped_early or spec.tree_samples == 0:
        found.search.sc = sc  # its budgets and settings for the improvement passes: the user's
        found.search.spec = spec
        return found, None
    tip = not isinstance(sc.goal, ConfigGoal)
    tree_goals = found.goals if tip and found.goals else goals
    tree = grow_tree(sc, tree_goals, deadline, forbidden)
    tree.search.failure.merge(found.search.failure)
    stages = [*found.stages, tree.record]
    if tree.path is None:
        reason = f"{found.reason}; then {tree.reason}" if found.reason else tree.reason
        return (
            _Staged(
                None, tree.search, tree_goals, found.expansions, reason, stages, tree.stopped_by
            ),
            None,
        )
    improve = _Search(sc, goals, forbidden=forbidden)
    improve.moves.extra_confs = [*improve.moves.extra_confs, *(n.theta for n in tree.path[1:])]
    return _Staged(tree.path, improve, tree_goals, found.expansions, "", stages, None), tree.path


@dataclass
class _Staged:
    """What :func:`_staged_search` found: the path (or None), the last search, its goals,
    the expansions, the reason (no path), the stages' records, the limit that stopped it."""

    path: Any
    search: _Search
    goals: list[FloatArray]
    expansions: int
    reason: str
    stages: list[dict[str, Any]]
    stopped_by: str | None


def _improve(
    sc: Scenario, search: _Search, path: Any, deadline: float
) -> tuple[Any, int, list[Any], float, str | None]:
    """Anytime refinement (ARA*-style): lower weights 1.5, 1.2, 1, pruned by the
    incumbent's cost, on ``improve_expansions`` expansions in all (a count: the same passes
    on any machine), each pass also within ``max_expansions``; ``deadline`` (the start of
    planning + ``time_limit_s``) is only a safety net. The bound holds for the last pass
    that ran to its end. Returns (path, expansions, the passes' records, the suboptimality
    bound, the limit that cut a pass short or None)."""
    spec = sc.planner
    bound = search.weight
    passes: list[dict[str, Any]] = [
        {"weight": search.weight, "cost_estimate_s": path[-1].g, "completed": True}
    ]
    expansions = 0
    budget = int(spec.improve_expansions)
    stopped: str | None = None
    for w in (1.5, 1.2, 1.0):
        if w >= bound:
            continue
        left = budget - expansions
        if left <= 0:
            stopped = "improve_expansions" if budget > 0 else None
            break
        if time.perf_counter() > deadline:
            stopped = "time_limit"
            break
        search.weight = w
        search.upper_bound = path[-1].g
        search.deadline = deadline
        search.max_expansions = min(int(spec.max_expansions), left)
        better, exp_w, _ = search.run()
        expansions += exp_w
        done = better is not None or search.stopped_by is None
        passes.append(
            {
                "weight": w,
                "cost_estimate_s": better[-1].g if better else None,
                "completed": done,
                "expansions": exp_w,
            }
        )
        if better is not None and better[-1].g < path[-1].g - 1e-9:
            path = better
        if done:
            bound = w
        else:
            if search.stopped_by == "time_limit":
                stopped = "time_limit"
            elif exp_w >= left:
                stopped = "improve_expansions"
            else:
                stopped = "max_expansions"
            break
    return path, expansions, passes, bound, stopped


def _retired_note(sc: Scenario) -> tuple[str, ...]:
    """The note on a plan whose scenario sets the retired ``improve_time_s`` (not 0)."""
    value = sc.planner.improve_time_s
    if value is None or value == 0:
        return ()
    return (
        f"planner.improve_time_s = {value:g} s is retired and was ignored: the improvement "
        f"passes are bounded by planner.improve_expansions = {sc.planner.improve_expansions} "
        "expansions (a count, the same plan on any machine)",
    )


def plan(
    scenario: str | Scenario,
    *,
    statics: bool = True,
    forbidden: Sequence[ForbiddenEdge] = (),
) -> Plan:
    """Plan a scenario (name, path or :class:`Scenario`). Never raises for an impossible
    goal: the result has ``feasible = False`` and a ``reason``. The result depends on the
    scenario and its count budgets only, unless ``planner.time_limit_s`` (wall clock) cut
    the planning short: then ``stopped_by`` is ``"time_limit"``. ``forbidden``: steps no
    stage may take (:mod:`rtrkit.planning.forbidden`; the replay in the loop,
    :func:`rtrkit.sim.certified.plan_certified`); ``planner.forbidden_edges`` lists them."""
    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    _pin_fk_backend()
    _clear_memos()
    result = _plan(sc, t0, statics=statics, forbidden=tuple(forbidden))
    note = _retired_note(sc)
    if note and not set(note) <= set(result.notes):
        result = dataclasses.replace(result, notes=(*result.notes, *note))
    return result


def _clear_memos() -> None:
    """Forget the certificates, relaxed snaps and free angles an earlier plan remembered
    (:mod:`rtrkit.planning.certify`, :mod:`rtrkit.planning.relax`,
    :func:`rtrkit.model.ideal.free_angle_under_tension`): they are pure functions, so this
    changes no result, but every plan then costs what it costs alone (a benchmark's second
    plan of a scenario is not faster than its first) and holds no memory of the last."""
    from rtrkit.model import ideal as _ideal
    from rtrkit.planning import certify as _certify
    from rtrkit.planning import relax as _relax

    _certify.clear_memos()
    _relax.clear_memos()
    _ideal.clear_memos()


def _pin_fk_backend() -> None:
    """The same forward kinematics for every pose of every plan of this process: with numba
    installed (the compiled collision kernels run), the compiled FK kernel from the first
    call on. ``tip_pose_batch``'s ``auto`` backend otherwise switches from numpy to numba
    after a count of calls made in this process (the two agree to ~1e-16 relative, not
    bitwise), so a second plan of the same scenario in one process could differ from the
    first in the last bits and, through the search's ties, in its steps."""
    from rtrkit.model.kinematics import has_compiled_kernels

    if compiled():
        has_compiled_kernels()  # loads the FK kernel: ``auto`` runs it from now on


def _plan(
    sc: Scenario, t0: float, *, statics: bool, forbidden: tuple[ForbiddenEdge, ...] = ()
) -> Plan:
    deadline = t0 + float(sc.planner.time_limit_s)
    spec = sc.planner
    tree = spec.tree_samples if spec.method == "continuous" else 0
    progress.start(spec.max_expansions + spec.improve_expansions + tree)
    refused = _refusal(sc, t0)
    if refused is not None:
        return refused
    goals = _goal_postures(sc, t0)
    if isinstance(goals, Plan):
        return goals
    if _Search(sc, goals).is_goal(sc.start.theta_rad) and not sc.start.free.any():
        return Plan(
            sc,
            True,
            None,
            (),
            compile_program(sc.robot, []),
            time.perf_counter() - t0,
            0,
            _settings(sc),
            tuple(goals),
            notes=("the start already meets the goal",),
        )
    tree_path = None
    if sc.planner.method == "continuous":
        found, tree_path = _continuous(sc, goals, deadline, forbidden)
    else:
        found = _staged_search(sc, goals, deadline, forbidden)
    path, search, goals, expansions = found.path, found.search, found.goals, found.expansions
    if path is None and sc.planner.lock_failure == "avoid":
        from rtrkit.planning.safety import plan_ignoring_lock_failure

        return plan_ignoring_lock_failure(sc, found.reason, plan, statics=statics)
    if path is None:
        failure = found.search.failure.record(goals, f"method {sc.planner.method}")
        return _infeasible(sc, found.reason, t0, expansions, goals, found.stopped_by, failure)
    path, exp_i, passes, bound, stopped = _improve(sc, search, path, deadline)
    # a suffix plan or tree plan that no refinement pass beat is not a lattice search
    # result: no bound on its cost
    suffix_only = isinstance(path[-1], PathStep) or path is tree_path
    steps, program = replay(
        sc,
        [(n.unlock, n.moving, n.angles) for n in path[1:]],
        relax=[getattr(n, "relax", ()) for n in path[1:]],
    )
    settings = _settings(sc)
    settings["passes"] = passes
    settings["stages"] = found.stages
    settings["suboptimality_bound"] = None if suffix_only else bound
    settings["optimal_on_lattice"] = bound == 1.0 and not suffix_only
    if forbidden:
        settings["forbidden_edges"] = [e.to_dict() for e in forbidden]
    result = Plan(
        sc,
        True,
        None,
        tuple(steps),
        program,
        time.perf_counter() - t0,
        expansions + exp_i,
        settings,
        tuple(goals),
        stopped_by="time_limit" if "time_limit" in (found.stopped_by, stopped) else stopped,
    )
    if statics:
        from rtrkit.planning.resimulate import resimulate

        result = resimulate(result)
    if sc.planner.lock_failure == "avoid":
        from rtrkit.planning.safety import with_lock_failure

        result = with_lock_failure(result)
    return result


def replay(
    scenario: Scenario,
    actions: Sequence[tuple[Sequence[int], Sequence[int], dict[int, float]]],
    bend_slowdown: Sequence[float] | None = None,
    relax: Sequence[Sequence[int]] | None = None,
    settle_s: Sequence[float] | None = None,
) -> tuple[list[PlanStep], MotorProgram]:
    """Execute actions (unlock, lock, commanded angles) with :func:`rtrkit.model.ideal.step`,
    certify every step's motion and compile the motor program. ``bend_slowdown``: one factor
    (>= 1) per action, the drive's slowdown (:class:`rtrkit.pack.program.StepMotion`);
    None = every drive at full speed. ``relax``: per action the axis groups whose tendons
    are paid out before its unlocks (docs/model.md, "Relaxing before an unlock"); None = none.
    ``settle_s``: per action the dwell after each of its unlocks (s); None = none."""
    slow = [1.0] * len(actions) if bend_slowdown is None else [float(v) for v in bend_slowdown]
    if len(slow) != len(actions):
        raise PlanningError(
            f"bend_slowdown has {len(slow)} factors for {len(actions)} steps; give one per step"
        )
    rel = [()] * len(actions) if relax is None else [tuple(int(g) for g in r) for r in relax]
    if len(rel) != len(actions):
        raise PlanningError(
            f"relax has {len(rel)} entries for {len(actions)} steps; give one per step"
        )
    settle = [0.0] * len(actions) if settle_s is None else [float(v) for v in settle_s]
    if len(settle) != len(actions):
        raise PlanningError(
            f"settle_s has {len(settle)} entries for {len(actions)} steps; give one per step"
        )
    rb = scenario.robot
    state = scenario.start
    raw = []
    for i, (unlock, moving, angles) in enumerate(actions):
        res = ideal.step(rb, state, list(moving), angle_rad=dict(angles), relax_groups=rel[i])
        raw.append((tuple(unlock), tuple(moving), dict(angles), res))
        state = res.after
    motions = []
    relax_m: list[FloatArray | None] = []
    for i, (u, m, _, res) in enumerate(raw):
        d_from = displacements(rb, res.unlocked.theta_rad)
        r_from = r_to = None
        if res.relax:
            r_from = displacements(rb, res.before.theta_rad)
            r_to = relax_targets_m(r_from, d_from, res.relax)
            d_from = d_from.copy()
            d_from[list(res.relax)] = r_to[list(res.relax)]
        relax_m.append(r_to)
        motions.append(
            StepMotion(
                u,
                m,
                d_from,
                displacements(rb, res.after.theta_rad),
                slow[i],
                relax_from_m=r_from,
                relax_to_m=r_to,
                relax_tendons=res.relax,
                settle_s=settle[i],
            )
        )
    program = compile_program(rb, motions)
    steps = []
    for i, (u, m, a, res) in enumerate(raw):
        chk = certify_step(
            scenario.model,
            res.before.theta_rad,
            res.unlocked.theta_rad,
            res.after.theta_rad,
            scenario.planner.sample_spacing,
            tension_n=res.unlock_state.tension_n,  # the energy envelope of the unlock (issue 22)
            unlock=u,
        )
        if not chk.clear:
            raise PlanningError(
                f"internal: replayed step {i + 1} is not certified collision-free "
                f"(min clearance {chk.min_clearance_m:.3g} m)"
            )
        steps.append(
            PlanStep(
                u,
                m,
                a,
                res.before,
                res.unlocked,
                res.after,
                motions[i].displacement_from_m,
                res.displacement_m,
                program.step_time_s[i],
                chk,
                slow[i],
                relax=res.relax,
                relaxed=res.relaxed,
                relax_displacement_m=relax_m[i],
                settle_s=settle[i],
            )
        )
    return steps, program
