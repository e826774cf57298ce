"""Statics with both tendons of an antagonistic pair displacement-controlled.

Independent facts used: every posture has ``Δ_a(θ) + Δ_b(θ) >= 0`` for a pair (from the
closed-form lengths of :func:`rtrkit.model.tendons.displacements`, not the solver), so a
pair paid out at least as much as it is pulled (``Δ_a + Δ_b <= 0``) has a solution with
the paid-out tendon slack: the posture of the pulled tendon alone. A pair held shorter
than straight (``Δ_a + Δ_b > 0``) from a straight start is the buckling case: the solve
fails at once, naming the pair and what to do, and reports a sane best iterate.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit.model import statics
from rtrkit.model.errors import ConvergenceError
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.tendons import displacements

ROBOTS = ["planar-7", "spatial-7"]


def _free(name: str) -> tuple[Robot, np.ndarray, np.ndarray]:
    rb = load_robot(name)
    return rb, np.zeros(rb.n_joints, bool), np.zeros(rb.n_joints)


@pytest.mark.parametrize("name", ROBOTS)
def test_a_pair_never_gets_longer_together_than_straight(name: str) -> None:
    rb, _, _ = _free(name)
    rng = np.random.default_rng(3)
    th = rng.uniform(-1.0, 1.0, (400, rb.n_joints)) * rb.limit_rad
    d = np.array([displacements(rb, t) for t in th])
    assert np.all(d[:, 0] + d[:, 1] >= -1e-15) and np.all(d[:, 2] + d[:, 3] >= -1e-15)


@pytest.mark.parametrize("name", ROBOTS)
def test_a_pair_paid_out_as_much_as_pulled_solves_with_the_other_slack(name: str) -> None:
    rb, lk, th = _free(name)
    alone = statics.solve(rb, lk, th, displacement_m={0: 1e-3})
    both = statics.solve(rb, lk, th, displacement_m={0: 1e-3, 1: -1e-3})
    assert both.converged and "t2" in both.slack and both.tension_n[1] == 0.0
    np.testing.assert_allclose(both.theta_rad, alone.theta_rad, atol=1e-9)
    # slack is consistent: t2's path is no longer than what was paid out (Δ_t2(θ) >= −1 mm)
    assert displacements(rb, both.theta_rad)[1] >= -1e-3 - 1e-12
    if name == "spatial-7":  # all four displacement-controlled, each pair paid out
        four = statics.solve(rb, lk, th, displacement_m={0: 1e-3, 1: -1e-3, 2: 5e-4, 3: -1e-3})
        two = statics.solve(rb, lk, th, displacement_m={0: 1e-3, 2: 5e-4})
        assert four.converged and set(four.slack) == {"t2", "t4"}
        np.testing.assert_allclose(four.theta_rad, two.theta_rad, atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("pull", [{0: 1e-3, 1: 0.0}, {0: 1e-3, 1: 1e-3}])
def test_a_pair_held_shorter_than_straight_fails_naming_the_pair(
    name: str, pull: dict[int, float]
) -> None:
    rb, lk, th = _free(name)
    with pytest.raises(ConvergenceError) as err:
        statics.solve(rb, lk, th, displacement_m=pull)
    msg = str(err.value)
    assert "t1 and t2" in msg and "both displacement-controlled" in msg
    assert "give t2 a tension" in msg and "Δ_t1 + Δ_t2 <= 0" in msg
    assert err.value.iterations < 500  # a singular Jacobian is reported, not iterated on
    best = err.value.best
    assert best is not None and np.all(np.isfinite(best.tension_n))
    assert np.all(np.abs(best.tension_n) < 10.0) and np.isfinite(best.residual_nm)


def test_a_failed_batch_case_reports_a_sane_iterate_not_a_runaway() -> None:
    """Warm-started from a bent solution the failing cases used to run away (residual 1e29)."""
    rb, lk, th = _free("spatial-7")
    res = statics.solve_batch(
        rb, lk, th, displacement_m={0: [1e-3, 1e-3, 1e-3], 1: [-1e-3, 0.0, 1e-3]}
    )
    assert res.converged.tolist() == [True, False, False]
    assert np.all(np.isfinite(res.theta_rad)) and np.all(np.abs(res.tension_n) < 10.0)
    with pytest.raises(ConvergenceError, match=r"case 1: tendons t1 and t2"):
        statics.solve_batch(
            rb, lk, th, displacement_m={0: [1e-3, 1e-3], 1: [-1e-3, 0.0]}, raise_on_failure=True
        )
