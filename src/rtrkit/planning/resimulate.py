"""Re-simulation of a plan with the statics (capstan friction): predicted deviation per step.

Each step of the ideal plan is run through :func:`rtrkit.model.statics.solve` with the friction
coefficient of the robot file, open loop (each step starts from the *predicted* posture of
the previous one, as the pack would run the same motor program):

* **unlock**: the unlocked joints come free under the tensions the tendons hold (force
  control at the ideal holding tensions) — the predicted snap;
* **drive**: for every group the step bends, its pulling tendon (the one that holds the
  commanded angle: t2/t1 for x-joints bent +/−, t3/t4 for y-joints) is displacement
  controlled to the ideal displacement, moved in ``DRIVE_SAMPLES`` equal increments from
  its value after the snap (``motion_sign`` of the step: +1 pulled in, −1 paid out); the
  antagonist stays slack, the other group's tendons keep their held tensions;
* **lock**: the joints lock where the statics puts them.

Every predicted posture (after the snap, along the drive, at the lock) is checked against
the obstacles; a step is flagged when one of them collides. The deviation is the
predicted angle minus the ideal one after each step; the tip deviation its distance.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import ConvergenceError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import TENDON_NAMES

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan, PlanStep
    from rtrkit.planning.scenario import Scenario

DRIVE_SAMPLES = 6
PULL = {0: (0, 1), 1: (3, 2)}  # group -> (tendon pulled for θ < 0, tendon pulled for θ > 0)


def _solve(statics: Any, robot: Any, **kw: Any) -> tuple[Any, bool, str]:
    try:
        res = statics.solve(robot, **kw)
        return res, True, ""
    except ConvergenceError as exc:
        return exc.best, False, str(exc)


def _resimulate_step(
    statics: Any,
    sc: Scenario,
    step: PlanStep,
    i: int,
    theta: NDArray[np.float64],
    mu: float,
    loads: dict[str, Any],
) -> tuple[dict[str, Any], NDArray[np.float64], bool]:
    """Step ``i`` (1-based) from the locked posture ``theta`` (n,): its record, the
    predicted posture after it and whether every solve converged. ``mu``: the friction
    coefficient; ``loads``: gravity keywords for the statics."""
    rb = sc.robot
    n = rb.n_joints
    moving = np.zeros(n, dtype=bool)
    moving[list(step.lock)] = True
    locked = ~moving
    held = step.unlock_state.tension_n.copy()  # the tensions the unlocks feel (relaxed ones slack)
    sign = step.after.motion_sign
    notes: list[str] = []
    # unlock: force control at the held tensions
    snap, ok_snap, msg = _solve(
        statics,
        rb,
        locked=locked,
        theta_lock_rad=theta,
        tension_n=held,
        motion_sign=step.before.motion_sign,
        mu=mu,
        theta_init_rad=np.where(moving, step.snapped.theta_rad, theta),
        **loads,
    )
    if not ok_snap:
        notes.append(f"unlock: {msg}")
    postures = [np.asarray(snap.theta_rad)]
    # drive: displacement control of each bent group's pulling tendon
    driven: dict[int, tuple[float, float]] = {}
    for g, a in step.angle_rad.items():
        js = [j for j in step.lock if int(rb.axis_index[j]) == g]
        ref = a if abs(a) > 1e-12 else float(step.snapped.theta_rad[js[0]])
        if abs(ref) < 1e-12:
            continue
        k = PULL[g][1] if ref > 0 else PULL[g][0]
        driven[k] = (float(step.displacement_from_m[k]), float(step.displacement_m[k]))
    tension = held.copy()
    for g in step.angle_rad:
        tension[list(PULL[g])] = 0.0
    cur = np.asarray(snap.theta_rad)
    final = snap
    ok_drive = True
    for s in np.linspace(0.0, 1.0, DRIVE_SAMPLES + 1)[1:]:
        disp = {k: d0 + s * (d1 - d0) for k, (d0, d1) in driven.items()}
        kw = dict(
            locked=locked,
            theta_lock_rad=theta,
            tension_n=tension,
            displacement_m=disp or None,
            motion_sign=sign,
            mu=mu,
            **loads,
        )
        res, ok, msg = _solve(statics, rb, theta_init_rad=np.where(moving, cur, theta), **kw)
        if not ok:
            # Newton from the last sample can overshoot onto a stop the answer is just short
            # of (the stop then leaves the driven tendon nothing to move: singular); start
            # again from the ideal posture of this sample (the certified drive's, group
            # angles linear), which the frictionless answer equals
            guess = step.snapped.theta_rad + s * (step.after.theta_rad - step.snapped.theta_rad)
            res2, ok2, msg2 = _solve(
                statics, rb, theta_init_rad=np.where(moving, guess, theta), **kw
            )
            if ok2:
                res, ok, msg = res2, ok2, msg2
        if not ok:
            ok_drive = False
            notes.append(f"drive at {s:.2f}: {msg}")
        cur = np.asarray(res.theta_rad)
        postures.append(cur)
        final = res
    pred = np.asarray(final.theta_rad)
    clear = sc.model.min_clearance(np.stack(postures))
    worst = int(np.argmin(clear))
    ideal_after = step.after.theta_rad
    dev = pred - ideal_after
    tip_pred = tip_pose_batch(rb, pred)[0]
    tip_ideal = tip_pose_batch(rb, ideal_after)[0]
    converged = ok_snap and ok_drive
    rec: dict[str, Any] = {
        "step": i,
        "theta_after_unlock_deg": [float(v) for v in np.degrees(postures[0])],
        "theta_deg": [float(v) for v in np.degrees(pred)],
        "ideal_theta_deg": [float(v) for v in np.degrees(ideal_after)],
        "deviation_deg": [float(v) for v in np.degrees(dev)],
        "max_deviation_deg": float(np.degrees(np.abs(dev).max())),
        "tip_deviation_m": float(np.linalg.norm(tip_pred - tip_ideal)),
        "min_clearance_m": float(clear[worst]),
        "collides": bool(clear[worst] <= 0.0),
        "driven_tendons": {
            TENDON_NAMES[k]: {"from_m": a, "to_m": b} for k, (a, b) in driven.items()
        },
        "tension_n": {
            k: float(v) for k, v in zip(TENDON_NAMES, np.asarray(final.tension_n), strict=True)
        },
        "at_stop": [int(j) + 1 for j in getattr(final, "at_stop", ())],
        "slack": list(getattr(final, "slack", ())),
        "stable": bool(getattr(final, "stable", True)),
        "converged": converged,
    }
    if rec["collides"]:
        what = "after the snap" if worst == 0 else f"at {worst / DRIVE_SAMPLES:.0%} of the drive"
        c = sc.model.contact(postures[worst])
        rec["collision"] = what + (f": link {c.link} meets {c.obstacle_name!r}" if c else "")
    if notes:
        rec["notes"] = notes
    return rec, pred, converged


def resimulate(
    plan: Plan,
    *,
    mu: float | None = None,
    gravity_m_s2: Any = None,
    link_mass_kg: Any = 0.0,
) -> Plan:
    """The plan with ``statics`` filled in (a dict; ``error`` when it cannot be done).

    ``mu`` overrides the robot file's friction coefficient (the MuJoCo replay compares with
    ``mu = 0``); ``gravity_m_s2`` / ``link_mass_kg`` are passed to the statics."""
    try:
        from rtrkit.model import statics
    except ImportError:
        info: dict[str, Any] = {
            "error": "rtrkit.model.statics is not available in this build; no friction re-simulation"
        }
        return dataclasses.replace(plan, statics=info)
    if not plan.feasible:
        return plan
    sc = plan.scenario
    mu = sc.robot.mu if mu is None else float(mu)
    loads = {"gravity_m_s2": gravity_m_s2, "link_mass_kg": link_mass_kg}
    theta = sc.start.theta_rad.copy()
    out_steps: list[dict[str, Any]] = []
    all_converged = True
    for i, step in enumerate(plan.steps, start=1):
        rec, pred, converged = _resimulate_step(statics, sc, step, i, theta, mu, loads)
        all_converged &= converged
        out_steps.append(rec)
        theta = pred  # open loop: the joints lock where the statics puts them
    info = {
        "model": "rtrkit.model.statics with capstan friction; open loop (each step starts from the "
        "predicted posture of the previous one); unlock under the held tensions, drive by "
        "displacement control of the pulling tendon in "
        f"{DRIVE_SAMPLES} increments, antagonist slack, other tendons at their held tensions",
        "mu": mu,
        "steps": out_steps,
        "max_deviation_deg": max((s["max_deviation_deg"] for s in out_steps), default=0.0),
        "max_tip_deviation_m": max((s["tip_deviation_m"] for s in out_steps), default=0.0),
        "colliding_steps": [s["step"] for s in out_steps if s["collides"]],
        "converged": all_converged,
    }
    return dataclasses.replace(plan, statics=info)
