"""``rtr plan`` and ``rtr demo`` claim only what was checked (issue 22).

The certification is quasi-static (equilibria, snaps as jumps); the printed line says so.
With the sim extra the commands replay the plan in MuJoCo in the planning loop (steps below
the certification margin, half the sample spacing, are forbidden and the planner plans
again: tests/test_dynamic_certification.py) and report each step's dynamic clearance: the
figures are compared here with a replay run directly (:func:`rtrkit.sim.replay.replay`) on
the plan the command wrote. With ``--replay-rounds 0`` (replay and report only) a step
whose dynamic clearance is below the margin gets its warning line; "every step dynamically
clear in the MuJoCo replay" is printed only when that holds. ``--no-replay`` says that it
did not run (certified quasi-statically only). The exit status stays 0 either way.
"""

from __future__ import annotations

import json

import pytest

from demo_run import DemoRun
from planning_budgets import scenario_file
from rtrkit.cli import run
from rtrkit.planning.plan_file import load_plan
from rtrkit.planning.scenario import demo_scenario

pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")

from rtrkit.sim.replay import replay

CERTIFIED = (
    "every step certified collision-free at its equilibria and along its quasi-static path "
    "(snaps as jumps)"
)


def _flat(text: str) -> str:
    """The console wraps long lines at 80 columns: compare with whitespace collapsed."""
    return " ".join(text.split())


def _direct(folder) -> list[float]:
    """Each step's least dynamic clearance (m) by a replay of the written plan."""
    res = replay(load_plan(folder))
    return [s["min_clearance_m"] for s in res.steps]


def _plan(capsys, tmp_path, name: str, *extra: str) -> tuple[int, str]:
    rc = run(
        [
            "plan",
            str(scenario_file(name, tmp_path)),
            "--no-animation",
            "--no-statics",
            "--out",
            str(tmp_path / "out"),
            *extra,
        ]
    )
    return rc, capsys.readouterr().out


def test_demo_scenario_flags_step_4(capsys, tmp_path, monkeypatch):
    """obstacle-avoidance on paper-prototype, no re-planning (``--replay-rounds 0``) and
    without the planner's energy envelope (``rtrkit.planning.certify.DYNAMIC_ENVELOPE``,
    which keeps the search off that step now): the quasi-static plan's step 4 passes into
    the bar in the replay at the robot file's damping; the warning gives the replay's own
    figure, and the plan is not dynamically certified."""
    monkeypatch.setattr("rtrkit.planning.certify.DYNAMIC_ENVELOPE", False)
    rc, out = _plan(capsys, tmp_path, "obstacle-avoidance", "--json", "--replay-rounds", "0")
    assert rc == 0
    data = json.loads(out)
    dyn = data["dynamic_check"]
    direct = _direct(tmp_path / "out")
    margin_m = 0.5 * demo_scenario().planner.sample_spacing
    assert dyn["ran"] is True
    assert dyn["margin_m"] == pytest.approx(margin_m, abs=1e-15)
    # the replay at the robot file's damping (factor 1, the first) rejects step 4, so the
    # other factors are not replayed: the figures are that replay's
    assert dyn["damping_factors"][0] == 1.0
    assert [s["min_clearance_by_damping_m"] for s in dyn["steps"]] == [[c] for c in direct]
    assert dyn["min_clearance_m"] == pytest.approx(direct, abs=1e-9)
    assert dyn["unsafe_steps"] == [i + 1 for i, c in enumerate(direct) if c < margin_m]
    assert 4 in dyn["unsafe_steps"]
    assert direct[3] < 0.0  # into the bar, not only close to it
    assert data["dynamically_certified"] is False and dyn["dynamically_certified"] is False
    # the quasi-static figure beside it is the plan's own certified clearance of the step
    for s, st in zip(dyn["steps"], data["steps"], strict=True):
        assert s["quasi_static_min_clearance_m"] == pytest.approx(st["min_clearance_m"], abs=1e-12)

    rc, text = _plan(capsys, tmp_path, "obstacle-avoidance", "--replay-rounds", "0")
    assert rc == 0  # a report, not a refusal
    flat = _flat(text)
    assert CERTIFIED in flat
    assert "every step certified collision-free (" not in flat
    line = (
        f"step 4: the dynamic replay at joint damping ×1 passes {-direct[3] * 1e3:.2f} mm "
        "into an obstacle; this plan is not safe in motion"
    )
    assert line in flat
    assert "dyn mm" in flat
    assert "not dynamically certified" in flat
    assert "every step dynamically clear" not in flat


