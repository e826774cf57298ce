"""Maximum D_p over division ratios never decreases with the division count (issue 15)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import rtrkit.analysis.dexterity_maps as dm
from rtrkit.analysis.dexterity_maps import PAPER_TARGET_M, max_dexterity_sequence
from rtrkit.analysis.divisions import divisions_from_ratios
from rtrkit.analysis.heading_intervals import TWO_PI, arc_measure
from rtrkit.analysis.planar_dexterity import dexterity_of_divisions
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot


def _dp(robot: Robot, ratios: np.ndarray, res: tuple[float, float]) -> float:
    _, iv, *_ = dexterity_of_divisions(
        divisions_from_ratios(robot, list(ratios)),
        (0.0, robot.d3),
        (PAPER_TARGET_M[1], PAPER_TARGET_M[2]),
        resolution_deg=res[0],
        outer_resolution_deg=res[1],
    )
    return float(arc_measure(iv) / TWO_PI)


def test_max_dp_is_monotone_in_division_count() -> None:
    rb = Robot.load("planar-6")
    seq = max_dexterity_sequence(rb, PAPER_TARGET_M, [2, 3, 4], samples=16, max_evaluations=30)
    vals = [m.dexterity for m in seq]
    assert vals[0] == 0.0  # two divisions: finitely many directions
    assert vals[1] > 0.1
    assert all(b >= a for a, b in itertools.pairwise(vals)), vals
    # independent check of the claim behind the seeding: the 4-division ratios found, evaluated
    # afresh at the 3-division (fine) resolution, keep at least the 3-division value (they
    # contain its shapes); 0.5° of the circle (0.14 %) of slack for the contour's discretisation
    fine = seq[1].resolution_deg
    assert _dp(rb, seq[2].ratios, fine) >= seq[1].dexterity - 0.5 / 360


def test_a_weaker_search_inherits_the_previous_optimum(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where k's own search ends below k − 1's value, the k − 1 value is kept (with the split)."""
    real = dm.max_dexterity

    def weak(robot, target, k, **kw):  # type: ignore[no-untyped-def]
        out = real(robot, target, k, **kw)
        if k == 4:  # pretend the 4-division search found little
            return dm.MaxDexterity(4, out.ratios, 0.01, 0.01, 1, (4.0, 8.0), (6.0, 12.0), 0.0)
        return out

    monkeypatch.setattr(dm, "max_dexterity", weak)
    rb = Robot.load("planar-6")
    seq = max_dexterity_sequence(rb, PAPER_TARGET_M, [3, 4], samples=12, max_evaluations=20)
    assert seq[1].inherited and not seq[0].inherited
    assert seq[1].dexterity == seq[0].dexterity
    r3, r4 = seq[0].ratios, seq[1].ratios
    assert r4.size == 4 and np.isclose(r4.sum(), 1.0)
    # the kept ratios are a split of the 3-division optimum
    assert any(
        np.allclose(np.delete(r4, i + 1), r3 * np.r_[np.ones(i), 0.5, np.ones(2 - i)])
        for i in range(3)
    )
    assert seq[1].summary()["inherited_from_fewer_divisions"] is True


def test_counts_must_increase() -> None:
    with pytest.raises(CommandError, match="increasing"):
        max_dexterity_sequence(Robot.load("planar-6"), PAPER_TARGET_M, [4, 3])
