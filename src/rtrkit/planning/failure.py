"""Why a search failed: the closest posture it reached, what blocked it, whether the goal set
was empty.

Every search (the lattice A* of :mod:`rtrkit.planning.search`, the continuous tree of
:mod:`rtrkit.planning.continuous`) keeps a :class:`FailureTracker`: each posture it accepts
(its step certified) is scored by how far it is from meeting the goal, and each move it
drops for a collision is charged to the obstacle nearest at the colliding posture (a
colliding end or snap posture, or the worst sample of a motion that failed its
certificate). A failed :func:`rtrkit.planning.planner.plan` carries the record as
:class:`SearchFailure` (``Plan.failure``; ``failure`` in plan.json; ``rtr plan`` prints it).

Distance to the goal: tip goals, the tip's position error (m) and heading error (rad),
ranked by ``max(position error / position tolerance, heading error / heading tolerance)``
(1 = just at the window's edge); configuration goals, the largest joint-angle error (rad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.planning.results import GROUP_NAMES
from rtrkit.planning.scenario import ConfigGoal, Scenario, TipGoal

FloatArray = NDArray[np.float64]
__all__ = ["FailureTracker", "SearchFailure", "goal_distance"]

Action = tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]


def goal_distance(
    scenario: Scenario, theta: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(score, position error m / joint error rad, heading error rad) of postures (C, n):
    the score is 1 at the edge of the goal window, < 1 inside (module docstring)."""
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    goal = scenario.goal
    if isinstance(goal, TipGoal):
        pos, rot = tip_pose_batch(scenario.robot, th)
        pe, de = goal.errors(pos, rot[..., :, 2])
        pe, de = np.asarray(pe, dtype=float), np.asarray(de, dtype=float)
        score = pe / goal.position_tolerance_m
        if goal.direction is not None:
            score = np.maximum(score, de / max(goal.heading_tolerance_rad, 1e-12))
        return score, pe, de
    assert isinstance(goal, ConfigGoal)
    err = np.max(np.abs(th - goal.theta_rad), axis=-1)
    return err / max(goal.tolerance_rad, 1e-12), err, np.zeros_like(err)


@dataclass(frozen=True)
class SearchFailure:
    """The record of a failed search (module docstring). ``closest_*``: the accepted posture
    nearest to meeting the goal and the steps that reach it (unlock, lock, commanded angles);
    ``blocked_by``: (obstacle name, moves dropped at it), most first; ``goal_set_empty``:
    no collision-free goal configuration was found (tip goals: among the sampled ones)."""

    goal_type: str
    closest_theta_rad: FloatArray
    closest_position_error_m: float | None
    closest_heading_error_rad: float | None
    closest_joint_error_rad: float | None
    closest_steps: tuple[Action, ...]
    blocked_by: tuple[tuple[str, int], ...]
    blocked_moves: int
    goal_set_empty: bool
    goal_configurations: int
    produced_by: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "produced_by": self.produced_by,
            "goal_type": self.goal_type,
            "goal_set_empty": self.goal_set_empty,
            "goal_configurations": self.goal_configurations,
            "closest": {
                "theta_deg": [float(v) for v in np.degrees(self.closest_theta_rad)],
                "tip_distance_m": self.closest_position_error_m,
                "heading_error_deg": (
                    None
                    if self.closest_heading_error_rad is None
                    else math.degrees(self.closest_heading_error_rad)
                ),
                "joint_error_deg": (
                    None
                    if self.closest_joint_error_rad is None
                    else math.degrees(self.closest_joint_error_rad)
                ),
                "steps": [
                    {
                        "unlock": [j + 1 for j in u],
                        "lock": [j + 1 for j in m],
                        "commanded_angle_deg": {
                            GROUP_NAMES[g]: math.degrees(a) for g, a in ang.items()
                        },
                    }
                    for u, m, ang in self.closest_steps
                ],
            },
            "blocked_moves": self.blocked_moves,
            "blocked_by": [{"obstacle": name, "moves": k} for name, k in self.blocked_by],
        }

    def lines(self) -> list[str]:
        """The record for people (``rtr plan`` prints these under 'no plan')."""
        out = []
        if self.goal_set_empty:
            out.append(
                "goal set: EMPTY, no collision-free configuration within the joint limits "
                "meets the goal (the goal itself may be unreachable)"
            )
        else:
            out.append(f"goal set: {self.goal_configurations} collision-free goal configurations")
        if self.closest_position_error_m is not None:
            what = f"tip {self.closest_position_error_m * 1e3:.3g} mm from the goal"
            if self.closest_heading_error_rad:
                what += f", heading off by {math.degrees(self.closest_heading_error_rad):.3g}°"
        else:
            what = f"largest joint error {math.degrees(self.closest_joint_error_rad or 0.0):.3g}°"
        steps = "; ".join(
            "unlock "
            + (",".join(str(j + 1) for j in u) or "-")
            + " -> "
            + " ".join(f"{GROUP_NAMES[g]}={math.degrees(a):.4g}°" for g, a in ang.items())
            for u, _, ang in self.closest_steps
        )
        searched = not self.produced_by.startswith("goal set")
        n = len(self.closest_steps)
        if searched:
            out.append(
                f"closest posture reached: {what} after {n} step{'s' if n != 1 else ''}"
                + (f" ({steps})" if steps else " (the start)")
            )
        what_moves = "moves dropped for a collision" if searched else "goal candidates that collide"
        if self.blocked_by:
            name, k = self.blocked_by[0]
            others = ", ".join(f"{n!r} {c}" for n, c in self.blocked_by[1:4])
            out.append(
                f"most often in the way: obstacle {name!r} ({k} of {self.blocked_moves} "
                f"{what_moves})" + (f"; then {others}" if others else "")
            )
        else:
            out.append(f"no {what_moves}")
        return out


