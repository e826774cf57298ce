"""Planning scenarios: validated YAML files (like robot files) and built-ins by name.

A scenario file::

    name: narrow-gap
    description: ...
    robot: planar-7            # preset name or robot file (relative to the scenario file)
    start:                     # optional: default straight, every joint locked
      theta_deg: [0, 0, 0, 0, 0, 0, 0]
      locked: all              # or one bool per joint
      tension_n: [0, 0, 0, 0]  # tensions held at the start (default 0)
    link_radius: 0.002         # m, the links' capsule radius
    obstacles:                 # planar robots: (y, z) in metres; spatial: (x, y, z)
      - {type: circle, name: post, centre: [0.02, 0.06], radius: 0.005}
      - {type: box, centre: [-0.02, 0.05], size: [0.01, 0.02], angle_deg: 30}
      - {type: polygon, vertices: [[0.0, 0.08], [0.01, 0.08], [0.01, 0.09]]}
      - {type: sphere, centre: [0, 0.02, 0.06], radius: 0.006}        # spatial
      - {type: box, centre: [0, 0, 0.09], size: [0.05, 0.05, 0.01]}   # spatial, axis-aligned
      - {type: capsule, a: [-0.03, 0, 0.07], b: [0.03, 0, 0.07], radius: 0.004}
    goal:                      # a configuration ...
      theta_deg: [...]
      tolerance_deg: 0.5
    # ... or a tip position with an optional approach heading (planar, degrees, = sum of
    # joint angles) or direction (spatial, the tip's z axis) and tolerances:
    #  goal: {tip_position: [0.03, 0.05], position_tolerance: 0.001,
    #         heading_deg: 60, heading_tolerance_deg: 3}
    planner: {angle_step_deg: 9, max_steps: 6}   # optional, see PlannerSpec

Lengths are metres, angles degrees (fields ending in ``_deg``). Errors name the file,
the field and the value (:class:`rtrkit.model.errors.ScenarioError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from rtrkit.model.errors import RobotFileError, ScenarioError
from rtrkit.model.plausible import problem
from rtrkit.model.robot import Robot, _file_error
from rtrkit.model.spec import safe_load_yaml
from rtrkit.model.state import RobotState, check_limits
from rtrkit.planning.collision import (
    Box2D,
    Box3D,
    Capsule,
    Circle,
    CollisionModel,
    Obstacle,
    Polygon,
    Sphere,
)
from rtrkit.planning.scenario_builtin import SCENARIOS
from rtrkit.planning.scenario_spec import (
    MAX_LENGTH_M,
    BoxSpec,
    CapsuleSpec,
    CircleSpec,
    GoalSpec,
    ObstacleSpec,
    PlannerSpec,
    PolygonSpec,
    ScenarioSpec,
    SphereSpec,
    StartSpec,
)

__all__ = [
    "MAX_LENGTH_M",
    "SCENARIOS",
    "BoxSpec",
    "CapsuleSpec",
    "CircleSpec",
    "ConfigGoal",
    "Goal",
    "GoalSpec",
    "ObstacleSpec",
    "PlannerSpec",
    "PolygonSpec",
    "Scenario",
    "ScenarioSpec",
    "SphereSpec",
    "StartSpec",
    "TipGoal",
    "demo_scenario",
    "load_scenario",
]

# ---- resolved scenarios ---------------------------------------------------------------------


@dataclass(frozen=True)
class ConfigGoal:
    """Reach ``theta_rad`` (n,) within ``tolerance_rad`` per joint."""

    theta_rad: np.ndarray
    tolerance_rad: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "configuration",
            "theta_deg": [float(v) for v in np.degrees(self.theta_rad)],
            "tolerance_deg": float(np.degrees(self.tolerance_rad)),
        }


@dataclass(frozen=True)
class TipGoal:
    """Put the tip at ``position_m`` (3,) base frame within ``position_tolerance_m``; with
    ``direction`` (3,) unit (the tip z axis; planar headings are converted) within
    ``heading_tolerance_rad`` when given."""

    position_m: np.ndarray
    position_tolerance_m: float
    direction: np.ndarray | None
    heading_tolerance_rad: float
    planar: bool

    def errors(self, tip_pos: np.ndarray, tip_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position error (m) and direction error (rad) for (..., 3) tip poses."""
        pe = np.linalg.norm(tip_pos - self.position_m, axis=-1)
        if self.direction is None:
            return pe, np.zeros_like(pe)
        cosang = np.clip(tip_z @ self.direction, -1.0, 1.0)
        return pe, np.arccos(cosang)

    def satisfied(self, tip_pos: np.ndarray, tip_z: np.ndarray) -> np.ndarray:
        pe, de = self.errors(tip_pos, tip_z)
        return (pe <= self.position_tolerance_m) & (de <= self.heading_tolerance_rad)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": "tip",
            "tip_position_m": [float(v) for v in self.position_m],
            "position_tolerance_m": self.position_tolerance_m,
        }
        if self.direction is not None:
            out["direction"] = [float(v) for v in self.direction]
            if self.planar:
                out["heading_deg"] = float(
                    np.degrees(np.arctan2(-self.direction[1], self.direction[2]))
                )
            out["heading_tolerance_deg"] = float(np.degrees(self.heading_tolerance_rad))
        return out


