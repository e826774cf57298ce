"""The payload over a fixed pulley (rtrkit.model.loads): solved inside the Newton solve.

Checked three independent ways: the paper's outer iteration (fix the direction, solve,
update the direction) converges to the same posture; MuJoCo stepped to rest with the
cable force recomputed from the tip at every step agrees; the kernel's Jacobian terms
match central differences of its own residual, and that residual matches the vectorised
numpy reference.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtrkit import Robot
from rtrkit.cli import run
from rtrkit.model import statics
from rtrkit.model.errors import CommandError
from rtrkit.model.loads import G_STANDARD, Payload, payload_force

PROTO = Robot.load("paper-prototype")
PLANAR = Robot.load("planar-7")
PULLEY = (0.0, 0.12, 0.05)


def _fixed_point(robot, locked, theta_lock, payload, **kw):
    """The paper's outer iteration: a world-fixed force, re-aimed at the pulley after
    each solve until it stops changing (to 1e-15 N)."""
    force = np.zeros(3)
    theta = None
    for _ in range(200):
        res = statics.solve(
            robot, locked, theta_lock, tip_force_n=force, theta_init_rad=theta, tol=1e-14, **kw
        )
        new = payload.force_n(res.tip_position_m)
        if np.abs(new - force).max() < 1e-15:
            return res
        force, theta = new, res.theta_rad
    raise AssertionError("the outer iteration did not settle")


CASES = [
    # robot, locked joints (1-based) -> angle (deg), tensions, payload kg, pulley, mu
    (PROTO, {}, [0.98, 0, 0, 0], 0.002, PULLEY, 0.085),
    (PROTO, {1: 0, 2: 0, 3: 0, 4: 0}, [0, 0.98, 0, 0], 0.002, PULLEY, 0.085),
    (PROTO, {2: 10}, [0.3, 0, 0.4, 0], 0.003, (0.04, -0.05, 0.02), 0.1),
    (PLANAR, {}, [0, 0, 0, 0], 0.002, PULLEY, 0.0),
]


@pytest.mark.parametrize("case", CASES, ids=["free-t1", "locked-t2", "spatial", "planar"])
def test_payload_matches_the_outer_fixed_point_iteration(case):
    robot, locks, tension, mass, pulley, mu = case
    locked = np.zeros(robot.n_joints, bool)
    theta_lock = np.zeros(robot.n_joints)
    for j, a in locks.items():
        locked[j - 1] = True
        theta_lock[j - 1] = np.radians(a)
    payload = Payload(mass, pulley)
    direct = statics.solve(
        robot, locked, theta_lock, tension_n=tension, mu=mu, payload=payload, tol=1e-14
    )
    outer = _fixed_point(robot, locked, theta_lock, payload, tension_n=tension, mu=mu)
    # both converge to 1e-14 N·m on K = 0.01 N·m/rad: ~1e-12 rad apart at most
    np.testing.assert_allclose(direct.theta_rad, outer.theta_rad, atol=1e-10)
    assert direct.iterations < 15  # Newton with the exact Jacobian: no outer loop
    # the load moves the robot (not a vacuous check) and points at the pulley
    assert np.abs(
        direct.theta_rad
        - statics.solve(robot, locked, theta_lock, tension_n=tension, mu=mu).theta_rad
    ).max() > np.radians(1)
    f = direct.payload_force_n
    assert np.linalg.norm(f) == pytest.approx(mass * G_STANDARD, rel=1e-12)
    d = np.asarray(pulley) - direct.tip_position_m
    np.testing.assert_allclose(np.cross(f, d), 0, atol=1e-15)
    assert f @ d > 0


@pytest.mark.parametrize("frame", ["world", "tip"])
@pytest.mark.parametrize("seed", [0, 1])
def test_payload_residual_and_jacobian(seed, frame):
    rng = np.random.default_rng(seed)
    n = PROTO.n_joints
    theta = rng.uniform(-0.7, 0.7, n)
    tension = rng.uniform(0, 1, 4)
    force = rng.normal(size=3) * 0.01
    payload = Payload(float(rng.uniform(0.001, 0.01)), tuple(rng.uniform(-0.1, 0.1, 3)))
    kw = dict(mu=0.12, tip_force_n=force, force_frame=frame, payload=payload)
    prob = statics._build(
        PROTO,
        np.zeros(n, bool),
        np.zeros(n),
        tension_n=tension,
        displacement_m=None,
        motion_sign=None,
        gravity_m_s2=None,
        link_mass_kg=0.0,
        theta_init_rad=None,
        tol=1e-10,
        max_iter=100,
        **kw,
    )
    res, jac, *_ = statics._evaluate(prob, theta, tension)
    ref = statics.equilibrium_residual(PROTO, theta, tension, **kw)
    np.testing.assert_allclose(res, ref, rtol=0, atol=1e-15)
    h = 1e-6
    fd = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        fd[:, j] = (
            statics._evaluate(prob, theta + e, tension)[0]
            - statics._evaluate(prob, theta - e, tension)[0]
        ) / (2 * h)
    # central differences: truncation ~h² |r'''| ~ 1e-14, rounding ~1e-18/h ~ 1e-12
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-10)
    # the payload terms are there (the Jacobian without them differs)
    no_pay = statics._build(
        PROTO,
        np.zeros(n, bool),
        np.zeros(n),
        tension_n=tension,
        displacement_m=None,
        motion_sign=None,
        gravity_m_s2=None,
        link_mass_kg=0.0,
        theta_init_rad=None,
        tol=1e-10,
        max_iter=100,
        **{**kw, "payload": None, "tip_force_n": force},
    )
    assert np.abs(statics._evaluate(no_pay, theta, tension)[1] - jac).max() > 1e-6


def test_payload_through_prepared_batch_and_compliance():
    locked = np.zeros(7, bool)
    payload = Payload(0.002, PULLEY)
    ref = statics.solve(PROTO, locked, np.zeros(7), tension_n=[0.5, 0, 0, 0], payload=payload)
    fast = statics.PreparedSolve(PROTO, locked, np.zeros(7), payload=payload)
    theta, _, _, ok = fast(tension_n=[0.5, 0, 0, 0])
    assert ok
    np.testing.assert_allclose(theta, ref.theta_rad, atol=1e-9)
    batch = statics.solve_batch(
        PROTO, locked, np.zeros(7), tension_n=[[0.5, 0, 0, 0], [0.2, 0, 0, 0]], payload=payload
    )
    np.testing.assert_allclose(batch.theta_rad[0], ref.theta_rad, atol=1e-9)
    # the compliance at a payload equilibrium uses the payload's stiffness (differs)
    c_pay = statics.tip_compliance(PROTO, ref).matrix
    plain = statics.solve(
        PROTO, locked, np.zeros(7), tension_n=[0.5, 0, 0, 0], tip_force_n=ref.payload_force_n
    )
    np.testing.assert_allclose(plain.theta_rad, ref.theta_rad, atol=1e-9)
    assert np.abs(statics.tip_compliance(PROTO, plain).matrix - c_pay).max() > 1e-6


def test_payload_validation():
    with pytest.raises(CommandError, match="mass_kg"):
        Payload(-1.0, PULLEY)
    with pytest.raises(CommandError, match="pulley_m"):
        Payload(0.002, (0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(CommandError, match="pulley_m"):
        Payload(0.002, (0.0, float("nan"), 1.0))
    assert np.all(payload_force([0, 0, 1], [0, 0, 1], 1.0) == 0)  # no direction: no force
    assert Payload.from_weight(0.0196, PULLEY).weight_n == pytest.approx(0.0196)


def test_cli_payload(capsys):
    args = ["statics", "paper-prototype", "--tension", "t1=0.98"]
    assert run([*args, "--payload", "0.002", "--pulley", "0,0.12,0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["payload"]["mass_kg"] == 0.002
    assert np.linalg.norm(out["payload"]["force_n"]) == pytest.approx(0.002 * G_STANDARD)
    assert run([*args, "--payload", "0.002"]) == 2
    assert "--pulley" in capsys.readouterr().err
    assert run([*args, "--payload", "-1", "--pulley", "0,0.12,0.05"]) == 2
    assert run([*args, "--payload", "0.002", "--pulley", "0,0.12"]) == 2
    assert "three" in capsys.readouterr().err


def test_mujoco_payload_rest_matches_statics():
    pytest.importorskip("mujoco")
    from rtrkit.export.mjcf import mujoco_equilibrium

    locked = np.array([0, 0, 1, 0, 0, 0, 0], bool)
    theta_lock = np.radians([0, 0, 8, 0, 0, 0, 0])
    payload = Payload(0.002, PULLEY)
    tension = [0.3, 0, 0.2, 0]
    res = statics.solve(PROTO, locked, theta_lock, tension_n=tension, mu=0.0, payload=payload)
    q, _ = mujoco_equilibrium(
        PROTO, locked=locked, theta_lock_rad=theta_lock, tension_n=tension, payload=payload
    )
    # as tests/test_export_mujoco.py: MuJoCo at rest to 1e-10 rad, statics to 1e-10 N·m
    assert np.degrees(np.abs(q - res.theta_rad)).max() < 0.01
    assert np.abs(res.theta_rad - theta_lock).max() > np.radians(5)
