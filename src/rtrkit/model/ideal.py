"""Ideal (frictionless, unloaded) lock-aware kinematics and the time-phased step.

The ideal case (docs/model.md#ideal-kinematics): the free joints of one axis group share one angle.

* **Force control.** A free joint of group g with tensions ``T`` (4,) rests where
  ``K θ + Σ_k T_k ∂l_k/∂θ(θ) = 0`` (virtual work; each per-joint length depends on
  its own angle only), so the angle does not depend on how many joints are free.
* **Displacement control.** The common angle solves the total-length equation of the
  group's tight tendon ``Σ_locked l(θ_j) + n_free · l(θ) + Σ_other l0(θ_other) =
  N L − Δ``; with one group driven it is the closed-form inverse per joint, with both
  groups driven the two equations are coupled through the on-axis terms and solved
  together by Newton's method from the decoupled closed forms.
* **A step** unlocks a set of joints (each snaps to the free equilibrium under the
  tensions the tendons held while it was locked), drives the tendons (commanded
  displacements or common angles; a group with free joints whose tendons are not
  commanded keeps its tight tendon's displacement), then locks the joints again
  while the tendons stay tight. The holding tensions after the step follow from the
  free equilibrium (linear in the tensions of the pulling tendons).

Joint limits and the ``asin`` domains are checked and reported, never clipped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError, ConvergenceError, JointLimitError
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.state import RobotState, check_limits
from rtrkit.model.tendons import (
    FORM,
    TENDON_GROUP,
    displacements,
    form_length,
    form_length_derivative,
    straight_lengths,
    theta_from_form_length,
)

FloatArray = NDArray[np.float64]
GROUP_NAMES = ("x", "y")


def _group_k(robot: Robot, joints: NDArray[np.int64], g: int) -> float:
    k = robot.k_free_per_joint[joints]
    # np.allclose(k, k[0]) (rtol 1e-5, atol 1e-8) without its generality (~60 µs a call)
    if k.size and not bool(np.all(np.abs(k - k[0]) <= 1e-8 + 1e-5 * abs(k[0]))):
        raise CommandError(
            f"the ideal model needs equal k_free within the {GROUP_NAMES[g]}-group; "
            f"free joints {[int(j) + 1 for j in joints]} have {k.tolist()} (use the statics solver)"
        )
    return float(k[0]) if k.size else float(robot.k_free_per_joint[robot.groups[g]][0])


def equilibrium_residual(
    robot: Robot, g: int, theta_rad: ArrayLike, tension_n: ArrayLike, k: float
) -> FloatArray:
    """``K θ + Σ_k T_k ∂l_k/∂θ`` for a free joint of group ``g``; vectorised over θ."""
    t = np.asarray(theta_rad, dtype=float)[..., None]
    dl = form_length_derivative(t, FORM[g], robot.d1, robot.d3, robot.r)
    return k * t[..., 0] + dl @ np.asarray(tension_n, dtype=float)


def free_angle_under_tension(
    robot: Robot, g: int, tension_n: ArrayLike, *, joints: Sequence[int] | None = None
) -> float:
    """Common angle (rad) of the free joints of group ``g`` under motor tensions (4,).

    Picks the stable root (``∂residual/∂θ > 0``) of the equilibrium inside the joint limits,
    nearest to 0. Raises :class:`JointLimitError` when the equilibrium lies beyond a stop.
    """
    idx = np.asarray(robot.groups[g] if joints is None else joints, dtype=np.int64)
    k = _group_k(robot, idx, g)
    tension = np.asarray(tension_n, dtype=float)
    if not np.any(tension):
        return 0.0
    lim = float(np.min(robot.limit_rad[idx])) if idx.size else float(np.min(robot.limit_rad))
    # a pure function of (robot, group, tensions, k, limit): the planner asks for the same
    # one for every unlock set of a node, so the last few answers are kept (by the robot's
    # identity; the entry keeps the robot alive, so the id stays its)
    # (an equilibrium beyond a stop is not kept: its error names the joints asked about)
    key = (id(robot), g, tension.tobytes(), k, lim)
    hit = _FREE_ANGLES.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1]
    out = _free_angle(robot, g, tension, idx, k, lim)
    if len(_FREE_ANGLES) >= 512:
        _FREE_ANGLES.pop(next(iter(_FREE_ANGLES)))
    _FREE_ANGLES[key] = (robot, out)
    return out


_FREE_ANGLES: dict[tuple[object, ...], tuple[Robot, float]] = {}


def clear_memos() -> None:
    """Forget the remembered free angles (the planner does at the start of a plan)."""
    _FREE_ANGLES.clear()


def _free_angle(
    robot: Robot, g: int, tension: FloatArray, idx: NDArray[np.int64], k: float, lim: float
) -> float:
    """:func:`free_angle_under_tension`'s root search (see there)."""
    grid = np.linspace(-lim, lim, 401)
    res = equilibrium_residual(robot, g, grid, tension, k)
    if abs(res[200]) < 1e-15:
        return 0.0
    # An equilibrium exactly at a stop (a joint locked at its limit and unlocked again under
    # the same tension) is inside the range, not beyond it: accept a rounding-size residual.
    at_stop_tol = 1e-12 * k
    if abs(res[-1]) <= at_stop_tol:
        return lim
    if abs(res[0]) <= at_stop_tol:
        return -lim
    sign_change = np.flatnonzero((res[:-1] <= 0) & (res[1:] > 0))  # stable crossings
    if sign_change.size == 0:
        side = "+" if res[-1] < 0 else "-"
        raise JointLimitError(
            f"{GROUP_NAMES[g]}-group free equilibrium under tensions "
            f"{np.round(tension, 6).tolist()} N lies beyond the "
            f"{side}{np.degrees(lim):.3g}° stop",
            joints=[int(i + 1) for i in idx],
            theta_deg=[float(np.degrees(lim)) * (1 if side == "+" else -1)] * idx.size,
            limit_deg=[float(np.degrees(lim))] * idx.size,
        )
    mids = 0.5 * (grid[sign_change] + grid[sign_change + 1])
    i = int(np.argmin(np.abs(mids)))
    lo, hi = float(grid[sign_change[i]]), float(grid[sign_change[i] + 1])

    def f(theta: float) -> float:
        return float(equilibrium_residual(robot, g, theta, tension, k))

    # Brent's method on the bracketing grid cell: converges to machine precision (xtol 1e-15 rad).
    from scipy.optimize import brentq  # lazily: `import rtrkit.cli` stays light

    return float(brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))


