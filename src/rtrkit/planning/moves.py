"""The move generator: which steps the planner may take from a posture, what they cost, and
which final configurations meet a tip goal.

**Actions** (:class:`MoveGenerator`): an unlock set (:func:`unlock_sets`: contiguous
ranges per group and their pairs, every contiguous range, or every subset; see
``PlannerSpec.unlock_sets``) and one commanded common angle per group it contains, taken
from the lattice ``k · angle_step_deg`` inside the joint limits (:func:`angle_values`) plus
the angles of the start and goal configurations where those are common on the set. Every
(set, angles) pair of a node is expanded at once, as arrays: the snapped posture of each
set (the free equilibrium under the node's held tensions, :func:`~rtrkit.planning.certify.snap_angles`),
the posture after the step, and its cost on the actuation pack model
(:mod:`rtrkit.pack.program`): one operation per unlock and lock, the carriage's rail
sweeps in the faster direction, and the synchronised bend from the snapped tendon
displacements to the commanded ones (exact per-joint length differences).

**Tip goals** (:func:`goal_configurations`): the start posture with one to three
contiguous blocks of joints set to common group angles, solved for the tip pose by
batched Levenberg–Marquardt, kept when inside the limits and clear of obstacles, ranked by
how few joints change.

**Goal shots** (:meth:`MoveGenerator.goal_shots`, ``method: refine``'s second stage): from a
posture, for every unlock set, the commanded group angles (continuous, not the lattice's)
that put the tip inside half the goal's tolerances, solved by batched Levenberg–Marquardt
(:func:`solve_tip_blocks`); one step commands one angle per group, so these exist where
the set's curve of reachable tips passes through the window.

The search that orders these moves is :mod:`rtrkit.planning.search`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError, JointLimitError, PlanningError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.model.tendons import displacements, joint_tendon_lengths
from rtrkit.pack.program import bend_time, operation_time, pulley_index, rail_time
from rtrkit.planning import _collision_kernel as _ck
from rtrkit.planning.certify import snap_angles
from rtrkit.planning.collision import compiled
from rtrkit.planning.results import GROUP_NAMES
from rtrkit.planning.scenario import Scenario, TipGoal
from rtrkit.planning.shots import (
    STOP_INSET_RAD,
    PairProblems,
    PairShots,
    Shots,
    goal_shots,
    pair_problems,
    pair_shots,
    solve_tip_blocks,
)

FloatArray = NDArray[np.float64]
__all__ = [
    "STOP_INSET_RAD",
    "Actions",
    "MoveGenerator",
    "angle_values",
    "goal_configurations",
    "solve_tip_blocks",
    "unlock_sets",
]


# ---- unlock sets and the angle lattice --------------------------------------------------


def _ranges(idx: Sequence[int]) -> list[tuple[int, ...]]:
    idx = list(idx)
    return [tuple(idx[i:j]) for i in range(len(idx)) for j in range(i + 1, len(idx) + 1)]


def unlock_sets(robot: Robot, mode: str) -> list[tuple[int, ...]]:
    """Candidate unlock sets (0-based joints)."""
    n = robot.n_joints
    if mode == "contiguous":
        return _ranges(range(n))
    if mode == "all":
        if n > 12:
            raise CommandError(
                f"unlock_sets 'all' on {n} joints is too many subsets; use group-ranges"
            )
        return [tuple(c) for k in range(1, n + 1) for c in itertools.combinations(range(n), k)]
    gx = _ranges([int(i) for i in robot.groups[0]])
    gy = _ranges([int(i) for i in robot.groups[1]])
    out = [*gx, *gy]
    out += [tuple(sorted(a + b)) for a in gx for b in gy]
    return out


def angle_values(
    robot: Robot, step_rad: float, extra: Sequence[FloatArray]
) -> dict[int, FloatArray]:
    """Commanded angle values per group: the lattice k·step within the limits, plus the
    angles of the given configurations (start, goals) for that group's joints."""
    out: dict[int, FloatArray] = {}
    for g in (0, 1):
        idx = robot.groups[g]
        if idx.size == 0:
            continue
        lim = float(np.min(robot.limit_rad[idx]))
        k = int(np.floor(lim / step_rad + 1e-9))
        vals = list(np.arange(-k, k + 1) * step_rad)
        # Values at a stop are moved STOP_INSET inside it: the ideal model's equilibrium
        # search (ideal.free_angle_under_tension) reports an equilibrium exactly at the stop
        # as beyond it, so a joint held there could not be unlocked again.
        vals = [float(np.sign(v) * min(abs(v), lim - STOP_INSET_RAD)) for v in vals]
        for conf in extra:
            vals += [float(v) for v in np.asarray(conf)[idx]]
        arr = np.unique(np.round(np.asarray(vals), 12))
        out[g] = arr[np.abs(arr) <= lim + 1e-12]
    return out


