"""Plan folders: what ``rtr plan`` / ``rtr demo`` write so that a plan can be loaded again.

A plan folder holds ``plan.json`` (the plan, :meth:`rtrkit.planning.plan.Plan.to_dict`)
and, written beside it by :func:`save_inputs`, ``scenario.yaml`` (the scenario's own
spec) and ``robot.yaml`` (the robot file the scenario refers to, so the folder stands on
its own). :func:`load_plan` reads the scenario back and re-executes the steps of
``plan.json`` (their unlock sets, joints and commanded group angles) with the planner's
:func:`~rtrkit.planning.planner.replay` — the ideal states, the motor program and the
certificates are recomputed, not trusted — and checks that the postures agree with the
file (to ``1e-6`` degrees: the file stores degrees in decimal).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rtrkit.model.errors import CommandError, ScenarioError
from rtrkit.pack.program import TendonValues
from rtrkit.planning.results import GROUP_NAMES, Plan
from rtrkit.planning.scenario import Scenario

SCENARIO_FILE = "scenario.yaml"
ROBOT_FILE = "robot.yaml"
PLAN_FILE = "plan.json"
MATCH_TOL_DEG = 1e-6


def save_inputs(plan: Plan, folder: Path) -> dict[str, str]:
    """Write ``scenario.yaml`` and ``robot.yaml`` into ``folder``; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    sc = plan.scenario
    spec = sc.spec.model_dump(mode="json", exclude_defaults=False)
    spec["robot"] = ROBOT_FILE
    (folder / ROBOT_FILE).write_text(sc.robot.to_yaml(), encoding="utf-8")
    (folder / SCENARIO_FILE).write_text(
        yaml.safe_dump(spec, sort_keys=False, default_flow_style=None), encoding="utf-8"
    )
    return {"scenario": str(folder / SCENARIO_FILE), "robot": str(folder / ROBOT_FILE)}


