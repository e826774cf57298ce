"""Lock-failure analysis: where the robot goes if one lock slips during a step.

The paper's safety argument names the worst case of an RTR: a lock that fails lets its
joint move although the plan holds it. For every step of a plan and every joint that
stays locked through the step (not in its unlock set), this module asks what happens if
that single lock lets go at three instants of the step — *before* the unlocks (the
posture and tensions the step starts from), *after the unlocks* (the snapped posture, the
held tensions, the step's own joints free) and *after* the step (the final posture, the
holding tensions, everything else locked again):

* the slipped posture: the joint free under the tensions held at that instant, with the
  other joints as they are at that instant (locked ones rigid, free ones free), by the
  statics (:func:`rtrkit.model.statics.solve`, force control, the robot's friction
  coefficient and the tendons' motion signs of that instant);
* the tip displacement from the instant's posture (base frame, m);
* the clearance (:func:`slip_clearance`): the straight joint-space motion from the
  instant's posture to the slipped one (the slip path, both ends included) is certified
  like a step, with the planner's sampling
  (:func:`~rtrkit.planning.collision.certify_segment`: ``certified_clear``), and its
  ``min_clearance_m`` is the least clearance along the whole path, found by a Lipschitz
  branch and bound to :data:`SLIP_CLEARANCE_TOL_M` (the figure of an actual posture of the
  path, at most that much above the path's true minimum). The certifier's own figure is
  not that: it is the least clearance of the cell centres it happened to evaluate (never
  the path's ends), and where it finds a collision, that of the first colliding cell.

The worst failure of a step is the one of least clearance (ties: largest tip
displacement); a step is *lock-failure safe* when every single-lock failure stays
collision-free.

**In the planner** (``planner: {lock_failure: avoid}``): an edge of the search is kept only
when its single-lock failures at the start and at the end of the step (and after its
unlocks) stay collision-free, by the planner's own ideal model (a slipping joint snaps like
an unlocked one: the free angle of its group under the held tensions,
:func:`rtrkit.model.ideal.free_angle_under_tension`, or its stop), which agrees with the
statics at μ = 0. If no plan meets that, the planner falls back to the plan without it
and says so in the plan's notes.

Failures *during* the drive (tensions in transit) are not analysed; nor are two locks
failing at once.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import ConvergenceError, JointLimitError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import (
    Capsule,
    Circle,
    CollisionModel,
    Contact,
    Sphere,
    certify_boxes,
    certify_segment,
    motion_bound_m,
)

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan

FloatArray = NDArray[np.float64]
INSTANTS = ("before", "after_unlock", "after")
SLIP_CLEARANCE_TOL_M = 1e-6
"""m: :func:`slip_clearance`'s least clearance is within this of the slip path's minimum."""
SLIP_CLEARANCE_MAX_EVALUATIONS = 400_000
"""Postures :func:`slip_clearance` may evaluate before it stops refining (then its
``tolerance_m`` says how close the figure is)."""


@dataclasses.dataclass(frozen=True)
class SlipClearance:
    """The clearance of one slip path (:func:`slip_clearance`).

    ``min_clearance_m``: the clearance of ``theta_rad``, a posture of the path at slip
    fraction ``fraction`` (0 = the instant's posture, 1 = the slipped one); the path's true
    minimum lies in ``[min_clearance_m - tolerance_m, min_clearance_m]``. ``certified_clear``:
    the certifier's verdict (every posture of the path clear, with the planner's margin).
    ``contact``: the closest link–obstacle pair at ``theta_rad``. ``evaluations``: postures
    evaluated (the certification's and the search's).
    """

    min_clearance_m: float
    fraction: float
    theta_rad: FloatArray
    tolerance_m: float
    certified_clear: bool
    contact: Contact | None
    evaluations: int


def link_motion_bounds_m(robot: Robot, dtheta_rad: FloatArray) -> FloatArray:
    """(n + 1,) bound on how far any point of each link (0 = base link, k = link k, n = the
    distal link) moves along a straight joint-space move of ``dtheta_rad`` (n,):
    ``L_k = Σ_{j < k} |Δθ_j| r_jk`` over the joints proximal to it (0-based j; joint j turns
    about its centre-line point, :func:`~rtrkit.planning.collision.backbone_points`), with
    ``r_jk`` the chain length from joint j to the far end of link k (``(k - j)`` pitches, the
    distal link's ``(n - 1 - j)`` pitches plus the tip offset)."""
    n = robot.n_joints
    dt = np.abs(np.asarray(dtheta_rad, dtype=float))
    out = np.zeros(n + 1)
    for k in range(1, n + 1):
        j = np.arange(k)
        reach = (
            (k - j) * robot.pitch_m if k < n else (n - 1 - j) * robot.pitch_m + robot.tip_offset_m
        )
        out[k] = float(dt[:k] @ reach)
    return out


def clearance_floor_m(model: CollisionModel) -> float:
    """The least clearance any posture can have among ``model``'s obstacles (m): a link's
    distance to a box or polygon is 0 once inside it, so ``-link_radius_m``; to a disc, ball
    or capsule it is the distance to its centre (line) less its radius, so down to
    ``-(link_radius_m + radius_m)``."""
    radii = [o.radius_m for o in model.obstacles if isinstance(o, Circle | Sphere | Capsule)]
    return -model.link_radius_m - max(radii, default=0.0)


def slip_clearance(
    model: CollisionModel,
    theta_from_rad: FloatArray,
    theta_to_rad: FloatArray,
    spacing_m: float,
    *,
    tol_m: float = SLIP_CLEARANCE_TOL_M,
    max_evaluations: int = SLIP_CLEARANCE_MAX_EVALUATIONS,
) -> SlipClearance:
    """Certify the straight joint-space slip from ``theta_from_rad`` to ``theta_to_rad``
    (n,) with resolution ``spacing_m`` (as a step's drive is certified) and find its least
    clearance to ``tol_m``.

    Along the path ``θ(u) = a + u (b - a)``, ``u ∈ [0, 1]``, no point of link k moves
    faster than ``L_k`` (:func:`link_motion_bounds_m`) and a link's clearance is 1-Lipschitz
    in its points, so on an interval of half-width ``h`` around ``c`` the clearance is at
    least ``min_k (f_k(c) - L_k h)`` (``f_k``: link k's clearance), and never below
    :func:`clearance_floor_m`. The search starts from
    both ends and samples ``spacing_m`` apart in point motion (``Σ_j |b_j - a_j| R_j``,
    :func:`~rtrkit.planning.collision.motion_bound_m`), keeps the least clearance seen
    (``best``), and halves every interval whose bound could still be below
    ``best - tol_m``; it ends when none is left (or after ``max_evaluations``, then with a
    wider ``tolerance_m``).
    """
    a = np.asarray(theta_from_rad, dtype=float)
    b = np.asarray(theta_to_rad, dtype=float)
    chk = certify_segment(model, a, b, spacing_m, want_contact=False)
    best, best_u, tolerance, evaluations = least_clearance_along(
        model, a, b, spacing_m, tol_m=tol_m, max_evaluations=max_evaluations
    )
    theta = a + best_u * (b - a)
    return SlipClearance(
        min_clearance_m=best,
        fraction=best_u,
        theta_rad=theta,
        tolerance_m=tolerance,
        certified_clear=bool(chk.clear) and best > 0.0,
        contact=model.contact(theta),
        evaluations=evaluations + chk.samples,
    )


def least_clearance_along(
    model: CollisionModel,
    theta_from_rad: FloatArray,
    theta_to_rad: FloatArray,
    spacing_m: float,
    *,
    tol_m: float = SLIP_CLEARANCE_TOL_M,
    max_evaluations: int = SLIP_CLEARANCE_MAX_EVALUATIONS,
) -> tuple[float, float, float, int]:
    """The least clearance along the straight joint-space move from ``theta_from_rad`` to
    ``theta_to_rad`` (n,), both ends included, by the branch and bound of
    :func:`slip_clearance`: ``(best, u, tolerance_m, evaluations)``, ``best`` the clearance
    of the posture at fraction ``u`` of the move and the move's true minimum in
    ``[best - tolerance_m, best]`` (``tolerance_m`` is ``tol_m`` unless ``max_evaluations``
    stopped the refining first)."""
    a = np.asarray(theta_from_rad, dtype=float)
    b = np.asarray(theta_to_rad, dtype=float)
    d = b - a
    lip = float(motion_bound_m(model, d))
    lip_link = link_motion_bounds_m(model.robot, d)
    floor = clearance_floor_m(model)
    ends = model.min_clearance(np.stack([a, b]))
    evaluations = 2
    if ends[0] <= ends[1]:
        best, best_u = float(ends[0]), 0.0
    else:
        best, best_u = float(ends[1]), 1.0
    tolerance = 0.0
    if lip > 0.0 and np.isfinite(best):
        count = max(1, math.ceil(lip / spacing_m))
        half = 0.5 / count
        centre = (np.arange(count) + 0.5) / count
        while centre.size:
            fk = model.link_clearances(a + centre[:, None] * d)  # (c, links)
            f = fk.min(axis=1)
            # A path that reaches the clearance floor needs no more refining.
            lower = np.maximum((fk - lip_link * half).min(axis=1), floor)
            evaluations += centre.size
            i = int(np.argmin(f))
            if f[i] < best:
                best, best_u = float(f[i]), float(centre[i])
            open_ = lower < best - tol_m
            centre = centre[open_]
            if not centre.size:
                tolerance = tol_m
                break
            if evaluations + 2 * centre.size > max_evaluations:
                tolerance = best - float(np.min(lower[open_]))
                break
            half *= 0.5
            centre = np.concatenate([centre - half, centre + half])
    return best, best_u, max(tolerance, 0.0), evaluations


@dataclasses.dataclass(frozen=True)
class StepClearance:
    """The least clearance of a step's motion (:func:`step_clearance`).

    ``lower_bound_m``: no posture of the motion has less (``min_clearance_m - tolerance_m``);
    ``min_clearance_m``: the clearance of ``theta_rad``, a posture of the motion, on
    ``segment`` (``"snap J3"``, ``"snap J1 after J3"``, ``"drive"``); ``segments``: the
    straight moves examined; ``evaluations``: postures evaluated."""

    lower_bound_m: float
    min_clearance_m: float
    tolerance_m: float
    theta_rad: FloatArray
    segment: str
    segments: int
    evaluations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "lower_bound_m": self.lower_bound_m,
            "min_clearance_m": self.min_clearance_m,
            "tolerance_m": self.tolerance_m,
            "theta_deg": [math.degrees(float(v)) for v in self.theta_rad],
            "segment": self.segment,
            "segments": self.segments,
            "evaluations": self.evaluations,
        }


