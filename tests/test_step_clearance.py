"""A step's reported clearance is a true lower bound along its whole motion (issue 22).

The step table's "clear mm" used to be the quasi-static certificate's figure
(:func:`rtrkit.planning.certify.certify_step`): the least clearance of the sample cells it
happened to evaluate, which on the demo's plan reads tens of millimetres where a snap
passes within a few. :func:`rtrkit.planning.safety.step_clearance` bounds the least
clearance along every unlock order's snap and the drive. Checked here against an
*independent* sampling of the same motion: the unlock orders rebuilt as permutations of
the snapping joints (each joint moving alone from its angle to its snapped one), the
drive, each move sampled at 2001 evenly spaced postures, clearance by the scenario's
collision model, on plans written to disk (their plan.json postures, not the planner's
objects).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from pack_plans import write_plan
from rtrkit.planning.collision import motion_bound_m
from rtrkit.planning.safety import SLIP_CLEARANCE_TOL_M, step_clearance
from rtrkit.planning.scenario import Scenario

SAMPLES = 2001


def _steps(folder: Path) -> tuple[Scenario, list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]]:
    """(scenario, per step (before, snapped, after) rad and the certificate's figure)."""
    data = json.loads((folder / "plan.json").read_text())
    sc = Scenario.load(data["scenario"]["name"])
    before = np.radians(np.asarray(data["scenario"]["start"]["theta_deg"], dtype=float))
    out = []
    for s in data["steps"]:
        snapped = np.radians(np.asarray(s["theta_after_unlock_deg"], dtype=float))
        after = np.radians(np.asarray(s["theta_deg"], dtype=float))
        out.append((before, snapped, after, float(s["min_clearance_m"])))
        before = after
    return sc, out


def _dense(
    sc: Scenario, before: np.ndarray, snapped: np.ndarray, after: np.ndarray
) -> tuple[float, float]:
    """(least sampled clearance, bound on how far the true minimum can lie below it)."""
    moves = []
    snapping = np.flatnonzero(np.abs(snapped - before) > 1e-12)
    for order in itertools.permutations(snapping):
        cur = before.copy()
        for j in order:
            nxt = cur.copy()
            nxt[j] = snapped[j]
            moves.append((cur, nxt))
            cur = nxt
    moves.append((snapped, after))
    u = np.linspace(0.0, 1.0, SAMPLES)[:, None]
    least, gap = np.inf, 0.0
    for a, b in moves:
        least = min(least, float(sc.model.min_clearance(a + u * (b - a)).min()))
        # clearance is 1-Lipschitz in the points, which move at most motion_bound_m along
        # the move: between two samples the minimum is at most half a sample's motion below
        gap = max(gap, float(motion_bound_m(sc.model, b - a)) / (SAMPLES - 1) / 2)
    return least, gap


@pytest.mark.parametrize("name", ["obstacle-avoidance", "narrow-gap", "confined-channel"])
def test_the_step_clearance_bounds_a_dense_sampling(name: str, tmp_path: Path) -> None:
    sc, steps = _steps(write_plan(name, tmp_path / name))
    for k, (before, snapped, after, _) in enumerate(steps, start=1):
        got = step_clearance(sc.model, before, snapped, after, sc.planner.sample_spacing)
        dense, gap = _dense(sc, before, snapped, after)
        # a lower bound: never above what any posture of the motion has (1e-12 m: rounding)
        assert got.lower_bound_m <= dense + 1e-12, (name, k, got, dense)
        # and a tight one: within the sampling's own gap and the search's tolerance of it
        assert dense - got.lower_bound_m <= gap + 2 * SLIP_CLEARANCE_TOL_M + 1e-12, (name, k)
        # the posture it names is on the motion and has the clearance it says
        c = float(sc.model.min_clearance(got.theta_rad))
        assert c == pytest.approx(got.min_clearance_m, abs=1e-12)


def test_the_certificate_figure_is_not_a_bound_on_the_demo(tmp_path: Path) -> None:
    """Why the table no longer shows the certificate's figure: on the demo's plan one step's
    figure lies millimetres above the least clearance of its own motion (this test fails
    if the certificate's figure becomes a lower bound: then the table may show it again)."""
    sc, steps = _steps(write_plan("obstacle-avoidance", tmp_path / "oa"))
    over = [cert - _dense(sc, b, s, a)[0] for b, s, a, cert in steps]
    assert max(over) > 1e-3, over  # > 1 mm above on at least one step