def load_plan(path: str | Path) -> Plan:
    """The plan of a plan folder (or of its ``plan.json``), re-executed and checked."""
    from rtrkit.planning.planner import replay

    p = Path(path)
    folder = p if p.is_dir() else p.parent
    plan_path = folder / PLAN_FILE if p.is_dir() else p
    scen_path = folder / SCENARIO_FILE
    for f in (plan_path, scen_path):
        if not f.exists():
            raise ScenarioError(
                f"missing {f.name}; a plan folder is what `rtr plan --out DIR` or `rtr demo` writes",
                source=str(folder),
            )
    try:
        data = json.loads(plan_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"cannot read the plan: {exc}", source=str(plan_path)) from None
    if not isinstance(data, dict) or "steps" not in data or "feasible" not in data:
        raise ScenarioError("not a plan file (no 'steps' / 'feasible')", source=str(plan_path))
    validate_plan(data, str(plan_path))  # every known key of its documented type
    if not data["feasible"]:
        raise ScenarioError(
            f"the plan is not feasible: {data.get('reason')}", source=str(plan_path)
        )
    sc = Scenario.load(scen_path)
    actions: list[tuple[tuple[int, ...], tuple[int, ...], dict[int, float]]] = []
    slowdown: list[float] = []
    relax: list[tuple[int, ...]] = []
    settle: list[float] = []
    try:
        for s in data["steps"]:
            angles = {
                GROUP_NAMES.index(g): math.radians(float(v))
                for g, v in s["commanded_angle_deg"].items()
            }
            actions.append(
                (
                    tuple(int(j) - 1 for j in s["unlock"]),
                    tuple(int(j) - 1 for j in s["lock"]),
                    angles,
                )
            )
            slowdown.append(float(s.get("bend_slowdown", 1.0)))
            settle.append(float(s.get("settle_s") or 0.0))
            rel = s.get("relax") or {}
            relax.append(
                tuple(sorted({0 if str(t) in ("t1", "t2") else 1 for t in rel.get("tendons", ())}))
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(f"malformed step in the plan: {exc}", source=str(plan_path)) from None
    try:
        steps, program = replay(sc, actions, slowdown, relax, settle)
    except CommandError as exc:
        raise ScenarioError(f"malformed step in the plan: {exc}", source=str(plan_path)) from None
    for i, (st, s) in enumerate(zip(steps, data["steps"], strict=True), start=1):
        dev = np.abs(st.after.theta_deg - np.asarray(s["theta_deg"], dtype=float)).max()
        if dev > MATCH_TOL_DEG:
            raise ScenarioError(
                f"step {i} re-executed gives postures {dev:.3g}° from plan.json; the plan does "
                f"not belong to {SCENARIO_FILE} (re-plan it)",
                source=str(plan_path),
            )
    settings: dict[str, Any] = data.get("planner") or {}
    return Plan(
        sc,
        True,
        None,
        tuple(steps),
        program,
        float(data.get("planning_time_s", 0.0)),
        int(data.get("expansions", 0)),
        settings,
        notes=(f"loaded from {plan_path}",),
    )


# ---- plan.json: the file's schema ----------------------------------------------------------


class _FileModel(BaseModel):
    """A JSON file rtrkit writes: exactly these keys, strict types (an integer passes
    where a number belongs, nothing else is converted)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class PlanState(_FileModel):
    """A robot state (:meth:`rtrkit.model.state.RobotState.to_dict`)."""

    theta_deg: list[float] = Field(description="every joint's angle. Unit: deg. Range: N numbers.")
    locked: list[bool] = Field(description="every joint: true = locked. Range: N values.")
    tension_n: TendonValues = Field(description="tendon tensions t1..t4. Unit: N.")
    motion_sign: dict[str, int] = Field(
        description="t1..t4: the direction each tendon last moved (+1 pulled, -1 released; "
        "sets the friction's direction). Range: -1 or +1."
    )


class PlanRelax(_FileModel):
    """A step's relaxation: the tendons paid out before its unlocks and the motors there."""

    tendons: list[Literal["t1", "t2", "t3", "t4"]] = Field(
        description="the tendons paid out (they go slack)"
    )
    displacement_m: dict[str, float] = Field(
        description="the motor positions while the step unlocks (t1..t4). Unit: m."
    )
    tension_at_unlock_n: list[float] = Field(
        description="the tensions t1..t4 the unlocked joints snap under. Unit: N."
    )


class PlanStepEntry(_FileModel):
    """One unlock-bend-lock step (:meth:`rtrkit.planning.results.PlanStep.to_dict`)."""

    step: int = Field(ge=1, description="1-based step number")
    unlock: list[int] = Field(description="1-based joints unlocked at the start of the step")
    lock: list[int] = Field(description="1-based joints locked at its end")
    commanded_angle_deg: dict[Literal["x", "y"], float] = Field(
        description="axis group (x, y): the common angle its free joints are driven to. Unit: deg."
    )
    theta_after_unlock_deg: list[float] = Field(
        description="every joint's angle after the unlocked joints snapped. Unit: deg."
    )
    snap_deg: list[float] = Field(description="every joint's snap on unlocking. Unit: deg.")
    displacement_after_unlock_m: TendonValues = Field(
        description="tendon displacements after the snap. Unit: m."
    )
    displacement_m: TendonValues = Field(
        description="tendon displacements after the step. Unit: m."
    )
    theta_deg: list[float] = Field(description="every joint's angle after the step. Unit: deg.")
    state: PlanState = Field(description="the state after the step")
    duration_s: float = Field(ge=0, description="the step's time on the pack. Unit: s.")
    bend_slowdown: float = Field(
        default=1.0,
        ge=1.0,
        le=100.0,
        description="the drive at 1/s of the bending motors' top speed and 1/s² of their "
        "acceleration (s times as long), chosen when the replay in motion needs a gentler "
        "step; 1 = full speed. Range: [1, 100].",
    )
    settle_s: float = Field(
        default=0.0,
        ge=0.0,
        le=60.0,
        description="a dwell after each of the step's unlocks (the pack holds, the swing "
        "decays), chosen when the replay in motion needs a gentler step; 0 = none. Unit: s. "
        "Range: [0, 60].",
    )
    relax: PlanRelax | None = Field(
        default=None,
        description="null, or the tendons the step pays out (every joint locked) before its "
        "unlocks, so that the joints it unlocks snap under less tension",
    )
    min_clearance_m: float = Field(
        description="least distance of the links to an obstacle during the step. Unit: m."
    )
    check_samples: int = Field(ge=0, description="postures the collision check sampled")
    check_spacing_bound_m: float = Field(
        description="largest distance any link point moves between two samples. Unit: m."
    )
    dynamic_envelope: dict[str, Any] | None = Field(
        default=None,
        description="the unlock's energy envelope and its certificate (docs/model.md"
        "#dynamic-envelope): dynamic_clear, dynamic_clearance_m (least clearance found in the "
        "envelope, m), margin_m, envelope_samples, envelope (joints, released_energy_j, "
        "start/rest/lo/hi/swing_bound_deg, at_stop, grid_step_deg); absent when not checked",
    )


class PlanObstacle(_FileModel):
    """An obstacle as resolved (``describe()`` of :mod:`rtrkit.planning.collision`)."""

    type: Literal["circle", "box", "polygon", "sphere", "capsule"] = Field(
        description="the obstacle's kind"
    )
    name: str | None = Field(description="its label, or null")
    centre_m: list[float] = Field(
        description="centre of its bounding box, (y, z) planar or (x, y, z). Unit: m."
    )
    size_m: list[float] = Field(description="extents of its bounding box. Unit: m.")
    radius_m: float | None = Field(default=None, description="circle, sphere, capsule. Unit: m.")
    angle_deg: float | None = Field(default=None, description="planar box: rotation. Unit: deg.")
    vertices_m: list[list[float]] | None = Field(
        default=None, description="planar box, polygon: (y, z) vertices. Unit: m."
    )
    a_m: list[float] | None = Field(default=None, description="capsule: one end. Unit: m.")
    b_m: list[float] | None = Field(default=None, description="capsule: the other end. Unit: m.")


class PlanGoal(_FileModel):
    """The goal as resolved (a configuration, or a tip position)."""

    type: Literal["configuration", "tip"] = Field(description="configuration or tip")
    theta_deg: list[float] | None = Field(
        default=None, description="configuration: the target angles. Unit: deg."
    )
    tolerance_deg: float | None = Field(
        default=None, description="configuration: per-joint tolerance. Unit: deg."
    )
    tip_position_m: list[float] | None = Field(
        default=None, description="tip: the target point, base frame (x, y, z). Unit: m."
    )
    position_tolerance_m: float | None = Field(default=None, description="tip. Unit: m.")
    direction: list[float] | None = Field(
        default=None, description="tip: the tip's z axis (unit vector), when constrained"
    )
    heading_deg: float | None = Field(
        default=None, description="tip, planar: the heading of direction. Unit: deg."
    )
    heading_tolerance_deg: float | None = Field(
        default=None, description="tip: tolerance of direction. Unit: deg."
    )


class PlanScenario(_FileModel):
    """The resolved scenario (:meth:`rtrkit.planning.scenario.Scenario.to_dict`)."""

    name: str = Field(description="the scenario's name")
    description: str = Field(description="its description")
    robot: str = Field(description="the robot's name")
    robot_source: str = Field(description="the preset name or robot file it was loaded from")
    robot_parameters: dict[str, Any] = Field(
        description="the robot's parameters and derived quantities, as `rtr info --json` "
        "prints them (Robot.summary())"
    )
    start: PlanState = Field(description="the start state")
    obstacles: list[PlanObstacle] = Field(description="the obstacles")
    link_radius_m: float = Field(ge=0, description="the links' capsule radius. Unit: m.")
    goal: PlanGoal = Field(description="the goal")
    planner: dict[str, Any] = Field(
        description="the scenario's planner settings, every field (`rtr schema scenario`)"
    )
    frames: str = Field(description="the coordinate conventions, for people")


class PlanFile(_FileModel):
    """``plan.json`` as :meth:`rtrkit.planning.results.Plan.to_dict` writes it."""

    feasible: bool = Field(description="true: a plan was found (then program.json is written)")
    reason: str | None = Field(description="why there is no plan; null when feasible")
    scenario: PlanScenario = Field(description="the scenario, resolved")
    steps: list[PlanStepEntry] = Field(description="the steps, in order (empty when infeasible)")
    total_time_s: float = Field(ge=0, description="time on the pack (program.json). Unit: s.")
    planning_time_s: float = Field(ge=0, description="wall-clock planning time. Unit: s.")
    expansions: int = Field(ge=0, description="lattice states expanded")
    stopped_by: str | None = Field(
        default=None,
        description="the limit that cut the planning short (time_limit, max_expansions, "
        "improve_expansions), or null",
    )
    planner: dict[str, Any] = Field(
        description="the planner settings and the search's record (algorithm, passes, "
        "stages, suboptimality_bound, optimal_on_lattice)"
    )
    motion_model: str = Field(description="what a step does, for people")
    final_tip_position_m: list[float] | None = Field(
        default=None, description="feasible: the tip at the end, base frame. Unit: m."
    )
    final_tip_z_axis: list[float] | None = Field(
        default=None, description="feasible: the tip's z axis at the end (unit vector)"
    )
    statics: dict[str, Any] | None = Field(
        default=None,
        description="the statics re-simulation with friction (rtrkit.planning.resimulate; "
        "'error' when it failed); absent with --no-statics",
    )
    lock_failure: dict[str, Any] | None = Field(
        default=None,
        description="single-lock failure analysis (rtrkit.planning.safety); with "
        "--lock-failure or planner.lock_failure: avoid",
    )
    dynamically_certified: bool | None = Field(
        default=None,
        description="true: every step clear of the certification margin in the MuJoCo replay "
        "(the replay in the loop, rtrkit.sim.certified); absent when not replayed",
    )
    dynamic_certification: dict[str, Any] | None = Field(
        default=None,
        description="the replay in the loop's record: produced_by, reason (when not certified), "
        "margin_m, max_rounds, rounds, forbidden_edges, per-step min_clearance_m, history",
    )
    failure: dict[str, Any] | None = Field(
        default=None,
        description="infeasible after a search: why (rtrkit.planning.failure): goal_set_empty, "
        "goal_configurations, closest (theta_deg, tip_distance_m, heading_error_deg, "
        "joint_error_deg, steps), blocked_moves, blocked_by (obstacle, moves; most first)",
    )
    notes: list[str] | None = Field(default=None, description="remarks, for people")


def validate_plan(data: Any, source: str) -> PlanFile:
    """``data`` (a parsed plan.json) checked against :class:`PlanFile`; a
    :class:`ScenarioError` naming the field otherwise. Unknown keys are accepted (a file of
    a later rtrkit), every known key must have its documented type."""
    if not isinstance(data, dict):
        raise ScenarioError("not a plan file (expected a JSON object)", source=source)
    try:
        return PlanFile.model_validate(data)
    except ValidationError as exc:
        errors = [e for e in exc.errors() if e["type"] != "extra_forbidden"]
        if not errors:
            return PlanFile.model_construct(**data)
        e = errors[0]
        where = ".".join(str(p) for p in e["loc"])
        raise ScenarioError(
            f"{where}: {e['msg']} (got {e.get('input')!r}); see `rtr schema plan`",
            source=source,
        ) from None
