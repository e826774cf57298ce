"""Tendon geometry: closed forms against hole-to-hole geometry, inverses, derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit import Robot
from rtrkit.model.errors import DomainError
from rtrkit.model.kinematics import hole_positions
from rtrkit.model.tendons import (
    displacement_jacobian,
    displacements,
    form_length,
    form_length_derivative,
    joint_tendon_length_derivatives,
    joint_tendon_lengths,
    joint_tendon_lengths_geometric,
    lengthening_length,
    on_axis_length,
    shortening_length,
    tendon_index,
    theta_from_lengthening_length,
    theta_from_shortening_length,
)

lengths_m = st.floats(min_value=1e-4, max_value=0.05)
angles = st.floats(min_value=-np.pi / 2, max_value=np.pi / 2)


@settings(max_examples=200, deadline=None)
@given(d1=lengths_m, d3=lengths_m, r=lengths_m, theta=angles, axis=st.sampled_from([0, 1]))
def test_closed_forms_equal_hole_to_hole_geometry(d1, d3, r, theta, axis):
    # Two independent formulations (paper's closed forms vs explicit rotated hole vectors);
    # only float rounding separates them: relative 1e-12 of the length.
    closed = joint_tendon_lengths(np.array([theta]), np.array([axis]), d1, d3, r)
    geo = joint_tendon_lengths_geometric(np.array([theta]), np.array([axis]), d1, d3, r)
    np.testing.assert_allclose(closed, geo, rtol=1e-12, atol=1e-15)


def test_paper_forms_match_model_md_text():
    # docs/model.md#tendon-lengths' t1/t2/t3 formulas typed out independently of the implementation.
    d1, d3, r, t = 0.005, 0.005, 0.004, np.radians(23.0)
    l1 = np.sqrt(
        (d3 + d1 * np.cos(t) + r * np.sin(t)) ** 2 + (d1 * np.sin(t) - r * np.cos(t) + r) ** 2
    )
    l2 = np.sqrt(
        (d3 + d1 * np.cos(t) - r * np.sin(t)) ** 2 + (d1 * np.sin(t) + r * np.cos(t) - r) ** 2
    )
    l3 = np.sqrt(d1**2 + d3**2 + 2 * d1 * d3 * np.cos(t))
    assert lengthening_length(t, d1, d3, r) == pytest.approx(l1, rel=1e-14)
    assert shortening_length(t, d1, d3, r) == pytest.approx(l2, rel=1e-14)
    assert on_axis_length(t, d1, d3) == pytest.approx(l3, rel=1e-14)
    # Signs (docs/model.md#holes): on an x-joint θ > 0 shortens t2 and lengthens t1; on a y-joint θ > 0
    # shortens t3 and lengthens t4.
    x = joint_tendon_lengths(np.array([t]), np.array([0]), d1, d3, r)[0]
    y = joint_tendon_lengths(np.array([t]), np.array([1]), d1, d3, r)[0]
    assert x[1] < d1 + d3 < x[0] and y[2] < d1 + d3 < y[3]


@settings(max_examples=200, deadline=None)
@given(d1=lengths_m, d3=lengths_m, r=lengths_m, theta=st.floats(-np.radians(85), np.radians(85)))
def test_inverse_of_forward_is_identity(d1, d3, r, theta):
    # The asin inverse is exact for |θ ∓ φ| ≤ 90°; we stay well inside for every geometry by
    # checking the branch condition first (it is the documented domain, not a tolerance).
    phi = np.arcsin(
        (2 * d1 * d3 - 2 * r * r)
        / np.sqrt(4 * d1**2 * d3**2 + 4 * r**4 + 4 * r**2 * (d1**2 + d3**2))
    )
    if abs(theta - phi) < np.pi / 2 - 1e-3:
        got = theta_from_shortening_length(shortening_length(theta, d1, d3, r), d1, d3, r)
        assert got == pytest.approx(theta, abs=1e-7)
    if abs(theta + phi) < np.pi / 2 - 1e-3:
        got = theta_from_lengthening_length(lengthening_length(theta, d1, d3, r), d1, d3, r)
        assert got == pytest.approx(theta, abs=1e-7)


def test_inverse_domain_is_checked():
    with pytest.raises(DomainError, match="asin domain"):
        theta_from_shortening_length(0.5, 0.005, 0.005, 0.004)
    with pytest.raises(DomainError, match="valid lengths"):
        theta_from_lengthening_length(1e-6, 0.008, 0.002, 0.001)


@pytest.mark.parametrize("form", [-1, 0, 1])
def test_length_derivative_matches_finite_differences(form):
    theta = np.linspace(-1.2, 1.2, 41)
    h = 1e-6
    fd = (
        form_length(theta + h, form, 0.005, 0.004, 0.003)
        - form_length(theta - h, form, 0.005, 0.004, 0.003)
    ) / (2 * h)
    # Central differences: truncation O(h²·l''') ~ 1e-14 m, rounding ~ eps·l/h ~ 1e-12 m/rad.
    np.testing.assert_allclose(
        form_length_derivative(theta, form, 0.005, 0.004, 0.003), fd, atol=1e-9
    )


@pytest.mark.parametrize("preset", ["planar-7", "spatial-7"])
def test_displacement_jacobian_matches_finite_differences(preset):
    robot = Robot.load(preset)
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.8, 0.8, robot.n_joints)
    jac = displacement_jacobian(robot, theta)
    h = 1e-6
    for n in range(robot.n_joints):
        e = np.zeros(robot.n_joints)
        e[n] = h
        fd = (displacements(robot, theta + e) - displacements(robot, theta - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, n], fd, atol=1e-9)
    per_joint = joint_tendon_length_derivatives(
        theta, robot.axis_index, robot.d1, robot.d3, robot.r
    )
    np.testing.assert_allclose(-per_joint.T, jac, atol=0)


@pytest.mark.parametrize("preset", ["planar-7", "spatial-7", "paper-prototype"])
def test_hole_positions_give_tendon_lengths(preset):
    # Distances between successive holes computed from the link frames must equal the
    # per-joint closed forms: frames and tendon geometry are independent code paths.
    robot = Robot.load(preset)
    theta = np.random.default_rng(1).uniform(-0.9, 0.9, (4, robot.n_joints))
    holes = hole_positions(robot, theta)  # (4, n+1, 4, 3)
    seg = np.linalg.norm(np.diff(holes, axis=-3), axis=-1)  # (4, n, 4)
    closed = joint_tendon_lengths(theta, robot.axis_index, robot.d1, robot.d3, robot.r)
    np.testing.assert_allclose(seg, closed, rtol=1e-12)


def test_straight_robot_has_zero_displacement():
    for name in ("planar-6", "spatial-7"):
        robot = Robot.load(name)
        np.testing.assert_allclose(displacements(robot, np.zeros(robot.n_joints)), 0.0, atol=1e-16)


def test_tendon_index():
    assert tendon_index("T3") == 2
    with pytest.raises(DomainError, match="valid tendons"):
        tendon_index("t5")
