"""Continuous commanded angles solved onto a tip goal: goal shots and two-step shots.

One ideal step commands one common angle per group on the joints it unlocks, so from a
posture ``θ`` the tips that one step of unlock set ``U`` can reach form a curve (one group)
or a surface (two groups): ``tip(θ with θ_U := a)``. A lattice of commanded angles meets a
tip window only by chance; these solvers meet it by construction.

**Goal shots** (:func:`goal_shots`): for every unlock set, the commanded angles ``a``
(one per group of the set) that put the tip inside *half* the goal's tolerances. With
``m`` unknowns and ``e`` equations (planar: ``e = 2`` position components, spatial: 3, plus
1 or 2 for a direction) a shot exists where the set's curve passes through the window; the
planner takes it from every state it expands.

**Two-step shots** (:func:`pair_shots`): the last *two* steps solved jointly. After step 1
(set ``U1``, angles ``a1``) and step 2 (set ``U2``, angles ``a2``) the posture is ``θ`` with
``U1 \\ U2 := a1`` and ``U2 := a2`` (the final posture depends on the commanded angles only;
snaps and held tensions shape the motion, not its end). That is one unknown per group
present on each block, 2 on planar-7 against 2 equations: isolated solutions exist for
generic targets, where one step has a 1-D family missing the window. Pairs considered:
``U2`` disjoint from ``U1`` and distal to it (bend a proximal block, then a distal one), or
``U2`` strictly inside ``U1`` (bend a long range, then re-bend part of it), each group of
``U1`` keeping a joint outside ``U2`` (else ``a1`` would not matter). The planner queues step
1 as an ordinary action (continuous ``a1``) and, when that posture is expanded, step 2.

Both are solved by batched damped Gauss–Newton (Levenberg–Marquardt, numeric Jacobians,
:func:`solve_tip_blocks`) from a few starts per problem; commanded angles are kept
``STOP_INSET_RAD`` inside the stops; a solution counts only when the tip errors, evaluated
by forward kinematics at the clipped values, are within half the tolerances (the other
half is left to the certified replay, which is exact). Clearance is not part of the
solve: the search checks every step's motion like any other action.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.planning.scenario import TipGoal

FloatArray = NDArray[np.float64]
STOP_INSET_RAD = math.radians(0.1)
__all__ = [
    "PairProblems",
    "PairShots",
    "Shots",
    "goal_shots",
    "pair_problems",
    "pair_shots",
    "solve_tip_blocks",
]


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


def solve_tip_blocks(
    robot: Robot,
    goal: TipGoal,
    base: FloatArray,
    sel: FloatArray,
    p0: FloatArray,
    iterations: int = 40,
) -> FloatArray:
    """Postures (B, n) meeting a tip goal with blocks of joints at common angles.

    ``base`` (B, n) or (1, n): the posture of the joints in no block; ``sel`` (B, n, m):
    selection matrices (column i: the joints set to unknown ``p_i``); ``p0`` (B, m): start
    values (unused columns are ignored). Damped Gauss–Newton (Levenberg–Marquardt) with
    numeric Jacobians, batched; each iterate is projected onto the joint limits (the
    caller checks the limits and the tolerances of the result)."""
    m_max = sel.shape[2]
    p = np.array(p0, dtype=float)
    active: NDArray[np.bool_] = np.asarray(sel.any(axis=1))  # (B, m)
    keep_mask: NDArray[np.bool_] = np.asarray(~sel.any(axis=2))  # joints in no block keep base
    base_b = np.broadcast_to(base, keep_mask.shape)
    lim = robot.limit_rad

    def theta_of(pp: FloatArray, rows: NDArray[np.intp] | slice = slice(None)) -> FloatArray:
        return np.where(keep_mask[rows], base_b[rows], np.einsum("bnm,bm->bn", sel[rows], pp))

    lam = np.full(p.shape[0], 1e-3)
    eps = 1e-6
    r = _tip_residual(robot, goal, theta_of(p))
    cost = (r * r).sum(axis=1)
    cnt = sel.sum(axis=1)
    eye = np.eye(m_max)[None]
    for _ in range(iterations):
        # rows that have converged (tip error ~1e-9 of the length) or stalled (damping
        # 1e7: 13 rejected steps since the last success) can no longer change in any
        # digit that matters: iterate the others only
        live = np.flatnonzero((cost > 1e-18) & (lam < 1e7))
        if live.size == 0:
            break
        p_l, r_l, act_l = p[live], r[live], active[live]
        jac = np.zeros((*r_l.shape, m_max))
        for i in range(m_max):
            dp = np.zeros(m_max)
            dp[i] = eps
            jac[..., i] = (_tip_residual(robot, goal, theta_of(p_l + dp, live)) - r_l) / eps
        jac *= act_l[:, None, :]
        jtj = np.einsum("bei,bej->bij", jac, jac)
        jtr = np.einsum("bei,be->bi", jac, r_l)
        lam_l = lam[live]
        a = (
            jtj
            + lam_l[:, None, None] * (eye * (np.einsum("bii->bi", jtj)[:, :, None] + 1e-9))
            + (~act_l)[:, :, None] * eye
            + 1e-9 * eye
        )
        dp_all = -np.linalg.solve(a, jtr[..., None])[..., 0] * act_l
        th = np.clip(theta_of(p_l + dp_all, live), -lim, lim)  # projection for the iteration
        # recover block parameters from the clipped posture (mean over each block column)
        cnt_l = cnt[live]
        pn = np.where(
            act_l, np.einsum("bnm,bn->bm", sel[live], th) / np.where(cnt_l > 0, cnt_l, 1), 0.0
        )
        rn = _tip_residual(robot, goal, theta_of(pn, live))
        cn = (rn * rn).sum(axis=1)
        better = cn < cost[live]
        p[live] = np.where(better[:, None], pn, p_l)
        r[live] = np.where(better[:, None], rn, r_l)
        cost[live] = np.where(better, cn, cost[live])
        lam[live] = np.where(better, lam_l * 0.3, lam_l * 10.0)
    return np.asarray(theta_of(p))


def _solve(
    robot: Robot,
    goal: TipGoal,
    theta: FloatArray,
    sel: FloatArray,
    p0: FloatArray,
    lim: FloatArray,
    iterations: int,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Solve the block problems ``sel`` (B, n, m) from ``p0`` (B, m) with per-column limits
    ``lim`` (B, m); returns the clipped block values (B, m), the postures (B, n) and
    whether each meets half the goal's tolerances (B,)."""
    q = solve_tip_blocks(robot, goal, theta[None, :], sel, p0, iterations)
    cnt = np.maximum(sel.sum(axis=1), 1.0)
    pv = np.clip(np.einsum("bnm,bn->bm", sel, q) / cnt, -lim, lim)
    q = np.where(sel.any(axis=2), np.einsum("bnm,bm->bn", sel, pv), theta[None, :])
    pos, rot = tip_pose_batch(robot, q)
    pe, de = goal.errors(pos, rot[..., :, 2])
    ok = (pe <= 0.5 * goal.position_tolerance_m) & (de <= 0.5 * goal.heading_tolerance_rad)
    return pv, q, np.asarray(ok)


