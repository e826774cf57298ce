"""Robust routed statics (issue 15's high tensions): cases where Newton alone cycles or
stalls are solved (Newton after the frictionless potential's bounded minimiser, then a
continuation in μ), and every answer is checked independently of the solver: the joint
balances from the closed form l² = A + B cos θ + C sin θ with the capstan law written out
here, the stops' signs, and the stability against a finite-difference stiffness."""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit.model.errors import ConvergenceError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_minimise import frictionless_surrogate, minimise_potential, potential
from rtrkit.model.routed_statics import RoutedProblem, solve_routed
from rtrkit.model.routing import Routing


def _balance(rb: Robot, rt: Routing, tension, mu, sign, theta) -> np.ndarray:
    """K θ − Σ_m c_mn T_mn (−dl_mn/dθ_n) (N,) N·m, written out per joint and tendon:
    l² = A + B cos θ + C sin θ (x-joint; y-joint: y → −x), T_m,1 = T_m,
    T_m,n+1 = T_m,n exp(−s_m μ |θ_n+1|) (docs/model.md#friction)."""
    n = rb.n_joints
    r = rb.k_free_per_joint * theta
    for m in range(rt.n_tendons):
        t = tension[m]
        for j in range(n):
            if j > 0:
                t = t * np.exp(-sign[m] * mu * abs(theta[j]))
            if not rt.crosses[m, j]:
                continue
            x, y = rt.hole_xy_m[m]
            yy = y if rb.axis_index[j] == 0 else -x
            a = rb.d1**2 + rb.d3**2 + 2 * yy**2
            b, c = 2 * rb.d1 * rb.d3 - 2 * yy**2, 2 * yy * (rb.d1 + rb.d3)
            length = np.sqrt(a + b * np.cos(theta[j]) + c * np.sin(theta[j]))
            r[j] -= t * (-(-b * np.sin(theta[j]) + c * np.cos(theta[j])) / (2 * length))
    return r


def _check(rb: Robot, res, tension, mu, sign=None, stability: bool = True) -> None:
    """The result is an equilibrium (free joints' balances ≤ 1e-9 N·m: the solver's tol is
    1e-12 and the two forms agree to rounding, ~1e-16 per term), every stop pushes back,
    and ``stable`` matches a central-difference stiffness (h = 1e-6 rad: truncation
    ~h² |r'''| ~ 1e-14, rounding ~1e-16/h ~ 1e-10 N·m/rad against K = 0.01)."""
    rt = Routing.from_robot(rb)
    sign = np.ones(rt.n_tendons) if sign is None else np.asarray(sign, float)
    theta = np.asarray(res.theta_rad, dtype=float)
    r = _balance(rb, rt, tension, mu, sign, theta)
    free = res.free_mask
    assert np.abs(r[free]).max(initial=0.0) <= 1e-9
    for j in res.at_stop:
        side = np.sign(theta[j - 1])
        assert abs(theta[j - 1]) == pytest.approx(rb.limit_rad[j - 1], abs=1e-15)
        assert side * r[j - 1] <= 1e-12  # an upper stop supplies r ≤ 0: it pushes back
    if not stability or not np.any(free):
        return
    idx = np.flatnonzero(free)
    h = 1e-6
    cols = []
    for j in idx:
        e = np.zeros_like(theta)
        e[j] = h
        cols.append(
            (
                _balance(rb, rt, tension, mu, sign, theta + e)
                - _balance(rb, rt, tension, mu, sign, theta - e)
            )[idx]
            / (2 * h)
        )
    k = np.array(cols).T
    eig = np.linalg.eigvalsh(0.5 * (k + k.T))
    np.testing.assert_allclose(res.stiffness_eigenvalues, eig, atol=1e-7)
    if abs(eig[0]) > 1e-6:  # a margin well above the FD error
        assert res.stable is bool(eig[0] > 0)


@pytest.mark.parametrize("mu", [0.0, None])
def test_the_cycling_case_converges(mu):
    """Newton alone: "the active set of stops and slack tendons cycles"."""
    rb = Robot.load("tdr2-planar")
    t = np.array([2.05, 3.8, 0.58, 3.79])
    with pytest.raises(ConvergenceError, match="cycles"):
        solve_routed(rb, tension_n=t, mu=mu, globalise=False)
    res = solve_routed(rb, tension_n=t, mu=mu)
    assert res.converged and res.method.startswith("newton after minimisation")
    assert res.to_dict()["method"] == res.method
    _check(rb, res, t, rb.mu if mu is None else mu)


@pytest.mark.parametrize("name", ["tdr2-planar", "tdr3-spatial"])
def test_one_tendon_at_the_buckling_tension_converges(name):
    """One tendon at 4.0 N (T d1 d3 / L = K: zero net stiffness at straight): Newton alone
    stalls (tdr2-planar: on s1.t1, s1.t2; its s2 holes sit at another radius
    and offset, and Newton solves them; tdr3-spatial: on all 12); each now converges to a
    checked equilibrium."""
    rb = Robot.load(name)
    rt = Routing.from_robot(rb)
    stalled = 0
    for m in range(rt.n_tendons):
        t = np.zeros(rt.n_tendons)
        t[m] = 4.0
        try:
            solve_routed(rb, tension_n=t, globalise=False)
        except ConvergenceError as exc:
            assert "stalled" in str(exc)
            stalled += 1
        res = solve_routed(rb, tension_n=t)
        _check(rb, res, t, rb.mu)
    assert stalled == (2 if name == "tdr2-planar" else 12)


