"""Routed tendons (issue 15): robot-file tendon_sets, the Routing geometry and the routed
statics, checked against the compiled solver of docs/model.md#statics on RTR routings (a second
formulation), closed forms and finite differences."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit.model import ideal
from rtrkit.model.errors import CommandError, ConvergenceError, RobotFileError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import RoutedProblem, solve_routed
from rtrkit.model.routing import Routing
from rtrkit.model.state import RobotState
from rtrkit.model.statics import solve

TDR2 = {
    "name": "t2",
    "joints": {"axes": "planar", "count": 5, "limit_deg": 54, "k_free": 0.01, "k_lock": None},
    "geometry": {"d1": 0.005, "d3": 0.005, "r": 0.004, "tip_offset": 0.01},
    "segments": [2, 3],
    "tendon_sets": [
        {"pairs": "planar", "radius": 0.004, "offset_deg": 0.0},
        {"pairs": "planar", "radius": 0.003, "offset_deg": 0.0},
    ],
}


def _robot(**changes):
    data = copy.deepcopy(TDR2)
    data.update(changes)
    return Robot.from_dict(data, source="test")


# ---- robot files ------------------------------------------------------------------------------


def test_presets_routing():
    rt = Routing.from_robot(Robot.load("tdr2-planar"))
    assert rt.names == ("s1.t1", "s1.t2", "s2.t1", "s2.t2")
    assert rt.end_link.tolist() == [3, 3, 7, 7]
    assert rt.crosses[0].tolist() == [True] * 3 + [False] * 4
    np.testing.assert_allclose(
        rt.hole_xy_m[2], 0.004 * np.array([-np.sin(0.349066), np.cos(0.349066)]), atol=1e-9
    )
    sp = Routing.from_robot(Robot.load("tdr3-spatial"))
    assert sp.n_tendons == 12 and sp.end_link.tolist() == [2] * 4 + [4] * 4 + [7] * 4
    assert sp.names[sp.antagonist[sp.index("s3.t3")]] == "s3.t4"
    with pytest.raises(CommandError, match=r"valid tendons: s1.t1"):
        rt.index("s3.t1")


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"tendon_sets": [{"pairs": "planar", "radius": -0.004}] * 2}, r"radius is -0.004"),
        (  # beyond the geometric bound of 2 pitches, yet a plausible length
            {
                "tendon_sets": [
                    {"pairs": "planar", "radius": 0.03},
                    {"pairs": "planar", "radius": 0.003},
                ]
            },
            r"tendon_sets\[0\] \(segment 1\): radius 0.03 m; valid range is \(0, 0.02\] m",
        ),
        (  # 0.5 m is not a hole radius: a unit slip, said so
            {
                "tendon_sets": [
                    {"pairs": "planar", "radius": 0.5},
                    {"pairs": "planar", "radius": 0.003},
                ]
            },
            r"radius = 0.5 m: lengths are metres.*did you mean 0.5 mm",
        ),
        ({"tendon_sets": [{"pairs": "planar", "radius": 0.004}]}, "lists 1 sets but segments"),
        ({"segments": None}, "tendon_sets needs segments"),
        (
            {"joints": {"axes": "alternate", "count": 5}},
            "pairs 'planar' .* on a robot with xyxyx axes",
        ),
        (
            {"tendon_sets": [{"pairs": "planar", "radius": 0.004}] * 2},
            "s2.t1's hole .* coincides with s1.t1's",
        ),
        (
            {"tendon_sets": [{"pairs": "planar", "radius": 0.004, "offset_deg": 88}] * 2},
            "within .* of the x axis",
        ),
        (
            {"tendon_sets": [{"pairs": "planar", "radius": 0.004, "offset_deg": 200}] * 2},
            r"offset_deg is 200.0; valid range is \[-180, 180\]",
        ),
        ({"tendon_sets": [{"pairs": "triple", "radius": 0.004}] * 2}, "pairs"),
        ({"tendon_sets": [{"pairs": "planar", "radius": 0.004, "holes": 3}] * 2}, "unknown field"),
    ],
)
def test_tendon_set_validation(changes, match):
    with pytest.raises(RobotFileError, match=match):
        _robot(**changes)


def test_spatial_pairs_on_planar_and_rotated_spatial_sets_accepted():
    rb = _robot(
        tendon_sets=[
            {"pairs": "spatial", "radius": 0.004, "offset_deg": 0.0},
            {"pairs": "spatial", "radius": 0.004, "offset_deg": 45.0},
        ]
    )
    assert Routing.from_robot(rb).n_tendons == 8
    with pytest.raises(RobotFileError, match=r"s2.t1's hole .* coincides with s1.t4's"):
        _robot(
            tendon_sets=[
                {"pairs": "spatial", "radius": 0.004, "offset_deg": 0.0},
                {"pairs": "spatial", "radius": 0.004, "offset_deg": 90.0},
            ]
        )


@settings(max_examples=40, deadline=None)
@given(
    radii=st.lists(st.floats(1e-4, 0.02), min_size=2, max_size=2),
    offsets=st.lists(st.floats(-80.0, 80.0), min_size=2, max_size=2),
)
def test_yaml_round_trip_exact(radii, offsets):
    sets = [
        {"pairs": "planar", "radius": r, "offset_deg": o}
        for r, o in zip(radii, offsets, strict=True)
    ]
    try:
        rb = _robot(tendon_sets=sets)
    except RobotFileError as exc:  # coinciding holes are refused, by name
        assert "coincides" in str(exc)
        return
    again = Robot.from_yaml(rb.to_yaml())
    assert again == rb and again.to_yaml() == rb.to_yaml()
    assert yaml.safe_load(rb.to_yaml())["tendon_sets"] == sets


def test_files_without_tendon_sets_unchanged():
    assert "tendon_sets" not in Robot.load("planar-7").to_yaml()
    assert Robot.load("tdr2-planar").as_rtr().tendon_sets is None


# ---- routed statics: a second formulation of docs/model.md#statics ---------------------------------

LOCKS = [
    np.zeros(7, dtype=bool),
    np.array([1, 0, 1, 0, 0, 1, 0], dtype=bool),
    np.array([1, 1, 1, 1, 0, 0, 0], dtype=bool),
]


@pytest.mark.parametrize("name", ["planar-7", "spatial-7"])
@pytest.mark.parametrize("lock", range(len(LOCKS)))
@pytest.mark.parametrize("mu", [0.0, 0.085])
@pytest.mark.parametrize("frame", ["world", "tip"])
def test_rtr_routing_matches_compiled_statics(name, lock, mu, frame):
    """Same model, two formulations: closed-form length derivatives in a compiled kernel vs
    3-D hole-to-hole force vectors here. 1e-9 rad (both solved to 1e-13 N·m, K = 0.01)."""
    rb = Robot.load(name)
    lk = LOCKS[lock]
    thl = np.where(lk, np.radians([10, -5, 8, 3, -6, 4, 2]), 0.0)
    kw = {
        "tension_n": [0.3, 0.05, 0.2, 0.0],
        "mu": mu,
        "tip_force_n": [0.01, -0.02, 0.005],
        "force_frame": frame,
        "motion_sign": [1, -1, 1, 1],
        "gravity_m_s2": [0.0, -9.81, 0.0],
        "link_mass_kg": 0.002,
    }
    ref = solve(rb, lk, thl, tol=1e-13, **kw)
    got = solve_routed(rb, Routing.rtr(rb), locked=lk, theta_lock_rad=thl, tol=1e-13, **kw)
    np.testing.assert_allclose(got.theta_rad, ref.theta_rad, rtol=0, atol=1e-9)
    assert got.at_stop == ref.at_stop and got.stable == ref.stable


def test_compliant_locks_and_stops_match_compiled_statics():
    rb = Robot.load("spatial-7").with_changes(
        joints={"axes": "alternate", "count": 7, "limit_deg": 30.0, "k_free": 0.01, "k_lock": 2.0}
    )
    lk = np.array([0, 1, 0, 0, 1, 0, 0], dtype=bool)
    thl = np.where(lk, np.radians(-12.0), 0.0)
    kw = {
        "tension_n": [3.0, 0.0, 0.0, 0.5],
        "mu": 0.05,
        "tip_force_n": [0, 0.02, 0],
        "force_frame": "tip",
    }
    ref = solve(rb, lk, thl, tol=1e-13, **kw)
    got = solve_routed(rb, Routing.rtr(rb), locked=lk, theta_lock_rad=thl, tol=1e-13, **kw)
    assert ref.at_stop == got.at_stop == (1, 3, 4, 6, 7)
    np.testing.assert_allclose(got.theta_rad, ref.theta_rad, atol=1e-9)
    np.testing.assert_allclose(got.stop_moment_nm, ref.stop_moment_nm, atol=1e-12)
    # an upper stop only pushes back (moment <= 0), a lower one only forward
    for j in got.at_stop:
        assert got.stop_moment_nm[j - 1] * np.sign(got.theta_rad[j - 1]) < 0


DISPLACEMENTS = [
    ({1: 0.003}, ()),
    ({1: 0.003, 0: -0.001}, ()),  # both taut: t1 forces an S-shape at ~2 N each
    ({1: 0.003, 0: -0.005}, ("t1",)),  # t1 paid out more than the bend needs: slack
]


@pytest.mark.parametrize("name", ["planar-7", "spatial-7"])
@pytest.mark.parametrize("mu", [0.0, 0.085])
@pytest.mark.parametrize(("disp", "slack"), DISPLACEMENTS)
def test_displacement_control_matches_compiled_statics(name, mu, disp, slack):
    """Tensions unknown, path lengths given (docs/model.md#displacement-control), slack tendons: the same
    equilibrium as the compiled solver (1e-9 rad, 1e-9 N)."""
    rb = Robot.load(name)
    kw = {
        "tension_n": [0.05, 0, 0, 0.02],
        "mu": mu,
        "tip_force_n": [0, -0.01, 0],
        "displacement_m": disp,
    }
    ref = solve(rb, np.zeros(7, bool), np.zeros(7), tol=1e-13, **kw)
    got = solve_routed(rb, Routing.rtr(rb), tol=1e-13, **kw)
    assert ref.slack == got.slack == slack
    np.testing.assert_allclose(got.theta_rad, ref.theta_rad, atol=1e-9)
    np.testing.assert_allclose(got.tension_n, ref.tension_n, atol=1e-9)
    np.testing.assert_allclose(got.displacement_m, ref.displacement_m, atol=1e-12)
    assert got.controlled == tuple(("t1", "t2")[k] for k in sorted(disp))
    if mu == 0.0:  # symmetric stiffness: both report its eigenvalues on the constraint set
        np.testing.assert_allclose(got.stiffness_eigenvalues, ref.stiffness_eigenvalues, atol=1e-12)


def test_displacement_control_of_a_distal_tendon():
    """tdr2-planar, s2.t1 pulled in 4 mm: its path, summed from the closed form
    l² = A + B cos θ + C sin θ over the 7 joints it crosses, is 7 L − 4 mm, and the tension
    found, applied as a tension, gives the same angles."""
    rb = Robot.load("tdr2-planar")
    eq = solve_routed(rb, displacement_m={"s2.t1": 0.004}, tol=1e-13)
    assert eq.controlled == ("s2.t1",) and eq.slack == ()
    y = 0.004 * np.cos(np.radians(20.0))
    a, b, c = 0.005**2 * 2 + 2 * y**2, 2 * 0.005**2 - 2 * y**2, 2 * y * 0.01
    path = np.sqrt(a + b * np.cos(eq.theta_rad) + c * np.sin(eq.theta_rad)).sum()
    assert path == pytest.approx(7 * 0.01 - 0.004, abs=1e-13)
    again = solve_routed(rb, tension_n=eq.tension_n, tol=1e-13)
    np.testing.assert_allclose(again.theta_rad, eq.theta_rad, atol=1e-9)
    assert eq.tension_n[2] > 0.1 and np.all(eq.theta_rad < 0)


# ---- closed forms and finite differences --------------------------------------------------------


def _lever_closed_form(axis, x, y, d1, d3, theta):
    """-dl/dθ from l² = A + B cos θ + C sin θ (x-joint; y-joint: y -> -x)."""
    yy = y if axis == 0 else -x
    a, b, c = d1**2 + d3**2 + 2 * yy**2, 2 * d1 * d3 - 2 * yy**2, 2 * yy * (d1 + d3)
    length = np.sqrt(a + b * np.cos(theta) + c * np.sin(theta))
    return -(-b * np.sin(theta) + c * np.cos(theta)) / (2 * length)


def test_tendon_moment_is_minus_dl_dtheta():
    rb = Robot.load("tdr3-spatial")
    prob = RoutedProblem.build(rb)
    theta = np.radians([20.0, -35.0, 5.0, 50.0, -12.0, 0.0, 30.0])
    g, dg = prob.tendon_levers(theta)
    rt = prob.routing
    for m in range(rt.n_tendons):
        for n in range(rb.n_joints):
            want = _lever_closed_form(rb.axis_index[n], *rt.hole_xy_m[m], rb.d1, rb.d3, theta[n])
            assert g[m, n] == (pytest.approx(want, abs=1e-15) if rt.crosses[m, n] else 0.0)
    h = 1e-6
    gp, _ = prob.tendon_levers(theta + h)
    gm, _ = prob.tendon_levers(theta - h)
    np.testing.assert_allclose(dg, (gp - gm) / (2 * h), atol=1e-9)


@pytest.mark.parametrize("frame", ["world", "tip"])
def test_analytic_jacobians_vs_finite_differences(frame):
    """Central differences, h = 1e-7: truncation ~h² |r'''| ~ 1e-16, rounding ~1e-18/h ~
    1e-11 N·m/rad against entries ~1e-2: atol 1e-9."""
    rb = Robot.load("tdr3-spatial")
    prob = RoutedProblem.build(
        rb,
        tension_n=np.linspace(0.05, 0.3, 12),
        motion_sign=[1, -1] * 6,
        mu=0.1,
        tip_force_n=[0.01, 0.02, -0.01],
        force_frame=frame,
        gravity_m_s2=[0, -9.81, 0],
        link_mass_kg=0.002,
    )
    theta = np.radians([5.0, -7.0, 9.0, -3.0, 4.0, 6.0, -8.0])  # away from the |θ| kink
    _, jac, jac_t = prob.evaluate(theta)
    h = 1e-7
    fd = np.array(
        [
            (prob.evaluate(theta + h * e)[0] - prob.evaluate(theta - h * e)[0]) / (2 * h)
            for e in np.eye(7)
        ]
    ).T
    np.testing.assert_allclose(jac, fd, atol=1e-9)
    t0 = prob.tension_n
    fd_t = np.array(
        [
            (prob.evaluate(theta, t0 + h * e)[0] - prob.evaluate(theta, t0 - h * e)[0]) / (2 * h)
            for e in np.eye(12)
        ]
    ).T
    np.testing.assert_allclose(jac_t, fd_t, atol=1e-9)


def test_frictionless_unloaded_joints_are_independent():
    """μ = 0, no load: joint n's equation involves θ_n only (∂r/∂θ diagonal)."""
    prob = RoutedProblem.build(Robot.load("tdr3-spatial"), tension_n=np.full(12, 0.2))
    _, jac, _ = prob.evaluate(np.radians([5.0, -7.0, 9.0, -3.0, 4.0, 6.0, -8.0]))
    assert np.all(jac[~np.eye(7, dtype=bool)] == 0.0)


# ---- stops, stability, errors ----------------------------------------------------------------------


def test_stability_changes_sign_at_the_buckling_tension():
    """Straight planar RTR, t1 = t2 = T: the stiffness is K − 2T d1 d3 / L (docs/model.md#stability's
    softening, exactly, at θ = 0): stable below 2T = K L / (d1 d3) = 4 N, unstable above."""
    rb = Robot.load("planar-7")
    for t, stable in ((1.5, True), (2.5, False)):
        eq = solve_routed(rb, Routing.rtr(rb), tension_n=[t, t, 0, 0])
        assert eq.stable is stable
        assert eq.stiffness_eigenvalues[0] == pytest.approx(
            0.01 - 2 * t * 0.005**2 / 0.01, abs=1e-15
        )
        np.testing.assert_array_equal(eq.theta_rad, 0.0)


def test_stop_is_reported():
    rb = Robot.load("tdr2-planar")
    rt = Routing.from_robot(rb)
    t = np.zeros(4)
    t[rt.index("s2.t2")] = 3.0
    eq = solve_routed(rb, tension_n=t)
    assert eq.at_stop == tuple(range(1, 8))
    np.testing.assert_allclose(eq.theta_deg, 54.0)
    assert np.all(eq.stop_moment_nm < 0)  # the upper stops push back
    assert eq.stiffness_eigenvalues == () and eq.to_dict()["at_stop"] == list(range(1, 8))


def test_errors():
    with pytest.raises(CommandError, match=r"has tendon_sets .*solve_routed"):
        solve(Robot.load("tdr2-planar"), np.zeros(7, bool), np.zeros(7))
    tdr = Robot.load("tdr2-planar")
    with pytest.raises(CommandError, match="tdr2-planar has a tendon set per segment"):
        ideal.step(tdr, RobotState.straight(tdr), [0, 1], displacement_m={1: 0.002})
    with pytest.raises(CommandError, match=r"tensions of t1\.\.t4"):
        ideal.force_control_angles(tdr, RobotState.straight(tdr), [0.1, 0, 0, 0])
    with pytest.raises(CommandError, match="shared-angle TDR"):
        solve_routed(Robot.load("planar-7").as_tdr([3, 4]))
    with pytest.raises(CommandError, match=r"displacement_m s2.t1: 0.5 m; valid range is ±0.07 m"):
        solve_routed(Robot.load("tdr2-planar"), displacement_m={"s2.t1": 0.5})
    with pytest.raises(CommandError, match=r"displacement_m: tendon 9; valid are 0..3"):
        solve_routed(Robot.load("tdr2-planar"), displacement_m={9: 0.001})
    with pytest.raises(CommandError, match="t3: the tendon bends none of the joints"):
        solve_routed(
            Robot.load("planar-7"), Routing.rtr(Robot.load("planar-7")), displacement_m={2: 0.001}
        )
    with pytest.raises(CommandError, match=r"tension_n: shape \(3,\); expected \(4,\)"):
        solve_routed(Robot.load("tdr2-planar"), tension_n=[0.1, 0, 0])
    with pytest.raises(CommandError, match="tensions must be >= 0"):
        solve_routed(Robot.load("tdr2-planar"), tension_n=[0.1, -1, 0, 0])
    with pytest.raises(ConvergenceError) as info:
        solve_routed(Robot.load("tdr2-planar"), tension_n=[0, 0, 0.4, 0], max_iter=1)
    assert info.value.best.converged is False and info.value.best.iterations == 1