# ---- tip goals: choosing the final configuration ------------------------------------------


def goal_configurations(
    scenario: Scenario,
    *,
    max_blocks: int | None = None,
    iterations: int = 40,
    count: int | None = None,
    random_starts: int = 0,
    blocked: Any = None,
) -> list[FloatArray]:
    """Collision-free configurations meeting a tip goal, ranked by how few joints change.

    Candidates: the start posture with 1..3 contiguous joint blocks set to common angles per
    group (block unknowns: one angle per group present); all candidates are solved at once
    by damped Gauss–Newton (Levenberg–Marquardt) with numeric Jacobians, projected onto the
    joint limits. ``blocked`` (a :class:`~rtrkit.planning.failure.FailureTracker`, optional)
    is charged with the obstacle nearest to each candidate rejected for its clearance.
    """
    robot = scenario.robot
    goal = scenario.goal
    assert isinstance(goal, TipGoal)
    n = robot.n_joints
    base = scenario.start.theta_rad.copy()
    n_eq = (2 if robot.is_planar else 3) + (
        (1 if robot.is_planar else 2) if goal.direction is not None else 0
    )
    cols: list[FloatArray] = []  # per candidate: (n, m) selection matrices
    for nb in range(1, (max_blocks or 3) + 1):
        for cuts in itertools.combinations(range(n + 1), nb + 1):
            blocks = [list(range(cuts[i], cuts[i + 1])) for i in range(nb)]
            sel = []
            for blk in blocks:
                for g in (0, 1):
                    js = [j for j in blk if robot.axis_index[j] == g]
                    if js:
                        v = np.zeros(n)
                        v[js] = 1.0
                        sel.append(v)
            if len(sel) < n_eq and nb < (max_blocks or 3):
                continue
            cols.append(np.stack(sel, axis=1))
    if not cols:
        return []
    m_max = max(c.shape[1] for c in cols)
    starts = [0.0, math.radians(20.0), math.radians(-20.0)]
    rng = np.random.default_rng(scenario.planner.seed)
    lim_min = float(np.min(robot.limit_rad))
    sel_all = []
    p0 = []
    for c in cols:
        pad = np.zeros((n, m_max))
        pad[:, : c.shape[1]] = c
        used = np.arange(m_max) < c.shape[1]
        for s in starts:
            sel_all.append(pad)
            p0.append(np.full(m_max, s) * used)
        for _ in range(random_starts):  # goal-set sampling: random starts, other branches
            sel_all.append(pad)
            p0.append(rng.uniform(-0.8 * lim_min, 0.8 * lim_min, m_max) * used)
    sel_arr = np.stack(sel_all)  # (B, n, m)
    theta = solve_tip_blocks(robot, goal, base[None, :], sel_arr, np.stack(p0), iterations)
    lim = robot.limit_rad
    pos, rot = tip_pose_batch(robot, theta)
    pe, de = goal.errors(pos, rot[..., :, 2])
    ok = (pe <= 0.5 * goal.position_tolerance_m) & (de <= 0.5 * goal.heading_tolerance_rad)
    ok &= np.all(np.abs(theta) <= lim + 1e-12, axis=1)
    if not ok.any():
        return []
    cand = theta[ok]
    per_obstacle = scenario.model.clearances(cand).min(axis=-2)  # (C, obstacles)
    clear = per_obstacle.min(axis=-1, initial=np.inf) > 0.5 * scenario.planner.sample_spacing
    if blocked is not None:  # a FailureTracker: which obstacles the rejected goals meet
        blocked.note_colliding(per_obstacle[~clear])
    cand = cand[clear]
    if cand.shape[0] == 0:
        return []
    changed = np.abs(cand - base) > 1e-9
    score = changed.sum(axis=1) * 1000.0 + np.abs(cand - base).sum(axis=1)
    order = np.argsort(score)
    want = scenario.planner.goal_candidates if count is None else count
    n_ranked = min(want, scenario.planner.goal_candidates)
    out: list[FloatArray] = []
    for i in order:
        c = cand[i]
        if any(np.max(np.abs(c - o)) < math.radians(1.0) for o in out):
            continue
        out.append(c)
        if len(out) >= n_ranked:
            break
    if len(out) < want:
        # The rest by farthest-point sampling (max-norm in joint space): a diverse set.
        dist = np.min(np.stack([np.max(np.abs(cand - o), axis=1) for o in out]), axis=0)
        while len(out) < want:
            i = int(np.argmax(dist))
            if dist[i] < math.radians(1.0):
                break
            out.append(cand[i])
            dist = np.minimum(dist, np.max(np.abs(cand - cand[i]), axis=1))
    return out


