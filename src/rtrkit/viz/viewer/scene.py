"""The viewer's scene as plain values: what to draw, where, in which colour (no viser here).

:mod:`rtrkit.viz.viewer` turns these values into viser scene nodes; everything that can
be computed without a browser is computed here, in pure numpy, so that it can be tested
on its own (docs/viewer.md).

Geometry (docs/model.md#frames; base frame = world frame of the viewer, metres):

* **links**: link n is a capsule of the scenario's link radius around its centre-line
  segment in its own frame n, from ``(0, 0, 0)`` to ``(0, 0, ℓ_n)`` with ``ℓ_0 = d3``
  (base hole plane to joint 1), ``ℓ_n = L`` for 1 ≤ n < N and ``ℓ_N = tip_offset``
  (joint N to the tip): the same capsules the collision model checks
  (:func:`rtrkit.planning.collision.link_segments`). The mesh is built once in the link
  frame; a new posture only moves the frames ``T_base_link`` (:func:`link_frames`).
* **hole plates**: a thin disc of radius 1.35 r on each link's hole plane (z = 0 of
  frame 0, z = d1 of frame n), so that the tendons visibly run through their holes;
* **joints**: a short cylinder on joint n's axis (x or y of frame n, which is the same
  axis in frame n−1) at frame n's origin, coloured by its state: locked, free, or
  resting on a stop (docs/model.md#stops: a joint whose equilibrium lies beyond its limit).
* **tendons**: tendon k is the polyline through its holes on links 0..N
  (:func:`rtrkit.model.kinematics.hole_positions`: the straight segments whose lengths
  the statics uses), drawn with a width growing with its motor-side tension
  (``TENDON_WIDTH_M`` from slack to ``tension_ref_n``; the value shown beside it is the
  tension itself), slack tendons thin and grey.
* **frames**: the base frame (x red, y green, z blue, docs/model.md#frames) and the tip frame
  ``T_base_tip`` (frame N moved to the tip point).
* **obstacles**: every type of :mod:`rtrkit.planning.collision` as a triangle mesh:
  spheres, axis-aligned boxes and capsules as they are; planar obstacles (the robot moves
  in the base y-z plane, obstacles are given in (y, z)) extruded along x into slabs of
  depth ``planar_depth_m`` (circles become cylinders, boxes and polygons prisms; a
  non-convex polygon's caps are triangulated by ear clipping).

Quaternions are ``(w, x, y, z)`` (viser's order), from rotation matrices by Shepperd's
method (:func:`wxyz_from_matrix`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import hole_positions, link_frames
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.planning.collision import Box2D, Box3D, Capsule, Circle, Polygon, Sphere

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Rgb = tuple[int, int, int]

#: Joint colours by state.
LOCKED_RGB: Rgb = (31, 59, 115)  # the figures' locked-joint navy (rtrkit.viz.plotting)
FREE_RGB: Rgb = (240, 240, 240)  # open: the figures draw free joints as hollow circles
STOP_RGB: Rgb = (230, 126, 34)  # amber: resting on a mechanical stop
LINK_RGB: Rgb = (150, 158, 170)
PLATE_RGB: Rgb = (190, 196, 206)
GHOST_RGB: Rgb = (214, 39, 40)  # the statics-predicted posture
OBSTACLE_RGB: Rgb = (201, 206, 214)
SLACK_RGB: Rgb = (170, 170, 170)
TIP_PATH_RGB: Rgb = (62, 180, 137)
#: Tendon colours t1..t4.
TENDON_RGB: tuple[Rgb, ...] = ((214, 39, 40), (31, 119, 180), (44, 160, 44), (148, 103, 189))
#: Tendon line width (m): slack, and at ``tension_ref_n`` and above.
TENDON_WIDTH_M = (0.0002, 0.0012)

JOINT_STATES = ("locked", "free", "stop")
JOINT_RGB: dict[str, Rgb] = {"locked": LOCKED_RGB, "free": FREE_RGB, "stop": STOP_RGB}


# ---- rotations ---------------------------------------------------------------------------------


def wxyz_from_matrix(rot: ArrayLike) -> FloatArray:
    """Unit quaternion ``(w, x, y, z)`` of rotation matrices (..., 3, 3) -> (..., 4), w >= 0.

    Shepperd's method: the largest of ``4w², 4x², 4y², 4z²`` (from the trace and the
    diagonal) is taken as the pivot, so no division is by a small number.
    """
    r = np.asarray(rot, dtype=float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=-1,
    )
    piv = np.argmax(cand, axis=-1)
    s = 0.5 / np.sqrt(np.maximum(np.take_along_axis(cand, piv[..., None], -1)[..., 0], 1e-300))
    d21, d02, d10 = (
        r[..., 2, 1] - r[..., 1, 2],
        r[..., 0, 2] - r[..., 2, 0],
        r[..., 1, 0] - r[..., 0, 1],
    )
    s21, s02, s10 = (
        r[..., 2, 1] + r[..., 1, 2],
        r[..., 0, 2] + r[..., 2, 0],
        r[..., 1, 0] + r[..., 0, 1],
    )
    q = np.stack(
        [
            np.stack([0.25 / s, d21 * s, d02 * s, d10 * s], -1),
            np.stack([d21 * s, 0.25 / s, s10 * s, s02 * s], -1),
            np.stack([d02 * s, s10 * s, 0.25 / s, s21 * s], -1),
            np.stack([d10 * s, s02 * s, s21 * s, 0.25 / s], -1),
        ],
        axis=-2,
    )
    out = np.take_along_axis(q, piv[..., None, None], -2)[..., 0, :]
    out = out * np.where(out[..., :1] < 0, -1.0, 1.0)
    return np.asarray(out / np.linalg.norm(out, axis=-1, keepdims=True), dtype=np.float64)


def matrix_from_wxyz(q: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) ``(w, x, y, z)``."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _frame_to(direction: ArrayLike) -> FloatArray:
    """A rotation (3, 3) whose z column is the unit vector along ``direction``."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


