"""The compiled collision kernels (rtrkit.planning._collision_kernel, issue 23) against the
numpy kernels of rtrkit.planning.collision, a second formulation (vectorised broadcasts over
postures, links and obstacles, not scalar loops): every clearance of every obstacle kind,
and the branch-and-bound certificate's decision, evaluation count and least clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtrkit.model.robot import load_robot
from rtrkit.planning import collision as col

PLANAR = (
    col.Circle((0.01, 0.05), 0.004, "disc"),
    col.Box2D((-0.012, 0.04), (0.01, 0.004), math.radians(25.0), "tilted box"),
    col.Polygon(((0.0, 0.07), (0.02, 0.08), (0.005, 0.075), (0.015, 0.095)), "bow tie"),
)
SPATIAL = (
    col.Sphere((0.01, -0.01, 0.05), 0.005, "ball"),
    col.Box3D((-0.015, 0.01, 0.045), (0.01, 0.02, 0.006), "box"),
    col.Capsule((-0.02, -0.02, 0.07), (0.02, 0.01, 0.08), 0.003, "rod"),
)


def _models() -> list[col.CollisionModel]:
    return [
        col.CollisionModel(load_robot("planar-7"), PLANAR, 0.002),
        col.CollisionModel(load_robot("spatial-7"), SPATIAL, 0.002),
    ]


def _both(fn, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    monkeypatch.setattr(col, "_COMPILED", True)
    a = fn()
    monkeypatch.setattr(col, "_COMPILED", False)
    return a, fn()


@pytest.mark.skipif(not col.numba_available(), reason="numba is not installed")
@pytest.mark.parametrize("which", [0, 1])
def test_clearances_match_the_numpy_kernels(which: int, monkeypatch: pytest.MonkeyPatch) -> None:
    model = _models()[which]
    rng = np.random.default_rng(7)
    theta = rng.uniform(-1.0, 1.0, (400, 7)) * model.robot.limit_rad
    (ca, ma), (cb, mb) = _both(
        lambda: (model.clearances(theta), model.min_clearance(theta)), monkeypatch
    )
    assert ca.shape == cb.shape == (400, 8, 3)
    # 1e-12 m: the same formulas in float64, summed in another order (the golden section on
    # the box converges to 3e-13 of the segment, below 1e-13 m)
    np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ma, mb, rtol=0, atol=1e-12)
    assert (ma <= 0).any() and (ma > 0).any()  # both colliding and clear postures tested


@pytest.mark.skipif(not col.numba_available(), reason="numba is not installed")
@pytest.mark.parametrize("which", [0, 1])
def test_certificate_matches_the_numpy_branch_and_bound(
    which: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = _models()[which]
    rng = np.random.default_rng(3)
    decisions = []
    for _ in range(30):
        base = rng.uniform(-0.6, 0.6, (1, 7)) * model.robot.limit_rad
        dirs = rng.normal(size=(1, int(rng.integers(1, 3)), 7)) * 0.08
        a, b = _both(lambda b0=base, d0=dirs: col.certify_boxes(model, b0, d0, 0.0005), monkeypatch)
        assert a.clear == b.clear
        if a.clear:  # every cell evaluated: the same cells, the same least clearance
            assert a.samples == b.samples
            assert abs(a.min_clearance_m - b.min_clearance_m) < 1e-12
        decisions.append(a.clear)
    assert any(decisions) and not all(decisions)  # both outcomes exercised


@pytest.mark.skipif(not col.numba_available(), reason="numba is not installed")
def test_heuristic_lookup_matches_the_numpy_masks(monkeypatch: pytest.MonkeyPatch) -> None:
    from planning_budgets import scenario
    from rtrkit.planning.moves import goal_configurations
    from rtrkit.planning.search import _Search

    sc = scenario("tip-behind-obstacle")
    search = _Search(sc, goal_configurations(sc))
    rng = np.random.default_rng(5)
    goals = search.h_goals
    # postures sharing some joints with the goals (the masks vary), random carriages
    theta = np.where(rng.random((300, 7)) < 0.5, goals[rng.integers(len(goals), size=300)], 0.1)
    carriage = rng.integers(0, 14, size=300)
    per_row = goals[None].repeat(300, axis=0) + (rng.random((300, len(goals), 7)) < 0.2)
    for g in (None, per_row):
        a, b = _both(lambda gg=g: search.heuristic(theta, carriage, gg), monkeypatch)
        np.testing.assert_array_equal(a, b)  # the same table entries: exactly equal
        assert len(np.unique(a)) > 3


@pytest.mark.skipif(not col.numba_available(), reason="numba is not installed")
@pytest.mark.parametrize("scene", ["nec-planar-3step-0", "clutter-spatial-11"])
def test_node_actions_match_the_numpy_formulas(scene: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """MoveGenerator._actions, compiled (one pass, rtrkit.planning._collision_kernel.
    action_costs) against numpy (broadcasts and a matrix product; rtrkit.pack.program.
    bend_time): bit-identical postures, changes and pack times on the first nodes a search
    expands, planar-7 (a suite scene) and spatial-7 (a generated clutter scene). Exact, not
    within a tolerance: the search breaks ties between equal times by order, so a last-bit
    difference could change a plan."""
    from pathlib import Path

    from rtrkit.planning.clutter import generate_scene
    from rtrkit.planning.moves import MoveGenerator, goal_configurations
    from rtrkit.planning.scenario import Scenario
    from rtrkit.planning.search import _Search

    suite = Path(__file__).resolve().parents[1] / "benchmarks" / "clutter_suite"
    sc = (
        Scenario.from_dict(generate_scene(11, planar=False).scenario)
        if scene.startswith("clutter")
        else Scenario.load(suite / f"{scene}.yaml")
    )
    seen: list[int] = []
    orig = MoveGenerator._actions

    def both(self, *args):  # type: ignore[no-untyped-def]
        monkeypatch.setattr(col, "_COMPILED", True)
        a = orig(self, *args)
        monkeypatch.setattr(col, "_COMPILED", False)
        b = orig(self, *args)
        monkeypatch.setattr(col, "_COMPILED", True)
        assert np.array_equal(a.theta_after, b.theta_after)
        assert np.array_equal(a.changed, b.changed)
        assert np.array_equal(a.g_s, b.g_s)  # bitwise: no tolerance
        assert a.changed.any() and not a.changed.all()  # both kinds of action present
        seen.append(a.g_s.size)
        return a

    monkeypatch.setattr(MoveGenerator, "_actions", both)
    search = _Search(sc, goal_configurations(sc))
    search.max_expansions, search.time_limit_s = 12, 600.0
    search.run()
    assert len(seen) >= 5 and min(seen) > 100  # nodes of ~400 (planar) to ~10,000 actions


@pytest.mark.skipif(not col.numba_available(), reason="numba is not installed")
def test_first_of_each_key_is_the_lexsort_pick() -> None:
    """The search's pick of one action per posture key: the compiled pass over an argsort
    by key (rtrkit.planning._collision_kernel.first_of_each_key) against np.lexsort's first
    of each run: the least cost, ties to the lowest index, in ascending key order. Many
    duplicate keys, equal costs and infinite (forbidden) costs."""
    from rtrkit.planning import _collision_kernel as ck

    rng = np.random.default_rng(11)
    for size in (1, 2, 17, 1000, 20_000):
        hashes = rng.integers(-(2**62), 2**62, size=max(1, size // 7))[
            rng.integers(0, max(1, size // 7), size)
        ]
        key = np.round(rng.uniform(0, 3, size), 1)  # many exact ties
        key[rng.random(size) < 0.2] = np.inf
        order = np.lexsort((key, hashes))
        first = np.ones(order.size, dtype=bool)
        first[1:] = hashes[order[1:]] != hashes[order[:-1]]
        want = order[first]
        out = np.empty(size, dtype=np.int64)
        for sort in (np.argsort(hashes), np.argsort(hashes, kind="stable")):
            n = ck.first_of_each_key(hashes, key, sort, out)
            assert np.array_equal(out[:n], want)
