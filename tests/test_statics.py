"""Statics: checked against independent derivations.

* virtual work: the moment of a tendon segment's force (from the hole positions of
  rtrkit.kinematics) equals −T·∂l/∂θ (central differences of geometric lengths);
* the paper's distal-to-proximal recursion over contact forces, in local frames;
* finite differences of the residual for the analytic Jacobian;
* the ideal (constant-curvature) kinematics of rtrkit.ideal at μ = 0, force and
  displacement control, under lock patterns; Table II;
* scipy.optimize.root on the vectorised numpy residual (a second implementation);
* closed forms for stability (on-axis softening T·d1·d3/L), stops and slack.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import root

from rtrkit import Robot, ideal, statics
from rtrkit.analysis.reproduce import PAPER_TABLE2, TABLE2_TENSION_N
from rtrkit.model.errors import CommandError, ConvergenceError
from rtrkit.model.kinematics import elementary_rotation, hole_positions, link_frames
from rtrkit.model.state import RobotState
from rtrkit.model.tendons import HOLE_XY_UNIT, joint_tendon_lengths_geometric, tendon_lengths

SPATIAL = Robot.load("spatial-7")
PROTO = Robot.load("paper-prototype")
PLANAR = Robot.load("planar-7")


def _problem(robot, theta_lock=None, locked=None, **kw):
    n = robot.n_joints
    defaults = dict(
        tension_n=None,
        displacement_m=None,
        motion_sign=None,
        mu=None,
        tip_force_n=None,
        force_frame="world",
        gravity_m_s2=None,
        link_mass_kg=0.0,
        theta_init_rad=None,
        tol=1e-10,
        max_iter=100,
    )
    defaults.update(kw)
    return statics._build(
        robot,
        np.zeros(n, bool) if locked is None else locked,
        np.zeros(n) if theta_lock is None else theta_lock,
        **defaults,
    )


def _random_case(seed, frame):
    rng = np.random.default_rng(seed)
    n = PROTO.n_joints
    return dict(
        theta=rng.uniform(-0.7, 0.7, n),
        tension=rng.uniform(0.0, 1.0, 4),
        sign=rng.choice([-1.0, 1.0], 4),
        mu=float(rng.uniform(0.0, 0.3)),
        force=rng.normal(size=3) * 0.05,
        frame=frame,
        gravity=np.array([0.0, -3.0, -9.81]),
        mass=rng.uniform(0.0, 0.01, n),
    )


def _kernel(case):
    prob = _problem(
        PROTO,
        tension_n=case["tension"],
        motion_sign=case["sign"],
        mu=case["mu"],
        tip_force_n=case["force"],
        force_frame=case["frame"],
        gravity_m_s2=case["gravity"],
        link_mass_kg=case["mass"],
    )
    return prob, statics._evaluate(prob, case["theta"], case["tension"])


# ---- the residual ------------------------------------------------------------------------------


@pytest.mark.parametrize("frame", ["world", "tip"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_residual_matches_numpy_reference(seed, frame):
    case = _random_case(seed, frame)
    _, (res, *_rest) = _kernel(case)
    ref = statics.equilibrium_residual(
        PROTO,
        case["theta"],
        case["tension"],
        motion_sign=case["sign"],
        mu=case["mu"],
        tip_force_n=case["force"],
        force_frame=frame,
        gravity_m_s2=case["gravity"],
        link_mass_kg=case["mass"],
    )
    # Same formulas, different arithmetic order: agreement to rounding (1e-15 N·m on ~1e-2).
    np.testing.assert_allclose(res, ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("frame", ["world", "tip"])
@pytest.mark.parametrize("seed", [3, 4])
def test_jacobian_matches_finite_differences(seed, frame):
    case = _random_case(seed, frame)
    prob, (_, jac, dres, _, dlen) = _kernel(case)
    th, t = case["theta"], case["tension"]
    h = 1e-6
    n = th.size
    fd = np.empty((n, n))
    fd_len = np.empty((n, 4))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        rp, _, _, lp, _ = statics._evaluate(prob, th + e, t)
        rm, _, _, lm, _ = statics._evaluate(prob, th - e, t)
        fd[:, j] = (rp - rm) / (2 * h)
        fd_len[j] = (lp - lm) / (2 * h)
    fd_t = np.empty((n, 4))
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        fd_t[:, k] = (
            statics._evaluate(prob, th, t + e)[0] - statics._evaluate(prob, th, t - e)[0]
        ) / (2 * h)
    # Central differences: truncation ~h²·|r'''| ~ 1e-12 plus rounding ~1e-16/h = 1e-10
    # relative to entries of ~1e-2; 1e-8 absolute leaves a wide margin, yet a wrong term
    # (e.g. a missing friction or follower-force derivative, ~1e-3) fails clearly.
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(dres, fd_t, rtol=0, atol=1e-8)
    np.testing.assert_allclose(dlen, fd_len, rtol=0, atol=1e-9)


def test_virtual_work_moment_of_tendon_forces():
    # The moment about joint n's axis of the segment force T·u (u from the hole on link n
    # to the hole on link n−1), built from kinematics.hole_positions, equals −T ∂l/∂θ_n
    # from central differences of the geometric hole-to-hole lengths.
    rng = np.random.default_rng(7)
    theta = rng.uniform(-0.8, 0.8, PROTO.n_joints)
    tension = np.array([0.4, 0.1, 0.7, 0.2])
    holes = hole_positions(PROTO, theta)  # (n+1, 4, 3)
    frames = link_frames(PROTO, theta)
    h = 1e-7
    for n in range(PROTO.n_joints):
        axis = frames[n + 1, :3, PROTO.axis_index[n]]
        origin = frames[n + 1, :3, 3]
        vec = holes[n] - holes[n + 1]
        u = vec / np.linalg.norm(vec, axis=1, keepdims=True)
        moment = np.cross(holes[n + 1] - origin, tension[:, None] * u) @ axis  # (4,)
        ax = PROTO.axis_index[n : n + 1]
        lp = joint_tendon_lengths_geometric(
            np.array([theta[n] + h]), ax, PROTO.d1, PROTO.d3, PROTO.r
        )[0]
        lm = joint_tendon_lengths_geometric(
            np.array([theta[n] - h]), ax, PROTO.d1, PROTO.d3, PROTO.r
        )[0]
        # rounding of the differences ~1e-16 m / 1e-7 ~ 1e-9 m of dl/dθ, times T <= 1 N
        np.testing.assert_allclose(moment, -tension * (lp - lm) / (2 * h), atol=5e-9)
    # and the solver's tendon term is exactly that moment (μ = 0, no load, K θ removed)
    prob = _problem(PROTO, mu=0.0, tension_n=tension)
    res = statics._evaluate(prob, theta, tension)[0]
    tendon_term = res - PROTO.k_free_per_joint * theta
    expected = []
    for n in range(PROTO.n_joints):
        axis = frames[n + 1, :3, PROTO.axis_index[n]]
        vec = holes[n] - holes[n + 1]
        u = vec / np.linalg.norm(vec, axis=1, keepdims=True)
        expected.append(
            np.cross(holes[n + 1] - frames[n + 1, :3, 3], tension[:, None] * u).sum(0) @ axis
        )
    np.testing.assert_allclose(tendon_term, -np.array(expected), atol=1e-15)


def _rot_local(robot, j, theta):
    return elementary_rotation(robot.axis_index[j], theta[j])


def _recursion_moments(robot, theta, tension, sign, mu, force, frame, gravity, mass):
    """The paper's distal-to-proximal recursion, in local frames.

    For link n (frame n), the contact force of tendon k at its hole is the sum of the
    segment tensions pulling toward the holes on links n−1 and n+1 (their difference is
    the friction the hole takes); the external force acts at P on link N. The resultant
    force and moment are rotated into frame n−1 and carried to joint n−1 with the lever
    F→E (joint n−1's origin to joint n's origin). Returns the moment about each joint
    axis of every force on the sub-chain n..N.
    """
    n = robot.n_joints
    pitch, d1, d3 = robot.pitch_m, robot.d1, robot.d3
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(theta[1:]))])
    tseg = tension[None, :] * np.exp(-sign[None, :] * mu * wrap[:, None])  # (n, 4)
    holes = np.column_stack([robot.r * HOLE_XY_UNIT, np.full(4, d1)])  # link n ≥ 1, own frame
    frames = link_frames(robot, theta)
    f_prop = np.zeros(3)
    m_prop = np.zeros(3)
    out = np.zeros(n)
    for j in range(n - 1, -1, -1):  # joint j+1 (1-based) carries link j+1
        rot = _rot_local(robot, j, theta)  # frame j -> frame j+1 (R_{j, j+1})
        step = d3 if j == 0 else pitch
        # hole on link j (below) in frame j+1
        below_z = 0.0 if j == 0 else d1
        below = np.column_stack([robot.r * HOLE_XY_UNIT, np.full(4, below_z)])
        below_local = (below - np.array([0.0, 0.0, step])) @ rot  # rot.T @ p for each row
        f_total = np.zeros(3)
        m_total = np.zeros(3)
        for k in range(4):
            to_below = below_local[k] - holes[k]
            fc = tseg[j, k] * to_below / np.linalg.norm(to_below)
            if j < n - 1:
                rot_up = _rot_local(robot, j + 1, theta)
                above = rot_up @ holes[k] + np.array([0.0, 0.0, pitch])
                to_above = above - holes[k]
                fc = fc + tseg[j + 1, k] * to_above / np.linalg.norm(to_above)
            f_total += fc
            m_total += np.cross(holes[k], fc)
        r_world = frames[j + 1, :3, :3]
        if j == n - 1:
            fe = r_world.T @ force if frame == "world" else np.asarray(force)
            p = np.array([0.0, 0.0, robot.tip_offset_m])
            f_total += fe
            m_total += np.cross(p, fe)
        fg = r_world.T @ (mass[j] * gravity)
        f_total += fg
        m_total += np.cross(np.array([0.0, 0.0, 0.5 * pitch]), fg)
        # what links j+2..N pass down (already in frame j+1), applied at E = (0, 0, L)
        f_total += f_prop
        m_total += m_prop + np.cross(np.array([0.0, 0.0, pitch]), f_prop)
        out[j] = m_total[robot.axis_index[j]]
        f_prop = rot @ f_total
        m_prop = rot @ m_total
    return out


@pytest.mark.parametrize("frame", ["world", "tip"])
def test_paper_recursion_gives_the_same_moments(frame):
    case = _random_case(11, frame)
    _, (res, *_rest) = _kernel(case)
    moments = _recursion_moments(
        PROTO,
        case["theta"],
        case["tension"],
        case["sign"],
        case["mu"],
        case["force"],
        frame,
        case["gravity"],
        case["mass"],
    )
    # docs/model.md#moment-balance: the moment of the forces on the sub-chain equals K (θ − θ0); the residual
    # is K θ − that moment. Rounding of sums of ~10 terms of ~1e-2 N·m: 1e-15.
    np.testing.assert_allclose(PROTO.k_free_per_joint * case["theta"] - moments, res, atol=1e-15)


# ---- agreement with the ideal kinematics (μ = 0, no load, equal K) ---------------------------------

lock_patterns = st.lists(st.booleans(), min_size=7, max_size=7)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    locks=lock_patterns,
    lock_deg=st.lists(st.floats(-30, 30), min_size=7, max_size=7),
    tx=st.floats(0.0, 0.9),
    ty=st.floats(0.0, 0.9),
    pair=st.sampled_from([(0, 3), (1, 2), (0, 2), (1, 3)]),
)
def test_force_control_agrees_with_ideal(locks, lock_deg, tx, ty, pair):
    locked = np.array(locks)
    theta_lock = np.where(locked, np.radians(lock_deg), 0.0)
    tension = np.zeros(4)
    tension[pair[0]], tension[pair[1]] = tx, ty
    try:
        expected = ideal.force_control_angles(SPATIAL, RobotState(theta_lock, locked), tension)
    except Exception:  # beyond a stop: the ideal model refuses; covered by the stop tests
        return
    res = statics.solve(SPATIAL, locked, theta_lock, tension_n=tension, mu=0.0)
    # Newton stops at |r| <= 1e-10 N·m; with K = 0.01 N·m/rad that is <= 1e-8 rad, and
    # the ideal bisection is exact to ~1e-15 rad: 1e-7 rad leaves margin.
    np.testing.assert_allclose(res.theta_rad, expected, atol=1e-7)
    for g in (0, 1):
        free = SPATIAL.groups[g][~locked[SPATIAL.groups[g]]]
        if free.size:
            assert np.ptp(res.theta_rad[free]) < 1e-7
    assert res.converged and res.residual_nm <= 1e-10
    assert res.at_stop == () and res.slack == ()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    locks=lock_patterns,
    lock_deg=st.lists(st.floats(-20, 20), min_size=7, max_size=7),
    dx=st.floats(-3e-3, 3e-3),
    dy=st.floats(-3e-3, 3e-3),
    which=st.sampled_from(["x", "y", "xy"]),
)
def test_displacement_control_agrees_with_ideal(locks, lock_deg, dx, dy, which):
    locked = np.array(locks)
    theta_lock = np.where(locked, np.radians(lock_deg), 0.0)
    free = ~locked
    targets = {}
    disp = {}
    for g, d in ((0, dx), (1, dy)):
        if "xy"[g] not in which or not free[SPATIAL.groups[g]].any() or abs(d) < 1e-5:
            continue
        k = (1 if d > 0 else 0) if g == 0 else (2 if d > 0 else 3)  # the tendon that pulls
        targets[g] = (k, abs(d))
        disp[k] = abs(d)
    if not disp:
        return
    try:
        expected = ideal.solve_group_angles(SPATIAL, theta_lock, free, targets)
    except Exception:  # unreachable / beyond a stop in the ideal model
        return
    res = statics.solve(SPATIAL, locked, theta_lock, displacement_m=disp, mu=0.0)
    pushes = []
    for g, (k, _) in targets.items():
        angle = expected[SPATIAL.groups[g][free[SPATIAL.groups[g]]]][0]
        wants = -1.0 if k in (0, 3) else 1.0  # sign of θ the tendon pulls toward
        if angle * wants < 0:
            pushes.append(k)
    if pushes:
        # the ideal geometry would need the tendon to push (the locked joints already
        # shorten it more than asked): the statics reports it slack instead
        assert set(res.slack) >= {f"t{k + 1}" for k in pushes}
        return
    # same tolerance argument as force control; the length equations converge to
    # 1e-10 N·m / (K/r) = 4e-11 m, i.e. ~1e-8 rad.
    np.testing.assert_allclose(res.theta_rad, expected, atol=1e-7)
    for k, d in disp.items():
        assert res.tension_n[k] >= 0
        np.testing.assert_allclose(res.displacement_m[k], d)
        geometric = 7 * SPATIAL.pitch_m - tendon_lengths(SPATIAL, res.theta_rad)[k]
        assert abs(geometric - d) < 1e-10


def test_table2_through_the_statics():
    for case, rows in PAPER_TABLE2.items():
        locked = np.array([rows[j][0] == "Locked" for j in range(1, 8)])
        theta_lock = np.radians(
            [rows[j][1] if rows[j][0] == "Locked" else 0.0 for j in range(1, 8)]
        )
        res = statics.solve(SPATIAL, locked, theta_lock, tension_n=[TABLE2_TENSION_N, 0, 0, 0])
        paper = np.array([rows[j][1] for j in range(1, 8)])
        # the paper prints two decimals
        np.testing.assert_allclose(res.theta_deg, paper, atol=0.005, err_msg=f"case {case}")
        assert res.stable


# ---- a second implementation: scipy on the numpy residual ---------------------------------------


@pytest.mark.parametrize("frame", ["world", "tip"])
def test_matches_scipy_root_on_numpy_residual_with_friction_and_load(frame):
    locked = np.array([0, 0, 1, 0, 0, 0, 0], bool)
    theta_lock = np.radians([0, 0, 10, 0, 0, 0, 0])
    tension = np.array([0.5, 0.0, 0.0, 0.3])
    sign = np.array([1, -1, 1, -1.0])
    force = np.array([0.0, -0.0196, 0.01])
    res = statics.solve(
        PROTO,
        locked,
        theta_lock,
        tension_n=tension,
        motion_sign=sign,
        tip_force_n=force,
        force_frame=frame,
    )
    free = ~locked

    def fun(x):
        th = theta_lock.copy()
        th[free] = x
        r = statics.equilibrium_residual(
            PROTO, th, tension, motion_sign=sign, tip_force_n=force, force_frame=frame
        )
        return r[free]

    sol = root(fun, np.zeros(free.sum()), method="hybr", tol=1e-13)
    # hybr may stop on its xtol with "no further improvement": judge it by its residual
    assert np.abs(fun(sol.x)).max() < 1e-12
    # both solve the same equations to ~1e-12 N·m; with K = 0.01 that is ~1e-10 rad
    np.testing.assert_allclose(res.theta_rad[free], sol.x, atol=1e-8)
    assert np.abs(fun(res.theta_rad[free])).max() <= 1e-10


def test_friction_hysteresis_direction():
    # Pulling in (s = +1) loses tension distally; paying out (s = −1) gains it. With the
    # same motor tension the distal joints therefore bend less while pulling than while
    # paying out, and the segment tensions follow T exp(∓μ Σ|θ|).
    locked = np.zeros(7, bool)
    pull = statics.solve(
        PROTO, locked, np.zeros(7), tension_n=[0.6, 0, 0, 0], motion_sign=[1, 1, 1, 1]
    )
    pay = statics.solve(
        PROTO, locked, np.zeros(7), tension_n=[0.6, 0, 0, 0], motion_sign=[-1, 1, 1, 1]
    )
    assert abs(pull.theta_rad[6]) < abs(pay.theta_rad[6])
    assert np.all(np.diff(pull.segment_tension_n[0]) <= 0)
    assert np.all(np.diff(pay.segment_tension_n[0]) >= 0)
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(pull.theta_rad[1:]))])
    np.testing.assert_allclose(pull.segment_tension_n[0], 0.6 * np.exp(-0.085 * wrap), rtol=1e-14)


# ---- stops, slack, stability, errors -------------------------------------------------------------


def test_joint_stops_are_reported_with_their_moments():
    res = statics.solve(SPATIAL, np.zeros(7, bool), np.zeros(7), tension_n=[3.0, 0, 0, 0])
    assert res.at_stop == (1, 3, 5, 7)
    np.testing.assert_allclose(res.theta_deg[[0, 2, 4, 6]], -54.0, atol=1e-12)
    # at the −limit the stop can only push toward +: its moment (the residual) is >= 0
    assert np.all(res.stop_moment_nm[[0, 2, 4, 6]] > 0)
    # closed form of that moment: K θ + T f+'(θ) at θ = −54° (μ = 0)
    t = math.radians(-54.0)
    d1, d3, r = SPATIAL.d1, SPATIAL.d3, SPATIAL.r
    u = d3 + d1 * math.cos(t) + r * math.sin(t)
    v = d1 * math.sin(t) - r * math.cos(t) + r
    df = (
        u * (-d1 * math.sin(t) + r * math.cos(t)) + v * (d1 * math.cos(t) + r * math.sin(t))
    ) / math.hypot(u, v)
    np.testing.assert_allclose(res.stop_moment_nm[0], 0.01 * t + 3.0 * df, rtol=1e-12)
    assert res.stable


def test_stop_is_released_when_it_would_have_to_pull():
    # start beyond the equilibrium's side: the solver must not leave a joint on a stop
    res = statics.solve(
        SPATIAL,
        np.zeros(7, bool),
        np.zeros(7),
        tension_n=[0.3, 0, 0, 0],
        theta_init_rad=np.radians([54, 0, 54, 0, 54, 0, 54]),
    )
    assert res.at_stop == ()
    expected = ideal.free_angle_under_tension(SPATIAL, 0, [0.3, 0, 0, 0])
    np.testing.assert_allclose(res.theta_rad[[0, 2, 4, 6]], expected, atol=1e-7)


def test_slack_tendon_is_reported():
    # t2 pulls (θ > 0 shortens t2, lengthens t1); t1 is paid out further than the bend needs
    res = statics.solve(
        PLANAR, np.zeros(7, bool), np.zeros(7), tension_n=[0, 0.3, 0, 0], displacement_m={0: -0.004}
    )
    assert res.slack == ("t1",)
    assert res.tension_n[0] == 0.0
    # the slack tendon's path is shorter than what the motor paid out
    assert 7 * PLANAR.pitch_m - tendon_lengths(PLANAR, res.theta_rad)[0] > -0.004
    assert res.displacement_m[0] == -0.004
    alone = statics.solve(PLANAR, np.zeros(7, bool), np.zeros(7), tension_n=[0, 0.3, 0, 0])
    np.testing.assert_allclose(res.theta_rad, alone.theta_rad, atol=1e-12)
    # paid out less than the bend needs: t1 is taut and holds tension
    taut = statics.solve(
        PLANAR,
        np.zeros(7, bool),
        np.zeros(7),
        tension_n=[0, 0.3, 0, 0],
        displacement_m={0: -0.0005},
    )
    assert taut.slack == () and taut.tension_n[0] > 0


def test_buckling_is_reported_as_unstable():
    # x-joints on their stops under 5 N on t1; the straight y-joints carry t1 on their axis:
    # stiffness K − T d1 d3 / L = 0.01 − 5 · 25e-6 / 0.01 = −0.0025 N·m/rad (docs/model.md#stability).
    res = statics.solve(SPATIAL, np.zeros(7, bool), np.zeros(7), tension_n=[5.0, 0, 0, 0])
    assert not res.stable
    assert res.at_stop == (1, 3, 5, 7)
    closed = 0.01 - 5.0 * SPATIAL.d1 * SPATIAL.d3 / SPATIAL.pitch_m
    np.testing.assert_allclose(res.stiffness_eigenvalues, [closed] * 3, rtol=1e-12)


def test_non_convergence_raises_with_residual_and_best():
    with pytest.raises(ConvergenceError) as info:
        # a tolerance below rounding (1e-30 N·m) cannot be met: every fallback fails too
        statics.solve(
            PROTO, np.zeros(7, bool), np.zeros(7), tension_n=[0.6, 0, 0.5, 0], tol=1e-30, max_iter=3
        )
    err = info.value
    assert err.residual > 1e-30 and err.residual < 1e-12  # the best iterate is close
    assert isinstance(err.best, statics.StaticsResult) and not err.best.converged
    assert err.best.theta_rad.shape == (7,)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tension_n": [-1, 0, 0, 0]}, "tension_n"),
        ({"motion_sign": [0, 1, 1, 1]}, "motion_sign"),
        ({"force_frame": "base"}, "force_frame"),
        ({"displacement_m": {5: 0.001}}, "displacement_m"),
        ({"mu": -0.1}, "mu"),
        ({"tip_force_n": [0, 1]}, "tip_force_n"),
    ],
)
def test_bad_inputs_name_the_field(kwargs, field):
    with pytest.raises(CommandError, match=field):
        statics.solve(SPATIAL, np.zeros(7, bool), np.zeros(7), **kwargs)


def test_displacement_on_a_tendon_that_moves_nothing_is_refused():
    with pytest.raises(CommandError, match="t3"):
        statics.solve(PLANAR, np.zeros(7, bool), np.zeros(7), displacement_m={2: 0.001})


# ---- compliant locks, TDRs ---------------------------------------------------------------------------


def test_compliant_locks_approach_rigid_locks():
    locked = np.array([0, 1, 1, 1, 0, 1, 0], bool)
    theta_lock = np.radians([0, 0, 16, 0, 0, 0, 0])
    rigid = statics.solve(SPATIAL, locked, theta_lock, tension_n=[0.7085, 0, 0, 0])
    soft = SPATIAL.with_changes(joints={**SPATIAL.joints.model_dump(), "k_lock": 100.0})
    res = statics.solve(soft, locked, theta_lock, tension_n=[0.7085, 0, 0, 0])
    # locked joints deflect by (moment they carry) / k_lock: that moment is the rigid
    # solve's residual at the locked joints (docs/model.md#locks: locks carry the tendon moment)
    carried = (
        statics.equilibrium_residual(SPATIAL, rigid.theta_rad, rigid.tension_n)
        - 0.01 * rigid.theta_rad
    )
    predicted = theta_lock[locked] - carried[locked] / 100.0
    # first order in 1/k_lock: the second-order change is ~(moment/k)² · (∂moment/∂θ)/k ≈ 1e-9 rad
    np.testing.assert_allclose(res.theta_rad[locked], predicted, atol=1e-7)
    np.testing.assert_allclose(res.theta_rad[~locked], rigid.theta_rad[~locked], atol=1e-5)


def test_tdr_joints_of_a_segment_share_their_angle():
    tdr = PROTO.as_tdr([3, 4])
    res = statics.solve(
        tdr,
        np.zeros(7, bool),
        np.zeros(7),
        tension_n=[0.5, 0, 0.3, 0],
        tip_force_n=[0.0, 0.01, 0.0],
    )
    for seg in ([0, 2], [1], [3, 5], [4, 6]):
        assert np.ptp(res.theta_rad[seg]) == 0.0
    # constrained equilibrium: the generalised force of each segment's group vanishes
    r = statics.equilibrium_residual(
        tdr, res.theta_rad, res.tension_n, tip_force_n=[0.0, 0.01, 0.0]
    )
    for seg in ([0, 2], [1], [3, 5], [4, 6]):
        assert abs(r[seg].sum()) < 1e-10
    # with μ = 0 and no load, an all-free RTR already has equal angles: the TDR agrees
    rtr = statics.solve(SPATIAL, np.zeros(7, bool), np.zeros(7), tension_n=[0.5, 0, 0, 0])
    tdr0 = statics.solve(
        SPATIAL.as_tdr([3, 4]), np.zeros(7, bool), np.zeros(7), tension_n=[0.5, 0, 0, 0]
    )
    np.testing.assert_allclose(tdr0.theta_rad, rtr.theta_rad, atol=1e-8)


# ---- gravity ---------------------------------------------------------------------------------------------


def test_gravity_on_a_single_joint_closed_form():
    # one free joint (the rest rigid at 0), gravity along −y on every link: the moment
    # about joint 1 is Σ m g_y·(lever z of each link centre) when straight (θ small):
    # solve, then check K θ = moment at the solved posture from first principles.
    locked = np.array([0, 1, 1, 1, 1, 1, 1], bool)
    g = np.array([0.0, -9.81, 0.0])
    res = statics.solve(PLANAR, locked, np.zeros(7), gravity_m_s2=g, link_mass_kg=0.002)
    frames = link_frames(PLANAR, res.theta_rad)
    com = frames[1:, :3, 3] + 0.5 * PLANAR.pitch_m * frames[1:, :3, 2]
    moment = np.cross(com - frames[1, :3, 3], 0.002 * g).sum(0)[0]
    np.testing.assert_allclose(0.01 * res.theta_rad[0], moment, atol=1e-12)
    assert res.theta_rad[0] > 0  # pulled toward −y: Rot(x, θ>0) tips +z toward −y


# ---- batches and tip compliance --------------------------------------------------------------------------


def test_batch_equals_single_solves():
    locked = np.array([0, 1, 0, 0, 1, 0, 0], bool)
    theta_lock = np.radians([0, 10, 0, 0, -5, 0, 0])
    tensions = np.column_stack(
        [np.linspace(0, 0.8, 9), np.zeros(9), np.linspace(0.2, 0, 9), np.zeros(9)]
    )
    forces = np.column_stack([np.zeros(9), np.linspace(-0.02, 0.02, 9), np.zeros(9)])
    for warm in (True, False):
        batch = statics.solve_batch(
            PROTO, locked, theta_lock, tension_n=tensions, tip_force_n=forces, warm_start=warm
        )
        assert batch.converged.all() and len(batch) == 9
        for i in range(9):
            one = statics.solve(
                PROTO, locked, theta_lock, tension_n=tensions[i], tip_force_n=forces[i]
            )
            np.testing.assert_allclose(batch.theta_rad[i], one.theta_rad, atol=1e-8)
            np.testing.assert_allclose(batch.tip_position_m[i], one.tip_position_m, atol=1e-10)


def test_batch_displacement_sweep():
    d = np.linspace(0.0, 0.003, 7)
    batch = statics.solve_batch(
        SPATIAL, np.zeros(7, bool), np.zeros(7), displacement_m={1: d}, mu=0.0
    )
    free = np.ones(7, bool)
    for i, di in enumerate(d):
        if di == 0:
            continue
        expected = ideal.solve_group_angles(SPATIAL, np.zeros(7), free, {0: (1, di)})
        np.testing.assert_allclose(batch.theta_rad[i], expected, atol=1e-7)


@pytest.mark.parametrize("robot", [PROTO, PLANAR])
def test_tip_compliance_matches_finite_differences(robot):
    locked = np.zeros(robot.n_joints, bool)
    locked[2] = True
    tension = [0.4, 0, 0.2, 0] if not robot.is_planar else [0.4, 0, 0, 0]
    f0 = np.array([0.0, 0.005, 0.0])
    base = statics.solve(robot, locked, np.zeros(robot.n_joints), tension_n=tension, tip_force_n=f0)
    comp = statics.tip_compliance(robot, base)
    h = 1e-5
    cols = []
    for axis in range(3):
        df = np.zeros(3)
        df[axis] = h
        p = statics.solve(
            robot, locked, np.zeros(robot.n_joints), tension_n=tension, tip_force_n=f0 + df
        )
        m = statics.solve(
            robot, locked, np.zeros(robot.n_joints), tension_n=tension, tip_force_n=f0 - df
        )
        cols.append((p.tip_position_m - m.tip_position_m) / (2 * h))
    fd = np.array(cols).T  # (3 positions, 3 forces)
    if robot.is_planar:
        np.testing.assert_allclose(comp.matrix[:2, :2], fd[1:, 1:], rtol=1e-5, atol=1e-9)
        assert comp.matrix.shape == (3, 3)
    else:
        # central differences with h = 1e-5 N on a compliance of ~1 m/N: error ~h² ≈ 1e-10
        np.testing.assert_allclose(comp.matrix[:3, :3], fd, rtol=1e-5, atol=1e-9)
        assert comp.matrix.shape == (6, 6)


def test_prepared_solve_equals_solve():
    locked = np.array([0, 0, 1, 0, 0, 0, 0], bool)
    fast = statics.PreparedSolve(PROTO, locked, np.zeros(7), tension_n=[0.5, 0, 0.3, 0])
    for force in ([0, -0.0196, 0], [0.01, 0, 0]):
        theta, _, resid, ok = fast(tip_force_n=force)
        ref = statics.solve(
            PROTO, locked, np.zeros(7), tension_n=[0.5, 0, 0.3, 0], tip_force_n=force
        )
        assert ok and resid <= 1e-10
        np.testing.assert_allclose(theta, ref.theta_rad, atol=1e-12)


def test_tip_compliance_under_gravity_matches_finite_differences():
    g = np.array([0.0, 0.0, -9.81])
    locked = np.zeros(7, bool)
    kw = dict(tension_n=[0.3, 0, 0, 0.2], gravity_m_s2=g, link_mass_kg=0.003)
    base = statics.solve(PROTO, locked, np.zeros(7), tip_force_n=[0, 0, 0], **kw)
    comp = statics.tip_compliance(PROTO, base)
    h = 1e-5
    df = np.array([h, 0.0, 0.0])
    p = statics.solve(PROTO, locked, np.zeros(7), tip_force_n=df, **kw).tip_position_m
    m = statics.solve(PROTO, locked, np.zeros(7), tip_force_n=-df, **kw).tip_position_m
    # central differences, h = 1e-5 N on a compliance of ~1 m/N: error ~1e-10
    np.testing.assert_allclose(comp.matrix[:3, 0], (p - m) / (2 * h), rtol=1e-5, atol=1e-9)


def test_pure_python_fallback_gives_the_same_answer(tmp_path):
    # RTRKIT_NO_NUMBA runs the same kernel source interpreted (the no-numba install)
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, numpy as np\n"
        "from rtrkit import Robot, statics\n"
        "rb = Robot.load('paper-prototype')\n"
        "r = statics.solve(rb, np.array([0,0,1,0,0,0,0], bool), np.radians([0,0,10,0,0,0,0]),"
        " tension_n=[0.5,0,0.3,0], tip_force_n=[0,-0.0196,0.005])\n"
        "print(json.dumps([statics.has_compiled_kernel(), r.theta_rad.tolist()]))\n"
    )
    env = {**os.environ, "RTRKIT_NO_NUMBA": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    compiled, theta = json.loads(out.stdout)
    assert compiled is False
    ref = statics.solve(
        PROTO,
        np.array([0, 0, 1, 0, 0, 0, 0], bool),
        np.radians([0, 0, 10, 0, 0, 0, 0]),
        tension_n=[0.5, 0, 0.3, 0],
        tip_force_n=[0, -0.0196, 0.005],
    )
    # same arithmetic, compiled or not (numba without fastmath): equal to rounding
    np.testing.assert_allclose(theta, ref.theta_rad, atol=1e-13)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    locks=lock_patterns,
    tension=st.lists(st.floats(0.0, 1.5), min_size=4, max_size=4),
    force=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    frame=st.sampled_from(["world", "tip"]),
    sign=st.lists(st.sampled_from([-1.0, 1.0]), min_size=4, max_size=4),
)
def test_any_answer_satisfies_the_equations(locks, tension, force, frame, sign):
    # Property: whatever the solver returns solves the equations of docs/model.md#statics, checked with the
    # independent numpy residual; joints on stops are on their limits with a stop moment
    # pushing back; or the solver raises ConvergenceError (never a silent wrong answer).
    locked = np.array(locks)
    kw = dict(tension_n=tension, tip_force_n=force, force_frame=frame, motion_sign=sign)
    try:
        res = statics.solve(PROTO, locked, np.zeros(7), **kw)
    except ConvergenceError as err:
        assert err.residual > 1e-10
        return
    r = statics.equilibrium_residual(
        PROTO, res.theta_rad, tension, tip_force_n=force, force_frame=frame, motion_sign=sign
    )
    stops = np.zeros(7, bool)
    stops[[j - 1 for j in res.at_stop]] = True
    free = ~locked & ~stops
    assert np.abs(r[free]).max(initial=0.0) <= 1e-10
    lim = PROTO.limit_rad
    for j in np.flatnonzero(stops):
        assert abs(abs(res.theta_rad[j]) - lim[j]) < 1e-12
        assert np.sign(res.theta_rad[j]) * r[j] <= 1e-10  # the stop pushes back
    assert np.all(np.abs(res.theta_rad[~locked]) <= lim[~locked] + 1e-12)


def test_antagonistic_displacements():
    z = np.zeros(7, bool)
    # both paid out: nothing holds the robot, it stays straight with both tendons slack
    both_out = statics.solve(PLANAR, z, np.zeros(7), displacement_m={0: -0.001, 1: -0.001})
    assert both_out.slack == ("t1", "t2") and np.all(both_out.theta_rad == 0.0)
    # t1 pulled in, t2 paid out further than the bend needs: t2 slack, t1 alone decides
    mixed = statics.solve(PLANAR, z, np.zeros(7), displacement_m={0: 0.001, 1: -0.0012})
    alone = statics.solve(PLANAR, z, np.zeros(7), displacement_m={0: 0.001})
    assert mixed.slack == ("t2",)
    np.testing.assert_allclose(mixed.theta_rad, alone.theta_rad, atol=1e-12)
    # both pulled in: inextensible tendons cannot both shorten; an error, not a posture
    with pytest.raises(ConvergenceError):
        statics.solve(PLANAR, z, np.zeros(7), displacement_m={0: 0.001, 1: 0.001})


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    locks=lock_patterns,
    delta=st.floats(-0.004, 0.004),
    tendon=st.sampled_from([0, 1, 2, 3]),
    other=st.floats(0.0, 0.6),
    force=st.lists(st.floats(-0.03, 0.03), min_size=3, max_size=3),
    paying_out=st.booleans(),
)
def test_any_displacement_answer_satisfies_the_equations(
    locks, delta, tendon, other, force, paying_out
):
    # Property, with friction and a world load: the returned posture satisfies the joint
    # equations (numpy residual), the displaced tendon's length equation when taut, and
    # its path is no longer than what the motor let out when slack.
    locked = np.array(locks)
    if not np.any(~locked[PROTO.groups[0 if tendon < 2 else 1]]):
        return  # the tendon would move no free joint: refused (tested elsewhere)
    tension = np.zeros(4)
    tension[(tendon + 2) % 4] = other  # a tendon of the other group pulls
    sign = np.ones(4)
    if paying_out:
        sign[tendon] = -1.0
    kw = dict(tension_n=tension, tip_force_n=force, motion_sign=sign)
    try:
        res = statics.solve(PROTO, locked, np.zeros(7), displacement_m={tendon: delta}, **kw)
    except ConvergenceError as err:
        assert err.residual > 1e-10
        return
    r = statics.equilibrium_residual(
        PROTO, res.theta_rad, res.tension_n, tip_force_n=force, motion_sign=sign
    )
    stops = np.zeros(7, bool)
    stops[[j - 1 for j in res.at_stop]] = True
    assert np.abs(r[~locked & ~stops]).max(initial=0.0) <= 1e-10
    path = tendon_lengths(PROTO, res.theta_rad)[tendon]
    avail = 7 * PROTO.pitch_m - delta
    if res.slack:
        assert res.tension_n[tendon] == 0.0 and path <= avail + 1e-15
    else:
        assert res.tension_n[tendon] >= 0.0
        # length equation tolerance: 1e-10 N·m / (K / r) = 4e-11 m
        assert abs(path - avail) <= 5e-11