# ---- meshes ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: vertices (v, 3) metres, faces (f, 3) vertex indices (outward normals
    by the right-hand rule)."""

    vertices: FloatArray
    faces: IntArray


def capsule_mesh(
    a: ArrayLike, b: ArrayLike, radius_m: float, *, around: int = 20, rings: int = 5
) -> Mesh:
    """Capsule of ``radius_m`` around the segment a–b (3,): a UV sphere whose upper half is
    moved by b − a along the axis (``rings`` latitude rings per hemisphere)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    rot = _frame_to(axis) if length > 0 else np.eye(3)
    lat = np.concatenate(
        [np.linspace(-np.pi / 2, 0, rings + 1), np.linspace(0, np.pi / 2, rings + 1)]
    )
    lift = np.concatenate([np.zeros(rings + 1), np.full(rings + 1, length)])
    lon = np.linspace(0, 2 * np.pi, around, endpoint=False)
    ring_pts = []
    for phi, h in zip(lat[1:-1], lift[1:-1], strict=True):
        ring_pts.append(
            np.stack(
                [
                    radius_m * np.cos(phi) * np.cos(lon),
                    radius_m * np.cos(phi) * np.sin(lon),
                    np.full(around, radius_m * np.sin(phi) + h),
                ],
                axis=1,
            )
        )
    local = np.concatenate(
        [[[0.0, 0.0, -radius_m]], *ring_pts, [[0.0, 0.0, length + radius_m]]], axis=0
    )
    n_rings = len(ring_pts)
    faces: list[list[int]] = []
    for i in range(around):
        j = (i + 1) % around
        faces.append([0, 1 + j, 1 + i])
        for r in range(n_rings - 1):
            p, q = 1 + r * around, 1 + (r + 1) * around
            faces.append([p + i, p + j, q + j])
            faces.append([p + i, q + j, q + i])
        last = 1 + (n_rings - 1) * around
        faces.append([last + i, last + j, len(local) - 1])
    return Mesh(local @ rot.T + a, np.asarray(faces, dtype=np.int64))