@dataclass(frozen=True)
class Shots:
    """One-step actions with continuous commanded angles (K of them, robot of n joints)."""

    masks: NDArray[np.bool_]
    """(K, n) joints each action moves (its unlock set)."""
    assigns: FloatArray
    """(K, n) commanded angles, rad, on the action's joints."""
    set_idx: NDArray[np.int64]
    """(K,) index of the action's unlock set in the caller's list."""
    angles: list[dict[int, float]]
    """(K) commanded common angle per group, rad."""


@dataclass(frozen=True)
class PairShots:
    """Two-step shots: the first steps as :class:`Shots`, and per first step its second."""

    first: Shots
    final: FloatArray
    """(K, n) the posture after both steps (meets the goal), rad."""
    second: list[tuple[tuple[int, ...], dict[int, float]]]
    """(K) the second step: its unlock set and commanded angle per group, rad."""


def _groups_of(robot: Robot, joints: Sequence[int]) -> list[int]:
    return sorted({int(robot.axis_index[j]) for j in joints})


def _action(
    robot: Robot, s: Sequence[int], groups: list[int], values: Sequence[float] | FloatArray
) -> tuple[NDArray[np.bool_], FloatArray, dict[int, float]]:
    a = np.zeros(robot.n_joints)
    ad = {}
    for g, v in zip(groups, values, strict=True):
        a[robot.axis_index == g] = v
        ad[g] = float(v)
    m = np.zeros(robot.n_joints, dtype=bool)
    m[list(s)] = True
    return m, a, ad


