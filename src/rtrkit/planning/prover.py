"""Prove that a scene needs at least k steps: no plan with fewer steps reaches the goal.

**What is searched.** Every plan of ``m < k`` ideal steps (:func:`rtrkit.model.ideal.step`)
from the straight, locked, untensioned start: each step unlocks *any* non-empty subset of
the joints (all ``2^n - 1``, not only the planner's families), its joints snap to the
free equilibrium under the tensions held since the previous step, and it drives them to
*any* commanded angle per axis group inside the joint limits (continuous values, not a
lattice). The motion of a step is the planner's (:func:`rtrkit.planning.certify.step_waypoints`):
the snap edges (each unlocking order) and the straight drive.

**Snap targets.** Under the held tensions of the step before, the free equilibrium of a
group is the angle that step commanded (the holding tensions are solved for it), or 0
when the group never was commanded, or 0 too when the step relaxes that group's tendon
before its unlocks (docs/model.md, "Relaxing before an unlock"; the planner's
``planner.relax``: every such variant of a plan must fail for the plan to be excluded) (no tension on its tendons; on spatial robots a group's
on-axis terms under the other group's tendons vanish at 0 by symmetry). This is exact for
every step count on a planar robot and for two steps on a spatial one (after two steps
with one group each, a spatial group's equilibrium moves with the other group's tension):
the prover refuses three-step proofs on spatial robots. ``tests/test_prover.py`` checks
the rule against :func:`rtrkit.model.ideal.step`.

**How** (:mod:`rtrkit.planning._prover_kernel`): for every sequence of m unlock sets a
branch and bound over the box of commanded angles. Every plan in a cell of half-width
``w`` moves every point of the robot at most ``B = Σ_j δ_j R_j`` away from where the
cell's centre plan puts it (the same path parameter), so a cell is dropped when the centre
plan's tip lies farther than ``tol + B`` from the goal, or when one sample of its motion
has clearance ``<= -B`` (every plan of the cell then collides there); by default also by
first-order (Taylor) bounds along the goal's and the obstacle's direction, with a bounded
remainder (docs/planning.md gives the derivation). Cells are halved
down to ``w_min_deg``; a cell left is *unresolved*.

**What a result says.** ``proven`` (no cell left, no budget exhausted): *no* plan with
fewer than k steps, with any unlock sets and any commanded angles, puts the tip inside
the goal window while keeping a clearance above ``margin_m`` along its whole motion in
every unlocking order — a proof over the continuum of angles, not only a lattice, up to
floating point and the ideal step model. Not proven: the candidate with the largest
sampled clearance among unresolved cells whose centre reaches the window is reported (a
plan, or nearly one), with the count of unresolved cells. docs/planning.md ("The
necessary-witness suite") gives the argument and the figures.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError
from rtrkit.planning import _prover_kernel as _k
from rtrkit.planning.collision import Box2D, Capsule, Circle, Polygon, Sphere
from rtrkit.planning.scenario import Scenario, TipGoal

FloatArray = NDArray[np.float64]
__all__ = ["LengthProof", "StepProof", "prove_steps", "scene_arrays"]

W_MIN_DEG = 1.0 / 32.0
"""default finest cell half-width (deg): a candidate left at this width moves no point of
planar-7 more than ~0.15 mm from its centre plan."""
SAMPLE_M = 0.0005
"""default finest sample spacing along the motions (m of point motion)."""
MAX_CELLS = 200_000
"""default cell budget per unlock-set sequence."""
MARGIN_M = 0.0001
"""default clearance margin (m): the proof excludes every plan whose clearance exceeds it
along its whole motion; a plan that grazes an obstacle (least clearance in (0, margin])
is not excluded (docs/planning.md, "The necessary-witness suite")."""
MAX_UNRESOLVED = 16
"""default cap on the unresolved cells of one sequence (its search ends there: the sequence
cannot be excluded any more, and the cap only limits the choice of its candidate). A
family of plans that graze an obstacle at just above the margin leaves tens of thousands
of them: 45 s of CPU for one spatial-7 sequence uncapped, 7.6 s to reach 256."""
COLLIDE_BELOW_M = 0.004
"""cells whose bound B exceeds this are split on the goal test alone (a collision prune
needs a penetration deeper than B; coarse cells almost never have one)."""


@dataclass(frozen=True)
class LengthProof:
    """The search over every plan of ``steps`` steps."""

    steps: int
    sequences: int
    """unlock-set sequences searched ((2^n - 1)^steps)."""
    excluded: int
    """sequences whose every cell was dropped."""
    unresolved: int
    """sequences with cells left at the finest width."""
    budget_exhausted: int
    """sequences whose cell budget ran out (counted as not excluded)."""
    cells: int
    goal_prunes: int
    collision_prunes: int
    unresolved_cells: int
    candidate: dict[str, Any] | None
    """the unresolved candidate with the largest sampled clearance whose centre plan reaches
    the goal window: ``unlock`` (1-based joints per step), ``angles_deg`` (per step, group ->
    commanded angle), ``clearance_m`` (sampled; not a certificate)."""
    seconds: float
    stopped_early: bool = False
    """a clear candidate ended the search (``stop_clear_m``): not proven."""

    @property
    def proven(self) -> bool:
        return self.unresolved == 0 and self.budget_exhausted == 0 and not self.stopped_early


@dataclass(frozen=True)
class StepProof:
    """Whether a scene needs at least ``min_steps`` steps (no plan with fewer)."""

    min_steps: int
    lengths: tuple[LengthProof, ...]
    w_min_deg: float
    sample_m: float
    max_cells: int
    robot: str
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def proven(self) -> bool:
        return len(self.lengths) == self.min_steps - 1 and all(p.proven for p in self.lengths)

    @property
    def candidate(self) -> dict[str, Any] | None:
        for p in self.lengths:
            if p.candidate is not None:
                return p.candidate
        return None

    def to_dict(self) -> dict[str, Any]:
        return {
            "claim": f"no plan with fewer than {self.min_steps} steps (any unlock subsets, any "
            "commanded angles within the limits"
            + (
                ", with or without relaxing a tendon before a step's unlocks"
                if self.settings.get("relaxations")
                else ""
            )
            + ") reaches the goal window with a clearance "
            f"above {self.settings.get('margin_m', 0.0) * 1e3:g} mm along its whole motion",
            "proven": self.proven,
            "relaxations": bool(self.settings.get("relaxations", False)),
            "min_steps": self.min_steps,
            "robot": self.robot,
            "w_min_deg": self.w_min_deg,
            "sample_m": self.sample_m,
            "max_cells": self.max_cells,
            "lengths": [
                {
                    "steps": p.steps,
                    "sequences": p.sequences,
                    "excluded": p.excluded,
                    "unresolved": p.unresolved,
                    "budget_exhausted": p.budget_exhausted,
                    "cells": p.cells,
                    "goal_prunes": p.goal_prunes,
                    "collision_prunes": p.collision_prunes,
                    "unresolved_cells": p.unresolved_cells,
                    "candidate": p.candidate,
                    "seconds": round(p.seconds, 3),
                    "stopped_early": p.stopped_early,
                }
                for p in self.lengths
            ],
            **self.settings,
        }


def scene_arrays(scenario: Scenario) -> dict[str, Any]:
    """The kernel's arrays for a scenario: geometry, obstacles, goal."""
    rb = scenario.robot
    goal = scenario.goal
    if not isinstance(goal, TipGoal) or goal.direction is not None:
        raise CommandError(
            f"scenario {scenario.name!r}: the prover needs a tip-position goal without a "
            "heading or direction"
        )
    st = scenario.start
    if np.any(st.theta_rad != 0.0) or not np.all(st.locked) or np.any(st.tension_n != 0.0):
        raise CommandError(
            f"scenario {scenario.name!r}: the prover starts from the straight, locked, "
            "untensioned posture (the default start)"
        )
    rounds, verts, offs, caps = [], [], [0], []
    for ob in scenario.model.obstacles:
        if isinstance(ob, Circle):
            rounds.append([0.0, ob.centre_m[0], ob.centre_m[1], ob.radius_m])
        elif isinstance(ob, Sphere):
            rounds.append([*ob.centre_m, ob.radius_m])
        elif isinstance(ob, Box2D | Polygon):
            v = ob.vertices()
            verts.extend(v.tolist())
            offs.append(len(verts))
        elif isinstance(ob, Capsule):
            caps.append([*ob.a_m, *ob.b_m, ob.radius_m])
        else:
            raise CommandError(
                f"obstacle {ob.name!r} ({ob.kind}): the prover handles circles, boxes and "
                "polygons (planar), spheres and capsules (spatial)"
            )
    n = rb.n_joints
    return {
        "axis": np.asarray(rb.axis_index, dtype=np.int64),
        "reach": np.array([(n - 1 - j) * rb.pitch_m + rb.tip_offset_m for j in range(n)]),
        "geo": np.array([rb.d3, rb.pitch_m, rb.tip_offset_m]),
        "goal": np.asarray(goal.position_m, dtype=float),
        "tol": float(goal.position_tolerance_m),
        "planar": bool(rb.is_planar),
        "rounds": np.array(rounds, dtype=float).reshape(-1, 4),
        "poly_v": np.array(verts, dtype=float).reshape(-1, 2),
        "poly_off": np.array(offs, dtype=np.int64),
        "capsules": np.array(caps, dtype=float).reshape(-1, 7),
        "link_r": float(scenario.model.link_radius_m),
    }