def test_dynamically_clear_plan_prints_no_warning(capsys, tmp_path):
    """narrow-gap on planar-7: every step clear of the margin in the replay (checked here by
    the direct replay); no warning line."""
    rc, text = _plan(capsys, tmp_path, "narrow-gap")
    assert rc == 0
    direct = _direct(tmp_path / "out")
    margin_m = 0.5 * load_plan(tmp_path / "out").scenario.planner.sample_spacing
    assert min(direct) > margin_m
    rec = json.loads((tmp_path / "out" / "plan.json").read_text())["dynamic_certification"]
    # at the file's damping the record is the direct replay's; the line's least clearance
    # is the least over the three dampings' replays
    at_1 = [s["min_clearance_by_damping_m"][0] for s in rec["steps"]]
    assert at_1 == pytest.approx(direct, abs=1e-9)
    least = min(min(s["min_clearance_by_damping_m"]) for s in rec["steps"])
    assert least <= min(direct)
    flat = _flat(text)
    assert CERTIFIED in flat
    assert "warning" not in flat and "not safe in motion" not in flat
    assert (
        "every step dynamically clear in the MuJoCo replays at joint damping ×1, ×0.1, ×10 "
        f"(margin {margin_m * 1e3:.2f} mm; least clearance {least * 1e3:.2f} mm)"
    ) in flat


def test_no_replay_says_it_did_not_run(capsys, tmp_path):
    rc, text = _plan(capsys, tmp_path, "narrow-gap", "--no-replay")
    assert rc == 0
    flat = _flat(text)
    assert CERTIFIED in flat
    assert "dynamic replay not run (--no-replay)" in flat
    assert "certified quasi-statically only" in flat
    assert "every step dynamically clear" not in flat
    assert "dyn mm" not in flat
    rc, out = _plan(capsys, tmp_path, "narrow-gap", "--no-replay", "--json")
    assert rc == 0
    dyn = json.loads(out)["dynamic_check"]
    assert dyn["ran"] is False and dyn["reason"] == "--no-replay"
    assert "unsafe_steps" not in dyn


@pytest.mark.xdist_group("demo")
def test_demo_plans_clear_in_motion(demo_run: DemoRun):
    """`rtr demo`: the replay in the loop by default; the plan it wrote is clear of the
    margin in a direct replay, no step is flagged, and the line says so. (The session's one
    demo run, tests/demo_run.py, read only: the demo's scenario with the tests' generous
    time limit, since its plan must not depend on the machine's speed.) --no-replay is the
    same code path as `rtr plan --no-replay` (above)."""
    flat = _flat(demo_run.out)
    direct = _direct(demo_run.folder)
    assert CERTIFIED in flat
    margin_m = 0.5 * demo_scenario().planner.sample_spacing
    assert min(direct) >= margin_m
    assert "the dynamic replay" not in flat and "not safe in motion" not in flat
    rec = json.loads((demo_run.folder / "plan.json").read_text())["dynamic_certification"]
    assert [s["min_clearance_by_damping_m"][0] for s in rec["steps"]] == pytest.approx(
        direct, abs=1e-9
    )
    least = min(min(s["min_clearance_by_damping_m"]) for s in rec["steps"])
    assert least >= margin_m  # at every damping
    assert (
        "every step dynamically clear in the MuJoCo replays at joint damping ×1, ×0.1, ×10 "
        f"(margin {margin_m * 1e3:.2f} mm; least clearance {least * 1e3:.2f} mm"
    ) in flat
    # the replayed motion is written beside the plan, and the animation plays it
    assert (demo_run.folder / "motion.json").is_file()