def sphere_mesh(centre: ArrayLike, radius_m: float, *, around: int = 24, rings: int = 8) -> Mesh:
    """UV sphere (a capsule of zero length)."""
    c = np.asarray(centre, dtype=float)
    return capsule_mesh(c, c, radius_m, around=around, rings=rings)


def box_mesh(centre: ArrayLike, size_m: ArrayLike, rot: ArrayLike | None = None) -> Mesh:
    """Box of full extents ``size_m`` (3,) about ``centre`` (3,), rotated by ``rot`` (3, 3)."""
    h = 0.5 * np.asarray(size_m, dtype=float)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    r = np.eye(3) if rot is None else np.asarray(rot, dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    return Mesh(corners @ r.T + np.asarray(centre, dtype=float), np.asarray(faces, np.int64))


def triangulate_polygon(vertices: ArrayLike) -> IntArray:
    """Ear-clipping triangulation of a simple polygon (m, 2) -> (m − 2, 3) counter-clockwise
    triangles (indices into ``vertices``). Convex or not; raises on a degenerate polygon."""
    v = np.asarray(vertices, dtype=float)
    m = len(v)
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if m < 3 or abs(area2) < 1e-18:
        raise CommandError(f"polygon with {m} vertices and area {area2 / 2:g} m²: not drawable")
    _check_simple(v)
    idx = list(range(m)) if area2 > 0 else list(range(m))[::-1]
    tris: list[list[int]] = []

    def cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    guard = 0
    while len(idx) > 3 and guard < 10 * m * m:
        guard += 1
        k = len(idx)
        for i in range(k):
            p, c, n = idx[i - 1], idx[i], idx[(i + 1) % k]
            if cross(v[p], v[c], v[n]) <= 0:  # reflex (or flat) corner: not an ear
                continue
            others = [j for j in idx if j not in (p, c, n)]
            inside = any(
                cross(v[p], v[c], v[j]) >= 0
                and cross(v[c], v[n], v[j]) >= 0
                and cross(v[n], v[p], v[j]) >= 0
                for j in others
            )
            if not inside:
                tris.append([p, c, n])
                idx.pop(i)
                break
        else:
            raise CommandError("polygon is not simple (self-intersecting): cannot triangulate")
    tris.append(idx[:3])
    return np.asarray(tris, dtype=np.int64)


def _check_simple(v: FloatArray) -> None:
    """Raise when two non-adjacent edges of the closed polygon ``v`` (m, 2) meet."""
    m = len(v)
    a, b = v, np.roll(v, -1, axis=0)

    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        return np.sign(
            (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
            - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        )

    i, j = np.triu_indices(m, k=2)
    keep = ~((i == 0) & (j == m - 1))  # the first and last edges share a vertex
    i, j = i[keep], j[keep]
    o1, o2 = orient(a[i], b[i], a[j]), orient(a[i], b[i], b[j])
    o3, o4 = orient(a[j], b[j], a[i]), orient(a[j], b[j], b[i])
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    if np.any(cross):
        k = int(np.flatnonzero(cross)[0])
        raise CommandError(
            f"polygon is not simple (self-intersecting): edge {i[k] + 1} crosses edge {j[k] + 1}"
        )


def prism_mesh(yz: ArrayLike, depth_m: float) -> Mesh:
    """A planar polygon (m, 2) in the base y-z plane, extruded along x over ±depth/2."""
    p = np.asarray(yz, dtype=float)
    m = len(p)
    tri = triangulate_polygon(p)  # counter-clockwise in (y, z)
    half = 0.5 * depth_m
    # (y, z) counter-clockwise seen from +x: the +x cap keeps the order, the −x cap reverses it.
    front = np.column_stack([np.full(m, half), p])
    back = np.column_stack([np.full(m, -half), p])
    faces = [list(t) for t in tri] + [[m + t[0], m + t[2], m + t[1]] for t in tri]
    ccw = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])) > 0
    for i in range(m):
        j = (i + 1) % m
        a, b, c, d = (i, j, m + j, m + i) if ccw else (j, i, m + i, m + j)
        faces += [[a, d, c], [a, c, b]]
    return Mesh(np.concatenate([front, back]), np.asarray(faces, dtype=np.int64))


