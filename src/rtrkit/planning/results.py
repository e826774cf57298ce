"""Planning results: :class:`Plan` and its :class:`PlanStep` s (values, with their JSON form).

A plan is what the planner (:mod:`rtrkit.planning.planner`) returns and what the statics
re-simulation (:mod:`rtrkit.planning.resimulate`) annotates; keeping the result types here
lets both import them without importing each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import TENDON_NAMES
from rtrkit.model.state import RobotState
from rtrkit.pack.program import MotorProgram
from rtrkit.planning.collision import MotionCheck
from rtrkit.planning.scenario import Scenario

FloatArray = NDArray[np.float64]
GROUP_NAMES = ("x", "y")


@dataclass(frozen=True)
class PlanStep:
    """One planned step: ``unlock`` / ``lock`` (0-based joints), the commanded common
    angles per group, the ideal states (before, after the snap, after locking), the motor
    displacements (4,) after the snap and after the step, its duration on the pack and the
    certificate of its motion."""

    unlock: tuple[int, ...]
    lock: tuple[int, ...]
    angle_rad: dict[int, float]
    before: RobotState
    snapped: RobotState
    after: RobotState
    displacement_from_m: FloatArray
    displacement_m: FloatArray
    duration_s: float
    check: MotionCheck
    bend_slowdown: float = 1.0
    """the drive at ``1/s`` of the motors' speed (``s`` times as long; a gentler step chosen
    by the dynamic check, :func:`rtrkit.sim.certified.plan_certified`); 1 = full speed."""
    relax: tuple[int, ...] = ()
    """the tendons (0-based) the step pays out before its unlocks (docs/model.md, "Relaxing
    before an unlock"); () = none."""
    relaxed: RobotState | None = None
    """``before`` with the relaxed tendons slack (zero tension): the state the joints unlock
    from; None when the step does not relax."""
    relax_displacement_m: FloatArray | None = None
    """the motor positions (4,) of the relaxation (the relaxed tendons paid out)."""
    settle_s: float = 0.0
    """a dwell after each unlock of the step (s; the pack holds, the swing decays), chosen
    by the dynamic check (:func:`rtrkit.sim.certified.plan_certified`); 0 = none."""

    @property
    def unlock_state(self) -> RobotState:
        """The state the joints unlock from (its tensions are the ones the snap feels)."""
        return self.relaxed if self.relaxed is not None else self.before

    @property
    def relax_groups(self) -> tuple[int, ...]:
        """The axis groups (0 = x, 1 = y) whose tendons the step relaxes."""
        return tuple(sorted({0 if k < 2 else 1 for k in self.relax}))

    def to_dict(self, index: int) -> dict[str, Any]:
        return {
            "step": index,
            "unlock": [j + 1 for j in self.unlock],
            "lock": [j + 1 for j in self.lock],
            "commanded_angle_deg": {
                GROUP_NAMES[g]: math.degrees(a) for g, a in self.angle_rad.items()
            },
            "theta_after_unlock_deg": [float(v) for v in self.snapped.theta_deg],
            "snap_deg": [float(v) for v in self.snapped.theta_deg - self.before.theta_deg],
            "displacement_after_unlock_m": dict(
                zip(TENDON_NAMES, map(float, self.displacement_from_m), strict=True)
            ),
            "displacement_m": dict(zip(TENDON_NAMES, map(float, self.displacement_m), strict=True)),
            "theta_deg": [float(v) for v in self.after.theta_deg],
            "state": self.after.to_dict(),
            "duration_s": self.duration_s,
            "bend_slowdown": self.bend_slowdown,
            "settle_s": self.settle_s,
            "relax": None
            if not self.relax or self.relax_displacement_m is None
            else {
                "tendons": [TENDON_NAMES[k] for k in self.relax],
                "displacement_m": dict(
                    zip(TENDON_NAMES, map(float, self.relax_displacement_m), strict=True)
                ),
                "tension_at_unlock_n": [float(v) for v in self.unlock_state.tension_n],
            },
            "min_clearance_m": self.check.min_clearance_m,
            "check_samples": self.check.samples,
            "check_spacing_bound_m": self.check.spacing_bound_m,
            **_dynamic(self.check),
        }


def _dynamic(check: MotionCheck) -> dict[str, Any]:
    """The certificate's energy envelope, when it has one
    (:class:`rtrkit.planning.certify.StepCheck`)."""
    fn = getattr(check, "dynamic_dict", None)
    d = fn() if fn is not None else None
    return {"dynamic_envelope": d} if d is not None else {}


@dataclass(frozen=True)
class Plan:
    """A planning result. ``feasible`` False comes with ``reason``."""

    scenario: Scenario
    feasible: bool
    reason: str | None
    steps: tuple[PlanStep, ...]
    program: MotorProgram | None
    planning_time_s: float
    expansions: int
    settings: dict[str, Any]
    goal_configurations: tuple[FloatArray, ...] = ()
    statics: Any = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    safety: Any = None  # lock-failure analysis (rtrkit.planning.safety), a dict
    stopped_by: str | None = None
    """the limit that cut the planning short: ``"time_limit"`` (the wall clock,
    ``planner.time_limit_s``: the result may differ on a faster machine),
    ``"max_expansions"`` or ``"improve_expansions"`` (counts: the same on any machine), or
    None when every stage ran to its end."""
    dynamic: Any = None
    """the replay in the loop's record (:func:`rtrkit.sim.certified.plan_certified`, a dict
    with ``dynamically_certified``, its ``reason``, the rounds, the forbidden edges and each
    step's dynamic clearance), or None when the plan was not checked in motion."""
    failure: Any = None
    """a failed search's record (:class:`rtrkit.planning.failure.SearchFailure`: the closest
    posture reached and its steps, the obstacles most often in the way, whether the goal set
    is empty), or None."""

    @property
    def total_time_s(self) -> float:
        return self.program.total_time_s if self.program is not None else 0.0

    @property
    def final_state(self) -> RobotState:
        return self.steps[-1].after if self.steps else self.scenario.start

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "feasible": self.feasible,
            "reason": self.reason,
            "scenario": self.scenario.to_dict(),
            "steps": [s.to_dict(i + 1) for i, s in enumerate(self.steps)],
            "total_time_s": self.total_time_s,
            "planning_time_s": self.planning_time_s,
            "expansions": self.expansions,
            "stopped_by": self.stopped_by,
            "planner": self.settings,
            "motion_model": (
                "per step: unlock (each unlocked joint snaps from its angle to theta_after_unlock; "
                "any unlocking order), drive (free joints of a group move together, group angles "
                "linearly and synchronously, to theta_deg), lock (nothing moves); links are capsules "
                "of link_radius_m around base->joint1->...->jointN->tip"
            ),
        }
        if self.feasible:
            pos, rot = tip_pose_batch(self.scenario.robot, self.final_state.theta_rad)
            out["final_tip_position_m"] = [float(v) for v in pos]
            out["final_tip_z_axis"] = [float(v) for v in rot[:, 2]]
        if self.statics is not None:
            out["statics"] = self.statics
        if self.safety is not None:
            out["lock_failure"] = self.safety
        if self.dynamic is not None:
            out["dynamically_certified"] = bool(self.dynamic["dynamically_certified"])
            out["dynamic_certification"] = self.dynamic
        if self.failure is not None:
            out["failure"] = self.failure.to_dict()
        if self.notes:
            out["notes"] = list(self.notes)
        return out