def step_clearance(
    model: CollisionModel,
    theta_before_rad: FloatArray,
    theta_snapped_rad: FloatArray,
    theta_after_rad: FloatArray,
    spacing_m: float,
    *,
    tol_m: float = SLIP_CLEARANCE_TOL_M,
) -> StepClearance:
    """The least clearance along the whole motion of a step, a true lower bound
    (:class:`StepClearance`): the snap in every unlocking order — the joints whose angle
    changes at unlock move one at a time, each straight from its angle to the snapped one,
    which is every edge of the box they span (the paths the quasi-static certificate of
    :func:`rtrkit.planning.certify.certify_step` covers) — then the drive, straight from
    the snapped posture to the final one; both ends of every move included. Each move by
    :func:`least_clearance_along`. The certificate's own ``min_clearance_m`` is not that:
    it is the least clearance of the sample cells it evaluated, and can lie above the
    motion's minimum (issue 22)."""
    before = np.asarray(theta_before_rad, dtype=float)
    snapped = np.asarray(theta_snapped_rad, dtype=float)
    after = np.asarray(theta_after_rad, dtype=float)
    snapping = [int(j) for j in np.flatnonzero(np.abs(snapped - before) > 1e-12)]
    moves: list[tuple[str, FloatArray, FloatArray]] = []
    for bits in itertools.product((0, 1), repeat=len(snapping)):
        base = before.copy()
        done = [j for b, j in zip(bits, snapping, strict=True) if b]
        base[done] = snapped[done]
        for j in snapping:
            if j in done:
                continue
            end = base.copy()
            end[j] = snapped[j]
            after_txt = f" after {','.join(f'J{k + 1}' for k in done)}" if done else ""
            moves.append((f"snap J{j + 1}{after_txt}", base, end))
    moves.append(("drive", snapped, after))
    best = (math.inf, 0.0, before, "drive")
    evaluations = 0
    for name, a, b in moves:
        c, u, tol, ev = least_clearance_along(model, a, b, spacing_m, tol_m=tol_m)
        evaluations += ev
        if c - tol < best[0] - best[1] or (not math.isfinite(best[0])):
            best = (c, tol, a + u * (b - a), name)
    c, tol, theta, name = best
    return StepClearance(
        lower_bound_m=c - tol,
        min_clearance_m=c,
        tolerance_m=tol,
        theta_rad=theta,
        segment=name,
        segments=len(moves),
        evaluations=evaluations,
    )


