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
* the clearance: the straight joint-space motion from the instant's posture to the
  slipped one certified with the planner's sampling (:func:`~rtrkit.planning.collision.certify_segment`).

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
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.errors import ConvergenceError, JointLimitError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import CollisionModel, certify_boxes, certify_segment

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan

FloatArray = NDArray[np.float64]
INSTANTS = ("before", "after_unlock", "after")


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
        ("after_unlock", st.snapped.theta_rad, ~moving, st.before.tension_n, st.before.motion_sign),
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
                chk = certify_segment(model, theta, th, spacing, want_contact=True)
                tip = tip_pose_batch(rb, th, backend="numpy")[0]
                rec: dict[str, Any] = {
                    "joint": j + 1,
                    "instant": name,
                    "theta_from_deg": float(math.degrees(theta[j])),
                    "theta_deg": [float(v) for v in np.degrees(th)],
                    "slip_deg": float(math.degrees(th[j] - theta[j])),
                    "tip_displacement_m": float(np.linalg.norm(tip - tip0)),
                    "min_clearance_m": float(chk.min_clearance_m),
                    "certified_clear": bool(chk.clear),
                    "at_stop": [int(s) for s in res.at_stop],
                    "converged": bool(res.converged),
                }
                if chk.contact is not None and not chk.clear:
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
        "a collision, or closer than half the sample spacing)",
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