def goal_shots(
    robot: Robot,
    goal: TipGoal,
    theta: FloatArray,
    sets: list[tuple[int, ...]],
    iterations: int = 20,
) -> Shots | None:
    """Goal shots from the posture ``theta`` (n,) for every unlock set of ``sets``
    (module docstring): five starts per set (the current mean angle, 0, ±half the limit,
    and crossed signs with two groups). None when no set reaches the window."""
    n = robot.n_joints
    sel_l, p0_l, lim_l, meta = [], [], [], []
    for si, s in enumerate(sets):
        groups = _groups_of(robot, s)
        sel = np.zeros((n, 2))
        for c, g in enumerate(groups):
            sel[[j for j in s if robot.axis_index[j] == g], c] = 1.0
        lim = float(np.min(robot.limit_rad[list(s)])) - STOP_INSET_RAD
        mean = [float(np.mean(theta[sel[:, c] > 0])) for c in range(len(groups))]
        guesses = [mean, [0.0] * len(groups), [0.5 * lim] * len(groups)]
        guesses.append([-0.5 * lim] * len(groups))
        if len(groups) == 2:
            guesses += [[0.5 * lim, -0.5 * lim], [-0.5 * lim, 0.5 * lim]]
        for gs in guesses:
            p = np.zeros(2)
            p[: len(groups)] = gs
            sel_l.append(sel)
            p0_l.append(p)
            lim_l.append([lim, lim])
            meta.append((si, groups))
    pv, _, ok = _solve(
        robot, goal, theta, np.stack(sel_l), np.stack(p0_l), np.array(lim_l), iterations
    )
    if not ok.any():
        return None
    masks, assigns, set_idx, angs = [], [], [], []
    seen: set[tuple[int, ...]] = set()
    for b in np.flatnonzero(ok):
        si, groups = meta[b]
        key = (si, *np.round(pv[b, : len(groups)] / 1e-6).astype(int).tolist())
        if key in seen:
            continue
        seen.add(key)
        m, a, ad = _action(robot, sets[si], groups, pv[b, : len(groups)])
        masks.append(m)
        assigns.append(a)
        set_idx.append(si)
        angs.append(ad)
    return Shots(np.array(masks), np.array(assigns), np.array(set_idx, dtype=np.int64), angs)


def _pairs(
    robot: Robot, sets: list[tuple[int, ...]], second: list[tuple[int, ...]]
) -> list[tuple[int, tuple[int, ...]]]:
    """(index in ``sets``, second set) pairs of the two-step shots (module docstring)."""
    out = []
    for si, s1 in enumerate(sets):
        a = set(s1)
        for s2 in second:
            b = set(s2)
            if not ((not a & b and min(b) > max(a)) or b < a):
                continue
            rest = a - b
            if set(_groups_of(robot, sorted(rest))) != set(_groups_of(robot, s1)):
                continue
            out.append((si, s2))
    return out


@dataclass(frozen=True)
class PairProblems:
    """The block problems of the two-step shots over fixed set lists (P pairs), built once
    per set list (:func:`pair_problems`); starts and solutions depend on the posture."""

    sel: FloatArray
    """(P, n, 4) selection: columns of step 1's groups (joints of ``U1 \\ U2``), then step 2's."""
    lim: FloatArray
    """(P, 4) limits of each column's commanded angle, rad (inside the stops)."""
    sign: FloatArray
    """(P, 4) +1 on step 1's columns, -1 on step 2's, 0 on unused ones."""
    first: list[int]
    """(P) index of step 1's set in the first-step set list."""
    second: list[tuple[int, ...]]
    """(P) step 2's set."""
    groups: list[tuple[list[int], list[int]]]
    """(P) the groups of step 1 and of step 2."""