def slip_statics(
    robot: Robot,
    theta_rad: FloatArray,
    locked: NDArray[np.bool_],
    joint: int,
    tension_n: FloatArray,
    *,
    motion_sign: Any = None,
    mu: float | None = None,
    tol: float = 1e-13,
) -> Any:
    """The statics of ``theta_rad`` (n,) with ``locked`` (n,) joints rigid, except ``joint``
    (0-based) which comes free, under ``tension_n`` (4,). Returns the StaticsResult (its
    ``converged`` says whether the solve met ``tol``)."""
    from rtrkit.model import statics

    lk = np.asarray(locked, dtype=bool).copy()
    lk[joint] = False
    try:
        return statics.solve(
            robot,
            lk,
            theta_rad,
            tension_n=tension_n,
            motion_sign=motion_sign,
            mu=robot.mu if mu is None else mu,
            theta_init_rad=theta_rad,
            tol=tol,
        )
    except ConvergenceError as exc:
        return exc.best


def _instants(plan: Plan, i: int) -> list[tuple[str, FloatArray, NDArray[np.bool_], Any, Any]]:
    """(name, posture, locked mask, tensions, motion signs) of the three instants of step i."""
    st = plan.steps[i]
    n = plan.scenario.robot.n_joints
    moving = np.zeros(n, dtype=bool)
    moving[list(st.lock)] = True
    return [
        (
            "before",
            st.before.theta_rad,
            st.before.locked,
            st.before.tension_n,
            st.before.motion_sign,
        ),
        (
            "after_unlock",
            st.snapped.theta_rad,
            ~moving,
            st.unlock_state.tension_n,  # a relaxed tendon is slack while the joints are free
            st.before.motion_sign,
        ),
        ("after", st.after.theta_rad, st.after.locked, st.after.tension_n, st.after.motion_sign),
    ]