def obstacle_mesh(obstacle: Any, *, planar_depth_m: float) -> Mesh:
    """The mesh of any obstacle type of :mod:`rtrkit.planning.collision` (base frame)."""
    if isinstance(obstacle, Sphere):
        return sphere_mesh(obstacle.centre_m, obstacle.radius_m)
    if isinstance(obstacle, Box3D):
        return box_mesh(obstacle.centre_m, obstacle.size_m)
    if isinstance(obstacle, Capsule):
        return capsule_mesh(obstacle.a_m, obstacle.b_m, obstacle.radius_m, around=32, rings=8)
    if isinstance(obstacle, Circle):
        ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        ring = np.column_stack([np.cos(ang), np.sin(ang)]) * obstacle.radius_m
        return prism_mesh(ring + np.asarray(obstacle.centre_m), planar_depth_m)
    if isinstance(obstacle, Box2D | Polygon):
        return prism_mesh(obstacle.vertices(), planar_depth_m)
    raise CommandError(f"obstacle type {type(obstacle).__name__} cannot be drawn")


# ---- scene values ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pose:
    """A rigid pose: position (3,) and orientation ``wxyz`` (4,) in the base frame."""

    position: FloatArray
    wxyz: FloatArray

    @classmethod
    def from_matrix(cls, transform: ArrayLike) -> Pose:
        t = np.asarray(transform, dtype=float)
        return cls(t[:3, 3].copy(), wxyz_from_matrix(t[:3, :3]))


@dataclass(frozen=True)
class MeshNode:
    """A mesh drawn at ``pose`` (vertices in the node's own frame)."""

    name: str
    mesh: Mesh
    color: Rgb
    pose: Pose
    opacity: float | None = None


@dataclass(frozen=True)
class JointNode:
    """Joint n's marker: a cylinder on its axis (x or y of frame n) at frame n's origin.

    It is a child of link n's node (``/robot/links/n/joint``), so it moves with the link:
    ``local`` is its fixed pose in frame n (viser's cylinders run along their local z);
    ``link`` is frame n's pose in the base frame.
    """

    name: str
    joint: int  # 1-based
    axis: str  # "x" | "y"
    state: str  # one of JOINT_STATES
    link: Pose
    radius_m: float
    length_m: float

    @property
    def color(self) -> Rgb:
        return JOINT_RGB[self.state]

    @property
    def local(self) -> Pose:
        return Pose(np.zeros(3), _AXIS_WXYZ[self.axis])

    @property
    def marker_pose(self) -> Pose:
        """The cylinder's pose in the base frame."""
        rot = matrix_from_wxyz(self.link.wxyz) @ _AXIS_TO_Z[self.axis]
        return Pose(self.link.position, wxyz_from_matrix(rot))


_AXIS_TO_Z = {
    "x": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),  # local z -> x
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # local z -> y
}
_AXIS_WXYZ = {k: wxyz_from_matrix(v) for k, v in _AXIS_TO_Z.items()}