def holding_tensions(
    robot: Robot, theta_rad: ArrayLike, free: ArrayLike, prior_tension_n: ArrayLike
) -> FloatArray:
    """Motor tensions (4,) that hold the free joints at their (common) group angles.

    For each group with free joints, the pulling tendon (t1 for θ < 0 on x, t2 for θ > 0;
    t4 for θ < 0 on y, t3 for θ > 0) takes the tension, its antagonist goes slack. The two
    groups couple through the on-axis terms, so this is a 2×2 linear solve. Groups without
    free joints keep their prior tensions.
    """
    theta = np.asarray(theta_rad, dtype=float)
    free_mask = np.asarray(free, dtype=bool)
    tension = np.array(prior_tension_n, dtype=float)
    active: list[int] = []
    pull: dict[int, int] = {}
    angle: dict[int, float] = {}
    for g in (0, 1):
        idx = robot.groups[g][free_mask[robot.groups[g]]]
        if idx.size == 0:
            continue
        th = float(theta[idx[0]])
        angle[g] = th
        pair = (0, 1) if g == 0 else (3, 2)  # (tendon for θ<0, tendon for θ>0)
        tension[list(pair)] = 0.0
        if abs(th) < 1e-12:
            continue
        pull[g] = pair[0] if th < 0 else pair[1]
        active.append(g)
    if not active:
        return tension
    ks = {g: _group_k(robot, robot.groups[g][free_mask[robot.groups[g]]], g) for g in angle}
    a = np.zeros((len(active), len(active)))
    b = np.zeros(len(active))
    pulled = np.zeros(4, dtype=bool)
    pulled[[pull[h] for h in active]] = True
    for row, g in enumerate(active):
        th = angle[g]
        dl = form_length_derivative(th, FORM[g], robot.d1, robot.d3, robot.r)  # (4,)
        b[row] = -ks[g] * th - dl @ np.where(pulled, 0.0, tension)
        for col, h in enumerate(active):
            a[row, col] = dl[pull[h]]
    sol = np.linalg.solve(a, b)
    for col, h in enumerate(active):
        tension[pull[h]] = sol[col]
    if np.any(tension < -1e-12):
        raise CommandError(
            f"holding the free joints at {[round(np.degrees(v), 3) for v in angle.values()]}° "
            f"would need a negative tension {tension.round(6).tolist()} N"
        )
    return np.maximum(tension, 0.0)