# ---- the actions of one node ----------------------------------------------------------------


SHOT_NODES = 100
"""goal shots are solved from the first this many nodes expanded with shots on (a count:
deterministic); the search then goes on with the lattice's actions (and the two-step
shots' waiting second steps) at the lattice's speed."""


@dataclass(frozen=True)
class Actions:
    """Every action of one node as arrays: ``C`` actions (a set and its commanded angles)
    over ``S`` unlock sets, on a robot of ``n`` joints."""

    sets: list[tuple[int, ...]]
    """(S) joints free during each set's step (at the root: with the start's free joints)."""
    new_unlock: list[tuple[int, ...]]
    """(S) joints each set unlocks (the set less the joints already free)."""
    set_idx: NDArray[np.int64]
    """(C,) the set of each action."""
    masks: NDArray[np.bool_]
    """(C, n) joints each action moves."""
    assigns: FloatArray
    """(C, n) commanded angles, rad (on the action's joints)."""
    angles: list[dict[int, float]]
    """(C) commanded common angle per group, rad."""
    theta_after: FloatArray
    """(C, n) posture after each action, rad."""
    changed: NDArray[np.bool_]
    """(C,) whether the action changes the posture."""
    g_s: FloatArray
    """(C,) execution time from the start to the end of the action, s."""
    snapped: FloatArray
    """(S, n) posture after each set's snap, rad."""
    snap_clear: NDArray[np.bool_]
    """(S,) whether the snapped posture is clear of obstacles."""
    rail_end: NDArray[np.int64]
    """(S,) the carriage's pulley at the end of each set's step."""
    via_goal: FloatArray | None = None
    """(C, n) for the first step of a two-step shot, the goal posture after its second
    step (NaN on other actions; None: no such action). The search's heuristic may take it."""
    snap_clearances: FloatArray | None = None
    """(S, obstacles) each set's snapped posture's clearance to every obstacle, m."""


