"""``method: continuous``: a seeded tree of time-phased steps whose commanded angles are not
tied to the lattice (issue 23).

The lattice search (:mod:`rtrkit.planning.search`) can only command the angles ``k ·
angle_step_deg`` (plus the start's and the ranked goals' angles); a scene whose only plans
pass through off-lattice intermediate postures, or need a step whose unlocked joints *snap*
under the tensions the previous step left, is out of its reach however long it searches.
This module grows a tree over the postures reachable by unlock–bend–lock steps instead
(RRT-like, steering by steps):

1. **Sample** a target posture: with probability ``GOAL_BIAS`` one of the sampled goal
   configurations, else uniform inside the joint limits (``planner.seed``: the same
   samples on any machine).
2. **Nearest** tree node, by the motion bound ``Σ_j R_j |Δθ_j|`` (``R_j`` the chain length
   beyond joint ``j``: how far the robot's points move), among nodes with steps left and,
   once a plan is known, whose cost plus the admissible heuristic is below it.
3. **Steer**: for every unlock set, six commanded angles per group: the target's mean
   over the set's joints (the best common angle in the least-squares sense), the same
   limited to ``STEER_STEP_RAD`` and to ``FINE_STEP_RAD`` from the set's current mean, the
   target's angle at the set's first and at its last joint of the group (nested steps
   build a block-structured target block by block), and the *snap step* (the group's free
   equilibrium under the held tensions: the joints snap and are locked where they land).
   Snapping is part of every step (the certificate covers the snap in every unlocking
   order); the snap step makes it a move of its own, as available as any other. With
   probability ``RANDOM_STEP`` a random node takes a random step instead.
4. Of those whose snapped and end postures are clear, not forbidden and new to the tree,
   ranked by :func:`_ranked`, at most ``EXTEND_TRIES`` are **certified** (holding tensions,
   then :func:`rtrkit.planning.certify.certify_step` with the held tensions, as the lattice
   search checks its edges) until ``EXTEND_BEST`` pass; a step rejected once is never
   certified again.
5. **Nested steps** (``CHAIN`` of the goal-targeted samples, :meth:`_Tree._chain`): from
   the nearest node or the start, unlock joints ``k..n`` and command the goal
   configuration's angle at ``k``, for each ``k`` where its angles change, each step
   certified with the snaps the previous one's tensions cause (the witness structure of
   issue 14's shelf-and-post scene).
6. From every new node within ``SHOT_RADIUS`` of a tip goal, **goal shots**
   (:func:`rtrkit.planning.shots.goal_shots`: the last step's commanded angles solved
   continuously onto the tip window), cheapest first, until one certifies; a configuration
   goal is met by the steer toward it.

The tree keeps the lattice search's cost (pack execution time,
:meth:`rtrkit.planning.moves.MoveGenerator.actions`) and its forbidden edges. **Anytime**:
after the first plan the sampling goes on for up to ``tree_improve_samples`` more samples
(within ``tree_samples``: a hard scene gets the whole budget to find its first plan, an
easy one stops soon after it), pruning every
node whose cost plus heuristic cannot beat the incumbent; the planner then re-runs the
lattice search's improvement passes with the tree plan's postures added to the lattice
(their commanded angles become lattice values), bounded by the tree plan's cost, so a
cheaper combination of those angles wins. Every budget is a count; the deadline only
stops early (``stopped_by: "time_limit"``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.planning import progress
from rtrkit.planning.failure import goal_distance
from rtrkit.planning.forbidden import ForbiddenEdge, forbidden_actions
from rtrkit.planning.scenario import Scenario, TipGoal
from rtrkit.planning.search import _Node, _Search
from rtrkit.planning.shots import STOP_INSET_RAD, Shots, goal_shots

FloatArray = NDArray[np.float64]
__all__ = ["EXTEND_BEST", "GOAL_BIAS", "SHOT_NODES", "STEER_STEP_RAD", "TreeResult", "grow_tree"]

GOAL_BIAS = 0.3
"""share of the samples that target a goal configuration (the rest: uniform in the limits)."""
STEER_STEP_RAD = math.radians(20.0)
"""the limited steer: at most this far from the set's current mean angle per step."""
FINE_STEP_RAD = math.radians(5.0)
"""the fine steer: at most this far (for narrow passages)."""
MATCH_RAD = 1e-6
"""a joint within this of the target's angle counts as matched (ranks the steered steps)."""
EXTEND_BEST = 2
"""per sample, this many of the steered steps (nearest the target) are certified and added."""
EXTEND_TRIES = 4
"""per sample, at most this many steered steps are certified (nearest the target first)."""
SHOT_NODES = 150
"""goal shots are tried from at most this many tree nodes (a count)."""
SHOT_RADIUS = 0.35
"""goal shots are tried only from nodes whose tip is within this share of the robot's
length of the goal (a shot is a batched solve, ~30 ms on planar-7: most nodes are too far
for one step to reach the window)."""
CHAIN = 0.5
"""share of the samples whose target is a goal configuration that extend the nearest
node (or, half the time, the start) by the nested steps toward it (:meth:`_Tree._chain`)."""
RANDOM_STEP = 0.25
"""share of the samples that extend a random node by a random step (a random unlock set
at uniform commanded angles) instead of steering toward a target posture."""


