"""What ``rtr view`` shows: a robot, a scenario, or a plan (in memory or on disk), resolved.

:func:`resolve_target` turns ``rtr view TARGET`` into a :class:`ViewTarget`:

* a plan folder (holding ``plan.json``, as ``rtr plan`` and ``rtr demo`` write it) or a
  ``plan.json`` path: the plan is read back from its JSON (with ``program.json`` beside
  it for the pack's clock). The robot is rebuilt from the plan's ``robot_parameters``
  (the resolved parameters the plan was made with, so a robot file edited since cannot
  change what is shown) and the actuation parameters in ``program.json``; obstacles from
  their ``describe()`` form; the statics re-simulation, when the plan has one, as stored;
* a built-in scenario name or a scenario YAML (a mapping with ``goal``);
* otherwise a robot preset name or robot YAML.

A :class:`Plan` or :class:`Scenario` object (from Python) resolves the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.state import RobotState
from rtrkit.planning.collision import Box2D, Box3D, Capsule, Circle, Obstacle, Polygon, Sphere
from rtrkit.viz.viewer.timeline import Timeline

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan
    from rtrkit.planning.scenario import Scenario
    from rtrkit.sim.motion import MotionSeries


@dataclass(frozen=True)
class ViewTarget:
    """A resolved target: ``kind`` "robot" | "scenario" | "plan"; the robot; its start
    state; obstacles and link radius (m; None = the viewer's default); for plans the
    :class:`Timeline` and the statics re-simulation dict (or None); ``goal`` the scenario's
    goal in its JSON form; ``source`` what was named."""

    kind: str
    name: str
    robot: Robot
    start: RobotState
    obstacles: tuple[Obstacle, ...] = ()
    link_radius_m: float | None = None
    timeline: Timeline | None = None
    statics: dict[str, Any] | None = None
    goal: dict[str, Any] | None = None
    source: str = ""
    motion: MotionSeries | None = None
    """a plan's replayed motion (``motion.json`` beside ``plan.json``,
    :mod:`rtrkit.sim.motion`): the posture the viewer draws at each time when given."""


def from_robot(robot: Robot, *, source: str = "") -> ViewTarget:
    return ViewTarget(
        "robot", robot.name, robot, RobotState.straight(robot, locked=False), source=source
    )


def from_scenario(sc: Scenario, *, source: str = "") -> ViewTarget:
    return ViewTarget(
        "scenario",
        sc.name,
        sc.robot,
        sc.start,
        tuple(sc.obstacles),
        sc.link_radius_m,
        goal=sc.goal.to_dict(),
        source=source or sc.source,
    )


def from_plan(plan: Plan, *, source: str = "") -> ViewTarget:
    sc = plan.scenario
    statics = plan.statics if isinstance(plan.statics, dict) and "steps" in plan.statics else None
    return ViewTarget(
        "plan",
        sc.name,
        sc.robot,
        sc.start,
        tuple(sc.obstacles),
        sc.link_radius_m,
        Timeline.from_plan(plan),
        statics,
        sc.goal.to_dict(),
        source or sc.source,
    )


def obstacle_from_dict(d: dict[str, Any]) -> Obstacle:
    """The inverse of the obstacles' ``describe()`` (plan.json's ``scenario.obstacles``)."""
    try:
        kind, name = d["type"], str(d.get("name", d["type"]))
        if kind == "circle":
            return Circle(tuple(map(float, d["centre_m"])), float(d["radius_m"]), name)  # type: ignore[arg-type]
        if kind == "box" and len(d["centre_m"]) == 2:
            return Box2D(
                tuple(map(float, d["centre_m"])),  # type: ignore[arg-type]
                tuple(map(float, d["size_m"])),  # type: ignore[arg-type]
                float(np.radians(d.get("angle_deg", 0.0))),
                name,
            )
        if kind == "box":
            return Box3D(tuple(map(float, d["centre_m"])), tuple(map(float, d["size_m"])), name)  # type: ignore[arg-type]
        if kind == "polygon":
            verts = tuple(tuple(map(float, v)) for v in d["vertices_m"])
            return Polygon(verts, name)  # type: ignore[arg-type]
        if kind == "sphere":
            return Sphere(tuple(map(float, d["centre_m"])), float(d["radius_m"]), name)  # type: ignore[arg-type]
        if kind == "capsule":
            return Capsule(
                tuple(map(float, d["a_m"])),  # type: ignore[arg-type]
                tuple(map(float, d["b_m"])),  # type: ignore[arg-type]
                float(d["radius_m"]),
                name,
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise CommandError(f"plan.json: obstacle {d!r} is malformed ({exc!r})") from None
    raise CommandError(
        f"plan.json: obstacle type {d.get('type')!r} is unknown; valid: circle, box, polygon, "
        "sphere, capsule"
    )


def robot_from_summary(summary: dict[str, Any], actuation: dict[str, Any] | None) -> Robot:
    """A robot from ``Robot.summary()`` (plan.json's ``robot_parameters``) and the actuation
    parameters (``program.json``'s ``parameters``)."""
    try:
        data: dict[str, Any] = {
            "name": summary["name"],
            "joints": {
                "axes": list(summary["axes"]),
                "limit_deg": list(summary["limit_deg"]),
                "k_free": list(summary["k_free_nm_per_rad"]),
                "k_lock": summary["k_lock_nm_per_rad"],
            },
            "geometry": {
                "d1": summary["d1_m"],
                "d3": summary["d3_m"],
                "r": summary["r_m"],
                "tip_offset": summary["tip_offset_m"],
            },
            "friction": {"mu": summary["mu"]},
            "segments": summary.get("segments"),
        }
    except (KeyError, TypeError) as exc:
        raise CommandError(f"plan.json: robot_parameters malformed (missing {exc})") from None
    if actuation:
        data["actuation"] = actuation
    return Robot.from_dict(data, source="plan.json robot_parameters")


def load_plan_files(plan_path: Path) -> ViewTarget:
    """A plan folder or ``plan.json``; ``program.json`` must lie beside it."""
    folder = plan_path if plan_path.is_dir() else plan_path.parent
    pj = plan_path / "plan.json" if plan_path.is_dir() else plan_path
    if not pj.is_file():
        raise CommandError(f"{plan_path}: no plan.json here (write one with rtr plan or rtr demo)")
    try:
        plan = json.loads(pj.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CommandError(f"{pj}: not a readable plan ({exc})") from None
    if not isinstance(plan, dict) or "scenario" not in plan or "steps" not in plan:
        raise CommandError(f"{pj}: not a plan (no 'scenario' and 'steps'; see rtr plan --json)")
    if not plan.get("feasible", False):
        raise CommandError(f"{pj}: the plan is infeasible ({plan.get('reason')}); nothing to play")
    pg = folder / "program.json"
    if not pg.is_file():
        raise CommandError(f"{pj}: program.json is missing beside it (rtr plan writes both)")
    try:
        program = json.loads(pg.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CommandError(f"{pg}: not a readable motor program ({exc})") from None
    sc = plan["scenario"]
    try:
        robot = robot_from_summary(sc["robot_parameters"], program.get("parameters"))
        start = RobotState.from_dict(robot, sc["start"])
        obstacles = tuple(obstacle_from_dict(o) for o in sc.get("obstacles", []))
        link_radius = float(sc["link_radius_m"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CommandError(f"{pj}: scenario section malformed ({exc!r})") from None
    statics = plan.get("statics")
    if not (isinstance(statics, dict) and "steps" in statics):
        statics = None
    timeline = Timeline.from_json(plan, program)
    from rtrkit.sim.motion import load_motion

    motion = load_motion(folder)
    if motion is not None and (
        motion.theta_rad.shape[1] != robot.n_joints or motion.end_s < timeline.total_time_s - 1e-3
    ):
        raise CommandError(
            f"{folder / 'motion.json'}: its replayed motion does not belong to {pj.name} "
            f"({motion.theta_rad.shape[1]} joints, {motion.end_s:.3f} s; the plan has "
            f"{robot.n_joints} joints, {timeline.total_time_s:.3f} s): re-plan (rtr plan) or "
            "delete it"
        )
    return ViewTarget(
        "plan",
        str(sc.get("name", pj.parent.name)),
        robot,
        start,
        obstacles,
        link_radius,
        timeline,
        statics,
        sc.get("goal"),
        str(pj),
        motion,
    )


def resolve_target(target: Any) -> ViewTarget:
    """A :class:`ViewTarget` for a Robot, Scenario, Plan, ViewTarget, or a CLI string."""
    from rtrkit.planning.results import Plan
    from rtrkit.planning.scenario import SCENARIOS, Scenario, load_scenario

    if isinstance(target, ViewTarget):
        return target
    if isinstance(target, Robot):
        return from_robot(target)
    if isinstance(target, Scenario):
        return from_scenario(target)
    if isinstance(target, Plan):
        return from_plan(target)
    if not isinstance(target, str | Path):
        raise CommandError(
            f"cannot view a {type(target).__name__}; give a Robot, Scenario, Plan, or a "
            "robot / scenario / plan name or path"
        )
    text = str(target)
    path = Path(text)
    if path.is_dir() or path.suffix == ".json":
        return load_plan_files(path)
    if text in SCENARIOS:
        return from_scenario(load_scenario(text), source=text)
    if path.is_file() and path.suffix in (".yaml", ".yml") and _looks_like_scenario(path):
        return from_scenario(load_scenario(path), source=text)
    from rtrkit.model.errors import UnknownPresetError

    try:
        return from_robot(load_robot(text), source=text)
    except UnknownPresetError as exc:
        raise CommandError(
            f"{text}: not a robot, scenario or plan ({exc}; built-in scenarios: "
            f"{', '.join(SCENARIOS)}; a plan is a folder with plan.json)"
        ) from None


def _looks_like_scenario(path: Path) -> bool:
    import yaml

    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False  # let the robot loader report the file's problem
    return isinstance(data, dict) and "goal" in data and "joints" not in data