def analyse(plan: Plan, *, mu: float | None = None) -> dict[str, Any]:
    """Every single-lock failure of every step (see the module docstring), as a dict:
    ``steps`` (per step: ``failures``, ``worst``, ``collision_free``), ``unsafe_steps``."""
    sc = plan.scenario
    rb = sc.robot
    model = sc.model
    spacing = sc.planner.sample_spacing
    out_steps: list[dict[str, Any]] = []
    for i, st in enumerate(plan.steps):
        held_locked = [j for j in range(rb.n_joints) if j not in st.lock]
        fails: list[dict[str, Any]] = []
        for name, theta, locked, tension, sign in _instants(plan, i):
            tip0 = tip_pose_batch(rb, theta, backend="numpy")[0]
            for j in held_locked:
                if not locked[j]:
                    continue  # free already at this instant (a free start joint)
                res = slip_statics(rb, theta, locked, j, tension, motion_sign=sign, mu=mu)
                th = np.asarray(res.theta_rad, dtype=float)
                chk = slip_clearance(model, theta, th, spacing)
                tip = tip_pose_batch(rb, th, backend="numpy")[0]
                rec: dict[str, Any] = {
                    "joint": j + 1,
                    "instant": name,
                    "theta_from_deg": float(math.degrees(theta[j])),
                    "theta_deg": [float(v) for v in np.degrees(th)],
                    "slip_deg": float(math.degrees(th[j] - theta[j])),
                    "tip_displacement_m": float(np.linalg.norm(tip - tip0)),
                    "min_clearance_m": chk.min_clearance_m,
                    "min_clearance_at": chk.fraction,
                    "certified_clear": chk.certified_clear,
                    "at_stop": [int(s) for s in res.at_stop],
                    "converged": bool(res.converged),
                }
                if chk.contact is not None and not chk.certified_clear:
                    rec["contact"] = {
                        "link": chk.contact.link,
                        "obstacle": chk.contact.obstacle_name,
                    }
                fails.append(rec)
        worst = (
            min(fails, key=lambda f: (f["min_clearance_m"], -f["tip_displacement_m"]))
            if fails
            else None
        )
        out_steps.append(
            {
                "step": i + 1,
                "locked_joints": [j + 1 for j in held_locked],
                "failures": fails,
                "worst": worst,
                "collision_free": all(f["certified_clear"] for f in fails),
                "max_tip_displacement_m": max(
                    (f["tip_displacement_m"] for f in fails), default=0.0
                ),
            }
        )
    return {
        "model": "one lock slips at a time (before the unlocks, after them, after the step); "
        "the joint comes free under the tensions held then (statics, force control, robot mu); "
        "clearance certified along the straight joint-space slip (certified_clear False: "
        "a collision, or closer than half the sample spacing); min_clearance_m is the least "
        f"clearance along the whole slip, both ends included, to {SLIP_CLEARANCE_TOL_M:g} m "
        "(min_clearance_at: where, as the fraction of the slip, 0 = the instant's posture)",
        "mu": rb.mu if mu is None else float(mu),
        "steps": out_steps,
        "unsafe_steps": [s["step"] for s in out_steps if not s["collision_free"]],
        "max_tip_displacement_m": max(
            (s["max_tip_displacement_m"] for s in out_steps), default=0.0
        ),
    }


