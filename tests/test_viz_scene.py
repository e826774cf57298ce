"""The viewer's scene builder (rtrkit.viz.viewer.scene), without a browser and without viser.

Independent references: the hole positions are recomposed here from the transforms of docs/model.md#frames
with explicit rotation matrices; the tendon pieces are checked against docs/model.md#tendon-lengths'
closed-form lengths across one joint; link capsules against the collision model's
segments; quaternions against scipy's Rotation; meshes by their enclosed volume.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import hole_positions
from rtrkit.model.robot import load_robot
from rtrkit.planning.collision import (
    Box2D,
    Box3D,
    Capsule,
    Circle,
    Polygon,
    Sphere,
    link_segments,
    point_segment_distance,
)
from rtrkit.viz.viewer import scene as S

ROBOTS = ["planar-7", "spatial-7"]


def _rot(axis: str, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _holes_by_hand(rb, theta):  # type: ignore[no-untyped-def]
    """docs/model.md#frames: T(0→1) = Trans(0,0,d3) Rot(a1,θ1), T(n→n+1) = Trans(0,0,L) Rot; holes at
    z = 0 (base) / z = d1 (link n); t1 (0,+r), t2 (0,−r), t3 (+r,0), t4 (−r,0)."""
    r = rb.r
    local = [(0, r), (0, -r), (r, 0), (-r, 0)]
    R, p = np.eye(3), np.zeros(3)
    out = [[np.array([x, y, 0.0]) for x, y in local]]
    for n in range(rb.n_joints):
        p = p + R @ np.array([0, 0, rb.d3 if n == 0 else rb.pitch_m])
        R = R @ _rot(rb.axis_names[n], theta[n])
        out.append([p + R @ np.array([x, y, rb.d1]) for x, y in local])
    return np.array(out)  # (n+1, 4, 3)


def _random_theta(rb, seed):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, rb.n_joints) * rb.limit_rad


@pytest.mark.parametrize("name", ROBOTS)
def test_tendon_polylines_pass_through_the_holes(name: str) -> None:
    rb = load_robot(name)
    for seed in range(5):
        theta = _random_theta(rb, seed)
        p = S.RobotModel.build(rb).posture(
            theta, np.ones(rb.n_joints, bool), tension_n=[1, 0, 2, 0]
        )
        ref = _holes_by_hand(rb, theta)
        lib = hole_positions(rb, theta)
        for k, tn in enumerate(p.tendons):
            assert tn.points.shape == (rb.n_joints + 1, 3)
            np.testing.assert_allclose(tn.points, ref[:, k], rtol=0, atol=1e-12)
            np.testing.assert_allclose(tn.points, lib[:, k], rtol=0, atol=1e-12)


def test_tendon_pieces_have_the_closed_form_lengths() -> None:
    """Across an x-joint, t1/t2 follow the closed forms (docs/model.md#tendon-lengths), t3/t4 the on-axis form."""
    rb = load_robot("planar-7")
    d1, d3, r = rb.d1, rb.d3, rb.r
    theta = _random_theta(rb, 11)
    p = S.RobotModel.build(rb).posture(theta, np.zeros(rb.n_joints, bool))
    for n, t in enumerate(theta):
        ell = [np.linalg.norm(np.diff(tn.segments[n], axis=0)) for tn in p.tendons]
        t1 = math.sqrt(
            (d3 + d1 * math.cos(t) + r * math.sin(t)) ** 2
            + (d1 * math.sin(t) - r * math.cos(t) + r) ** 2
        )
        t2 = math.sqrt(
            (d3 + d1 * math.cos(t) - r * math.sin(t)) ** 2
            + (d1 * math.sin(t) + r * math.cos(t) - r) ** 2
        )
        on = math.sqrt(d1**2 + d3**2 + 2 * d1 * d3 * math.cos(t))
        np.testing.assert_allclose(ell, [t1, t2, on, on], rtol=0, atol=1e-12)


def test_joint_colours_follow_lock_state_and_stops() -> None:
    rb = load_robot("spatial-7")
    locked = np.array([1, 0, 1, 0, 0, 1, 1], bool)
    p = S.RobotModel.build(rb).posture(np.zeros(7), locked, at_stop=(2, 6))
    states = [j.state for j in p.joints]
    assert states == ["locked", "stop", "locked", "free", "free", "stop", "locked"]
    assert [j.color for j in p.joints] == [S.JOINT_RGB[s] for s in states]
    assert len({S.LOCKED_RGB, S.FREE_RGB, S.STOP_RGB}) == 3


def test_joint_markers_lie_on_the_joint_axes() -> None:
    """The marker cylinder's z axis (viser's cylinder axis) is joint n's axis in the world,
    i.e. column a_n of frame n, and it sits on joint n's origin (the backbone point)."""
    rb = load_robot("spatial-7")
    theta = _random_theta(rb, 3)
    p = S.RobotModel.build(rb).posture(theta, np.ones(7, bool))
    segs = link_segments(rb, theta)
    for jn in p.joints:
        assert jn.name == f"/robot/links/{jn.joint}/joint"  # moves with its link
        frame = S.matrix_from_wxyz(jn.link.wxyz)
        np.testing.assert_allclose(jn.link.position, p.links[jn.joint].position)
        local = S.matrix_from_wxyz(jn.local.wxyz)
        np.testing.assert_allclose(
            frame @ local, S.matrix_from_wxyz(jn.marker_pose.wxyz), atol=1e-12
        )
        axis = frame[:, rb.axis_index[jn.joint - 1]]
        z = S.matrix_from_wxyz(jn.marker_pose.wxyz)[:, 2]
        np.testing.assert_allclose(z, axis, atol=1e-12)
        np.testing.assert_allclose(jn.marker_pose.position, segs[jn.joint, 0], atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_link_capsules_are_the_collision_models_capsules(name: str) -> None:
    """Every link-mesh vertex, placed by its link pose, lies at the link radius from that
    link's centre-line segment of rtrkit.planning.collision."""
    rb = load_robot(name)
    theta = _random_theta(rb, 5)
    model = S.RobotModel.build(rb, 0.0015)
    p = model.posture(theta, np.ones(rb.n_joints, bool))
    segs = link_segments(rb, theta)
    assert len(p.links) == len(model.link_meshes) == rb.n_joints + 1 == len(segs)
    for pose, mesh, seg in zip(p.links, model.link_meshes, segs, strict=True):
        world = mesh.vertices @ S.matrix_from_wxyz(pose.wxyz).T + pose.position
        d = point_segment_distance(world, seg[0], seg[1])
        np.testing.assert_allclose(d, 0.0015, atol=1e-12)


def test_tendon_width_grows_with_tension_and_slack_is_grey() -> None:
    rb = load_robot("planar-7")
    model = S.RobotModel.build(rb, tension_ref_n=2.0)
    p = model.posture(np.zeros(7), np.zeros(7, bool), tension_n=[0.0, 0.5, 1.0, 3.0], slack=["t2"])
    w = [t.width_m for t in p.tendons]
    assert p.tendons[0].slack and p.tendons[1].slack  # zero tension; named slack by the solve
    assert w[0] == w[1] == S.TENDON_WIDTH_M[0]
    assert p.tendons[0].color == p.tendons[1].color == S.SLACK_RGB
    assert S.TENDON_WIDTH_M[0] < w[2] < w[3] == S.TENDON_WIDTH_M[1]
    assert p.tendons[3].tension_n == 3.0  # the value itself is kept; only the width saturates


def test_scene_node_names() -> None:
    rb = load_robot("spatial-7")
    obs = [
        Sphere((0.0, 0.02, 0.05), 0.01, "ball"),
        Box3D((0, 0, 0.1), (0.01, 0.02, 0.03), "box"),
        Capsule((-0.05, 0, 0.07), (0.05, 0, 0.07), 0.004, "bar"),
        Sphere((0, 0, 0.2), 0.01, "ball"),
    ]
    sc = S.build_scene(rb, np.zeros(7), np.ones(7, bool), obstacles=obs)
    expected = (
        ["/base", "/robot/tip"]
        + [f"/robot/links/{i}" for i in range(8)]
        + [f"/robot/links/{j}/joint" for j in range(1, 8)]
        + [f"/robot/tendons/t{k}" for k in range(1, 5)]
        + [f"/robot/links/{i}/plate" for i in range(8)]
        + ["/obstacles/ball", "/obstacles/box", "/obstacles/bar", "/obstacles/ball-4"]
    )
    assert sc.node_names() == sorted(expected)


def _signed_volume(mesh: S.Mesh) -> float:
    v = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def _is_closed(mesh: S.Mesh) -> bool:
    edges: dict[tuple[int, int], int] = {}
    for f in mesh.faces:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edges[(int(a), int(b))] = edges.get((int(a), int(b)), 0) + 1
    # closed and consistently oriented: every directed edge once, its reverse once
    return all(c == 1 and edges.get((b, a)) == 1 for (a, b), c in edges.items())


def test_obstacle_meshes_of_every_type() -> None:
    depth = 0.02
    notch = ((0.0, 0.0), (0.04, 0.0), (0.04, 0.03), (0.02, 0.01), (0.0, 0.03))  # non-convex
    cases = [
        (Sphere((0.01, 0.02, 0.03), 0.01), 4 / 3 * math.pi * 0.01**3, 0.03),
        (Box3D((0, 0, 0.05), (0.01, 0.02, 0.03)), 0.01 * 0.02 * 0.03, 1e-12),
        (
            Capsule((0, 0, 0), (0.03, 0.04, 0), 0.005),
            math.pi * 0.005**2 * (0.05 + 4 / 3 * 0.005),
            0.03,
        ),
        (Circle((0.01, 0.05), 0.008), math.pi * 0.008**2 * depth, 0.01),
        (Box2D((0.0, 0.05), (0.02, 0.01), math.radians(30)), 0.02 * 0.01 * depth, 1e-12),
        (Polygon(notch), (0.04 * 0.03 - 0.5 * 0.04 * 0.02) * depth, 1e-12),
    ]
    for ob, volume, rel in cases:
        mesh = S.obstacle_mesh(ob, planar_depth_m=depth)
        assert _is_closed(mesh), type(ob).__name__
        vol = _signed_volume(mesh)
        assert vol > 0, f"{type(ob).__name__}: normals point inward"
        assert vol == pytest.approx(volume, rel=rel), type(ob).__name__
    sph = S.obstacle_mesh(cases[0][0], planar_depth_m=depth)
    np.testing.assert_allclose(
        np.linalg.norm(sph.vertices - [0.01, 0.02, 0.03], axis=1), 0.01, atol=1e-15
    )
    cap = S.obstacle_mesh(cases[2][0], planar_depth_m=depth)
    np.testing.assert_allclose(
        point_segment_distance(cap.vertices, np.zeros(3), [0.03, 0.04, 0]), 0.005, atol=1e-15
    )
    prism = S.obstacle_mesh(Polygon(notch), planar_depth_m=depth)
    np.testing.assert_allclose(prism.vertices[:5, 1:], notch, atol=0)
    np.testing.assert_allclose(np.abs(prism.vertices[:, 0]), depth / 2)


@given(st.lists(st.floats(0.05, 1.0), min_size=5, max_size=12), st.integers(0, 1))
@settings(max_examples=40, deadline=None)
def test_triangulation_covers_star_polygons(radii: list[float], reverse: int) -> None:
    """Star-shaped (often non-convex) polygons: the ear-clipping triangles are
    counter-clockwise and their areas add up to the shoelace area."""
    ang = np.linspace(0, 2 * np.pi, len(radii), endpoint=False)
    v = np.column_stack([np.cos(ang), np.sin(ang)]) * np.asarray(radii)[:, None]
    if reverse:
        v = v[::-1]
    tri = S.triangulate_polygon(v)
    assert tri.shape == (len(v) - 2, 3)
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    areas = 0.5 * (
        (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    )
    assert np.all(areas > -1e-15)
    shoelace = 0.5 * abs(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    assert areas.sum() == pytest.approx(shoelace, rel=1e-12)


def test_degenerate_polygon_is_refused() -> None:
    with pytest.raises(CommandError, match="not drawable"):
        S.triangulate_polygon([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(CommandError, match="self-intersecting"):
        S.triangulate_polygon([[0, 0], [3, 2], [3, 0], [0, 1]])


@given(st.integers(0, 10_000))
@settings(max_examples=60, deadline=None)
def test_quaternions_match_scipy(seed: int) -> None:
    R = Rotation.random(random_state=seed).as_matrix()
    q = S.wxyz_from_matrix(R)
    ref = Rotation.from_matrix(R).as_quat()  # (x, y, z, w)
    ref = np.array([ref[3], *ref[:3]]) * (1 if ref[3] >= 0 else -1)
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(S.matrix_from_wxyz(q), R, atol=1e-12)


def test_quaternion_of_half_turns() -> None:
    """Rotations by π (trace −1) take the other pivots of Shepperd's method."""
    for axis in np.eye(3):
        R = Rotation.from_rotvec(math.pi * axis).as_matrix()
        np.testing.assert_allclose(S.matrix_from_wxyz(S.wxyz_from_matrix(R)), R, atol=1e-12)


def test_planar_region_mesh_area_and_points() -> None:
    centres = np.array([[0.0, 0.01], [0.001, 0.01], [0.001, 0.011]])
    mesh = S.planar_region_mesh(centres, 0.001)
    tri = mesh.vertices[mesh.faces]
    area = (
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    assert area == pytest.approx(3 * 0.001**2, rel=1e-12)
    np.testing.assert_array_equal(S.workspace_points(centres, 2)[:, 0], 0.0)
    np.testing.assert_array_equal(S.workspace_points(centres, 2)[:, 1:], centres)


def test_camera_frames_the_scene() -> None:
    rb = load_robot("planar-7")
    sc = S.build_scene(rb, np.zeros(7), np.ones(7, bool), obstacles=[Circle((0.03, 0.06), 0.01)])
    lo, hi = S.scene_bounds(sc)
    pos, look = S.camera_pose(lo, hi, fov_rad=math.radians(75))
    np.testing.assert_allclose(look, 0.5 * (lo + hi))
    radius = 0.5 * np.linalg.norm(hi - lo)
    # the sphere's central cross-section fills the vertical field of view
    assert radius / np.linalg.norm(pos - look) == pytest.approx(math.tan(math.radians(75) / 2))
    assert hi[1] >= 0.04 and hi[2] >= 0.07  # the obstacle's slab is inside the bounds


def test_posture_rejects_wrong_shapes() -> None:
    model = S.RobotModel.build(load_robot("planar-7"))
    with pytest.raises(CommandError, match=r"expected \(7,\)"):
        model.posture(np.zeros(6), np.zeros(6, bool))


def test_boundary_cells_are_the_shell() -> None:
    occ = np.zeros((7, 7, 7), bool)
    occ[1:6, 1:6, 1:6] = True  # a 5^3 block
    shell = S.boundary_cells(occ)
    assert shell.sum() == 5**3 - 3**3
    assert not shell[3, 3, 3] and shell[1, 3, 3] and not shell[0, 0, 0]
    full = np.ones((4, 4), bool)  # cells on the raster's edge count as boundary
    assert S.boundary_cells(full).sum() == 16 - 4


@pytest.mark.parametrize("name", ROBOTS)
def test_hole_plates_hold_the_holes(name: str) -> None:
    """Each link's plate (a disc in its link frame) contains that link's four holes: they
    lie in its mid-plane, inside its radius."""
    rb = load_robot(name)
    theta = _random_theta(rb, 8)
    model = S.RobotModel.build(rb)
    p = model.posture(theta, np.ones(rb.n_joints, bool))
    holes = _holes_by_hand(rb, theta)
    for i, (pose, z) in enumerate(zip(p.links, model.plate_offsets_m(), strict=True)):
        rot = S.matrix_from_wxyz(pose.wxyz)
        centre = pose.position + rot @ np.array([0.0, 0.0, z])
        rel = holes[i] - centre
        np.testing.assert_allclose(rel @ rot[:, 2], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), rb.r, atol=1e-12)
        assert rb.r < model.plate_radius_m