Goal = ConfigGoal | TipGoal


@dataclass(frozen=True)
class Scenario:
    """A scenario ready to plan: robot, start state, collision model, goal, settings."""

    name: str
    description: str
    robot: Robot
    robot_ref: str
    start: RobotState
    model: CollisionModel
    goal: Goal
    planner: PlannerSpec
    source: str
    spec: ScenarioSpec

    @property
    def link_radius_m(self) -> float:
        return self.model.link_radius_m

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.model.obstacles

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario, enough to re-check a plan without rtrkit."""
        return {
            "name": self.name,
            "description": self.description,
            "robot": self.robot.name,
            "robot_source": self.robot_ref,
            "robot_parameters": self.robot.summary(),
            "start": self.start.to_dict(),
            "obstacles": [ob.describe() for ob in self.obstacles],
            "link_radius_m": self.link_radius_m,
            "goal": self.goal.to_dict(),
            "planner": self.planner.model_dump(mode="json"),
            "frames": "planar robots move in the base y-z plane; planar obstacle centres are (y, z); "
            "spatial ones (x, y, z); sizes are bounding-box extents (m)",
        }

    # ---- constructors ---------------------------------------------------------------------

    @classmethod
    def from_dict(
        cls, data: Any, *, source: str = "<dict>", base_dir: Path | None = None
    ) -> Scenario:
        if not isinstance(data, dict):
            raise ScenarioError(
                f"expected a mapping of scenario fields, got {type(data).__name__}", source=source
            )
        try:
            spec = ScenarioSpec.model_validate(data)
        except ValidationError as exc:
            raise _file_error(
                exc, source, unknown_hint=SCENARIO_HINT, error=ScenarioError
            ) from None
        return _resolve(spec, source=source, base_dir=base_dir)

    @classmethod
    def from_yaml(
        cls, text: str, *, source: str = "<yaml>", base_dir: Path | None = None
    ) -> Scenario:
        data = safe_load_yaml(text, source=source, error=ScenarioError)
        return cls.from_dict(data, source=source, base_dir=base_dir)

    @classmethod
    def load(cls, name_or_path: str | Path) -> Scenario:
        """A built-in scenario name (see :data:`SCENARIOS`) or a YAML scenario file."""
        key = str(name_or_path)
        if key in SCENARIOS:
            return cls.from_yaml(SCENARIOS[key], source=f"scenario {key}")
        if "\n" in key:
            raise ScenarioError(
                "is a scenario's YAML text, not a built-in name or a file: give it to "
                "Scenario.from_yaml(text)",
                source=key.splitlines()[0][:60] + " ...",
            )
        path = Path(key)
        try:
            missing = not path.exists() or path.is_dir()
        except OSError as exc:  # a name too long for the file system, say
            raise ScenarioError(f"cannot read: {exc.strerror}", source=key[:80]) from None
        if missing:
            raise ScenarioError(
                "no such scenario file, and not a built-in scenario "
                f"(built-ins: {', '.join(SCENARIOS)})",
                source=key,
            )
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"cannot read: {exc}", source=key) from None
        return cls.from_yaml(text, source=key, base_dir=path.parent)


def _resolve(spec: ScenarioSpec, *, source: str, base_dir: Path | None) -> Scenario:
    from rtrkit.model.robot import PRESETS

    ref = spec.robot
    try:
        if ref in PRESETS or base_dir is None or Path(ref).is_absolute():
            robot = Robot.load(ref)
        else:
            robot = Robot.load(base_dir / ref)
    except RobotFileError as exc:
        raise ScenarioError(str(exc), source=source, field="robot") from None
    _check_plausible(spec, robot, source)
    start = _resolve_start(robot, spec.start, source)
    obstacles = [_resolve_obstacle(robot, ob, i, source) for i, ob in enumerate(spec.obstacles)]
    model = CollisionModel(robot, tuple(obstacles), spec.link_radius)
    goal = _resolve_goal(robot, spec.goal, source)
    return Scenario(
        name=spec.name,
        description=spec.description,
        robot=robot,
        robot_ref=ref,
        start=start,
        model=model,
        goal=goal,
        planner=spec.planner,
        source=source,
        spec=spec,
    )


#: Where the unknown-field message of a scenario file points.
SCENARIO_HINT = (
    "`rtr schema scenario` lists every field (docs/formats/scenario.md); "
    "`rtr plan narrow-gap --out DIR` writes a valid scenario.yaml"
)


def _check_plausible(spec: ScenarioSpec, robot: Robot, source: str) -> None:
    """Every length, angle, tension and time of the scenario within its plausible range
    (:mod:`rtrkit.model.plausible`, widened where the robot file's ``plausible`` section
    says so); every problem at once."""
    rg = robot.ranges
    checks: list[tuple[str, float, str]] = [("link_radius", spec.link_radius, "link_radius_m")]
    for i, ob in enumerate(spec.obstacles):
        f = f"obstacles.{i}"
        points: list[tuple[str, list[float]]] = []
        if isinstance(ob, PolygonSpec):
            points = [(f"{f}.vertices.{k}", v) for k, v in enumerate(ob.vertices)]
        elif isinstance(ob, CapsuleSpec):
            points = [(f"{f}.a", ob.a), (f"{f}.b", ob.b)]
        else:
            points = [(f"{f}.centre", ob.centre)]
        for name, pt in points:
            checks.extend((f"{name}.{k}", v, "position_m") for k, v in enumerate(pt))
        if isinstance(ob, BoxSpec):
            checks.extend((f"{f}.size.{k}", v, "obstacle_size_m") for k, v in enumerate(ob.size))
        elif not isinstance(ob, PolygonSpec):
            checks.append((f"{f}.radius", ob.radius, "obstacle_size_m"))
    g = spec.goal
    for k, v in enumerate(g.tip_position or []):
        checks.append((f"goal.tip_position.{k}", v, "position_m"))
    checks.append(("goal.position_tolerance", g.position_tolerance, "tolerance_m"))
    for k, v in enumerate(spec.start.tension_n or []):
        checks.append((f"start.tension_n.{k}", v, "tension_n"))
    checks.append(("planner.time_limit_s", spec.planner.time_limit_s, "time_s"))
    lines = []
    for field, v, key in checks:
        parts = field.split(".")
        name = f"{parts[-2]}[{parts[-1]}]" if parts[-1].isdigit() else parts[-1]
        msg = problem(name, v, key, rg)
        if msg is not None:
            lines.append((field, msg))
    if len(lines) == 1:
        raise ScenarioError(lines[0][1], source=source, field=lines[0][0])
    if lines:
        body = "\n".join(f"  {f}: {m}" for f, m in lines)
        raise ScenarioError(f"{len(lines)} problems:\n{body}", source=source)


def _resolve_start(robot: Robot, st: StartSpec, source: str) -> RobotState:
    """The start state: angles, locks and tensions checked against the robot; free joints
    must sit at their free equilibrium under the start tensions."""
    n = robot.n_joints
    theta_deg = [0.0] * n if st.theta_deg is None else st.theta_deg
    if len(theta_deg) != n:
        raise ScenarioError(
            f"{len(theta_deg)} angles given; {robot.name} has {n} joints",
            source=source,
            field="start.theta_deg",
        )
    locked = [True] * n if st.locked == "all" else st.locked
    if len(locked) != n:
        raise ScenarioError(
            f"{len(locked)} lock states given; {robot.name} has {n} joints",
            source=source,
            field="start.locked",
        )
    tension = np.zeros(4) if st.tension_n is None else np.asarray(st.tension_n, dtype=float)
    start = RobotState(np.radians(theta_deg), np.asarray(locked, dtype=bool), tension)
    try:
        check_limits(robot, start.theta_rad, what="start angle")
    except Exception as exc:
        raise ScenarioError(str(exc), source=source, field="start.theta_deg") from None
    if start.free.any():
        from rtrkit.model import ideal

        try:
            eq = ideal.force_control_angles(robot, start, start.tension_n)
        except Exception as exc:
            raise ScenarioError(f"free start joints: {exc}", source=source, field="start") from None
        bad = np.flatnonzero(start.free & (np.abs(eq - start.theta_rad) > np.radians(0.01)))
        if bad.size:
            j = int(bad[0])
            raise ScenarioError(
                f"free joint {j + 1} starts at {theta_deg[j]:g}° but its free equilibrium under the "
                f"start tensions is {np.degrees(eq[j]):.4g}°; lock it or give that angle",
                source=source,
                field="start.theta_deg",
            )
    return start


def _resolve_obstacle(robot: Robot, ob: ObstacleSpec, i: int, source: str) -> Obstacle:
    """Obstacle ``i`` of the file, checked to be planar or spatial like the robot."""
    field = f"obstacles.{i}"
    name = ob.name or f"{ob.type}-{i + 1}"
    if isinstance(ob, CircleSpec | PolygonSpec) or (
        isinstance(ob, BoxSpec) and len(ob.centre) == 2
    ):
        if not robot.is_planar:
            raise ScenarioError(
                f"a planar {ob.type} ({'(y, z)' if ob.type != 'polygon' else 'polygon'}) on the "
                f"spatial robot {robot.name}; use sphere, box (x, y, z) or capsule",
                source=source,
                field=field,
            )
    elif robot.is_planar:
        raise ScenarioError(
            f"a spatial {ob.type} on the planar robot {robot.name}; use circle, box (y, z) or polygon",
            source=source,
            field=field,
        )
    if isinstance(ob, CircleSpec):
        return Circle((ob.centre[0], ob.centre[1]), ob.radius, name)
    elif isinstance(ob, PolygonSpec):
        return Polygon(tuple((v[0], v[1]) for v in ob.vertices), name)
    elif isinstance(ob, BoxSpec) and len(ob.centre) == 2:
        return Box2D(
            (ob.centre[0], ob.centre[1]),
            (ob.size[0], ob.size[1]),
            math.radians(ob.angle_deg),
            name,
        )
    elif isinstance(ob, BoxSpec):
        return Box3D(
            (ob.centre[0], ob.centre[1], ob.centre[2]),
            (ob.size[0], ob.size[1], ob.size[2]),
            name,
        )
    elif isinstance(ob, SphereSpec):
        return Sphere((ob.centre[0], ob.centre[1], ob.centre[2]), ob.radius, name)
    # the last member of ObstacleSpec's union: a capsule
    return Capsule((ob.a[0], ob.a[1], ob.a[2]), (ob.b[0], ob.b[1], ob.b[2]), ob.radius, name)


def _resolve_goal(robot: Robot, g: GoalSpec, source: str) -> Goal:
    """The goal: a configuration within the limits, or a tip position (and heading or
    direction) with as many coordinates as the robot moves in."""
    n = robot.n_joints
    goal: Goal
    if g.theta_deg is not None:
        if len(g.theta_deg) != n:
            raise ScenarioError(
                f"{len(g.theta_deg)} angles given; {robot.name} has {n} joints",
                source=source,
                field="goal.theta_deg",
            )
        try:
            check_limits(robot, np.radians(g.theta_deg), what="goal angle")
        except Exception as exc:
            raise ScenarioError(str(exc), source=source, field="goal.theta_deg") from None
        goal = ConfigGoal(
            np.radians(np.asarray(g.theta_deg, dtype=float)), math.radians(g.tolerance_deg)
        )
    else:
        assert g.tip_position is not None  # guaranteed by GoalSpec
        tp = list(g.tip_position)
        if robot.is_planar:
            if len(tp) != 2:
                raise ScenarioError(
                    f"tip_position has {len(tp)} values; {robot.name} is planar, give (y, z)",
                    source=source,
                    field="goal.tip_position",
                )
            if g.direction is not None:
                raise ScenarioError(
                    "direction is for spatial robots; give heading_deg",
                    source=source,
                    field="goal.direction",
                )
            pos = np.array([0.0, tp[0], tp[1]])
            direction = None
            if g.heading_deg is not None:
                h = math.radians(g.heading_deg)
                direction = np.array([0.0, -math.sin(h), math.cos(h)])
        else:
            if len(tp) != 3:
                raise ScenarioError(
                    f"tip_position has {len(tp)} values; {robot.name} is spatial, give (x, y, z)",
                    source=source,
                    field="goal.tip_position",
                )
            if g.heading_deg is not None:
                raise ScenarioError(
                    "heading_deg is for planar robots; give direction (x, y, z)",
                    source=source,
                    field="goal.heading_deg",
                )
            pos = np.asarray(tp, dtype=float)
            direction = (
                None
                if g.direction is None
                else np.asarray(g.direction, dtype=float) / np.linalg.norm(g.direction)
            )
        goal = TipGoal(
            pos,
            g.position_tolerance,
            direction,
            math.radians(g.heading_tolerance_deg),
            robot.is_planar,
        )
    return goal


def load_scenario(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return Scenario.load(scenario)


def demo_scenario(robot: str = "paper-prototype") -> Scenario:
    """The obstacle-avoidance demonstration for ``robot``: the built-in scenario for the
    paper's prototype; for another robot the same task (x-joints from +20° to -20° under a
    bar 3 mm below the straight tip; a disc for a planar robot)."""
    from rtrkit.model.robot import PRESETS

    if robot == "paper-prototype":
        return Scenario.load("obstacle-avoidance")
    ref = robot if robot in PRESETS else str(Path(robot).resolve())
    try:
        rb = Robot.load(ref)
    except RobotFileError as exc:
        raise ScenarioError(str(exc), field="robot") from None
    start = [20.0 if a == "x" else 0.0 for a in rb.axis_names]
    goal = [-v for v in start]
    z = rb.total_length_m - 0.003
    bar: dict[str, Any]
    if rb.is_planar:
        bar = {"type": "circle", "name": "bar", "centre": [0.0, z], "radius": 0.004}
    else:
        half = rb.total_length_m
        bar = {
            "type": "capsule",
            "name": "bar",
            "a": [-half, 0.0, z],
            "b": [half, 0.0, z],
            "radius": 0.004,
        }
    data = {
        "name": "obstacle-avoidance",
        "description": f"The paper's obstacle-avoidance demonstration adapted to {rb.name}.",
        "robot": ref,
        "start": {"theta_deg": start},
        "link_radius": 0.002,
        "obstacles": [bar],
        "goal": {"theta_deg": goal},
        "planner": {"groups": ["x"]},
    }
    return Scenario.from_dict(data, source=f"demo for {rb.name}")