# ---- displacement control ---------------------------------------------------------------------


def solve_group_angles(
    robot: Robot,
    theta_rad: ArrayLike,
    free: ArrayLike,
    targets: Mapping[int, tuple[int, float]],
    *,
    tol_m: float = 1e-13,
    max_iter: int = 50,
) -> FloatArray:
    """Common free angles so that each driven group's tendon reaches its target displacement.

    theta_rad: (n,) current angles (locked joints keep theirs); free: (n,) bool;
    targets: group -> (tendon index, target displacement Δ from straight, m).
    Returns new (n,) angles. Raises on an unreachable displacement or a limit.
    """
    theta = np.array(theta_rad, dtype=float)
    free_mask = np.asarray(free, dtype=bool)
    d1, d3, r = robot.d1, robot.d3, robot.r
    groups = sorted(targets)
    free_idx = {}
    for g in groups:
        idx = robot.groups[g][free_mask[robot.groups[g]]]
        if idx.size == 0:
            raise CommandError(
                f"tendon {TENDON_NAMES[targets[g][0]]} drives the {GROUP_NAMES[g]}-joints, "
                f"but none of them is free (unlock one first)"
            )
        free_idx[g] = idx
    total0 = straight_lengths(robot)

    def residual(th: FloatArray) -> FloatArray:
        lengths = form_length(th[:, None], FORM[robot.axis_index], d1, d3, r)  # (n, 4)
        return np.array(
            [
                lengths[:, k].sum() - (total0[k] - delta)
                for g, (k, delta) in ((g, targets[g]) for g in groups)
            ]
        )

    # Decoupled closed-form start: the other group's joints held at their current angles.
    for g in groups:
        k, delta = targets[g]
        form = int(FORM[g, k])
        others = np.ones(theta.size, dtype=bool)
        others[free_idx[g]] = False
        fixed = form_length(theta[others], FORM[robot.axis_index[others], k], d1, d3, r).sum()
        per_joint = (total0[k] - delta - fixed) / free_idx[g].size
        try:
            theta[free_idx[g]] = theta_from_form_length(per_joint, form, d1, d3, r)
        except Exception as exc:
            raise CommandError(
                f"displacement {delta * 1e3:.4g} mm of {TENDON_NAMES[k]} is unreachable with "
                f"free joints {[int(j) + 1 for j in free_idx[g]]}: {exc}"
            ) from None
    if len(groups) == 2:
        # Coupled Newton: unknowns (θ_x, θ_y) over the free joints of both groups.
        for _ in range(max_iter):
            res = residual(theta)
            if np.max(np.abs(res)) < tol_m:
                break
            jac = np.zeros((2, 2))
            for row, g in enumerate(groups):
                k = targets[g][0]
                for col, h in enumerate(groups):
                    idx = free_idx[h]
                    jac[row, col] = form_length_derivative(theta[idx], FORM[h, k], d1, d3, r).sum()
            theta_step = np.linalg.solve(jac, -res)
            for col, h in enumerate(groups):
                theta[free_idx[h]] += theta_step[col]
        else:
            raise ConvergenceError(
                "coupled displacement solve did not converge",
                residual=float(np.max(np.abs(residual(theta)))),
                best=theta.copy(),
                iterations=max_iter,
            )
    check_limits(robot, theta, what="displacement command needs a joint angle")
    return theta


