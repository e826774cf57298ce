"""Collision model: the robot's links as capsules against obstacles.

Every link is a capsule of radius ``link_radius_m`` around its centre-line segment
(:func:`link_segments`): the base link from the base hole plane to joint 1, link n from
joint n to joint n+1, the distal link from joint N to the tip point. Obstacles:

* planar robots (the robot moves in the base y-z plane; obstacle coordinates are
  ``(y, z)`` in metres): :class:`Circle`, :class:`Box2D` (centre, full size, rotation),
  :class:`Polygon` (any simple polygon, convex or not);
* spatial robots (base-frame ``(x, y, z)``): :class:`Sphere`, :class:`Box3D`
  (axis-aligned, centre and full size), :class:`Capsule` (segment ``a``–``b`` and radius).

The *clearance* of a link to an obstacle is the distance between the link's segment and
the obstacle's solid minus the link radius (negative = penetration; <= 0 counts as a
collision, so touching is a collision). All distance kernels are pure vectorised numpy
over any leading batch shape:

* point–segment, segment–segment (2-D and 3-D, closed form after Ericson, *Real-Time
  Collision Detection* §5.1.9), segment–polygon (0 when the segment crosses an edge or
  lies inside, by the crossing-number test);
* segment–axis-aligned-box in 3-D by golden-section search of the distance along the
  segment (the distance from a point to a convex set is convex, so its restriction to a
  segment is a convex function of the segment parameter; 60 golden-section iterations
  narrow the parameter to 0.618^60 ≈ 3e-13 of the segment, a distance error below
  1e-13 m for links shorter than 1 m).

Self-collision between links is not modelled (with the ±54° limits of the presets,
non-adjacent links of a short chain cannot meet).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model._jit import numba_available
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.planning import _collision_kernel as _ck

FloatArray = NDArray[np.float64]

GOLDEN_ITERATIONS = 60


def compiled() -> bool:
    """Whether the clearances and the motion certificate run compiled
    (:mod:`rtrkit.planning._collision_kernel`: numba installed, ``RTRKIT_NO_NUMBA`` unset);
    otherwise the numpy kernels of this module run (the same formulas)."""
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = numba_available()
    return _COMPILED


_COMPILED: bool | None = None


def _checked(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    t = np.asarray(theta_rad, dtype=float)
    if t.ndim == 0 or t.shape[-1] != robot.n_joints:
        raise CommandError(f"joint angles have shape {t.shape}; expected (..., {robot.n_joints})")
    return t


# ---- obstacles ------------------------------------------------------------------------------


class _PlanarObstacle:
    """Mixin of the planar obstacles (coordinates ``(y, z)`` in the base y-z plane)."""

    @property
    def planar(self) -> bool:
        return True


class _SpatialObstacle:
    """Mixin of the spatial obstacles (base-frame coordinates ``(x, y, z)``)."""

    @property
    def planar(self) -> bool:
        return False


@dataclass(frozen=True)
class Circle(_PlanarObstacle):
    """Planar disc: centre ``(y, z)`` (m), radius (m)."""

    centre_m: tuple[float, float]
    radius_m: float
    name: str = "circle"
    kind: str = field(default="circle", init=False)

    def describe(self) -> dict[str, Any]:
        return {
            "type": "circle",
            "name": self.name,
            "centre_m": list(self.centre_m),
            "size_m": [2 * self.radius_m, 2 * self.radius_m],
            "radius_m": self.radius_m,
        }


@dataclass(frozen=True)
class Box2D(_PlanarObstacle):
    """Planar rectangle: centre ``(y, z)``, full size ``(width along y, height along z)``,
    rotated by ``angle_rad`` (counter-clockwise from +y toward +z)."""

    centre_m: tuple[float, float]
    size_m: tuple[float, float]
    angle_rad: float = 0.0
    name: str = "box"
    kind: str = field(default="box", init=False)

    def vertices(self) -> FloatArray:
        """(4, 2) corners, counter-clockwise."""
        hw, hh = 0.5 * self.size_m[0], 0.5 * self.size_m[1]
        local = np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]])
        c, s = np.cos(self.angle_rad), np.sin(self.angle_rad)
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.asarray(self.centre_m)

    def describe(self) -> dict[str, Any]:
        return {
            "type": "box",
            "name": self.name,
            "centre_m": list(self.centre_m),
            "size_m": list(self.size_m),
            "angle_deg": float(np.degrees(self.angle_rad)),
            "vertices_m": self.vertices().tolist(),
        }


@dataclass(frozen=True)
class Polygon(_PlanarObstacle):
    """Planar simple polygon (convex or not), vertices ``(m, 2)`` as ``(y, z)``."""

    vertices_m: tuple[tuple[float, float], ...]
    name: str = "polygon"
    kind: str = field(default="polygon", init=False)

    def vertices(self) -> FloatArray:
        return np.asarray(self.vertices_m, dtype=float)

    def describe(self) -> dict[str, Any]:
        v = self.vertices()
        lo, hi = v.min(axis=0), v.max(axis=0)
        return {
            "type": "polygon",
            "name": self.name,
            "centre_m": (0.5 * (lo + hi)).tolist(),
            "size_m": (hi - lo).tolist(),
            "vertices_m": v.tolist(),
        }


@dataclass(frozen=True)
class Sphere(_SpatialObstacle):
    """Ball: centre ``(x, y, z)`` (m), radius (m)."""

    centre_m: tuple[float, float, float]
    radius_m: float
    name: str = "sphere"
    kind: str = field(default="sphere", init=False)

    def describe(self) -> dict[str, Any]:
        d = 2 * self.radius_m
        return {
            "type": "sphere",
            "name": self.name,
            "centre_m": list(self.centre_m),
            "size_m": [d, d, d],
            "radius_m": self.radius_m,
        }


@dataclass(frozen=True)
class Box3D(_SpatialObstacle):
    """Axis-aligned box: centre ``(x, y, z)``, full size ``(sx, sy, sz)`` (m)."""

    centre_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    name: str = "box"
    kind: str = field(default="box", init=False)

    def describe(self) -> dict[str, Any]:
        return {
            "type": "box",
            "name": self.name,
            "centre_m": list(self.centre_m),
            "size_m": list(self.size_m),
        }


@dataclass(frozen=True)
class Capsule(_SpatialObstacle):
    """Capsule: segment ``a``–``b`` (base frame, m) swept by a ball of ``radius_m``."""

    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    radius_m: float
    name: str = "capsule"
    kind: str = field(default="capsule", init=False)

    def describe(self) -> dict[str, Any]:
        a, b = np.asarray(self.a_m), np.asarray(self.b_m)
        lo = np.minimum(a, b) - self.radius_m
        hi = np.maximum(a, b) + self.radius_m
        return {
            "type": "capsule",
            "name": self.name,
            "centre_m": (0.5 * (a + b)).tolist(),
            "size_m": (hi - lo).tolist(),
            "a_m": list(self.a_m),
            "b_m": list(self.b_m),
            "radius_m": self.radius_m,
        }


Obstacle = Circle | Box2D | Polygon | Sphere | Box3D | Capsule


# ---- distance kernels -----------------------------------------------------------------------


def _dot(u: FloatArray, v: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", u, v)


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance from points ``p`` to segments ``a``–``b``; (..., d) broadcasting -> (...)."""
    p, a, b = (np.asarray(x, dtype=float) for x in (p, a, b))
    ab = b - a
    den = _dot(ab, ab)
    t = np.clip(_dot(p - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    t = np.where(den > 0, t, 0.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def _cross2(u: FloatArray, v: FloatArray) -> FloatArray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def segment_segment_distance_2d(
    p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike
) -> FloatArray:
    """Distance between 2-D segments ``p0``–``p1`` and ``q0``–``q1``: (..., 2) -> (...).

    0 when they cross (opposite orientation signs on both); otherwise the least of the
    four endpoint-to-segment distances (which also covers touching and collinear overlap).
    """
    p0, p1, q0, q1 = (np.asarray(x, dtype=float) for x in (p0, p1, q0, q1))
    d = np.minimum(
        np.minimum(point_segment_distance(p0, q0, q1), point_segment_distance(p1, q0, q1)),
        np.minimum(point_segment_distance(q0, p0, p1), point_segment_distance(q1, p0, p1)),
    )
    o1 = _cross2(p1 - p0, q0 - p0)
    o2 = _cross2(p1 - p0, q1 - p0)
    o3 = _cross2(q1 - q0, p0 - q0)
    o4 = _cross2(q1 - q0, p1 - q0)
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    return np.where(crossing, 0.0, d)


def points_in_polygon(p: ArrayLike, vertices: ArrayLike) -> NDArray[np.bool_]:
    """Crossing-number test: points (..., 2) inside the polygon (m, 2)? -> (...)."""
    pts = np.asarray(p, dtype=float)
    v = np.asarray(vertices, dtype=float)
    a = v
    b = np.roll(v, -1, axis=0)
    y = pts[..., None, 1]
    x = pts[..., None, 0]
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    hits = straddle & (x < x_cross)
    return np.asarray(np.count_nonzero(hits, axis=-1) % 2 == 1)


def segment_polygon_distance(a: ArrayLike, b: ArrayLike, vertices: ArrayLike) -> FloatArray:
    """Distance from 2-D segments ``a``–``b`` (..., 2) to a solid polygon (m, 2) -> (...).

    0 when the segment crosses the boundary or lies inside.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    v = np.asarray(vertices, dtype=float)
    e0, e1 = v, np.roll(v, -1, axis=0)
    d = segment_segment_distance_2d(a[..., None, :], b[..., None, :], e0, e1).min(axis=-1)
    inside = points_in_polygon(a, v)
    return np.where(inside, 0.0, d)


def segment_segment_distance_3d(
    p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike
) -> FloatArray:
    """Distance between 3-D segments (..., 3) -> (...), closed form (Ericson §5.1.9),
    with the parallel and degenerate (point) cases handled."""
    p0, p1, q0, q1 = (np.asarray(x, dtype=float) for x in (p0, p1, q0, q1))
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    a, e, f, c, b = np.broadcast_arrays(a, e, f, c, b)
    eps = 1e-300
    denom = a * e - b * b
    safe_a = np.where(a > eps, a, 1.0)
    safe_e = np.where(e > eps, e, 1.0)
    # General case; parallel (denom ~ 0) picks s = 0 and lets the t-clamp fix it.
    par = denom <= 1e-12 * np.maximum(a * e, eps)
    s = np.where(par, 0.0, np.clip((b * f - c * e) / np.where(par, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / safe_e
    s = np.where(
        t < 0,
        np.clip(-c / safe_a, 0.0, 1.0),
        np.where(t > 1, np.clip((b - c) / safe_a, 0.0, 1.0), s),
    )
    t = np.clip(t, 0.0, 1.0)
    # Degenerate segments.
    s = np.where(a <= eps, 0.0, s)
    t = np.where(e <= eps, 0.0, np.where(a <= eps, np.clip(f / safe_e, 0.0, 1.0), t))
    s = np.where((e <= eps) & (a > eps), np.clip(-c / safe_a, 0.0, 1.0), s)
    cp = p0 + s[..., None] * d1
    cq = q0 + t[..., None] * d2
    return np.linalg.norm(cp - cq, axis=-1)


def point_box_distance(p: ArrayLike, centre: ArrayLike, half: ArrayLike) -> FloatArray:
    """Distance from points (..., d) to an axis-aligned solid box (0 inside) -> (...)."""
    q = np.abs(np.asarray(p, dtype=float) - np.asarray(centre, dtype=float)) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1)


def segment_box_distance_3d(
    a: ArrayLike, b: ArrayLike, centre: ArrayLike, half: ArrayLike
) -> FloatArray:
    """Distance from segments (..., 3) to an axis-aligned box (golden section, convex)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    inv_phi = (np.sqrt(5.0) - 1.0) / 2.0
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    lo = np.zeros(shape)
    hi = np.ones(shape)

    def f(t: FloatArray) -> FloatArray:
        return point_box_distance(a + t[..., None] * ab, centre, half)

    x1 = hi - inv_phi * (hi - lo)
    x2 = lo + inv_phi * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(GOLDEN_ITERATIONS):
        left = f1 <= f2  # minimum in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1 = hi - inv_phi * (hi - lo)
        nx2 = lo + inv_phi * (hi - lo)
        x1, x2 = nx1, nx2
        f1, f2 = f(x1), f(x2)
    best = np.minimum(np.minimum(f1, f2), np.minimum(f(np.zeros(shape)), f(np.ones(shape))))
    return np.asarray(best)


# ---- the robot's links ----------------------------------------------------------------------


def backbone_points(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Centre-line points (..., n_joints + 2, 3): base, joints 1..N, tip (base frame).

    Column-update forward kinematics (``R · Rot_x(θ)`` changes columns y and z only,
    ``R · Rot_y(θ)`` columns x and z); equal to :func:`rtrkit.model.kinematics.link_frames`
    (tested), several times faster on large batches.
    """
    t = np.asarray(theta_rad, dtype=float)
    if t.ndim == 0 or t.shape[-1] != robot.n_joints:
        raise CommandError(f"joint angles have shape {t.shape}; expected (..., {robot.n_joints})")
    batch = t.shape[:-1]
    flat = t.reshape(-1, robot.n_joints)
    m = flat.shape[0]
    n = robot.n_joints
    cx = np.zeros((m, 3))
    cy = np.zeros((m, 3))
    cz = np.zeros((m, 3))
    cx[:, 0] = 1.0
    cy[:, 1] = 1.0
    cz[:, 2] = 1.0
    pts = np.zeros((m, n + 2, 3))
    c_all, s_all = np.cos(flat), np.sin(flat)
    p = np.zeros((m, 3))
    for j in range(n):
        p = p + (robot.d3 if j == 0 else robot.pitch_m) * cz
        pts[:, j + 1] = p
        c = c_all[:, j : j + 1]
        s = s_all[:, j : j + 1]
        if robot.axis_index[j] == 0:
            cy, cz = c * cy + s * cz, c * cz - s * cy
        else:
            cx, cz = c * cx - s * cz, s * cx + c * cz
    pts[:, n + 1] = p + robot.tip_offset_m * cz
    return pts.reshape((*batch, n + 2, 3))


def link_segments(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Centre-line segment of every link: (..., n_joints + 1, 2, 3) endpoints, base frame.

    Segment 0: base hole plane centre to joint 1; segment n: joint n to joint n+1; the last:
    joint N to the tip point.
    """
    pts = backbone_points(robot, theta_rad)
    return np.stack([pts[..., :-1, :], pts[..., 1:, :]], axis=-2)


def obstacle_distance(obstacle: Obstacle, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from segments ``a``–``b`` (..., 3) to one obstacle's solid -> (...).

    Planar obstacles read the (y, z) components.
    """
    if isinstance(obstacle, Circle):
        return (
            point_segment_distance(np.asarray(obstacle.centre_m), a[..., 1:], b[..., 1:])
            - obstacle.radius_m
        )
    if isinstance(obstacle, Box2D | Polygon):
        return segment_polygon_distance(a[..., 1:], b[..., 1:], obstacle.vertices())
    if isinstance(obstacle, Sphere):
        return point_segment_distance(np.asarray(obstacle.centre_m), a, b) - obstacle.radius_m
    if isinstance(obstacle, Box3D):
        return segment_box_distance_3d(a, b, obstacle.centre_m, 0.5 * np.asarray(obstacle.size_m))
    if isinstance(obstacle, Capsule):
        return (
            segment_segment_distance_3d(a, b, np.asarray(obstacle.a_m), np.asarray(obstacle.b_m))
            - obstacle.radius_m
        )
    raise CommandError(f"unknown obstacle type {type(obstacle).__name__}")


@dataclass(frozen=True)
class Contact:
    """Where a configuration comes closest: obstacle index and name, link index (0 = base
    link, n = link n), clearance (m, <= 0 is a collision)."""

    obstacle: int
    obstacle_name: str
    link: int
    clearance_m: float


@dataclass(frozen=True)
class CollisionModel:
    """A robot's links as capsules of ``link_radius_m`` among ``obstacles``."""

    robot: Robot
    obstacles: tuple[Obstacle, ...]
    link_radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not (self.link_radius_m >= 0.0) or not np.isfinite(self.link_radius_m):
            raise CommandError(f"link_radius_m is {self.link_radius_m}; it must be >= 0 m")
        for i, ob in enumerate(self.obstacles):
            if ob.planar != self.robot.is_planar:
                what = "planar" if ob.planar else "spatial"
                raise CommandError(
                    f"obstacle {i + 1} ({ob.kind} {ob.name!r}) is {what}, but {self.robot.name} is "
                    f"{'planar' if self.robot.is_planar else 'spatial'} "
                    "(planar: circle, box, polygon; spatial: sphere, box, capsule)"
                )

    @functools.cached_property
    def _round_idx(self) -> NDArray[np.int64]:
        return np.array(
            [i for i, o in enumerate(self.obstacles) if isinstance(o, Circle | Sphere)],
            dtype=np.int64,
        )

    @functools.cached_property
    def _other_idx(self) -> list[int]:
        return [i for i, o in enumerate(self.obstacles) if not isinstance(o, Circle | Sphere)]

    @functools.cached_property
    def _round_centres(self) -> FloatArray:
        return np.array([self.obstacles[i].centre_m for i in self._round_idx], dtype=float)

    @functools.cached_property
    def _round_radii(self) -> FloatArray:
        return np.array([self.obstacles[i].radius_m for i in self._round_idx], dtype=float)  # type: ignore[union-attr]

    @functools.cached_property
    def _packed(self) -> tuple[Any, ...]:
        """The obstacles as arrays for :mod:`rtrkit.planning._collision_kernel`: (joint
        axes, (d3, pitch, tip offset, link radius), kinds, parameters (k, 7), polygon
        vertices (v, 2), each obstacle's vertex rows (k, 2))."""
        kinds: list[int] = []
        pars: list[FloatArray] = []
        verts: list[FloatArray] = []
        ranges: list[tuple[int, int]] = []
        for ob in self.obstacles:
            par = np.zeros(7)
            lo = int(sum(v.shape[0] for v in verts))
            if isinstance(ob, Circle):
                kinds.append(0)
                par[:3] = [*ob.centre_m, ob.radius_m]
            elif isinstance(ob, Box2D | Polygon):
                kinds.append(1)
                verts.append(np.asarray(ob.vertices(), dtype=float))
            elif isinstance(ob, Sphere):
                kinds.append(2)
                par[:4] = [*ob.centre_m, ob.radius_m]
            elif isinstance(ob, Box3D):
                kinds.append(3)
                par[:6] = [*ob.centre_m, *(0.5 * np.asarray(ob.size_m))]
            else:
                kinds.append(4)
                par[:7] = [*ob.a_m, *ob.b_m, ob.radius_m]
            pars.append(par)
            ranges.append((lo, int(sum(v.shape[0] for v in verts))))
        rb = self.robot
        return (
            np.asarray(rb.axis_index, dtype=np.int64),
            np.array([rb.d3, rb.pitch_m, rb.tip_offset_m, self.link_radius_m], dtype=float),
            np.array(kinds, dtype=np.int64),
            np.array(pars, dtype=float).reshape(-1, 7),
            np.concatenate(verts) if verts else np.zeros((0, 2)),
            np.array(ranges, dtype=np.int64).reshape(-1, 2),
        )

    def clearances(self, theta_rad: ArrayLike) -> FloatArray:
        """Clearance of every link to every obstacle: (..., n_links, n_obstacles), m."""
        if self.obstacles and compiled():
            t = _checked(self.robot, theta_rad)
            flat = np.ascontiguousarray(t.reshape(-1, self.robot.n_joints))
            out = np.empty((flat.shape[0], self.robot.n_joints + 1, len(self.obstacles)))
            _ck.all_clearances(flat, *self._packed, out)
            return out.reshape((*t.shape[:-1], *out.shape[1:]))
        seg = link_segments(self.robot, theta_rad)
        a, b = seg[..., 0, :], seg[..., 1, :]
        if not self.obstacles:
            return np.full((*a.shape[:-1], 0), np.inf)
        out = np.empty((*a.shape[:-1], len(self.obstacles)))
        # Discs and balls in one broadcast call; the others one by one.
        if self._round_idx.size:
            cen = self._round_centres  # (k, d)
            dims = slice(1, 3) if cen.shape[1] == 2 else slice(0, 3)
            d = (
                point_segment_distance(cen, a[..., None, dims], b[..., None, dims])
                - self._round_radii
            )
            out[..., self._round_idx] = d
        for i in self._other_idx:
            out[..., i] = obstacle_distance(self.obstacles[i], a, b)
        return out - self.link_radius_m

    def min_clearance(self, theta_rad: ArrayLike) -> FloatArray:
        """Least clearance over links and obstacles: (...), m (inf without obstacles)."""
        if self.obstacles and compiled():
            t = _checked(self.robot, theta_rad)
            flat = np.ascontiguousarray(t.reshape(-1, self.robot.n_joints))
            out = np.empty(flat.shape[0])
            _ck.min_clearances(flat, *self._packed, out)
            return out.reshape(t.shape[:-1])
        c = self.clearances(theta_rad)
        if c.shape[-1] == 0:
            return np.full(c.shape[:-2], np.inf)
        return np.asarray(c.min(axis=(-1, -2)))

    def link_clearances(self, theta_rad: ArrayLike) -> FloatArray:
        """Least clearance of each link over the obstacles: (..., n_links), m (inf without
        obstacles). Each is 1-Lipschitz in its link's points: the clearance function of
        :func:`rtrkit.analysis.confined.constrained_workspace`."""
        c = self.clearances(theta_rad)
        if c.shape[-1] == 0:
            return np.full(c.shape[:-1], np.inf)
        return np.asarray(c.min(axis=-1))

    def contact(self, theta_rad: ArrayLike) -> Contact | None:
        """The closest link–obstacle pair of one configuration (n,), or None."""
        c = self.clearances(np.asarray(theta_rad, dtype=float))
        if c.size == 0:
            return None
        link, ob = np.unravel_index(int(np.argmin(c)), c.shape)
        return Contact(int(ob), self.obstacles[ob].name, int(link), float(c[link, ob]))

    def reach_from_joint_m(self) -> FloatArray:
        """(n,) upper bound on the distance from joint j's axis to any point of the links
        beyond it (the chain length from joint j to the tip point). Read-only."""
        return self._reach_m

    @functools.cached_property
    def _reach_m(self) -> FloatArray:
        n = self.robot.n_joints
        pitch = self.robot.pitch_m
        out = np.array([(n - 1 - j) * pitch + self.robot.tip_offset_m for j in range(n)])
        out.setflags(write=False)
        return out


def motion_bound_m(model: CollisionModel, dtheta_rad: ArrayLike) -> FloatArray:
    """Bound on how far any point of the robot moves along a straight joint-space move of
    ``dtheta_rad`` (..., n): ``Σ_j |Δθ_j| R_j`` with ``R_j`` the chain length beyond joint j
    (each point's velocity is ``Σ ω_j × (p − o_j)``)."""
    return np.asarray(np.abs(np.asarray(dtheta_rad, dtype=float)) @ model.reach_from_joint_m())


def interpolate(theta_a: ArrayLike, theta_b: ArrayLike, count: int) -> FloatArray:
    """``count`` >= 2 configurations evenly spaced from a to b inclusive: (count, n)."""
    a, b = np.asarray(theta_a, dtype=float), np.asarray(theta_b, dtype=float)
    s = np.linspace(0.0, 1.0, max(int(count), 2))[:, None]
    return a + s * (b - a)


def dense_path(
    model: CollisionModel, waypoints: Sequence[ArrayLike], spacing_m: float
) -> tuple[FloatArray, float]:
    """Samples along straight joint-space moves through ``waypoints`` such that no point of
    the robot moves more than ``spacing_m`` between samples. Returns (samples (m, n), the
    largest per-interval motion bound actually used, m)."""
    pts = [np.asarray(w, dtype=float) for w in waypoints]
    out = [pts[0][None, :]]
    worst = 0.0
    for a, b in itertools.pairwise(pts):
        bound = float(motion_bound_m(model, b - a))
        count = max(2, int(np.ceil(bound / spacing_m)) + 1)
        worst = max(worst, bound / (count - 1))
        out.append(interpolate(a, b, count)[1:])
    return np.concatenate(out, axis=0), worst


@dataclass(frozen=True)
class MotionCheck:
    """Result of checking a sampled motion.

    ``clear``: True when every sample's clearance exceeds half the per-interval motion
    bound ``spacing_bound_m`` — then every configuration between samples is collision-free
    too (clearance is 1-Lipschitz in the points' positions). ``min_clearance_m`` and
    ``worst_index`` locate the closest sample; ``contact`` names the pair there.
    """

    clear: bool
    min_clearance_m: float
    worst_index: int
    spacing_bound_m: float
    samples: int
    contact: Contact | None


def check_samples(model: CollisionModel, samples: ArrayLike, spacing_bound_m: float) -> MotionCheck:
    """Certify a densely sampled motion (m, n) whose consecutive samples are at most
    ``spacing_bound_m`` apart for every point of the robot."""
    s = np.asarray(samples, dtype=float)
    c = model.min_clearance(s)
    i = int(np.argmin(c)) if c.size else 0
    worst = float(c[i]) if c.size else float("inf")
    clear = bool(np.all(c > 0.5 * spacing_bound_m))
    return MotionCheck(
        clear=clear,
        min_clearance_m=worst,
        worst_index=i,
        spacing_bound_m=spacing_bound_m,
        samples=int(s.shape[0]),
        contact=None if clear else model.contact(s[i]),
    )


def certify_boxes(
    model: CollisionModel,
    base: ArrayLike,
    directions: ArrayLike,
    resolution_m: float,
    *,
    max_evaluations: int = 200_000,
    initial_cell_m: float = 0.004,
    want_contact: bool = True,
) -> MotionCheck:
    """Certify that every configuration ``base[p] + Σ_i u_i directions[p, i]`` with
    ``u ∈ [0, 1]^d`` is collision-free, for every problem p.

    base: (P, n); directions: (P, d, n). Branch and bound: a cell with centre ``c`` and
    half-widths ``h`` is safe when ``clearance(c) > Σ_i h_i (|v_i| · R)`` (no point of the
    robot is farther than that from where it is at ``c``; clearance is 1-Lipschitz).
    Failing cells are halved along their widest dimension; a cell whose bound is already
    below ``resolution_m / 2`` and still fails ends the search: not certified.
    """
    b = np.atleast_2d(np.asarray(base, dtype=float))
    v = np.asarray(directions, dtype=float)
    if v.ndim == 2:
        v = v[None]
    p_n, d, _ = v.shape
    w = np.abs(v) @ model.reach_from_joint_m()  # (P, d)
    # Start from a grid fine enough that each cell's bound is about ``initial_cell_m``
    # (fewer, larger batches than halving from one cell).
    per_dim = np.clip(
        np.ceil(w.max(axis=0) / initial_cell_m), 1, max(1, int(64 ** (1.0 / d)))
    ).astype(int)
    if model.obstacles and compiled():
        fail_theta = np.empty(b.shape[1])
        res = np.empty(4)
        _ck.certify_cells(
            np.ascontiguousarray(b),
            np.ascontiguousarray(v),
            np.ascontiguousarray(w),
            per_dim.astype(np.int64),
            float(resolution_m),
            int(max_evaluations),
            *model._packed,
            fail_theta,
            res,
        )
        ok = res[0] > 0.5
        return MotionCheck(
            bool(ok),
            float(res[1]),
            int(res[3]),
            resolution_m,
            int(res[2]),
            None if ok or not want_contact else model.contact(fail_theta),
        )
    grids = [(np.arange(k) + 0.5) / k for k in per_dim]
    mesh = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, d)
    cells = mesh.shape[0]
    prob = np.repeat(np.arange(p_n), cells)
    centre = np.tile(mesh, (p_n, 1))
    half = np.tile(0.5 / per_dim.astype(float), (p_n * cells, 1))
    evaluations = 0
    worst = math.inf
    while prob.size:
        theta = b[prob] + np.einsum("cd,cdn->cn", centre, v[prob])
        clear = model.min_clearance(theta)
        evaluations += prob.size
        bound = np.einsum("cd,cd->c", half, w[prob])
        i = int(np.argmin(clear))
        if clear[i] < worst:
            worst = float(clear[i])
            theta[i]
        fail = clear <= bound
        # A centre that collides is a colliding configuration of the set: stop at once.
        hopeless = fail & ((bound <= 0.5 * resolution_m) | (clear <= 0.0))
        if hopeless.any() or evaluations > max_evaluations:
            j = int(np.flatnonzero(hopeless)[0]) if hopeless.any() else i
            return MotionCheck(
                False,
                float(clear[j]),
                j,
                resolution_m,
                evaluations,
                model.contact(theta[j]) if want_contact else None,
            )
        prob, centre, half = prob[fail], centre[fail], half[fail]
        if not prob.size:
            break
        split = np.argmax(half * w[prob], axis=1)
        rows = np.arange(prob.size)
        half = half.copy()
        half[rows, split] *= 0.5
        lo_c = centre.copy()
        hi_c = centre.copy()
        lo_c[rows, split] -= half[rows, split]
        hi_c[rows, split] += half[rows, split]
        prob = np.concatenate([prob, prob])
        centre = np.concatenate([lo_c, hi_c])
        half = np.concatenate([half, half])
    return MotionCheck(True, worst, 0, resolution_m, evaluations, None)


def certify_segment(
    model: CollisionModel,
    theta_a: ArrayLike,
    theta_b: ArrayLike,
    resolution_m: float,
    *,
    want_contact: bool = True,
) -> MotionCheck:
    """Certify the straight joint-space move from ``theta_a`` to ``theta_b`` (n,)."""
    a = np.asarray(theta_a, dtype=float)
    return certify_boxes(
        model,
        a[None],
        (np.asarray(theta_b, dtype=float) - a)[None, None],
        resolution_m,
        want_contact=want_contact,
    )
