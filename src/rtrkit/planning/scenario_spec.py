"""The scenario file's schema: validated field by field (pydantic), before any robot is known.

The format is described in :mod:`rtrkit.planning.scenario`, which resolves a
:class:`ScenarioSpec` against its robot (joint counts, planar or spatial obstacles, limits)
into a :class:`~rtrkit.planning.scenario.Scenario`. Lengths are metres and are refused
beyond :data:`MAX_LENGTH_M` (a value in millimetres is the usual mistake); angles are
degrees (fields ending in ``_deg``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from rtrkit.model.spec import FrozenSpec as _Spec

__all__ = [
    "MAX_LENGTH_M",
    "BoxSpec",
    "CapsuleSpec",
    "CircleSpec",
    "GoalSpec",
    "ObstacleSpec",
    "PlannerSpec",
    "PolygonSpec",
    "ScenarioSpec",
    "SphereSpec",
    "StartSpec",
]

MAX_LENGTH_M = 10.0
IMPROVE_EXPANSIONS = 200
"""default ``planner.improve_expansions``: the improvement passes' expansion budget (all
passes together). It replaced the wall-clock ``improve_time_s: 0.6``: on the built-ins it
completes every pass where 0.6 s did on an idle machine (docs/planning.md, "The search")."""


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
    """A planar disc (planar robots)."""

    type: Literal["circle"] = Field(description="planar disc")
    name: str | None = Field(default=None, description="label in tables and plots")
    centre: list[float] = Field(
        description="(y, z) of the centre. Unit: m. Range: 2 numbers, each in [-10, 10]."
    )
    radius: float = Field(gt=0, le=MAX_LENGTH_M, description="Unit: m.")

    @model_validator(mode="after")
    def _check(self) -> CircleSpec:
        _coords(self.centre, "centre", 2, "a circle needs (y, z)")
        return self


class BoxSpec(_Spec):
    """A rectangle (planar robots, may be rotated) or an axis-aligned box (spatial)."""

    type: Literal["box"] = Field(description="rectangle (planar) or axis-aligned box (spatial)")
    name: str | None = Field(default=None, description="label in tables and plots")
    centre: list[float] = Field(
        description="(y, z) for a planar robot or (x, y, z) for a spatial one. Unit: m. "
        "Range: 2 or 3 numbers, each in [-10, 10]."
    )
    size: list[float] = Field(
        description="full extents along the same axes as centre. Unit: m. Range: as many "
        "numbers as centre, each in (0, 10]."
    )
    angle_deg: float = Field(
        default=0.0,
        description="rotation in the y-z plane, planar boxes only (spatial: 0). Unit: deg.",
    )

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
    """A planar polygon (planar robots)."""

    type: Literal["polygon"] = Field(description="planar polygon")
    name: str | None = Field(default=None, description="label in tables and plots")
    vertices: list[list[float]] = Field(
        description="(y, z) vertices in order, enclosing a non-zero area. Unit: m. "
        "Range: >= 3 vertices, each coordinate in [-10, 10]."
    )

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
    """A ball (spatial robots)."""

    type: Literal["sphere"] = Field(description="ball")
    name: str | None = Field(default=None, description="label in tables and plots")
    centre: list[float] = Field(
        description="(x, y, z) of the centre. Unit: m. Range: 3 numbers, each in [-10, 10]."
    )
    radius: float = Field(gt=0, le=MAX_LENGTH_M, description="Unit: m.")

    @model_validator(mode="after")
    def _check(self) -> SphereSpec:
        _coords(self.centre, "centre", 3, "a sphere needs (x, y, z)")
        return self


class CapsuleSpec(_Spec):
    """A segment swept by a ball (spatial robots)."""

    type: Literal["capsule"] = Field(description="segment a-b swept by a ball of radius")
    name: str | None = Field(default=None, description="label in tables and plots")
    a: list[float] = Field(
        description="(x, y, z) of one end of the axis. Unit: m. Range: 3 numbers, each in "
        "[-10, 10]."
    )
    b: list[float] = Field(
        description="(x, y, z) of the other end. Unit: m. Range: 3 numbers, each in [-10, 10]."
    )
    radius: float = Field(gt=0, le=MAX_LENGTH_M, description="Unit: m.")

    @model_validator(mode="after")
    def _check(self) -> CapsuleSpec:
        for name in ("a", "b"):
            _coords(getattr(self, name), name, 3, "a capsule end needs (x, y, z)")
        return self


ObstacleSpec = Annotated[
    CircleSpec | BoxSpec | PolygonSpec | SphereSpec | CapsuleSpec, Field(discriminator="type")
]


class StartSpec(_Spec):
    """The start state (default: straight, every joint locked, no tension)."""

    theta_deg: list[float] | None = Field(
        default=None,
        description="start angle of every joint; null = all 0. Unit: deg. Range: N numbers, "
        "each within the joint's limit.",
    )
    locked: Literal["all"] | list[bool] = Field(
        default="all", description="'all', or one true/false per joint (N)"
    )
    tension_n: list[float] | None = Field(
        default=None,
        description="tensions t1..t4 held at the start; null = 0. Unit: N. Range: 4 numbers, "
        "each finite and >= 0.",
    )

    @model_validator(mode="after")
    def _check(self) -> StartSpec:
        if self.tension_n is not None:
            if len(self.tension_n) != 4:
                raise ValueError(f"tension_n has {len(self.tension_n)} values; give t1..t4")
            if any(t < 0 or not math.isfinite(t) for t in self.tension_n):
                raise ValueError(f"tension_n {self.tension_n}: tensions must be finite and >= 0 N")
        return self


class GoalSpec(_Spec):
    """A configuration (theta_deg) or a tip position (tip_position): exactly one."""

    theta_deg: list[float] | None = Field(
        default=None,
        description="target configuration (exclusive with tip_position). Unit: deg. "
        "Range: N numbers, each within the joint's limit.",
    )
    tolerance_deg: float = Field(
        default=0.5, gt=0, le=10, description="per-joint tolerance of theta_deg. Unit: deg."
    )
    tip_position: list[float] | None = Field(
        default=None,
        description="target tip point, (y, z) planar or (x, y, z) spatial (exclusive with "
        "theta_deg). Unit: m. Range: 2 or 3 numbers, each in [-10, 10].",
    )
    position_tolerance: float = Field(
        default=0.001, gt=0, le=1.0, description="distance tolerance of tip_position. Unit: m."
    )
    heading_deg: float | None = Field(
        default=None,
        description="planar, with tip_position: tip heading (= the sum of the joint angles); "
        "null = any. Unit: deg.",
    )
    direction: list[float] | None = Field(
        default=None,
        description="spatial, with tip_position: the tip's z axis; null = any. Unit: 1. "
        "Range: 3 numbers, not all 0 (normalised).",
    )
    heading_tolerance_deg: float = Field(
        default=3.0,
        gt=0,
        le=180,
        description="tolerance of heading_deg / direction. Unit: deg.",
    )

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
        default=9.0,
        gt=0.5,
        le=54.0,
        description="lattice spacing of the commanded group angles. Unit: deg.",
    )
    unlock_sets: Literal["group-ranges", "contiguous", "all"] = Field(
        default="group-ranges",
        description="group-ranges: a contiguous range of x-joints and/or of y-joints; "
        "contiguous: a contiguous range of joints; all: every subset",
    )
    groups: list[Literal["x", "y"]] = Field(
        default_factory=lambda: ["x", "y"],  # type: ignore[arg-type]
        description="axis groups the planner may bend. Range: a list of x and/or y.",
    )
    max_steps: int = Field(default=6, ge=1, le=30, description="most steps in a plan")
    max_expansions: int = Field(
        default=6000, ge=1, le=10_000_000, description="most lattice states expanded"
    )
    time_limit_s: float = Field(
        default=120.0,
        gt=0,
        le=3600,
        description="s, a wall-clock safety net over the whole planning (search, suffix plans, "
        "improvement passes): the work is bounded by counts (max_expansions, "
        "improve_expansions), and a plan the clock cut short says so (stopped_by: time_limit)",
    )
    sample_spacing: float = Field(
        default=0.0005,
        gt=0,
        le=0.01,
        description="spacing of the collision check's samples along every motion. Unit: m.",
    )
    weight: float = Field(
        default=2.0,
        ge=1.0,
        le=10.0,
        description="A* heuristic weight; > 1 trades optimality (plan within weight x the lattice optimum) for speed",
    )
    improve_expansions: int = Field(
        default=IMPROVE_EXPANSIONS,
        ge=0,
        le=10_000_000,
        description="after the first plan, search again with weights 1.5, 1.2, 1 (pruned by the "
        "plan's cost) for at most this many expansions in all (a count: the same plan on any "
        "machine); 0: no improvement passes",
    )
    goal_candidates: int = Field(
        default=8,
        ge=1,
        le=100,
        description="tip goals: final configurations whose angles join the lattice",
    )
    method: Literal["lattice", "refine", "continuous"] = Field(
        default="refine",
        description="lattice: A* on the angle lattice only (the planner before issue 14); "
        "refine: the lattice plus continuous goal shots from every state and a sampled goal "
        "set; continuous: refine on lattice_expansions, then a seeded tree of steps with "
        "continuous commanded angles (rtrkit.planning.continuous) on tree_samples",
    )
    lattice_expansions: int = Field(
        default=100,
        ge=0,
        le=10_000_000,
        description="method continuous: the expansions of its first stage (method refine's "
        "search, within max_expansions) before the tree; 0: the tree alone",
    )
    tree_samples: int = Field(
        default=1000,
        ge=0,
        le=1_000_000,
        description="method continuous: samples (tree extensions) of the continuous tree, a "
        "count with planner.seed (the same plan on any machine)",
    )
    tree_improve_samples: int = Field(
        default=300,
        ge=0,
        le=1_000_000,
        description="method continuous: after the tree's first plan, at most this many more "
        "samples improve it (within tree_samples); a count",
    )
    goal_samples: int = Field(
        default=300,
        ge=1,
        le=5000,
        description="method refine, tip goals: goal configurations sampled over the goal set "
        "(the first goal_candidates ranked by fewest joints changed, the rest farthest-point)",
    )
    empty_goal_set: Literal["refuse", "search"] = Field(
        default="refuse",
        description="method refine, tip goals, when no sampled goal configuration is clear: "
        "refuse at once (default), or search with goal and two-step shots alone (for a goal "
        "set thinner than the samples; a goal that is really unreachable then costs the "
        "whole time_limit_s)",
    )
    lock_failure: Literal["ignore", "avoid"] = Field(
        default="ignore",
        description="avoid: keep only steps whose single-lock failures stay collision-free "
        "(rtrkit.planning.safety); falls back to ignore when no such plan exists",
    )
    relax: bool = Field(
        default=True,
        description="methods lattice and refine: a step whose motion is not certified may "
        "first pay out (relax) the tendons of the groups it unlocks under tension, so its "
        "joints snap under less tension, at the pack time of that move (docs/model.md)",
    )
    seed: int = Field(
        default=0,
        description="seed of the goal sampling (method refine) and of the tree's samples "
        "(method continuous)",
    )

    improve_time_s: float | None = Field(
        default=None,
        ge=0,
        le=3600,
        exclude=True,
        description="retired (a wall-clock budget made plans depend on the machine's speed): 0 "
        "still means improve_expansions: 0; another value is ignored (improve_expansions "
        "bounds the passes) and the plan's notes say so",
    )

    @model_validator(mode="after")
    def _retired_time_budget(self) -> PlannerSpec:
        """``improve_time_s: 0`` means no improvement passes; with a non-zero
        ``improve_expansions`` it is a contradiction."""
        if self.improve_time_s == 0 and "improve_expansions" not in self.model_fields_set:
            object.__setattr__(self, "improve_expansions", 0)
        elif self.improve_time_s == 0 and self.improve_expansions != 0:
            raise ValueError(
                "improve_time_s = 0 (retired: no improvement passes) contradicts "
                f"improve_expansions = {self.improve_expansions}; give improve_expansions alone "
                "(0 to 10000000 expansions)"
            )
        return self


class ScenarioSpec(_Spec):
    """The whole scenario file."""

    name: str = Field(min_length=1, description="the scenario's name")
    description: str = Field(default="", description="free text for people")
    robot: str = Field(
        description="robot preset name, or robot file path (relative to the scenario file)"
    )
    start: StartSpec = Field(default=StartSpec(), description="the start state")
    link_radius: float = Field(
        default=0.002, ge=0, le=MAX_LENGTH_M, description="the links' capsule radius. Unit: m."
    )
    obstacles: list[ObstacleSpec] = Field(
        default_factory=list,
        description="circle, box, polygon (planar robots), sphere, box, capsule (spatial); "
        "planar coordinates are (y, z), spatial (x, y, z), base frame",
    )
    goal: GoalSpec = Field(description="where to go: a configuration or a tip position")
    planner: PlannerSpec = Field(default=PlannerSpec(), description="search settings")
