"""Review regressions on the maths: friction direction of a paid-out tendon in `rtr statics`,
and the snap of a joint unlocked under tensions that couple through the on-axis terms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rtrkit import Robot, ideal, statics
from rtrkit.cli import run
from rtrkit.model.state import RobotState


def _statics_json(capsys, argv):
    rc = run(["statics", *argv, "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_negative_pull_is_paid_out_for_friction(capsys):
    # t2 tensioned, t1 paid out by 1 mm: the x-joints bend to θ > 0, t1 stays taut.
    base = ["paper-prototype", "--tension", "t2=0.3", "--pull", "t1=-1mm"]
    implicit = _statics_json(capsys, base)
    explicit = _statics_json(capsys, [*base, "--paying-out", "t1"])
    assert implicit["motion_sign"]["t1"] == -1
    assert implicit["theta_deg"] == pytest.approx(explicit["theta_deg"], abs=1e-12)
    # docs/model.md#friction's law for s = -1 (paid out): T_{k,n} = T_k exp(+mu sum_{j=2..n} |theta_j|),
    # evaluated here from the solved angles; exp() and a sum of 7 terms: 1e-12 relative
    th = np.radians(implicit["theta_deg"])
    wrap = np.concatenate([[0.0], np.cumsum(np.abs(th[1:]))])
    t1 = implicit["tension_n"]["t1"]
    expect = t1 * np.exp(+0.085 * wrap)
    assert implicit["segment_tension_n"]["t1"] == pytest.approx(expect.tolist(), rel=1e-12)
    assert implicit["segment_tension_n"]["t1"][-1] > t1  # grows toward the tip when paid out


def test_paying_out_a_tendon_that_is_pulled_in_is_an_error(capsys):
    rc = run(["statics", "planar-7", "--pull", "t1=2mm", "--paying-out", "t1"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "pulls it in" in err


def test_snap_under_coupled_tensions_matches_the_statics():
    """docs/model.md#snap's example: the snap is not the group's old angle when the other
    group's tension changed since; the ideal snap and the statics (a second formulation:
    all joints' moment balance, Newton) agree."""
    rb = Robot.load("spatial-7")
    s = RobotState.straight(rb)
    s = ideal.step(rb, s, [0, 2], angle_rad={0: math.radians(20)}).after
    s = ideal.step(rb, s, [1, 3], angle_rad={1: math.radians(20)}).after
    snapped = ideal.step(rb, s, [4]).after
    assert snapped.theta_deg[4] == pytest.approx(24.21, abs=0.005)  # the documented figure
    locked = np.ones(7, bool)
    locked[4] = False
    res = statics.solve(rb, locked, s.theta_rad, tension_n=s.tension_n)
    # both solve the same scalar equation to ~1e-12 rad; 1e-8° leaves room for the grids
    assert res.theta_deg[4] == pytest.approx(snapped.theta_deg[4], abs=1e-8)


@pytest.mark.parametrize("tension", [40.0, 100.0, 1000.0])
def test_tendon_far_past_buckling_rests_every_joint_on_its_stop(tension):
    """t1 at 40..1000 N on planar-7 (K = 0.01 N·m/rad): the free equilibrium lies far beyond
    −54°, so every joint rests on its −54° stop. Before the review the Newton step went
    uphill (negative stiffness) to the +54° stops, the active set released them, and the
    solve gave up ("did not settle")."""
    rb = Robot.load("planar-7")
    res = statics.solve(rb, np.zeros(7, bool), np.zeros(7), tension_n=[tension, 0, 0, 0])
    assert res.converged and res.at_stop == (1, 2, 3, 4, 5, 6, 7)
    np.testing.assert_allclose(res.theta_deg, -54.0, atol=1e-12)
    # the stops push back (positive residual = the tendon's pull toward −θ exceeds the
    # spring): from the virtual work of docs/model.md#moment-balance, T·l1'(−54°) − K·54° with l1' the closed form
    from rtrkit.model.tendons import form_length_derivative

    lim = math.radians(54.0)
    dl1 = float(form_length_derivative(-lim, 1, rb.d1, rb.d3, rb.r))
    assert dl1 > 0
    np.testing.assert_allclose(res.stop_moment_nm, tension * dl1 - 0.01 * lim, rtol=1e-9)


def test_cli_statics_high_tension(capsys):
    rc = run(["statics", "planar-7", "--tension", "t1=40"])  # within the plausible 0-50 N
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert out.out.count("at stop") == 7
