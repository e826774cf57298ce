"""The collision model against analytic cases and brute-force sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import (
    Box2D,
    Box3D,
    Capsule,
    Circle,
    CollisionModel,
    Polygon,
    Sphere,
    backbone_points,
    certify_segment,
    point_segment_distance,
    points_in_polygon,
    segment_box_distance_3d,
    segment_polygon_distance,
    segment_segment_distance_2d,
    segment_segment_distance_3d,
)

# Closed forms are exact up to rounding: 1e-12 m on millimetre-to-metre inputs.
EXACT = 1e-12


def _brute_seg_seg(p0, p1, q0, q1, k=801):
    s = np.linspace(0, 1, k)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1).min()


def test_point_segment_analytic():
    # perpendicular foot inside, and beyond each end
    assert point_segment_distance([0.5, 2.0, 0], [0, 0, 0], [1, 0, 0]) == pytest.approx(
        2.0, abs=EXACT
    )
    assert point_segment_distance([3.0, 4.0, 0], [0, 0, 0], [0, 0, 0]) == pytest.approx(
        5.0, abs=EXACT
    )
    assert point_segment_distance([-3.0, 4.0, 0], [0, 0, 0], [1, 0, 0]) == pytest.approx(
        5.0, abs=EXACT
    )


def test_segment_segment_3d_analytic():
    # skew perpendicular lines crossing over at distance 1 (common normal along y)
    assert segment_segment_distance_3d(
        [0, 0, 0], [1, 0, 0], [0.5, 1, -1], [0.5, 1, 1]
    ) == pytest.approx(1.0, abs=EXACT)
    # parallel, overlapping: the gap
    assert segment_segment_distance_3d(
        [0, 0, 0], [1, 0, 0], [0.2, 0, 2], [0.7, 0, 2]
    ) == pytest.approx(2.0, abs=EXACT)
    # parallel, disjoint along the axis: end to end
    assert segment_segment_distance_3d([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0]) == pytest.approx(
        math.sqrt(2), abs=EXACT
    )
    # crossing: 0
    assert segment_segment_distance_3d(
        [-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]
    ) == pytest.approx(0.0, abs=EXACT)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=12, max_size=12))
def test_segment_segment_3d_against_brute_force(v):
    p0, p1, q0, q1 = (np.array(v[i : i + 3]) for i in range(0, 12, 3))
    d = float(segment_segment_distance_3d(p0, p1, q0, q1))
    b = _brute_seg_seg(p0, p1, q0, q1)
    # Sampling 801 points per segment overestimates by at most half a sample spacing
    # on each segment (≤ 2·sqrt(3)/800 ≈ 4.4e-3 here); the closed form is never above.
    assert d <= b + 1e-12
    assert b - d <= 4.5e-3


def test_segment_segment_2d():
    assert segment_segment_distance_2d([0, 0], [2, 2], [0, 2], [2, 0]) == 0.0  # crossing
    assert segment_segment_distance_2d([0, 0], [1, 0], [0, 1], [1, 1]) == pytest.approx(
        1.0, abs=EXACT
    )
    assert segment_segment_distance_2d([0, 0], [1, 0], [2, 0], [3, 0]) == pytest.approx(
        1.0, abs=EXACT
    )


def test_polygon_concave_and_inside():
    # L-shaped (concave) polygon: the notch is the square (1..2, 1..2)
    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    assert points_in_polygon([[0.5, 0.5], [1.5, 1.5], [0.5, 1.5]], L).tolist() == [
        True,
        False,
        True,
    ]
    # a segment inside the notch, 0.25 from both notch edges
    assert segment_polygon_distance([1.25, 1.25], [1.25, 1.9], L) == pytest.approx(0.25, abs=EXACT)
    assert segment_polygon_distance([0.2, 0.2], [0.4, 0.4], L) == 0.0  # inside
    assert segment_polygon_distance([-1, 0.5], [3, 0.5], L) == 0.0  # crossing
    assert segment_polygon_distance([3, -1], [3, 3], L) == pytest.approx(1.0, abs=EXACT)


def test_rotated_box_2d():
    # a 2×2 square rotated 45°: its corner lies at distance sqrt(2) from the centre on +y
    box = Box2D((0.0, 0.0), (2.0, 2.0), math.radians(45))
    assert segment_polygon_distance([3.0, -1], [3.0, 1], box.vertices()) == pytest.approx(
        3 - math.sqrt(2), abs=1e-12
    )


def test_segment_box_3d():
    c, h = np.zeros(3), np.array([0.5, 0.5, 0.5])
    # parallel to the top face, 1.5 above the centre: gap 1.0
    assert segment_box_distance_3d([-1, 0, 1.5], [1, 0, 1.5], c, h) == pytest.approx(1.0, abs=1e-9)
    # pointing at a corner from outside, stopping 1 short along the diagonal: distance 1
    u = np.ones(3) / math.sqrt(3)
    corner = h
    assert segment_box_distance_3d(corner + 5 * u, corner + u, c, h) == pytest.approx(1.0, abs=1e-9)
    # through the box: 0
    assert segment_box_distance_3d([-2, 0.1, 0.1], [2, 0.1, 0.1], c, h) == pytest.approx(
        0.0, abs=1e-12
    )


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-2, 2), min_size=6, max_size=6))
def test_segment_box_3d_against_sampling(v):
    a, b = np.array(v[:3]), np.array(v[3:])
    c, h = np.array([0.1, -0.2, 0.3]), np.array([0.4, 0.3, 0.6])
    d = float(segment_box_distance_3d(a, b, c, h))
    s = np.linspace(0, 1, 4001)[:, None]
    p = a + s * (b - a)
    brute = np.linalg.norm(np.maximum(np.abs(p - c) - h, 0), axis=1).min()
    # brute force overestimates by at most half a sample step (|b - a| / 8000 <= 8.7e-4);
    # the golden-section search converges to 1e-12 of the segment.
    assert brute - 9e-4 <= d <= brute + 1e-9


def test_backbone_points_match_homogeneous_transforms():
    for name in ("planar-7", "paper-prototype"):
        rb = Robot.load(name)
        th = np.random.default_rng(1).uniform(-0.9, 0.9, (6, rb.n_joints))
        frames = link_frames(rb, th)
        ref_joints = frames[:, 1:, :3, 3]
        ref_tip = frames[:, -1, :3, 3] + rb.tip_offset_m * frames[:, -1, :3, 2]
        pts = backbone_points(rb, th)
        np.testing.assert_allclose(pts[:, 1:-1], ref_joints, atol=1e-15)
        np.testing.assert_allclose(pts[:, -1], ref_tip, atol=1e-15)


def test_straight_robot_clearances():
    rb = Robot.load("planar-7")  # straight: the centre line is y = 0, z in [0, 75 mm]
    model = CollisionModel(
        rb,
        (
            Circle((0.02, 0.03), 0.005, "c"),
            Polygon(((-0.03, 0.1), (-0.01, 0.1), (-0.01, 0.12)), "p"),
        ),
        0.002,
    )
    c = model.clearances(np.zeros(7))
    # circle: 20 mm off the line, radius 5, link radius 2 -> 13 mm for the links spanning z = 30 mm
    assert c[:, 0].min() == pytest.approx(0.013, abs=EXACT)
    # polygon: nearest vertex (-0.01, 0.1) to the tip (0, 0.075): sqrt(0.01² + 0.025²) - 0.002
    assert c[:, 1].min() == pytest.approx(math.hypot(0.01, 0.025) - 0.002, abs=EXACT)
    sp = Robot.load("paper-prototype")
    m3 = CollisionModel(
        sp,
        (
            Sphere((0.0, 0.01, 0.04), 0.003, "s"),
            Box3D((0.0, 0.0, 0.09), (0.02, 0.02, 0.01), "b"),
            Capsule((-0.01, 0.02, 0.0), (0.01, 0.02, 0.0), 0.001, "k"),
        ),
        0.002,
    )
    c3 = m3.clearances(np.zeros(7)).min(axis=0)
    np.testing.assert_allclose(c3, [0.01 - 0.005, 0.085 - 0.075 - 0.002, 0.02 - 0.003], atol=1e-9)


def test_planar_obstacle_on_spatial_robot_is_refused():
    with pytest.raises(CommandError, match="planar"):
        CollisionModel(Robot.load("paper-prototype"), (Circle((0, 0.05), 0.01),), 0.002)


def test_certified_motion():
    rb = Robot.load("planar-7")
    model = CollisionModel(rb, (Circle((0.0, 0.075), 0.004, "top"),), 0.002)
    a = np.radians([20.0] * 7)
    b = -a
    # Both ends are clear, the straight posture in between touches the disc above the tip.
    assert model.min_clearance(np.stack([a, b])).min() > 0
    assert not certify_segment(model, a, b, 5e-4).clear
    # Half the way is clear: certified, and a dense sampling agrees.
    half = np.radians([20.0] * 3 + [10.0] * 4)
    chk = certify_segment(model, a, half, 5e-4)
    assert chk.clear
    s = np.linspace(0, 1, 2001)[:, None]
    assert model.min_clearance(a + s * (half - a)).min() > 0
