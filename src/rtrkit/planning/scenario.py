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
the field and the value (:class:`rtrkit.errors.ScenarioError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import Field, ValidationError, model_validator

from rtrkit.model.errors import RobotFileError, ScenarioError
from rtrkit.model.robot import Robot, _file_error
from rtrkit.model.spec import FrozenSpec as _Spec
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

MAX_LENGTH_M = 10.0


def _finite(values: list[float], what: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{what} has a non-finite value {v}")
        if abs(v) > MAX_LENGTH_M:
            raise ValueError(
                f"{what} has {v} m; lengths are in metres (valid up to {MAX_LENGTH_M} m)"
            )


def _coords(values: list[float], what: str, n: int, need: str) -> None:
    """Check that the point ``values`` has ``n`` finite coordinates within range
    (``need`` ends the message on a wrong count, e.g. "a circle needs (y, z)")."""
    if len(values) != n:
        raise ValueError(f"{what} has {len(values)} values; {need}")
    _finite(values, what)


class CircleSpec(_Spec):
    type: Literal["circle"]
    name: str | None = None
    centre: list[float] = Field(description="(y, z) in metres")
    radius: float = Field(gt=0, le=MAX_LENGTH_M)

    @model_validator(mode="after")
    def _check(self) -> CircleSpec:
        _coords(self.centre, "centre", 2, "a circle needs (y, z)")
        return self


class BoxSpec(_Spec):
    type: Literal["box"]
    name: str | None = None
    centre: list[float] = Field(description="(y, z) planar or (x, y, z) spatial, metres")
    size: list[float] = Field(description="full extents along the same axes, metres")
    angle_deg: float = Field(default=0.0, description="planar boxes only: rotation")

    @model_validator(mode="after")
    def _check(self) -> BoxSpec:
        if len(self.centre) not in (2, 3) or len(self.size) != len(self.centre):
            raise ValueError(
                f"centre has {len(self.centre)} and size {len(self.size)} values; "
                "give both as (y, z) for a planar robot or (x, y, z) for a spatial one"
            )
        _finite(self.centre, "centre")
        _finite(self.size, "size")
        if any(s <= 0 for s in self.size):
            raise ValueError(f"size {self.size}: every extent must be > 0 m")
        if len(self.centre) == 3 and self.angle_deg != 0.0:
            raise ValueError("angle_deg is for planar boxes; spatial boxes are axis-aligned")
        return self


class PolygonSpec(_Spec):
    type: Literal["polygon"]
    name: str | None = None
    vertices: list[list[float]] = Field(description="(y, z) vertices in metres, in order")

    @model_validator(mode="after")
    def _check(self) -> PolygonSpec:
        if len(self.vertices) < 3:
            raise ValueError(f"{len(self.vertices)} vertices given; a polygon needs at least 3")
        for i, v in enumerate(self.vertices):
            _coords(v, f"vertex {i + 1}", 2, "give (y, z)")
        va = np.asarray(self.vertices, dtype=float)
        area = 0.5 * float(
            np.sum(va[:, 0] * np.roll(va[:, 1], -1) - np.roll(va[:, 0], -1) * va[:, 1])
        )
        if abs(area) < 1e-12:
            raise ValueError("the polygon has zero area (collinear vertices)")
        return self


class SphereSpec(_Spec):
    type: Literal["sphere"]
    name: str | None = None
    centre: list[float] = Field(description="(x, y, z) in metres")
    radius: float = Field(gt=0, le=MAX_LENGTH_M)

    @model_validator(mode="after")
    def _check(self) -> SphereSpec:
        _coords(self.centre, "centre", 3, "a sphere needs (x, y, z)")
        return self


class CapsuleSpec(_Spec):
    type: Literal["capsule"]
    name: str | None = None
    a: list[float] = Field(description="(x, y, z) of one end of the axis, metres")
    b: list[float] = Field(description="(x, y, z) of the other end, metres")
    radius: float = Field(gt=0, le=MAX_LENGTH_M)

    @model_validator(mode="after")
    def _check(self) -> CapsuleSpec:
        for name in ("a", "b"):
            _coords(getattr(self, name), name, 3, "a capsule end needs (x, y, z)")
        return self


ObstacleSpec = Annotated[
    CircleSpec | BoxSpec | PolygonSpec | SphereSpec | CapsuleSpec, Field(discriminator="type")
]


class StartSpec(_Spec):
    theta_deg: list[float] | None = Field(default=None, description="default: all 0")
    locked: Literal["all"] | list[bool] = "all"
    tension_n: list[float] | None = Field(default=None, description="t1..t4, default 0")

    @model_validator(mode="after")
    def _check(self) -> StartSpec:
        if self.tension_n is not None:
            if len(self.tension_n) != 4:
                raise ValueError(f"tension_n has {len(self.tension_n)} values; give t1..t4")
            if any(t < 0 or not math.isfinite(t) for t in self.tension_n):
                raise ValueError(f"tension_n {self.tension_n}: tensions must be finite and >= 0 N")
        return self


class GoalSpec(_Spec):
    theta_deg: list[float] | None = Field(default=None, description="target configuration")
    tolerance_deg: float = Field(default=0.5, gt=0, le=10)
    tip_position: list[float] | None = Field(default=None, description="(y, z) or (x, y, z), m")
    position_tolerance: float = Field(default=0.001, gt=0, le=1.0, description="m")
    heading_deg: float | None = Field(default=None, description="planar: tip heading (= Σθ)")
    direction: list[float] | None = Field(default=None, description="spatial: tip z axis")
    heading_tolerance_deg: float = Field(default=3.0, gt=0, le=180)

    @model_validator(mode="after")
    def _check(self) -> GoalSpec:
        if (self.theta_deg is None) == (self.tip_position is None):
            raise ValueError("give exactly one of theta_deg (a configuration) or tip_position")
        if self.theta_deg is not None and (
            self.heading_deg is not None or self.direction is not None
        ):
            raise ValueError("heading_deg / direction go with tip_position, not theta_deg")
        if self.tip_position is not None:
            if len(self.tip_position) not in (2, 3):
                raise ValueError(
                    f"tip_position has {len(self.tip_position)} values; give (y, z) or (x, y, z)"
                )
            _finite(self.tip_position, "tip_position")
        if self.heading_deg is not None and self.direction is not None:
            raise ValueError("give heading_deg (planar) or direction (spatial), not both")
        if self.direction is not None:
            if len(self.direction) != 3:
                raise ValueError(f"direction has {len(self.direction)} values; give (x, y, z)")
            if not (np.linalg.norm(self.direction) > 1e-9):
                raise ValueError(f"direction {self.direction} has zero length")
        return self


class PlannerSpec(_Spec):
    """Search settings (the planner's limits)."""

    angle_step_deg: float = Field(
        default=9.0, gt=0.5, le=54.0, description="lattice of commanded group angles"
    )
    unlock_sets: Literal["group-ranges", "contiguous", "all"] = Field(
        default="group-ranges",
        description="group-ranges: a contiguous range of x-joints and/or of y-joints; "
        "contiguous: a contiguous range of joints; all: every subset",
    )
    groups: list[Literal["x", "y"]] = Field(
        default_factory=lambda: ["x", "y"],  # type: ignore[arg-type]
        description="axis groups the planner may bend",
    )
    max_steps: int = Field(default=6, ge=1, le=30)
    max_expansions: int = Field(default=6000, ge=1, le=10_000_000)
    time_limit_s: float = Field(default=20.0, gt=0, le=3600)
    sample_spacing: float = Field(default=0.0005, gt=0, le=0.01, description="m, dense check")
    weight: float = Field(
        default=2.0,
        ge=1.0,
        le=10.0,
        description="A* heuristic weight; > 1 trades optimality (plan within weight x the lattice optimum) for speed",
    )
    improve_time_s: float = Field(
        default=0.6,
        ge=0,
        le=3600,
        description="after the first plan, search again with weights 1.5, 1.2, 1 (pruned by the "
        "plan's cost) for at most this long",
    )
    goal_candidates: int = Field(
        default=8, ge=1, le=100, description="tip goals: final configurations tried"
    )
    lock_failure: Literal["ignore", "avoid"] = Field(
        default="ignore",
        description="avoid: keep only steps whose single-lock failures stay collision-free "
        "(rtrkit.planning.safety); falls back to ignore when no such plan exists",
    )
    seed: int = 0


class ScenarioSpec(_Spec):
    name: str = Field(min_length=1)
    description: str = ""
    robot: str = Field(description="preset name or robot file path")
    start: StartSpec = StartSpec()
    link_radius: float = Field(default=0.002, ge=0, le=1.0, description="m")
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    goal: GoalSpec
    planner: PlannerSpec = PlannerSpec()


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
            err = _file_error(exc, source)
            raise ScenarioError(err.detail, source=source, field=err.field) from None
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
        path = Path(key)
        if not path.exists() or path.is_dir():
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
    n = robot.n_joints
    # start state
    st = spec.start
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
    # obstacles
    obstacles: list[Obstacle] = []
    for i, ob in enumerate(spec.obstacles):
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
            obstacles.append(Circle((ob.centre[0], ob.centre[1]), ob.radius, name))
        elif isinstance(ob, PolygonSpec):
            obstacles.append(Polygon(tuple((v[0], v[1]) for v in ob.vertices), name))
        elif isinstance(ob, BoxSpec) and len(ob.centre) == 2:
            obstacles.append(
                Box2D(
                    (ob.centre[0], ob.centre[1]),
                    (ob.size[0], ob.size[1]),
                    math.radians(ob.angle_deg),
                    name,
                )
            )
        elif isinstance(ob, BoxSpec):
            obstacles.append(
                Box3D(
                    (ob.centre[0], ob.centre[1], ob.centre[2]),
                    (ob.size[0], ob.size[1], ob.size[2]),
                    name,
                )
            )
        elif isinstance(ob, SphereSpec):
            obstacles.append(Sphere((ob.centre[0], ob.centre[1], ob.centre[2]), ob.radius, name))
        elif isinstance(ob, CapsuleSpec):
            obstacles.append(
                Capsule((ob.a[0], ob.a[1], ob.a[2]), (ob.b[0], ob.b[1], ob.b[2]), ob.radius, name)
            )
    model = CollisionModel(robot, tuple(obstacles), spec.link_radius)
    # goal
    g = spec.goal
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


def load_scenario(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return Scenario.load(scenario)


# ---- built-in scenarios ---------------------------------------------------------------------


def _channel_walls(
    points_m: list[list[float]], half_width_m: float, thickness_m: float
) -> list[list[list[float]]]:
    """Two wall polygons hugging a polyline (y, z) on both sides (for confined-channel)."""
    pts = np.asarray(points_m, dtype=float)
    seg = np.diff(pts, axis=0)
    nrm = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    # vertex normals: mean of the adjacent segment normals, scaled to keep the offset
    vn = np.vstack([nrm[:1], 0.5 * (nrm[:-1] + nrm[1:]), nrm[-1:]])
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    walls = []
    for side in (1.0, -1.0):
        inner = pts + side * half_width_m * vn
        outer = pts + side * (half_width_m + thickness_m) * vn
        poly = np.vstack([inner, outer[::-1]])
        walls.append([[round(float(a), 6), round(float(b), 6)] for a, b in poly])
    return walls


def _builtin_scenarios() -> dict[str, str]:
    channel = [
        [0.0, -0.004],
        [0.0, 0.005],
        [-0.00342, 0.0144],
        [-0.00985, 0.0221],
        [-0.0185, 0.0271],
        [-0.0284, 0.0288],
    ]
    left, right = _channel_walls(channel, 0.0035, 0.003)
    docs = {
        "obstacle-avoidance": {
            "name": "obstacle-avoidance",
            "description": "The paper's first demonstration, reconstructed for paper-prototype: the "
            "robot leans to one side (x-joints at +20°) and must reach the mirrored posture (-20°) "
            "under a bar across its top; swinging straight across hits the bar, so it contracts, "
            "swings across and extends. Motion in the y-z plane (x-joints only), as in the paper's figure.",
            "robot": "paper-prototype",
            "start": {"theta_deg": [20, 0, 20, 0, 20, 0, 20]},
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "capsule",
                    "name": "bar",
                    "a": [-0.08, 0.0, 0.072],
                    "b": [0.08, 0.0, 0.072],
                    "radius": 0.004,
                }
            ],
            "goal": {"theta_deg": [-20, 0, -20, 0, -20, 0, -20]},
            "planner": {"groups": ["x"]},
        },
        "target-alignment": {
            "name": "target-alignment",
            "description": "The paper's second demonstration, reconstructed for paper-prototype: "
            "from the straight posture, bring the tip to a target point and align the tip's z axis "
            "with the target's direction, around two balls in the way (spatial: both axis groups).",
            "robot": "paper-prototype",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "sphere",
                    "name": "ball-1",
                    "centre": [0.012, -0.010, 0.066],
                    "radius": 0.006,
                },
                {
                    "type": "sphere",
                    "name": "ball-2",
                    "centre": [0.032, -0.012, 0.034],
                    "radius": 0.006,
                },
            ],
            "goal": {
                "tip_position": [0.027, -0.0329, 0.0517],
                "position_tolerance": 0.0015,
                "direction": [0.475, -0.87, 0.134],
                "heading_tolerance_deg": 5,
            },
        },
        "narrow-gap": {
            "name": "narrow-gap",
            "description": "planar-7 stands in a 7 mm gap between two pins at 50 mm height (links "
            "4 mm thick: 1.5 mm to spare each side), so the joints below the gap can hardly move; "
            "the tip must reach a point to the left above the pins, past a third pin.",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {"type": "circle", "name": "pin-left", "centre": [-0.0085, 0.05], "radius": 0.0035},
                {"type": "circle", "name": "pin-right", "centre": [0.0085, 0.05], "radius": 0.0035},
                {"type": "circle", "name": "cap", "centre": [0.012, 0.075], "radius": 0.004},
            ],
            "goal": {"tip_position": [-0.02, 0.06], "position_tolerance": 0.0015},
        },
        "both-sides": {
            "name": "both-sides",
            "description": "planar-7 between two posts (one on each side of its middle) and under a "
            "third one: the proximal joints can hardly bend, the distal ones must curl right "
            "without sweeping through the post above.",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "circle",
                    "name": "post-left",
                    "centre": [-0.0135, 0.03],
                    "radius": 0.0065,
                },
                {
                    "type": "circle",
                    "name": "post-right",
                    "centre": [0.0135, 0.03],
                    "radius": 0.0065,
                },
                {"type": "circle", "name": "post-top", "centre": [0.012, 0.071], "radius": 0.005},
            ],
            "goal": {"theta_deg": [0, 0, 0, -30, -30, -30, -30]},
        },
        "tip-behind-obstacle": {
            "name": "tip-behind-obstacle",
            "description": "planar-7 must reach over a wall and point its tip down at a target "
            "behind it (tip goal with heading).",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "polygon",
                    "name": "wall",
                    "vertices": [
                        [0.014, 0.0],
                        [0.02, 0.0],
                        [0.02, 0.03],
                        [0.017, 0.034],
                        [0.014, 0.03],
                    ],
                },
            ],
            "goal": {
                "tip_position": [0.03, 0.02],
                "position_tolerance": 0.0015,
                "heading_deg": -150,
                "heading_tolerance_deg": 15,
            },
        },
        "confined-channel": {
            "name": "confined-channel",
            "description": "The paper's confined-space figure: planar-7 has followed a curved channel "
            "(joints 1-4 locked at 20°, walls 3.5 mm from its centre line up to joint 5); only the "
            "distal joints can still move, and the tip must reach a point outside the channel.",
            "robot": "planar-7",
            "start": {"theta_deg": [20, 20, 20, 20, 0, 0, 0]},
            "link_radius": 0.002,
            "obstacles": [
                {"type": "polygon", "name": "channel-wall-a", "vertices": left},
                {"type": "polygon", "name": "channel-wall-b", "vertices": right},
            ],
            "goal": {"tip_position": [-0.0476, 0.0083], "position_tolerance": 0.0015},
        },
    }
    return {k: yaml.safe_dump(v, sort_keys=False) for k, v in docs.items()}


#: Built-in scenarios, usable by name wherever a scenario file is accepted.
SCENARIOS: dict[str, str] = _builtin_scenarios()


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
