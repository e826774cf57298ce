"""Time-phased motion planning: unlock a set of joints, drive the tendons, lock them again.

**Motion model of one step** (the ideal model of :mod:`rtrkit.ideal`, MODEL.md):

1. *Unlock* the joints ``U`` one at a time. Each joint unlocked under tension snaps to
   the free equilibrium of its group under the tensions the tendons hold
   (:func:`rtrkit.ideal.snap`); the snap swings that one joint from its locked angle to
   the equilibrium. The pack may unlock in any order, so the planner checks the snap for
   *every* order: all edges of the joint-space box spanned by the snapping joints.
2. *Drive*: the free joints of each group move together from the snap angle to the
   commanded common angle; with both groups driven, the two common angles move linearly
   and synchronously (the bending motors are synchronised).
3. *Lock* the joints one at a time while the tendons stay tight: nothing moves (the
   paper: the locking force is small against the tendon tension); the final posture is
   part of the checked motion.

**Collision checking** (:mod:`rtrkit.collision`): every straight joint-space move is
sampled so that no point of the robot moves more than ``sample_spacing`` between
samples (bound ``Σ |Δθ_j| R_j``), and every sample must keep a clearance above half that
spacing; then every intermediate configuration is collision-free as well (clearance is
1-Lipschitz in point positions). The step is certified, not just sampled.

**Search**: A* over the states reached by ideal steps. Actions: an unlock set (see
``PlannerSpec.unlock_sets``) and one commanded common angle per group it contains, taken
from a lattice (``angle_step_deg``) plus the start and goal angles. Cost: execution time
on the actuation pack model (:func:`rtrkit.actuation.step_time_estimate`: operations,
rail sweeps, synchronised bend), ties broken by step count. Heuristic: each joint that
is not yet at its goal angle needs at least one unlock and one lock operation
(admissible). Edges are checked lazily when their end state is taken from the queue.
States that differ only in held tensions are merged (the cheaper arrival wins).

**Tip goals**: final configurations are chosen first (:func:`goal_configurations`): the
start configuration with one to three contiguous blocks of joints set to common group
angles, solved for the tip pose by batched Levenberg–Marquardt, kept when inside the
limits and collision-free; the search then plans to any of them (or to any lattice
state that meets the tip goal).

After the search the plan is replayed through :func:`rtrkit.ideal.step` (the official
states), compiled into a motor program with rail-optimal ordering
(:func:`rtrkit.actuation.compile_program`) and every step re-certified.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import CommandError, JointLimitError, PlanningError, RtrError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.model.tendons import displacements, joint_tendon_lengths
from rtrkit.pack.program import (
    MotorProgram,
    StepMotion,
    bend_time,
    compile_program,
    home_position,
    operation_time,
    pulley_index,
    rail_time,
)
from rtrkit.planning.collision import CollisionModel, MotionCheck, certify_boxes, certify_segment
from rtrkit.planning.plan import GROUP_NAMES, Plan, PlanStep
from rtrkit.planning.scenario import ConfigGoal, Scenario, TipGoal, load_scenario

FloatArray = NDArray[np.float64]
KEY_RESOLUTION_RAD = 1e-7
STOP_INSET_RAD = math.radians(0.1)
__all__ = ["GROUP_NAMES", "Plan", "PlanStep", "plan", "replay"]


# ---- motion of one step -------------------------------------------------------------------


def snap_angles(robot: Robot, state: RobotState) -> dict[int, float]:
    """Free equilibrium angle of each group under the state's held tensions."""
    out: dict[int, float] = {}
    for g in (0, 1):
        if robot.groups[g].size:
            out[g] = ideal.free_angle_under_tension(robot, g, state.tension_n)
    return out


def step_waypoints(
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
) -> tuple[list[tuple[FloatArray, FloatArray]], list[FloatArray]]:
    """The straight joint-space moves of one step.

    Returns (snap edges, drive waypoints): the snap edges are every edge of the box spanned
    by the joints whose angle changes at unlock (every unlocking order); the drive goes from
    the snapped posture to the final one.
    """
    snapping = np.flatnonzero(np.abs(theta_snapped - theta_before) > 1e-12)
    edges: list[tuple[FloatArray, FloatArray]] = []
    k = snapping.size
    for bits in itertools.product((0, 1), repeat=k):
        base = theta_before.copy()
        for b, j in zip(bits, snapping, strict=True):
            if b:
                base[j] = theta_snapped[j]
        for b, j in zip(bits, snapping, strict=True):
            if not b:
                end = base.copy()
                end[j] = theta_snapped[j]
                edges.append((base, end))
    return edges, [theta_snapped, theta_after]