def _all_sets(scenario: Scenario) -> tuple[NDArray[np.bool_], FloatArray]:
    rb = scenario.robot
    n = rb.n_joints
    codes = np.arange(1, 2**n)
    sets = ((codes[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)
    lim = np.zeros((sets.shape[0], 2))
    for g in (0, 1):
        in_g = sets & (np.asarray(rb.axis_index)[None, :] == g)
        big = np.where(in_g, rb.limit_rad[None, :], np.inf).min(axis=1)
        lim[:, g] = np.where(np.isfinite(big), big, 0.0)
    return sets, lim


def prove_steps(
    scenario: Scenario,
    min_steps: int,
    *,
    w_min_deg: float = W_MIN_DEG,
    sample_m: float = SAMPLE_M,
    max_cells: int = MAX_CELLS,
    stop_clear_m: float | None = None,
    margin_m: float = MARGIN_M,
    relax: bool | None = None,
    taylor: bool = True,
    max_unresolved: int = MAX_UNRESOLVED,
) -> StepProof:
    """Decide whether every plan with fewer than ``min_steps`` steps fails (module doc).

    ``stop_clear_m``: stop at the first candidate whose sampled clearance exceeds it (a
    plan with fewer steps almost surely exists: not proven); None searches everything.
    ``relax`` True: the plans searched include every relaxation the planner can make (a
    step that pays out a commanded group's tendon before its unlocks, so its joints snap to
    0: a plan is excluded only when each of its variants is); False: the step model without
    relaxations; None (default): True on a planar robot, False on a spatial one. On a
    spatial robot relaxing one group moves the other group's equilibrium (the on-axis
    terms), which the snap rule cannot follow: ``relax=True`` is refused there, and a
    spatial proof does not cover relaxed steps. ``taylor`` (default True): the cells are
    also tested with the first-order bounds (module doc), which prune more cells; False:
    the Lipschitz bound B alone (how the proofs before it were made; the same claim).
    ``max_unresolved``: a sequence's search ends at that many unresolved cells (0: no
    limit); such a sequence is not excluded either way, so a proof's verdict does not
    change, only which candidate it reports (the best among the cells searched)."""
    rb = scenario.robot
    if not 2 <= min_steps <= 4:
        raise CommandError(f"min_steps is {min_steps}; the prover handles 2..4")
    if not rb.is_planar and min_steps > 3:
        raise CommandError(
            f"min_steps {min_steps} on the spatial {rb.name}: the prover's snap rule is exact "
            "for two steps on spatial robots (valid: 2..3)"
        )
    if not w_min_deg > 0.0:
        raise CommandError(f"w_min_deg is {w_min_deg}; it must be > 0")
    if relax is None:
        relax = bool(rb.is_planar)
    if relax and not rb.is_planar:
        raise CommandError(
            f"relax=True on the spatial {rb.name}: relaxing one group moves the other's free "
            "equilibrium, which the prover's snap rule does not follow (use relax=False)"
        )
    arr = scene_arrays(scenario)
    sets, lim = _all_sets(scenario)
    lengths = []
    for m in range(1, min_steps):
        t0 = time.perf_counter()
        stats = np.array([0.0, 0.0, 0.0, 0.0, -1e300])
        counts = np.zeros(4, dtype=np.int64)
        seq = np.full(m, -1, dtype=np.int64)
        vals = np.zeros(2 * m)
        _k.prove_length(
            sets, m, lim, arr["axis"], arr["reach"], arr["geo"], arr["goal"], arr["tol"],
            arr["planar"], arr["rounds"], arr["poly_v"], arr["poly_off"], arr["capsules"],
            arr["link_r"], math.radians(w_min_deg), sample_m, max_cells, COLLIDE_BELOW_M,
            math.inf if stop_clear_m is None else stop_clear_m, margin_m, seq, vals, stats,
            counts, bool(relax), bool(taylor), int(max_unresolved),
        )  # fmt: skip
        cand = None
        if seq[0] >= 0:
            cand = {
                "unlock": [[int(j) + 1 for j in np.flatnonzero(sets[s])] for s in seq],
                "angles_deg": [
                    {"xy"[g]: float(np.degrees(vals[2 * i + g])) for g in (0, 1) if lim[s, g] > 0.0}
                    for i, s in enumerate(seq)
                ],
                "clearance_m": float(stats[4]),
            }
        stopped = bool(counts[3])
        lengths.append(
            LengthProof(
                m,
                int(sets.shape[0] ** m),
                int(counts[0]),
                int(counts[1] + counts[3]),
                int(counts[2]),
                int(stats[0]),
                int(stats[1]),
                int(stats[2]),
                int(stats[3]),
                cand,
                time.perf_counter() - t0,
                stopped,
            )
        )
        if stopped:
            break
    return StepProof(
        min_steps,
        tuple(lengths),
        w_min_deg,
        sample_m,
        max_cells,
        rb.name,
        {
            "margin_m": margin_m,
            "collide_below_m": COLLIDE_BELOW_M,
            "relaxations": bool(relax),
            "bound": "taylor" if taylor else "lipschitz",
            "max_unresolved": int(max_unresolved),
        },
    )


def candidate_actions(
    candidate: dict[str, Any],
) -> list[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]]:
    """A candidate as planner actions (unlock, lock, commanded angle per group in rad)."""
    out = []
    for u, ang in zip(candidate["unlock"], candidate["angles_deg"], strict=True):
        s = tuple(j - 1 for j in u)
        out.append((s, s, {"xy".index(g): math.radians(a) for g, a in ang.items()}))
    return out
