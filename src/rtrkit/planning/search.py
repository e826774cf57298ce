"""The search: weighted A* over the states reached by ideal time-phased steps.

A node is a posture reached by a sequence of steps (its held tensions are computed when the
node is taken from the queue). Its successors are the actions of
:class:`~rtrkit.planning.moves.MoveGenerator`, all computed at once (vectorised) and queued
in slices of ``f = g + w·h`` (partial expansion: the node re-enters the queue with the f of
its next slice). Cost ``g``: execution time on the actuation pack model; ties broken by step
count. Heuristic ``h`` (:meth:`_Search.heuristic`, admissible): every joint not at a goal
angle needs one unlock and one lock operation, and the carriage must sweep over the span of
those joints' pulleys. It depends only on which joints mismatch and where the carriage is,
so for robots of up to ``TABLE_JOINTS`` joints it is a look-up in a table of every mask
from every pulley, built once (the n-wide reductions over ~10,000 actions x 8 goals were
half of an expansion on spatial-7); it is taken after duplicate and snap-colliding
successors are dropped. Postures are merged by a 64-bit hash on a 1e-7 rad grid (states that
differ only in held tensions: the cheaper arrival wins; up to three alternates are kept in
case the cheapest edge fails its check). Edges are checked lazily, when their end state is
popped (:meth:`_Search._validate`: holding tensions, then
:func:`~rtrkit.planning.certify.certify_step`). The planner
(:func:`rtrkit.planning.planner.plan`) runs it with weight ``PlannerSpec.weight`` and then
in refinement passes of lower weight, pruned by the incumbent's cost (``upper_bound``).
``forbidden`` (:mod:`rtrkit.planning.forbidden`): edges the search never takes (dropped when
a node's successors are generated; the MuJoCo replay in the loop forbids the steps it rejects).
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import RtrError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.pack.program import home_position, pulley_index, rail_time
from rtrkit.planning import _collision_kernel as _ck
from rtrkit.planning import progress
from rtrkit.planning.certify import certify_step
from rtrkit.planning.collision import compiled
from rtrkit.planning.failure import FailureTracker
from rtrkit.planning.forbidden import ForbiddenEdge, forbidden_actions
from rtrkit.planning.moves import MoveGenerator
from rtrkit.planning.scenario import ConfigGoal, Scenario, TipGoal

FloatArray = NDArray[np.float64]
KEY_RESOLUTION_RAD = 1e-7
PAIR_NODES = 12
"""two-step shots are taken from the first this many nodes expanded (each costs a batched
solve of every pair of unlock sets: about 20 ms on planar-7, 100 ms on spatial-7)."""
TABLE_JOINTS = 12
"""robots of at most this many joints get the heuristic as a look-up table (2**n masks)."""
__all__ = ["KEY_RESOLUTION_RAD", "PAIR_NODES", "TABLE_JOINTS"]


@dataclass
class _Node:
    theta: FloatArray
    tension: FloatArray | None  # known once the node is popped
    carriage: int
    g: float
    steps: int
    parent: int
    moving: tuple[int, ...]  # joints unlocked-or-free and locked in the step reaching it
    unlock: tuple[int, ...]
    angles: dict[int, float]
    snapped: FloatArray | None  # posture after the snap of the step reaching it
    upto: float = -math.inf  # successors with f <= upto are queued
    relax: tuple[int, ...] = ()  # groups relaxed before the step's unlocks (planning.relax)
    validated: bool = False  # its edge was certified (a relaxed one re-queued at its new g)


class _Search:
    """Weighted A* over the states reached by ideal steps (see the module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        goals: list[FloatArray],
        *,
        shots: bool = False,
        forbidden: tuple[ForbiddenEdge, ...] = (),
    ):
        self.sc = scenario
        # edges the search must not take (rtrkit.planning.forbidden: the replay rejected them)
        self.forbidden = tuple(forbidden)
        self.robot = rb = scenario.robot
        self.model = scenario.model
        self.spec = scenario.planner
        self.goals = goals
        self.moves = MoveGenerator(scenario, goals, shots=shots)
        self.pairs = shots and isinstance(scenario.goal, TipGoal)  # two-step shots
        self.op_t = self.moves.op_t
        self.goal_arr = np.stack(goals) if goals else np.zeros((0, rb.n_joints))
        # The heuristic is taken over the first goal_candidates goals (the ranked ones; a
        # sampled goal set of hundreds would make it cost C x G x n per expansion);
        # is_goal accepts every goal and, for tip goals, any posture meeting the goal.
        self.h_goals = self.goal_arr[: self.spec.goal_candidates]
        self.tol = (
            scenario.goal.tolerance_rad
            if isinstance(scenario.goal, ConfigGoal)
            else math.radians(0.01)
        )
        self.home = home_position(rb)
        lp = np.array([pulley_index(rb, j, "lock") for j in range(rb.n_joints)])
        up = np.array([pulley_index(rb, j, "unlock") for j in range(rb.n_joints)])
        self.pulley_lo = np.minimum(lp, up).astype(float)
        self.pulley_hi = np.maximum(lp, up).astype(float)
        self.weight = float(self.spec.weight)
        self.upper_bound = math.inf  # prune successors with g + h >= this (refinement passes)
        # the wall-clock safety net: an absolute time.perf_counter() value (the planner sets
        # it to its start + planner.time_limit_s); the work itself is bounded by the count
        self.deadline = time.perf_counter() + float(self.spec.time_limit_s)
        self.max_expansions = int(self.spec.max_expansions)
        self.stopped_by: str | None = None  # the last run's limit: max_expansions, time_limit
        self._open: tuple[list[_Node], list[tuple[float, int, int, int, int]]] | None = None
        self.best_g: dict[int, float] = {}
        self.alternates: dict[int, list[int]] = {}
        self.closed: set[int] = set()
        self.tie = itertools.count()
        self.cache: dict[int, tuple[Any, ...]] = {}
        rng = np.random.default_rng(12345)
        self._hash = rng.integers(1, 2**62, size=rb.n_joints, dtype=np.int64) | 1
        self._h_table = self._heuristic_table()
        # why it fails (rtrkit.planning.failure): the closest accepted posture, the obstacle
        # most often in the way of the dropped moves
        self.failure = FailureTracker(scenario)
        # a relaxation pays tendons out with every joint locked: not from a start with free joints
        self._start_locked = bool(np.all(scenario.start.locked))

    @property
    def time_limit_s(self) -> float:
        """Seconds left until :attr:`deadline` (setting it moves the deadline to now + it)."""
        return self.deadline - time.perf_counter()

    @time_limit_s.setter
    def time_limit_s(self, value: float) -> None:
        self.deadline = time.perf_counter() + float(value)

    def hash_keys(self, theta: FloatArray) -> NDArray[np.int64]:
        """64-bit keys of postures (..., n) on a 1e-7 rad grid (a random linear hash; a
        collision between distinct postures has probability ~ states² / 2^64)."""
        ints = np.round(np.asarray(theta) / KEY_RESOLUTION_RAD).astype(np.int64)
        with np.errstate(over="ignore"):
            return np.asarray((ints * self._hash).sum(axis=-1))

    def _bound(self, mism: NDArray[np.bool_], carriage: FloatArray) -> FloatArray:
        """The bound of :meth:`heuristic` for mismatch masks ``mism`` (..., n) with the
        carriage at ``carriage`` (broadcast against ``mism[..., 0]``): two operations per
        mismatched joint plus the rail time to sweep over their pulleys."""
        ops = 2.0 * self.op_t * mism.sum(axis=-1)
        lo = np.where(mism, self.pulley_lo, np.inf).min(axis=-1)
        hi = np.where(mism, self.pulley_hi, -np.inf).max(axis=-1)
        any_m = mism.any(axis=-1)
        lo = np.where(any_m, lo, 0.0)
        hi = np.where(any_m, hi, 0.0)
        travel = np.where(
            any_m, (hi - lo) + np.minimum(np.abs(carriage - lo), np.abs(carriage - hi)), 0.0
        )
        return np.asarray(ops + rail_time(self.robot, 0.0, travel))

    def _heuristic_table(self) -> FloatArray | None:
        """(pulleys, 2**n) the bound of every mismatch mask (bit j: joint j) from every
        carriage position, for robots of at most ``TABLE_JOINTS`` joints (None beyond): the
        heuristic then costs a table look-up per (action, goal) instead of n-wide
        reductions (it was half of an expansion on spatial-7: ~10,000 actions x 8 goals)."""
        n = self.robot.n_joints
        if n > TABLE_JOINTS:
            return None
        masks = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1 > 0  # (2**n, n)
        cpos = np.arange(2 * n, dtype=float)[:, None]  # (pulleys, 1)
        return self._bound(masks[None, :, :], cpos)

    def heuristic(
        self,
        theta: FloatArray,
        carriage: NDArray[np.int64] | None = None,
        goals: FloatArray | None = None,
    ) -> FloatArray:
        """(C,) admissible lower bound on the remaining time: every joint not yet at a goal
        angle needs one unlock and one lock operation, and the carriage must at least sweep
        from its position over the span of those joints' pulleys (a move of the summed
        distance is never slower than the pieces: the trapezoid time is subadditive).
        ``goals``: (G, n) shared or (C, G, n) per row; default the ranked goals."""
        c_n = theta.shape[0]
        h_goals = self.h_goals[None, :, :] if goals is None else goals
        if h_goals.ndim == 2:
            h_goals = h_goals[None, :, :]
        if c_n and h_goals.shape[1] == 0 and isinstance(self.sc.goal, TipGoal):
            # no goal configuration (an empty goal set): a posture whose tip misses the goal
            # needs at least one more step, one unlock and one lock operation
            pos, rot = tip_pose_batch(self.robot, theta)
            met = np.asarray(self.sc.goal.satisfied(pos, rot[..., :, 2]), dtype=bool)
            return np.where(met, 0.0, 2.0 * self.op_t)
        if h_goals.shape[1] == 0 or c_n == 0:
            return np.zeros(c_n)
        if carriage is None:
            carriage = np.full(c_n, self.home)
        if self._h_table is None:
            mism = np.abs(theta[:, None, :] - h_goals) > self.tol  # (C, G, n)
            cpos = np.asarray(carriage, dtype=float)[:, None]
            return np.asarray(self._bound(mism, cpos).min(axis=1))
        rows = np.asarray(carriage, dtype=np.int64)
        if compiled():  # the same masks and look-ups, one loop (rtrkit.planning._collision_kernel)
            out = np.empty(c_n)
            g3 = h_goals if h_goals.shape[0] == c_n else h_goals[:1]  # (C or 1, G, n)
            _ck.heuristic_lookup(
                np.ascontiguousarray(theta, dtype=float),
                np.ascontiguousarray(g3, dtype=float),
                float(self.tol),
                np.ascontiguousarray(np.broadcast_to(rows, (c_n,))),
                self._h_table,
                out,
            )
            return out
        # the mismatch mask of every (action, goal) as an integer, one joint at a time
        # (no (C, G, n) temporaries), then one look-up per (action, goal)
        code = np.zeros((c_n, h_goals.shape[1]), dtype=np.uint16)
        for j in range(theta.shape[1]):
            off = np.abs(theta[:, j, None] - h_goals[:, :, j]) > self.tol
            code |= off.view(np.uint8).astype(np.uint16) << j
        return np.asarray(self._h_table[rows[:, None], code].min(axis=1))

    def is_goal(self, theta: FloatArray) -> bool:
        if self.goal_arr.shape[0] and np.any(
            np.all(np.abs(self.goal_arr - theta) <= self.tol + 1e-12, axis=1)
        ):
            return True
        goal = self.sc.goal
        if isinstance(goal, TipGoal):
            pos, rot = tip_pose_batch(self.robot, theta)
            return bool(goal.satisfied(pos, rot[:, 2]))
        return False

    def enable_shots(self, goals: list[FloatArray]) -> None:
        """Stage 2 of ``method: refine``: accept the (larger) goal set ``goals`` (its first
        ``goal_candidates`` must be this search's) and add goal shots and two-step shots to
        every node expanded from now on; :meth:`run` with ``resume`` then goes on."""
        self.goals = goals
        self.goal_arr = np.stack(goals) if goals else np.zeros((0, self.robot.n_joints))
        self.moves.shots = self.pairs = isinstance(self.sc.goal, TipGoal)
        self.cache.clear()  # successors computed before lacked the shots

    def _start(self) -> tuple[list[_Node], list[tuple[float, int, int, int, int]]]:
        """A fresh search: the start node alone in the queue; empty closed set."""
        sc = self.sc
        start = _Node(
            sc.start.theta_rad.copy(),
            sc.start.tension_n.copy(),
            home_position(self.robot),
            0.0,
            0,
            -1,
            (),
            (),
            {},
            None,
        )
        nodes = [start]
        heap: list[tuple[float, int, int, int, int]] = []  # (f, steps, tie, node, kind)
        self.best_g = {int(self.hash_keys(start.theta)): 0.0}
        self.alternates = {}
        self.closed = set()
        self.tie = itertools.count()
        self.cache = {}
        heapq.heappush(heap, (0.0, 0, next(self.tie), 0, 0))
        self._open = (nodes, heap)
        return nodes, heap

    def run(self, *, resume: bool = False) -> tuple[list[_Node] | None, int, str]:
        """Weighted A* with partial expansion: a node's successors are computed at once
        (vectorised) but queued in slices of f (``delta``); the node re-enters the queue
        with the f of its next slice. ``resume``: go on from where the last run stopped at
        a limit (its queue and closed set), with this run's limits. Returns (path of nodes
        or None, expansions in this run, reason). The run stops after ``max_expansions``
        expansions (a count: the same result on any machine) or, as a safety net, at
        ``deadline`` (wall clock); ``stopped_by`` then says which (None otherwise)."""
        self.stopped_by = None
        if resume and self._open is not None:
            nodes, heap = self._open
        else:
            nodes, heap = self._start()
        expansions = 0
        rejected_motion = 0
        delta = self.op_t
        while heap:
            if expansions >= self.max_expansions:
                self.stopped_by = "max_expansions"
                return (
                    None,
                    expansions,
                    (
                        f"search limit reached: {expansions} states expanded (planner.max_expansions = "
                        f"{self.spec.max_expansions}) without reaching the goal"
                    ),
                )
            if time.perf_counter() > self.deadline:
                self.stopped_by = "time_limit"
                return (
                    None,
                    expansions,
                    (
                        f"search limit reached: planner.time_limit_s = {self.spec.time_limit_s:g} s "
                        f"(wall clock) after {expansions} states without reaching the goal"
                    ),
                )
            fval, _, _, ni, kind = heapq.heappop(heap)
            node = nodes[ni]
            if kind == 1:
                self._push_slice(ni, nodes, heap, node.upto, fval + delta)
                continue
            key = int(self.hash_keys(node.theta))
            if key in self.closed:
                continue
            if ni != 0 and not node.validated:
                parent = nodes[node.parent]
                g_plain = node.g
                ok = self._validate(parent, node)
                if ok and node.g > g_plain:
                    # the edge is certified relaxed only, at more pack time: queue it again at
                    # its new f (and the best alternative edge to the same posture beside it)
                    self.best_g[key] = node.g
                    self._queue(nodes, heap, ni)
                    nxt = self._next_alternate(key, nodes)
                    if nxt is not None:
                        self._queue(nodes, heap, nxt)
                    continue
                if not ok:
                    rejected_motion += 1
                    self.best_g[key] = math.inf
                    nxt = self._next_alternate(key, nodes)
                    if nxt is not None:
                        self.best_g[key] = nodes[nxt].g
                        self._queue(nodes, heap, nxt)
                    continue
            self.closed.add(key)
            self.failure.note_postures(node.theta[None, :], lambda _i, n=ni: self.actions(n))
            if self.is_goal(node.theta):
                path = [node]
                while path[-1].parent >= 0:
                    path.append(nodes[path[-1].parent])
                return path[::-1], expansions, ""
            expansions += 1
            progress.tick()
            if node.steps >= self.spec.max_steps:
                continue
            self._push_slice(ni, nodes, heap, -math.inf, fval + delta)
        return (
            None,
            expansions,
            (
                "no collision-free plan exists on the planner's lattice "
                f"(angle step {self.spec.angle_step_deg:g}°, unlock sets '{self.spec.unlock_sets}', "
                f"groups {','.join(self.spec.groups)}, at most {self.spec.max_steps} steps): all "
                f"{expansions} reachable states searched"
                + (
                    f"; {rejected_motion} moves rejected for collisions during the motion"
                    if rejected_motion
                    else ""
                )
            ),
        )

    def _queue(
        self, nodes: list[_Node], heap: list[tuple[float, int, int, int, int]], i: int
    ) -> None:
        """Push node ``i`` at its f = g + weight · h."""
        nd = nodes[i]
        h = float(self.heuristic(nd.theta[None, :], np.array([nd.carriage]))[0])
        heapq.heappush(heap, (nd.g + self.weight * h, nd.steps, next(self.tie), i, 0))

    def _next_alternate(self, key: int, nodes: list[_Node]) -> int | None:
        """The cheapest alternative edge kept for posture ``key`` (taken off its list)."""
        alts = self.alternates.get(key, [])
        if not alts:
            return None
        alts.sort(key=lambda i: nodes[i].g)
        return alts.pop(0)

    def actions(self, ni: int) -> list[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]]:
        """The steps (unlock, lock, commanded angles) from the start to node ``ni``."""
        assert self._open is not None
        nodes = self._open[0]
        out = []
        while ni > 0:
            nd = nodes[ni]
            out.append((nd.unlock, nd.moving, dict(nd.angles)))
            ni = nd.parent
        return out[::-1]

    def _validate(self, parent: _Node, node: _Node) -> bool:
        """Lazy edge check: tensions after the step, then the certified motion."""
        rb = self.robot
        free = np.zeros(rb.n_joints, dtype=bool)
        free[list(node.moving)] = True
        assert parent.tension is not None and node.snapped is not None
        try:
            node.tension = ideal.holding_tensions(rb, node.theta, free, parent.tension)
        except RtrError:
            return False
        chk = certify_step(
            self.model,
            parent.theta,
            node.snapped,
            node.theta,
            self.spec.sample_spacing,
            want_contact=True,
            tension_n=parent.tension,  # the energy envelope of the unlock (issue 22)
            unlock=node.unlock,
        )
        if not chk.clear and chk.contact is not None:
            self.failure.note_obstacle(chk.contact.obstacle)
        if not chk.clear and self.spec.relax and (node.parent != 0 or self._start_locked):
            from rtrkit.planning.relax import relaxed_variant

            var = relaxed_variant(
                self.model,
                parent.theta,
                parent.tension,
                node.unlock,
                node.angles,
                node.theta,
                node.snapped,
                self.spec.sample_spacing,
            )
            if var is not None:
                node.relax = var.groups
                node.snapped = var.snapped_rad
                node.g += var.extra_time_s
                chk = var.check
        node.validated = chk.clear
        if chk.clear and self.spec.lock_failure == "avoid":
            from rtrkit.planning.safety import edge_failsafe

            return edge_failsafe(self.model, parent, node, self.spec.sample_spacing)
        return chk.clear

    def _successors(self, ni: int, nodes: list[_Node]) -> tuple[Any, ...] | None:
        """All successors of a node, vectorised, sorted by f (cached for recent nodes):
        (indices of the kept actions in f order, their f, every action's hash key, the
        :class:`~rtrkit.planning.moves.Actions`)."""
        if ni in self.cache:
            return self.cache[ni]
        node = nodes[ni]
        assert node.tension is not None
        acts = self.moves.expand(
            node.theta,
            node.tension,
            node.g,
            node.carriage,
            root=ni == 0,
            pairs=self.pairs
            and node.steps + 2 <= self.spec.max_steps
            and self.moves.pair_calls < PAIR_NODES,
        )
        if acts is None:
            return None
        g_new, set_idx = acts.g_s, acts.set_idx
        hashes = self.hash_keys(acts.theta_after)
        allowed = ~forbidden_actions(self.forbidden, node.theta, acts.sets, set_idx, acts.angles)
        # Several (set, angle) actions can reach the same posture: keep the cheapest allowed
        # one; drop those that change nothing, whose snap collides or that are forbidden
        # (before the heuristic, which is then taken on the kept ones only).
        key = np.where(allowed, g_new, np.inf)
        if compiled():  # one sort by hash, then a pass: the same pick as the lexsort below
            picked = np.empty(hashes.size, dtype=np.int64)
            kept = _ck.first_of_each_key(hashes, key, np.argsort(hashes), picked)
            idx = picked[:kept]
        else:
            order = np.lexsort((key, hashes))
            first = np.ones(order.size, dtype=bool)
            first[1:] = hashes[order[1:]] != hashes[order[:-1]]
            idx = order[first]
        snap_hit = idx[acts.changed[idx] & ~acts.snap_clear[set_idx[idx]]]
        if snap_hit.size and acts.snap_clearances is not None:
            self.failure.note_colliding(acts.snap_clearances[set_idx[snap_hit]])
        snap_ok = acts.snap_clear
        if self.spec.relax and not bool(snap_ok.all()):
            # a set whose snap collides may still be taken relaxed (rtrkit.planning.relax): its
            # unlocks in a group that holds tension snap under the spring alone instead; the
            # lazy check tries that, at the relaxation's extra pack time
            held = [g for g in (0, 1) if node.tension[2 * g : 2 * g + 2].max() > 0]
            if held:
                ax = self.robot.axis_index
                snap_ok = snap_ok | np.array(
                    [any(int(ax[j]) in held for j in u) for u in acts.new_unlock], dtype=bool
                )
        idx = idx[acts.changed[idx] & snap_ok[set_idx[idx]] & allowed[idx]]
        h = self.heuristic(acts.theta_after[idx], acts.rail_end[set_idx[idx]])
        if acts.via_goal is not None:
            # first steps of two-step shots: their own goal posture is a goal too (the
            # bound stays admissible: a minimum over goals, one more goal)
            rows = np.flatnonzero(np.isfinite(acts.via_goal[idx, 0]))
            r_idx = idx[rows]
            h_via = self.heuristic(
                acts.theta_after[r_idx],
                acts.rail_end[set_idx[r_idx]],
                acts.via_goal[r_idx, None, :],
            )
            h[rows] = np.minimum(h[rows], h_via)
        within = g_new[idx] + h < self.upper_bound - 1e-9
        idx, h = idx[within], h[within]
        f = np.full(g_new.shape, np.nan)
        f[idx] = g_new[idx] + self.weight * h
        idx = idx[np.argsort(f[idx], kind="stable")]
        out = (idx, f[idx], hashes, acts)
        if len(self.cache) > 64:
            self.cache.pop(next(iter(self.cache)))
        self.cache[ni] = out
        return out

    def _push_slice(
        self,
        ni: int,
        nodes: list[_Node],
        heap: list[tuple[float, int, int, int, int]],
        lo: float,
        hi: float,
    ) -> None:
        succ = self._successors(ni, nodes)
        if succ is None:
            return
        idx, f_sorted, hashes, acts = succ
        g_new, set_idx, masks, assigns = acts.g_s, acts.set_idx, acts.masks, acts.assigns
        angs, sets, new_unlock = acts.angles, acts.sets, acts.new_unlock
        snapped_sets, rail_end = acts.snapped, acts.rail_end
        node = nodes[ni]
        a = int(np.searchsorted(f_sorted, lo, side="right"))
        b = int(np.searchsorted(f_sorted, hi, side="right"))
        closed, best_g, alternates = self.closed, self.best_g, self.alternates
        sl = idx[a:b]
        if sl.size:
            # Eager end-posture check for this slice (one batch); the motion is checked lazily.
            q_sl = np.where(masks[sl], assigns[sl], node.theta[None, :])
            clr = self.model.clearances(q_sl).min(axis=-2)  # (C, obstacles)
            end_ok = clr.min(axis=-1, initial=np.inf) > 0.0
            self.failure.note_colliding(clr[~end_ok])
        else:
            end_ok = np.zeros(0, dtype=bool)
        for c, k, fc, ok in zip(
            sl.tolist(), hashes[sl].tolist(), f_sorted[a:b].tolist(), end_ok.tolist(), strict=True
        ):
            if not ok:
                continue
            if k in closed:
                continue
            gc = float(g_new[c])
            known = best_g.get(k, math.inf)
            if gc >= known:
                alts = alternates.setdefault(k, [])
                if len(alts) >= 3:
                    continue
            si = int(set_idx[c])
            qc = np.where(masks[c], assigns[c], node.theta)
            child = _Node(
                qc,
                None,
                int(rail_end[si]),
                gc,
                node.steps + 1,
                ni,
                sets[si],
                new_unlock[si],
                angs[c],
                snapped_sets[si],
            )
            nodes.append(child)
            if gc >= known:
                alternates[k].append(len(nodes) - 1)
                continue
            best_g[k] = gc
            heapq.heappush(heap, (fc, child.steps, next(self.tie), len(nodes) - 1, 0))
        node.upto = hi
        if b < f_sorted.size:
            heapq.heappush(heap, (float(f_sorted[b]), node.steps, next(self.tie), ni, 1))
        else:
            self.cache.pop(ni, None)


# ---- the planner ----------------------------------------------------------------------------