def displacement_for_angles(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Motor displacements (4,) of the tight tendons for a posture (= :func:`displacements`)."""
    return displacements(robot, theta_rad)


def displacement_for_common_angle(
    robot: Robot, state: RobotState, group: int, angle_rad: float
) -> tuple[int, float, FloatArray]:
    """Displacement control: what the driving tendon must reach for a desired common angle.

    Sets the free joints of ``group`` (0 = x, 1 = y) of ``state`` to ``angle_rad`` and returns
    (tight tendon index, its target displacement Δ from straight in m, all four Δ (4,)).
    The tight tendon is t1/t4 for a negative angle and t2/t3 for a positive one.
    """
    idx = robot.groups[group][state.free[robot.groups[group]]]
    if idx.size == 0:
        raise CommandError(f"no free {GROUP_NAMES[group]}-joint: unlock one to command an angle")
    theta = state.theta_rad.copy()
    theta[idx] = angle_rad
    check_limits(robot, theta, what="commanded angle")
    d = displacements(robot, theta)
    k = (0 if angle_rad < 0 else 1) if group == 0 else (3 if angle_rad < 0 else 2)
    return k, float(d[k]), d


# ---- the time-phased step -----------------------------------------------------------------


@dataclass(frozen=True)
class StepResult:
    """One unlock–drive–lock step of the ideal model.

    ``unlocked``: the state right after unlocking (snap included, joints free);
    ``driven``: after driving the tendons (joints still free); ``after``: locked again.
    ``displacement_m`` (4,): motor displacement after the step (tight-tendon geometry).
    ``snap_rad`` (n,): how far each joint moved at unlock.
    ``slack``: commanded tendons (indices) that went slack because the posture their
    displacement implies would need them to push; ``displacement_m`` gives their motor position.
    """

    before: RobotState
    unlocked: RobotState
    driven: RobotState
    after: RobotState
    unlock: tuple[int, ...]
    displacement_m: FloatArray
    snap_rad: FloatArray
    slack: tuple[int, ...] = ()
    relaxed: RobotState | None = None
    """the state the joints unlocked from when the step relaxed tendons first (``before``
    with the relaxed tendons at zero tension, :func:`relax`); None: no relaxation."""
    relax: tuple[int, ...] = ()
    """the tendons (0-based) the step paid out before its unlocks (:func:`relax`)."""

    @property
    def unlock_state(self) -> RobotState:
        """The state the joints unlock from: ``relaxed`` if the step relaxed, else ``before``."""
        return self.relaxed if self.relaxed is not None else self.before

    @property
    def moved(self) -> NDArray[np.bool_]:
        return np.abs(self.after.theta_rad - self.before.theta_rad) > 1e-12


def parse_unlock(robot: Robot, unlock: Sequence[int]) -> NDArray[np.int64]:
    """Validate 0-based joint indices to unlock."""
    idx = np.asarray(sorted(set(int(i) for i in unlock)), dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= robot.n_joints):
        raise CommandError(
            f"unlock: joint {int(idx.max()) + 1} does not exist; valid joints are 1..{robot.n_joints}"
        )
    return idx


def snap(robot: Robot, state: RobotState, unlock: Sequence[int]) -> RobotState:
    """Unlock ``unlock`` (0-based): each joint moves at once to its free equilibrium under the
    tensions the tendons hold (docs/model.md#snap). Returns the state with those joints free."""
    idx = parse_unlock(robot, unlock)
    theta = state.theta_rad.copy()
    locked = state.locked.copy()
    locked[idx] = False
    for g in (0, 1):
        joints = idx[robot.axis_index[idx] == g]
        if joints.size == 0:
            continue
        theta[joints] = free_angle_under_tension(robot, g, state.tension_n, joints=joints)
    # Already-free joints of a group share the new angle (same equilibrium).
    return state.replace(theta_rad=theta, locked=locked)


def relax_tendons(robot: Robot, state: RobotState, groups: Sequence[int]) -> tuple[int, ...]:
    """The tendons (0-based, sorted) that relaxing ``groups`` pays out: those of each group
    that hold tension in ``state`` (the pulling one; its antagonist is slack already)."""
    out: list[int] = []
    for g in sorted(set(int(v) for v in groups)):
        if g not in (0, 1):
            raise CommandError(f"relax: group {g!r}; valid groups are 0 (x) and 1 (y)")
        out.extend(int(k) for k in np.flatnonzero(TENDON_GROUP == g) if state.tension_n[k] > 0)
    return tuple(out)


def relax(robot: Robot, state: RobotState, groups: Sequence[int]) -> RobotState:
    """Pay out the tendons of ``groups`` (0 = x, 1 = y) with every joint locked
    (docs/model.md#relaxing-before-an-unlock): nothing moves, and on inextensible tendons any
    pay-out leaves the tendon slack, so the state holds zero tension on them. A joint then
    unlocked in that group snaps to its spring's rest (0°, less the other group's on-axis
    pull) instead of the equilibrium under the held tension. Refused with free joints."""
    if not bool(np.all(state.locked)):
        free = [int(j) + 1 for j in np.flatnonzero(~state.locked)]
        raise CommandError(
            f"relax: joints {free} are free; tendons are relaxed with every joint locked"
        )
    tendons = relax_tendons(robot, state, groups)
    t = state.tension_n.copy()
    t[list(tendons)] = 0.0
    return state.replace(tension_n=t)


def step(
    robot: Robot,
    state: RobotState,
    unlock: Sequence[int],
    *,
    displacement_m: Mapping[int, float] | None = None,
    angle_rad: Mapping[int, float] | None = None,
    relative: bool = False,
    relock: bool = True,
    relax_groups: Sequence[int] = (),
) -> StepResult:
    """One ideal time-phased step.

    unlock: 0-based joints to unlock (others keep their lock state).
    displacement_m: tendon index (0..3) -> target displacement Δ (from straight, or from
    the post-snap posture when ``relative``); at most one tendon per axis group.
    angle_rad: group (0 = x, 1 = y) -> commanded common free angle.
    relax_groups: groups (0 = x, 1 = y) whose tendons are paid out before the unlocks
    (:func:`relax`); each must have joints unlocked in the step and be commanded (the drive
    takes the slack up again).
    """
    displacement_m = dict(displacement_m or {})
    angle_rad = dict(angle_rad or {})
    if displacement_m:
        _one_tendon_set(robot, "tendon displacements")
    relaxed: RobotState | None = None
    relaxed_tendons: tuple[int, ...] = ()
    if relax_groups:
        idx_u = parse_unlock(robot, unlock)
        commanded = set(angle_rad) | {int(TENDON_GROUP[k]) for k in displacement_m}
        for g in sorted(set(int(v) for v in relax_groups)):
            if g not in (0, 1):
                raise CommandError(f"relax: group {g!r}; valid groups are 0 (x) and 1 (y)")
            if not np.any(robot.axis_index[idx_u] == g):
                raise CommandError(
                    f"relax: the {GROUP_NAMES[g]}-group has no joint unlocked in this step; "
                    "relax only a group whose joints unlock"
                )
            if g not in commanded:
                raise CommandError(
                    f"relax: the {GROUP_NAMES[g]}-group is not commanded; a relaxed group needs "
                    "a drive to take its slack up"
                )
        relaxed_tendons = relax_tendons(robot, state, relax_groups)
        relaxed = relax(robot, state, relax_groups)
    unlocked = snap(robot, relaxed if relaxed is not None else state, unlock)
    free = unlocked.free
    theta = unlocked.theta_rad.copy()
    d_now = displacements(robot, theta)
    targets: dict[int, tuple[int, float]] = {}
    for k, delta in displacement_m.items():
        g = int(TENDON_GROUP[k])
        if g in targets or g in angle_rad:
            raise CommandError(
                f"{TENDON_NAMES[k]}: the {GROUP_NAMES[g]}-group is already commanded; command one "
                "tendon (or one angle) per group — t1/t2 and t3/t4 are antagonistic pairs"
            )
        if robot.groups[g].size == 0:
            raise CommandError(
                f"{TENDON_NAMES[k]} bends {GROUP_NAMES[g]}-joints; {robot.name} has none "
                f"(axes {''.join(robot.axis_names)})"
            )
        targets[g] = (k, float(delta) + (float(d_now[k]) if relative else 0.0))
    for g, ang in angle_rad.items():
        if robot.groups[g].size == 0:
            raise CommandError(
                f"angle {GROUP_NAMES[g]}: {robot.name} has no {GROUP_NAMES[g]}-joints "
                f"(axes {''.join(robot.axis_names)})"
            )
        idx = robot.groups[g][free[robot.groups[g]]]
        if idx.size == 0:
            raise CommandError(f"angle: no free {GROUP_NAMES[g]}-joint to bend (unlock one first)")
        theta[idx] = float(ang)
        check_limits(robot, theta, what="commanded angle")
    # Groups with free joints but no command hold the displacement of their tight tendon.
    for g in (0, 1):
        if g in targets or g in angle_rad:
            continue
        idx = robot.groups[g][free[robot.groups[g]]]
        if idx.size == 0:
            continue
        pair = (0, 1) if g == 0 else (3, 2)
        tight = [k for k in pair if unlocked.tension_n[k] > 0]
        if tight and (targets or angle_rad):
            targets[g] = (tight[0], float(d_now[tight[0]]))
    # A tendon can only pull its own side (t1, t4 toward θ < 0; t2, t3 toward θ > 0). A
    # commanded displacement whose posture would need the tendon to push leaves it slack: its
    # group rests at the free equilibrium with that pair unloaded (θ = 0), and the others are
    # solved again without it. Reported in ``StepResult.slack``, never dropped silently.
    slack: dict[int, float] = {}
    while targets:
        solved = solve_group_angles(robot, theta, free, targets)
        pushing = [g for g, (k, _) in targets.items() if _needs_push(robot, free, g, k, solved)]
        if not pushing:
            theta = solved
            break
        for g in pushing:
            k, delta = targets.pop(g)
            slack[k] = delta
            theta[robot.groups[g][free[robot.groups[g]]]] = 0.0
    tension = holding_tensions(robot, theta, free, unlocked.tension_n)
    d_after = displacements(robot, theta)
    for k, delta in slack.items():
        tension[k] = 0.0
        d_after[k] = delta  # the motor's position; the slack tendon's path is shorter
    change = d_after - displacements(robot, state.theta_rad)
    sign = np.where(change > 1e-15, 1, np.where(change < -1e-15, -1, state.motion_sign)).astype(
        np.int8
    )
    driven = unlocked.replace(theta_rad=theta, tension_n=tension, motion_sign=sign)
    after = (
        driven.replace(
            locked=driven.locked | np.isin(np.arange(robot.n_joints), parse_unlock(robot, unlock))
        )
        if relock
        else driven
    )
    return StepResult(
        before=state,
        unlocked=unlocked,
        driven=driven,
        after=after,
        unlock=tuple(int(i) for i in parse_unlock(robot, unlock)),
        displacement_m=d_after,
        snap_rad=unlocked.theta_rad - state.theta_rad,
        slack=tuple(sorted(slack)),
        relaxed=relaxed,
        relax=relaxed_tendons,
    )


def _needs_push(robot: Robot, free: NDArray[np.bool_], g: int, k: int, theta: FloatArray) -> bool:
    """True if tendon ``k`` would have to push to hold group ``g``'s free joints at ``theta``."""
    idx = robot.groups[g][free[robot.groups[g]]]
    side = -1.0 if k in (0, 3) else 1.0  # t1/t4 pull toward θ < 0, t2/t3 toward θ > 0
    return bool(idx.size) and float(theta[idx[0]]) * side < -1e-12


def _one_tendon_set(robot: Robot, what: str) -> None:
    """The ideal model drives the one set t1..t4 (docs/model.md#holes); a robot with ``tendon_sets`` has
    other tendons (docs/coupling.md)."""
    if robot.has_tendon_sets:
        raise CommandError(
            f"{what} of t1..t4: {robot.name} has a tendon set per segment (tendon_sets; "
            "tendons s1.t1, s2.t1, ...), not one set t1..t4: use "
            "rtrkit.model.routed_statics.solve_routed or `rtr coupling`"
        )


def force_control_angles(robot: Robot, state: RobotState, tension_n: ArrayLike) -> FloatArray:
    """Ideal force control: free joints take the group equilibrium for tensions (4,);
    locked joints keep their angles. Returns (n,) angles (Table II)."""
    _one_tendon_set(robot, "tensions")
    theta = state.theta_rad.copy()
    for g in (0, 1):
        idx = robot.groups[g][state.free[robot.groups[g]]]
        if idx.size:
            theta[idx] = free_angle_under_tension(robot, g, tension_n, joints=idx)
    return theta


def tension_for_angle(robot: Robot, g: int, theta_rad: float) -> tuple[int, float]:
    """The pulling tendon and its tension that hold a free joint of group ``g`` at θ
    (other tendons slack). Returns (tendon index, tension N)."""
    n = robot.n_joints
    free = np.zeros(n, dtype=bool)
    free[robot.groups[g]] = True
    theta = np.zeros(n)
    theta[robot.groups[g]] = theta_rad
    t = holding_tensions(robot, theta, free, np.zeros(4))
    k = int(np.argmax(t))
    return k, float(t[k])
