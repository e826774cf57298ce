"""statics.solve() re-uses the checked, packed set-up of an earlier solve on the same robot
and lock pattern (only tensions and tip force differ): every answer must still be the
equilibrium of its own inputs (the independent numpy residual), inputs changed in place
between calls must be seen, and bad tensions or forces must still be refused."""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit import Robot, statics
from rtrkit.model.errors import CommandError

ROBOT = Robot.load("spatial-7")
LOCKED = np.array([False, False, True, False, False, False, False])
MU = 0.085


def _check_equilibrium(res, tension, force, theta_lock):
    r = statics.equilibrium_residual(
        ROBOT,
        res.theta_rad,
        res.tension_n,
        locked=LOCKED,
        theta_lock_rad=theta_lock,
        mu=MU,
        tip_force_n=force,
    )
    assert np.abs(r[~LOCKED]).max() < 1e-8
    np.testing.assert_array_equal(res.tension_n, tension)
    np.testing.assert_array_equal(res.tip_force_n, force)


def test_repeated_solves_answer_their_own_inputs():
    rng = np.random.default_rng(5)
    theta_lock = np.zeros(7)
    theta_lock[2] = np.radians(10.0)
    for _ in range(20):
        tension = np.array([rng.uniform(0, 0.5), 0.0, rng.uniform(0, 0.5), 0.0])
        force = np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.03, 0), 0.0])
        res = statics.solve(ROBOT, LOCKED, theta_lock, tension_n=tension, mu=MU, tip_force_n=force)
        _check_equilibrium(res, tension, force, theta_lock)
        assert res.theta_rad[2] == theta_lock[2]


def test_inputs_changed_in_place_are_seen():
    theta_lock = np.zeros(7)
    tension = np.array([0.3, 0.0, 0.0, 0.0])
    a = statics.solve(ROBOT, LOCKED, theta_lock, tension_n=tension, mu=MU)
    theta_lock[2] = np.radians(-20.0)  # the caller's array, changed between the calls
    b = statics.solve(ROBOT, LOCKED, theta_lock, tension_n=tension, mu=MU)
    assert a.theta_rad[2] == 0.0 and b.theta_rad[2] == pytest.approx(np.radians(-20.0))
    _check_equilibrium(b, tension, np.zeros(3), theta_lock)
    # a different (equal) robot object is its own set-up, with the same answer
    c = statics.solve(Robot.load("spatial-7"), LOCKED, theta_lock, tension_n=tension, mu=MU)
    np.testing.assert_allclose(c.theta_rad, b.theta_rad, atol=1e-12)


def test_bad_loads_are_refused_after_a_good_solve():
    theta_lock = np.zeros(7)
    statics.solve(ROBOT, LOCKED, theta_lock, tension_n=[0.2, 0, 0, 0], mu=MU)
    with pytest.raises(CommandError, match=r"tension_n: \[-0.1"):
        statics.solve(ROBOT, LOCKED, theta_lock, tension_n=[-0.1, 0, 0, 0], mu=MU)
    with pytest.raises(CommandError, match="tip_force_n"):
        statics.solve(
            ROBOT, LOCKED, theta_lock, tension_n=[0.2, 0, 0, 0], mu=MU, tip_force_n=[0, np.nan, 0]
        )
    with pytest.raises(CommandError, match="tension_n: shape"):
        statics.solve(ROBOT, LOCKED, theta_lock, tension_n=[0.2, 0, 0], mu=MU)