@dataclass
class TreeResult:
    """What :func:`grow_tree` found: the path of nodes (start first) or None, the samples
    drawn, the nodes in the tree, the reason (no path), the limit that stopped it, the
    record for ``planner.stages``."""

    path: list[_Node] | None
    samples: int
    nodes: int
    reason: str
    stopped_by: str | None
    search: _Search
    record: dict[str, Any] = field(default_factory=dict)


def _ranked(theta: FloatArray, target: FloatArray, reach: FloatArray) -> list[int]:
    """The steered steps' order of certification: three rankings interleaved (first of
    each, then second of each, ...; duplicates dropped): by the joints matching the target
    from the base on (nested steps from the base outward build a block-structured goal),
    by the joints matching it anywhere, by the motion bound to it; each ties broken by the
    next."""
    off = np.abs(theta - target)
    match = off < MATCH_RAD
    prefix = np.cumprod(match, axis=1).sum(axis=1)
    total = match.sum(axis=1)
    dist = off @ reach
    rankings = [
        np.lexsort((dist, -total, -prefix)),
        np.lexsort((dist, -total)),
        np.argsort(dist, kind="stable"),
    ]
    out: list[int] = []
    seen: set[int] = set()
    for row in zip(*rankings, strict=True):
        for c in row:
            if int(c) not in seen:
                seen.add(int(c))
                out.append(int(c))
    return out


