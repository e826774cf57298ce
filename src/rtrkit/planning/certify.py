"""Certification of one time-phased step: the straight joint-space moves it makes and the
proof that none of them collides.

A step (:mod:`rtrkit.planning.planner`, motion model) *unlocks* a set of joints, each of
which snaps to the free equilibrium of its group (:func:`snap_angles`); the pack may unlock
them in any order, so the snap sweeps the whole box spanned by the snapping joints in joint
space (:func:`step_waypoints` lists its edges). It then *drives* the free joints along a
straight line to the commanded angles and *locks* them (no motion).

:func:`certify_step` certifies that motion with the sampled-clearance bound of
:mod:`rtrkit.planning.collision`: samples no more than ``resolution_m`` apart in point
motion, each with clearance above half of it, prove every intermediate posture clear. The
whole snap box is tried first (cheap far from obstacles), then every edge of it; then the
drive segment. The search (:mod:`rtrkit.planning.search`) calls it lazily on every edge it
takes, and :func:`rtrkit.planning.planner.replay` re-certifies every step of a plan.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import ideal
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.planning.collision import CollisionModel, MotionCheck, certify_boxes, certify_segment

FloatArray = NDArray[np.float64]
__all__ = ["certify_step", "snap_angles", "step_waypoints"]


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