def test_newton_answers_are_unchanged_where_newton_converges():
    """Newton first: a case it solves takes no other path and gives the same angles."""
    rb = Robot.load("tdr3-spatial")
    t = np.linspace(0.0, 0.8, 12)
    a = solve_routed(rb, tension_n=t)
    b = solve_routed(rb, tension_n=t, globalise=False)
    assert a.method == "newton"
    np.testing.assert_array_equal(a.theta_rad, b.theta_rad)
    assert a.iterations == b.iterations


@pytest.mark.parametrize("name", ["tdr2-planar", "tdr3-spatial"])
def test_random_tensions_converge(name):
    """Seeded sweep, tensions uniform in 0–4 N, μ = 0 and 0.085: ≥ 99 % converge, and each
    converged answer passes the independent checks (stability by FD on a subset); at μ = 0
    an answer found from the potential's minimiser is stable."""
    rb = Robot.load(name)
    m = Routing.from_robot(rb).n_tendons
    rng = np.random.default_rng(15)
    ok = total = 0
    for mu in (0.0, 0.085):
        for i in range(40):
            t = rng.uniform(0.0, 4.0, m)
            total += 1
            try:
                res = solve_routed(rb, tension_n=t, mu=mu)
            except ConvergenceError:
                continue
            ok += 1
            _check(rb, res, t, mu, stability=i % 8 == 0)
            if mu == 0.0 and res.method != "newton":  # polished from a minimiser of V
                assert res.stable
    assert ok >= 0.99 * total


def test_potential_gradient_is_the_frictionless_residual():
    """∂V/∂θ (central differences, h = 1e-6: error ~1e-13 N·m) equals the residual of the
    frictionless surrogate, with gravity and a tip force (world; a tip-frame force is
    taken at its start-posture world value)."""
    rb = Robot.load("tdr3-spatial")
    prob = RoutedProblem.build(
        rb,
        tension_n=np.linspace(0.1, 1.0, 12),
        mu=0.1,
        tip_force_n=[0.02, -0.01, 0.03],
        force_frame="tip",
        gravity_m_s2=[0, -9.81, 0],
        link_mass_kg=0.003,
    )
    theta = np.radians([5.0, -17.0, 9.0, -3.0, 24.0, 6.0, -8.0])
    sur = frictionless_surrogate(prob, theta)
    assert sur.mu == 0.0 and sur.force_frame == "world"
    h = 1e-6
    grad = [
        (potential(sur, theta + h * e) - potential(sur, theta - h * e)) / (2 * h) for e in np.eye(7)
    ]
    np.testing.assert_allclose(grad, sur.evaluate(theta)[0], atol=1e-11)


def test_minimiser_satisfies_kkt():
    """At the bounded minimiser the free joints balance (to L-BFGS-B's tolerance) and each
    joint on a bound has the gradient pointing outwards (the stop pushes back)."""
    rb = Robot.load("tdr2-planar")
    prob = RoutedProblem.build(rb, tension_n=[2.05, 3.8, 0.58, 3.79], mu=0.0)
    theta = minimise_potential(prob, np.zeros(7))
    r = prob.evaluate(theta)[0]
    at = np.isclose(np.abs(theta), rb.limit_rad, atol=0, rtol=1e-14)
    assert np.abs(r[~at]).max(initial=0.0) <= 1e-8
    assert np.all(np.sign(theta[at]) * r[at] <= 1e-12)


def test_a_warm_start_does_not_globalise_unless_asked():
    """From a given posture the default is Newton only (a caller following a branch, like
    the viewer, continues in smaller steps); ``globalise=True`` solves it from there."""
    rb = Robot.load("tdr2-planar")
    first = solve_routed(rb, tension_n=[0.0, 0.0, 2.0, 0.0])
    target = np.array([0.0, 2.5, 2.0, 0.0])
    with pytest.raises(ConvergenceError):
        solve_routed(rb, tension_n=target, theta_init_rad=first.theta_rad)
    res = solve_routed(rb, tension_n=target, theta_init_rad=first.theta_rad, globalise=True)
    assert res.method != "newton"
    _check(rb, res, target, rb.mu)


def test_minimiser_leaves_a_saddle():
    """Straight planar RTR, t1 = t2 = 2.5 N: straight is an equilibrium with zero gradient
    and stiffness K − 2T d1 d3 / L = −0.0025 N·m/rad < 0 (a saddle of V, where L-BFGS-B
    alone stays); the minimiser leaves it along the negative curvature and ends at a
    minimum: a lower V, the KKT signs, and Newton from there a stable equilibrium."""
    rb = Robot.load("planar-7")
    rt = Routing.rtr(rb)
    prob = RoutedProblem.build(rb, rt, tension_n=[2.5, 2.5, 0, 0], mu=0.0)
    theta = minimise_potential(prob, np.zeros(7))
    assert np.abs(theta).max() > 0.1
    assert potential(prob, theta) < potential(prob, np.zeros(7))
    r = prob.evaluate(theta)[0]
    at = np.abs(theta) == rb.limit_rad
    assert np.abs(r[~at]).max(initial=0.0) <= 1e-8
    assert np.all(np.sign(theta[at]) * r[at] <= 1e-12)
    res = solve_routed(prob, theta_init_rad=theta)
    assert res.stable and res.method == "newton"
    assert solve_routed(prob).stable is False  # Newton from straight: the saddle, reported