def certify_step(
    model: CollisionModel,
    theta_before: FloatArray,
    theta_snapped: FloatArray,
    theta_after: FloatArray,
    resolution_m: float,
    *,
    want_contact: bool = True,
) -> MotionCheck:
    """Certify the whole motion of a step: the snap in every unlocking order (the whole box
    spanned by the snapping joints, or else every edge of it), the drive, the lock."""
    # Quick rejection: the posture after the snap or at the end collides.
    ends = model.min_clearance(np.stack([theta_snapped, theta_after]))
    if ends.min() <= 0.0:
        i = int(np.argmin(ends))
        th = theta_snapped if i == 0 else theta_after
        return MotionCheck(
            False, float(ends[i]), i, resolution_m, 2, model.contact(th) if want_contact else None
        )
    snapping = np.flatnonzero(np.abs(theta_snapped - theta_before) > 1e-12)
    evaluations = 2
    worst = float(ends.min())
    if snapping.size:
        n = theta_before.size
        dirs = np.zeros((1, snapping.size, n))
        for i, j in enumerate(snapping):
            dirs[0, i, j] = theta_snapped[j] - theta_before[j]
        # The whole box is cheap to certify far from obstacles; near them fall back to edges.
        chk = certify_boxes(
            model, theta_before[None], dirs, resolution_m, max_evaluations=256, want_contact=False
        )
        evaluations += chk.samples
        worst = min(worst, chk.min_clearance_m)
        if not chk.clear and snapping.size > 1:
            edges, _ = step_waypoints(theta_before, theta_snapped, theta_after)
            base = np.stack([a for a, _ in edges])
            dv = np.stack([bb - a for a, bb in edges])[:, None, :]
            chk = certify_boxes(model, base, dv, resolution_m, want_contact=want_contact)
            evaluations += chk.samples
            worst = min(worst, chk.min_clearance_m)
        elif not chk.clear:
            chk = certify_boxes(
                model, theta_before[None], dirs, resolution_m, want_contact=want_contact
            )
            evaluations += chk.samples
        if not chk.clear:
            return MotionCheck(
                False, chk.min_clearance_m, chk.worst_index, resolution_m, evaluations, chk.contact
            )
    chk = certify_segment(
        model, theta_snapped, theta_after, resolution_m, want_contact=want_contact
    )
    evaluations += chk.samples
    worst = min(worst, chk.min_clearance_m)
    return MotionCheck(chk.clear, worst, chk.worst_index, resolution_m, evaluations, chk.contact)


# ---- results -------------------------------------------------------------------------------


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


def _tip_residual(robot: Robot, goal: TipGoal, theta: FloatArray) -> FloatArray:
    pos, rot = tip_pose_batch(robot, theta)
    scale = robot.total_length_m
    r = [(pos - goal.position_m) / scale]
    if goal.direction is not None:
        r.append(rot[..., :, 2] - goal.direction)
    res = np.concatenate(r, axis=-1)
    if robot.is_planar:
        keep = [1, 2] + ([4, 5] if goal.direction is not None else [])
        res = res[..., keep]
    return res


