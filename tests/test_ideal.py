"""Ideal lock-aware kinematics: Table II, displacement round trips, the snap, TDR reproduction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit import Robot, RobotState, ideal
from rtrkit.analysis.reproduce import PAPER_TABLE2, table2
from rtrkit.model.errors import CommandError, JointLimitError
from rtrkit.model.kinematics import joint_angles_from_segments, tip_pose_batch
from rtrkit.model.tendons import displacements, form_length, joint_tendon_lengths_geometric


def test_table2_reproduced():
    # The paper prints two decimals: agreement to 0.005° is agreement with the table.
    for case in table2():
        np.testing.assert_allclose(case.theta_deg, case.paper_theta_deg, atol=0.005)
        expected_locked = [PAPER_TABLE2[case.case][j][0] == "Locked" for j in range(1, 8)]
        assert case.locked.tolist() == expected_locked


def _virtual_work_residual(robot, g, theta, tension):
    # Independent of rtrkit.ideal: moment of the tendons from −T·∂l/∂θ by central differences
    # of the hole-to-hole geometric lengths.
    h = 1e-7
    lp = joint_tendon_lengths_geometric(
        np.array([theta + h]), np.array([g]), robot.d1, robot.d3, robot.r
    )[0]
    lm = joint_tendon_lengths_geometric(
        np.array([theta - h]), np.array([g]), robot.d1, robot.d3, robot.r
    )[0]
    moment = -(np.asarray(tension) * (lp - lm) / (2 * h)).sum()
    return robot.k_free_per_joint[0] * theta - moment


@pytest.mark.parametrize(
    "tension", [[0.7085, 0, 0, 0], [0, 0.3, 0, 0], [0, 0.4, 0.2, 0.0], [0.2, 0, 0, 0.5]]
)
@pytest.mark.parametrize("g", [0, 1])
def test_free_angle_satisfies_virtual_work(tension, g):
    robot = Robot.load("spatial-7")
    theta = ideal.free_angle_under_tension(robot, g, tension)
    # FD moment error ~ T·h² ~ 1e-14 N·m; the stiffness 0.01 N·m/rad turns 1e-10 N·m into 1e-8 rad.
    assert abs(_virtual_work_residual(robot, g, theta, tension)) < 1e-10


@pytest.mark.parametrize("preset", ["planar-7", "spatial-7"])
@pytest.mark.parametrize(
    "locks",
    [{}, {2: 0.0, 4: 0.0, 6: 0.0}, {3: 16.0, 2: 0.0, 4: 0.0, 6: 0.0}, {1: -10.0, 5: 20.0}],
)
@pytest.mark.parametrize("angle_deg", [-30.0, -5.0, 12.0, 40.0])
def test_displacement_angle_displacement_round_trip(preset, locks, angle_deg):
    robot = Robot.load(preset)
    start = RobotState.from_locks(robot, locks)
    free = start.free
    # angle -> displacement: set the free x-joints to the angle, measure the tendons geometrically
    theta = start.theta_rad.copy()
    x_free = robot.groups[0][free[robot.groups[0]]]
    theta[x_free] = np.radians(angle_deg)
    k = 1 if angle_deg > 0 else 0  # the tight tendon of the x-group
    delta = float(displacements(robot, theta)[k])
    # displacement -> angle through the closed-form inverse
    back = ideal.solve_group_angles(robot, start.theta_rad, free, {0: (k, delta)})
    np.testing.assert_allclose(back, theta, atol=1e-10)
    # angle -> displacement again
    assert float(displacements(robot, back)[k]) == pytest.approx(delta, abs=1e-13)


@settings(max_examples=60, deadline=None)
@given(ax=st.floats(-40, 40), ay=st.floats(-40, 40), nlock=st.integers(0, 3))
def test_coupled_two_group_solve(ax, ay, nlock):
    # Both groups driven on a spatial robot: the two total-length equations are coupled through
    # the on-axis terms. Check the solved posture's geometric lengths hit both targets.
    robot = Robot.load("spatial-7")
    locks = {j: 0.0 for j in (2, 3, 6)[:nlock]}
    start = RobotState.from_locks(robot, locks)
    theta = start.theta_rad.copy()
    fx = robot.groups[0][start.free[robot.groups[0]]]
    fy = robot.groups[1][start.free[robot.groups[1]]]
    theta[fx] = np.radians(ax)
    theta[fy] = np.radians(ay)
    kx = 1 if ax > 0 else 0
    ky = 2 if ay > 0 else 3
    d = displacements(robot, theta)
    got = ideal.solve_group_angles(
        robot, start.theta_rad, start.free, {0: (kx, d[kx]), 1: (ky, d[ky])}
    )
    lengths = joint_tendon_lengths_geometric(
        got, robot.axis_index, robot.d1, robot.d3, robot.r
    ).sum(axis=0)
    assert robot.n_joints * robot.pitch_m - lengths[kx] == pytest.approx(d[kx], abs=1e-12)
    assert robot.n_joints * robot.pitch_m - lengths[ky] == pytest.approx(d[ky], abs=1e-12)
    np.testing.assert_allclose(got, theta, atol=1e-8)


def test_snap_of_joint_unlocked_under_tension():
    robot = Robot.load("planar-7")
    s0 = RobotState.straight(robot)
    r1 = ideal.step(robot, s0, [0, 1, 2], angle_rad={0: np.radians(-25.0)})
    assert r1.after.locked.all()
    assert r1.after.tension_n[0] > 0 and r1.after.tension_n[1] == 0  # t1 holds θ < 0
    # Unlock joints 5 and 6 with no command: they snap to the free equilibrium under the held
    # tension, which is the angle the free joints had when they were locked (same tension).
    r2 = ideal.step(robot, r1.after, [4, 5])
    np.testing.assert_allclose(r2.unlocked.theta_deg[[4, 5]], -25.0, atol=1e-9)
    np.testing.assert_allclose(r2.snap_rad[[4, 5]], np.radians(-25.0), atol=1e-9)
    np.testing.assert_allclose(r2.after.theta_deg[:3], -25.0, atol=1e-12)  # locked joints stay
    # The held tension satisfies the virtual-work equilibrium at −25° (independent FD check).
    assert abs(_virtual_work_residual(robot, 0, np.radians(-25.0), r1.after.tension_n)) < 1e-10


def test_tdr_configuration_reproduced_by_rtr_steps():
    # A 2-segment TDR configuration (per-segment constant angle) is reached by the RTR in two
    # time-phased steps: drive segment 1 with the rest locked, then segment 2.
    rtr = Robot.load("planar-7")
    tdr = rtr.as_tdr([3, 4])
    seg = np.radians([18.0, -31.0])
    target = joint_angles_from_segments(tdr, seg)
    s = RobotState.straight(rtr)
    s = ideal.step(rtr, s, [0, 1, 2], angle_rad={0: seg[0]}).after
    # drive by displacement this time: the displacement the second segment needs
    theta_goal = s.theta_rad.copy()
    theta_goal[3:] = seg[1]
    delta_t1 = float(displacements(rtr, theta_goal)[0])
    s = ideal.step(rtr, s, [3, 4, 5, 6], displacement_m={0: delta_t1}).after
    np.testing.assert_allclose(s.theta_rad, target, atol=1e-10)
    p_rtr, r_rtr = tip_pose_batch(rtr, s.theta_rad)
    p_tdr, r_tdr = tip_pose_batch(tdr, target)
    np.testing.assert_allclose(p_rtr, p_tdr, atol=1e-15)
    np.testing.assert_allclose(r_rtr, r_tdr, atol=1e-15)


def test_force_control_independent_of_free_count():
    robot = Robot.load("planar-7")
    angles = []
    for locks in ({}, {2: 0.0}, {1: 5.0, 2: 0.0, 3: 10.0, 4: 0.0}):
        st_ = RobotState.from_locks(robot, locks)
        th = ideal.force_control_angles(robot, st_, [0, 0.5, 0, 0])
        angles.append(th[~st_.locked])
    flat = np.concatenate(angles)
    np.testing.assert_allclose(flat, flat[0], atol=1e-12)


def test_limits_are_reported_not_clipped():
    robot = Robot.load("planar-7")
    s0 = RobotState.straight(robot)
    with pytest.raises(JointLimitError, match="limit") as info:
        ideal.step(robot, s0, [0], angle_rad={0: np.radians(60.0)})
    assert info.value.joints == [1]
    # Too much displacement for two free joints: the needed angle is past the stop.
    with pytest.raises(JointLimitError):
        ideal.step(robot, s0, [0, 1], displacement_m={1: 0.012})
    with pytest.raises(JointLimitError, match="stop"):
        ideal.force_control_angles(robot, RobotState.straight(robot, locked=False), [5.0, 0, 0, 0])


def test_bad_commands():
    robot = Robot.load("spatial-7")
    s0 = RobotState.straight(robot)
    with pytest.raises(CommandError, match="antagonistic"):
        ideal.step(robot, s0, [0], displacement_m={0: 0.001, 1: 0.001})
    with pytest.raises(CommandError, match="none of them is free"):
        ideal.step(robot, s0, [0], displacement_m={2: 0.001})  # joint 1 is an x-joint
    with pytest.raises(CommandError, match="does not exist"):
        ideal.step(robot, s0, [7])
    with pytest.raises(CommandError, match="planar"):
        ideal.step(
            Robot.load("planar-7"),
            RobotState.straight(Robot.load("planar-7")),
            [0],
            displacement_m={2: 0.001},
        )


def test_per_joint_total_length_equation_holds():
    # docs/model.md#ideal-kinematics' equation Σ_locked l(θ_j) + Σ_free l(θ) + Σ_other l0 = L_k(straight) − Δk, typed out.
    robot = Robot.load("spatial-7")
    start = RobotState.from_locks(robot, {3: 16.0, 2: 0.0, 4: 0.0, 6: 0.0})
    res = ideal.step(robot, start, [], displacement_m={1: 0.003}, relative=False, relock=False)
    th = res.after.theta_rad
    total = sum(
        float(
            form_length(th[j], (-1 if robot.axis_index[j] == 0 else 0), robot.d1, robot.d3, robot.r)
        )
        for j in range(7)
    )
    assert 7 * robot.pitch_m - total == pytest.approx(0.003, abs=1e-13)
    free_x = [0, 4, 6]
    np.testing.assert_allclose(th[free_x], th[0], atol=1e-14)


@pytest.mark.parametrize("angle_deg", [-33.0, 21.0])
def test_displacement_for_common_angle_drives_back_to_that_angle(angle_deg):
    robot = Robot.load("spatial-7")
    start = RobotState.from_locks(robot, {2: 0.0, 3: 10.0})
    k, delta, _ = ideal.displacement_for_common_angle(robot, start, 0, np.radians(angle_deg))
    assert k == (0 if angle_deg < 0 else 1)
    res = ideal.step(robot, start, [], displacement_m={k: delta}, relock=False)
    free_x = robot.groups[0][start.free[robot.groups[0]]]
    np.testing.assert_allclose(res.after.theta_deg[free_x], angle_deg, atol=1e-9)


def test_paying_out_bends_back_then_goes_slack():
    # From a posture held by t1 (x-joints at −30°), paying t1 out lets the joints spring back
    # toward 0°; paying out more than the bend took leaves t1 slack at 0° (nothing pulls).
    robot = Robot.load("planar-7")
    s1 = ideal.step(robot, RobotState.straight(robot), [0, 1, 2], angle_rad={0: np.radians(-30.0)})
    d1 = float(s1.displacement_m[0])
    part = ideal.step(robot, s1.after, [0, 1, 2], displacement_m={0: -0.5 * d1}, relative=True)
    assert part.slack == () and -30.0 < part.after.theta_deg[0] < 0.0
    over = ideal.step(robot, s1.after, [0, 1, 2], displacement_m={0: -1.5 * d1}, relative=True)
    assert over.slack == (0,)
    np.testing.assert_allclose(over.after.theta_rad, 0.0, atol=0)
    assert over.after.tension_n[0] == 0.0


def test_coupled_slack_does_not_bend_the_other_group():
    # Pulling t3 5 mm bends the y-joints; their on-axis terms shorten t1's path by more than the
    # 0.02 mm t1 was pulled, so t1 is slack and the x-joints stay at 0° (statics agrees).
    robot = Robot.load("spatial-7")
    res = ideal.step(
        robot, RobotState.straight(robot, locked=False), [], displacement_m={0: 2e-5, 2: 0.005}
    )
    assert res.slack == (0,)
    np.testing.assert_allclose(res.after.theta_rad[robot.groups[0]], 0.0, atol=0)
    assert np.all(res.after.theta_rad[robot.groups[1]] > 0)


def test_joint_locked_at_its_limit_can_be_unlocked_again():
    # A joint bent to exactly −54° (its stop) holds a tension whose equilibrium is the stop
    # itself. Rounding in the held tension (1e-14 relative here) must not turn that into
    # "beyond the stop" when a joint is unlocked under it.
    robot = Robot.load("planar-7")
    k, t = ideal.tension_for_angle(robot, 0, -float(robot.limit_rad[0]))
    tension = np.zeros(4)
    tension[k] = t * (1 + 1e-14)
    theta = ideal.free_angle_under_tension(robot, 0, tension)
    assert theta == pytest.approx(-robot.limit_rad[0], abs=1e-12)
    s1 = ideal.step(robot, RobotState.straight(robot), [0, 1], angle_rad={0: -robot.limit_rad[0]})
    s2 = ideal.step(robot, s1.after, [2])
    np.testing.assert_allclose(s2.after.theta_rad[:3], -robot.limit_rad[0], atol=1e-12)