class FailureTracker:
    """What a search records for :class:`SearchFailure` (module docstring)."""

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.blocked = np.zeros(len(scenario.model.obstacles), dtype=np.int64)
        score, _, _ = goal_distance(scenario, scenario.start.theta_rad)
        self.best_score = float(score[0])
        self.best_theta = scenario.start.theta_rad.copy()
        self.best_steps: tuple[Action, ...] = ()

    def note_postures(self, theta: FloatArray, steps: Any) -> None:
        """Accepted postures (C, n); ``steps(i)`` gives the actions reaching row i (called
        only for a new closest one)."""
        score, _, _ = goal_distance(self.sc, theta)
        i = int(np.argmin(score))
        if float(score[i]) < self.best_score - 1e-12:
            self.best_score = float(score[i])
            self.best_theta = np.array(np.atleast_2d(theta)[i], dtype=float)
            self.best_steps = tuple(steps(i))

    def note_colliding(self, clearances: FloatArray) -> None:
        """Colliding postures' per-obstacle clearances (C, obstacles): each is charged to
        its nearest obstacle."""
        c = np.asarray(clearances)
        if c.size == 0 or c.shape[-1] == 0:
            return
        self.blocked += np.bincount(np.argmin(c, axis=-1), minlength=self.blocked.size)

    def note_obstacle(self, index: int) -> None:
        """One move dropped at obstacle ``index`` (a failed motion certificate's contact)."""
        if 0 <= index < self.blocked.size:
            self.blocked[index] += 1

    def merge(self, other: FailureTracker) -> None:
        """Take another search's record (the closest of both, the summed blocking counts)."""
        self.blocked += other.blocked
        if other.best_score < self.best_score:
            self.best_score = other.best_score
            self.best_theta = other.best_theta
            self.best_steps = other.best_steps

    def record(
        self, goals: Sequence[FloatArray], produced_by: str, goal_set_empty: bool | None = None
    ) -> SearchFailure:
        """The :class:`SearchFailure` of what was recorded."""
        _, err, de = goal_distance(self.sc, self.best_theta)
        tip = isinstance(self.sc.goal, TipGoal)
        names = [o.name for o in self.sc.model.obstacles]
        order = sorted(
            (i for i in range(self.blocked.size) if self.blocked[i] > 0),
            key=lambda i: (-int(self.blocked[i]), i),
        )
        return SearchFailure(
            goal_type="tip" if tip else "configuration",
            closest_theta_rad=self.best_theta,
            closest_position_error_m=float(err[0]) if tip else None,
            closest_heading_error_rad=(
                float(de[0]) if tip and self.sc.goal.direction is not None else None  # type: ignore[union-attr]
            ),
            closest_joint_error_rad=None if tip else float(err[0]),
            closest_steps=self.best_steps,
            blocked_by=tuple((names[i], int(self.blocked[i])) for i in order),
            blocked_moves=int(self.blocked.sum()),
            goal_set_empty=(len(goals) == 0) if goal_set_empty is None else goal_set_empty,
            goal_configurations=len(goals),
            produced_by=produced_by,
        )