@dataclass(frozen=True)
class TendonNode:
    """Tendon k as the polyline through its holes: points (n_joints + 1, 3), base frame."""

    name: str
    tendon: str
    points: FloatArray
    tension_n: float
    slack: bool
    width_m: float
    color: Rgb

    @property
    def segments(self) -> FloatArray:
        """(n_joints, 2, 3) the straight pieces hole to hole (viser's line segments)."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)


@dataclass(frozen=True)
class FrameNode:
    name: str
    pose: Pose
    axes_length_m: float


@dataclass(frozen=True)
class Posture:
    """Everything that changes with the robot's state (the viewer's per-update payload)."""

    links: tuple[Pose, ...]  # T_base_link, links 0..N
    joints: tuple[JointNode, ...]
    tendons: tuple[TendonNode, ...]
    tip: FrameNode
    tip_position_m: FloatArray


@dataclass(frozen=True)
class RobotModel:
    """What stays fixed for one robot and link radius: link meshes in their own frames."""

    robot: Robot
    link_radius_m: float
    link_meshes: tuple[Mesh, ...]
    joint_radius_m: float
    joint_length_m: float
    tension_ref_n: float = 2.0
    prefix: str = "/robot"

    @classmethod
    def build(
        cls,
        robot: Robot,
        link_radius_m: float | None = None,
        *,
        tension_ref_n: float = 2.0,
        prefix: str = "/robot",
    ) -> RobotModel:
        """``link_radius_m``: the scenario's (None: ``r / 2``, the reference robot's 2 mm,
        the default of scenario files, which leaves the tendons at radius r visible)."""
        rad = 0.5 * robot.r if link_radius_m is None or link_radius_m <= 0 else link_radius_m
        lengths = [robot.d3] + [robot.pitch_m] * (robot.n_joints - 1) + [robot.tip_offset_m]
        meshes = tuple(capsule_mesh((0, 0, 0), (0, 0, ell), rad) for ell in lengths)
        return cls(robot, float(rad), meshes, 1.15 * rad, 3.0 * rad, tension_ref_n, prefix)

    def link_names(self) -> list[str]:
        return [f"{self.prefix}/links/{i}" for i in range(self.robot.n_joints + 1)]

    def plate_names(self) -> list[str]:
        return [f"{self.prefix}/links/{i}/plate" for i in range(self.robot.n_joints + 1)]

    @property
    def plate_radius_m(self) -> float:
        """The hole plates (discs through which the tendons run): radius 1.35 r."""
        return 1.35 * self.robot.r

    @property
    def plate_thickness_m(self) -> float:
        return 0.08 * self.robot.pitch_m

    def plate_offsets_m(self) -> FloatArray:
        """z of each link's hole plane in its own frame: 0 for the base, d1 for link n ≥ 1
        (docs/model.md#holes); the plates are children of the link nodes, so they move with them."""
        z = np.full(self.robot.n_joints + 1, self.robot.d1)
        z[0] = 0.0
        return z

    def joint_names(self) -> list[str]:
        return [f"{self.prefix}/links/{j}/joint" for j in range(1, self.robot.n_joints + 1)]

    def tendon_names(self) -> list[str]:
        return [f"{self.prefix}/tendons/{k}" for k in TENDON_NAMES]

    def tip_name(self) -> str:
        return f"{self.prefix}/tip"

    def posture(
        self,
        theta_rad: ArrayLike,
        locked: ArrayLike,
        *,
        tension_n: ArrayLike | None = None,
        at_stop: Sequence[int] = (),
        slack: Sequence[str] = (),
    ) -> Posture:
        """The posture's scene values. theta_rad (n,), locked (n,) bool, tension_n (4,) N
        (default 0: every tendon drawn slack), at_stop 1-based joints on a stop, slack tendon
        names (added to those of zero tension)."""
        rb = self.robot
        n = rb.n_joints
        theta = np.asarray(theta_rad, dtype=float)
        lock = np.asarray(locked, dtype=bool)
        if theta.shape != (n,) or lock.shape != (n,):
            raise CommandError(
                f"posture: theta_rad {theta.shape} and locked {lock.shape}; expected ({n},)"
            )
        tension = np.zeros(4) if tension_n is None else np.asarray(tension_n, dtype=float)
        frames = link_frames(rb, theta)  # (n+1, 4, 4)
        quats = wxyz_from_matrix(frames[:, :3, :3])
        links = tuple(Pose(frames[i, :3, 3].copy(), quats[i]) for i in range(n + 1))
        stops = set(at_stop)
        joints = tuple(
            JointNode(
                f"{self.prefix}/links/{j}/joint",
                j,
                rb.axis_names[j - 1],
                "stop" if j in stops else ("locked" if lock[j - 1] else "free"),
                links[j],
                self.joint_radius_m,
                self.joint_length_m,
            )
            for j in range(1, n + 1)
        )
        holes = hole_positions(rb, theta)  # (n+1, 4, 3)
        lo, hi = TENDON_WIDTH_M
        tendons = []
        for k, name in enumerate(TENDON_NAMES):
            t = float(tension[k])
            is_slack = t <= 0.0 or name in slack
            frac = min(t / self.tension_ref_n, 1.0) if self.tension_ref_n > 0 else 1.0
            tendons.append(
                TendonNode(
                    f"{self.prefix}/tendons/{name}",
                    name,
                    holes[:, k, :].copy(),
                    t,
                    is_slack,
                    lo if is_slack else lo + (hi - lo) * frac,
                    SLACK_RGB if is_slack else TENDON_RGB[k],
                )
            )
        tip = frames[n].copy()
        tip[:3, 3] += rb.tip_offset_m * tip[:3, 2]
        tip_node = FrameNode(self.tip_name(), Pose.from_matrix(tip), 0.6 * rb.pitch_m)
        return Posture(links, joints, tuple(tendons), tip_node, tip[:3, 3].copy())


@dataclass(frozen=True)
class Scene:
    """A whole scene: the robot's fixed model, its posture, the fixed decorations."""

    model: RobotModel
    posture: Posture
    base: FrameNode
    obstacles: tuple[MeshNode, ...] = ()
    extras: tuple[MeshNode, ...] = field(default_factory=tuple)

    def node_names(self) -> list[str]:
        """Every node the viewer creates for this scene, sorted."""
        names = [self.base.name, self.posture.tip.name]
        names += self.model.link_names() + self.model.joint_names() + self.model.tendon_names()
        names += self.model.plate_names()
        names += [o.name for o in self.obstacles] + [e.name for e in self.extras]
        return sorted(names)


def obstacle_nodes(
    obstacles: Sequence[Any], *, planar_depth_m: float, prefix: str = "/obstacles"
) -> tuple[MeshNode, ...]:
    """One mesh node per obstacle, named ``/obstacles/<name>`` (made unique by index)."""
    out = []
    seen: set[str] = set()
    ident = Pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    for i, ob in enumerate(obstacles):
        base = _node_safe(getattr(ob, "name", "") or f"obstacle-{i + 1}")
        name = base if base not in seen else f"{base}-{i + 1}"
        seen.add(name)
        out.append(
            MeshNode(
                f"{prefix}/{name}",
                obstacle_mesh(ob, planar_depth_m=planar_depth_m),
                OBSTACLE_RGB,
                ident,
                0.85,
            )
        )
    return tuple(out)


def _node_safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def planar_depth(robot: Robot, link_radius_m: float) -> float:
    """Depth (m, along x) of the slabs that show planar obstacles: a few link diameters."""
    return max(8.0 * link_radius_m, 8.0 * robot.r, 0.15 * robot.total_length_m)


def build_scene(
    robot: Robot,
    theta_rad: ArrayLike,
    locked: ArrayLike,
    *,
    tension_n: ArrayLike | None = None,
    at_stop: Sequence[int] = (),
    slack: Sequence[str] = (),
    link_radius_m: float | None = None,
    obstacles: Sequence[Any] = (),
) -> Scene:
    """The scene of ``robot`` at ``theta_rad`` with ``obstacles`` (see the module docstring)."""
    model = RobotModel.build(robot, link_radius_m)
    posture = model.posture(theta_rad, locked, tension_n=tension_n, at_stop=at_stop, slack=slack)
    base = FrameNode(
        "/base", Pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])), 0.3 * robot.total_length_m
    )
    obs = obstacle_nodes(obstacles, planar_depth_m=planar_depth(robot, model.link_radius_m))
    return Scene(model, posture, base, obs)