class _Tree:
    def __init__(
        self,
        sc: Scenario,
        goals: list[FloatArray],
        forbidden: tuple[ForbiddenEdge, ...],
        deadline: float,
    ):
        self.sc = sc
        self.spec = sc.planner
        self.search = _Search(sc, goals, forbidden=forbidden)  # heuristic, goal test, edges
        self.search.deadline = deadline
        self.moves = self.search.moves
        self.forbidden = forbidden
        self.deadline = deadline
        rb = sc.robot
        self.n = rb.n_joints
        self.goals = np.stack(goals) if goals else np.zeros((0, self.n))
        self.reach = sc.model.reach_from_joint_m()
        self.lim = rb.limit_rad - STOP_INSET_RAD
        self.rng = np.random.default_rng(self.spec.seed)
        start = _Node(
            sc.start.theta_rad.copy(),
            sc.start.tension_n.copy(),
            self.search.home,
            0.0,
            0,
            -1,
            (),
            (),
            {},
            None,
        )
        self.nodes: list[_Node] = [start]
        self.theta = np.zeros((256, self.n))
        self.theta[0] = start.theta
        self.keys = {int(self.search.hash_keys(start.theta))}
        self.index = {next(iter(self.keys)): 0}  # posture key -> node
        self.best: int | None = None
        self.shot_nodes = 0
        self.shot_goals = 0
        self.certified = 0
        self.rejected = 0
        self.failed: set[tuple[int, int]] = set()  # (parent, child key) rejected steps
        self._is_goal_target = False
        self.search._open = (self.nodes, [])  # search.actions(i) walks these nodes

    # ---- the tree ------------------------------------------------------------------------
    def _add(self, node: _Node) -> int:
        i = len(self.nodes)
        self.nodes.append(node)
        if i >= self.theta.shape[0]:
            self.theta = np.concatenate([self.theta, np.zeros_like(self.theta)])
        self.theta[i] = node.theta
        key = int(self.search.hash_keys(node.theta))
        self.keys.add(key)
        self.index[key] = i
        self.search.failure.note_postures(node.theta[None, :], lambda _k: self.search.actions(i))
        return i

    def _bound_ok(self, g: FloatArray, theta: FloatArray, carriage: Any) -> NDArray[np.bool_]:
        """Which (cost, posture) can still beat the incumbent (all, without one)."""
        if self.best is None:
            return np.ones(len(g), dtype=bool)
        h = self.search.heuristic(np.atleast_2d(theta), np.asarray(carriage, dtype=np.int64))
        return np.asarray(g + h < self.nodes[self.best].g - 1e-9)

    def _target(self) -> FloatArray:
        self._is_goal_target = bool(self.goals.shape[0]) and self.rng.random() < GOAL_BIAS
        if self._is_goal_target:
            return np.asarray(self.goals[int(self.rng.integers(self.goals.shape[0]))])
        return np.asarray(self.rng.uniform(-self.lim, self.lim))

    def _chain(self, ni: int, target: FloatArray) -> None:
        """Nested steps from node ``ni`` toward a goal configuration, base outward: for each
        joint ``k`` where the target's angles change (its blocks), unlock joints ``k..n`` and
        command the target's angle at ``k`` per group; each step certified (its snap under
        the tensions the previous one left included), the chain stopped at the first that
        fails or is not an allowed unlock set. The nodes it adds stay in the tree."""
        rb = self.sc.robot
        starts = [0] + [k for k in range(1, self.n) if abs(target[k] - target[k - 1]) > 1e-12]
        for k in starts:
            node = self.nodes[ni]
            if node.steps >= self.spec.max_steps:
                return
            sets, _ = self.moves.node_sets(ni == 0)
            suffix = tuple(range(k, self.n))
            want = tuple(sorted(set(suffix) | (set(sets[0]) if ni == 0 and k == 0 else set())))
            if want not in sets:
                continue
            si = sets.index(want)
            js = np.array(want)
            mask = np.zeros(self.n, dtype=bool)
            mask[js] = True
            a = np.zeros(self.n)
            ad: dict[int, float] = {}
            lim = float(np.min(self.lim[js]))
            for g in sorted({int(rb.axis_index[j]) for j in js}):
                jg = js[rb.axis_index[js] == g]
                ad[g] = float(np.clip(target[jg[0]], -lim, lim))
                a[rb.axis_index == g] = ad[g]
            q = np.where(mask, a, node.theta)
            known = self.index.get(int(self.search.hash_keys(q)))
            if known is not None:  # the step's posture is in the tree already: go on from it
                ni = known
                continue
            kids = self._children(
                ni, Shots(mask[None], a[None], np.array([si], dtype=np.int64), [ad])
            )
            if not kids or not self._validate(kids[0]):
                return
            ni = self._add(kids[0])
            if self.search.is_goal(kids[0].theta):
                self._goal_reached(ni)
                return
        self._shots_from(ni)

    def _nearest(self, target: FloatArray) -> int | None:
        m = len(self.nodes)
        d = np.abs(self.theta[:m] - target) @ self.reach
        steps = np.array([nd.steps for nd in self.nodes])
        ok = steps < self.spec.max_steps
        if self.best is not None:
            g = np.array([nd.g for nd in self.nodes])
            carr = np.array([nd.carriage for nd in self.nodes])
            ok &= self._bound_ok(g, self.theta[:m], carr)
        if not ok.any():
            return None
        d[~ok] = np.inf
        return int(np.argmin(d))

    def _steers(self, node: _Node, target: FloatArray, root: bool) -> Shots:
        """Four steps per unlock set toward ``target`` (module docstring, 3)."""
        rb = self.sc.robot
        sets, _ = self.moves.node_sets(root)
        assert node.tension is not None
        snaps = self.moves.snaps(node.theta, node.tension) or {}
        masks, assigns, set_idx, angs = [], [], [], []
        for si, s in enumerate(sets):
            js = np.array(s)
            groups = sorted({int(rb.axis_index[j]) for j in s})
            lim = float(np.min(self.lim[js]))
            options: list[dict[int, float]] = [{}, {}, {}, {}, {}, {}]
            for g in groups:
                jg = js[rb.axis_index[js] == g]
                full = float(np.clip(np.mean(target[jg]), -lim, lim))
                cur = float(np.mean(node.theta[jg]))
                near = cur + float(np.clip(full - cur, -STEER_STEP_RAD, STEER_STEP_RAD))
                options[0][g] = full
                options[1][g] = float(np.clip(near, -lim, lim))
                options[2][g] = float(np.clip(snaps.get(g, cur), -lim, lim))
                fine = cur + float(np.clip(full - cur, -FINE_STEP_RAD, FINE_STEP_RAD))
                options[3][g] = float(np.clip(fine, -lim, lim))
                # the target's angle at the set's first / last joint of the group: nested
                # steps (suffixes, prefixes) build a block-structured target block by block
                options[4][g] = float(np.clip(target[jg[0]], -lim, lim))
                options[5][g] = float(np.clip(target[jg[-1]], -lim, lim))
            seen: set[tuple[float, ...]] = set()
            for ad in options:
                key = tuple(round(v, 9) for v in ad.values())
                if key in seen:
                    continue
                seen.add(key)
                m = np.zeros(self.n, dtype=bool)
                m[js] = True
                a = np.zeros(self.n)
                for g, v in ad.items():
                    a[rb.axis_index == g] = v
                masks.append(m)
                assigns.append(a)
                set_idx.append(si)
                angs.append(ad)
        return Shots(np.array(masks), np.array(assigns), np.array(set_idx, dtype=np.int64), angs)

    def _random_step(self, ni: int) -> tuple[int, Shots]:
        """A random step (a random unlock set, uniform commanded angles) from a random node
        that can still be extended (``ni`` when it is the only one known to be)."""
        m = len(self.nodes)
        pick = int(self.rng.integers(m))
        if self.nodes[pick].steps >= self.spec.max_steps:
            pick = ni
        rb = self.sc.robot
        sets, _ = self.moves.node_sets(pick == 0)
        si = int(self.rng.integers(len(sets)))
        js = np.array(sets[si])
        lim = float(np.min(self.lim[js]))
        mask = np.zeros(self.n, dtype=bool)
        mask[js] = True
        a = np.zeros(self.n)
        ad: dict[int, float] = {}
        for g in sorted({int(rb.axis_index[j]) for j in js}):
            ad[g] = float(self.rng.uniform(-lim, lim))
            a[rb.axis_index == g] = ad[g]
        return pick, Shots(mask[None], a[None], np.array([si], dtype=np.int64), [ad])

    def _children(self, ni: int, shots: Shots) -> list[_Node]:
        """The actions ``shots`` from node ``ni`` as unvalidated nodes, in the given order,
        dropping those that change nothing, whose snapped or end posture collides, that are
        forbidden, already in the tree or cannot beat the incumbent."""
        node = self.nodes[ni]
        assert node.tension is not None
        acts = self.moves.actions(
            node.theta, node.tension, node.g, node.carriage, shots, root=ni == 0
        )
        if acts is None:
            return []
        si = acts.set_idx
        ok = acts.changed & acts.snap_clear[si]
        hit = acts.changed & ~acts.snap_clear[si]
        if hit.any() and acts.snap_clearances is not None:
            self.search.failure.note_colliding(acts.snap_clearances[si[hit]])
        clr = self.sc.model.clearances(acts.theta_after).min(axis=-2)
        end_ok = clr.min(axis=-1, initial=np.inf) > 0.0
        self.search.failure.note_colliding(clr[ok & ~end_ok])
        ok &= end_ok
        ok &= ~forbidden_actions(self.forbidden, node.theta, acts.sets, si, acts.angles)
        ok &= self._bound_ok(acts.g_s, acts.theta_after, acts.rail_end[si])
        keys = self.search.hash_keys(acts.theta_after).tolist()
        out = []
        for c in np.flatnonzero(ok).tolist():
            if keys[c] in self.keys:
                continue
            s = int(si[c])
            out.append(
                _Node(
                    acts.theta_after[c].copy(),
                    None,
                    int(acts.rail_end[s]),
                    float(acts.g_s[c]),
                    node.steps + 1,
                    ni,
                    acts.sets[s],
                    acts.new_unlock[s],
                    dict(acts.angles[c]),
                    acts.snapped[s].copy(),
                )
            )
        return out

    def _validate(self, child: _Node) -> bool:
        """The step's certificate (a step rejected once is not certified again)."""
        edge = (child.parent, int(self.search.hash_keys(child.theta)))
        if edge in self.failed:
            return False
        ok = self.search._validate(self.nodes[child.parent], child)
        self.certified += 1
        if not ok:
            self.rejected += 1
            self.failed.add(edge)
        return ok

    def _goal_reached(self, i: int) -> None:
        if self.best is None or self.nodes[i].g < self.nodes[self.best].g - 1e-9:
            self.best = i

    def _shots_from(self, i: int) -> None:
        """Goal shots from the new node ``i`` (tip goals), cheapest first, until one
        certifies (module docstring, 5)."""
        goal = self.sc.goal
        node = self.nodes[i]
        if not isinstance(goal, TipGoal) or node.steps >= self.spec.max_steps:
            return
        if self.shot_nodes >= SHOT_NODES:
            return
        _, err, _ = goal_distance(self.sc, node.theta)
        if float(err[0]) > SHOT_RADIUS * self.sc.robot.total_length_m:
            return
        self.shot_nodes += 1
        sets, _ = self.moves.node_sets(i == 0)
        shot = goal_shots(self.sc.robot, goal, node.theta, sets)
        if shot is None:
            return
        kids = self._children(i, shot)
        for kid in sorted(kids, key=lambda k: k.g):
            if self.search.is_goal(kid.theta) and self._validate(kid):
                self.shot_goals += 1
                self._goal_reached(self._add(kid))
                return

    def grow(self) -> TreeResult:
        samples = 0
        stopped: str | None = None
        start = self.nodes[0]
        self._shots_from(0)
        budget = int(self.spec.tree_samples)
        found_at: int | None = None  # the sample count at the first plan
        while samples < budget:
            if time.perf_counter() > self.deadline:
                stopped = "time_limit"
                break
            if self.best is not None:
                found_at = samples if found_at is None else found_at
                if samples - found_at >= int(self.spec.tree_improve_samples):
                    break  # improved for tree_improve_samples after the first plan
            samples += 1
            progress.tick()
            target = self._target()
            ni = self._nearest(target)
            if ni is None:
                break  # every node is at max_steps or cannot beat the plan
            if self._is_goal_target and self.rng.random() < CHAIN:
                self._chain(0 if self.rng.random() < 0.5 else ni, target)
                continue
            if self.rng.random() < RANDOM_STEP:
                ni, shots = self._random_step(ni)
            else:
                shots = self._steers(self.nodes[ni], target, ni == 0)
            kids = self._children(ni, shots)
            if not kids:
                continue
            taken = tried = 0
            for c in _ranked(np.stack([k.theta for k in kids]), target, self.reach):
                if taken >= EXTEND_BEST or tried >= EXTEND_TRIES:
                    break
                kid = kids[c]
                key = int(self.search.hash_keys(kid.theta))
                if key in self.keys or (ni, key) in self.failed:
                    continue
                tried += 1
                if not self._validate(kid):
                    continue
                taken += 1
                i = self._add(kid)
                if self.search.is_goal(kid.theta):
                    self._goal_reached(i)
                else:
                    self._shots_from(i)
        path = None
        reason = ""
        if self.best is not None:
            path = [self.nodes[self.best]]
            while path[-1].parent >= 0:
                path.append(self.nodes[path[-1].parent])
            path = path[::-1]
        elif stopped == "time_limit":
            reason = (
                f"search limit reached: planner.time_limit_s = {self.spec.time_limit_s:g} s "
                f"(wall clock) after {samples} tree samples without reaching the goal"
            )
        else:
            reason = (
                f"the continuous tree did not reach the goal in {samples} samples "
                f"(planner.tree_samples = {budget}, seed {self.spec.seed}; {len(self.nodes)} "
                f"postures, {self.rejected} of {self.certified} steps rejected by their "
                "certificate)"
            )
        record = {
            "stage": "continuous tree",
            "found": path is not None,
            "samples": samples,
            "nodes": len(self.nodes),
            "steps_certified": self.certified,
            "steps_rejected": self.rejected,
            "goal_shot_nodes": self.shot_nodes,
            "seed": self.spec.seed,
            "cost_s": None if path is None else path[-1].g,
            "reason": reason,
        }
        del start
        return TreeResult(
            path,
            samples,
            len(self.nodes),
            reason,
            stopped if path is None else None,
            self.search,
            record,
        )


def grow_tree(
    scenario: Scenario,
    goals: list[FloatArray],
    deadline: float,
    forbidden: tuple[ForbiddenEdge, ...] = (),
) -> TreeResult:
    """Grow the continuous tree (module docstring) from the scenario's start toward its goal
    (``goals``: the sampled goal configurations) on ``planner.tree_samples`` samples;
    ``deadline`` (``time.perf_counter()``) only stops it early."""
    return _Tree(scenario, goals, tuple(forbidden), deadline).grow()