def with_lock_failure(plan: Plan, *, mu: float | None = None) -> Plan:
    """``plan`` with ``safety`` filled in (:func:`analyse`); infeasible plans unchanged."""
    if not plan.feasible:
        return plan
    return dataclasses.replace(plan, safety=analyse(plan, mu=mu))


# ---- the planner's ideal check ------------------------------------------------------------


def ideal_slip_angle(robot: Robot, joint: int, tension_n: FloatArray) -> float:
    """The ideal model's angle (rad) of ``joint`` (0-based) when it comes free under the
    tensions (4,): its group's free angle, or the stop beyond which that lies."""
    g = int(robot.axis_index[joint])
    try:
        return ideal.free_angle_under_tension(robot, g, tension_n, joints=[joint])
    except JointLimitError as exc:
        return math.radians(exc.theta_deg[0])


def ideal_failsafe(
    model: CollisionModel,
    theta_rad: FloatArray,
    locked: NDArray[np.bool_],
    tension_n: FloatArray,
    spacing_m: float,
) -> bool:
    """True when every single-lock failure of the locked joints of ``theta_rad`` (n,) under
    ``tension_n`` (4,) stays collision-free (ideal model; one certified batch)."""
    rb = model.robot
    js = np.flatnonzero(np.asarray(locked, dtype=bool))
    if js.size == 0:
        return True
    n = rb.n_joints
    dirs = np.zeros((js.size, 1, n))
    for r, j in enumerate(js):
        dirs[r, 0, j] = ideal_slip_angle(rb, int(j), tension_n) - theta_rad[j]
    keep = np.abs(dirs[:, 0, :]).sum(axis=1) > 1e-12
    if not keep.any():
        return True
    base = np.repeat(np.asarray(theta_rad, dtype=float)[None], int(keep.sum()), axis=0)
    chk = certify_boxes(model, base, dirs[keep], spacing_m, want_contact=False)
    return bool(chk.clear)


def edge_failsafe(model: CollisionModel, parent: Any, node: Any, spacing_m: float) -> bool:
    """The planner's check of one search edge (``planner: {lock_failure: avoid}``): every
    joint locked through the step may slip before the unlocks, after them or after the
    step without a collision (ideal model)."""
    n = model.robot.n_joints
    held = np.ones(n, dtype=bool)
    held[list(node.moving)] = False
    return (
        ideal_failsafe(model, parent.theta, held, parent.tension, spacing_m)
        and ideal_failsafe(model, node.snapped, held, parent.tension, spacing_m)
        and ideal_failsafe(model, node.theta, held, node.tension, spacing_m)
    )


def plan_ignoring_lock_failure(
    scenario: Any, reason: str, plan: Callable[..., Plan], *, statics: bool = True
) -> Plan:
    """The fallback of ``lock_failure: avoid``: plan (with the planner's ``plan``) without
    the constraint, analyse the plan's lock failures, and say in its notes that no
    fail-safe plan was found."""
    relaxed = dataclasses.replace(
        scenario, planner=scenario.planner.model_copy(update={"lock_failure": "ignore"})
    )
    result = plan(relaxed, statics=statics)
    result = dataclasses.replace(
        with_lock_failure(result),
        scenario=scenario,
        notes=(
            *result.notes,
            "lock_failure: avoid found no plan whose single-lock failures all stay "
            f"collision-free ({reason}); this plan ignores lock failure (see lock_failure)",
        ),
    )
    return result
