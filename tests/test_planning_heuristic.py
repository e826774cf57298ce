"""The search's heuristic (a look-up table over mismatch masks up to 12 joints, n-wide
reductions beyond) against the bound written out joint by joint: two operations per joint
not at the goal angle, plus the rail time to sweep from the carriage over the span of those
joints' pulleys; the minimum over the goals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtrkit.model.robot import Robot
from rtrkit.pack.program import operation_time, pulley_index, rail_time
from rtrkit.planning.scenario import Scenario
from rtrkit.planning.search import TABLE_JOINTS, _Search


def _scenario(robot: str, tmp_path) -> Scenario:
    if robot == "spatial-14":  # beyond the table: the n-wide reductions
        path = tmp_path / "spatial-14.yaml"
        Robot.load("spatial-7").with_changes(
            name=robot, joints={"axes": "alternate", "count": 14}
        ).save(path)
        robot = str(path)
    n = Robot.load(robot).n_joints
    return Scenario.from_dict(
        {"name": "h", "robot": robot, "goal": {"theta_deg": [0.0] * n}, "obstacles": []}
    )


def _bound_by_hand(sc: Scenario, theta, carriage, goals, tol) -> float:
    rb = sc.robot
    best = math.inf
    for g in goals:
        off = [j for j in range(rb.n_joints) if abs(theta[j] - g[j]) > tol]
        if not off:
            return 0.0
        pulleys = [pulley_index(rb, j, a) for j in off for a in ("lock", "unlock")]
        lo, hi = min(pulleys), max(pulleys)
        travel = (hi - lo) + min(abs(carriage - lo), abs(carriage - hi))
        t = 2.0 * operation_time(rb) * len(off) + float(rail_time(rb, 0.0, travel))
        best = min(best, t)
    return best


@pytest.mark.parametrize("robot", ["planar-7", "spatial-7", "spatial-14"])
@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_heuristic_equals_the_bound_written_out(robot, data, tmp_path):
    sc = _scenario(robot, tmp_path)
    search = _Search(sc, [sc.start.theta_rad])
    n = sc.robot.n_joints
    assert (search._h_table is not None) == (n <= TABLE_JOINTS)
    seed = data.draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    c_n, g_n = data.draw(st.integers(1, 30)), data.draw(st.integers(1, 9))
    goals = rng.choice([-0.2, 0.0, 0.3], size=(g_n, n))
    # candidates: goals with some joints moved off (by more or less than the tolerance)
    theta = goals[rng.integers(g_n, size=c_n)].copy()
    moved = rng.random((c_n, n)) < 0.4
    theta[moved] += rng.choice([-0.5, 0.5 * search.tol, 2.0 * search.tol], size=moved.sum())
    carriage = rng.integers(0, 2 * n, size=c_n)
    h = search.heuristic(theta, carriage, goals)
    want = [_bound_by_hand(sc, theta[c], int(carriage[c]), goals, search.tol) for c in range(c_n)]
    np.testing.assert_allclose(h, want, rtol=0, atol=1e-12)
    # per-row goals (the two-step shots' own goal postures): (C, 1, n)
    h_row = search.heuristic(theta, carriage, goals[np.zeros(c_n, dtype=int)][:, None, :])
    want_row = [
        _bound_by_hand(sc, theta[c], int(carriage[c]), goals[:1], search.tol) for c in range(c_n)
    ]
    np.testing.assert_allclose(h_row, want_row, rtol=0, atol=1e-12)