def goal_configurations(
    scenario: Scenario, *, max_blocks: int | None = None, iterations: int = 40
) -> list[FloatArray]:
    """Collision-free configurations meeting a tip goal, ranked by how few joints change.

    Candidates: the start posture with 1..3 contiguous joint blocks set to common angles per
    group (block unknowns: one angle per group present); all candidates are solved at once
    by damped Gauss–Newton (Levenberg–Marquardt) with numeric Jacobians, projected onto the
    joint limits.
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
    sel_all = []
    p0 = []
    for c in cols:
        pad = np.zeros((n, m_max))
        pad[:, : c.shape[1]] = c
        for s in starts:
            sel_all.append(pad)
            # start from the blocks' current mean angle plus an offset
            p0.append(np.full(m_max, s) * (np.arange(m_max) < c.shape[1]))
    sel_arr = np.stack(sel_all)  # (B, n, m)
    p = np.stack(p0)  # (B, m)
    active: NDArray[np.bool_] = np.asarray(sel_arr.any(axis=1))  # (B, m)
    keep_mask = ~sel_arr.any(axis=2)  # joints not in any block keep the start angle
    lim = robot.limit_rad

    def theta_of(pp: FloatArray) -> FloatArray:
        return np.where(keep_mask, base, np.einsum("bnm,bm->bn", sel_arr, pp))

    lam = np.full(p.shape[0], 1e-3)
    eps = 1e-6
    r = _tip_residual(robot, goal, theta_of(p))
    cost = (r * r).sum(axis=1)
    for _ in range(iterations):
        jac = np.zeros((*r.shape, m_max))
        for i in range(m_max):
            dp = np.zeros(m_max)
            dp[i] = eps
            jac[..., i] = (_tip_residual(robot, goal, theta_of(p + dp)) - r) / eps
        jac *= np.asarray(active)[:, None, :]
        jtj = np.einsum("bei,bej->bij", jac, jac)
        jtr = np.einsum("bei,be->bi", jac, r)
        eye = np.eye(m_max)[None]
        a = (
            jtj
            + lam[:, None, None] * (eye * (np.einsum("bii->bi", jtj)[:, :, None] + 1e-9))
            + (~active)[:, :, None] * eye
            + 1e-9 * eye
        )
        dp_all = -np.linalg.solve(a, jtr[..., None])[..., 0] * active
        pn = p + dp_all
        th = theta_of(pn)
        th = np.clip(th, -lim, lim)  # projection for the iteration only; final check below
        # recover block parameters from the clipped posture (mean over each block column)
        cnt = sel_arr.sum(axis=1)
        pn = np.where(active, np.einsum("bnm,bn->bm", sel_arr, th) / np.where(cnt > 0, cnt, 1), 0.0)
        rn = _tip_residual(robot, goal, theta_of(pn))
        cn = (rn * rn).sum(axis=1)
        better = cn < cost
        p = np.where(better[:, None], pn, p)
        r = np.where(better[:, None], rn, r)
        cost = np.where(better, cn, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
    theta = theta_of(p)
    pos, rot = tip_pose_batch(robot, theta)
    pe, de = goal.errors(pos, rot[..., :, 2])
    ok = (pe <= 0.5 * goal.position_tolerance_m) & (de <= 0.5 * goal.heading_tolerance_rad)
    ok &= np.all(np.abs(theta) <= lim + 1e-12, axis=1)
    if not ok.any():
        return []
    cand = theta[ok]
    clear = scenario.model.min_clearance(cand) > 0.5 * scenario.planner.sample_spacing
    cand = cand[clear]
    if cand.shape[0] == 0:
        return []
    changed = np.abs(cand - base) > 1e-9
    score = changed.sum(axis=1) * 1000.0 + np.abs(cand - base).sum(axis=1)
    order = np.argsort(score)
    out: list[FloatArray] = []
    for i in order:
        c = cand[i]
        if any(np.max(np.abs(c - o)) < math.radians(1.0) for o in out):
            continue
        out.append(c)
        if len(out) >= scenario.planner.goal_candidates:
            break
    return out


# ---- the search ---------------------------------------------------------------------------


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


class _Search:
    def __init__(self, scenario: Scenario, goals: list[FloatArray]):
        self.sc = scenario
        self.robot = scenario.robot
        self.model = scenario.model
        self.spec = scenario.planner
        self.goals = goals
        self.op_t = operation_time(self.robot)
        rb = self.robot
        allowed = {GROUP_NAMES.index(g) for g in self.spec.groups}
        self.sets = [
            u
            for u in unlock_sets(rb, self.spec.unlock_sets)
            if all(int(rb.axis_index[j]) in allowed for j in u)
        ]
        if not self.sets:
            raise PlanningError(
                f"planner.groups {self.spec.groups} leaves no joint of {rb.name} to unlock"
            )
        self.extra_confs = [scenario.start.theta_rad, *goals]
        self.values = angle_values(rb, math.radians(self.spec.angle_step_deg), [])
        self.goal_arr = np.stack(goals) if goals else np.zeros((0, rb.n_joints))
        self.tol = (
            scenario.goal.tolerance_rad
            if isinstance(scenario.goal, ConfigGoal)
            else math.radians(0.01)
        )
        self.start_free = tuple(int(j) for j in np.flatnonzero(scenario.start.free))
        self.home = home_position(rb)
        lp = np.array([pulley_index(rb, j, "lock") for j in range(rb.n_joints)])
        up = np.array([pulley_index(rb, j, "unlock") for j in range(rb.n_joints)])
        self.pulley_lo = np.minimum(lp, up).astype(float)
        self.pulley_hi = np.maximum(lp, up).astype(float)
        self.weight = float(self.spec.weight)
        self.upper_bound = math.inf  # prune successors with g + h >= this (refinement passes)
        self.time_limit_s = float(self.spec.time_limit_s)
        self._snap_cache: dict[bytes, dict[int, float] | None] = {}
        rng = np.random.default_rng(12345)
        self._hash = rng.integers(1, 2**62, size=rb.n_joints, dtype=np.int64) | 1
        self._templates: dict[tuple[tuple[int, ...], ...], tuple[Any, ...]] = {}
        self._rail_cache: dict[
            tuple[int, tuple[tuple[int, ...], ...]], tuple[FloatArray, NDArray[np.int64]]
        ] = {}

    # successors: all (set, angle combination) pairs as arrays
    def _template(self, sets: list[tuple[int, ...]]) -> tuple[Any, ...]:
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
        lengths_a = joint_tendon_lengths(
            assigns_arr, rb.axis_index, rb.d1, rb.d3, rb.r
        )  # (C, n, 4)
        set_masks = np.zeros((len(sets), n), dtype=bool)
        for i, s in enumerate(sets):
            set_masks[i, list(s)] = True
        t = (np.array(masks), assigns_arr, np.array(set_idx), angs, lengths_a, set_masks)
        self._templates[key] = t
        return t

    def _rail(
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

    def hash_keys(self, theta: FloatArray) -> NDArray[np.int64]:
        """64-bit keys of postures (..., n) on a 1e-7 rad grid (a random linear hash; a
        collision between distinct postures has probability ~ states² / 2^64)."""
        ints = np.round(np.asarray(theta) / KEY_RESOLUTION_RAD).astype(np.int64)
        with np.errstate(over="ignore"):
            return np.asarray((ints * self._hash).sum(axis=-1))

    def heuristic(self, theta: FloatArray, carriage: NDArray[np.int64] | None = None) -> FloatArray:
        """(C,) admissible lower bound on the remaining time: every joint not yet at a goal
        angle needs one unlock and one lock operation, and the carriage must at least sweep
        from its position over the span of those joints' pulleys (a move of the summed
        distance is never slower than the pieces: the trapezoid time is subadditive)."""
        c_n = theta.shape[0]
        if self.goal_arr.shape[0] == 0:
            return np.zeros(c_n)
        mism = np.abs(theta[:, None, :] - self.goal_arr[None, :, :]) > self.tol  # (C, G, n)
        ops = 2.0 * self.op_t * mism.sum(axis=2)
        lo = np.where(mism, self.pulley_lo[None, None, :], np.inf).min(axis=2)
        hi = np.where(mism, self.pulley_hi[None, None, :], -np.inf).max(axis=2)
        any_m = mism.any(axis=2)
        lo = np.where(any_m, lo, 0.0)
        hi = np.where(any_m, hi, 0.0)
        if carriage is None:
            carriage = np.full(c_n, self.home)
        cpos = np.asarray(carriage, dtype=float)[:, None]
        travel = np.where(any_m, (hi - lo) + np.minimum(np.abs(cpos - lo), np.abs(cpos - hi)), 0.0)
        rail = rail_time(self.robot, 0.0, np.where(any_m, travel, 0.0))
        return np.asarray((ops + rail).min(axis=1))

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

    def run(self) -> tuple[list[_Node] | None, int, str]:
        """Weighted A* with partial expansion: a node's successors are computed at once
        (vectorised) but queued in slices of f (``delta``); the node re-enters the queue
        with the f of its next slice. Returns (path of nodes or None, expansions, reason)."""
        sc = self.sc
        rb = self.robot
        t0 = time.perf_counter()
        start = _Node(
            sc.start.theta_rad.copy(),
            sc.start.tension_n.copy(),
            home_position(rb),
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
        self.best_g: dict[int, float] = {int(self.hash_keys(start.theta)): 0.0}
        self.alternates: dict[int, list[int]] = {}
        self.closed: set[int] = set()
        self.tie = itertools.count()
        self.cache: dict[int, tuple[Any, ...]] = {}
        heapq.heappush(heap, (0.0, 0, next(self.tie), 0, 0))
        expansions = 0
        rejected_motion = 0
        delta = self.op_t
        while heap:
            if expansions >= self.spec.max_expansions:
                return (
                    None,
                    expansions,
                    (
                        f"search limit reached: {expansions} states expanded (planner.max_expansions = "
                        f"{self.spec.max_expansions}) without reaching the goal"
                    ),
                )
            if time.perf_counter() - t0 > self.time_limit_s:
                return (
                    None,
                    expansions,
                    (
                        f"search limit reached: {self.time_limit_s:g} s (planner.time_limit_s) after "
                        f"{expansions} states without reaching the goal"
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
            if ni != 0:
                parent = nodes[node.parent]
                if not self._validate(parent, node):
                    rejected_motion += 1
                    self.best_g[key] = math.inf
                    alts = self.alternates.get(key, [])
                    if alts:
                        alts.sort(key=lambda i: nodes[i].g)
                        nxt = alts.pop(0)
                        self.best_g[key] = nodes[nxt].g
                        h = float(
                            self.heuristic(
                                nodes[nxt].theta[None, :], np.array([nodes[nxt].carriage])
                            )[0]
                        )
                        heapq.heappush(
                            heap,
                            (
                                nodes[nxt].g + self.weight * h,
                                nodes[nxt].steps,
                                next(self.tie),
                                nxt,
                                0,
                            ),
                        )
                    continue
            self.closed.add(key)
            if self.is_goal(node.theta):
                path = [node]
                while path[-1].parent >= 0:
                    path.append(nodes[path[-1].parent])
                return path[::-1], expansions, ""
            expansions += 1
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
            want_contact=False,
        )
        if chk.clear and self.spec.lock_failure == "avoid":
            from rtrkit.planning.safety import edge_failsafe

            return edge_failsafe(self.model, parent, node, self.spec.sample_spacing)
        return chk.clear

    def _successors(self, ni: int, nodes: list[_Node]) -> tuple[Any, ...] | None:
        """All successors of a node, vectorised, sorted by f (cached for recent nodes)."""
        if ni in self.cache:
            return self.cache[ni]
        rb = self.robot
        node = nodes[ni]
        assert node.tension is not None
        tkey = np.round(node.tension, 12).tobytes()
        if tkey not in self._snap_cache:
            try:
                st = RobotState(node.theta, np.ones(rb.n_joints, dtype=bool), node.tension)
                self._snap_cache[tkey] = snap_angles(rb, st)
            except JointLimitError:
                self._snap_cache[tkey] = None
        snaps = self._snap_cache[tkey]
        if snaps is None:
            return None
        free0 = self.start_free if ni == 0 else ()
        if free0:
            sets = [tuple(sorted(set(s) | set(free0))) for s in self.sets]
            sets = list(dict.fromkeys([tuple(free0), *sets]))
        else:
            sets = self.sets
        new_unlock = [tuple(j for j in s if j not in free0) for s in sets]
        masks, assigns, set_idx, angs, lengths_a, set_masks = self._template(sets)
        snap_vec = np.array([snaps.get(int(g), 0.0) for g in rb.axis_index])
        snapped_sets = np.where(set_masks, snap_vec[None, :], node.theta[None, :])
        q = np.where(masks, assigns, node.theta[None, :])
        changed = np.any(np.abs(q - node.theta[None, :]) > 1e-12, axis=1)
        # displacements by per-joint length differences (exact; lengths are per joint)
        lt = joint_tendon_lengths(node.theta, rb.axis_index, rb.d1, rb.d3, rb.r)  # (n, 4)
        d_theta = displacements(rb, node.theta)
        d_q = (
            d_theta
            - np.einsum("cn,cnk->ck", masks.astype(float), lengths_a)
            + masks.astype(float) @ lt
        )
        d_snap = displacements(rb, snapped_sets)
        bend = bend_time(rb, d_q - d_snap[set_idx])
        rail_t, rail_end = self._rail(node.carriage, sets, new_unlock)
        ops = np.array(
            [self.op_t * (len(u) + len(s)) for u, s in zip(new_unlock, sets, strict=True)]
        )
        g_new = node.g + ops[set_idx] + rail_t[set_idx] + bend
        h = self.heuristic(q, rail_end[set_idx])
        f = g_new + self.weight * h
        within = g_new + h < self.upper_bound - 1e-9
        hashes = self.hash_keys(q)
        # Several (set, angle) actions can reach the same posture: keep the cheapest.
        order = np.lexsort((g_new, hashes))
        first = np.ones(order.size, dtype=bool)
        first[1:] = hashes[order[1:]] != hashes[order[:-1]]
        idx = order[first]
        idx = idx[changed[idx] & within[idx]]
        # Drop actions whose snapped posture already collides (one batch per node).
        snap_ok = self.model.min_clearance(snapped_sets) > 0.0
        idx = idx[snap_ok[set_idx[idx]]]
        idx = idx[np.argsort(f[idx], kind="stable")]
        out = (
            idx,
            f[idx],
            g_new,
            hashes,
            set_idx,
            masks,
            assigns,
            angs,
            sets,
            new_unlock,
            snapped_sets,
            rail_end,
        )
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
        (
            idx,
            f_sorted,
            g_new,
            hashes,
            set_idx,
            masks,
            assigns,
            angs,
            sets,
            new_unlock,
            snapped_sets,
            rail_end,
        ) = succ
        node = nodes[ni]
        a = int(np.searchsorted(f_sorted, lo, side="right"))
        b = int(np.searchsorted(f_sorted, hi, side="right"))
        closed, best_g, alternates = self.closed, self.best_g, self.alternates
        sl = idx[a:b]
        if sl.size:
            # Eager end-posture check for this slice (one batch); the motion is checked lazily.
            q_sl = np.where(masks[sl], assigns[sl], node.theta[None, :])
            end_ok = self.model.min_clearance(q_sl) > 0.0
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


def _infeasible(
    scenario: Scenario,
    reason: str,
    t0: float,
    expansions: int = 0,
    goals: Sequence[FloatArray] = (),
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
    )


def _settings(scenario: Scenario) -> dict[str, Any]:
    return {
        **scenario.planner.model_dump(mode="json"),
        "algorithm": "A* over ideal time-phased steps; cost = pack execution time, tie-break step count",
    }


def _describe_contact(model: CollisionModel, theta: FloatArray) -> str:
    c = model.contact(theta)
    if c is None:
        return ""
    link = "base link" if c.link == 0 else f"link {c.link}"
    return f"{link} meets obstacle {c.obstacle_name!r} (clearance {c.clearance_m * 1e3:.3g} mm)"


def plan(scenario: str | Scenario, *, statics: bool = True) -> Plan:
    """Plan a scenario (name, path or :class:`Scenario`). Never raises for an impossible
    goal: the result has ``feasible = False`` and a ``reason``."""
    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    rb = sc.robot
    model = sc.model
    spacing = sc.planner.sample_spacing
    k = rb.k_free_per_joint
    if not np.allclose(k, k[0]):
        return _infeasible(sc, "the ideal step model needs equal k_free on every joint", t0)
    if float(model.min_clearance(sc.start.theta_rad)) <= 0.0:
        return _infeasible(
            sc, "the start posture collides: " + _describe_contact(model, sc.start.theta_rad), t0
        )
    goals: list[FloatArray] = []
    if isinstance(sc.goal, ConfigGoal):
        if float(model.min_clearance(sc.goal.theta_rad)) <= 0.5 * spacing:
            return _infeasible(
                sc,
                "the goal configuration collides: " + _describe_contact(model, sc.goal.theta_rad),
                t0,
            )
        goals = [sc.goal.theta_rad]
    else:
        goal = sc.goal
        reach = rb.total_length_m
        dist = float(np.linalg.norm(goal.position_m))
        if dist > reach + goal.position_tolerance_m:
            return _infeasible(
                sc,
                f"the tip goal is {dist * 1e3:.4g} mm from the base, beyond the robot's reach "
                f"of {reach * 1e3:.4g} mm (total length)",
                t0,
            )
        goals = goal_configurations(sc)
        if not goals:
            return _infeasible(
                sc,
                "no collision-free configuration within the joint limits meets the tip goal "
                f"(position ±{goal.position_tolerance_m * 1e3:g} mm"
                + (
                    f", direction ±{math.degrees(goal.heading_tolerance_rad):g}°"
                    if goal.direction is not None
                    else ""
                )
                + "; tried the start posture with 1-3 blocks of joints bent)",
                t0,
            )
    search = _Search(sc, goals)
    if search.is_goal(sc.start.theta_rad) and not sc.start.free.any():
        return Plan(
            sc,
            True,
            None,
            (),
            compile_program(rb, []),
            time.perf_counter() - t0,
            0,
            _settings(sc),
            tuple(goals),
            notes=("the start already meets the goal",),
        )
    path, expansions, reason = search.run()
    if path is None and sc.planner.lock_failure == "avoid":
        from rtrkit.planning.safety import plan_ignoring_lock_failure

        return plan_ignoring_lock_failure(sc, reason, plan, statics=statics)
    if path is None:
        return _infeasible(sc, reason, t0, expansions, goals)
    # Anytime refinement (ARA*-style): lower weights, pruned by the incumbent's cost, while
    # the refinement budget lasts. The bound holds for the last pass that ran to its end.
    bound = search.weight
    passes: list[dict[str, Any]] = [
        {"weight": search.weight, "cost_estimate_s": path[-1].g, "completed": True}
    ]
    t_ref = time.perf_counter()
    for w in (1.5, 1.2, 1.0):
        if w >= bound:
            continue
        left = sc.planner.improve_time_s - (time.perf_counter() - t_ref)
        if left <= 0.02:
            break
        search.weight = w
        search.upper_bound = path[-1].g
        search.time_limit_s = left
        better, exp_w, why = search.run()
        expansions += exp_w
        done = better is not None or not why.startswith("search limit")
        passes.append(
            {"weight": w, "cost_estimate_s": better[-1].g if better else None, "completed": done}
        )
        if better is not None and better[-1].g < path[-1].g - 1e-9:
            path = better
        if done:
            bound = w
        else:
            break
    steps, program = replay(sc, [(n.unlock, n.moving, n.angles) for n in path[1:]])
    settings = _settings(sc)
    settings["passes"] = passes
    settings["suboptimality_bound"] = bound
    settings["optimal_on_lattice"] = bound == 1.0
    result = Plan(
        sc,
        True,
        None,
        tuple(steps),
        program,
        time.perf_counter() - t0,
        expansions,
        settings,
        tuple(goals),
    )
    if statics:
        from rtrkit.planning.resimulate import resimulate

        result = resimulate(result)
    if sc.planner.lock_failure == "avoid":
        from rtrkit.planning.safety import with_lock_failure

        result = with_lock_failure(result)
    return result


def replay(
    scenario: Scenario, actions: Sequence[tuple[Sequence[int], Sequence[int], dict[int, float]]]
) -> tuple[list[PlanStep], MotorProgram]:
    """Execute actions (unlock, lock, commanded angles) with :func:`rtrkit.ideal.step`,
    certify every step's motion and compile the motor program."""
    rb = scenario.robot
    state = scenario.start
    raw = []
    for unlock, moving, angles in actions:
        res = ideal.step(rb, state, list(moving), angle_rad=dict(angles))
        raw.append((tuple(unlock), tuple(moving), dict(angles), res))
        state = res.after
    program = compile_program(
        rb,
        [
            StepMotion(
                u,
                m,
                displacements(rb, res.unlocked.theta_rad),
                displacements(rb, res.after.theta_rad),
            )
            for u, m, _, res in raw
        ],
    )
    steps = []
    for i, (u, m, a, res) in enumerate(raw):
        chk = certify_step(
            scenario.model,
            res.before.theta_rad,
            res.unlocked.theta_rad,
            res.after.theta_rad,
            scenario.planner.sample_spacing,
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
                displacements(rb, res.unlocked.theta_rad),
                res.displacement_m,
                program.step_time_s[i],
                chk,
            )
        )
    return steps, program