def _moved_lengths(robot: Robot, masks: NDArray[np.bool_], assigns: FloatArray) -> FloatArray:
    """(C, 4) the summed per-joint tendon lengths over each action's moved joints at their
    commanded angles (``masks``, ``assigns``: (C, n)); with the node's lengths of the other
    joints this gives the tendon displacements after the action."""
    lengths = joint_tendon_lengths(assigns, robot.axis_index, robot.d1, robot.d3, robot.r)
    return np.asarray(np.einsum("cn,cnk->ck", masks.astype(float), lengths))


def _pkey(theta: FloatArray) -> bytes:
    """Posture key of the two-step shots' waiting second steps (1e-7 rad grid)."""
    return bytes(np.round(np.asarray(theta) / 1e-7).astype(np.int64).tobytes())


class MoveGenerator:
    """The actions of the planner's nodes (``PlannerSpec``: unlock sets, groups, lattice),
    their postures and their execution time; caches per tension vector, per set list and
    per carriage position."""

    def __init__(self, scenario: Scenario, goals: list[FloatArray], *, shots: bool = False):
        self.robot = rb = scenario.robot
        self.model = scenario.model
        spec = scenario.planner
        self.op_t = operation_time(rb)
        allowed = {GROUP_NAMES.index(g) for g in spec.groups}
        self.sets = [
            u
            for u in unlock_sets(rb, spec.unlock_sets)
            if all(int(rb.axis_index[j]) in allowed for j in u)
        ]
        if not self.sets:
            raise PlanningError(
                f"planner.groups {spec.groups} leaves no joint of {rb.name} to unlock"
            )
        # The lattice carries the start's and the first goal_candidates goals' angles; with
        # ``shots`` and a tip goal, every node also gets goal shots (continuous commanded
        # angles solved onto the tip goal, :meth:`goal_shots`).
        self.extra_confs = [scenario.start.theta_rad, *goals[: spec.goal_candidates]]
        self.goal = scenario.goal
        self.shots = shots and isinstance(scenario.goal, TipGoal)
        self.values = angle_values(rb, math.radians(spec.angle_step_deg), [])
        self.start_free = tuple(int(j) for j in np.flatnonzero(scenario.start.free))
        # two-step shots: the second step waiting at each first step's end posture
        self.pending: dict[bytes, list[tuple[tuple[int, ...], dict[int, float]]]] = {}
        self.pair_calls = 0
        self.shot_calls = 0
        self._pair_problems: dict[tuple[tuple[int, ...], ...], PairProblems | None] = {}
        self._snap_cache: dict[bytes, dict[int, float] | None] = {}
        self._templates: dict[tuple[tuple[int, ...], ...], tuple[Any, ...]] = {}
        self._rail_cache: dict[
            tuple[int, tuple[tuple[int, ...], ...]], tuple[FloatArray, NDArray[np.int64]]
        ] = {}

    def snaps(self, theta: FloatArray, tension: FloatArray) -> dict[int, float] | None:
        """Snap angle per group under the held tensions (None: beyond a joint stop)."""
        rb = self.robot
        tkey = np.round(tension, 12).tobytes()
        if tkey not in self._snap_cache:
            try:
                st = RobotState(theta, np.ones(rb.n_joints, dtype=bool), tension)
                self._snap_cache[tkey] = snap_angles(rb, st)
            except JointLimitError:
                self._snap_cache[tkey] = None
        return self._snap_cache[tkey]

    def expand(
        self,
        theta: FloatArray,
        tension: FloatArray,
        g_s: float,
        carriage: int,
        *,
        root: bool,
        pairs: bool = False,
    ) -> Actions | None:
        """Every action from the posture ``theta`` (n,) holding ``tension`` (4,), reached
        at time ``g_s`` with the carriage at ``carriage``; None when a snap passes a stop.
        At the ``root`` the start's free joints are part of every set. With goal shots on,
        the actions include the goal shots, the second steps of two-step shots ending
        here and (``pairs``) the first steps of new two-step shots."""
        rb = self.robot
        snaps = self.snaps(theta, tension)
        if snaps is None:
            return None
        sets, new_unlock = self.node_sets(root)
        masks, assigns, set_idx, angs, moved_len, set_masks = self.template(sets)
        via = None
        extra: list[Shots] = []
        if self.shots:
            if self.shot_calls < SHOT_NODES:
                self.shot_calls += 1
                shot = goal_shots(rb, self.goal, theta, sets)  # type: ignore[arg-type]
                if shot is not None:
                    extra.append(shot)
            waiting = self.pending.get(_pkey(theta))
            if waiting and not root:
                extra.append(self._second_steps(waiting, sets))
            if pairs:
                self.pair_calls += 1
                two = self.pair_shots(theta, sets)
                if two is not None:
                    via = np.full(
                        (masks.shape[0] + sum(e.masks.shape[0] for e in extra), rb.n_joints), np.nan
                    )
                    via = np.concatenate([via, two.final])
                    extra.append(two.first)
                    for k, (s2, a2) in enumerate(two.second):
                        q1 = np.where(two.first.masks[k], two.first.assigns[k], theta)
                        self.pending.setdefault(_pkey(q1), []).append((s2, a2))
        for e in extra:
            masks = np.concatenate([masks, e.masks])
            assigns = np.concatenate([assigns, e.assigns])
            set_idx = np.concatenate([set_idx, e.set_idx])
            angs = [*angs, *e.angles]
            moved_len = np.concatenate([moved_len, _moved_lengths(rb, e.masks, e.assigns)])
        return self._actions(
            theta,
            snaps,
            sets,
            new_unlock,
            set_masks,
            (masks, assigns, set_idx, angs, moved_len),
            g_s,
            carriage,
            via,
        )

    def node_sets(self, root: bool) -> tuple[list[tuple[int, ...]], list[tuple[int, ...]]]:
        """(the joints free during each set's step, the joints each set unlocks) of a node;
        at the ``root`` the start's free joints are part of every set."""
        free0 = self.start_free if root else ()
        if free0:
            sets = [tuple(sorted(set(s) | set(free0))) for s in self.sets]
            sets = list(dict.fromkeys([tuple(free0), *sets]))
        else:
            sets = self.sets
        return sets, [tuple(j for j in s if j not in free0) for s in sets]

    def actions(
        self,
        theta: FloatArray,
        tension: FloatArray,
        g_s: float,
        carriage: int,
        shots: Shots,
        *,
        root: bool,
    ) -> Actions | None:
        """The given actions only (``shots``: continuous commanded angles, ``set_idx`` into
        :meth:`node_sets`) from the posture ``theta``, as :meth:`expand` computes them
        (postures, snaps, pack time); None when a snap passes a stop."""
        snaps = self.snaps(theta, tension)
        if snaps is None:
            return None
        sets, new_unlock = self.node_sets(root)
        set_masks = np.zeros((len(sets), self.robot.n_joints), dtype=bool)
        for i, st in enumerate(sets):
            set_masks[i, list(st)] = True
        moved = _moved_lengths(self.robot, shots.masks, shots.assigns)
        return self._actions(
            theta,
            snaps,
            sets,
            new_unlock,
            set_masks,
            (shots.masks, shots.assigns, shots.set_idx, list(shots.angles), moved),
            g_s,
            carriage,
            None,
        )

    def _actions(
        self,
        theta: FloatArray,
        snaps: dict[int, float],
        sets: list[tuple[int, ...]],
        new_unlock: list[tuple[int, ...]],
        set_masks: NDArray[np.bool_],
        acts: tuple[Any, ...],
        g_s: float,
        carriage: int,
        via: FloatArray | None,
    ) -> Actions:
        """Postures, snaps and pack time of the actions ``acts`` (masks, assigns, set index,
        angle dicts, moved tendon lengths) from ``theta`` (:meth:`expand`)."""
        rb = self.robot
        masks, assigns, set_idx, angs, moved_len = acts
        snap_vec = np.array([snaps.get(int(g), 0.0) for g in rb.axis_index])
        snapped_sets = np.where(set_masks, snap_vec[None, :], theta[None, :])
        # displacements by per-joint length differences (exact; lengths are per joint)
        lt = joint_tendon_lengths(theta, rb.axis_index, rb.d1, rb.d3, rb.r)  # (n, 4)
        d_theta = displacements(rb, theta)
        d_snap = displacements(rb, snapped_sets)
        rail_t, rail_end = self.rail(carriage, sets, new_unlock)
        ops = np.array(
            [self.op_t * (len(u) + len(s)) for u, s in zip(new_unlock, sets, strict=True)]
        )
        if compiled():  # the same arithmetic, one pass over the actions (no (C, n) temporaries)
            c_n = masks.shape[0]
            q = np.empty((c_n, rb.n_joints))
            changed = np.empty(c_n, dtype=bool)
            g_new = np.empty(c_n)
            b = rb.actuation.bending
            _ck.action_costs(
                np.ascontiguousarray(masks),
                np.ascontiguousarray(assigns, dtype=float),
                np.ascontiguousarray(theta, dtype=float),
                np.ascontiguousarray(moved_len, dtype=float),
                np.ascontiguousarray(lt),
                np.ascontiguousarray(d_theta),
                np.ascontiguousarray(d_snap),
                np.ascontiguousarray(set_idx, dtype=np.int64),
                g_s + ops + rail_t,
                float(b.drum_radius),
                float(b.max_speed_rad_s),
                float(b.accel_rad_s2),
                q,
                changed,
                g_new,
            )
        else:
            q = np.where(masks, assigns, theta[None, :])
            changed = np.any(np.abs(q - theta[None, :]) > 1e-12, axis=1)
            d_q = d_theta - moved_len + masks.astype(float) @ lt
            bend = bend_time(rb, d_q - d_snap[set_idx])
            g_new = g_s + ops[set_idx] + rail_t[set_idx] + bend
        # Actions whose snapped posture already collides are dropped (one batch per node).
        snap_clr = self.model.clearances(snapped_sets).min(axis=-2)  # (S, obstacles)
        snap_ok = snap_clr.min(axis=-1, initial=np.inf) > 0.0
        return Actions(
            sets,
            new_unlock,
            set_idx,
            masks,
            assigns,
            angs,
            q,
            changed,
            g_new,
            snapped_sets,
            snap_ok,
            rail_end,
            via,
            snap_clr,
        )

    def _second_steps(
        self,
        waiting: list[tuple[tuple[int, ...], dict[int, float]]],
        sets: list[tuple[int, ...]],
    ) -> Shots:
        """The second steps of two-step shots whose first step ends at this posture."""
        rb = self.robot
        masks, assigns, set_idx, angs = [], [], [], []
        for s2, a2 in waiting:
            m = np.zeros(rb.n_joints, dtype=bool)
            m[list(s2)] = True
            a = np.zeros(rb.n_joints)
            for g, v in a2.items():
                a[rb.axis_index == g] = v
            masks.append(m)
            assigns.append(a)
            set_idx.append(sets.index(s2))
            angs.append(dict(a2))
        return Shots(np.array(masks), np.array(assigns), np.array(set_idx, dtype=np.int64), angs)

    def goal_shots(
        self, theta: FloatArray, sets: list[tuple[int, ...]], iterations: int = 20
    ) -> tuple[NDArray[np.bool_], FloatArray, NDArray[np.int64], list[dict[int, float]]] | None:
        """Goal shots from ``theta`` (:func:`rtrkit.planning.shots.goal_shots`) as
        (masks (K, n), assigns (K, n), set index (K,), angle dicts), or None."""
        assert isinstance(self.goal, TipGoal)
        shot = goal_shots(self.robot, self.goal, theta, sets, iterations)
        if shot is None:
            return None
        return shot.masks, shot.assigns, shot.set_idx, shot.angles

    def pair_shots(self, theta: FloatArray, sets: list[tuple[int, ...]]) -> PairShots | None:
        """Two-step shots from ``theta`` (:func:`rtrkit.planning.shots.pair_shots`)."""
        assert isinstance(self.goal, TipGoal)
        key = tuple(sets)
        if key not in self._pair_problems:
            self._pair_problems[key] = pair_problems(self.robot, sets, self.sets)
        problems = self._pair_problems[key]
        if problems is None:
            return None
        return pair_shots(self.robot, self.goal, theta, problems, sets)

    def template(self, sets: list[tuple[int, ...]]) -> tuple[Any, ...]:
        """Every (set, commanded angles) action: the lattice values of each group present,
        plus, per reference configuration (start, goals), its angles when that
        configuration has one common angle on the set's joints of each group (so a step can
        return a block to its start angle or put it at its goal angle)."""
        key = tuple(sets)
        if key in self._templates:
            return self._templates[key]
        rb = self.robot
        n = rb.n_joints
        masks, assigns, set_idx, angs = [], [], [], []
        for si, s in enumerate(sets):
            groups = sorted({int(rb.axis_index[j]) for j in s})
            mask = np.zeros(n, dtype=bool)
            mask[list(s)] = True
            lim = float(np.min(rb.limit_rad[list(s)]))
            value_lists = [self.values[g][np.abs(self.values[g]) <= lim + 1e-12] for g in groups]
            combos = set(itertools.product(*[np.round(v, 12).tolist() for v in value_lists]))
            for conf in self.extra_confs:
                vals = []
                for g in groups:
                    js = [j for j in s if rb.axis_index[j] == g]
                    v = conf[js]
                    if np.ptp(v) > 1e-12 or abs(v[0]) > lim + 1e-12:
                        break
                    vals.append(round(float(v[0]), 12))
                else:
                    combos.add(tuple(vals))
            for combo in sorted(combos):
                a = np.zeros(n)
                ad = {}
                for g, v in zip(groups, combo, strict=True):
                    a[rb.axis_index == g] = v
                    ad[g] = float(v)
                masks.append(mask)
                assigns.append(a)
                set_idx.append(si)
                angs.append(ad)
        assigns_arr = np.array(assigns)
        masks_arr = np.array(masks)
        set_masks = np.zeros((len(sets), n), dtype=bool)
        for i, s in enumerate(sets):
            set_masks[i, list(s)] = True
        moved_len = _moved_lengths(rb, masks_arr, assigns_arr)
        t = (masks_arr, assigns_arr, np.array(set_idx), angs, moved_len, set_masks)
        self._templates[key] = t
        return t

    def rail(
        self, carriage: int, sets: list[tuple[int, ...]], new_unlock: list[tuple[int, ...]]
    ) -> tuple[FloatArray, NDArray[np.int64]]:
        key = (carriage, tuple(new_unlock))
        if key in self._rail_cache:
            return self._rail_cache[key]
        rb = self.robot
        times = np.zeros(len(sets))
        ends = np.zeros(len(sets), dtype=np.int64)
        for i, (s, u) in enumerate(zip(sets, new_unlock, strict=True)):
            pos = carriage
            t = 0.0
            for pts in (
                sorted(pulley_index(rb, j, "unlock") for j in u),
                sorted(pulley_index(rb, j, "lock") for j in s),
            ):
                if not pts:
                    continue
                best = None
                for seq in (pts, pts[::-1]):
                    path = [pos, *seq]
                    tt = float(rail_time(rb, path[:-1], path[1:]).sum())
                    if best is None or tt < best[0]:
                        best = (tt, seq[-1])
                assert best is not None
                t += best[0]
                pos = best[1]
            times[i] = t
            ends[i] = pos
        self._rail_cache[key] = (times, ends)
        return times, ends
