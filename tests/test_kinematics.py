"""Forward kinematics: two formulations, batch = single, closed forms, TDRs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rtrkit import Robot
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import (
    has_compiled_kernels,
    joint_angles_from_segments,
    link_frames,
    tip_heading_rad,
    tip_pose_batch,
    tip_transform,
)

PRESETS = ["planar-6", "planar-7", "spatial-7", "paper-prototype"]


def _robot(axes: str, n: int) -> Robot:
    return Robot.from_dict(
        {
            "name": f"{axes}-{n}",
            "joints": {"axes": axes, "count": n},
            "geometry": {"d1": 0.004, "d3": 0.006, "r": 0.003, "tip_offset": 0.007},
        }
    )


@pytest.mark.parametrize("axes", ["planar", "alternate"])
@pytest.mark.parametrize("n", [1, 2, 7, 20])
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_fast_path_equals_matrix_product(axes, n, backend):
    if backend == "numba" and not has_compiled_kernels():
        pytest.skip("numba extra not installed")
    robot = _robot(axes, n)
    theta = np.random.default_rng(n).uniform(-1.0, 1.0, (50, n))
    pos, rot = tip_pose_batch(robot, theta, backend=backend)
    ref = tip_transform(robot, theta)
    # Same maths, different operation order: agreement to a few ulps of the 0.2 m reach.
    np.testing.assert_allclose(pos, ref[:, :3, 3], atol=1e-14)
    np.testing.assert_allclose(rot, ref[:, :3, :3], atol=1e-13)


@settings(max_examples=40, deadline=None)
@given(theta=arrays(np.float64, (3, 5, 7), elements=st.floats(-1.5, 1.5)))
def test_batch_equals_single(theta):
    robot = Robot.load("spatial-7")
    pos, rot = tip_pose_batch(robot, theta)
    for idx in np.ndindex(theta.shape[:-1]):
        p1, r1 = tip_pose_batch(robot, theta[idx])
        np.testing.assert_allclose(pos[idx], p1, atol=1e-15)
        np.testing.assert_allclose(rot[idx], r1, atol=1e-15)
    frames = link_frames(robot, theta)
    assert frames.shape == (3, 5, 8, 4, 4)
    np.testing.assert_allclose(frames[1, 2], link_frames(robot, theta[1, 2]), atol=1e-15)


def test_planar_closed_form():
    # Independent planar derivation: the z axis after cumulative angle Φ_n is (0, −sinΦ_n, cosΦ_n),
    # and the chain is d3 along e_z, then L along each link, then tip_offset on link N.
    robot = Robot.load("planar-7")
    rng = np.random.default_rng(7)
    theta = rng.uniform(-0.9, 0.9, (20, 7))
    phi = np.cumsum(theta, axis=1)
    lengths = np.r_[np.full(6, robot.pitch_m), robot.tip_offset_m]
    y = -(lengths * np.sin(phi)).sum(axis=1)
    z = robot.d3 + (lengths * np.cos(phi)).sum(axis=1)
    pos, rot = tip_pose_batch(robot, theta)
    np.testing.assert_allclose(pos[:, 0], 0.0, atol=1e-16)
    np.testing.assert_allclose(pos[:, 1], y, atol=1e-15)
    np.testing.assert_allclose(pos[:, 2], z, atol=1e-15)
    np.testing.assert_allclose(
        tip_heading_rad(rot[:, :, 2]), np.angle(np.exp(1j * phi[:, -1])), atol=1e-13
    )


@pytest.mark.parametrize("preset", PRESETS)
def test_straight_robot(preset):
    robot = Robot.load(preset)
    pos, rot = tip_pose_batch(robot, np.zeros(robot.n_joints))
    np.testing.assert_allclose(pos, [0.0, 0.0, robot.total_length_m], atol=1e-16)
    np.testing.assert_allclose(rot, np.eye(3), atol=1e-16)


def test_sign_conventions():
    # docs/model.md#frames: Rot(x, θ>0) tips +z toward −y; Rot(y, θ>0) tips +z toward +x.
    robot = Robot.load("spatial-7")
    theta = np.zeros(7)
    theta[0] = 0.3
    _, rot = tip_pose_batch(robot, theta)
    assert rot[1, 2] < 0 and abs(rot[0, 2]) < 1e-15
    theta[:] = 0
    theta[1] = 0.3
    _, rot = tip_pose_batch(robot, theta)
    assert rot[0, 2] > 0 and abs(rot[1, 2]) < 1e-15


def test_rotations_are_orthonormal():
    robot = _robot("alternate", 20)
    theta = np.random.default_rng(0).uniform(-1.5, 1.5, (1000, 20))
    _, rot = tip_pose_batch(robot, theta)
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-13
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-13)


def test_tdr_segment_angles_expand():
    tdr = Robot.load("spatial-7").as_tdr([3, 4])
    seg = np.array([[0.1, -0.2], [0.3, 0.05]])  # per segment: (x-angle, y-angle)
    theta = joint_angles_from_segments(tdr, seg)
    # axes x y x | y x y x
    np.testing.assert_allclose(theta, [0.1, -0.2, 0.1, 0.05, 0.3, 0.05, 0.3])
    planar = Robot.load("planar-6").as_tdr([2, 2, 2])
    np.testing.assert_allclose(
        joint_angles_from_segments(planar, [0.1, 0.2, 0.3]), [0.1, 0.1, 0.2, 0.2, 0.3, 0.3]
    )
    with pytest.raises(CommandError, match="RTR"):
        joint_angles_from_segments(Robot.load("planar-6"), [0.1])


def test_wrong_shape_is_an_error():
    with pytest.raises(CommandError, match="expected"):
        tip_pose_batch(Robot.load("planar-6"), np.zeros(5))