# ---- workspace clouds --------------------------------------------------------------------------


def workspace_points(centres_m: ArrayLike, dim: int) -> FloatArray:
    """Cell centres (c, dim) of a workspace raster -> base-frame points (c, 3); planar
    rasters are (y, z) and lie in the plane x = 0."""
    c = np.asarray(centres_m, dtype=float)
    if dim == 3:
        return c.copy()
    return np.column_stack([np.zeros(len(c)), c])


def boundary_cells(occupied: ArrayLike) -> NDArray[np.bool_]:
    """Occupied cells with at least one empty face neighbour (or on the raster's edge): the
    shell that a spatial workspace cloud shows, so that the robot inside stays visible."""
    occ = np.asarray(occupied, dtype=bool)
    pad = np.pad(occ, 1, constant_values=False)
    inner = np.ones_like(occ)
    for ax in range(occ.ndim):
        for shift in (-1, 1):
            inner &= np.roll(pad, shift, axis=ax)[tuple(slice(1, -1) for _ in range(occ.ndim))]
    return occ & ~inner


def planar_region_mesh(centres_m: ArrayLike, step_m: float, *, x_m: float = 0.0) -> Mesh:
    """The filled region of a planar raster: one square (two triangles) per occupied cell,
    in the plane x = ``x_m``, cells of side ``step_m`` about their centres (c, 2) (y, z)."""
    c = np.asarray(centres_m, dtype=float)
    h = 0.5 * step_m
    offs = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    yz = (c[:, None, :] + offs[None, :, :]).reshape(-1, 2)
    verts = np.column_stack([np.full(len(yz), x_m), yz])
    base = 4 * np.arange(len(c))[:, None]
    faces = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])], axis=0)
    return Mesh(verts, faces.astype(np.int64))


