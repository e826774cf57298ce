"""The compiled batch tip-pose kernel: its own sin/cos, block edges, non-finite input, ``out=``.

Reference everywhere: :func:`rtrkit.kinematics.tip_transform`, the explicit 4×4 product with
numpy's (libm's) sin/cos — an independent formulation of the same chain.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit import Robot
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import (
    _BLOCK,
    _SINCOS_MAX_ABS_RAD,
    has_compiled_kernels,
    tip_pose_batch,
    tip_transform,
)

needs_numba = pytest.mark.skipif(not has_compiled_kernels(), reason="numba extra not installed")

# The kernel's sin/cos is fdlibm's (< 1 ulp from the true value, as libm's is), so the two
# formulations differ only by rounding: a few ulps per joint. Over ≤ 20 joints that stays far
# below 1e-14 m on a ≤ 0.21 m reach (ulp(0.2) ≈ 2.8e-17) and 1e-13 on unit rotation entries.
POS_TOL = 1e-14
ROT_TOL = 1e-13


def _robot(axes: list[str]) -> Robot:
    return Robot.from_dict(
        {
            "name": "kernel-test",
            "joints": {"axes": axes},
            "geometry": {"d1": 0.004, "d3": 0.006, "r": 0.003, "tip_offset": 0.007},
        }
    )


def _assert_matches_reference(robot: Robot, theta: np.ndarray) -> None:
    pos, rot = tip_pose_batch(robot, theta, backend="numba")
    ref = tip_transform(robot, theta)
    np.testing.assert_allclose(pos, ref[..., :3, 3], rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(rot, ref[..., :3, :3], rtol=0, atol=ROT_TOL)


@needs_numba
@pytest.mark.parametrize("axes", [["x"], ["y"], ["y", "x", "x", "y", "y"], ["x", "y"] * 10])
@pytest.mark.parametrize("batch", [1, _BLOCK - 1, _BLOCK, _BLOCK + 1, 3 * _BLOCK + 5])
def test_block_edges_and_first_joint_axis(axes, batch):
    # Joint 1 is special-cased in the kernel (it starts from the identity) for either axis;
    # batches around the block length exercise the partial last block.
    robot = _robot(axes)
    theta = np.random.default_rng(batch).uniform(-1.6, 1.6, (batch, robot.n_joints))
    _assert_matches_reference(robot, theta)


@needs_numba
def test_sincos_quadrants_and_reduction_edges():
    # Every quadrant of the reduction k = rint(2θ/π), the exact boundaries ±π/4 + kπ/2 between
    # them, multiples of π/2 (where sin or cos is 0), and angles near the limit of the fast
    # reduction, on both sides of it, inside one block.
    k = np.arange(-12, 13)
    special = np.concatenate(
        [
            k * np.pi / 2,
            k * np.pi / 2 + np.pi / 4,
            np.nextafter(k * np.pi / 2 + np.pi / 4, np.inf),
            np.nextafter(k * np.pi / 2 + np.pi / 4, -np.inf),
            [0.0, -0.0, 1e-300, -1e-12],
            np.array([-1.0, 1.0]) * np.nextafter(_SINCOS_MAX_ABS_RAD, 0.0),
            np.array([-1.0, 1.0]) * np.nextafter(_SINCOS_MAX_ABS_RAD, np.inf),
            [3.0e5, -7.5e8, 1.0e15],
        ]
    )
    robot = _robot(["x"])
    theta = special[:, None]
    _assert_matches_reference(robot, theta)
    # One joint about x: R = Rot_x(θ), so the entries are exactly sin and cos of θ.
    _, rot = tip_pose_batch(robot, theta, backend="numba")
    # Tolerance: for |θ| ≤ 1e5 both are < 1 ulp from the truth; beyond, the libm-based
    # reduction atan2(sin θ, cos θ) adds one rounding of a value ≤ π (≤ 4.5e-16).
    np.testing.assert_allclose(rot[:, 2, 1], np.sin(special), rtol=0, atol=1e-15)
    np.testing.assert_allclose(rot[:, 1, 1], np.cos(special), rtol=0, atol=1e-15)


@needs_numba
def test_non_finite_angles_give_nan_rows_only():
    # NaN and ±inf are not clipped or replaced: the configurations holding them come out NaN,
    # and the other configurations of the same block are unaffected.
    robot = Robot.load("spatial-7")
    theta = np.random.default_rng(3).uniform(-0.9, 0.9, (2 * _BLOCK, 7))
    bad = {5: np.nan, 17: np.inf, _BLOCK + 2: -np.inf}
    for row, value in bad.items():
        theta[row, 3] = value
    pos, rot = tip_pose_batch(robot, theta, backend="numba")
    rows = np.isnan(pos).any(axis=1) | np.isnan(rot).any(axis=(1, 2))
    assert sorted(np.flatnonzero(rows)) == sorted(bad)
    good = ~rows
    ref = tip_transform(robot, theta[good])
    np.testing.assert_allclose(pos[good], ref[:, :3, 3], rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(rot[good], ref[:, :3, :3], rtol=0, atol=ROT_TOL)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_out_arrays_are_filled_in_place(backend):
    robot = Robot.load("planar-7")
    theta = np.random.default_rng(4).uniform(-0.9, 0.9, (3, 50, 7))
    pos = np.full((3, 50, 3), np.nan)
    rot = np.full((3, 50, 3, 3), np.nan)
    got = tip_pose_batch(robot, theta, backend=backend, out=(pos, rot))
    assert got[0] is pos and got[1] is rot
    ref = tip_transform(robot, theta)
    np.testing.assert_allclose(pos, ref[..., :3, 3], rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(rot, ref[..., :3, :3], rtol=0, atol=ROT_TOL)


@pytest.mark.parametrize(
    ("pos", "rot", "field"),
    [
        (np.empty((10, 2)), np.empty((10, 3, 3)), "out pos"),
        (np.empty((10, 3)), np.empty((10, 3, 3), dtype=np.float32), "out rot"),
        (np.empty((10, 3)), np.empty((10, 3, 3, 2))[..., 0], "out rot"),
        ([[0.0] * 3] * 10, np.empty((10, 3, 3)), "out pos"),
    ],
)
def test_bad_out_arrays_are_refused(pos, rot, field):
    with pytest.raises(CommandError, match=field):
        tip_pose_batch(Robot.load("planar-7"), np.zeros((10, 7)), out=(pos, rot))
