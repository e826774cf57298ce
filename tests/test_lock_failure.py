"""Lock-failure analysis (rtrkit.planning.safety): slipped postures against direct statics
solves and the ideal model, the step table, and the planner's ``lock_failure: avoid``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from planning_budgets import scenario, scenario_file
from rtrkit.cli import run
from rtrkit.model import ideal, statics
from rtrkit.model.errors import JointLimitError
from rtrkit.planning.planner import plan
from rtrkit.planning.safety import analyse, ideal_slip_angle
from rtrkit.planning.scenario import SCENARIOS


@pytest.fixture(scope="module")
def gap_plan():
    return plan(scenario("narrow-gap"), statics=False)


@pytest.fixture(scope="module")
def demo_plan():
    return plan(scenario("obstacle-avoidance"), statics=False)


def _instant(p, i, name):
    st = p.steps[i]
    if name == "before":
        return st.before.theta_rad, st.before.locked, st.before.tension_n, st.before.motion_sign
    if name == "after_unlock":
        free = np.zeros(p.scenario.robot.n_joints, dtype=bool)
        free[list(st.lock)] = True
        return st.snapped.theta_rad, ~free, st.unlock_state.tension_n, st.before.motion_sign
    return st.after.theta_rad, st.after.locked, st.after.tension_n, st.after.motion_sign


@pytest.mark.parametrize("which", ["gap", "demo"])
def test_slip_equals_a_direct_statics_solve(which, gap_plan, demo_plan):
    """Every failure against statics.solve with that joint free, to 1e-9° (the demo robot
    has friction, mu = 0.085: the solve uses the instant's motion signs)."""
    p = gap_plan if which == "gap" else demo_plan
    rb = p.scenario.robot
    info = analyse(p)
    assert info["mu"] == rb.mu
    count = 0
    for i, s in enumerate(info["steps"]):
        held = [j for j in range(rb.n_joints) if j not in p.steps[i].lock]
        assert s["locked_joints"] == [j + 1 for j in held]
        for f in s["failures"]:
            theta, locked, tension, sign = _instant(p, i, f["instant"])
            lk = locked.copy()
            lk[f["joint"] - 1] = False
            direct = statics.solve(
                rb, lk, theta, tension_n=tension, motion_sign=sign, mu=rb.mu, tol=1e-13
            )
            assert f["converged"]
            np.testing.assert_allclose(f["theta_deg"], direct.theta_deg, atol=1e-9, rtol=0)
            count += 1
        assert s["worst"] == min(
            s["failures"], key=lambda f: (f["min_clearance_m"], -f["tip_displacement_m"])
        )
    # three instants per step and joint locked through it
    assert count == sum(3 * len(s["locked_joints"]) for s in info["steps"])


def test_slip_agrees_with_the_ideal_model_at_mu0(gap_plan):
    """mu = 0: the slipping joint takes its group's free angle under the held tensions
    (ideal model, a separate implementation), whatever the other joints do."""
    p = gap_plan
    rb = p.scenario.robot
    assert rb.mu == 0.0
    for i, s in enumerate(analyse(p)["steps"]):
        for f in s["failures"]:
            j = f["joint"] - 1
            _, _, tension, _ = _instant(p, i, f["instant"])
            try:
                expect = ideal.free_angle_under_tension(
                    rb, int(rb.axis_index[j]), tension, joints=[j]
                )
            except JointLimitError as exc:
                expect = math.radians(exc.theta_deg[0])
            assert f["theta_deg"][j] == pytest.approx(math.degrees(expect), abs=1e-6)
            assert math.radians(f["theta_deg"][j]) == pytest.approx(
                ideal_slip_angle(rb, j, tension), abs=1e-8
            )


def test_the_planner_option_avoids_unsafe_steps():
    """The demo plan has steps whose single-lock failure hits the bar; with
    ``lock_failure: avoid`` the planner finds one whose failures (checked here by the
    statics, the search used the ideal model) all stay clear."""
    # count budgets and a time limit that never binds: the result does not depend on the
    # machine's load
    safe = plan(
        scenario("obstacle-avoidance", lock_failure="avoid", improve_expansions=0), statics=False
    )
    assert safe.feasible and safe.safety is not None
    assert safe.safety["unsafe_steps"] == []
    assert all(s["collision_free"] for s in safe.safety["steps"])
    assert analyse(safe)["unsafe_steps"] == []
    assert safe.to_dict()["lock_failure"]["unsafe_steps"] == []


def test_avoid_falls_back_with_a_note():
    # no fail-safe plan within 300 expansions (a count: the same fallback on any machine)
    sc = scenario("confined-channel", lock_failure="avoid", max_expansions=300)
    p = plan(sc, statics=False)
    assert p.feasible and p.safety["unsafe_steps"]
    assert any("lock_failure: avoid found no plan" in n for n in p.notes)


def test_cli_lock_failure_table_and_json(capsys, tmp_path):
    name = str(scenario_file("narrow-gap", tmp_path))
    args = ["plan", name, "--no-animation", "--no-statics", "--lock-failure"]
    assert run([*args, "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "lock fails" in out and "not lock-failure safe" in out
    assert run([*args, "--json", "--out", str(tmp_path / "b")]) == 0
    data = json.loads(capsys.readouterr().out)
    lf = data["lock_failure"]
    assert len(lf["steps"]) == len(data["steps"])
    assert {"joint", "instant", "slip_deg", "tip_displacement_m", "min_clearance_m"} <= set(
        lf["steps"][0]["worst"]
    )


def test_bad_lock_failure_option_names_the_field(capsys, tmp_path):
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["planner"] = {"lock_failure": "sometimes"}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(data))
    assert run(["plan", str(f), "--no-animation", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "planner.lock_failure" in err and "sometimes" in err
