"""Inter-segmental coupling (issue 15): the coupling matrix against finite differences of
the statics and against hand-derived closed forms, the RTR's zero coupling at locked
joints, decoupling tensions checked by a forward re-solve, and ``rtr coupling``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import brentq

from rtrkit.analysis.coupling import (
    coupling_matrix,
    coupling_report,
    decoupling_tensions,
    rtr_counterpart,
)
from rtrkit.cli import run
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import RoutedProblem, solve_routed
from rtrkit.model.routing import Routing

TOL = 1e-14  # N·m: with K = 0.01 N·m/rad the angles are solved to ~1e-12 rad


def _tdr(mu=0.0, **tensions):
    rb = Robot.load("tdr2-planar")
    rt = Routing.from_robot(rb)
    t = np.zeros(rt.n_tendons)
    for name, v in tensions.items():
        t[rt.index(name.replace("_", "."))] = v
    return RoutedProblem.build(rb, tension_n=t, mu=mu, tol=TOL)


@pytest.mark.parametrize("mu", [0.0, 0.085])
def test_coupling_matrix_vs_central_differences(mu):
    """C = ∂θ/∂T against (θ(T + h e_m) − θ(T − h e_m)) / 2h, h = 1e-4 N. Truncation
    h² |θ'''| / 6 ≲ 1e-8 rad/N (θ''' ~ 1 rad/N³ here), solver noise 1e-12 rad / 2h ~ 5e-9
    rad/N, against entries ~0.4 rad/N: atol 1e-7 rad/N."""
    prob = _tdr(mu, s1_t1=0.2, s1_t2=0.02, s2_t1=0.3, s2_t2=0.05)
    eq = solve_routed(prob)
    c = coupling_matrix(prob, eq)
    h = 1e-4
    for m in range(prob.routing.n_tendons):
        plus, minus = prob.tension_n.copy(), prob.tension_n.copy()
        plus[m] += h
        minus[m] -= h
        tp = solve_routed(prob.with_tension(plus), theta_init_rad=eq.theta_rad).theta_rad
        tm = solve_routed(prob.with_tension(minus), theta_init_rad=eq.theta_rad).theta_rad
        np.testing.assert_allclose(c[:, m], (tp - tm) / (2 * h), rtol=0, atol=1e-7)
    assert np.abs(c[:3, 2]).min() > 0.1  # the distal tendon really bends the proximal joints


def test_proximal_deflection_matches_closed_form():
    """μ = 0, only s2.t1 pulled (T = 0.6 N): every joint n it crosses satisfies
    K θ = −T dl/dθ with l² = A + B cos θ + C sin θ (A = d1² + d3² + 2y², B = 2 d1 d3 − 2y²,
    C = 2y (d1 + d3), y = r cos 20° its hole's lever), solved by brentq to 1e-15 rad."""
    rb = Robot.load("tdr2-planar")
    t = 0.6
    d1, d3, k = rb.d1, rb.d3, 0.01
    y = 0.004 * np.cos(np.radians(20.0))
    a, b, c = d1**2 + d3**2 + 2 * y**2, 2 * d1 * d3 - 2 * y**2, 2 * y * (d1 + d3)

    def balance(th):
        dl = (-b * np.sin(th) + c * np.cos(th)) / (2 * np.sqrt(a + b * np.cos(th) + c * np.sin(th)))
        return k * th + t * dl

    want = brentq(balance, -np.radians(54), 0.0, xtol=1e-15)
    eq = solve_routed(_tdr(s2_t1=t))
    np.testing.assert_allclose(eq.theta_rad, want, rtol=0, atol=1e-9)
    assert np.degrees(want) == pytest.approx(-15.3, abs=0.5)  # a real deflection
    # the sweep's proximal bend at T is three such joints
    rep = coupling_report(rb, "s2.t1", max_tension_n=t, steps=4, tol=TOL)
    assert rep.proximal_bend_deg["tdr"][-1] == pytest.approx(3 * np.degrees(want), abs=1e-7)
    # at the straight posture dθ/dT = g(0)/K = −y/K per joint: the coupling matrix
    assert rep.per_newton_deg["tdr"] == pytest.approx(np.degrees(-3 * y / k), rel=1e-12)


def test_rtr_coupling_zero_at_rigid_locks_and_small_with_k_lock():
    rb = Robot.load("tdr2-planar")
    rep = coupling_report(
        rb, "s2.t1", max_tension_n=0.8, steps=9, base_tension_n={"s1.t1": 0.2}, tol=TOL
    )
    held = np.array(rep.held_joints) - 1
    assert np.all(rep.coupling_matrix_rad_per_n["rtr"][held] == 0.0)
    assert rep.per_newton_deg["rtr"] == 0.0
    base = rep.sweep["rtr"].theta_rad[0, held]
    assert np.all(rep.sweep["rtr"].theta_rad[:, held] == base)  # the locks never move
    assert np.all(np.abs(base) > np.radians(4))  # held at a bent posture, not straight
    # compliant locks: nonzero, and ≈ K_free / K_lock of the TDR's (a 1/100 spring)
    ck = rep.coupling_matrix_rad_per_n["rtr_k_lock"][held, 0]  # its t1
    assert np.all(ck != 0.0)
    # FD of the compliant-lock RTR statics confirms its coupling
    rtr = rtr_counterpart(rb, k_lock=1.0)
    rrt = Routing.one_set(7, Routing.from_robot(rb).hole_xy_m[2:])
    prob = RoutedProblem.build(
        rtr, rrt, locked=np.arange(7) < 3, theta_lock_rad=rep.sweep["tdr"].theta_rad[0], tol=TOL
    )
    h = 1e-4
    tp = solve_routed(prob.with_tension([h, 0.0])).theta_rad
    tm = solve_routed(prob.with_tension([0.0, 0.0])).theta_rad
    np.testing.assert_allclose(ck, (tp - tm)[held] / h, rtol=1e-3)
    assert 0.005 < abs(rep.per_newton_deg["rtr_k_lock"] / rep.per_newton_deg["tdr"]) < 0.02


@pytest.mark.parametrize(
    ("name", "tendon", "base", "mu"),
    [
        ("tdr2-planar", "s2.t1", {}, 0.0),
        ("tdr2-planar", "s2.t2", {"s1.t1": 0.2}, 0.0),
        ("tdr3-spatial", "s3.t1", {"s1.t1": 0.2, "s2.t3": 0.1}, 0.085),
    ],
)
def test_decoupling_tensions_hold_the_proximal_segment(name, tendon, base, mu):
    """The returned tensions, solved forward from the straight posture (not from the
    inverse solution), leave the proximal joints at their held angles within 1e-9°."""
    rb = Robot.load(name)
    rt = Routing.from_robot(rb)
    t0 = np.zeros(rt.n_tendons)
    for k, v in base.items():
        t0[rt.index(k)] = v
    prob = RoutedProblem.build(rb, tension_n=t0, mu=mu, tol=TOL)
    held_theta = solve_routed(prob).theta_rad
    dec = decoupling_tensions(prob, rt.index(tendon), 0.7, held_theta)
    assert dec.exact and dec.residual_nm < 1e-13
    assert all(v >= 0 for v in dec.added_tension_n.values())
    assert max(dec.added_tension_n.values()) > 0.1  # holding takes real tension
    again = solve_routed(prob.with_tension(dec.tension_n))
    err = np.degrees(np.abs(again.theta_rad[dec.held] - held_theta[dec.held]))
    assert err.max() < 1e-9
    # without the added tensions the proximal segment does move
    free = prob.tension_n.copy()
    free[rt.index(tendon)] = 0.7
    moved = solve_routed(prob.with_tension(free)).theta_rad
    assert np.degrees(np.abs(moved[dec.held] - held_theta[dec.held])).max() > 1.0


def test_decoupling_least_squares_residual_reported():
    """Planar, μ > 0, bent proximal segment: one antagonistic pair cannot cancel the
    coupling at three joints exactly; the residual and the re-solved hold error say so."""
    prob = _tdr(0.085, s1_t1=0.3)
    held = solve_routed(prob).theta_rad
    dec = decoupling_tensions(prob, prob.routing.index("s2.t1"), 1.0, held)
    assert not dec.exact and dec.residual_nm > 1e-7
    assert 1e-3 < dec.hold_error_deg < 1.0
    with pytest.raises(CommandError, match="drives segment 1; nothing is proximal"):
        decoupling_tensions(prob, 0, 1.0, held)


def test_stops_in_the_sweep():
    rep = coupling_report(Robot.load("tdr2-planar"), "s2.t2", max_tension_n=3.0, steps=7)
    assert rep.sweep["tdr"].at_stop[-1] == tuple(range(1, 8))
    assert rep.sweep["rtr"].at_stop[-1] == (4, 5, 6, 7)
    assert rep.proximal_bend_deg["tdr"][-1] == pytest.approx(3 * 54.0)


# ---- command line ---------------------------------------------------------------------------------


def test_cli_json(capsys):
    assert run(["coupling", "tdr2-planar", "--json", "--steps", "5", "--max-tension", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["tendon"] == "s2.t1" and out["held_joints"] == [1, 2, 3]
    assert out["proximal_bend_per_newton_deg"]["rtr"] == 0.0
    assert out["proximal_bend_per_newton_deg"]["tdr"] < -60
    assert len(out["sweep_tension_n"]) == 5
    assert out["decoupling"]["added_tension_n"]["s1.t2"] == pytest.approx(
        0.5 * np.cos(np.radians(20.0)), rel=1e-9
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tendon", "s3.t1"], "--tendon: tendon 's3.t1' is unknown; valid tendons: s1.t1"),
        (["--tendon", "s1.t2"], "a tendon of segment 1 has nothing proximal"),
        (["--base-tension", "s1.t1=-2"], "--base-tension: 's1.t1=-2'"),
        (["--steps", "1"], "--steps: 1; valid range is 2..1000"),
        (["--k-lock", "0"], "--k-lock: 0.0 N·m/rad"),
    ],
)
def test_cli_bad_input_one_line(capsys, args, message):
    assert run(["coupling", "tdr2-planar", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_cli_refuses_robot_without_tendon_sets(capsys):
    assert run(["coupling", "planar-7"]) == 2
    assert "needs a TDR with a tendon set per segment" in capsys.readouterr().err


def test_cli_table_and_figure(tmp_path, capsys):
    png = tmp_path / "c.png"
    assert run(["coupling", "tdr2-planar", "--steps", "4", "--figure", str(png)]) == 0
    text = capsys.readouterr().out
    assert "RTR rigid locks" in text and "s1.t2" in text and "decoupling: residual" in text
    assert png.stat().st_size > 10_000