def pair_problems(
    robot: Robot, sets: list[tuple[int, ...]], second: list[tuple[int, ...]]
) -> PairProblems | None:
    """The two-step shots' block problems (module docstring); None when no pair fits."""
    n = robot.n_joints
    pairs = _pairs(robot, sets, second)
    if not pairs:
        return None
    sel_l, lim_l, sign_l, groups_l = [], [], [], []
    for si, s2 in pairs:
        s1 = sets[si]
        rest = [j for j in s1 if j not in s2]
        g1, g2 = _groups_of(robot, s1), _groups_of(robot, s2)
        sel = np.zeros((n, 4))
        cols = [[j for j in rest if robot.axis_index[j] == g] for g in g1]
        cols += [[j for j in s2 if robot.axis_index[j] == g] for g in g2]
        for c, js in enumerate(cols):
            sel[js, c] = 1.0
        l1 = float(np.min(robot.limit_rad[list(s1)])) - STOP_INSET_RAD
        l2 = float(np.min(robot.limit_rad[list(s2)])) - STOP_INSET_RAD
        pad = 4 - len(cols)
        sel_l.append(sel)
        lim_l.append([l1] * len(g1) + [l2] * len(g2) + [1.0] * pad)
        sign_l.append([1.0] * len(g1) + [-1.0] * len(g2) + [0.0] * pad)
        groups_l.append((g1, g2))
    return PairProblems(
        np.stack(sel_l),
        np.array(lim_l),
        np.array(sign_l),
        [si for si, _ in pairs],
        [tuple(s2) for _, s2 in pairs],
        groups_l,
    )


PAIR_KEEP = 48
"""two-step shots kept per posture: the ones that move the joints least (sum of |Δθ|)."""


def pair_shots(
    robot: Robot,
    goal: TipGoal,
    theta: FloatArray,
    problems: PairProblems,
    sets: list[tuple[int, ...]],
    iterations: int = 12,
    keep: int = PAIR_KEEP,
) -> PairShots | None:
    """Two-step shots from the posture ``theta`` (n,) (module docstring) over the pair
    problems built on ``sets``; three starts per pair (the current block means, and the
    two blocks bent ±half the limit in opposite senses). At most ``keep`` distinct
    solutions, those with the least joint motion; None when none lands."""
    pp = problems
    m = max(len(g1) + len(g2) for g1, g2 in pp.groups)  # unknowns in use (planar: 2)
    sel1, lim1 = pp.sel[:, :, :m], pp.lim[:, :m]
    cnt = np.maximum(sel1.sum(axis=1), 1.0)
    mean = np.einsum("pnm,n->pm", sel1, theta) / cnt
    half = 0.5 * pp.sign[:, :m] * lim1
    p0 = np.concatenate([mean, half, -half])
    sel = np.concatenate([sel1] * 3)
    lim = np.concatenate([lim1] * 3)
    pv, q, ok = _solve(robot, goal, theta, sel, p0, lim, iterations)
    if not ok.any():
        return None
    cand = np.flatnonzero(ok)
    moved = np.abs(q[cand] - theta[None, :]).sum(axis=1)
    cand = cand[np.argsort(moved, kind="stable")]
    masks, assigns, set_idx, angs, finals, seconds = [], [], [], [], [], []
    seen: set[tuple[int, ...]] = set()
    n_p = len(pp.first)
    for b in cand.tolist():
        i = b % n_p
        g1, g2 = pp.groups[i]
        k = len(g1) + len(g2)
        key = (i, *np.round(pv[b, :k] / 1e-6).astype(int).tolist())
        if key in seen:
            continue
        seen.add(key)
        si = pp.first[i]
        mk, a, ad = _action(robot, sets[si], g1, pv[b, : len(g1)])
        masks.append(mk)
        assigns.append(a)
        set_idx.append(si)
        angs.append(ad)
        finals.append(q[b])
        seconds.append((pp.second[i], _action(robot, pp.second[i], g2, pv[b, len(g1) : k])[2]))
        if len(finals) >= keep:
            break
    first = Shots(np.array(masks), np.array(assigns), np.array(set_idx, dtype=np.int64), angs)
    return PairShots(first, np.array(finals), seconds)