# ---- camera ------------------------------------------------------------------------------------

#: Default viewing direction (from the look-at point toward the camera): mostly from +x, so
#: that a planar robot's y-z plane faces the viewer, a little from −y and above.
VIEW_DIRECTION = (1.0, -0.25, 0.3)


def scene_bounds(
    scene: Scene, extra_points: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """(min (3,), max (3,)) corners of the robot's straight reach (a box of half-width
    total length about the base, from z = 0 up to the total length) and the obstacles."""
    rb = scene.model.robot
    ell = rb.total_length_m
    pts = [np.array([[-0.6 * ell, -0.6 * ell, 0.0], [0.6 * ell, 0.6 * ell, ell]])]
    pts += [o.mesh.vertices for o in scene.obstacles]
    if extra_points is not None:
        pts.append(np.asarray(extra_points, dtype=float).reshape(-1, 3))
    allp = np.concatenate(pts)
    return allp.min(axis=0), allp.max(axis=0)


def camera_pose(
    lo: ArrayLike, hi: ArrayLike, *, fov_rad: float = np.radians(50.0)
) -> tuple[FloatArray, FloatArray]:
    """(camera position (3,), look-at point (3,)) that frames the box lo–hi, seen along
    :data:`VIEW_DIRECTION`: the bounding sphere's cross-section through its centre fills
    the vertical field of view (the box's corners, rarely all occupied, may be cut)."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    d = np.asarray(VIEW_DIRECTION) / np.linalg.norm(VIEW_DIRECTION)
    dist = radius / np.tan(0.5 * fov_rad)
    return centre + dist * d, centre
